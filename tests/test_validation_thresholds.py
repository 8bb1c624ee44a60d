"""validation.THRESHOLDS against the errors measured on the shipped scenes, and the edge-tie
radius against pixel centres at known distances from edges.

Every threshold must hold on every shipped scene and be no looser than ten times the
worst error measured there: the comparisons of the default suite (every scene, Phong
shading, the Z-buffer, 128 pixels wide in llvm_ad_rgb, 48 in scalar_rgb; and with
shadow volumes at 96 pixels). Where no error is measured (agreements of 1, no shadow
error), the resolution of the measurement stands for it: one pixel of the largest set
measured on.
"""

from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from validation import THRESHOLDS
from validation.metrics import EDGE_TIE_PIXELS, VISIBILITY_KINDS

from conftest import exact_camera, exact_world

pytest.importorskip("mitsuba")

SCENES = sorted(p.name for p in (Path(__file__).resolve().parent.parent / "scenes").glob("*.toml"))
#: Thresholds that an agreement must reach: the allowed disagreement is 1 - threshold.
AGREEMENTS = ("id_agreement", "shadow_agreement")


def worst_errors(comparisons):
    """{threshold key: (worst error, resolution, where)} over the comparisons: where the
    worst error was measured, or where the finest resolution was when no error was."""
    worst = {}

    def put(key, error, resolution, where):
        old_error, old_resolution, old_where = worst.get(key, (-1.0, np.inf, ""))
        if error > old_error or (error == old_error == 0 and resolution < old_resolution):
            old_where = where
        worst[key] = (max(old_error, error), min(old_resolution, resolution), old_where)

    for where, c in comparisons:
        v = c.visibility
        decided = v["pixels"] - v["edge_ties"] - v["depth_ties"] - v["inside"]
        put("id_agreement", 1 - v["determinate_agreement"], 1 / decided, where)
        for s in c.shadows:
            if s["available"] and s["determinate_agreement"] is not None:
                put("shadow_agreement", 1 - s["determinate_agreement"], 1 / (s["pixels"] - s["boundary_ties"]),
                    f"{where}, light {s['light']}")
                put(f"shadow_errors_{c.options['shadows']}", s["errors"], 0.0, f"{where}, light {s['light']}")
        if c.exemption:
            continue
        for name, stats in c.radiance.items():
            if stats is not None and stats["pixels"]:
                put("radiance_mean", stats["mean"], 0.0, f"{where}, {name}")
                put("radiance_p99", stats["p99"], 0.0, f"{where}, {name}")
        for p in c.falloff:
            e = p.errors
            put("falloff_vs_mitsuba", e["raster_vs_mitsuba"], 0.0, f"{where}, light {p.light} on {p.object!r}")
            put("falloff_vs_closed_form", e["raster_vs_closed_form"], 0.0, f"{where}, light {p.light} on {p.object!r}")
    return worst


def test_every_threshold_holds_and_is_within_ten_times_the_worst_measured_error(shipped_comparison,
                                                                                 mitsuba_variant):
    width = 128 if mitsuba_variant.variant.startswith("llvm") else 48
    comparisons = [(f"{name} {width} px", shipped_comparison(name, width, shading="phong")) for name in SCENES]
    comparisons += [(f"{name} 96 px volume", shipped_comparison(name, 96, shadows="volume")) for name in SCENES]
    worst = worst_errors(comparisons)
    assert set(worst) == set(THRESHOLDS)
    print(f"{mitsuba_variant.variant}: threshold | allowed | measured worst | resolution | scene | allowed / measured")
    for key, threshold in THRESHOLDS.items():
        allowed = 1 - threshold if key in AGREEMENTS else threshold
        error, resolution, where = worst[key]
        scale = max(error, resolution)
        print(f"{key} | {allowed:.3g} | {error:.3g} | {resolution:.3g} | {where} | "
              f"{allowed / scale if scale else 1:.1f}x")
        assert error <= allowed, key
        assert allowed <= 10 * scale, key


# ----------------------------------------------------------------------------- the edge-tie radius

#: Where the raster's and Mitsuba's squares put their left and right edges, in pixels from
#: the centres of columns 10 and 30: the raster's edges take those columns in, Mitsuba's leave
#: them out. Within the tie radius (1e-3 px) on the left, beyond it on the right.
LEFT, RIGHT = 4e-4, 2.5e-3


def _square(left, right):
    """A square of columns about 10 ... 30 and rows 8 ... 27 (its top and bottom edges halfway
    between pixel centres) whose left and right edges are at 10.5 + ``left`` and 30.5 + ``right``."""
    corners = exact_world([[10.5 + left, 28], [30.5 + right, 28], [30.5 + right, 8], [10.5 + left, 8]])
    return raster.Scene(exact_camera(), [raster.Object("square", raster.mesh.polygon(corners))], [],
                        ambient=(0.2, 0.2, 0.2))


def test_a_disagreement_within_the_tie_radius_of_an_edge_is_a_tie_and_one_beyond_it_an_error(mitsuba_reference):
    truth, drawn = _square(LEFT, -RIGHT), _square(-LEFT, RIGHT)
    c = validation.compare(truth, drawn, reference=mitsuba_reference(truth))
    kind = c.visibility["kind"]
    columns = {x: [VISIBILITY_KINDS[k] for k in np.unique(kind[:, x])] for x in np.unique(np.nonzero(kind)[1])}
    # Written out: the centres of column 10 are LEFT from both squares' left edges, those of
    # column 30 RIGHT from both right edges; nothing else differs.
    print(f"tie radius {EDGE_TIE_PIXELS} px; column 10 at {LEFT} px from the edges, column 30 at {RIGHT} px:",
          columns)
    assert np.array_equal(c.raster.object_id[8:28, 10], np.zeros(20)) and np.all(c.reference.object_id[:, 10] < 0)
    assert columns == {10: ["same object", "edge tie"], 30: ["same object", "error"]}
    assert np.count_nonzero(kind[:, 10] == 1) == np.count_nonzero(kind[:, 30] == 3) == 20
    assert c.visibility["errors"] == 20 and not c.passed
