"""The eye inside a closed object: closed meshes are one-sided, so the raster culls the faces
the eye sees from behind, where Mitsuba's rays hit them. The comparison names that
convention, the object and its pixels, and does not count them as errors (nor lets them
hide one)."""

from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from validation.metrics import VISIBILITY_KINDS, enclosing, winding_numbers

pytest.importorskip("mitsuba")

INSIDE_BOX = Path(__file__).resolve().parent.parent / "scenes" / "conventions" / "inside_box.toml"
INSIDE = VISIBILITY_KINDS.index("eye inside a closed object")


@pytest.fixture(scope="module")
def box():
    return raster.load_scene(INSIDE_BOX).with_size((48, 37))


def test_the_eye_inside_the_box_is_a_named_convention_with_its_pixels(box, reference_cache):
    c = validation.compare(box, cache=reference_cache)
    room = [o.name for o in box.objects].index("room")
    # Written out here: Mitsuba sees the room's walls wherever the raster sees nothing.
    walls = (c.reference.object_id == room) & (c.raster.object_id == -1)
    v = c.visibility
    print({k: v[k] for k in ("agreement", "determinate_agreement", "disagreements", "inside", "inside_objects")})
    assert v["agreement"] < 0.2                                     # mostly walls: 10 % of the pixels agree
    assert v["errors"] == 0 and v["inside"] == np.count_nonzero(walls) == v["disagreements"]
    assert np.array_equal(v["kind"] == INSIDE, walls)
    ys, xs = np.nonzero(walls)
    assert v["inside_objects"] == {"room": {"pixels": len(ys), "columns": [xs.min(), xs.max()],
                                            "rows": [ys.min(), ys.max()]}}
    assert v["determinate_agreement"] == 1.0 and c.passed, c.failures()
    assert c.radiance["textbook_lit"]["pixels"] > 50                # the ball is still compared
    rows = dict(c.table())
    assert rows["eye inside closed object 'room'"].startswith(f"{len(ys)} pixels")
    assert f"{len(ys)} with the eye inside a closed object, 0 errors" in rows["disagreements"]


def test_the_report_legend_counts_the_convention_pixels(box, reference_cache, tmp_path):
    c = validation.compare(box, cache=reference_cache)
    page = validation.write_report(c, tmp_path / "report").read_text()
    assert f"eye inside a closed object ({c.visibility['inside']} px)" in page


def test_what_the_raster_sees_beyond_the_culled_walls_is_the_convention_too(reference_cache):
    # The eye inside a closed ball of radius 2; a box outside it, in view. The raster culls
    # the ball and shows the box; Mitsuba shows the ball's inner wall in front of it.
    camera = raster.Camera((0, 0, 0.5), (0, 0, -1), (0, 1, 0), 60, (32, 23))
    ball = raster.Object("shell", raster.mesh.sphere((0, 0, 0), 2.0, segments=24, rings=12))
    block = raster.Object("block", raster.mesh.box((0.4, 0, -4), (1.5, 1.5, 1.5)))
    scene = raster.Scene(camera, [ball, block], [raster.PointLight((0, 0, 0))], ambient=(0.1, 0.1, 0.1))
    assert enclosing(scene) == [0]
    c = validation.compare(scene, cache=reference_cache)
    v = c.visibility
    beyond = (c.raster.object_id == 1) & (c.reference.object_id == 0)
    print(v["inside"], np.count_nonzero(beyond), v["inside_objects"])
    assert np.count_nonzero(beyond) > 30 and np.all(v["kind"][beyond] == INSIDE)
    assert v["errors"] == 0 and v["inside"] == v["disagreements"] == c.raster.object_id.size
    assert v["determinate_agreement"] is None                       # nothing left that geometry decides ...
    assert c.verdict() == "not available"                           # ... so no pass


def test_the_convention_does_not_hide_an_error_on_the_ball_inside(box, reference_cache):
    ball = [o.name for o in box.objects].index("ball")
    moved = [raster.Object(o.name, raster.mesh.sphere((0.45, 0.5, -0.6), 0.45), o.material) if k == ball else o
             for k, o in enumerate(box.objects)]
    c = validation.compare(box, box.replace(objects=moved), cache=reference_cache)
    print(c.visibility["errors"], c.failures())
    assert c.visibility["errors"] > 20
    assert any("visibility errors" in f for f in c.failures())


def test_the_winding_number_is_one_inside_a_closed_mesh_and_zero_outside():
    rng = np.random.default_rng(3)
    centre, size = np.array([0.2, -0.1, 0.4]), np.array([1.0, 2.0, 0.5])
    box_mesh = raster.mesh.box(centre, size)
    ball = raster.mesh.sphere((3, 0, 0), 1.0)
    points = np.concatenate([centre + rng.uniform(-1, 1, (150, 3)) * size,
                             rng.uniform(-1.5, 1.5, (150, 3)) + [3, 0, 0]])
    camera = raster.Camera((0, 0, 10), (0, 0, 0))
    for p in points:
        scene = raster.Scene(camera, [raster.Object("box", box_mesh), raster.Object("ball", ball)], [])
        w = winding_numbers(scene, p)
        in_box = np.all(np.abs(p - centre) < size / 2)
        in_ball = np.linalg.norm(p - [3, 0, 0]) < 0.98           # the tessellation is inside the true sphere
        out_ball = np.linalg.norm(p - [3, 0, 0]) > 1.0
        assert w[0] == pytest.approx(float(in_box), abs=1e-9)
        if in_ball or out_ball:
            assert w[1] == pytest.approx(float(in_ball), abs=1e-9)
    assert sum(np.all(np.abs(p - centre) < size / 2) for p in points) > 10
    assert sum(np.linalg.norm(p - [3, 0, 0]) < 0.98 for p in points) > 10


def test_an_open_surface_around_the_eye_is_no_closed_object():
    # Four walls without floor and ceiling: open, two-sided, seen from inside like any surface.
    walls = raster.mesh.box((0, 0, 0), (4, 4, 4))
    faces = walls.faces[np.abs(walls.face_normals[:, 1]) < 0.5]
    open_walls = raster.Mesh(walls.vertices, faces)
    scene = raster.Scene(raster.Camera((0, 0, 0), (0, 0, -1)), [raster.Object("walls", open_walls)], [])
    assert open_walls.closed is False and enclosing(scene) == []
