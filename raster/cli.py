"""The ``raster`` command line: ``raster render`` and ``raster bench``.

:func:`parse_size` is shared with the ``validation`` command line.
"""

from __future__ import annotations

import argparse
import sys
import time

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
    from .shading import SHADING
    from .shadows import SHADOWS

    parser = argparse.ArgumentParser(prog="raster", description="Classic hidden-surface and illumination "
                                     "methods in NumPy; writes linear OpenEXR.")
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="render a scene file to EXR",
                            description="Render a TOML scene file to a linear OpenEXR image "
                            "(channels R, G, B, Z = distance from the eye, object_id).")
    render.add_argument("scene", help="scene file (TOML; the format: docs/scenes.md in the repository)")
    render.add_argument("-o", "--output", required=True, help="output EXR path (written atomically)")
    render.add_argument("--hsr", default="zbuffer", choices=list(METHODS) + ["auto"],
                        help="hidden-surface method (default: zbuffer); 'backface' is only exact for one "
                        "closed convex object and refuses other scenes; 'abuffer' anti-aliases and renders "
                        "transparency; 'auto' takes the cheapest method exact for the scene and says why")
    render.add_argument("--shading", default="phong", choices=list(SHADING) + ["auto"],
                        help="flat: one evaluation per polygon; gouraud: vertex intensities interpolated; "
                        "phong: normals interpolated, model per pixel (default); 'auto': the cheapest exact")
    render.add_argument("--shadows", default="none", choices=list(SHADOWS) + ["auto"],
                        help="none (default); map: shadow maps; volume: Crow's shadow volumes, exact for polygons; "
                        "'auto': none where no occluder can shadow a visible point, else the cheapest exact")
    render.add_argument("--size", type=parse_size, metavar="WxH",
                        help="image size in pixels, overriding the scene's camera size")
    render.add_argument("--preview", metavar="PNG", help="also write an sRGB PNG preview")
    render.add_argument("--exposure", type=float, default=0.0, help="preview exposure in stops (default 0)")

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
        return _bench(args)
    except SceneError as exc:
        print(f"raster: error: {exc}", file=sys.stderr)
        return 2


def _bench(args) -> int:
    from .bench import run_bench

    if not args.frame:
        for flag, given in (("--shading", args.shading is not None), ("--no-exponent", args.no_exponent)):
            if given:
                raise SceneError(f"bench {flag}: applies with --frame only")

    def names(text):
        return None if text is None else text.split(",")

    return run_bench(workloads=names(args.workloads), repeats=args.repeats, methods=names(args.methods),
                     use_gl=not args.no_gl, frame=args.frame, shading=names(args.shading),
                     exponent=not args.no_exponent, json_path=args.json, scale=args.scale)


def _render(args) -> int:
    from .output.exr import write_exr
    from .loader import load_scene
    from .output.preview import write_png
    from .render import render

    scene = load_scene(args.scene)
    if args.size:
        scene = scene.with_size(args.size)
    start = time.perf_counter()
    img = render(scene, hsr=args.hsr, shading=args.shading, shadows=args.shadows)
    elapsed = time.perf_counter() - start
    write_exr(args.output, img)
    w, h = img.size
    print(f"{args.scene}: {w}x{h}, hsr={img.stats['hsr']}, shading={img.stats['shading']}, "
          f"shadows={img.stats['shadows']}, {elapsed:.3f} s "
          f"-> {args.output}")
    if "choice" in img.stats:
        print(f"auto: {img.stats['choice']}")
    if args.preview:
        write_png(args.preview, img.rgb, args.exposure)
        print(f"preview -> {args.preview}")
    return 0
