"""``assert_matches_mitsuba``: the comparison as a test assertion.

On failure it raises :class:`MitsubaMismatch` (an ``AssertionError``) whose message lists
every failed metric with its value and its threshold, names the objects and colour
channels where the radiance is furthest off and the objects the two renderers disagree
on, and gives the path of the report it wrote. The pytest fixture of the same name
(``validation.pytest_plugin``) takes references from the reference cache and writes
reports under pytest's temporary folder.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .compare import compare
from .report import write_report

#: Objects named per failure in the message, worst first.
NAMED = 3


class MitsubaMismatch(AssertionError):
    """The raster does not match Mitsuba: the message says where; ``comparison`` and
    ``report`` (the index.html written) are attached."""

    def __init__(self, message, comparison, report):
        super().__init__(message)
        self.comparison, self.report = comparison, report


def assert_matches_mitsuba(scene, raster_scene=None, *, thresholds=None, cache=None, report=None, title="scene",
                           **render_options):
    """Compare ``scene`` with Mitsuba (:func:`validation.compare`) and raise
    :class:`MitsubaMismatch` unless every threshold holds; returns the comparison.

    ``thresholds`` override :data:`validation.THRESHOLDS` (by name); ``cache`` is a
    :class:`validation.ReferenceCache` for the references; ``report`` the folder for the
    report written on failure (default: a new temporary folder).
    """
    result = compare(scene, raster_scene, cache=cache, **render_options)
    failures = result.failures(thresholds)
    if not failures:
        return result
    folder = Path(report) if report is not None else Path(tempfile.mkdtemp(prefix="mitsuba-mismatch-"))
    index = write_report(result, folder, title=title, thresholds=thresholds)
    options = ", ".join(f"{k}={v}" for k, v in result.options.items())
    lines = [f"{title!r} does not match Mitsuba ({options}; variant {result.variant}): "
             f"{len(failures)} metric(s) failed"]
    lines += [f"  - {failure}" for failure in failures]
    lines += [f"  {line}" for line in culprits(result)]
    lines.append(f"  report: {index}")
    raise MitsubaMismatch("\n".join(lines), result, index)


def culprits(result) -> list[str]:
    """Lines naming where the comparison goes wrong: the objects with the largest radiance
    error (and their worst channel) and the object pairs of the visibility errors."""
    scene, ref, image = result.scene, result.reference, result.raster
    names = [o.name for o in scene.objects]
    lines = []
    mask = result.masks["away"] & result.masks["lit"]
    if mask.any():
        a, b = image.rgb[mask].astype(np.float64), ref.rgb[mask]
        with np.errstate(divide="ignore", invalid="ignore"):
            error = np.where(np.abs(b) > 0, np.abs(a - b) / np.abs(b), np.where(a != b, np.inf, 0.0))
        ids = ref.object_id[mask]
        worst = []
        for oid in np.unique(ids):
            per_channel = np.mean(error[ids == oid], axis=0)
            worst.append((float(per_channel.max()), names[oid], "RGB"[int(np.argmax(per_channel))]))
        worst.sort(reverse=True)
        listed = ", ".join(f"{name!r} (channel {c}: mean relative error {e:.3g})" for e, name, c in worst[:NAMED])
        lines.append(f"radiance furthest off on objects {listed}")
    kind = result.visibility["kind"]
    errors = kind == 3
    if errors.any():
        pairs, counts = np.unique(np.stack([image.object_id[errors], ref.object_id[errors]], axis=1), axis=0,
                                  return_counts=True)
        order = np.argsort(-counts)[:NAMED]

        def name(i):
            return repr(names[i]) if i >= 0 else "nothing"

        listed = ", ".join(f"raster {name(r)} where Mitsuba sees {name(m)} ({c} pixels)"
                           for (r, m), c in zip(pairs[order], counts[order]))
        lines.append(f"visibility errors: {listed}")
    return lines
