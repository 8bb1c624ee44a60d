"""The ``validation`` command line: ``validation compare``, ``validation stability`` and
``validation variant``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from raster.errors import SceneError


def build_parser() -> argparse.ArgumentParser:
    from raster.cli import parse_size
    from raster.hsr import METHODS
    from raster.shading import SHADING
    from raster.shadows import SHADOWS

    parser = argparse.ArgumentParser(prog="validation", description="Check the raster renderer against Mitsuba 3.")
    sub = parser.add_subparsers(dest="command", required=True)
    compare = sub.add_parser("compare", help="compare the raster with Mitsuba on a scene and write a report",
                             description="Render a scene with the raster and with Mitsuba (textbook plugins at the "
                             "exact pixel centres), compare visibility, shadow regions, falloff and radiance, and "
                             "optionally write an HTML report.")
    compare.add_argument("scene", help="scene file (TOML; the format: docs/scenes.md in the repository)")
    compare.add_argument("--hsr", default="zbuffer", choices=list(METHODS) + ["auto"],
                         help="raster hidden-surface method (default zbuffer; auto: the cheapest exact one)")
    compare.add_argument("--shading", default="phong", choices=list(SHADING) + ["auto"],
                         help="raster shading mode (default phong, which Mitsuba's interpolated normals reproduce)")
    compare.add_argument("--shadows", default="none", choices=list(SHADOWS),
                         help="raster shadow method (default none); with shadows the shadow regions are compared "
                         "and the radiance against Mitsuba's shadowed reference")
    compare.add_argument("--size", type=parse_size, metavar="WxH", help="image size, overriding the scene's")
    compare.add_argument("--report", metavar="DIR", help="write the report here: index.html, its PNG images, the "
                         "raster's and Mitsuba's EXRs and metrics.json")
    compare.add_argument("--exposure", type=float, default=0.0, help="preview exposure in stops (default 0)")
    compare.add_argument("--check", action="store_true", help="exit with status 1 when a threshold is missed")
    compare.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    compare.add_argument("--physical", action="store_true",
                         help="also measure how far the textbook is from a physically based reference (Mitsuba's "
                         "path tracer with energy-conserving twins of every term): the model gap, the indirect gap, "
                         "the fitted ambient and the shadows")
    compare.add_argument("--physical-spp", type=int, metavar="N",
                         help="samples per pixel of each of the physical reference's parts, a square k*k "
                         "(default 144; 8 parts)")
    compare.add_argument("--physical-seed", type=int, metavar="S", help="seed of the physical reference (default 0)")
    compare.add_argument("--figure", metavar="PNG", help="with --physical: write a small figure of the gap here")
    stability = sub.add_parser("stability", help="measure where each method fails and write the stability report",
                               description="Render the scenes made to break each method (coplanar faces, "
                               "interpenetrating polygons, slivers, the near plane, a light touching a surface, "
                               "shadow-map bias, Gouraud shading, A-buffer depth complexity, Warnock's "
                               "subdivision, back-face detection alone, the eye inside a closed object), measure "
                               "each failure and write an offline HTML report with a figure per case and "
                               "stability.json.")
    stability.add_argument("--report", metavar="DIR", required=True, help="write index.html, the figures and "
                           "stability.json here")
    stability.add_argument("--quick", action="store_true", help="small images (the tests' sizes) and short sweeps")
    stability.add_argument("--cases", type=_names, metavar="A,B,...", help="only these cases (default all: "
                           f"{', '.join(_case_names())})")
    sub.add_parser("variant", help="say which Mitsuba variant would be used, and why")
    return parser


def _case_names():
    from .stability import CASES

    return list(CASES)


def _names(text):
    return [name.strip() for name in text.split(",") if name.strip()]


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "variant":
            from .variant import choose_variant

            print(choose_variant())
            return 0
        if args.command == "stability":
            return _stability(args)
        return _compare(args)
    except SceneError as exc:
        print(f"validation: error: {exc}", file=sys.stderr)
        return 2


def _compare(args) -> int:
    from raster import load_scene

    from .cache import ReferenceCache
    from .compare import compare
    from .report import write_report

    scene = load_scene(args.scene)
    if args.size:
        scene = scene.with_size(args.size)
    if not args.physical and (args.figure or args.physical_spp is not None or args.physical_seed is not None):
        raise SceneError("--figure, --physical-spp and --physical-seed need --physical")
    gap = False
    if args.physical:
        gap = {k: v for k, v in (("spp", args.physical_spp), ("seed", args.physical_seed)) if v is not None} or True
    progress = (lambda line: None) if args.quiet else Progress()
    result = compare(scene, hsr=args.hsr, shading=args.shading, shadows=args.shadows, cache=ReferenceCache(),
                     physical_gap=gap, progress=progress)
    if args.report:
        index = write_report(result, args.report, title=Path(args.scene).stem, exposure=args.exposure,
                             progress=progress)
    progress("done")
    for name, value in result.table():
        print(f"{name}: {value}")
    if args.report:
        print(f"report -> {index}")
    if args.figure:
        from .physical import write_figure

        print(f"figure -> {write_figure(result.gap, args.figure)}")
    return 1 if args.check and result.failures() else 0


class Progress:
    """Progress lines on standard error, each with the seconds since the start."""

    def __init__(self):
        self.start = time.perf_counter()

    def __call__(self, line: str):
        print(f"validation: {time.perf_counter() - self.start:5.1f} s  {line}", file=sys.stderr, flush=True)


def _stability(args) -> int:
    from .cache import ReferenceCache
    from .stability import measure
    from .stability_report import write_report
    from .variant import chosen

    cases = measure(args.cases, quick=args.quick, cache=ReferenceCache())
    for case in cases:
        print(f"{case.key}: {case.title} ({case.scene})")
    index = write_report(cases, args.report, variant=chosen().variant, quick=args.quick)
    print(f"report -> {index}")
    return 0
