"""The ``validation`` command line: ``validation compare``, ``validation stability``,
``validation chart`` and ``validation variant``."""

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
    compare.add_argument("--shadows", default="none", choices=list(SHADOWS) + ["auto"],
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
    _chart_parser(sub)
    sub.add_parser("variant", help="say which Mitsuba variant would be used, and why")
    return parser


def _case_names():
    from .stability import CASES

    return list(CASES)


def _names(text):
    return [name.strip() for name in text.split(",") if name.strip()]
def _chart_parser(sub):
    from .chart import LADDER, TRUTH_K, TRUTH_M, WIDTH

    chart = sub.add_parser("chart", help="chart speed against accuracy: every method and option, and Mitsuba",
                           description="Render every configuration that applies to each scene (hidden-surface "
                           "methods, shading modes, shadow maps and volumes, the A-buffer's anti-aliasing, area-light "
                           "sample counts) and Mitsuba at a ladder of sample counts, time each and measure its error "
                           "against Mitsuba's converged pixel-area average; write one chart per scene (PNG, SVG), "
                           "chart.json, truth.json and index.html. Scenes with transparent materials are left out "
                           "(no truth to chart them against).")
    chart.add_argument("scenes", nargs="+", help="scene files (TOML)")
    chart.add_argument("--out", required=True, metavar="DIR", help="output folder")
    chart.add_argument("--width", type=int, default=WIDTH,
                       help=f"render each scene at most this many pixels wide (default {WIDTH})")
    chart.add_argument("--truth-k", type=int, default=TRUTH_K,
                       help=f"the truth's k x k samples per pixel (default {TRUTH_K})")
    chart.add_argument("--truth-m", type=int, default=TRUTH_M,
                       help=f"the truth's m x m area-light samples per camera sample (default {TRUTH_M})")
    chart.add_argument("--ladder", default=",".join(map(str, LADDER)),
                       help=f"Mitsuba's samples per pixel, comma-separated (default {','.join(map(str, LADDER))})")
    chart.add_argument("--workers", type=int, help="processes of the local pool (default: this machine's processors)")
    chart.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the sweep on the Dask cluster of this scheduler (needs the 'dask' extra)")
    chart.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "variant":
            from .variant import choose_variant

            print(choose_variant())
            return 0
        if args.command == "stability":
            return _stability(args)
        if args.command == "chart":
            return _chart(args)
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


def _chart(args) -> int:
    from .chart import chart, pareto, raster_points

    try:
        ladder = [int(x) for x in args.ladder.split(",")]
    except ValueError:
        raise SceneError(f"chart --ladder: expected comma-separated sample counts, got {args.ladder!r}") from None
    result = chart(args.scenes, args.out, width=args.width, truth_k=args.truth_k, truth_m=args.truth_m, ladder=ladder,
                   workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    for name, truth in result["truths"].items():
        points = [p for p in result["points"] if p["scene"] == name]
        planned = next(p for p in points if p["planned"])
        front, own = pareto(points), pareto(raster_points(points))
        print(f"{name}: {len(points)} points, {len(front)} on the front, {len(own)} on the raster's; "
              f"planned {planned['label']}: "
              f"{planned['seconds']:.4f} s, error {planned['error']:.3g}; truth seeds agree to "
              f"{truth['seed_agreement']['error']:.2g}")
    for name, why in result["skipped"].items():
        print(f"{name}: left out ({why})")
    print(f"chart -> {Path(args.out) / 'index.html'}")
    return 0
