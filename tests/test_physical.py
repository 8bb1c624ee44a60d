"""The physically based reference (validation.physical): each textbook term's physical
twin, the decomposition of the gap (model, indirect, fitted ambient, shadows), and the
switches that turn it on (compare, assert_matches_mitsuba, the command line)."""

import json

import numpy as np
import pytest

import raster
import validation
from raster import SceneError
from validation import physical
from validation.cli import main

from conftest import pixel_rays

SCENES = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenes"


def albedo(c, n, incidence, kind, steps=300):
    """The directional albedo int c cos^n(alpha) cos(theta_o) d omega_o of a Blinn (N.H) or
    Phong (V.R) lobe, by the midpoint rule over the hemisphere (independent of the code)."""
    theta = (np.arange(steps) + 0.5) / steps * np.pi / 2
    phi = (np.arange(2 * steps) + 0.5) / (2 * steps) * 2 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    wo = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    wi = np.array([np.sin(incidence), 0.0, np.cos(incidence)])
    if kind == "blinn":
        h = wo + wi
        cos = h[..., 2] / np.linalg.norm(h, axis=-1)
    else:
        cos = wo @ np.array([-wi[0], -wi[1], wi[2]])
    weight = np.sin(t) * (np.pi / 2 / steps) * (np.pi / steps)
    return float(np.sum(c * np.maximum(cos, 0) ** n * wo[..., 2] * weight))


@pytest.mark.parametrize("kind", ["blinn", "phong"])
@pytest.mark.parametrize("n", [1, 5, 25, 100])
def test_the_lobe_normalisation_makes_the_albedo_one_at_normal_incidence_and_less_elsewhere(kind, n):
    c = physical.lobe_normalisation(n, kind)
    normal = albedo(c, n, 0.0, kind)
    print(f"{kind} n={n}: albedo at normal incidence {normal:.6f}")
    assert abs(normal - 1) < 1e-3                       # the quadrature's error: 1e-5 (n = 1) .. 1e-4 (n = 100)
    assert all(albedo(c, n, np.radians(a), kind) < normal for a in (30, 60, 80))


def test_the_common_blinn_approximation_would_reflect_more_than_it_receives():
    approximation = (5 + 8) / (8 * np.pi)
    print(f"(n+8)/(8 pi) at n = 5: albedo {albedo(approximation, 5, 0.0, 'blinn'):.4f}")
    assert albedo(approximation, 5, 0.0, "blinn") > 1.05
    assert physical.lobe_normalisation(5, "blinn") < approximation


def test_kd_plus_ks_above_one_is_scaled_down_and_named():
    kd, ks, s = physical.energy_conserving([0.8, 0.2, 0.1], [0.4, 0.4, 0.4])
    assert s == pytest.approx(1.2)
    assert np.allclose(kd + ks, np.array([1.2, 0.6, 0.5]) / 1.2) and np.allclose(kd / ks, [2, 0.5, 0.25])
    obj = raster.Object("bright", raster.mesh.sphere(), raster.Material("bright", kd=[0.8, 0.2, 0.1], ks=0.4))
    bsdf, notes = physical.material_twin(obj)
    assert bsdf["type"] == "normalised" and np.allclose(np.add(bsdf["kd"], bsdf["ks"]).max(), 1.0)
    assert notes and "1.2" in notes[0]
    assert physical.energy_conserving([0.5] * 3, [0.5] * 3)[2] == 1.0


# ----------------------------------------------------------------------------- Mitsuba


def sphere_scene(material, lights=(), size=(33, 33), extra=()):
    camera = raster.Camera(eye=(0, 0, 4), target=(0, 0, 0), fov=32, size=size)
    return raster.Scene(camera, [raster.Object("ball", raster.mesh.sphere(radius=1, segments=96, rings=48),
                                               material), *extra], list(lights))


def furnace(scene, spp):
    """Physical render, one bounce, inside a white environment of radiance 1: each pixel
    is the surface's directional albedo towards the eye."""
    from validation.variant import mitsuba

    mi = mitsuba()
    d = physical.to_physical(scene, spp, max_depth=2, sampler="independent")
    d["white"] = {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}
    return np.array(mi.render(mi.load_dict(d), spp=spp, seed=3), dtype=np.float64)[..., :3]


@pytest.mark.parametrize("kind", ["blinn", "phong"])
def test_the_normalised_bsdf_reflects_its_albedo_in_a_white_furnace(kind):
    """eval, sample and pdf together: Mitsuba's multiple importance sampling of the
    environment and of the BSDF returns the lobe's albedo (the test's own quadrature)."""
    n = 12
    scene = sphere_scene(raster.Material("glossy", kd=0.3, ks=0.7, ns=n, specular=kind))
    image = furnace(scene, 256)
    ref = validation.reference(scene)
    seen = ref.object_id == 0
    cos = np.sum(ref.normal * (scene.camera.eye - ref.position), axis=-1) / np.linalg.norm(
        scene.camera.eye - ref.position, axis=-1)
    c = physical.lobe_normalisation(n, kind)
    rows, cols = np.nonzero(seen & (cos > 0.3))
    pick = np.arange(0, len(rows), 9)
    expected = np.array([0.3 + 0.7 * albedo(c, n, np.arccos(cos[r, k]), kind, steps=100)
                         for r, k in zip(rows[pick], cols[pick])])
    error = image[rows[pick], cols[pick]].mean(axis=-1) - expected
    print(f"{kind}: furnace - quadrature over {len(pick)} pixels (256 spp): mean {error.mean():+.4f}, RMS "
          f"{np.sqrt(np.mean(error ** 2)):.4f} (the noise)")
    assert abs(error.mean()) < 0.005 and np.sqrt(np.mean(error ** 2)) < 0.03


def test_an_open_glossy_surface_reflects_the_same_seen_from_either_side():
    from validation.variant import mitsuba

    mi = mitsuba()
    images = []
    for vertices in ([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]):
        camera = raster.Camera(eye=(0, 1.5, 2.5), target=(0, 0, 0), fov=40, size=(24, 19))
        scene = raster.Scene(camera, [raster.Object("pane", raster.mesh.polygon(vertices),
                                                    raster.Material("g", kd=0.3, ks=0.6, ns=20))],
                             [raster.PointLight((0.3, 1, 0.5), (2, 2, 2))])
        images.append(np.array(mi.render(mi.load_dict(physical.to_physical(scene, 16, 2)), spp=16, seed=2)))
    print(f"front and back windings: mean {images[0].mean():.5f} and {images[1].mean():.5f}")
    assert images[0].mean() > 0.1 and np.allclose(images[0], images[1], rtol=1e-5, atol=1e-6)


def ball_on_floor(lights, floor_kd=0.5, size=(48, 37), floor=True, ambient=0.05):
    camera = raster.Camera(eye=(0, 1.2, 4), target=(0, 0.5, 0), fov=40, size=size)
    objects = [raster.Object("ball", raster.mesh.sphere((0, 0.6, 0), 0.6), raster.Material("m", kd=[0.6, 0.5, 0.4]))]
    if floor:
        objects.append(raster.Object("floor", raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]),
                                     raster.Material("f", kd=floor_kd)))
    return raster.Scene(camera, objects, lights, ambient=(ambient,) * 3)


POINT_AND_SUN = [raster.PointLight((1, 2.5, 1.5), (4, 4, 4)), raster.DirectionalLight((-0.3, -1, -0.4), (0.5,) * 3)]


def test_textbook_and_physical_direct_light_agree_within_the_noise_on_a_diffuse_inverse_square_scene(
        reference_cache):
    """Diffuse k_d, an inverse-square point light (pi I_l) and a directional one (pi I_l),
    one bounce: the textbook's direct light is the physical one, pixel by pixel, within
    the physical render's own noise (128 stratified samples per pixel)."""
    gap = physical.physical_gap(ball_on_floor(POINT_AND_SUN), spp=16, cache=reference_cache)
    m = gap.mask
    difference = (gap.direct.mean[m] - gap.textbook[m]).mean(axis=-1)
    noise = gap.direct.noise[m].mean(axis=-1)
    level = gap.textbook[m].mean()
    z = np.abs(difference) / np.maximum(noise, 1e-6 * level)
    model = gap.metrics["model_gap"]
    print(f"{m.sum()} pixels, {gap.metrics['settings']['spp']} spp: mean |physical - textbook| "
          f"{np.abs(difference).mean() / level:.2e} of the mean radiance, noise {noise.mean() / level:.2e}; "
          f"|difference| / noise: 99th percentile {np.percentile(z, 99):.2f}, max {z.max():.2f}; model gap RMS "
          f"{model['value']['rms']:.2e}, net {model['value']['net']:+.2e} ± {model['noise']['net']:.1e}")
    assert noise.mean() / level < 2e-3                   # the check has teeth: the noise is small
    assert np.percentile(z, 99) < 5 and z.max() < 8
    assert np.abs(difference).mean() < 2 * noise.mean()
    assert abs(model["value"]["net"]) < 4 * model["noise"]["net"] + 1e-5
    assert model["value"]["rms"] < 3e-3
    assert gap.metrics["attenuation_gap"]["value"]["rms"] == 0


def test_an_area_light_agrees_with_its_physical_twin_away_from_the_penumbra(reference_cache):
    lamp = raster.AreaLight([[-0.5, 2.5, -0.5], [0.5, 2.5, -0.5], [0.5, 2.5, 0.5], [-0.5, 2.5, 0.5]], (6, 6, 6),
                            samples=8)
    gap = physical.physical_gap(ball_on_floor([lamp]), spp=16, cache=reference_cache)
    lit = gap.mask & (gap.physical_shadows[..., 0] == 0) & (gap.shadows[..., 0] == 0)
    difference = (gap.direct.mean[lit] - gap.textbook[lit]).mean(axis=-1)
    noise = gap.direct.noise[lit].mean(axis=-1)
    level = gap.textbook[lit].mean()
    print(f"{lit.sum()} fully lit pixels: mean physical - textbook {difference.mean() / level:+.2e} of the mean "
          f"radiance (noise of that mean {np.sqrt(np.sum(noise ** 2)) / len(noise) / level:.1e}), mean |.| "
          f"{np.abs(difference).mean() / level:.2e}, pixel noise {noise.mean() / level:.2e}")
    assert abs(difference.mean()) < 4 * np.sqrt(np.sum(noise ** 2)) / len(noise) + 1e-3 * level
    assert np.abs(difference).mean() < 2 * noise.mean()
    penumbra = gap.metrics["shadows"][0]
    print(f"penumbra: {penumbra['penumbra_pixels']} pixels, mean |textbook (8 x 8 points) - physical| "
          f"{penumbra['penumbra_difference']:.4f}")
    assert penumbra["penumbra_pixels"] > 20 and 0 < penumbra["penumbra_difference"] < 0.03


@pytest.fixture(scope="module")
def convex(reference_cache):
    """One diffuse ball under a point light, nothing around it."""
    return physical.physical_gap(ball_on_floor(POINT_AND_SUN[:1], floor=False, size=(32, 25)), spp=4,
                                 cache=reference_cache)


def test_the_indirect_gap_vanishes_with_nothing_to_bounce_off(convex):
    m = convex.metrics
    print(f"indirect gap: net {m['indirect_gap']['value']['net']:.2e}, RMS {m['indirect_gap']['value']['rms']:.2e}; "
          f"largest |global - direct| {np.abs(convex.indirect).max():.2e}")
    assert np.all(convex.indirect == 0)
    assert m["indirect_gap"]["value"] == {"net": 0.0, "rms": 0.0}
    assert np.all(convex.fitted_ambient == 0)


def test_the_indirect_gap_grows_with_the_albedo_of_what_is_around(reference_cache):
    albedos = (0.0, 0.45, 0.9)
    gaps = [physical.physical_gap(ball_on_floor(POINT_AND_SUN[:1], floor_kd=rho, size=(32, 25)), spp=4,
                                  cache=reference_cache) for rho in albedos]
    net = [g.metrics["indirect_gap"]["value"]["net"] for g in gaps]
    noise = [g.metrics["indirect_gap"]["noise"]["net"] for g in gaps]
    # the light the floor sends to the ball: first order in the floor's albedo
    on_ball = [g.indirect[g.mask & (g.object_id == 0)].sum() for g in gaps]
    print("floor albedo " + ", ".join(map(str, albedos)) + ": indirect gap " +
          ", ".join(f"{n:.4f} ± {e:.4f}" for n, e in zip(net, noise)) +
          "; bounced light on the ball / albedo " + ", ".join(f"{b / r:.3f}" for b, r in zip(on_ball[1:], albedos[1:])))
    assert net[0] == 0 and on_ball[0] == 0
    assert all(b - a > 3 * (ea + eb) for a, b, ea, eb in zip(net, net[1:], noise, noise[1:]))
    assert 1 <= (on_ball[2] / 0.9) / (on_ball[1] / 0.45) < 1.15


def test_the_fitted_ambient_is_the_least_squares_fit():
    rng = np.random.default_rng(1)
    ka = rng.random((20, 30, 3))
    indirect = ka * [0.3, 0.2, 0.1] + 0.01 * rng.standard_normal((20, 30, 3))
    mask = rng.random((20, 30)) > 0.3
    fitted = physical.fit_ambient(ka, indirect, mask)
    for c in range(3):
        expected = np.linalg.lstsq(ka[mask][:, c:c + 1], indirect[mask][:, c], rcond=None)[0][0]
        assert fitted[c] == pytest.approx(expected, rel=1e-12)


# ----------------------------------------------------------------------------- lights without a twin


def test_a_spot_is_a_point_of_radiant_intensity_pi_i0_cos_p_inside_its_cone(reference_cache):
    """Warn's spot's physical twin on a diffuse floor, against the closed form
    k_d I_0 cos^p(gamma) cos(theta) / d^2 computed here; its flaps and quadratic
    attenuation have no twin and are named."""
    spot = raster.SpotLight((0.3, 2.0, 0.2), (0, 0, 0), up=(0, 0, -1), intensity=(3, 2, 1), exponent=6, cutoff=35,
                            flaps={"x": [-0.3, 0.3]}, attenuation=[1, 0.2, 0.5])
    scene = ball_on_floor([spot], floor_kd=0.5, ambient=0.0).replace(
        objects=ball_on_floor([spot]).objects[1:])
    gap = physical.physical_gap(scene, spp=4, cache=reference_cache)
    cam, k = scene.camera, 8                          # the closed form averaged on k x k points per pixel
    rays = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, (k * cam.width, k * cam.height))
    p = cam.eye + rays * (-cam.eye[1] / rays[..., 1:2])   # on the floor, y = 0
    to_point = p - spot.position
    d = np.linalg.norm(to_point, axis=-1)
    axis = (spot.target - spot.position) / np.linalg.norm(spot.target - spot.position)
    cos_gamma = (to_point @ axis) / d
    value = np.maximum(cos_gamma, 0) ** 6 * (-to_point[..., 1] / d) / d ** 2 * (cos_gamma >= np.cos(np.radians(35)))
    value = value.reshape(cam.height, k, cam.width, k).mean(axis=(1, 3))
    expected = 0.5 * np.array([3, 2, 1]) * value[..., None]
    cos_gamma = cos_gamma.reshape(cam.height, k, cam.width, k).mean(axis=(1, 3))
    inside = gap.mask & (np.abs(np.degrees(np.arccos(np.clip(cos_gamma, -1, 1))) - 35) > 4)
    difference = (gap.direct.mean - expected)[inside]
    z = np.abs(difference) / np.maximum(gap.direct.noise[inside], 1e-9)
    bright = expected[inside] > 0.1 * expected.max()
    ratio = np.sum(gap.direct.mean[inside][bright]) / np.sum(expected[inside][bright])
    print(f"{inside.sum()} pixels ({gap.metrics['settings']['spp']} spp): physical / closed form {ratio:.5f} where "
          f"brighter than 10 % of the peak; |difference| / noise 99th percentile {np.percentile(z, 99):.2f}, largest "
          f"|difference| {np.abs(difference).max() / expected.max():.2e} of the peak")
    assert abs(ratio - 1) < 2e-3
    assert np.percentile(z, 99) < 5
    notes = " ".join(gap.notes)
    assert "Warn's spot as a point of radiant intensity pi I_0 cos^p" in notes
    assert "flaps ['x'] have no physical twin" in notes and "attenuation (1.0, 0.2, 0.5) has no physical twin" in notes


# ----------------------------------------------------------------------------- the Cornell box


def cornell(size=(48, 47)):
    return raster.load_scene(SCENES / "cornell.toml").with_size(size)


@pytest.fixture(scope="module")
def cornell_gap(reference_cache):
    return physical.physical_gap(cornell(), spp=4, cache=reference_cache)


def test_the_cornell_gap_is_the_same_run_to_run(cornell_gap, reference_cache):
    again = physical.physical_gap(cornell(), spp=4, cache=reference_cache)
    m = cornell_gap.metrics
    print(f"Cornell box 48 x 47, {m['settings']['spp']} spp: model gap RMS {m['model_gap']['value']['rms']:.4f} ± "
          f"{m['model_gap']['noise']['rms']:.4f}, indirect gap {m['indirect_gap']['value']['net']:.4f} ± "
          f"{m['indirect_gap']['noise']['net']:.4f} of the light, fitted I_a {np.round(cornell_gap.fitted_ambient, 3)} "
          f"± {np.round(m['fitted_ambient']['noise'], 3)}, leaving RMS {m['fitted_residual']['value']['rms']:.4f}")
    assert json.dumps(again.metrics) == json.dumps(m)
    assert np.array_equal(again.global_.mean, cornell_gap.global_.mean)


@pytest.mark.slow
def test_another_seed_moves_the_cornell_numbers_by_about_their_noise(cornell_gap, reference_cache):
    other = physical.physical_gap(cornell(), spp=4, seed=1, cache=reference_cache).metrics
    m = cornell_gap.metrics
    for name in ("model_gap", "indirect_gap", "fitted_residual"):
        for key in ("net", "rms"):
            a, b = m[name]["value"][key], other[name]["value"][key]
            noise = np.hypot(m[name]["noise"][key], other[name]["noise"][key])
            print(f"{name} {key}: seed 0 {a:.4f}, seed 1 {b:.4f}, noise {noise:.4f}")
            assert abs(a - b) < 6 * noise + 1e-3 * abs(a)
    assert np.allclose(m["fitted_ambient"]["value"], other["fitted_ambient"]["value"], rtol=0.03)


def test_inverse_square_changes_only_the_attenuation():
    spot = raster.SpotLight((0, 2, 0), (0, 0, 0), up=(0, 0, -1), intensity=(3, 2, 1), exponent=6, cutoff=35,
                            flaps={"x": [-0.3, 0.3]}, attenuation="none", name="spot")
    scene = ball_on_floor([*POINT_AND_SUN, raster.PointLight((1, 1, 1), (2, 2, 2), [1, 0.5, 0.8], name="q"), spot])
    changed = physical.inverse_square(scene)
    assert changed.lights[:2] == scene.lights[:2]
    assert [light.attenuation for light in changed.lights[2:]] == ["inverse-square"] * 2
    assert changed.light_names == scene.light_names
    assert repr(changed.lights[3]).replace("'inverse-square'", "'none'") == repr(spot)
    assert physical.inverse_square(ball_on_floor(POINT_AND_SUN)).lights == tuple(POINT_AND_SUN)


def test_on_the_cornell_diffuse_surfaces_the_physical_direct_light_is_the_textbook_with_inverse_square(cornell_gap):
    """The model gap on diffuse surfaces is the quadratic light made 1/d^2, no more: the
    physical direct light there equals the textbook reference of inverse_square(scene)."""
    scene, g, m = cornell(), cornell_gap, cornell_gap.mask
    diffuse = m & (g.object_id != [o.name for o in scene.objects].index("short box"))
    difference = (g.direct.mean - g.attenuation)[diffuse].mean(axis=-1)
    noise = g.direct.noise[diffuse].mean(axis=-1)
    z = np.abs(difference) / np.maximum(noise, 1e-9)
    print(f"diffuse surfaces, {diffuse.sum()} pixels: physical direct - textbook with 1/d^2, |.| / noise 99th "
          f"percentile {np.percentile(z, 99):.2f}; mean {difference.mean():+.2e} (noise of the mean "
          f"{np.sqrt(np.sum(noise ** 2)) / len(noise):.1e})")
    assert np.percentile(z, 99) < 5
    assert abs(difference.mean()) < 4 * np.sqrt(np.sum(noise ** 2)) / len(noise)


def test_the_fitted_ambient_removes_part_of_the_cornell_indirect_gap_not_all(cornell_gap):
    m = cornell_gap.metrics
    indirect, left = m["indirect_gap"]["value"]["rms"], m["fitted_residual"]["value"]["rms"]
    print(f"indirect RMS {indirect:.4f}, after the fitted ambient {left:.4f} (R^2 {m['fitted_r2']['value']:.3f}); "
          f"with the scene's I_a {m['scene_ambient_residual']['value']['rms']:.4f}")
    assert left < 0.5 * indirect                         # it helps ...
    assert left > 20 * m["fitted_residual"]["noise"]["rms"]        # ... but corners and bleeding remain
    assert m["fitted_residual_colour"]["value"]["rms"] > 10 * m["fitted_residual_colour"]["noise"]["rms"]
    assert m["scene_ambient_residual"]["value"]["rms"] > left      # the file's I_a is no fit
    perturbed = [cornell_gap.fitted_ambient * f for f in (0.95, 1.05)]
    residual = [np.sum((cornell_gap.indirect - cornell_gap.ka * ia)[cornell_gap.mask] ** 2) for ia in perturbed]
    best = np.sum((cornell_gap.indirect - cornell_gap.fitted)[cornell_gap.mask] ** 2)
    assert best < min(residual)


# ----------------------------------------------------------------------------- turning it on


@pytest.fixture(scope="module")
def compared(reference_cache):
    """The raster (shadow volumes) against Mitsuba on a small Cornell box, with the gap."""
    return validation.compare(cornell((32, 31)), shadows="volume", physical_gap={"spp": 4}, cache=reference_cache)


def test_compare_with_physical_gap_measures_it_and_makes_a_report_section(compared):
    gap = compared.gap
    assert json.loads(json.dumps(gap.metrics))["indirect_gap"]["value"]["net"] > 0.2
    title, sentence, images, metrics = gap.section()
    assert title and "ambient" in sentence and "replaced or left out" in metrics
    assert all(isinstance(v, str) for v in metrics.values())
    for caption, image in images.items():
        assert image.dtype == np.uint8 and image.shape == (31, 32, 3), caption
    rows = dict(compared.table())
    assert "physical gap: model gap (physical - textbook direct)" in rows
    assert "attenuation (1.0, 0.5, 0.8) has no physical twin: 1/d^2 instead" in rows["physical gap: replaced or left out"]
    shadows = gap.metrics["shadows"]
    print("volume shadows vs physical: " + ", ".join(f"light {s['light']}: mean |difference| {s['mean_difference']:.4f}"
                                                    for s in shadows))
    assert all(s["mean_difference"] == 0 and s["pixels"] > 0 for s in shadows)   # exact for point lights
    assert compared.passed


def test_the_report_shows_the_gap_as_a_section_and_in_metrics_json(compared, tmp_path):
    assert [s.title for s in compared.sections] == [compared.gap.section().title]
    index = validation.write_report(compared, tmp_path / "report")
    assert compared.gap.section().title in index.read_text()
    saved = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert saved["physical_gap"]["indirect_gap"]["value"]["net"] == pytest.approx(
        compared.gap.metrics["indirect_gap"]["value"]["net"])


def test_without_shadows_the_gap_counts_every_shadow_as_misplaced_light(reference_cache, compared):
    unshadowed = physical.physical_gap(cornell((32, 31)), shadows=np.zeros_like(compared.gap.shadows),
                                       shadow_method="none", spp=4, cache=reference_cache).metrics["shadows"]
    print("no shadows: " + ", ".join(f"light {s['light']}: mean |difference| {s['mean_difference']:.4f}, misplacing "
                                     f"{100 * s['misplaced']:.2f} % of the light" for s in unshadowed))
    assert all(s["mean_difference"] > 0.01 and s["misplaced"] > 0 for s in unshadowed)


def test_assert_matches_mitsuba_passes_physical_gap_through(assert_matches_mitsuba):
    result = assert_matches_mitsuba(ball_on_floor(POINT_AND_SUN[:1], size=(24, 19)), physical_gap={"spp": 4})
    assert result.gap is not None and result.gap.metrics["pixels"] > 0
    assert validation.compare(ball_on_floor(POINT_AND_SUN[:1], size=(24, 19))).gap is None


@pytest.mark.parametrize("value", ["yes", {"samples": 4}, 3])
def test_a_bad_physical_gap_option_is_named(value):
    with pytest.raises(SceneError, match="physical_gap"):
        validation.compare(ball_on_floor(POINT_AND_SUN[:1], size=(8, 7)), physical_gap=value)


def test_a_stratified_physical_render_needs_a_square_sample_count():
    with pytest.raises(SceneError, match="perfect square"):
        physical.physical_gap(ball_on_floor(POINT_AND_SUN[:1], size=(8, 7)), spp=5)
    with pytest.raises(SceneError, match="shadows: expected shape"):
        physical.physical_gap(ball_on_floor(POINT_AND_SUN[:1], size=(8, 7)), shadows=np.zeros((7, 8, 3)))


def test_the_command_line_measures_the_gap_and_draws_the_figure(tmp_path, capsys):
    figure = tmp_path / "gap.png"
    assert main(["compare", str(SCENES / "cornell.toml"), "--size", "16x15", "--physical", "--physical-spp", "1",
                 "--figure", str(figure)]) == 0
    out = capsys.readouterr().out
    assert "physical gap: indirect gap (physical global - direct): RMS" in out
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["compare", str(SCENES / "cornell.toml"), "--figure", str(figure)]) == 2
    assert "need --physical" in capsys.readouterr().err
