"""``raster bench``: time Z-buffer visibility on four standard workloads, against OpenGL.

Workloads (image-space triangles prepared once, outside the timing):

- W1: 512x512, a ~20k-triangle UV sphere on a floor quad (back faces culled: 7,323
  triangles are drawn);
- W2: the same scene at 1024x1024;
- W3: 1M random small triangles (a few pixels each) at 1024x1024;
- W4: 100 large overlapping, tilted triangles, each covering about 30 % of 1024x1024.

What is timed
    NumPy: ``raster.zbuffer.resolve_depth(xy, depth, width, height)``, from the prepared
    contiguous (T, 3, 2) image coordinates and (T, 3) camera z to the (H, W) triangle id
    and camera-z depth buffer: span setup, fragments, depth, the depth test, the decode.
    OpenGL (moderngl, EGL, Mesa llvmpipe with ``LP_NUM_THREADS=0``: one thread, run in a
    subprocess so the variable is set before the context exists): the same triangles are
    uploaded once as clip-space vertices (w = camera z) outside the timing; timed are
    clearing an integer id + 24-bit depth framebuffer, one draw with the depth test
    (``GL_LESS``, so the first-drawn, lowest index wins a tie, as in the Z-buffer), and
    reading back the ids and the depth (the read waits for the draw to finish).
Both sides run on the same processor (the benchmark pins itself, and so its peer, to
one). Each side is warmed up (``warm_up``: at least 3 runs and 0.3 s), then the two are
timed in turn, ``repeats`` times each; the median is reported, with triangles/s and
fragments/s (fragments: pixel centres covered, summed over the triangles, by the
Z-buffer's fill rule) and the ratio NumPy / OpenGL of the medians ("paired": the median
of the ratios of runs timed one after the other, steadier on a busy machine). The
agreement column is the fraction of pixels where both choose the same triangle (they
differ only where their depth precision or edge rules differ).

Other hidden-surface methods (``methods``) are timed by their
``visible_triangles(scene, geometry)`` on the same prepared geometry and by a whole
``raster.render(scene, hsr=method)``, each as a ratio to the Z-buffer's in the same run.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import SceneError
from ..files import write_atomically
from ..geometry import Geometry, prepare
from ..hsr import zbuffer
from ..hsr.rasterize import spans
from ..mesh import Mesh, polygon, sphere
from ..scene import Object, Scene

WORKLOADS = ("W1", "W2", "W3", "W4")


@dataclass
class Workload:
    """A prepared benchmark input: the scene, its geometry and contiguous image-space arrays."""

    name: str
    description: str
    scene: Scene
    geometry: Geometry
    xy: np.ndarray          # (T, 3, 2) float64 image coordinates, contiguous
    depth: np.ndarray       # (T, 3) float64 camera z, contiguous
    fragments: int          # pixel centres covered, summed over the triangles

    @property
    def size(self) -> tuple[int, int]:
        return self.scene.camera.size


def _prepared(name, description, scene) -> Workload:
    geometry = prepare(scene)
    xy = np.ascontiguousarray(geometry.xy)
    depth = np.ascontiguousarray(geometry.depth)
    _, _, x0, x1 = spans(xy, *scene.camera.size)
    return Workload(name, description, scene, geometry, xy, depth, int((x1 - x0).sum()))


def _sphere_scene(size, segments) -> Scene:
    camera = Camera(eye=(0.0, 2.0, 5.0), target=(0.0, 0.8, 0.0), fov=40.0, size=(size, size))
    ball = sphere(center=(0.0, 1.0, 0.0), radius=1.0, segments=segments, rings=segments // 2)
    floor = polygon([[-3.0, 0.0, 3.0], [3.0, 0.0, 3.0], [3.0, 0.0, -3.0], [-3.0, 0.0, -3.0]])
    return Scene(camera, [Object("ball", ball), Object("floor", floor)])


def _image_space_scene(size, xy, z) -> Scene:
    """A scene whose triangles project to image points ``xy`` (T, 3, 2) at camera depths ``z``.

    The camera looks along world +z with world y down, so world space is camera space.
    """
    camera = Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, 1.0), up=(0.0, -1.0, 0.0), fov=90.0,
                    size=(size, size))
    points = np.concatenate([(xy - 0.5 * size) * (z / camera.focal)[..., None], z[..., None]], axis=-1)
    vertices = points.reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    normal = np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0])
    normals = np.repeat(normal / np.linalg.norm(normal, axis=1, keepdims=True), 3, axis=0)
    return Scene(camera, [Object("triangles", Mesh(vertices, faces, normals, closed=False))])


def build_workload(name: str, scale: float = 1.0, seed: int = 1) -> Workload:
    """Build workload ``name`` (one of WORKLOADS); ``scale`` shrinks image sizes (tests)."""
    rng = np.random.default_rng(seed)
    full = max(16, round(1024 * scale))
    if name in ("W1", "W2"):
        size = full // 2 if name == "W1" else full
        segments = max(8, round(142 * scale))          # 2 * 142 * 70 = 19,880 triangles at scale 1
        scene = _sphere_scene(size, segments)
        return _prepared(name, f"{size}x{size}, a sphere of {scene.objects[0].mesh.faces.shape[0]:,} triangles "
                         "on a floor quad (back faces culled)", scene)
    if name == "W3":
        count = max(16, round(1_000_000 * scale * scale))
        centre = rng.uniform(0, full, (count, 1, 2))
        angle = rng.uniform(0, 2 * np.pi, (count, 1)) + np.array([0, 2, 4]) * np.pi / 3
        radius = rng.uniform(1.0, 2.2, (count, 1))
        xy = centre + radius[..., None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        z = rng.uniform(1.0, 3.0, (count, 1)) * rng.uniform(0.99, 1.01, (count, 3))
        return _prepared(name, f"{full}x{full}, {count:,} random small triangles (a few pixels each)",
                         _image_space_scene(full, xy, z))
    if name == "W4":
        xy = _large_triangles(rng, full, 100, coverage=(0.27, 0.33))
        z = rng.uniform(2.0, 10.0, (100, 1)) * rng.uniform(0.8, 1.2, (100, 3))
        return _prepared(name, f"{full}x{full}, 100 large overlapping triangles (~30 % of the frame each)",
                         _image_space_scene(full, xy, z))
    raise SceneError(f"bench workload: expected one of {', '.join(WORKLOADS)}, got {name!r}")


def _large_triangles(rng, size, count, coverage):
    """``count`` random triangles (T, 3, 2) each covering a fraction in ``coverage`` of the frame."""
    found = []
    while sum(len(f) for f in found) < count:
        xy = rng.uniform(-0.25 * size, 1.25 * size, (4 * count, 3, 2))
        tri, _, x0, x1 = spans(xy, size, size)
        covered = np.bincount(tri, x1 - x0, minlength=len(xy)) / (size * size)
        found.append(xy[(covered >= coverage[0]) & (covered <= coverage[1])])
    return np.concatenate(found)[:count]


# ----------------------------------------------------------------------------- timing


#: Warm-up before timing, the same for every side: at least this many runs and this long.
WARM_UP_RUNS, WARM_UP_SECONDS = 3, 0.3


def warm_up(fn):
    """Run ``fn`` at least ``WARM_UP_RUNS`` times and for ``WARM_UP_SECONDS`` (caches, allocator, clocks)."""
    start, runs = time.perf_counter(), 0
    while runs < WARM_UP_RUNS or time.perf_counter() - start < WARM_UP_SECONDS:
        result = fn()
        runs += 1
    return result


def time_call(fn, repeats):
    """Warm ``fn`` up, then run it ``repeats`` times: (median seconds, times, last result)."""
    result = warm_up(fn)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), times, result


# ----------------------------------------------------------------------------- OpenGL peer

_VERTEX_SHADER = """#version 330
in vec4 in_position;
void main() { gl_Position = in_position; }
"""
# moderngl clears integer buffers through the float clear colour, so -1 cannot be the
# clear value: the framebuffer holds triangle + 1, 0 for none.
_FRAGMENT_SHADER = """#version 330
layout(location = 0) out int triangle;
void main() { triangle = gl_PrimitiveID + 1; }
"""

GL_TIMED = ("clear the R32I id and 24-bit depth framebuffer, one draw of all triangles with the depth "
            "test (GL_LESS: the first drawn, lowest index, wins a tie), glFinish, read back ids and depth "
            "(triangles uploaded once, before timing); Mesa llvmpipe, LP_NUM_THREADS=0 (one thread)")
NUMPY_TIMED = ("raster.zbuffer.resolve_depth(xy, depth, W, H): prepared image-space triangles to (H, W) "
               "int64 ids and float64 camera-z depth buffer (spans, fragments, depth test, decode)")


def clip_coordinates(xy, depth, width, height):
    """(T*3, 4) float32 clip-space vertices whose w is the camera z, for GL's depth test.

    Image y grows downwards and GL's window y upwards from the first row read back, so
    mapping y to NDC without a flip makes row 0 of the read-back image row 0. Depth goes
    to NDC with the perspective mapping between near/far just around the scene's range.
    """
    near, far = 0.99 * float(depth.min()), 1.01 * float(depth.max())
    x_ndc = 2.0 * xy[..., 0] / width - 1.0
    y_ndc = 2.0 * xy[..., 1] / height - 1.0
    z_clip = ((far + near) * depth - 2.0 * far * near) / (far - near)
    clip = np.stack([x_ndc * depth, y_ndc * depth, z_clip, depth], axis=-1)
    return clip.reshape(-1, 4).astype(np.float32)


def _gl_worker(path) -> int:
    """Subprocess entry: set up GL for the triangles in ``path`` (.npz), then serve commands.

    Prints one JSON line when ready (renderer, threads the context started), then answers
    each line on stdin: ``time`` draws once and prints the seconds, ``ids PATH`` saves the
    last ids (int64, -1 for none) as .npy, ``quit`` ends.
    """
    data = np.load(path)
    width, height = (int(v) for v in data["size"])
    import moderngl

    threads_before = len(os.listdir("/proc/self/task"))
    ctx = moderngl.create_standalone_context(backend="egl", require=330)
    threads = len(os.listdir("/proc/self/task")) - threads_before
    program = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
    vao = ctx.vertex_array(program, [(ctx.buffer(data["clip"].tobytes()), "4f", "in_position")])
    fbo = ctx.framebuffer([ctx.renderbuffer((width, height), components=1, dtype="i4")],
                          ctx.depth_renderbuffer((width, height)))
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.depth_func = "<"

    def draw():
        fbo.clear(depth=1.0)
        vao.render(moderngl.TRIANGLES)
        ctx.finish()
        ids = np.frombuffer(fbo.read(components=1, dtype="i4"), dtype=np.int32)
        z = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), dtype=np.float32)
        return ids, z

    ids, _ = warm_up(draw)
    print(json.dumps({"renderer": ctx.info["GL_RENDERER"], "threads": threads}), flush=True)
    for line in sys.stdin:
        command = line.split()
        if command[0] == "time":
            start = time.perf_counter()
            ids, _ = draw()
            print(time.perf_counter() - start, flush=True)
        elif command[0] == "ids":
            np.save(command[1], ids.reshape(height, width).astype(np.int64) - 1)
            print("ok", flush=True)
        else:
            break
    return 0


class GLPeer:
    """The OpenGL peer for one workload: a subprocess with llvmpipe in one thread."""

    def __init__(self, workload: Workload, folder):
        width, height = workload.size
        self.folder = folder
        path = os.path.join(folder, f"{workload.name}.npz")
        np.savez(path, clip=clip_coordinates(workload.xy, workload.depth, width, height),
                 size=np.array([width, height]))
        env = dict(os.environ, LP_NUM_THREADS="0")          # read when the context is created
        self.errors = open(os.path.join(folder, f"{workload.name}.stderr"), "w+")
        self.proc = subprocess.Popen([sys.executable, "-c", "import sys; from raster.bench import _gl_worker; "
                                      "sys.exit(_gl_worker(sys.argv[1]))", path],
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.errors,
                                     text=True)
        self.info = json.loads(self._answer())

    def _answer(self):
        line = self.proc.stdout.readline()
        if not line:
            self.close()
            self.errors.seek(0)
            lines = self.errors.read().strip().splitlines() or ["no output"]
            raise RuntimeError(lines[-1])
        return line

    def _ask(self, command):
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return self._answer()

    def time(self) -> float:
        return float(self._ask("time"))

    def ids(self) -> np.ndarray:
        path = os.path.join(self.folder, "ids.npy")
        self._ask(f"ids {path}")
        return np.load(path)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except OSError:                                 # it has just ended
                pass
        self.proc.wait()


def gl_available() -> str | None:
    """None when moderngl is importable, else why the OpenGL peer cannot run."""
    if importlib.util.find_spec("moderngl") is None:
        return "moderngl is not installed (pip install 'raster[bench]')"
    return None


# ----------------------------------------------------------------------------- the benchmark


def run_bench(workloads=WORKLOADS, repeats=11, methods=("zbuffer",), use_gl=True, *, json_path=None,
              scale=1.0, out=None) -> int:
    """Time Z-buffer visibility on ``workloads`` and print the table; returns the exit code.

    Parameters
    ----------
    workloads : names from ``WORKLOADS``.
    repeats : timed runs per workload and side, after the warm-up (see ``warm_up``).
    methods : hidden-surface methods (``raster.METHODS``) to time, by their
        ``visible_triangles`` and by a whole ``raster.render``, as ratios to the Z-buffer's;
        "zbuffer" alone skips that table.
    use_gl : time the OpenGL peer where moderngl with EGL works.
    json_path : also write the results there as JSON.
    scale : image sizes (and W3's triangle count, by its square) times this (tests).
    out : text stream for the table (default stdout).
    """
    from ..hsr import METHODS

    out = out or sys.stdout
    workloads, methods = list(workloads), list(methods)
    bad = [w for w in workloads if w not in WORKLOADS]
    if bad or not workloads:
        raise SceneError(f"bench workloads: expected names from {', '.join(WORKLOADS)}, got {bad or 'none'}")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise SceneError(f"bench methods: expected names from {', '.join(METHODS)}, got {', '.join(bad)}")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise SceneError(f"bench repeats: expected a positive integer, got {repeats!r}")
    if not (isinstance(scale, (int, float)) and 0 < scale <= 1):
        raise SceneError(f"bench scale: expected a number in (0, 1], got {scale!r}")

    gl_note = None if use_gl else "not run (--no-gl)"
    if gl_note is None:
        gl_note = gl_available()
    pin = hasattr(os, "sched_setaffinity")
    cpus = os.sched_getaffinity(0) if pin else {0}
    results = {"repeats": repeats, "numpy_timed": NUMPY_TIMED, "gl_timed": GL_TIMED, "gl": None,
               "cpu": min(cpus) if pin else None, "workloads": [], "methods": []}
    try:
        if pin:
            os.sched_setaffinity(0, {min(cpus)})    # both sides on one processor (the peer inherits it)
        with tempfile.TemporaryDirectory() as folder:
            for name in workloads:
                workload = build_workload(name, scale)
                row, gl_note = _bench_workload(workload, repeats, gl_note, folder, results)
                results["workloads"].append(row)
                others = [m for m in methods if m != "zbuffer"]
                if others:
                    results["methods"] += _bench_methods(workload, others, repeats)
    finally:
        if pin:
            os.sched_setaffinity(0, cpus)
    results["gl_note"] = gl_note
    out.write(format_results(results))
    if json_path is not None:
        write_atomically(json_path, lambda tmp: Path(tmp).write_text(json.dumps(results, indent=2) + "\n"),
                         ".json")
    return 0


def _bench_workload(workload, repeats, gl_note, folder, results):
    """Time one workload, NumPy and GL runs interleaved; returns its row and the GL note."""
    width, height = workload.size
    peer = None
    if gl_note is None:
        try:
            peer = GLPeer(workload, folder)
            results["gl"] = peer.info
        except (OSError, RuntimeError, ValueError) as exc:
            gl_note = f"OpenGL peer unavailable: {exc}"
    numpy_times, gl_times, gl_ids = [], [], None
    try:
        warm_up(lambda: zbuffer.resolve_depth(workload.xy, workload.depth, width, height))
        for _ in range(repeats):
            start = time.perf_counter()
            triangle, _ = zbuffer.resolve_depth(workload.xy, workload.depth, width, height)
            numpy_times.append(time.perf_counter() - start)
            if peer is not None:
                gl_times.append(peer.time())
        if peer is not None:
            gl_ids = peer.ids()
    except RuntimeError as exc:                             # the peer died: no GL figures
        gl_note, gl_times = f"OpenGL peer failed: {exc}", []
    finally:
        if peer is not None:
            peer.close()
            peer.errors.close()
    median = float(np.median(numpy_times))
    row = {"workload": workload.name, "description": workload.description, "width": width, "height": height,
           "triangles": len(workload.xy), "fragments": workload.fragments, "median_s": median,
           "times_s": numpy_times, "triangles_per_s": len(workload.xy) / median,
           "fragments_per_s": workload.fragments / median,
           "zbuffer": zbuffer.visible_triangles(workload.scene, workload.geometry)[1]}
    if gl_times:
        gl_median = float(np.median(gl_times))
        row.update(gl_median_s=gl_median, gl_times_s=gl_times, ratio=median / gl_median,
                   paired_ratio=float(np.median(np.divide(numpy_times, gl_times))),
                   gl_agreement=float(np.mean(gl_ids == triangle)))
    return row, gl_note


def _bench_methods(workload, methods, repeats):
    """Each method's time on the workload as a ratio to the Z-buffer's, measured in turn.

    Two times per method: its ``visible_triangles`` alone (the visibility stage, for the
    methods that have one), and the whole ``raster.render`` (object space, visibility,
    record, Phong shading: the picture a user waits for; the A-buffer resolves colour with
    its coverage, so only this time compares it fairly).
    """
    from ..hsr import METHODS
    from ..render import render

    def render_time(name):
        return time_call(lambda: render(workload.scene, hsr=name), repeats)[0]

    def visible(name):
        return METHODS[name].visible(workload.scene, workload.geometry).triangle_buffer()

    reference, _, expected = time_call(lambda: visible("zbuffer"), repeats)
    reference_render = render_time("zbuffer")
    rows = [{"workload": workload.name, "method": "zbuffer", "median_s": reference, "ratio": 1.0,
             "render_s": reference_render, "render_ratio": 1.0, "agreement": 1.0, "note": ""}]
    for name in methods:
        row = {"workload": workload.name, "method": name, "median_s": None, "ratio": None, "render_s": None,
               "render_ratio": None, "agreement": None, "note": ""}
        try:
            median, _, triangle = time_call(lambda: visible(name), repeats)
            rendered = render_time(name)
        except SceneError as exc:
            row["note"] = f"not applicable: {exc}"
        else:
            row.update(median_s=median, ratio=median / reference, render_s=rendered,
                       render_ratio=rendered / reference_render, agreement=float(np.mean(triangle == expected)))
        rows.append(row)
    return rows


def format_results(results) -> str:
    """The benchmark's text report: what is timed, the workload table, the methods table."""
    lines = [f"raster bench: Z-buffer visibility (ids + depth); median of {results['repeats']} timed runs "
             f"after a warm-up, NumPy and OpenGL runs interleaved on processor {results['cpu']}",
             f"  NumPy timed:  {results['numpy_timed']}"]
    if results["gl"]:
        lines.append(f"  OpenGL timed: {results['gl_timed']}")
        lines.append(f"  OpenGL renderer: {results['gl']['renderer']}")
    if results["gl_note"]:
        lines.append(f"  OpenGL: {results['gl_note']}")
    header = ("workload", "size", "triangles", "fragments", "median s", "tri/s", "frag/s", "GL median s",
              "ratio", "paired", "GL agree")
    table = [header]
    for r in results["workloads"]:
        gl = ("gl_median_s" in r)
        table.append((r["workload"], f"{r['width']}x{r['height']}", f"{r['triangles']:,}", f"{r['fragments']:,}",
                      f"{r['median_s']:.4f}", f"{r['triangles_per_s']:.3g}", f"{r['fragments_per_s']:.3g}",
                      f"{r['gl_median_s']:.4f}" if gl else "-", f"{r['ratio']:.2f}" if gl else "-",
                      f"{r['paired_ratio']:.2f}" if gl else "-",
                      f"{100 * r['gl_agreement']:.2f} %" if gl else "-"))
    lines += ["", *_columns(table)]
    for r in results["workloads"]:
        stats, note = r["zbuffer"], ""
        pairs = stats["tiles_drawn"] + stats["tiles_skipped"]
        if pairs:
            note = (f"; {stats['large_triangles']} on the tiled path, {100 * stats['tiles_skipped'] / pairs:.1f} % "
                    f"of {pairs:,} (triangle, tile) pairs skipped by the coarse depth")
        lines.append(f"  {r['workload']}: {r['description']}{note}")
    if results["methods"]:
        lines += ["", "hidden-surface methods, median seconds and ratio to the Z-buffer's in the same run: "
                  "visibility = visible_triangles(scene, geometry) on the same prepared geometry; "
                  "render = raster.render(scene, hsr=method), the whole picture with Phong shading"]
        table = [("workload", "method", "visibility s", "ratio", "render s", "ratio", "agree", "note")]
        for r in results["methods"]:
            timed = r["median_s"] is not None
            table.append((r["workload"], r["method"], f"{r['median_s']:.4f}" if timed else "-",
                          f"{r['ratio']:.2f}" if timed else "-", f"{r['render_s']:.4f}" if timed else "-",
                          f"{r['render_ratio']:.2f}" if timed else "-",
                          f"{100 * r['agreement']:.2f} %" if timed else "-", r["note"]))
        lines += _columns(table, left=(0, 1, 7))
    return "\n".join(lines) + "\n"


def _columns(table, left=(0,)):
    """Rows of cells as text lines: the columns in ``left`` left-aligned, the others right-aligned."""
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return ["  ".join(cell.ljust(w) if i in left else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths)))
            .rstrip() for row in table]
