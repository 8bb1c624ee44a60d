"""The mutation check: small deliberate bugs, one at a time, in a copy of the source; the
default test suite run on each; which tests caught it.

    .venv/bin/python tests/mutants/run.py [--only NAME ...] [--json PATH] [--keep]

Not part of the test suite (it runs the whole suite once per mutant plus once unchanged,
about a minute each). A mutant no test catches is reported as escaped; the raster-side
ones are each meant to be caught (see the test named in ``MUTANTS``' notes).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COPIED = ("raster", "validation", "tests", "scenes", "docs", "README.md", "pyproject.toml")


@dataclass(frozen=True)
class Mutant:
    name: str
    side: str            # "raster" or "validation": whose code the bug is in
    path: str
    old: str
    new: str
    what: str


MUTANTS = [
    Mutant("fill-rule-left-open-right-closed", "raster", "raster/hsr/rasterize.py",
           "    x -= 0.5\n    np.ceil(x, out=x)\n",
           "    x -= 0.5\n    np.floor(x, out=x)\n    x += 1\n",
           "first_centre takes the first centre strictly after x: spans open on the left (and top), "
           "closed on the right (and bottom)"),
    Mutant("flat-two-sided-flip-dropped", "raster", "raster/shading/modes.py",
           "normal = np.where(np.einsum(\"ij,ij->i\", normal, frame.eye - centroid)[:, None] < 0, -normal, normal)",
           "normal = normal",
           "flat shading lights a two-sided polygon seen from behind with its front normal"),
    Mutant("phong-two-sided-flip-dropped", "raster", "raster/geometry.py",
           "normals[g.backfacing[g.source]] *= -1",
           "normals[g.backfacing[g.source]] *= 1",
           "the interpolated normal (Phong shading, the normal AOV) is not turned towards the eye on back faces"),
    Mutant("gouraud-two-sided-flip-dropped", "raster", "raster/shading/modes.py",
           "flip = np.where(geometry.backfacing[g], -1.0, 1.0)[:, None, None]",
           "flip = np.ones(len(g))[:, None, None]",
           "Gouraud's vertex intensities on back faces are lit with the front normals"),
    Mutant("attenuation-clamp-dropped", "raster", "raster/lights/attenuation.py",
           "return np.minimum(1, 1 / (a0 + a1 * d + a2 * d * d))",
           "return 1 / (a0 + a1 * d + a2 * d * d)",
           "the quadratic attenuation is not clamped to 1: min(1, 1/q(d)) becomes 1/q(d)"),
    Mutant("validation-thresholds-doubled", "validation", "validation/compare.py",
           "THRESHOLDS = {\n",
           "THRESHOLDS = {k: (1 - 2 * (1 - v)) if k.endswith('_agreement') else 2 * v for k, v in {\n",
           "every threshold of validation.THRESHOLDS twice as loose (an agreement's allowed disagreement doubled)"),
    Mutant("validation-edge-tie-500x", "validation", "validation/metrics.py",
           "EDGE_TIE_PIXELS = 1e-3", "EDGE_TIE_PIXELS = 0.5",
           "an edge tie is any pixel centre within half a pixel of an edge (500 times the radius)"),
]


def _patched_thresholds(text):
    """The thresholds mutant closes its dict comprehension where the dict ends."""
    start = text.index("THRESHOLDS = {k:")
    end = text.index("\n}\n", start)
    return text[:end] + "\n}.items()}\n" + text[end + 3:]


def copy_tree(target: Path):
    for name in COPIED:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, target / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "mutants"))
        else:
            shutil.copy2(source, target / name)


def apply(mutant: Mutant, tree: Path):
    path = tree / mutant.path
    text = path.read_text()
    count = text.count(mutant.old)
    if count != 1:
        raise SystemExit(f"mutant {mutant.name}: expected the text once in {mutant.path}, found it {count} times")
    text = text.replace(mutant.old, mutant.new)
    if mutant.name == "validation-thresholds-doubled":
        text = _patched_thresholds(text)
    path.write_text(text)


def run_suite(tree: Path, extra) -> tuple[int, list[str], str, float]:
    """(exit code, failed test ids, summary line, seconds) of the default suite in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    where = subprocess.run([sys.executable, "-c", "import raster, validation; print(raster.__file__); "
                            "print(validation.__file__)"], cwd=tree, env=env, capture_output=True, text=True,
                           check=True).stdout.split()
    if not all(Path(p).is_relative_to(tree) for p in where):
        raise SystemExit(f"the copy is not the code imported: {where}")
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--tb=no", "-rf",
                          *extra], cwd=tree, env=env, capture_output=True, text=True)
    failed = sorted(set(re.findall(r"^FAILED (\S+)", out.stdout, flags=re.M)))
    summary = (out.stdout.strip().splitlines() or [""])[-1]
    return out.returncode, failed, summary, time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="mutant names to run (default: all)")
    parser.add_argument("--json", help="also write the report as JSON")
    parser.add_argument("--keep", action="store_true", help="keep the mutated copies (their paths are printed)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the run of the unchanged copy")
    parser.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    report, known = [], set()
    for mutant in ([None] if not args.no_baseline else []) + chosen:
        tree = Path(tempfile.mkdtemp(prefix=f"mutant-{mutant.name if mutant else 'baseline'}-"))
        copy_tree(tree)
        if mutant:
            apply(mutant, tree)
        code, failed, summary, seconds = run_suite(tree, args.pytest_args)
        name = mutant.name if mutant else "baseline (no mutation)"
        if not mutant:
            known = set(failed)                 # failing without a mutation: not evidence of a catch
        failed = [test for test in failed if test not in known] if mutant else failed
        entry = {"mutant": name, "side": mutant.side if mutant else "", "what": mutant.what if mutant else "",
                 "caught": bool(failed), "failed": failed, "summary": summary, "seconds": round(seconds, 1)}
        report.append(entry)
        verdict = ("caught" if entry["caught"] else "ESCAPED") if mutant else ("passes" if not failed else "FAILS")
        print(f"{name} [{entry['side'] or '-'}]: {verdict} - {summary} ({seconds:.0f} s)", flush=True)
        for test in failed:
            print(f"    {test}", flush=True)
        if args.keep:
            print(f"    copy kept in {tree}")
        else:
            shutil.rmtree(tree, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    baseline = [e for e in report if not e["side"] and e["failed"]]
    return 1 if baseline else 0


if __name__ == "__main__":
    sys.exit(main())
