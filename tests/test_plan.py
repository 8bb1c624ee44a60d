"""The planner: each exact choice checked against the full method it replaces, the shadow
test against shadow volumes, the error measure against closed forms, targets and budgets."""

import glob
import sys

import numpy as np
import pytest

import raster
from raster.plan import (SAFETY, TIME_FLOOR_S, TIME_TOLERANCE, candidates, config, image_error, plan, predicted_errors,
                         predicted_seconds, shadow_casters, with_samples)


def _block_scene(lights):
    block = raster.mesh.box((0, 0.5, 0), (1, 1, 1))
    ground = raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]])
    cam = raster.Camera((2, 2, 3), (0, 0.4, 0), (0, 1, 0), 50, (48, 36))
    objects = [raster.Object("block", block, raster.Material("a", kd=(0.5, 0.4, 0.3))),
               raster.Object("ground", ground, raster.Material("b", kd=(0.3, 0.3, 0.3)))]
    return raster.Scene(cam, objects, lights, ambient=(0.1, 0.1, 0.1))


def test_one_convex_object_needs_only_backface_detection_and_no_shadow_pass():
    scene = raster.load_scene("scenes/polyhedron.toml").with_size((80, 80))
    p = plan(scene)
    assert (p.hsr, p.shading, p.shadows) == ("backface", "phong", "none")
    assert "convex" in p.why["hsr"] and "no occluder" in p.why["shadows"]
    cheap = p.render(scene)
    full = raster.render(scene, hsr="zbuffer", shading="phong", shadows="volume")
    assert np.array_equal(cheap.object_id, full.object_id)
    assert np.array_equal(cheap.rgb, full.rgb)            # the volumes block nothing either
    assert not full.shadow.any()


def test_flat_or_gouraud_is_chosen_only_where_it_is_exact():
    scene = _block_scene([raster.DirectionalLight((-0.3, -1, -0.5), (1, 1, 1))])
    p = plan(scene)
    assert p.hsr == "zbuffer" and p.shading in ("flat", "gouraud") and p.shadows == "volume"
    cheap = p.render(scene).rgb
    phong = raster.render(scene, shading="phong", shadows="volume").rgb
    print("largest relative difference of the exact cheap mode:", np.abs(cheap - phong).max() / phong.max())
    assert np.allclose(cheap, phong, rtol=1e-5, atol=0)
    # a point light breaks the condition, and flat and Gouraud shading are then visibly wrong
    scene = scene.replace(lights=[raster.PointLight((1, 2, 1), (3, 3, 3))])
    assert plan(scene).shading == "phong" and "finite distance" in plan(scene).why["shading"]
    phong = raster.render(scene, shading="phong").rgb
    for mode in ("flat", "gouraud"):
        assert np.abs(raster.render(scene, shading=mode).rgb - phong).max() > 0.01


def test_smooth_surfaces_and_specular_need_phong():
    p = plan(raster.load_scene("scenes/directional.toml"))
    assert p.hsr == "zbuffer" and p.shading == "phong"
    assert "curved" in p.why["shading"] and "specular" in p.why["shading"]


def test_transparency_needs_the_abuffer():
    scene = raster.load_scene("scenes/cornell.toml")
    glass = scene.objects[-1].with_material(raster.Material("glass", kd=(0.5, 0.5, 0.5), kt=0.5))
    scene = scene.replace(objects=scene.objects[:-1] + (glass,))
    assert plan(scene).hsr == "abuffer"


def test_a_floor_cannot_shadow_what_stands_on_it_and_a_ball_far_off_the_light_casts_nothing():
    light = raster.PointLight((0, 3, 0), (5, 5, 5))
    pairs = shadow_casters(_block_scene([light]))[0]
    assert ("block", "ground") in pairs and ("ground", "block") not in pairs
    assert ("block", "block") not in pairs and ("ground", "ground") not in pairs
    far = raster.Object("far", raster.mesh.sphere((3, 0.5, -6), 0.3), raster.Material("c"))
    scene = _block_scene([light])
    scene = scene.replace(objects=scene.objects + (far,))
    pairs = shadow_casters(scene)[0]
    assert not any("far" in pair for pair in pairs)
    img = raster.render(scene, shadows="volume")
    assert not img.shadow[img.object_id == 2].any()          # the volumes agree: nothing shadows the far ball
    assert img.shadow[img.object_id == 1].any()               # while the block does shadow the ground


def test_a_concave_closed_mesh_can_shadow_itself_and_a_convex_one_cannot():
    l_shape = raster.mesh.Mesh(*_l_prism())
    convex = raster.mesh.box((0, 0, 0), (1, 2, 3))
    sphere = raster.mesh.sphere((0, 0, 0), 1)
    meshes = [("l", l_shape), ("box", convex), ("ball", sphere)]
    # faceted (each face its own corners, as `smooth = false` loads a mesh): the same answers
    meshes += [(name + " faceted", mesh.faceted()) for name, mesh in meshes]
    objects = [raster.Object(n, m) for n, m in meshes]
    for obj in objects:
        assert obj.mesh.closed
    cam = raster.Camera((0, 0, 20), (0, 0, 0), (0, 1, 0), 40, (16, 16))
    for obj in objects:
        pairs = shadow_casters(raster.Scene(cam, [obj], [raster.PointLight((0, 5, 5), (1, 1, 1))]))[0]
        assert ((obj.name, obj.name) in pairs) == (not obj.mesh.is_convex)


def _l_prism():
    """An L-shaped closed prism (counter-clockwise outline, extruded along z)."""
    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    n = len(outline)
    vertices = np.concatenate([np.c_[outline, np.zeros(n)], np.c_[outline, np.ones(n)]])
    caps = [[0, 2, 1], [0, 3, 2], [0, 5, 3], [3, 5, 4]]
    faces = caps + [[a + n for a in f[::-1]] for f in caps]
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, j + n], [i, j + n, i + n]]
    return vertices, np.array(faces)


def test_auto_renders_as_the_plan_says():
    scene = raster.load_scene("scenes/shadow_box.toml").with_size((60, 45))
    p = plan(scene)
    img = raster.render(scene, hsr="auto", shading="auto", shadows="auto")
    assert (img.stats["hsr"], img.stats["shading"], img.stats["shadows"]) == (p.hsr, p.shading, p.shadows)
    assert img.stats["choice"] == p
    assert np.array_equal(img.rgb, raster.render(scene, p.hsr, p.shading, p.shadows).rgb)


def test_image_error_against_closed_forms():
    ids = np.full((6, 8), -1, dtype=np.int32)
    ids[1:5, 1:7] = 0
    ids[1:5, 4:7] = 1
    truth = np.where(ids[..., None] >= 0, 0.5, 0.0) * np.ones(3)
    unshadowed = 2 * truth                 # the truth is half in shadow everywhere
    rgb = 1.1 * truth                      # 10 % too bright on every covered pixel
    e = image_error(rgb, truth, unshadowed, ids)
    # every pixel is within one of the 24 object pixels: all 48 covered; each object pixel
    # is off by |0.05 (1,1,1)| / |1.0 (1,1,1)| = 0.05, the background by nothing
    assert e["error"] == pytest.approx(0.05 * 24 / 48, rel=1e-12)
    # interior: (2, 2), (3, 2), (2, 5), (3, 5), away from the background and the 0 / 1 boundary
    assert e["error_interior"] == pytest.approx(0.05, rel=1e-12)
    assert e["error_edges"] == pytest.approx(0.05 * 20 / 44, rel=1e-12)
    # where no light reaches (unshadowed 0 everywhere) the error is absolute
    dark = image_error(rgb + 0.01, np.zeros_like(truth), np.zeros_like(truth), ids)
    assert dark["error"] == pytest.approx(np.sqrt(3) * (24 * 0.56 + 24 * 0.01) / 48, rel=1e-12)


def test_area_lights_are_resampled_and_other_lights_kept():
    scene = raster.load_scene("scenes/area.toml")
    more = with_samples(scene, 7)
    assert more.lights[0].grid == 7 and len(more.lights[0].points) == 49
    assert np.array_equal(more.lights[0].vertices, scene.lights[0].vertices)
    point = _block_scene([raster.PointLight((0, 3, 0), (1, 1, 1))])
    assert with_samples(point, 3).lights[0] is point.lights[0]


def test_the_time_model_grows_with_what_is_modelled():
    scene = raster.load_scene("scenes/area.toml").with_size((80, 60))
    base = config("zbuffer", "phong", "volume", 2)
    assert predicted_seconds(scene, base.replace(samples=4)) > predicted_seconds(scene, base)
    assert predicted_seconds(scene, base.replace(hsr="abuffer")) > predicted_seconds(scene, base)
    assert predicted_seconds(scene, base.replace(shadows="none")) < predicted_seconds(scene, base)
    maps = [predicted_seconds(scene, config("zbuffer", "phong", "map", 2, map_resolution=r)) for r in (256, 1024)]
    assert maps[0] < maps[1]
    assert predicted_seconds(scene.with_size((160, 120)), base) > predicted_seconds(scene, base)


def test_candidates_cover_every_method_mode_and_shadow_method_and_include_the_plan():
    scene = raster.load_scene("scenes/area.toml").with_size((80, 60))
    found = candidates(scene)
    assert {c.hsr for c in found} >= {"zbuffer", "scanline", "warnock", "abuffer"}
    assert {c.shading for c in found} == {"flat", "gouraud", "phong"}
    assert {c.shadows for c in found} == {"none", "map", "volume"}
    assert {c.samples for c in found} >= {1, 2, 4, 8}
    assert plan(scene).config in found


@pytest.mark.parametrize("name, width", [("area", 160), ("directional", 80), ("cornell", 80)])
def test_the_predicted_aliasing_is_near_one_samples_error_against_an_8x8_average(name, width):
    # The planner measures one sample against a 2 x 2 average; the check renders 8 x 8. At
    # 160 pixels the area light's lamp is resolved as it is not at half that size.
    scene = raster.load_scene(f"scenes/{name}.toml")
    scene = scene.with_size((width, round(width * scene.camera.height / scene.camera.width)))
    _, parts = predicted_errors(scene, candidates(scene))
    w, h = scene.camera.size
    ref = config("zbuffer", "phong", "volume", 4 if name == "area" else None)

    def average(cfg):
        return cfg.render(scene.with_size((8 * w, 8 * h))).rgb.reshape(h, 8, w, 8, 3).mean(axis=(1, 3))

    one = ref.render(scene)
    truth = image_error(one.rgb, average(ref), average(ref.replace(shadows="none")), one.object_id)["error"]
    ratio = parts["aliasing"]["one sample"] / truth
    print(f"{name}: predicted aliasing {parts['aliasing']['one sample']:.3g}, against 8 x 8 {truth:.3g} ({ratio:.2f})")
    assert 0.6 <= ratio <= 2.0


def test_an_error_target_buys_no_more_than_it_needs():
    scene = raster.load_scene("scenes/cornell.toml").with_size((64, 64))
    found = candidates(scene)
    predicted, _ = predicted_errors(scene, found)
    plans = [plan(scene, max_error=t) for t in (0.5, 0.1, 0.04)]
    for p, target in zip(plans, (0.5, 0.1, 0.04)):
        print(f"target {target}: {p.config.label}, predicted error {p.predicted_error:.3g}, {p.predicted_s:.3g} s")
        assert p.predicted_error * SAFETY <= target
        meeting = [c for c in found if predicted[c] * SAFETY <= target]
        cheapest = min(predicted_seconds(scene, c) for c in meeting)
        about = max(cheapest * (1 + TIME_TOLERANCE), cheapest + TIME_FLOOR_S)
        assert p.predicted_s <= about
        assert p.predicted_error == min(predicted[c] for c in meeting if predicted_seconds(scene, c) <= about)
    assert plans[0].predicted_s < plans[-1].predicted_s
    assert plans[0].shadows == "none"                  # half the radiance may go: no shadow pass
    impossible = plan(scene, max_error=1e-9)
    assert "not reached" in impossible.why["hsr"]
    assert impossible.predicted_error == min(predicted.values())


def test_a_budget_takes_the_most_accurate_configuration_that_fits():
    scene = raster.load_scene("scenes/cornell.toml").with_size((64, 64))
    tiny = plan(scene, budget_s=1e-9)
    assert tiny.predicted_s == min(predicted_seconds(scene, c) for c in candidates(scene))
    roomy = plan(scene, budget_s=10.0)
    assert roomy.predicted_error < plan(scene, max_error=0.5).predicted_error
    assert roomy.predicted_error < tiny.predicted_error and roomy.hsr == "abuffer"


def test_bad_arguments_name_what_was_wrong():
    with pytest.raises(raster.SceneError, match="plan: expected a raster.Scene"):
        plan("scenes/cornell.toml")
    scene = raster.load_scene("scenes/cornell.toml")
    with pytest.raises(raster.SceneError, match="plan max_error: expected a number > 0"):
        plan(scene, max_error=0)
    with pytest.raises(raster.SceneError, match="plan budget_s"):
        plan(scene, budget_s="fast")
    with pytest.raises(raster.SceneError, match="render shadows: expected one of .*'auto'"):
        raster.render(scene, shadows="sometimes")


def test_the_readme_table_is_the_planners_choice_for_every_shipped_scene():
    import runpy

    rows = runpy.run_path("docs/plan_table.py")["rows"]()
    readme = open("README.md").read()
    assert len(rows) == 2 + len(glob.glob("scenes/*.toml"))
    missing = [row for row in rows if row not in readme.splitlines()]
    assert not missing, "README's planner table is stale: run python docs/plan_table.py"


def test_given_choices_are_kept_and_only_the_others_are_decided_and_explained(monkeypatch):
    scene = _block_scene([raster.DirectionalLight((-0.3, -1, -0.5), (1, 1, 1))])
    module = sys.modules["raster.plan"]                  # the module (raster.plan is also the function)

    def no_shadow_test(scene):
        raise AssertionError("the shadow test ran although the shadows were given")

    monkeypatch.setattr(module, "shadow_casters", no_shadow_test)
    p = plan(scene, given={"shading": "phong", "shadows": "none"})
    assert (p.hsr, p.shading, p.shadows) == ("zbuffer", "phong", "none")
    assert set(p.why) == {"hsr"} and "shading=" not in str(p)
    img = raster.render(scene, hsr="auto", shading="phong", shadows="none")
    assert set(img.stats["choice"].why) == {"hsr"}


@pytest.mark.parametrize("kwargs, message", [
    ({"given": {"light": "x"}}, "plan given: unknown choice 'light'"),
    ({"given": {"hsr": "zbuffer"}, "max_error": 0.1}, "plan given: applies to the exact plan only"),
])
def test_bad_given_choices_are_named(kwargs, message):
    with pytest.raises(raster.SceneError, match=message):
        plan(_block_scene([]), **kwargs)
