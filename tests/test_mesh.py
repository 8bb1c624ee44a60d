"""Meshes and primitives: winding, normals, closedness, triangulation, files."""

import numpy as np
import pytest

import raster
from raster.mesh import box, cylinder, load, polygon, sphere


def outward(mesh, centre):
    c = mesh.corners.mean(axis=1)
    return np.einsum("ij,ij->i", mesh.face_normals, c - centre)


@pytest.mark.parametrize("mesh, centre", [
    (box((1, 2, 3), (1, 2, 0.5)), (1, 2, 3)),
    (sphere((0, 1, 0), 2.0, segments=12, rings=6), (0, 1, 0)),
    (cylinder((0, 0, 1), 0.5, 2.0, axis=(1, 1, 0), segments=10), (0, 0, 1)),
    (sphere((0, 0, 0), 1.0, smooth=False), (0, 0, 0)),
])
def test_primitives_are_closed_and_wound_counter_clockwise_from_outside(mesh, centre):
    assert mesh.closed
    assert np.all(outward(mesh, np.array(centre)) > 0)
    # topology check agrees with the flag set by the constructor
    assert raster.Mesh(mesh.vertices, mesh.faces).closed


def test_sphere_vertices_lie_on_the_sphere_and_smooth_normals_are_nearly_radial():
    s = sphere((1, 0, 0), 2.0, segments=32, rings=16)
    r = np.linalg.norm(s.vertices - [1, 0, 0], axis=1)
    assert np.allclose(r, 2.0)
    radial = (s.vertices - [1, 0, 0]) / 2.0
    assert np.all(np.einsum("ij,ij->i", s.vertex_normals, radial) > 0.995)
    assert len(s.faces) == 2 * 32 * (16 - 1)


def test_vertex_normals_are_the_normalised_sum_of_face_normals():
    # a vertex shared by three faces with known normals (the notes' N_v example)
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    m = raster.Mesh(v, [[0, 2, 1], [0, 1, 3], [0, 3, 2]])
    assert np.allclose(m.vertex_normals[0], -np.ones(3) / np.sqrt(3))
    given = np.tile([0, 0, 2.0], (4, 1))
    assert np.allclose(raster.Mesh(v, [[0, 2, 1]], normals=given).vertex_normals, [0, 0, 1])


def test_concave_polygon_is_triangulated_to_its_exact_area():
    # an L-shape of area 3, counter-clockwise seen from +z, lifted into a tilted plane
    pts2 = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    tilt = np.array([[1, 0, 0], [0, 0.6, 0.8]])
    m = polygon(pts2 @ tilt)
    area = 0.5 * np.linalg.norm(np.cross(m.corners[:, 1] - m.corners[:, 0], m.corners[:, 2] - m.corners[:, 0]),
                                axis=1)
    assert area.sum() == pytest.approx(3.0)
    assert np.allclose(m.face_normals, np.cross(*tilt))
    assert not m.closed and np.all(m.polygons == 0)


@pytest.mark.parametrize("verts, message", [
    ([[0, 0, 0], [1, 0, 0]], ">= 3 points"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], "no area"),
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.5]], "not planar"),
    ([[0, 0, 0], [1, 0, float("nan")], [1, 1, 0]], "finite"),
])
def test_bad_polygons_are_refused(verts, message):
    with pytest.raises(raster.SceneError, match=message):
        polygon(verts)


@pytest.mark.parametrize("args, message", [
    (dict(vertices=np.zeros((2, 3)), faces=[[0, 1, 1]]), "N >= 3"),
    (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 3]]), "out of range"),
    (dict(vertices=np.zeros((3, 3)), faces=[[0.0, 1.0, 2.0]]), "integer"),
    (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], normals=np.zeros((3, 3))), "non-zero"),
])
def test_bad_meshes_are_refused(args, message):
    with pytest.raises(raster.SceneError, match=message):
        raster.Mesh(**args)


def test_mesh_files_with_and_without_normals(tmp_path):
    obj = tmp_path / "quad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 1\nvn 0.6 0 0.8\nvn 0 0 1\n"
                   "f 1//1 2//2 3//3 4//4\n")
    m = load(obj)
    assert len(m.faces) == 2 and np.all(m.polygons == 0)        # the quad is one polygon
    assert np.allclose(m.vertex_normals[2], [0.6, 0, 0.8])        # used as given
    ply = load("scenes/meshes/icosahedron.ply")
    assert len(ply.faces) == 20 and ply.closed and ply.given_normals is None
    assert np.all(outward(ply, np.zeros(3)) > 0)
    bad = tmp_path / "bad.ply"
    bad.write_text("ply\nthis is not a mesh\n")
    with pytest.raises(raster.SceneError, match="bad.ply"):
        load(bad)
    with pytest.raises(raster.SceneError, match="not found"):
        load(tmp_path / "missing.obj")


def test_open_and_closed_topology():
    cube = box()
    assert cube.closed
    opened = raster.Mesh(cube.vertices, cube.faces[:-1])
    assert not opened.closed
    inverted = raster.Mesh(cube.vertices, np.concatenate([cube.faces[:-1], cube.faces[-1:, ::-1]]))
    assert not inverted.closed


def test_a_trimesh_object_and_an_stl_file_render_as_the_same_raster_mesh(tmp_path):
    import trimesh

    ref_mesh = box((0.1, 0.2, 0.0), (1.0, 0.8, 1.2))
    as_trimesh = trimesh.Trimesh(ref_mesh.vertices, ref_mesh.faces, process=False)
    stl = tmp_path / "box.stl"
    as_trimesh.export(stl)
    from_stl = load(stl)
    assert from_stl.closed and len(np.unique(from_stl.polygons)) == 6           # coplanar facets: the six faces
    cam = raster.Camera((2, 1.5, 3), (0, 0, 0), (0, 1, 0), 40, (40, 30))
    light = [raster.PointLight((1, 3, 2), (5, 5, 5))]
    images = [raster.render(raster.Scene(cam, [raster.Object("b", m)], light), shading=shading)
              for m in (ref_mesh, as_trimesh, from_stl) for shading in ("flat", "phong")]
    for got in images[2:]:
        ref = images[0] if got.stats["shading"] == "flat" else images[1]
        assert np.array_equal(got.object_id, ref.object_id)
        assert np.allclose(got.rgb, ref.rgb, rtol=1e-6, atol=1e-7)       # STL stores float32 vertices


def test_other_objects_are_refused_as_meshes():
    with pytest.raises(raster.SceneError, match="raster.Mesh or a trimesh.Trimesh, got list"):
        raster.Object("x", [[0, 0, 0]])
