"""``raster bench``: the renderer's speed against OpenGL on standard workloads.

Two benchmarks, each with an OpenGL peer (Mesa llvmpipe in one thread, :mod:`.gl`):

- visibility (:mod:`.visibility`, the default): the Z-buffer's ids and depth from prepared
  image-space triangles on W1-W4, and optionally the other hidden-surface methods;
- whole frames (:mod:`.frame`, ``frame=True``): ``raster.render`` in each shading mode on
  the lit workloads W1-lit and W2-lit against the same model in GLSL, the raster's peak
  memory per frame and its frame-time exponent in the pixel count.

Workloads: :mod:`.workloads`. Both sides run on the same processor (the benchmark pins
itself, and so its peer, to one); each side is warmed up, then the two are timed in turn
(:mod:`.timing`).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from ..errors import SceneError
from ..shading import SHADING_MODES
from . import frame as frames
from . import visibility
from .gl import gl_available
from .table import write_json
from .workloads import FRAME_WORKLOADS, WORKLOADS, Workload, build_workload


def run_bench(workloads=None, repeats=11, methods=("zbuffer",), use_gl=True, *, frame=False, shading=None,
              exponent=True, shadows=True, json_path=None, scale=1.0, out=None) -> int:
    """Run a benchmark and print its table; returns the exit code.

    Parameters
    ----------
    workloads : names from ``WORKLOADS`` (default all), or with ``frame`` from
        ``FRAME_WORKLOADS`` (default both).
    repeats : timed runs per workload and side, after the warm-up (see ``warm_up``).
    methods : hidden-surface methods (``raster.METHODS``) to time, by their
        ``visible_triangles`` and by a whole ``raster.render``, as ratios to the Z-buffer's;
        "zbuffer" alone skips that table. Not with ``frame``.
    use_gl : time the OpenGL peer where moderngl with EGL works.
    frame : the whole-frame benchmark instead of the visibility one.
    shading : with ``frame``, the shading modes to time (default all of ``raster.shading.SHADING_MODES``).
    exponent : with ``frame``, also fit the frame-time exponent (W1-lit, Phong, four sizes).
    shadows : with ``frame``, also time shadow maps and volumes against no shadows, and an
        area light's cost per sample.
    json_path : also write the results there as JSON (atomically).
    scale : image sizes (W3's triangle count by its square, the sphere's segments) times this (tests).
    out : text stream for the table (default stdout).
    """
    from ..hsr import METHODS

    out = out or sys.stdout
    names = FRAME_WORKLOADS if frame else WORKLOADS
    workloads = list(names if workloads is None else workloads)
    methods, shading = list(methods), list(SHADING_MODES if shading is None else shading)
    bad = [w for w in workloads if w not in names]
    if bad or not workloads:
        which = "bench --frame workloads" if frame else "bench workloads"
        raise SceneError(f"{which}: expected names from {', '.join(names)}, got {bad or 'none'}")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise SceneError(f"bench methods: expected names from {', '.join(METHODS)}, got {', '.join(bad)}")
    bad = [m for m in shading if m not in SHADING_MODES]
    if bad or not shading:
        raise SceneError(f"bench shading: expected names from {', '.join(SHADING_MODES)}, got {bad or 'none'}")
    if frame and methods != ["zbuffer"]:
        raise SceneError("bench methods: compare hidden-surface methods in the visibility benchmark, not with frame")
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise SceneError(f"bench repeats: expected a positive integer, got {repeats!r}")
    if not (isinstance(scale, (int, float)) and 0 < scale <= 1):
        raise SceneError(f"bench scale: expected a number in (0, 1], got {scale!r}")
    if json_path is not None and not Path(json_path).parent.is_dir():
        raise SceneError(f"bench json: folder {Path(json_path).parent} does not exist")

    gl_note = gl_available() if use_gl else "not run (--no-gl)"
    pin = hasattr(os, "sched_setaffinity")
    cpus = os.sched_getaffinity(0) if pin else {0}
    try:
        if pin:
            os.sched_setaffinity(0, {min(cpus)})    # both sides on one processor (the peer inherits it)
        with tempfile.TemporaryDirectory() as folder:
            if frame:
                results = frames.run_frames(workloads, shading, repeats, gl_note, folder, scale, exponent, shadows)
            else:
                results = _visibility(workloads, methods, repeats, gl_note, folder, scale)
    finally:
        if pin:
            os.sched_setaffinity(0, cpus)
    results["cpu"] = min(cpus) if pin else None
    out.write(frames.format_frames(results) if frame else visibility.format_results(results))
    if json_path is not None:
        write_json(json_path, results)
    return 0


def _visibility(workloads, methods, repeats, gl_note, folder, scale) -> dict:
    results = {"benchmark": "visibility", "repeats": repeats, "numpy_timed": visibility.NUMPY_TIMED,
               "gl_timed": visibility.GL_TIMED, "gl": None, "workloads": [], "methods": []}
    for name in workloads:
        workload = build_workload(name, scale)
        row, gl_note = visibility.bench_workload(workload, repeats, gl_note, folder, results)
        results["workloads"].append(row)
        others = [m for m in methods if m != "zbuffer"]
        if others:
            results["methods"] += visibility.bench_methods(workload, others, repeats)
    results["gl_note"] = gl_note
    return results


__all__ = ["FRAME_WORKLOADS", "WORKLOADS", "Workload", "build_workload", "run_bench"]
