"""Flat, Gouraud and Phong shading: where they must agree and where they must not."""

import numpy as np
import pytest

import raster
from raster.geometry import prepare
from raster.shading.illumination import illuminate
from raster.scene import material_table

from conftest import plane_scene


def test_flat_equals_phong_on_a_single_planar_polygon_under_a_directional_light():
    # The notes' validity conditions for constant shading: light at infinity, one planar
    # polygon, no view-dependent term -> flat and Phong shading agree exactly.
    light = raster.DirectionalLight((0.3, -0.4, -1.0), (1.5, 1.2, 1.0))
    mat = raster.Material("m", kd=(0.6, 0.5, 0.4), ka=(0.2, 0.2, 0.2))
    quad = raster.mesh.polygon([[-1, -1, 0], [1, -1, 0], [1.3, 1, 0], [-0.4, 1.2, 0], [-1.2, 0.2, 0]])
    scene = raster.Scene(raster.Camera((0.2, 0.3, 3), (0, 0, 0), (0, 1, 0), 45, (40, 30)),
                         [raster.Object("poly", quad, mat)], [light], ambient=(0.1, 0.1, 0.1))
    flat = raster.render(scene, shading="flat")
    phong = raster.render(scene, shading="phong")
    gouraud = raster.render(scene, shading="gouraud")
    assert (flat.object_id == 0).sum() > 300
    assert np.allclose(flat.rgb, phong.rgb, rtol=1e-6, atol=0)
    assert np.allclose(gouraud.rgb, phong.rgb, rtol=1e-6, atol=0)


def test_flat_shading_is_one_value_per_polygon():
    scene = raster.load_scene("scenes/cornell.toml")
    img = raster.render(scene, shading="flat")
    rec = img.record
    geo = prepare(scene)
    poly = np.where(rec.source >= 0, geo.polygon[np.maximum(rec.source, 0)], -1)
    for p in np.unique(poly[poly >= 0]):
        values = img.rgb[poly == p]
        assert np.all(values == values[0])
    # a box face is one polygon of two triangles: one evaluation covers both
    box = scene.objects.index(next(o for o in scene.objects if o.name == "short box"))
    faces = np.unique(rec.face[rec.object_id == box])
    assert len(np.unique(poly[rec.object_id == box])) < len(faces)


def test_gouraud_interpolates_vertex_intensities():
    # One triangle, a point light: the pixel values must be the perspective-correct blend
    # of the three vertex intensities computed by the model at the vertices.
    tri = raster.Mesh([[-1, -1, 0], [1.5, -1, -1], [0, 1.2, 0.5]], [[0, 1, 2]],
                      normals=[[0, 0, 1], [0.3, 0, 1], [0, 0.4, 1]])
    light = raster.PointLight((0.5, 0.5, 1.5), (3, 3, 3))
    mat = raster.Material("m", kd=(0.7, 0.7, 0.7), ks=0.3, ns=10)
    cam = raster.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), 60, (32, 32))
    scene = raster.Scene(cam, [raster.Object("t", tri, mat)], [light])
    img = raster.render(scene, shading="gouraud")
    normals = tri.vertex_normals
    to_eye = cam.eye - tri.vertices
    vertex_i = illuminate(tri.vertices, normals, to_eye / np.linalg.norm(to_eye, axis=1, keepdims=True),
                          np.zeros(3, int), material_table(scene), scene.lights, scene.ambient).radiance
    m = img.object_id == 0
    expected = img.record.bary[m] @ vertex_i
    assert np.allclose(img.rgb[m], expected, rtol=1e-6)
    # and the barycentrics are perspective-correct: they rebuild the 3-D hit point
    p = img.record.bary[m] @ tri.vertices
    dist = np.linalg.norm(p - cam.eye, axis=1)
    assert np.allclose(dist, img.depth[m], rtol=1e-6)


def test_gouraud_loses_a_highlight_that_phong_keeps():
    # A highlight in the middle of a coarse face: Phong shows it, Gouraud (vertices only) cannot.
    # Viewed and lit from the direction of a face centre (between the UV sphere's vertices).
    sphere = raster.mesh.sphere((0, 0, 0), 1.0, segments=8, rings=4)
    theta, phi = np.radians(67.5), np.radians(22.5)
    axis = np.array([np.sin(theta) * np.cos(phi), np.cos(theta), -np.sin(theta) * np.sin(phi)])
    mat = raster.Material("m", kd=(0.2, 0.2, 0.2), ks=1.0, ns=200)
    cam = raster.Camera(4 * axis, (0, 0, 0), (0, 1, 0), 35, (64, 64))
    scene = raster.Scene(cam, [raster.Object("s", sphere, mat)], [raster.DirectionalLight(-axis, (1, 1, 1))])
    phong = raster.render(scene, shading="phong").rgb.max()
    gouraud = raster.render(scene, shading="gouraud").rgb.max()
    assert phong > 0.9 and gouraud < 0.5 * phong


def test_two_sided_polygon_seen_from_behind_is_lit_with_flipped_normal():
    light = raster.PointLight((0, 0, -1.0), (4, 4, 4))
    front = raster.render(plane_scene(light, eye=(0, 0, -3.0)), shading="phong")
    light2 = raster.PointLight((0, 0, 1.0), (4, 4, 4))
    back = raster.render(plane_scene(light2, eye=(0, 0, 3.0)), shading="phong")
    # mirror-image configurations: the same picture up to a left-right flip
    assert front.rgb.max() > 0
    assert np.allclose(front.rgb[:, ::-1], back.rgb, rtol=1e-5)
    assert np.all(front.normal[front.object_id == 0] @ np.array([0, 0, -1.0]) > 0.999)


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_background_pixels_get_the_background(mode):
    scene = raster.load_scene("scenes/spheres.toml")
    scene = scene.replace(background=np.array([0.1, 0.2, 0.3]))
    img = raster.render(scene, shading=mode)
    assert np.allclose(img.rgb[img.object_id < 0], [0.1, 0.2, 0.3])
    assert np.all(np.isfinite(img.rgb))


@pytest.mark.parametrize("mode", ["flat", "gouraud", "phong"])
def test_a_scene_without_lights_shows_only_the_ambient_term(mode):
    scene = raster.load_scene("scenes/spheres.toml").with_size((32, 24))
    dark = scene.replace(lights=[])
    img = raster.render(dark, shading=mode)
    seen = img.object_id >= 0
    ka = np.array([o.material.ka for o in scene.objects])[img.object_id[seen]]
    assert np.allclose(img.rgb[seen], ka * scene.ambient, rtol=1e-6) and img.shadow.shape == (24, 32, 0)
