"""Metrics over empty sets of pixels are "not available", never a pass: a one-pixel depth tie,
a scene no light reaches, no shadow anywhere, every pixel beside an edge. A check with
nothing to measure counts against the verdict only where the scene gives it pixels of its
kind (the rule in validation.compare's docstring)."""

import json

import numpy as np
import pytest

import raster
import validation

from conftest import plane_scene

pytest.importorskip("mitsuba")


def _quad(z, name, kd, x=(-1, 1)):
    mesh = raster.mesh.polygon([[x[0], -1, z], [x[1], -1, z], [x[1], 1, z], [x[0], 1, z]])
    return raster.Object(name, mesh, raster.Material(name, kd=kd))


def _statuses(c):
    return {check.name: check.status for check in c.checks()}


def test_a_one_pixel_depth_tie_leaves_the_id_agreement_not_available_and_the_verdict_no_pass(reference_cache,
                                                                                          tmp_path):
    # Two squares 1e-5 apart at distance 3 (a depth tie): Mitsuba sees a (in front), the
    # raster, given b in front, sees b. The one pixel is a tie: geometry decides nothing.
    camera = raster.Camera((0.1, 0.2, 3), (0.1, 0.2, 0), (0, 1, 0), 30, (1, 1))
    light = [raster.DirectionalLight((0, 0, -1), (1, 1, 1))]
    truth = raster.Scene(camera, [_quad(0.0, "a", (0.5, 0.2, 0.2)), _quad(-1e-5, "b", (0.2, 0.5, 0.2))], light)
    swapped = raster.Scene(camera, [_quad(0.0, "a", (0.5, 0.2, 0.2)), _quad(1e-5, "b", (0.2, 0.5, 0.2))], light)
    c = validation.compare(truth, swapped, cache=reference_cache)
    v = c.visibility
    assert (c.reference.object_id[0, 0], c.raster.object_id[0, 0]) == (0, 1)
    assert v["depth_ties"] == 1 and v["errors"] == 0 and v["determinate_agreement"] is None
    check = next(check for check in c.checks() if check.rule == "id_agreement")
    assert check.value is None and not check.passed and check.required and check.status == "missing"
    assert c.verdict() == "not available" and not c.passed
    assert c.failures() == [check.failure] and "not available" in check.failure
    rows = dict(c.table())
    assert "n/a of the pixels that are not ties" in rows["object-id agreement"]
    assert rows["verdict"].startswith("not available: object-id agreement")
    index = validation.write_report(c, tmp_path / "report")
    assert '<div class="verdict na"><div class="word">NOT AVAILABLE</div>' in index.read_text()
    data = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert data["verdict"] == "not available" and data["checks"][0]["value"] is None
    with pytest.raises(validation.MitsubaMismatch, match="not available"):
        validation.assert_matches_mitsuba(truth, swapped, cache=reference_cache, report=tmp_path / "mismatch")


def test_a_one_pixel_image_of_a_lit_surface_is_measured_and_passes(reference_cache):
    camera = raster.Camera((0.3, 0.1, 3), (0.3, 0.1, 0), (0, 1, 0), 30, (1, 1))   # off the squares' diagonal
    scene = raster.Scene(camera, [_quad(0.0, "a", (0.5, 0.2, 0.2))], [raster.PointLight((0.2, 0.1, 2), (2, 2, 2))])
    c = validation.compare(scene, cache=reference_cache)
    assert c.visibility["pixels"] == 1 and c.visibility["determinate_agreement"] == 1.0
    assert c.radiance["textbook_lit"]["pixels"] == 1
    assert c.verdict() == "pass" and all(check.available for check in c.checks())


def test_no_pixel_lit_leaves_the_lit_radiance_and_the_shadows_not_available_and_not_required(reference_cache):
    # The light is behind the plane (two-sided, lit on the side facing the eye): only k_a I_a.
    scene = plane_scene(raster.PointLight((0.2, 0.1, -2), (2, 2, 2)), ambient=(0.2, 0.2, 0.2))
    c = validation.compare(scene, cache=reference_cache, shadows="volume")
    for row in c.table():
        print(*row, sep=": ")
    lit, everywhere = c.radiance["textbook_lit"], c.radiance["textbook_all"]
    assert lit["pixels"] == lit["candidates"] == 0 and lit["mean"] is None
    assert everywhere["pixels"] > 1000                              # the ambient term is measured
    (shadow,) = c.shadows
    assert shadow["pixels"] == 0 and shadow["agreement"] is shadow["determinate_agreement"] is None
    assert shadow["iou"] is None and shadow["max_difference"] is None
    statuses = _statuses(c)
    assert statuses["radiance textbook_lit: mean relative error"] == "not available"
    assert statuses["shadow region light 0: agreement (boundary ties left out)"] == "not available"
    assert statuses["shadow region light 0: shadow errors"] == "not available"
    assert statuses["radiance textbook_all: mean relative error"] == "pass"
    assert c.verdict() == "pass"
    assert dict(c.table())["radiance textbook_lit"] == "not available (no pixel of its kind)"


def test_a_scene_without_shadows_measures_the_agreement_but_has_no_iou(reference_cache):
    c = validation.compare(plane_scene(raster.PointLight((0.2, 0.1, 2), (2, 2, 2))), cache=reference_cache,
                           shadows="volume")
    (shadow,) = c.shadows
    assert shadow["pixels"] > 1000 and shadow["determinate_agreement"] == 1.0 and shadow["iou"] is None
    assert "IoU n/a (in shadow in neither)" in dict(c.table())["shadow region, light 0"]
    assert c.verdict() == "pass"


def test_radiance_with_every_pixel_beside_an_id_edge_is_required_and_missing(reference_cache):
    # Two pixels, two squares side by side: each pixel's 3 x 3 neighbourhood holds both.
    camera = raster.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), 20, (2, 1))
    scene = raster.Scene(camera, [_quad(0.0, "left", (0.5, 0.2, 0.2), (-2, 0)),
                                  _quad(0.0, "right", (0.2, 0.5, 0.2), (0, 2))],
                         [raster.DirectionalLight((0, 0, -1), (1, 1, 1))])
    c = validation.compare(scene, cache=reference_cache)
    assert np.array_equal(c.reference.object_id, [[0, 1]]) and c.visibility["determinate_agreement"] == 1.0
    stats = c.radiance["textbook_all"]
    assert stats["pixels"] == 0 and stats["candidates"] == 2
    assert _statuses(c)["radiance textbook_all: mean relative error"] == "missing"
    assert c.verdict() == "not available"
    assert "each of its 2 pixels is next to an id or shadow edge" in dict(c.table())["radiance textbook_all"]
