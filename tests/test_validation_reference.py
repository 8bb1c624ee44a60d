"""The Mitsuba reference's records: object ids, depth, shadow masks, supersampling."""

import numpy as np
import pytest

import raster
import validation
from validation.metrics import relative_error

from conftest import pixel_rays, plane_scene, raycast


def _three_boxes(order):
    boxes = {"zeta right": (1.2, 0, 0), "alpha left": (-1.2, 0, 0), "mid": (0, 0, -0.5)}
    objects = [raster.Object(name, raster.mesh.box(boxes[name], (0.8, 1.0, 0.8))) for name in order]
    camera = raster.Camera(eye=(0.3, 1.2, 4), target=(0, 0, 0), fov=50, size=(64, 41))
    return raster.Scene(camera, objects, [raster.PointLight((1, 3, 3), (5, 5, 5))])


@pytest.mark.parametrize("order", [("zeta right", "alpha left", "mid"), ("mid", "zeta right", "alpha left")])
def test_object_ids_are_the_objects_whatever_mitsubas_shape_order(order):
    scene = _three_boxes(order)
    ref = validation.reference(scene)
    expected, distance = raycast(scene)
    assert set(np.unique(ref.object_id)) == {-1, 0, 1, 2}
    assert np.mean(ref.object_id == expected) >= 0.999
    seen = expected >= 0
    assert np.allclose(ref.depth[seen & (ref.object_id == expected)], distance[seen & (ref.object_id == expected)],
                       rtol=1e-5)
    assert np.all(np.isinf(ref.depth[ref.object_id < 0]))


def test_depth_is_measured_from_the_eye_not_the_near_plane():
    plane = plane_scene(None)
    camera = raster.Camera(eye=(0, 0, 3), target=(0, 0, 0), fov=50, size=(40, 31), near=0.5)
    scene = raster.Scene(camera, plane.objects)            # Mitsuba's rays start 0.5 from the eye
    ref = validation.reference(scene)
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    assert np.all(ref.object_id == 0)
    assert np.allclose(ref.depth, -cam.eye[2] / d[..., 2], rtol=1e-6)


def test_shadow_masks_from_the_visible_points():
    """A box hovering over a floor, a point light above: floor points whose segment to the
    light crosses the box are shadowed (slab test); the box's own lit top is not."""
    floor = raster.Object("floor", raster.mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]]))
    lo, hi = np.array([-0.5, 0.6, -0.5]), np.array([0.5, 1.0, 0.5])
    box = raster.Object("box", raster.mesh.box((lo + hi) / 2, hi - lo))
    light = raster.PointLight((0.4, 3.0, 0.2), (10, 10, 10))
    camera = raster.Camera(eye=(0, 3, 5), target=(0, 0, 0), fov=50, size=(64, 47))
    scene = raster.Scene(camera, [floor, box], [light])
    ref = validation.reference(scene, shadows=True)
    on_floor = ref.object_id == 0
    p = ref.position[on_floor]
    d = light.position - p
    with np.errstate(divide="ignore"):
        t0, t1 = (lo - p) / d, (hi - p) / d
    near, far = np.minimum(t0, t1).max(axis=1), np.maximum(t0, t1).min(axis=1)
    blocked = (near < far) & (far > 0) & (near < 1)
    margin = np.abs(far - near) > 1e-3                     # leave out grazing segments (boundary pixels)
    assert blocked.sum() > 50
    assert np.array_equal(ref.shadow[on_floor, 0][margin] >= 0.5, blocked[margin])
    top = (ref.object_id == 1) & (ref.normal[..., 1] > 0.99)
    assert top.sum() > 20 and np.all(ref.shadow[top, 0] == 0)
    # Shadowed radiance: the ambient-free floor goes black where blocked, unshadowed it does not.
    assert np.all(ref.shadowed[on_floor][ref.shadow[on_floor, 0] >= 0.5] == 0)
    assert np.all(ref.unshadowed[on_floor].sum(axis=1) > 0)


def test_k_squared_spp_is_a_k_by_k_grid():
    scene = _three_boxes(("zeta right", "alpha left", "mid"))
    fine = validation.reference(scene.with_size((128, 82))).rgb
    coarse = validation.reference(scene, spp=4).rgb
    assert relative_error(coarse, fine.reshape(41, 2, 64, 2, 3).mean(axis=(1, 3))).max() < 1e-4


def test_a_scene_a_million_units_from_the_origin_gets_its_reference_at_the_origin_and_passes():
    # Mitsuba renders in float32: moved 1e6 away, shadow_box's reference had 1.5 % of its
    # object ids and 4 % of its shadow region wrong and the comparison failed the raster. The
    # reference renders the scene moved to the raster's frame and moves its positions back.
    scene = raster.load_scene("scenes/shadow_box.toml").with_size((48, 36))
    offset = np.array([1e6, 5e5, -7e5])
    far = scene.moved(offset)
    near_ref, far_ref = validation.reference(scene, shadows=True), validation.reference(far, shadows=True)
    assert np.array_equal(far_ref.object_id, near_ref.object_id) and np.array_equal(far_ref.shadow, near_ref.shadow)
    seen = near_ref.covered
    shift = np.abs(far_ref.position[seen] - offset - near_ref.position[seen]).max()
    print(f"reference positions moved back: {shift:.1e} from the unmoved reference's")
    assert shift < 6e-6 and np.array_equal(far_ref.position[~seen], near_ref.position[~seen])   # measured 6e-7
    lit = near_ref.rgb > 1e-3
    rgb = np.max(np.abs(far_ref.rgb[lit] - near_ref.rgb[lit]) / near_ref.rgb[lit])
    print(f"reference radiance: {rgb:.1e} relative to the unmoved reference's")
    assert rgb < 1e-5
    for shadows in ("volume", "map"):
        assert validation.compare(far, shadows=shadows).verdict() == "pass"
