"""Warn's spotlight (raster.SpotLight) against a closed form written out here, against the
``textbook_spot`` Mitsuba plugin, and through the scene loader.

The closed form: each pixel ray through a pixel centre meets the floor plane at ``p``;
in the look-at light frame (+z along the axis, +x = normalize(up x z), +y = z x x) ``p``
has coordinates (x, y, z), cos(gamma) = z / |p - position|, and the floor's radiance from
the light is k_d I_0 cos^p(gamma) f(d) (N.L) inside the cone (gamma <= cutoff) and every
flap bound, 0 elsewhere.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from validation.cache import scene_digest
from validation.metrics import relative_error
from validation.variant import mitsuba

from conftest import pixel_rays, plane_points, plane_scene

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "spotlight.toml"
CUTS = ("cone", "x0", "x1", "y0", "z1")     # the cuts that land on the shipped scene's lit floor


def spot_params(light):
    """The light's scene-file values (what the closed form is computed from)."""
    return dict(position=light.position, target=light.target, up=light.up, intensity=light.intensity,
                exponent=light.exponent, cutoff=light.cutoff, flaps={a: list(b) for a, b in light.flaps.items()},
                attenuation=light.attenuation)


def warn_closed_form(p, position, target, up, exponent, cutoff, flaps, **_):
    """Warn's factor cos^p(gamma) (inside) or 0 (outside) at points p (..., 3), and each cut's
    signed margin (>= 0 on the lit side): degrees for the cone, light-frame units for flaps."""
    z = (target - position) / np.linalg.norm(target - position)
    x = np.cross(up, z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    offset = p - position
    local = {"x": offset @ x, "y": offset @ y, "z": offset @ z}
    cos = local["z"] / np.linalg.norm(offset, axis=-1)
    margins = {"cone": cutoff - np.degrees(np.arccos(np.clip(cos, -1, 1)))}
    for axis, (low, high) in flaps.items():
        margins[axis + "0"] = local[axis] - low
        margins[axis + "1"] = high - local[axis]
    inside = np.all([m >= 0 for m in margins.values()], axis=0)
    return np.where(inside, np.maximum(cos, 0) ** exponent, 0.0), margins


def f_of_d(attenuation, d):
    if attenuation == "inverse-square":
        return 1 / d**2
    a0, a1, a2 = attenuation
    return np.minimum(1, 1 / (a0 + a1 * d + a2 * d * d))


def floor_points(scene):
    """Pixel rays meeting the plane y = 0 (H, W, 3), from the look-at formulas of conftest."""
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    return cam.eye + (-cam.eye[1] / d[..., 1])[..., None] * d


def diffuse_closed_form(light, kd, p, normal):
    """(radiance (H, W, 3), lit (H, W), margins) of a diffuse surface at points p with a normal."""
    params = spot_params(light)
    warn, margins = warn_closed_form(p, **params)
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1)
    n_dot_l = to_light @ normal / d
    value = (kd * light.intensity) * (warn * f_of_d(light.attenuation, d) * np.maximum(n_dot_l, 0))[..., None]
    return value, (warn > 0) & (n_dot_l > 0), margins


@pytest.fixture(scope="module")
def shipped():
    """The shipped scene, the raster's render of it, and the floor's closed form."""
    scene = raster.load_scene(SCENE)
    image = raster.render(scene, shading="phong", per_light=True)
    floor = scene.objects[0]
    value, lit, margins = diffuse_closed_form(scene.lights[0], floor.material.kd, floor_points(scene),
                                              np.array([0.0, 1.0, 0.0]))
    return scene, image, image.object_id == 0, value, lit, margins


def test_light_frame_is_mitsubas_look_at_frame_by_hand():
    # Looking down -z from (0, 0, 2) with up +y: +x = up x z = (0, 1, 0) x (0, 0, -1) = (-1, 0, 0),
    # so the flap x = [-0.5, 1] keeps world x in [-1, 0.5]; cone 45 degrees, cos^2.
    spot = dict(position=[0, 0, 2], target=[0, 0, 0], up=[0, 1, 0], intensity=[2, 3, 4], exponent=2.0,
                cutoff=45.0, flaps={"x": [-0.5, 1.0]})
    points = np.array([[0.45, 0, 0], [0.55, 0, 0], [-0.95, 0, 0], [-1.05, 0, 0], [0, 1.9, 0], [0, 2.1, 0]])
    d2 = 4 + np.sum(points**2, axis=1)
    expected = np.where([True, False, True, False, True, False], (4 / d2) / d2, 0.0)   # cos^2(gamma) / d^2
    light = raster.SpotLight(**spot)
    for dtype in (np.float32, np.float64):
        samples = light.samples(points.astype(dtype))
        assert samples.scale.dtype == dtype and samples.direction.dtype == dtype
        assert np.allclose(samples.scale[0], expected, rtol=1e-6, atol=0)
    import drjit as dr

    mi = mitsuba()
    emitter = mi.load_dict(light.twin("textbook"))
    for point, value in zip(points, expected):
        it = dr.zeros(mi.Interaction3f) if dr.is_array_v(mi.Float) else mi.Interaction3f()
        it.p = mi.Point3f(*map(float, point))
        _, weight = emitter.sample_direction(it, mi.Point2f(0.5, 0.5))
        assert np.allclose(np.array(weight).ravel()[:3], value * np.array([2, 3, 4]), rtol=1e-6, atol=0)


def test_spot_on_a_floor_matches_the_closed_form_on_lit_pixels(shipped):
    scene, image, floor, value, lit, _ = shipped
    mask = floor & lit
    error = relative_error(image.per_light[..., 0, :], value)[mask]
    print(f"shipped scene: {mask.sum()} lit floor pixels, max relative error {error.max():.3g}, "
          f"mean {error.mean():.3g}")
    assert mask.sum() > 1000
    assert error.max() <= 1e-5


def test_quadratic_attenuation_and_a_fractional_exponent_match_the_closed_form():
    light = raster.SpotLight(position=(0.4, -0.3, 1.6), target=(-0.3, 0.2, 0), up=(1, 1, 0), intensity=(3, 2, 1),
                             exponent=2.5, cutoff=35, flaps={"y": [-0.4, 0.5]}, attenuation=[0.5, 0.3, 0.2])
    kd = np.array([0.6, 0.4, 0.2])
    scene = plane_scene(light, size=(64, 48))
    image = raster.render(scene, shading="phong", per_light=True)
    value, lit, margins = diffuse_closed_form(light, kd, plane_points(scene), np.array([0.0, 0.0, 1.0]))
    error = relative_error(image.per_light[..., 0, :], value)[lit]
    decided = {cut: int(np.sum(margins[cut] < 0)) for cut in ("cone", "y0", "y1")}
    print(f"plane: {lit.sum()} lit pixels, max relative error {error.max():.3g}; dark pixels per cut {decided}")
    assert lit.sum() > 300 and all(n > 0 for n in decided.values())
    assert error.max() <= 1e-5
    assert np.array_equal(image.per_light[..., 0, 0] > 0, lit)


def test_cone_edge_and_each_flap_cut_fall_where_the_closed_form_puts_them(shipped):
    _, image, floor, _, lit, margins = shipped
    band = floor & (np.min([np.abs(m) for m in margins.values()], axis=0) < 1e-9)
    raster_lit = image.per_light[..., 0, :].max(axis=-1) > 0
    judged = floor & ~band
    assert band.sum() == 0                       # no pixel centre of this scene lies on a cut
    assert np.array_equal(raster_lit[judged], lit[judged])
    for cut in CUTS:
        others = np.all([m >= 0 for name, m in margins.items() if name != cut], axis=0)
        alone = judged & others & (margins[cut] < 0)        # dark because of this cut only
        nearest = np.abs(margins[cut][judged & others]).min()
        print(f"{cut}: {alone.sum()} pixels dark by this cut alone; nearest pixel centre {nearest:.2g} from it")
        assert alone.sum() > 10


@pytest.mark.parametrize("cut", CUTS)
def test_each_cut_moves_with_its_bound_to_a_millionth(shipped, cut):
    """Put the cut a hair (1e-6 of a light-frame unit, 1e-5 degree for the cone) either side of
    the lit pixel centre nearest to it: the pixel is lit exactly when it is inside."""
    scene, _, floor, _, lit, margins = shipped
    light = scene.lights[0]
    params = spot_params(light)
    p = floor_points(scene)
    margin = np.where(floor & lit, margins[cut], np.inf)
    iy, ix = np.unravel_index(np.argmin(margin), margin.shape)
    eps = 1e-5 if cut == "cone" else 1e-6
    for side in (+1, -1):                        # +1: the centre inside by eps, -1: outside by eps
        changed = dict(params, flaps={a: list(b) for a, b in params["flaps"].items()})
        if cut == "cone":
            changed["cutoff"] = light.cutoff - margins["cone"][iy, ix] + side * eps
        else:
            axis, end = cut[0], int(cut[1])
            bound = light.flaps[axis][end] + (margins[cut][iy, ix] if end == 0 else -margins[cut][iy, ix])
            changed["flaps"][axis][end] = bound + (side * eps if end == 1 else -side * eps)
        assert (warn_closed_form(p[iy, ix], **changed)[0] > 0) == (side > 0)
        image = raster.render(scene.replace(lights=[raster.SpotLight(**changed)]), shading="phong", per_light=True)
        assert (image.per_light[iy, ix, 0, 0] > 0) == (side > 0), (cut, side)


def test_spot_matches_mitsubas_textbook_spot_plugin(shipped, mitsuba_reference):
    scene, image, _, _, _, _ = shipped
    ref = mitsuba_reference(scene)
    assert not ref.settings["shadows"] and np.array_equal(ref.object_id, image.object_id)
    ours, theirs = image.per_light[..., 0, :], ref.lights[..., 0, :]
    lit = (ours.max(axis=-1) > 0) | (theirs.max(axis=-1) > 0)
    error = relative_error(ours, theirs)[lit]
    print(f"raster vs Mitsuba textbook_spot: {lit.sum()} lit pixels (floor and box), max relative error "
          f"{error.max():.3g}, mean {error.mean():.3g}")
    assert lit.sum() > 1000 and np.array_equal(ours.max(axis=-1) > 0, theirs.max(axis=-1) > 0)
    assert error.max() <= 1e-5


def test_textbook_spot_under_mitsubas_direct_integrator_equals_the_reference(shipped, mitsuba_reference):
    scene = shipped[0]
    ref = mitsuba_reference(scene)
    direct = validation.direct(scene)
    reached = (ref.shadow[..., 0] < 0.5) & (ref.object_id >= 0)
    lit = reached & (ref.lights[..., 0, :].max(axis=-1) > 0)
    error = relative_error(direct, ref.lights[..., 0, :])[lit]
    print(f"Mitsuba direct vs reference integrator: max relative error {error.max():.3g} over {lit.sum()} pixels")
    assert error.max() <= 1e-5
    assert np.all(direct[reached & ~lit] == 0)
    assert np.all(direct[ref.shadow[..., 0] >= 0.5] == 0) and np.any(ref.shadow[..., 0] >= 0.5)


def test_validation_compare_passes_on_the_spotlight_scene(shipped, mitsuba_reference):
    scene = shipped[0]
    result = validation.compare(scene, reference=mitsuba_reference(scene), shading="phong")
    for name, value in result.table():
        print(f"{name}: {value}")
    assert result.passed, result.failures()
    assert result.physical is None and "no physical twin" in " ".join(result.notes)
    floor_profiles = [p for p in result.falloff if p.object == "floor"]
    assert {p.axis for p in floor_profiles} == {"row", "column"}
    for profile in floor_profiles:                  # each line crosses a cut: lit and dark samples
        lit = profile.closed_form.max(axis=1) > 0
        assert lit.any() and not lit.all()
    assert result.radiance["textbook_lit"]["pixels"] == np.count_nonzero(result.masks["away"] & result.masks["lit"])


def test_twins_and_digest():
    light = raster.load_scene(SCENE).lights[0]
    assert light.twin("physical") is None and "Mitsuba's spot" in light.physical_gap()
    twin = light.twin("textbook")
    assert twin["type"] == "textbook_spot" and (twin["x0"], twin["z1"]) == (-1.6, 3.5) and "y1" in twin
    scene = raster.load_scene(SCENE)
    physical = validation.to_mitsuba(scene, plugins="physical")
    assert "light 0" not in physical and validation.to_mitsuba(scene)["light 0"] == twin
    digests = {scene_digest(scene)}
    for change in ({"exponent": 5}, {"cutoff": 29}, {"up": [0, 1, 0.1]}, {"flaps": {"x": [-1.6, 1.0]}},
                   {"target": [-0.2, 0, -0.4]}, {"attenuation": "none"}):
        digests.add(scene_digest(scene.replace(lights=[raster.SpotLight(**{**spot_params(light), **change})])))
    assert len(digests) == 7


def _cone_in_map(light, angle, size=64):
    """Image points (n, 2) of rays at ``angle`` degrees from the axis, all around it, in a
    square map made from the light's shadow frustum."""
    camera = raster.Camera(**light.shadow_frustum(), size=(size, size))
    z = (light.target - light.position) / np.linalg.norm(light.target - light.position)
    u = np.cross(z, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    phi = np.linspace(0, 2 * np.pi, 128, endpoint=False)[:, None]
    a = np.radians(angle)
    rays = np.cos(a) * z + np.sin(a) * (np.cos(phi) * u + np.sin(phi) * np.cross(z, u))
    return camera.project(light.position + rays)


def test_shadow_frustum_holds_the_cone():
    light = raster.SpotLight((0.3, 2, 0.5), (0, 0, 0), up=(0, 0, -1), cutoff=30)
    frustum = light.shadow_frustum()
    assert frustum["fov"] == 60 and np.array_equal(frustum["eye"], light.position)
    assert np.array_equal(frustum["target"], light.target) and np.array_equal(frustum["up"], light.up)
    xy = _cone_in_map(light, 30)                   # the cone's edge touches the map's edges, inside
    assert np.all((xy >= -1e-9) & (xy <= 64 + 1e-9)) and np.max(np.abs(xy - 32)) > 31.9
    widest = raster.SpotLight((0.3, 2, 0.5), (0, 0, 0), up=(0, 0, -1), cutoff=60)   # MAX_SHADOW_VIEW: one view
    assert widest.shadow_frustum()["fov"] == 120
    xy = _cone_in_map(widest, 60)
    assert np.all((xy >= -1e-9) & (xy <= 64 + 1e-9)) and np.max(np.abs(xy - 32)) > 31.9
    for cutoff in (60.001, 90):                    # wider: no view holds it well (or at all), a cube does
        assert raster.SpotLight((0.3, 2, 0.5), (0, 0, 0), up=(0, 0, -1), cutoff=cutoff).shadow_frustum() is None


def test_samples_stay_finite_at_the_light_itself():
    light = raster.SpotLight((0, 1, 0), (0, 0, 0), up=(0, 0, -1), exponent=3)
    samples = light.samples(np.array([[0, 1, 0], [0, 0, 0]], dtype=np.float32))
    assert np.all(np.isfinite(samples.scale)) and samples.scale[0, 0] == 0 and samples.scale[0, 1] == 1


SPOT_FILE = """
[camera]
eye = [0, 2, 4]
target = [0, 0, 0]
size = [16, 12]

[[object]]
name = "floor"
shape = "polygon"
vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]

[[light]]
type = "spot"
name = "lamp"
position = [0, 3, 1]
target = [0, 0, 0]
up = [0, 0, -1]
intensity = [10, 9, 8]
exponent = 8
cutoff = 30
flaps = { x = [-1, 1], y = [-0.5, 0.5], z = [0.5, 10] }
attenuation = [0, 0, 1]
"""


def test_loader_round_trip(tmp_path):
    path = tmp_path / "spot.toml"
    path.write_text(SPOT_FILE)
    (light,) = raster.load_scene(path).lights
    assert isinstance(light, raster.SpotLight) and light.name == "lamp"
    assert light.position.tolist() == [0, 3, 1] and light.up.tolist() == [0, 0, -1]
    assert light.intensity.tolist() == [10, 9, 8] and (light.exponent, light.cutoff) == (8, 30)
    assert light.flaps == {"x": (-1, 1), "y": (-0.5, 0.5), "z": (0.5, 10)} and light.attenuation == (0, 0, 1)
    again = raster.SpotLight(**spot_params(light), name="lamp")
    assert again.digest() == light.digest() and repr(again) == repr(light)
    defaults = raster.SpotLight((0, 3, 1), (0, 0, 0))
    assert (defaults.exponent, defaults.cutoff, defaults.flaps, defaults.attenuation) == (0, 90, {}, "inverse-square")


@pytest.mark.parametrize("old, new, key, message", [
    ("position = [0, 3, 1]", "position = [0, 3]", "position", "expected 3 numbers"),
    ("target = [0, 0, 0]\nup", "target = [0, 3, 1]\nup", "target", "other than the position"),
    ("up = [0, 0, -1]", "up = [0, 3, 1]", "up", "across the axis"),
    ("intensity = [10, 9, 8]", "intensity = [10, -9, 8]", "intensity", ">= 0"),
    ("exponent = 8", "exponent = -1", "exponent", ">= 0"),
    ("exponent = 8", 'exponent = "sharp"', "exponent", "expected a number"),
    ("cutoff = 30", "cutoff = 0", "cutoff", "> 0"),
    ("cutoff = 30", "cutoff = 95", "cutoff", "<= 90"),
    ("x = [-1, 1]", "x = [1, -1]", "flaps", "flaps x: expected \\[x0, x1\\] with x0 < x1"),
    ("z = [0.5, 10]", "z = [0.5, 0.5]", "flaps", "flaps z: expected \\[z0, z1\\] with z0 < z1"),
    ("y = [-0.5, 0.5]", "w = [-0.5, 0.5]", "flaps", "unknown axis 'w' \\(expected x, y or z\\)"),
    ("y = [-0.5, 0.5]", "y = [-0.5, 0.5, 1]", "flaps", "flaps y: expected 2 numbers"),
    ("flaps = { x = [-1, 1], y = [-0.5, 0.5], z = [0.5, 10] }", "flaps = 3", "flaps", "expected a table"),
    ("attenuation = [0, 0, 1]", 'attenuation = "linear"', "attenuation", "expected one of"),
    ("attenuation = [0, 0, 1]", "attenuation = [0, 0, 0]", "attenuation", "at least one positive"),
    ('name = "lamp"', 'name = ""', "name", "non-empty string"),
])
def test_every_bad_spot_key_is_named(tmp_path, old, new, key, message):
    path = tmp_path / "spot.toml"
    assert old in SPOT_FILE
    path.write_text(SPOT_FILE.replace(old, new, 1))
    with pytest.raises(raster.SceneError) as info:
        raster.load_scene(path)
    text = str(info.value)
    print(text)
    assert re.match(rf"{re.escape(str(path))}: \[\[light\]\] #1: key '{key}': .*{message}", text), text
    assert "\n" not in text


def test_unknown_keys_and_a_default_up_along_the_axis_are_named(tmp_path):
    path = tmp_path / "spot.toml"
    path.write_text(SPOT_FILE.replace("exponent = 8", "beam = 8"))
    with pytest.raises(raster.SceneError, match=r"\[\[light\]\] #1: unknown key 'beam' \(expected one of: attenuation"):
        raster.load_scene(path)
    path.write_text(SPOT_FILE.replace("up = [0, 0, -1]\n", "").replace("position = [0, 3, 1]", "position = [0, 3, 0]"))
    with pytest.raises(raster.SceneError, match=r"\[\[light\]\] #1: spot light up: .*got \[0.0, 1.0, 0.0\] along"):
        raster.load_scene(path)
