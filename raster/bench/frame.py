"""``raster bench --frame``: whole lit frames, ``raster.render`` against OpenGL.

What is timed
    raster: the whole ``raster.render(scene, shading=mode)`` call, what a user waits for
    (object space, Z-buffer visibility, surface points, shading, every AOV).
    OpenGL (:mod:`raster.bench.gl`): the triangles ``raster.prepare`` gives, uploaded once
    outside the timing with their world positions, normals and materials; timed are
    clearing the RGB32F colour + R32I id + 24-bit depth framebuffer, one draw, glFinish
    and reading back the float32 RGB, the depth and the ids.

The GLSL evaluates the raster's model (:mod:`raster.shading.illumination`) for point
lights with ``f(d) = 1/d^2`` and Blinn's specular: ``k_a I_a + sum_l f(d) I_l [k_d N.L +
k_s (N.H)^ns]``, a light's term zero where ``N.L <= 0``, the specular zero where ``N.H
<= 0``; the light count is baked into the shader (a loop bounded by a uniform runs much
slower on llvmpipe). Modes as in :mod:`raster.shading.modes`: flat in the vertex shader
at the polygon's area-weighted centroid with its normal turned towards the eye, the
value passed on ``flat``; Gouraud in the vertex shader at the vertices, the normal
flipped where the source face is seen from behind (``V . N > 0`` with the face's
normal), interpolated; Phong per fragment with the interpolated normal renormalised and
flipped on back faces (``gl_FrontFacing``).

Before a ratio is given the two images are compared: the ids must agree on at least
``MIN_ID_AGREEMENT`` of the pixels and the mean relative radiance difference on the
pixels where they agree must be at most ``MAX_RADIANCE_DIFFERENCE`` (:func:`compare`).
Each row also has the raster's peak memory over one frame (:func:`peak_memory`), and
the run the frame-time exponent in the pixel count (:func:`frame_exponent`), the cost of
shadows (W1-lit's scene under its first point light, shadows none, map and volume) and
the cost of an area light per sample (:func:`bench_shadows`, :func:`bench_area`).
"""

from __future__ import annotations

import gc
import tracemalloc

import numpy as np

from ..errors import SceneError
from ..lights import AreaLight, PointLight
from ..render import render
from .gl import clip_coordinates, started_peer, time_against
from .table import columns, heading
from .timing import in_rounds, ratios
from .workloads import build_workload, sphere_scene, sphere_segments

#: The images agree when the ids agree on at least this share of pixels ...
MIN_ID_AGREEMENT = 0.999
#: ... and the mean relative radiance difference where they agree is at most this.
MAX_RADIANCE_DIFFERENCE = 1e-4
#: Image sizes of the frame-time exponent (W1-lit, Phong), before ``scale``.
EXPONENT_SIZES = (256, 512, 1024, 2048)
#: Shadow methods timed against none.
SHADOW_METHODS = ("none", "map", "volume")
#: Area-light grids timed (n: n x n samples).
AREA_GRIDS = (1, 2, 4, 8)

RASTER_TIMED = ("raster.render(scene, shading=mode): the whole frame (object space, Z-buffer visibility, "
                "surface points, shading, RGB and every AOV)")
GL_TIMED = ("clear the RGB32F + R32I id + 24-bit depth framebuffer, one draw (the model in GLSL, light count "
            "baked in), glFinish, read back float32 RGB, depth and ids (triangles, normals and materials uploaded "
            "once, before timing); Mesa llvmpipe, LP_NUM_THREADS=0 (one thread)")

# ----------------------------------------------------------------------------- the GLSL peer

_MODEL = """
const int LIGHTS = {lights};
uniform vec3 eye;
uniform vec3 light_position[LIGHTS];
uniform vec3 light_intensity[LIGHTS];

vec3 radiance(vec3 p, vec3 n, vec3 ambient, vec3 kd, vec3 ks, float ns) {{
    vec3 v = normalize(eye - p);
    vec3 c = ambient;
    for (int i = 0; i < LIGHTS; ++i) {{
        vec3 d = light_position[i] - p;
        float d2 = dot(d, d);
        vec3 l = d * inversesqrt(d2);
        float nl = dot(n, l);
        float nh = dot(n, normalize(l + v));
        float spec = nh > 0.0 ? pow(nh, ns) : 0.0;
        c += nl > 0.0 ? light_intensity[i] / d2 * (kd * nl + ks * spec) : vec3(0.0);
    }}
    return c;
}}
"""
_MATERIAL_IN = "in vec3 in_ambient; in vec3 in_kd; in vec3 in_ks; in float in_ns;"
_MATERIAL = "in_ambient, in_kd, in_ks, in_ns"
_OUTPUTS = "layout(location = 0) out vec3 colour;\nlayout(location = 1) out int triangle;"

#: Per mode: the vertex attributes it reads, its vertex shader body and its fragment shader body.
_MODES = {
    "flat": (("clip", "centroid", "polygon_normal", "ambient", "kd", "ks", "ns"), f"""
in vec4 in_clip; in vec3 in_centroid; in vec3 in_polygon_normal; {_MATERIAL_IN}
flat out vec3 v_rgb;
void main() {{
    gl_Position = in_clip;
    vec3 n = dot(in_polygon_normal, eye - in_centroid) < 0.0 ? -in_polygon_normal : in_polygon_normal;
    v_rgb = radiance(in_centroid, n, {_MATERIAL});
}}""", f"""
flat in vec3 v_rgb;
{_OUTPUTS}
void main() {{ colour = v_rgb; triangle = gl_PrimitiveID + 1; }}"""),
    "gouraud": (("clip", "position", "normal", "face", "ambient", "kd", "ks", "ns"), f"""
in vec4 in_clip; in vec3 in_position; in vec3 in_normal; in vec3 in_face; {_MATERIAL_IN}
out vec3 v_rgb;
void main() {{
    gl_Position = in_clip;
    vec3 n = dot(in_position - eye, in_face) > 0.0 ? -in_normal : in_normal;
    v_rgb = radiance(in_position, n, {_MATERIAL});
}}""", f"""
in vec3 v_rgb;
{_OUTPUTS}
void main() {{ colour = v_rgb; triangle = gl_PrimitiveID + 1; }}"""),
    "phong": (("clip", "position", "normal", "ambient", "kd", "ks", "ns"), f"""
in vec4 in_clip; in vec3 in_position; in vec3 in_normal; {_MATERIAL_IN}
out vec3 v_position; out vec3 v_normal;
flat out vec3 v_ambient; flat out vec3 v_kd; flat out vec3 v_ks; flat out float v_ns;
void main() {{
    gl_Position = in_clip;
    v_position = in_position; v_normal = in_normal;
    v_ambient = in_ambient; v_kd = in_kd; v_ks = in_ks; v_ns = in_ns;
}}""", f"""
in vec3 v_position; in vec3 v_normal;
flat in vec3 v_ambient; flat in vec3 v_kd; flat in vec3 v_ks; flat in float v_ns;
{_OUTPUTS}
void main() {{
    vec3 n = normalize(v_normal);
    colour = radiance(v_position, gl_FrontFacing ? n : -n, v_ambient, v_kd, v_ks, v_ns);
    triangle = gl_PrimitiveID + 1;
}}"""),
}


def shaders(mode: str, lights: int) -> tuple[str, str]:
    """GLSL 3.30 (vertex, fragment) sources of ``mode`` with ``lights`` (>= 1) point lights."""
    model = _MODEL.format(lights=lights)
    _, vertex, fragment = _MODES[mode]
    return (f"#version 330\n{model}{vertex}\n", f"#version 330\n{model}{fragment}\n")


def supported(scene, geometry) -> str | None:
    """None when the GLSL peer renders ``scene`` exactly as the raster does, else why not."""
    if not scene.lights:
        return "the scene has no lights"
    others = [type(light).__name__ for light in scene.lights
              if not (isinstance(light, PointLight) and light.falloff.physical)]
    if others:
        return f"the GLSL peer has point lights with 1/d^2 attenuation only, not {', '.join(others)}"
    if scene.materials["phong"].any():
        return "the GLSL peer has Blinn's specular only (a material has specular = 'phong')"
    if np.any(scene.background != 0):
        return "the GLSL peer clears to a black background"
    if geometry.clipped:
        return "the GLSL peer lights image-space vertices: no triangle may cross the near plane"
    return None


def peer_arrays(scene, geometry) -> dict:
    """Everything the GLSL peer uploads: per image-space vertex (T*3 rows, float32) the clip
    coordinates, world position, normal, source face normal, polygon centroid and normal and
    the material (k_a I_a, k_d, k_s, ns); the eye, the lights' positions and intensities."""
    width, height = scene.camera.size
    tri, source = geometry.triangles, geometry.source
    objects = np.repeat(tri.object[source], 3)
    polygon = np.repeat(tri.polygon[source], 3)
    materials = scene.materials

    def per_vertex(values):                             # (T, 3, 3) source corners -> image-space vertices
        return np.einsum("tkj,tjc->tkc", geometry.bary, values[source]).reshape(-1, 3)

    arrays = {
        "clip": clip_coordinates(geometry.xy, geometry.depth, width, height),
        "position": per_vertex(tri.world), "normal": per_vertex(tri.normals),
        "face": np.repeat(tri.face_normal[source], 3, axis=0),
        "centroid": tri.polygon_centroid[polygon], "polygon_normal": tri.polygon_normal[polygon],
        "ambient": (materials["ka"] * scene.ambient)[objects], "kd": materials["kd"][objects],
        "ks": materials["ks"][objects], "ns": materials["ns"][objects],
        "eye": scene.camera.eye, "light_position": np.array([light.position for light in scene.lights]),
        "light_intensity": np.array([light.intensity for light in scene.lights]),
    }
    return {key: np.ascontiguousarray(value, dtype=np.float32) for key, value in arrays.items()}


def gl_setup(ctx, data):
    """The frame peer's draws, one per shading mode, into a colour + id framebuffer."""
    buffers = {}
    passes = {}
    lights = len(data["light_position"])
    for mode, (inputs, _, _) in _MODES.items():
        vertex, fragment = shaders(mode, lights)
        program = ctx.program(vertex_shader=vertex, fragment_shader=fragment)
        program["eye"].write(data["eye"].tobytes())
        program["light_position"].write(data["light_position"].tobytes())
        program["light_intensity"].write(data["light_intensity"].tobytes())
        content = []
        for name in inputs:
            if name not in buffers:
                buffers[name] = ctx.buffer(data[name].tobytes())
            content.append((buffers[name], "4f" if name == "clip" else "1f" if name == "ns" else "3f", f"in_{name}"))
        passes[mode] = ctx.vertex_array(program, content)
    ctx.front_face = "cw"           # image rows go to window rows unchanged: the mirror turns the winding
    return passes, True


# ----------------------------------------------------------------------------- measurements


def compare(image, gl) -> dict:
    """How far the peer's read-back ``gl`` (:meth:`GLPeer.result`) is from the raster's ``image``.

    ``id_agreement``: share of pixels where both show the same image-space triangle (or
    both none); ``radiance_difference``: over the pixels where both show the same triangle,
    the mean of ``sum_c |gl_c - raster_c| / sum_c raster_c``; ``agree``: both within the
    thresholds.
    """
    ids = image.fragments.triangle_buffer()
    same = ids == gl["ids"]
    seen = same & (ids >= 0)
    raster_rgb = image.rgb[seen].astype(np.float64)
    total = raster_rgb.sum(axis=1)
    difference = np.abs(gl["rgb"][seen] - raster_rgb).sum(axis=1) / np.where(total > 0, total, 1.0)
    agreement = float(same.mean())
    radiance = float(difference.mean()) if len(difference) else 0.0
    return {"id_agreement": agreement, "radiance_difference": radiance,
            "agree": agreement >= MIN_ID_AGREEMENT and radiance <= MAX_RADIANCE_DIFFERENCE}


def peak_memory(fn) -> int:
    """Bytes of the peak of memory traced by ``tracemalloc`` over one call of ``fn`` (NumPy's
    array buffers are traced), above what was allocated before the call."""
    gc.collect()
    tracing = tracemalloc.is_tracing()
    if not tracing:
        tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        fn()
        return tracemalloc.get_traced_memory()[1] - before
    finally:
        if not tracing:
            tracemalloc.stop()


def frame_exponent(pixels, seconds) -> float:
    """The slope of log(seconds) against log(pixels), fitted by least squares: 1 when the frame
    time grows in proportion to the pixel count."""
    pixels, seconds = np.asarray(pixels, dtype=np.float64), np.asarray(seconds, dtype=np.float64)
    if pixels.shape != seconds.shape or len(np.unique(pixels)) < 2:
        raise SceneError(f"frame exponent: expected times at two or more pixel counts, got {pixels.tolist()}")
    if np.any(pixels <= 0) or np.any(seconds <= 0):
        raise SceneError("frame exponent: expected positive pixel counts and times")
    return float(np.polyfit(np.log(pixels), np.log(seconds), 1)[0])


def bench_frame(name, modes, repeats, gl_note, folder, scale, results):
    """Time one lit workload in every mode of ``modes``, raster and GL in turn; returns its rows
    and the GL note."""
    workload = build_workload(name, scale)
    scene, geometry = workload.scene, workload.geometry
    gl_note = gl_note or supported(scene, geometry)
    rows = []
    with started_peer(name, "raster.bench.frame:gl_setup", {} if gl_note else peer_arrays(scene, geometry),
                      workload.size, folder, gl_note) as (peer, gl_note):
        if peer is not None:
            results["gl"] = peer.info
        for mode in modes:
            def frame():
                return render(scene, shading=mode)

            run = time_against(peer, mode, frame, repeats)
            if run.failure:
                peer, gl_note = None, run.failure
            row = {"workload": name, "description": workload.description, "width": workload.size[0],
                   "height": workload.size[1], "mode": mode, "triangles": len(geometry), "median_s": run.median,
                   "times_s": run.times, "peak_bytes": peak_memory(frame)}
            if run.gl_times:
                row.update(ratios(run.times, run.gl_times), **compare(run.result, run.gl_result))
                if not row["agree"]:
                    row.update(ratio=None, paired_ratio=None)
            rows.append(row)
    return rows, gl_note


def bench_exponent(repeats, scale) -> dict:
    """The raster's Phong frame time of W1-lit's scene at ``EXPONENT_SIZES`` (times ``scale``),
    the sizes timed in rounds (:func:`raster.bench.timing.in_rounds`: a change of load on a
    shared machine falls on all of them), and the exponent fitted to the medians."""
    segments = sphere_segments(scale)
    sizes = [max(4, round(size * scale)) for size in EXPONENT_SIZES]
    scenes = [sphere_scene(size, segments, lit=True) for size in sizes]
    times = in_rounds([lambda scene=scene: render(scene, shading="phong") for scene in scenes], repeats)
    medians = [float(np.median(t)) for t in times]
    pixels = [size * size for size in sizes]
    return {"workload": "W1-lit", "mode": "phong", "sizes": sizes, "pixels": pixels, "median_s": medians,
            "times_s": times, "exponent": frame_exponent(pixels, medians)}


def bench_shadows(repeats, scale) -> dict:
    """W1-lit's scene under its first point light alone, rendered (Phong) with each of
    ``SHADOW_METHODS`` in rounds: the medians, and each method's ratio to no shadows (the
    median of the per-round ratios)."""
    base = build_workload("W1-lit", scale).scene
    scene = base.replace(lights=base.lights[:1])
    times = in_rounds([lambda m=m: render(scene, shading="phong", shadows=m) for m in SHADOW_METHODS], repeats)
    return {"workload": "W1-lit, one point light", "mode": "phong", "methods": list(SHADOW_METHODS),
            "median_s": [float(np.median(t)) for t in times], "times_s": times,
            "ratio": [float(np.median(np.divide(t, times[0]))) for t in times]}


def bench_area(repeats, scale) -> dict:
    """W1-lit's scene lit by a 1 x 1 area light above the ball instead of its point lights, at
    each grid of ``AREA_GRIDS``, shadows none, in rounds; the cost per sample is the slope of
    the median frame time against the number of samples (least squares)."""
    base = build_workload("W1-lit", scale).scene
    lamp = [[-0.5, 3, 0.5], [-0.5, 3, -0.5], [0.5, 3, -0.5], [0.5, 3, 0.5]]       # facing down
    scenes = [base.replace(lights=[AreaLight(lamp, (8, 8, 8), samples=n)]) for n in AREA_GRIDS]
    times = in_rounds([lambda s=s: render(s, shading="phong") for s in scenes], repeats)
    medians = [float(np.median(t)) for t in times]
    counts = [n * n for n in AREA_GRIDS]
    return {"workload": "W1-lit, one area light", "mode": "phong", "grids": list(AREA_GRIDS), "samples": counts,
            "median_s": medians, "times_s": times, "per_sample_s": float(np.polyfit(counts, medians, 1)[0])}


def run_frames(workloads, modes, repeats, gl_note, folder, scale, exponent, shadows=True) -> dict:
    """The frame benchmark's results (see :func:`format_frames`)."""
    results = {"benchmark": "frame", "repeats": repeats, "raster_timed": RASTER_TIMED, "gl_timed": GL_TIMED,
               "gl": None, "min_id_agreement": MIN_ID_AGREEMENT, "max_radiance_difference": MAX_RADIANCE_DIFFERENCE,
               "frames": [], "exponent": None, "shadows": None, "area": None}
    for name in workloads:
        rows, gl_note = bench_frame(name, modes, repeats, gl_note, folder, scale, results)
        results["frames"] += rows
    if exponent:
        results["exponent"] = bench_exponent(repeats, scale)
    if shadows:
        results["shadows"] = bench_shadows(repeats, scale)
        results["area"] = bench_area(repeats, scale)
    results["gl_note"] = gl_note
    return results


def format_frames(results) -> str:
    """The frame benchmark's text report: what is timed, the table, the memory and the exponent."""
    gate = (f"  a ratio is given where the images agree: ids on >= {100 * results['min_id_agreement']:g} % of "
            f"pixels, mean relative radiance difference <= {results['max_radiance_difference']:g} where they agree")
    lines = heading("raster bench --frame: whole lit frames", "raster", results["raster_timed"], results, [gate])
    table = [("workload", "size", "mode", "raster ms", "GL ms", "ratio", "paired", "ids agree", "radiance diff",
              "peak MiB")]
    for r in results["frames"]:
        gl, agree = "gl_median_s" in r, r.get("agree", False)
        table.append((r["workload"], f"{r['width']}x{r['height']}", r["mode"], f"{1e3 * r['median_s']:.1f}",
                      f"{1e3 * r['gl_median_s']:.1f}" if gl else "-", f"{r['ratio']:.2f}" if agree else "-",
                      f"{r['paired_ratio']:.2f}" if agree else "-", f"{100 * r['id_agreement']:.3f} %" if gl else "-",
                      f"{r['radiance_difference']:.1e}" if gl else "-", f"{r['peak_bytes'] / 2 ** 20:.1f}"))
    lines += ["", *columns(table, left=(0, 2))]
    for r in results["frames"]:
        if "agree" in r and not r["agree"]:
            lines.append(f"  {r['workload']} {r['mode']}: the images disagree, no ratio")
    for name in dict.fromkeys(r["workload"] for r in results["frames"]):
        description = next(r["description"] for r in results["frames"] if r["workload"] == name)
        lines.append(f"  {name}: {description}")
    peak = [r for r in results["frames"] if (r["workload"], r["mode"]) == ("W2-lit", "phong")]
    if peak:
        lines.append(f"W2-lit phong: peak memory of one raster.render {peak[0]['peak_bytes'] / 2 ** 20:.1f} MiB "
                     "(tracemalloc)")
    fit = results["exponent"]
    if fit:
        times = ", ".join(f"{s}x{s} {1e3 * t:.1f} ms" for s, t in zip(fit["sizes"], fit["median_s"]))
        lines.append(f"frame-time exponent in the pixel count (raster.render, {fit['workload']} {fit['mode']}, "
                     f"slope of log time on log pixels): {fit['exponent']:.3f} ({times})")
    shadows = results.get("shadows")
    if shadows:
        cost = ", ".join(f"{m} {1e3 * t:.1f} ms ({r:.2f}x)" for m, t, r in
                         zip(shadows["methods"], shadows["median_s"], shadows["ratio"]))
        lines.append(f"shadows ({shadows['workload']}, {shadows['mode']}; ratio to none, paired): {cost}")
    area = results.get("area")
    if area:
        cost = ", ".join(f"{n}x{n} {1e3 * t:.1f} ms" for n, t in zip(area["grids"], area["median_s"]))
        lines.append(f"area light ({area['workload']}, {area['mode']}): {1e3 * area['per_sample_s']:.2f} ms per "
                     f"sample ({cost})")
    return "\n".join(lines) + "\n"

