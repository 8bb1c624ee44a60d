"""The ``raster`` command line: ``raster render``, ``raster export`` and ``raster bench``.

:func:`parse_size` is shared with the ``validation`` command line.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings

from .errors import SceneError


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' to (W, H)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 512x512, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected positive sizes, got {text!r}")
    return w, h


def build_parser() -> argparse.ArgumentParser:
    from .hsr import METHODS
    from .output.preview import MAX_STOPS
    from .shading import SHADING
    from .shadows import SHADOWS

    parser = argparse.ArgumentParser(prog="raster", description="Classic hidden-surface and illumination "
                                     "methods in NumPy; writes linear OpenEXR.")
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="render a scene file to EXR",
                            description="Render a TOML scene file to a linear OpenEXR image "
                            "(channels R, G, B, Z = distance from the eye, object_id).")
    render.add_argument("scene", help="scene file (TOML; the format: docs/scenes.md in the repository)")
    render.add_argument("-o", "--output", required=True,
                        help="output path ending in .exr (checked before rendering, written atomically)")
    render.add_argument("--hsr", default="auto", choices=list(METHODS) + ["auto"],
                        help="hidden-surface method; 'auto' (default) takes the cheapest method exact for the "
                        "scene and prints why (the A-buffer for transparency, back-face detection alone for one "
                        "closed convex object, else the Z-buffer); 'backface' refuses other scenes; 'abuffer' "
                        "anti-aliases and renders transparency")
    render.add_argument("--shading", default="phong", choices=list(SHADING) + ["auto"],
                        help="flat: one evaluation per polygon; gouraud: vertex intensities interpolated; "
                        "phong: normals interpolated, model per pixel (default); 'auto': the cheapest exact")
    render.add_argument("--shadows", default="none", choices=list(SHADOWS) + ["auto"],
                        help="none (default); map: Williams' shadow maps (depth from each light); volume: Crow's "
                        "shadow volumes, exact for polygons; 'auto': none where no occluder can shadow a visible "
                        "point, else the cheapest exact")
    render.add_argument("--size", type=parse_size, metavar="WxH",
                        help="image size in pixels, overriding the scene's camera size")
    render.add_argument("--preview", metavar="PNG", help="also write an sRGB PNG preview (a path ending in .png)")
    render.add_argument("--exposure", default="0", metavar="STOPS",
                        help=f"preview exposure in stops, a finite number in [-{MAX_STOPS}, {MAX_STOPS}] (default 0)")
    render.add_argument("--memory-budget", metavar="SIZE",
                        help="refuse, before allocating, scenes and renders estimated to need more memory than "
                        "this, e.g. 16G or 512M (default 8G)")

    export = sub.add_parser("export", help="write a scene as a Mitsuba 3 XML scene (Mitsuba's own plugins)",
                            description="Write a TOML scene file as a Mitsuba 3 XML scene of Mitsuba's own plugins, "
                            "its meshes as PLY files in a folder beside it (scene.xml: scene_meshes/; "
                            "raster.write_mitsuba_xml; the mapping: docs/scenes.md). What has no built-in "
                            "counterpart is printed as a warning and written at the top of the file. Load it with "
                            "mi.load_file(OUT, optimize=False) to keep one shape per object, named as the object.")
    export.add_argument("scene", help="scene file (TOML)")
    export.add_argument("-o", "--output", required=True, help="output path ending in .xml (written atomically)")
    export.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64; k*k for stratified, grid)")
    export.add_argument("--integrator", default="path", choices=["path", "direct"], help="default: path")
    export.add_argument("--max-depth", type=int, help="path length of the path integrator (default -1: unbounded)")
    export.add_argument("--sampler", default="independent", choices=["independent", "stratified", "grid"],
                        help="independent (default), stratified (k x k jittered) or grid (k x k cell centres; at "
                        "--spp 1 the raster's pixel centres)")
    export.add_argument("--size", type=parse_size, metavar="WxH", help="image size, overriding the scene's camera")

    bench = sub.add_parser("bench", help="time Z-buffer visibility, or whole frames, against OpenGL",
                           description="Benchmark Z-buffer visibility on workloads W1-W4 or, with --frame, whole "
                           "raster.render frames in each shading mode on the lit workloads W1-lit and W2-lit "
                           "(median of repeats after a warm-up) and, where moderngl with EGL is installed, OpenGL on "
                           "llvmpipe with one thread in the same run, printing the ratio.")
    bench.add_argument("--frame", action="store_true",
                       help="time whole lit frames (raster.render against the same model in GLSL), with the "
                       "raster's peak memory per frame and its frame-time exponent in the pixel count")
    bench.add_argument("--workloads", help="comma-separated subset of W1,W2,W3,W4 (default all); with --frame of "
                       "W1-lit,W2-lit (default both)")
    bench.add_argument("--shading", help="with --frame: comma-separated subset of flat,gouraud,phong (default all)")
    bench.add_argument("--no-exponent", action="store_true",
                       help="with --frame: skip the frame-time exponent (W1-lit, Phong, 256x256 to 2048x2048)")
    bench.add_argument("--no-shadows", action="store_true",
                       help="with --frame: skip the cost of shadow maps and volumes and of an area light's samples")
    bench.add_argument("--repeats", type=int, default=11,
                       help="timed runs per workload and side, NumPy and OpenGL interleaved (default 11)")
    bench.add_argument("--methods", default="zbuffer",
                       help="comma-separated hidden-surface methods to time against the Z-buffer (not with --frame)")
    bench.add_argument("--no-gl", action="store_true", help="skip the OpenGL (llvmpipe) peer")
    bench.add_argument("--json", metavar="PATH", help="also write the results as JSON (written atomically)")
    bench.add_argument("--scale", type=float, default=1.0,
                       help="image sizes times this, in (0, 1] (W3's triangle count by its square, the sphere's "
                       "segments by it); default 1")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "export":
            return _export(args)
        return _bench(args)
    except SceneError as exc:
        print(f"raster: error: {exc}", file=sys.stderr)
        return 2


def _export(args) -> int:
    """``raster export``: the scene as Mitsuba 3 XML; each gap a warning line on stderr."""
    from .loader import load_scene
    from .output.mitsuba import MitsubaGapWarning, write_mitsuba_xml

    scene = load_scene(args.scene)
    if args.size:
        scene = scene.with_size(args.size)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MitsubaGapWarning)
        try:
            path = write_mitsuba_xml(args.output, scene, spp=args.spp, integrator=args.integrator,
                                     max_depth=args.max_depth, sampler=args.sampler)
        except SceneError as exc:
            raise SceneError(f"{args.scene}: {exc}") from None
    for warning in caught:
        print(f"raster: warning: {args.scene}: {warning.message}", file=sys.stderr)
    print(f"{args.scene}: Mitsuba 3 scene, {len(scene.objects)} shapes, {len(caught)} gaps -> {path}")
    return 0


def _bench(args) -> int:
    from .bench import run_bench

    if not args.frame:
        for flag, given in (("--shading", args.shading is not None), ("--no-exponent", args.no_exponent),
                            ("--no-shadows", args.no_shadows)):
            if given:
                raise SceneError(f"bench {flag}: applies with --frame only")

    def names(text):
        return None if text is None else text.split(",")

    return run_bench(workloads=names(args.workloads), repeats=args.repeats, methods=names(args.methods),
                     use_gl=not args.no_gl, frame=args.frame, shading=names(args.shading),
                     exponent=not args.no_exponent, shadows=not args.no_shadows, json_path=args.json,
                     scale=args.scale)


def _render(args) -> int:
    """``raster render``: every expected failure (the scene, the outputs, the memory budget)
    is one line on stderr and exit status 2, found before anything is written."""
    try:
        return _render_checked(args)
    except MemoryError:
        print(f"raster: error: {args.scene}: out of memory while rendering (the estimate was within the memory "
              f"budget; give a smaller --memory-budget or --size)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("raster: interrupted; nothing was written", file=sys.stderr)
        return 130


def _render_checked(args) -> int:
    from .budget import parse
    from .files import check_target, write_all_atomically
    from .loader import load_scene
    from .output.exr import exr_job
    from .output.preview import MAX_STOPS, png_job
    from .render import render

    try:
        exposure = float(args.exposure)
    except ValueError:
        exposure = math.nan
    if not abs(exposure) <= MAX_STOPS:
        raise SceneError(f"--exposure: expected a finite number of stops in [-{MAX_STOPS}, {MAX_STOPS}], "
                         f"got {args.exposure!r}")
    budget = None if args.memory_budget is None else parse(args.memory_budget, "--memory-budget")
    check_target(args.output, ".exr")
    if args.preview:
        check_target(args.preview, ".png")
    scene = load_scene(args.scene, memory_budget=budget)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = time.perf_counter()
        try:
            if args.size:
                scene = scene.with_size(args.size)
            img = render(scene, hsr=args.hsr, shading=args.shading, shadows=args.shadows, memory_budget=budget)
            elapsed = time.perf_counter() - start
            jobs = [exr_job(args.output, img)] + ([png_job(args.preview, img, exposure)] if args.preview else [])
        except SceneError as exc:
            raise SceneError(f"{args.scene}: {exc}") from None
    for warning in caught:
        if issubclass(warning.category, UserWarning):          # the renderer's own, not NumPy's
            print(f"raster: warning: {args.scene}: {warning.message}", file=sys.stderr)
    write_all_atomically(jobs)
    w, h = img.size
    print(f"{args.scene}: {w}x{h}, hsr={img.stats['hsr']}, shading={img.stats['shading']}, "
          f"shadows={img.stats['shadows']}, {elapsed:.3f} s "
          f"-> {args.output}")
    if "choice" in img.stats:
        print(f"auto: {img.stats['choice']}")
    if args.preview:
        print(f"preview -> {args.preview}")
    return 0
