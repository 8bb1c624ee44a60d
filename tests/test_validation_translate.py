"""The raster scene as a Mitsuba scene: the same triangles, camera, sampling and lights."""

from pathlib import Path

import numpy as np
import pytest

import raster
from raster import SceneError
from validation import to_mitsuba
from validation.translate import physical_gaps
from validation.variant import mitsuba
SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"


@pytest.fixture(scope="module")
def spheres():
    return raster.load_scene(str(SCENE_DIR / "spheres.toml")).with_size((64, 47))


def test_shapes_are_the_same_triangles_keyed_by_name(spheres):
    mi = mitsuba()
    d = to_mitsuba(spheres)
    loaded = mi.load_dict(d)
    by_id = {shape.id(): shape for shape in loaded.shapes()}
    assert set(by_id) == {o.name for o in spheres.objects}
    for obj in spheres.objects:
        params = mi.traverse(by_id[obj.name])
        positions = np.array(params["vertex_positions"]).reshape(-1, 3)
        faces = np.array(params["faces"]).reshape(-1, 3)
        assert np.array_equal(positions, obj.mesh.vertices.astype(np.float32))
        assert np.array_equal(faces, obj.mesh.faces)
        smooth = by_id[obj.name].has_vertex_normals()
        assert smooth == (obj.name != "floor")          # the floor polygon is flat, the balls are smooth
        if smooth:
            normals = np.array(params["vertex_normals"]).reshape(-1, 3)
            assert np.allclose(normals, obj.mesh.vertex_normals, atol=1e-6)


def test_flat_and_smooth_meshes():
    assert raster.mesh.box().is_faceted
    assert raster.mesh.sphere(smooth=False).is_faceted
    assert raster.mesh.polygon([[0, 0, 0], [1, 0, 0], [0, 1, 0]]).is_faceted
    assert not raster.mesh.sphere().is_faceted


def test_camera_film_and_sampler(spheres):
    cam = to_mitsuba(spheres, spp=4)["camera"]
    assert cam["type"] == "perspective" and cam["fov_axis"] == "x" and cam["fov"] == 45
    assert cam["near_clip"] == spheres.camera.near
    assert cam["film"]["rfilter"] == {"type": "box"} and (cam["film"]["width"], cam["film"]["height"]) == (64, 47)
    assert cam["sampler"] == {"type": "stratified", "sample_count": 4, "jitter": False}


def test_plugin_sets(spheres):
    textbook, physical = to_mitsuba(spheres), to_mitsuba(spheres, plugins="physical")
    assert textbook["light 0"]["type"] == "textbook_point" and textbook["light 0"]["intensity"] == [30, 30, 30]
    assert physical["light 0"]["type"] == "point"
    assert np.allclose(physical["light 0"]["intensity"]["value"], np.pi * 30)
    assert physical["ambient"]["type"] == "constant" and "ambient" not in textbook
    mi = mitsuba()
    floor = next(s for s in mi.load_dict(physical).shapes() if s.id() == "floor")
    assert "TwoSided" in str(floor.bsdf())                  # the open floor polygon is two-sided


def test_lights_without_a_physical_twin_are_named():
    cornell = raster.load_scene(str(SCENE_DIR / "cornell.toml"))
    gaps = physical_gaps(cornell)
    assert list(gaps) == [1] and gaps[1].startswith("light 1:")
    assert "light 1" not in to_mitsuba(cornell.with_size((16, 16)), plugins="physical")


@pytest.mark.parametrize("kwargs, fragment", [
    ({"plugins": "fancy"}, "plugins"),
    ({"spp": 3}, "perfect square"),
    ({"lights": [7]}, "lights"),
])
def test_bad_arguments(spheres, kwargs, fragment):
    with pytest.raises(SceneError, match=fragment):
        to_mitsuba(spheres, **kwargs)


def test_transparency_wraps_masks_and_sees_through_them():
    """A half-transparent pane (k_t = 0.5) lit head-on over a black background: Mitsuba's
    ``mask`` of opacity 1 - k_t under ``volpath`` gives (1 - k_t) k_d I cos(theta)."""
    mi = mitsuba()
    pane = raster.Object("pane", raster.mesh.polygon([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]),
                         raster.Material(kd=(0.6, 0.4, 0.2), kt=0.5))
    light = raster.DirectionalLight((0.2, 0, -1), (2, 2, 2))
    scene = raster.Scene(raster.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=30, size=(16, 15)), [pane], [light])
    d = to_mitsuba(scene, plugins="physical", spp=4, transparency=True)
    assert d["integrator"] == {"type": "volpath", "max_depth": 2}
    assert "Mask" in str(d["pane"].bsdf())
    image = np.array(mi.render(mi.load_dict(d), spp=4), dtype=np.float64)[..., :3]
    expected = 0.5 * np.array([0.6, 0.4, 0.2]) * 2 * -light.direction[2]
    assert np.allclose(image, expected, rtol=1e-6)
    assert "Mask" not in str(to_mitsuba(scene, plugins="physical")["pane"].bsdf())
