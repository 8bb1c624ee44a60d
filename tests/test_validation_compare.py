"""The raster against Mitsuba on every scene in scenes/: visibility, radiance, falloff.

Images are small (128 pixels wide in llvm_ad_rgb, 48 in scalar_rgb, where the Python
plugins are slower) with an odd height: with an even width and an odd height no pixel
centre lies on the image's centre lines or diagonals, where symmetric scenes (the
Cornell box's corners) put edges exactly through pixel centres. Those are genuine ties,
counted and classified by the comparison, but they are not what these tests measure.
"""

from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from validation import THRESHOLDS

from conftest import sized

SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"
SCENES = sorted(SCENE_DIR.glob("*.toml"))


@pytest.fixture(scope="module")
def width(mitsuba_variant):
    return 128 if mitsuba_variant.variant.startswith("llvm") else 48


@pytest.fixture(params=[p.name for p in SCENES])
def comparison(request, width, shipped_comparison):
    """The comparison of one scene (phong shading), computed once per test session. The
    Z-buffer draws transparent scenes opaque, as Mitsuba's reference does."""
    return shipped_comparison(request.param, width, shading="phong")


def test_visibility(comparison):
    v = comparison.visibility
    assert v["errors"] == 0, comparison.failures()
    assert v["determinate_agreement"] >= THRESHOLDS["id_agreement"]
    if not v["depth_ties"]:
        assert v["agreement"] >= THRESHOLDS["id_agreement"]
        assert v["disagreements"] == v["edge_ties"]
    else:                                         # coplanar surfaces: the named exemption says so
        assert comparison.exemption and comparison.exemption.startswith("coplanar")
    assert v["depth_p99_relative"] < 1e-5
    assert v["depth_max_relative"] < 1e-3       # grazing hits amplify Mitsuba's float32 rounding


def _check_radiance(stats):
    assert stats["mean"] <= THRESHOLDS["radiance_mean"]
    assert stats["p99"] <= THRESHOLDS["radiance_p99"]


def test_radiance_against_the_textbook_plugins(comparison):
    if comparison.exemption:
        pytest.skip(f"exempt from radiance thresholds: {comparison.exemption}")
    assert comparison.radiance["textbook_all"]["pixels"] > 0
    for name in ("textbook_lit", "textbook_all"):
        if comparison.radiance[name]["pixels"]:
            _check_radiance(comparison.radiance[name])


def test_radiance_against_mitsubas_physical_plugins(comparison):
    if comparison.exemption:
        pytest.skip(f"exempt from radiance thresholds: {comparison.exemption}")
    stats = comparison.radiance["physical"]
    if stats is None:
        pytest.skip("; ".join(comparison.notes))
    assert stats["pixels"] > 0
    _check_radiance(stats)


def test_falloff_profiles(comparison):
    if comparison.exemption:
        pytest.skip(f"exempt from radiance thresholds: {comparison.exemption}")
    if not comparison.falloff:
        pytest.skip("no lit planar patch to profile")
    for profile in comparison.falloff:
        e = profile.errors
        assert e["raster_vs_mitsuba"] <= THRESHOLDS["falloff_vs_mitsuba"]
        assert e["raster_vs_closed_form"] <= THRESHOLDS["falloff_vs_closed_form"]
        assert np.all(np.isfinite(profile.distance) | np.isinf(profile.distance))


def test_spheres_and_cornell_are_profiled_for_every_light(width, mitsuba_reference):
    for name in ("spheres.toml", "cornell.toml"):
        scene = sized(raster.load_scene(SCENE_DIR / name), width)
        result = validation.compare(scene, reference=mitsuba_reference(scene), shading="phong")
        assert {p.light for p in result.falloff} == set(range(len(scene.lights)))
        assert result.passed, result.failures()


def _shifted_camera(scene, pixels=1.0):
    """The same camera moved sideways by ``pixels`` at the target's distance."""
    cam = scene.camera
    step = pixels * np.linalg.norm(cam.target - cam.eye) / cam.focal * cam.rotation[0]
    return raster.Camera(cam.eye + step, cam.target + step, cam.up, cam.fov, cam.size, cam.near)


def _doubled_kd(scene):
    objects = [raster.Object(o.name, o.mesh, raster.Material(o.material.name, 2 * o.material.kd, o.material.ka,
                                                             o.material.ks, o.material.ns, o.material.kt,
                                                             o.material.specular)) for o in scene.objects]
    return raster.Scene(scene.camera, objects, scene.lights, scene.ambient, scene.background)


def test_a_wrong_raster_fails(width, mitsuba_reference):
    scene = sized(raster.load_scene(str(SCENE_DIR / "spheres.toml")), width)
    ref = mitsuba_reference(scene)
    shifted = raster.Scene(_shifted_camera(scene), scene.objects, scene.lights, scene.ambient, scene.background)
    moved = validation.compare(scene, shifted, reference=ref)
    assert moved.visibility["errors"] > 10
    assert any("visibility errors" in f for f in moved.failures())
    doubled = validation.compare(scene, _doubled_kd(scene), reference=ref)
    assert doubled.visibility["errors"] == 0
    failures = doubled.failures()
    assert any(f.startswith("radiance textbook_lit") for f in failures)
    assert any("vs closed form" in f for f in failures)
