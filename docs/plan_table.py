"""Print the README's table of the planner's choices for every shipped scene.

    python docs/plan_table.py            # from the repository's root

``tests/test_plan.py`` checks that the README holds exactly this table.
"""

from __future__ import annotations

import glob
from pathlib import Path

import raster


def rows(pattern: str = "scenes/*.toml") -> list[str]:
    """The table's lines: a header, then one row per scene file, in name order."""
    out = ["| scene | hsr | shading | shadows | area samples | why (shading; shadows) |", "|---|---|---|---|---|---|"]
    for path in sorted(glob.glob(pattern)):
        p = raster.plan(raster.load_scene(path))
        samples = "" if p.samples is None else f"{p.samples} x {p.samples}"
        why = f"{p.why['shading']}; {p.why['shadows']}".replace("|", "/")
        out.append(f"| {Path(path).stem} | {p.hsr} | {p.shading} | {p.shadows} | {samples} | {why} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows()))
