"""validation's shadow-region comparison: the metric on hand-made masks, its thresholds,
the shadowed radiance comparison, the report's shadow images and the reference's shadow
fraction through transparent surfaces."""

import dataclasses
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import raster
import validation
from validation import THRESHOLDS
from validation.metrics import SHADOW_KINDS, shadow_regions

SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"


def _masks_scene():
    """A floor (object 0, facing +y) and a box (object 1) under a light at (0, 5, 0), 8 x 5 pixels."""
    floor = raster.mesh.polygon([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]])
    camera = raster.Camera(eye=(0, 3, 3), target=(0, 0, 0), size=(8, 5))
    return raster.Scene(camera, [raster.Object("floor", floor), raster.Object("box", raster.mesh.box())],
                        [raster.PointLight((0, 5, 0))])


def _hand_made():
    """Mitsuba in shadow on columns 0-3; the raster differs at five pixels (see the test)."""
    h, w = 5, 8
    theirs = np.zeros((h, w))
    theirs[:, :4] = 1.0
    ref = SimpleNamespace(object_id=np.zeros((h, w), dtype=np.int32), face=np.zeros((h, w), dtype=np.int32),
                          position=np.zeros((h, w, 3)), shadow=theirs[..., None], lights=np.ones((h, w, 1, 3)))
    ref.object_id[0, 0], ref.face[0, 0] = 1, 4           # the box's bottom: faces away from the light
    ref.lights[2, 6] = 0                                  # the light sends nothing there (beyond a cone)
    ref.object_id[4, 7] = -1                              # background
    ours = theirs.copy()
    ours[2, 4] = 1.0       # false shadow beside Mitsuba's edge: a tie
    ours[0, 7] = 1.0       # false shadow far from it: an error
    ours[3, 7] = 1.0       # false shadow beside the background only: an error
    ours[1, 3] = 0.6       # partly lit beside the edge: a missed (part of the) shadow, a tie
    ours[4, 0] = 0.0       # missed shadow inside Mitsuba's: an error
    ids = ref.object_id.copy()
    ids[3, 6] = 1          # the raster sees another object: not compared
    return SimpleNamespace(object_id=ids, shadow=ours[..., None].astype(np.float32)), ref


def test_hand_made_masks_give_agreement_iou_and_each_disagreement_classified():
    image, ref = _hand_made()
    (entry,) = shadow_regions(_masks_scene(), image, ref, "volume")
    print({k: v for k, v in entry.items() if k != "kind"})
    # 40 pixels less one facing away, one the light sends nothing to, one background and one
    # where the objects differ.
    assert entry["available"] and entry["pixels"] == 36
    assert entry["disagreements"] == 5 and entry["boundary_ties"] == 2 and entry["errors"] == 3
    assert entry["false_shadow"] == {"ties": 1, "errors": 2}
    assert entry["missed_shadow"] == {"ties": 1, "errors": 1}
    assert entry["agreement"] == pytest.approx(31 / 36)
    assert entry["determinate_agreement"] == pytest.approx(31 / 34)
    # In shadow: Mitsuba 19 compared pixels, the raster 21; 18 shared, 22 in either.
    assert entry["iou"] == pytest.approx(18 / 22)
    assert entry["mitsuba_fraction"] == pytest.approx(20 / 39)
    assert entry["max_difference"] == 1.0
    kind = [SHADOW_KINDS[k] for k in entry["kind"][[2, 0, 3, 1, 4, 0, 3, 4, 1, 2], [4, 7, 7, 3, 0, 0, 6, 7, 6, 6]]]
    assert kind == ["false shadow, boundary tie", "false shadow, error", "false shadow, error",
                    "missed shadow, boundary tie", "missed shadow, error", "not compared", "not compared",
                    "not compared", "lit in both", "not compared"]


def test_without_raster_shadows_the_comparison_is_marked_not_available():
    image, ref = _hand_made()
    (entry,) = shadow_regions(_masks_scene(), image, ref, "none")
    assert not entry["available"] and "no shadows" in entry["reason"] and "errors" not in entry
    assert entry["mitsuba_fraction"] == pytest.approx(20 / 39)


@pytest.fixture(scope="module")
def pane(mitsuba_reference):
    scene = raster.load_scene(SCENE_DIR / "pane_shadow.toml").with_size((64, 49))
    return scene, mitsuba_reference(scene)


def test_compare_passes_shadows_to_the_raster_and_compares_with_the_shadowed_reference(pane):
    scene, ref = pane
    with pytest.warns(raster.TransparencyWarning):
        shadowed = validation.compare(scene, reference=ref, shadows="volume")
        plain = validation.compare(scene, reference=ref)
    assert shadowed.options["shadows"] == "volume" and shadowed.raster.stats["shadows"] == "volume"
    assert shadowed.expected is ref.shadowed and plain.expected is ref.unshadowed
    assert shadowed.passed, shadowed.failures()
    assert plain.passed, plain.failures()
    assert not plain.shadows[0]["available"] and plain.raster.shadow.max() == 0
    # The shadowed comparison covers the floor in the shadows, the plain one leaves it out.
    in_shadow = ref.shadow[..., 0] > 0.3
    covered_shadowed = shadowed.masks["away"] & ~shadowed.masks["terminator"] & in_shadow
    print("shadowed pixels compared:", np.count_nonzero(covered_shadowed), shadowed.radiance["textbook_all"])
    assert np.count_nonzero(covered_shadowed) > 100
    assert shadowed.radiance["textbook_all"]["pixels"] > plain.radiance["textbook_lit"]["pixels"]
    entry = shadowed.shadows[0]
    assert entry["errors"] == 0 and entry["determinate_agreement"] == 1.0


def test_failures_name_the_shadow_thresholds(pane):
    scene, ref = pane
    with pytest.warns(raster.TransparencyWarning):
        c = validation.compare(scene, reference=ref, shadows="volume")
    entry = c.shadows[0]
    wrong = {**entry, "errors": 2, "false_shadow": {"ties": 0, "errors": 2},
             "determinate_agreement": THRESHOLDS["shadow_agreement"] - 1e-4}
    failures = dataclasses.replace(c, shadows=[wrong]).failures()
    assert any("agreement" in f and "shadow region light 0" in f for f in failures)
    assert any("2 shadow errors (2 false, 0 missed) > 0" in f for f in failures)
    # Another shadow method has no error bound here, only the agreement threshold.
    other = dataclasses.replace(c, shadows=[{**wrong, "determinate_agreement": 1.0}],
                                options={**c.options, "shadows": "map"}).failures()
    assert not [f for f in other if "shadow" in f]


def test_the_report_shows_the_raster_and_mitsuba_shadow_masks_and_their_difference(pane, tmp_path):
    scene, ref = pane
    with pytest.warns(raster.TransparencyWarning):
        c = validation.compare(scene, reference=ref, shadows="volume")
    page = validation.write_report(c, tmp_path / "report").read_text()
    shown = set(re.findall(r'src="([^"]+)"', page))
    assert {"shadow_raster_0.png", "shadow_mitsuba_0.png", "shadow_difference_0.png", "mitsuba.png"} <= shown
    assert "mitsuba_shadows.png" not in shown and "with shadow rays" in page and "false shadow" in page
    for name in shown:
        assert (tmp_path / "report" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_closed_transparent_object_is_one_layer_for_the_references_shadow_rays(mitsuba_reference):
    """A closed box of k_t = 0.6 over a floor: its shadow passes 0.6, not 0.6 ** 2 (two surfaces)."""
    floor = raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]])
    glass = raster.Material("glass", kd=(0.2, 0.3, 0.4), kt=0.6)
    camera = raster.Camera(eye=(0, 4, 3), target=(0, 0, 0), size=(40, 31))
    box = raster.mesh.box((0.3, 1, 0.6), (0.8, 0.4, 0.8))
    scene = raster.Scene(camera, [raster.Object("floor", floor), raster.Object("glass box", box, glass)],
                         [raster.PointLight((0, 4, -0.5), (10, 10, 10))])
    ref = mitsuba_reference(scene)
    on_floor = ref.shadow[..., 0][ref.object_id == 0]
    values, counts = np.unique(np.round(on_floor, 6), return_counts=True)
    print(dict(zip(values, counts)))
    assert set(values) == {0.0, 0.4}
    with pytest.warns(raster.TransparencyWarning):
        img = raster.render(scene, shadows="volume")
    difference = np.abs(img.shadow[..., 0][ref.object_id == 0] - on_floor)
    print("raster against the reference on the floor: largest difference", difference.max())
    assert difference.max() <= 3e-7                     # float32 rounding of 0.4 on either side
