"""The cheapest exact method: each choice checked against the full method it replaces."""

import numpy as np

import raster
from raster.choose import choose


def test_one_convex_object_needs_only_backface_detection():
    scene = raster.load_scene("scenes/polyhedron.toml")
    choice = choose(scene)
    assert choice.hsr == "backface"
    assert choice.shading == "phong" and "point lights" in choice.shading_reason
    cheap = raster.render(scene, hsr=choice.hsr)
    full = raster.render(scene, hsr="zbuffer")
    assert np.array_equal(cheap.object_id, full.object_id) and np.array_equal(cheap.rgb, full.rgb)


def test_flat_shading_is_chosen_only_where_it_is_exact():
    block = raster.mesh.box((0, 0.5, 0), (1, 1, 1))
    ground = raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]])
    cam = raster.Camera((2, 2, 3), (0, 0.4, 0), (0, 1, 0), 50, (48, 36))
    lights = [raster.DirectionalLight((-0.3, -1, -0.5), (1, 1, 1))]
    objects = [raster.Object("block", block, raster.Material("a", kd=(0.5, 0.4, 0.3))),
               raster.Object("ground", ground, raster.Material("b", kd=(0.3, 0.3, 0.3)))]
    scene = raster.Scene(cam, objects, lights, ambient=(0.1, 0.1, 0.1))
    choice = choose(scene)
    assert (choice.hsr, choice.shading) == ("zbuffer", "flat")
    flat = raster.render(scene, shading="flat").rgb
    phong = raster.render(scene, shading="phong").rgb
    assert np.allclose(flat, phong, rtol=1e-6, atol=0)
    # a point light breaks the condition, and flat shading is then visibly wrong
    scene = scene.replace(lights=[raster.PointLight((1, 2, 1), (3, 3, 3))])
    assert choose(scene).shading == "phong"
    assert np.abs(raster.render(scene, shading="flat").rgb - raster.render(scene, shading="phong").rgb).max() > 0.01


def test_smooth_surfaces_and_specular_need_phong():
    choice = choose(raster.load_scene("scenes/directional.toml"))
    assert choice.hsr == "zbuffer" and choice.shading == "phong"
    assert "curved" in choice.shading_reason and "specular" in choice.shading_reason


def test_transparency_needs_the_abuffer():
    scene = raster.load_scene("scenes/cornell.toml")
    glass = scene.objects[-1].with_material(raster.Material("glass", kd=(0.5, 0.5, 0.5), kt=0.5))
    scene = scene.replace(objects=scene.objects[:-1] + (glass,))
    assert choose(scene).hsr == "abuffer"
