"""``validation.compare`` with every hidden-surface method and every shading mode of the
registries, each against the reference it is meant to match.

* Visibility (object ids, triangles, depth) is the same in every mode: it must match
  Mitsuba's centre rays for every method where the method is exact for the scene
  (``Method.not_exact``; back-face detection alone only for one closed convex object).
* Radiance: Phong shading is the per-pixel model, the reference everywhere. Flat and
  Gouraud shading equal it only where the model is one constant over a polygon (planar
  polygons of k_s = 0 under lights at infinity): there the comparison holds them to the
  same thresholds, elsewhere it leaves radiance out, saying so. Where they are not the
  per-pixel model, they are checked against their own closed forms, written out here:
  the model at the polygon's centroid (flat), the model at the vertices blended by the
  hit point's barycentrics (Gouraud).

Images are 48 pixels wide (odd heights, as in test_validation_compare).
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from raster.hsr import METHODS
from raster.shading import SHADING
from validation import THRESHOLDS
from validation.metrics import one_surface

from conftest import plane_points, sized

pytest.importorskip("mitsuba")

SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"
#: A mixed scene under a light at infinity (planar diffuse ground and block, a specular
#: cylinder), one closed convex polyhedron (where back-face detection alone is exact),
#: curved specular balls under point lights.
SCENES = ("directional.toml", "polyhedron.toml", "spheres.toml")
_references = {}


@pytest.fixture
def references(mitsuba_reference):
    def get(name):
        if name not in _references:
            scene = sized(raster.load_scene(SCENE_DIR / name), 48)
            _references[name] = scene, mitsuba_reference(scene), mitsuba_reference(scene, plugins="physical")
        return _references[name]

    return get


@pytest.mark.parametrize("shading", list(SHADING))
@pytest.mark.parametrize("hsr", list(METHODS))
@pytest.mark.parametrize("name", SCENES)
def test_every_method_and_mode_matches_mitsuba_where_it_is_meant_to(name, hsr, shading, references):
    scene, ref, physical = references(name)
    reason = METHODS[hsr].not_exact(scene)
    if reason:
        pytest.skip(f"{hsr} is not exact here: {reason}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = validation.compare(scene, reference=ref, physical=physical, hsr=hsr, shading=shading)
    v = c.visibility
    print(f"{name} {hsr} {shading}: {v['disagreements']} disagreements ({v['edge_ties']} edge ties), radiance",
          {k: None if s is None else (s["pixels"], s["mean"], s["p99"]) for k, s in c.radiance.items()})
    assert c.options["hsr"] == hsr and c.options["shading"] == shading
    assert v["errors"] == 0 and v["determinate_agreement"] == 1.0
    assert v["depth_p99_relative"] < 1e-5
    assert c.passed, c.failures()
    assert all(check.available or not check.required for check in c.checks())
    exact = c.masks["exact_all"] & c.masks["same"]
    if shading == "phong":
        assert exact.sum() == c.masks["same"].sum()
    if exact.any():                                     # compared there, to the same thresholds
        stats = c.radiance["textbook_all"]
        assert stats["pixels"] > 0.5 * np.count_nonzero(exact)
        assert stats["mean"] <= THRESHOLDS["radiance_mean"] and stats["p99"] <= THRESHOLDS["radiance_p99"]
    else:
        assert c.radiance["textbook_all"]["pixels"] == 0
        assert any(note.startswith(f"shading={shading!r}") for note in c.notes)


@pytest.mark.parametrize("shading", ["flat", "gouraud"])
def test_flat_and_gouraud_are_compared_on_the_planar_diffuse_objects_under_a_light_at_infinity(shading, references):
    scene, ref, physical = references("directional.toml")
    c = validation.compare(scene, reference=ref, physical=physical, shading=shading)
    names = [o.name for o in scene.objects]
    seen = c.masks["same"]
    exact = c.masks["exact_all"]
    for name in ("ground", "block"):
        on = seen & (ref.object_id == names.index(name))
        assert on.sum() > 50 and exact[on].all(), name
    column = seen & (ref.object_id == names.index("column"))
    assert column.sum() > 50 and not exact[column].any()            # curved and specular: left out
    assert c.radiance["textbook_lit"]["pixels"] > 300 and c.passed, c.failures()
    assert len(c.falloff) > 0 and all(p.object in ("ground", "block") for p in c.falloff)


def _point_lit_square():
    """A 2 x 2 square in z = 0 (its centroid the origin) under a point light near one corner."""
    square = raster.mesh.polygon([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    camera = raster.Camera((0.4, -0.3, 3.0), (0, 0, 0), (0, 1, 0), 50, (48, 37))
    material = raster.Material("m", kd=(0.6, 0.4, 0.2))
    return raster.Scene(camera, [raster.Object("square", square, material)],
                        [raster.PointLight((0.7, 0.4, 0.6), (2.0, 1.5, 1.0))], ambient=(0.05, 0.05, 0.05))


def _diffuse(points, normal, light, kd):
    """The textbook's k_d N.L I / d^2 at world points (n, 3)."""
    to_light = light.position - points
    d = np.linalg.norm(to_light, axis=-1, keepdims=True)
    return np.maximum(to_light @ normal / d[..., 0], 0)[..., None] * kd * light.intensity / d ** 2


@pytest.mark.parametrize("hsr", [m for m in METHODS if not METHODS[m].not_exact(_point_lit_square())])
def test_flat_shading_of_a_point_lit_plane_is_the_model_at_its_centroid(hsr):
    scene = _point_lit_square()
    img = raster.render(scene, hsr=hsr, shading="flat")
    material, light = scene.objects[0].material, scene.lights[0]
    expected = material.ka * scene.ambient + _diffuse(np.zeros((1, 3)), np.array([0, 0, 1.0]), light,
                                                      material.kd)[0]     # the square's centroid is the origin
    inside = (img.object_id == 0) & one_surface(img)
    error = np.max(np.abs(img.rgb[inside] - expected) / expected)
    print(f"{hsr}: flat against the centroid's value on {inside.sum()} pixels, largest relative difference {error:.2g}")
    assert inside.sum() > 500 and error < 1e-6


@pytest.mark.parametrize("hsr", [m for m in METHODS if not METHODS[m].not_exact(_point_lit_square())])
def test_gouraud_shading_of_a_point_lit_plane_blends_the_model_at_the_vertices(hsr):
    scene = _point_lit_square()
    img = raster.render(scene, hsr=hsr, shading="gouraud")
    obj, light = scene.objects[0], scene.lights[0]
    corners = obj.mesh.vertices[obj.mesh.faces]                        # (2, 3, 3): the square's two triangles
    at_vertices = _diffuse(corners.reshape(-1, 3), np.array([0, 0, 1.0]), light, obj.material.kd).reshape(2, 3, 3)
    p = plane_points(scene)[..., :2]                                   # where each pixel ray meets z = 0
    expected = np.full(p.shape[:2] + (3,), np.nan)
    for tri, values in zip(corners[..., :2], at_vertices):
        # barycentrics of the hit point in the triangle (world space: perspective-correct)
        t = np.linalg.solve(np.stack([tri[1] - tri[0], tri[2] - tri[0]], axis=1), (p - tri[0])[..., None])[..., 0]
        b = np.stack([1 - t[..., 0] - t[..., 1], t[..., 0], t[..., 1]], axis=-1)
        inside = np.all(b >= -1e-12, axis=-1)
        expected[inside] = b[inside] @ values
    expected += obj.material.ka * scene.ambient
    inside = (img.object_id == 0) & one_surface(img)             # A-buffer: no area averages
    assert np.isfinite(expected[inside]).all() and inside.sum() > 500
    error = np.max(np.abs(img.rgb[inside] - expected[inside]) / expected[inside])
    spread = np.ptp(expected[inside], axis=0).max() / expected[inside].max()
    print(f"{hsr}: Gouraud against the blended vertex values on {inside.sum()} pixels, largest relative "
          f"difference {error:.2g} (the values spread over {spread:.0%} of the largest)")
    assert error < 1e-6 and spread > 0.5
