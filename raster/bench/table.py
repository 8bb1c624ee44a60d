"""Text tables and the JSON file of the benchmarks."""

from __future__ import annotations

import json
from pathlib import Path

from ..files import write_atomically


def heading(title, side, timed, results, gl_lines=()) -> list[str]:
    """A report's first lines: what ran, what ``side`` and OpenGL time, the renderer (and
    ``gl_lines``) or why OpenGL did not run."""
    lines = [f"{title}; median of {results['repeats']} timed runs after a warm-up, {side} and OpenGL runs "
             f"interleaved on processor {results['cpu']}", f"  {side + ' timed:':<13} {timed}"]
    if results["gl"]:
        lines += [f"  OpenGL timed: {results['gl_timed']}", f"  OpenGL renderer: {results['gl']['renderer']}",
                  *gl_lines]
    if results["gl_note"]:
        lines.append(f"  OpenGL: {results['gl_note']}")
    return lines


def columns(table, left=(0,)) -> list[str]:
    """Rows of cells as text lines: the columns in ``left`` left-aligned, the others right-aligned."""
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return ["  ".join(cell.ljust(w) if i in left else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths)))
            .rstrip() for row in table]


def write_json(path, results) -> Path:
    """Write ``results`` as indented JSON to ``path``, atomically."""
    return write_atomically(path, lambda tmp: Path(tmp).write_text(json.dumps(results, indent=2) + "\n"), ".json")
