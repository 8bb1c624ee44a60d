"""``raster bench``: Z-buffer visibility on workloads W1-W4, against OpenGL.

What is timed
    NumPy: ``raster.zbuffer.resolve_depth(xy, depth, width, height)``, from the prepared
    contiguous (T, 3, 2) image coordinates and (T, 3) camera z to the (H, W) triangle id
    and camera-z depth buffer: span setup, fragments, depth, the depth test, the decode.
    OpenGL (:mod:`raster.bench.gl`): the same triangles, uploaded once as clip-space
    vertices (w = camera z) outside the timing; timed are clearing the integer id + 24-bit
    depth framebuffer, one draw with the depth test, and reading back the ids and the
    depth (the read waits for the draw to finish).
The two are timed in turn (:func:`raster.bench.timing.interleaved`); the median is
reported, with triangles/s and fragments/s (fragments: pixel centres covered, summed
over the triangles, by the Z-buffer's fill rule) and the ratio NumPy / OpenGL of the
medians and the paired ratio. The agreement column is the fraction of pixels where both
choose the same triangle (they differ only where their depth precision or edge rules differ).

Other hidden-surface methods (``methods``) are timed by their
``visible_triangles(scene, geometry)`` on the same prepared geometry and by a whole
``raster.render(scene, hsr=method)``, each as a ratio to the Z-buffer's in the same run.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..hsr import zbuffer
from .gl import clip_coordinates, started_peer, time_against
from .table import columns, heading
from .timing import ratios, time_call

_VERTEX_SHADER = """#version 330
in vec4 in_position;
void main() { gl_Position = in_position; }
"""
_FRAGMENT_SHADER = """#version 330
layout(location = 0) out int triangle;
void main() { triangle = gl_PrimitiveID + 1; }
"""

GL_TIMED = ("clear the R32I id and 24-bit depth framebuffer, one draw of all triangles with the depth "
            "test (GL_LESS: the first drawn, lowest index, wins a tie), glFinish, read back ids and depth "
            "(triangles uploaded once, before timing); Mesa llvmpipe, LP_NUM_THREADS=0 (one thread)")
NUMPY_TIMED = ("raster.zbuffer.resolve_depth(xy, depth, W, H): prepared image-space triangles to (H, W) "
               "int64 ids and float64 camera-z depth buffer (spans, fragments, depth test, decode)")


def gl_setup(ctx, data):
    """The visibility peer's one draw ("ids") of the clip-space triangles, no colour attachment."""
    program = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
    vao = ctx.vertex_array(program, [(ctx.buffer(data["clip"].tobytes()), "4f", "in_position")])
    return {"ids": vao}, False


def bench_workload(workload, repeats, gl_note, folder, results):
    """Time one workload, NumPy and GL runs interleaved; returns its row and the GL note."""
    width, height = workload.size
    clip = clip_coordinates(workload.xy, workload.depth, width, height)

    def resolve():
        return zbuffer.resolve_depth(workload.xy, workload.depth, width, height)

    with started_peer(workload.name, "raster.bench.visibility:gl_setup", {"clip": clip}, workload.size, folder,
                      gl_note) as (peer, gl_note):
        if peer is not None:
            results["gl"] = peer.info
        run = time_against(peer, "ids", resolve, repeats)
    gl_note = run.failure or gl_note
    median, numpy_times = run.median, run.times
    row = {"workload": workload.name, "description": workload.description, "width": width, "height": height,
           "triangles": len(workload.xy), "fragments": workload.fragments, "median_s": median,
           "times_s": numpy_times, "triangles_per_s": len(workload.xy) / median,
           "fragments_per_s": workload.fragments / median,
           "zbuffer": zbuffer.visible_triangles(workload.scene, workload.geometry)[1]}
    if run.gl_times:
        row.update(ratios(numpy_times, run.gl_times),
                   gl_agreement=float(np.mean(run.gl_result["ids"] == run.result[0])))
    return row, gl_note


def bench_methods(workload, methods, repeats):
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
    lines = heading("raster bench: Z-buffer visibility (ids + depth)", "NumPy", results["numpy_timed"], results)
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
    lines += ["", *columns(table)]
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
        lines += columns(table, left=(0, 1, 7))
    return "\n".join(lines) + "\n"
