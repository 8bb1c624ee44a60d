"""The illumination model against closed forms computed in the test."""

import numpy as np
import pytest

import raster
from raster.shading.illumination import illuminate
from raster.scene import material_table

from conftest import plane_points, plane_scene

KD = np.array([0.6, 0.4, 0.2])


def rel_err(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-12)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_point_lit_diffuse_plane_matches_cosine_over_d2(shading):
    light = raster.PointLight(position=(0.3, 0.2, 1.0), intensity=(5.0, 4.0, 3.0))
    scene = plane_scene(light)
    img = raster.render(scene, shading=shading)
    p = plane_points(scene)
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1)
    cos = to_light[..., 2] / d
    expected = KD * light.intensity * (cos / d**2)[..., None]
    if shading == "phong":
        assert rel_err(img.rgb, expected).max() <= 1e-5
    else:
        # Gouraud interpolates vertex intensities, flat evaluates once: both differ from
        # the per-pixel closed form on a point-lit plane, and must (the check can fail).
        assert rel_err(img.rgb, expected).max() > 1e-2


def test_directional_light_is_kd_il_cos_everywhere():
    light = raster.DirectionalLight(direction=(0.0, -0.6, -0.8), intensity=(2.0, 2.0, 2.0))
    scene = plane_scene(light)
    img = raster.render(scene)
    expected = KD * 2.0 * 0.8
    assert rel_err(img.rgb, np.broadcast_to(expected, img.rgb.shape)).max() <= 1e-6


def test_ambient_term_alone():
    mat = raster.Material("m", kd=KD, ka=(0.3, 0.2, 0.1))
    scene = plane_scene(None, mat, ambient=(0.5, 0.25, 1.0))
    img = raster.render(scene)
    assert np.allclose(img.rgb, [0.15, 0.05, 0.1], rtol=1e-6, atol=0)


def test_light_below_the_surface_contributes_nothing():
    light = raster.PointLight(position=(0, 0, -1.0), intensity=(9, 9, 9))
    mat = raster.Material("m", kd=KD, ks=1.0, ns=1)
    img = raster.render(plane_scene(light, mat, ambient=(0.1, 0.1, 0.1)))
    # The viewer sees the front (z > 0) side; the light is behind it: only ambient is left.
    assert np.allclose(img.rgb, KD * 0.1, rtol=1e-6)


def _single_point(light, material, normal=(0, 0, 1.0), eye=(0, 0, 1.0), point=(0, 0, 0.0)):
    scene = plane_scene(light, material)
    return illuminate(np.array([point], float), np.array([normal], float),
                      np.array([eye], float) / np.linalg.norm(eye), np.array([0]), material_table(scene),
                      scene.lights, scene.ambient).radiance[0]


def test_blinn_highlight_is_ks_il_at_the_mirror_direction():
    # Light and eye mirrored about the normal: H = N, (N.H)^ns = 1 whatever ns.
    light = raster.DirectionalLight(direction=(-0.6, 0, -0.8), intensity=(1, 1, 1))
    mat = raster.Material("m", kd=(0, 0, 0), ks=(0.5, 0.25, 0.125), ns=200)
    out = _single_point(light, mat, eye=(-0.6, 0, 0.8))
    assert np.allclose(out, [0.5, 0.25, 0.125], rtol=1e-12)
    # Off the mirror direction the lobe falls as cos^ns of the half-angle.
    eye = np.array([0.0, 0.0, 1.0])
    h = np.array([0.6, 0, 0.8]) + eye
    h /= np.linalg.norm(h)
    out = _single_point(light, mat, eye=eye)
    assert np.allclose(out, np.array([0.5, 0.25, 0.125]) * h[2] ** 200, rtol=1e-9)


def test_phong_specular_uses_v_dot_r():
    light = raster.DirectionalLight(direction=(-0.6, 0, -0.8), intensity=(2, 2, 2))
    mat = raster.Material("m", kd=(0, 0, 0), ks=1.0, ns=7, specular="phong")
    eye = np.array([0.0, 0.28, 0.96])
    r = np.array([-0.6, 0, 0.8])        # mirror of L = (0.6, 0, 0.8) about N
    out = _single_point(light, mat, eye=eye)
    assert np.allclose(out, 2 * (eye @ r) ** 7, rtol=1e-12)


@pytest.mark.parametrize("d, coeffs, expected", [
    (0.1, (1.0, 0.5, 0.25), 1 / 1.0525),
    (2.0, (0.5, 0.5, 0.5), 1 / 3.5),
    (0.5, (0.0, 0.0, 1.0), 1.0),                      # 1/d^2 = 4, clamped to 1
    (3.0, (0.0, 0.0, 1.0), 1 / 9),
])
def test_attenuation_clamp(d, coeffs, expected):
    light = raster.PointLight((0, 0, d), attenuation=list(coeffs))
    assert light.attenuate(np.array([d]))[0] == pytest.approx(expected, rel=1e-12)


def test_attenuation_modes_in_a_render():
    mat = raster.Material("m", kd=(1, 1, 1))
    for attenuation, f in [("none", lambda d: 1.0), ([0, 0, 1], lambda d: min(1, 1 / d**2)),
                           ("inverse-square", lambda d: 1 / d**2)]:
        light = raster.PointLight((0, 0, 0.5), (1, 1, 1), attenuation=attenuation)
        scene = plane_scene(light, mat, size=(9, 9), fov=10)
        img = raster.render(scene)
        p = plane_points(scene)[4, 4]
        d = np.linalg.norm(light.position - p)
        assert img.rgb[4, 4, 0] == pytest.approx(f(d) * 0.5 / d, rel=1e-5)


def test_lights_add_up_and_blocked_fraction_scales_each_light():
    lights = [raster.PointLight((0.5, 0, 1), (1, 2, 3)), raster.DirectionalLight((0, 0, -1), (0.5, 0.5, 0.5))]
    mat = raster.Material("m", kd=(0.5, 0.5, 0.5))
    scene = raster.Scene(plane_scene(None).camera, [raster.Object("p", raster.mesh.polygon(
        [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]), mat)], lights)
    args = (np.zeros((1, 3)), np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]), np.array([0]),
            material_table(scene), scene.lights, scene.ambient)
    terms = illuminate(*args)
    both = terms.radiance
    first = illuminate(*args, blocked=np.array([[0.0, 1.0]])).radiance
    second = illuminate(*args, blocked=np.array([[1.0, 0.0]])).radiance
    d = np.sqrt(1.25)
    assert np.allclose(first, 0.5 * np.array([1, 2, 3]) * (1 / d) / d**2)
    assert np.allclose(second, 0.25)
    assert np.allclose(both, first + second)
    # one direct term per light, the ambient term apart
    assert np.allclose(terms.direct[0], first) and np.allclose(terms.direct[1], second)
    assert np.array_equal(terms.ambient, np.zeros((1, 3)))
