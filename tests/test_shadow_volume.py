"""shadows="volume": Crow's shadow volumes against Mitsuba's shadow rays, closed forms and
a second method (brute-force segment tests written here), on every scene.

Images are 96 pixels wide with an odd height (as in test_validation_compare, so that no
pixel centre lies on a symmetric scene's centre lines).
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from raster import hsr as hsr_methods
from raster.geometry import prepare
from raster.lights import LightSamples

from raster.shadows.volume import ShadowVolumes, casters, light_facing, shadow_edges
from raster.surface import blocks
from validation import THRESHOLDS

import conftest

SCENE_DIR = Path(__file__).resolve().parent.parent / "scenes"
SCENES = sorted(p.name for p in SCENE_DIR.glob("*.toml"))


def sized(scene, width=96):
    return conftest.sized(scene, width)


def quiet_render(scene, **options):
    """raster.render without the warning that opaque methods draw transparent panes opaque."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", raster.TransparencyWarning)
        return raster.render(scene, **options)


@pytest.fixture(params=SCENES)
def comparison(request, shipped_comparison):
    return shipped_comparison(request.param, 96, shadows="volume")


def test_every_disagreement_with_mitsubas_shadow_rays_is_a_boundary_tie(comparison):
    for s in comparison.shadows:
        print(f"light {s['light']}: {s['pixels']} pixels, Mitsuba in shadow {s['mitsuba_fraction']:.3f}, "
              f"agreement {s['agreement']:.6f}, ties {s['boundary_ties']}, errors {s['errors']}, "
              f"largest fraction difference {s['max_difference']:.2g}")
        assert s["available"] and s["pixels"] > 0
        assert s["errors"] == 0, comparison.failures()
        assert s["disagreements"] == s["boundary_ties"]
        assert s["agreement"] >= THRESHOLDS["shadow_agreement"]
        assert s["determinate_agreement"] == 1.0
        if np.any(s["kind"] == 2):                     # some cast shadow to overlap
            print(f"  IoU {s['iou']:.6f}")
            assert s["iou"] >= 0.99


@pytest.mark.slow
@pytest.mark.parametrize("width", [97, 128, 200])
@pytest.mark.parametrize("name", SCENES)
def test_no_method_and_no_size_makes_a_shadow_error(name, width, mitsuba_reference):
    scene = sized(raster.load_scene(SCENE_DIR / name), width)
    ref = mitsuba_reference(scene)
    for method in ("zbuffer", "scanline", "warnock", "abuffer"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", raster.TransparencyWarning)
            result = validation.compare(scene, reference=ref, physical=mitsuba_reference(scene, plugins="physical"),
                                        shadows="volume", hsr=method)
        for s in result.shadows:
            print(f"{method} light {s['light']}: ties {s['boundary_ties']}, errors {s['errors']}")
            assert s["errors"] == 0 and s["agreement"] >= THRESHOLDS["shadow_agreement"], method


def test_radiance_with_shadows_against_mitsubas_shadowed_reference(comparison):
    if comparison.exemption:
        pytest.skip(f"exempt from radiance thresholds: {comparison.exemption}")
    assert comparison.passed, comparison.failures()
    stats = comparison.radiance["textbook_all"]
    print(stats)
    assert stats["pixels"] > 0 and stats["p99"] <= THRESHOLDS["radiance_p99"]


def test_the_eye_inside_a_shadow_volume_counts_from_one():
    scene = sized(raster.load_scene(SCENE_DIR / "eye_in_shadow.toml"))
    slab = scene.objects[[o.name for o in scene.objects].index("slab")]
    low, high = slab.mesh.vertices.min(axis=0), slab.mesh.vertices.max(axis=0)
    eye = scene.camera.eye
    # Closed form: the segment (ray) from the eye towards each light meets the slab's box.
    for light in scene.lights:
        to_light = -light.direction if light.at_infinity else light.position - eye
        t = (low[1] - eye[1]) / to_light[1]
        crossing = eye + t * to_light
        assert 0 < t and (light.at_infinity or t < 1)
        assert np.all((low[[0, 2]] < crossing[[0, 2]]) & (crossing[[0, 2]] < high[[0, 2]]))
    geometry = prepare(scene)
    method = ShadowVolumes(scene, geometry, hsr_methods.get("zbuffer").visible(scene, geometry))
    points = geometry.view.eye[None].astype(np.float32)
    for i, light in enumerate(scene.lights):
        volume = method.volume(i, light.samples(points), 0)
        assert volume.eye_count.sum() == 1
    img = quiet_render(scene, shadows="volume")
    # Both lit and shadowed floor: the count falls from 1 to 0 along the rays that leave.
    floor = img.object_id == 0
    for i in range(2):
        assert 0.1 < np.mean(img.shadow[..., i][floor] == 1) < 0.9


def _pane_closed_form(scene, positions):
    """Blocked fraction (n,) of the pane scene's light at points, from segment tests against
    each object's bounding planes, written out here: a pane passes k_t, the block nothing."""
    light = scene.lights[0].position
    passed = np.ones(len(positions))
    for obj in scene.objects[1:]:
        v = obj.mesh.vertices
        low, high = v.min(axis=0), v.max(axis=0)
        if obj.two_sided:                                  # a horizontal pane at y = low[1]
            t = (low[1] - positions[:, 1]) / (light[1] - positions[:, 1])
            p = positions + t[:, None] * (light - positions)
            inside = (0 < t) & (t < 1) & np.all((low[[0, 2]] < p[:, [0, 2]]) & (p[:, [0, 2]] < high[[0, 2]]), axis=1)
            passed[inside] *= obj.material.kt
        else:                                              # the box: slab test
            d = light - positions
            with np.errstate(divide="ignore", invalid="ignore"):
                t0, t1 = (low - positions) / d, (high - positions) / d
            enter = np.minimum(t0, t1).max(axis=1)
            leave = np.maximum(t0, t1).min(axis=1)
            passed[(enter < leave) & (leave > 1e-9) & (enter < 1)] = 0.0
    return 1 - passed


def test_the_panes_shadow_fraction_is_one_minus_kt():
    scene = sized(raster.load_scene(SCENE_DIR / "pane_shadow.toml"), 160)
    img = quiet_render(scene, shadows="volume")
    floor = img.object_id == 0
    cam = scene.camera
    rays, eye = cam.rays()
    t = -eye[1] / rays[..., 1]
    positions = eye + t[..., None] * rays
    expected = np.zeros(floor.shape)
    expected[floor] = _pane_closed_form(scene, positions[floor])
    # Away from the shadows' edges: the 3 x 3 neighbourhood on the floor has one value.
    padded = np.pad(np.where(floor, expected, np.nan), 1, constant_values=np.nan)
    h, w = floor.shape
    near = [padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)]
    uniform = floor & np.all([np.isnan(n) | (n == expected) for n in near], axis=0)
    values = {round(v, 6): np.count_nonzero(uniform & (np.abs(expected - v) < 1e-9)) for v in (0.4, 0.5, 0.7, 1.0)}
    print("floor pixels per blocked fraction:", values)
    assert all(count >= 20 for count in values.values())
    error = np.abs(img.shadow[..., 0] - expected)[uniform]
    print("largest |raster - (1 - prod k_t)| on the floor:", error.max())
    assert error.max() <= 1e-7                          # float32 rounding of 1 - prod k_t (asked: 1e-5)


def test_the_panes_shadow_matches_mitsubas_volpath_with_mask(mitsuba_variant):
    from validation.variant import mitsuba

    mi = mitsuba()
    scene = sized(raster.load_scene(SCENE_DIR / "pane_shadow.toml"), 96 if mitsuba_variant.variant.startswith("llvm")
                  else 40)
    img = quiet_render(scene, shadows="volume")
    volpath = np.array(mi.render(mi.load_dict(validation.to_mitsuba(scene, transparency=True))), dtype=np.float64)
    unshadowed = quiet_render(scene).rgb
    # The floor seen directly (not through a pane, where volpath's camera rays are random),
    # away from the shadows' edges, the light facing it.
    floor = (img.object_id == 0) & ~validation.metrics.near_edges(img.object_id)
    for other in validation.metrics.neighbours(img.shadow[..., 0]):
        floor &= other == img.shadow[..., 0]
    lit = floor & (unshadowed[..., 0] > 1e-3)
    ratio = volpath[..., 0][lit] / unshadowed[..., 0][lit]
    fractions = np.unique(np.round(1 - ratio, 4))
    print("1 - volpath / unshadowed raster on the floor:", fractions)
    assert {0.4, 0.5, 0.7} <= set(fractions.tolist())
    error = validation.metrics.relative_error(img.rgb[lit], volpath[..., :3][lit])
    print("raster with shadows against volpath + mask: max relative error", error.max())
    assert error.max() <= 1e-5


def _scene_of(mesh, light):
    camera = raster.Camera(eye=(2, 3, 4), target=(0, 0, 0), size=(32, 24))
    return raster.Scene(camera, [raster.Object("solid", mesh)], [light])


def _undirected(a, b):
    """The number of distinct undirected edges among a[i] - b[i]."""
    return len(np.unique(np.sort(np.stack([a, b], axis=-1).reshape(-1, 2), axis=-1), axis=0))


@pytest.mark.parametrize("light, faces, silhouette", [
    (raster.DirectionalLight((0, -1, 0)), 1, 4),            # sees the top only
    (raster.DirectionalLight((-1, -2, -3)), 3, 6),          # sees three faces: a hexagon
    (raster.PointLight((0, 0, 3)), 1, 4),                   # in front of one face
    (raster.PointLight((2, 3, 4)), 3, 6),
])
def test_a_box_silhouette_has_its_closed_form_edge_count(light, faces, silhouette):
    scene = _scene_of(raster.mesh.box(size=(1, 2, 1.5)), light)
    cast = casters(scene)
    assert len(cast.vertices) == 8                          # 24 box vertices welded to its corners
    assert _undirected(cast.corner, np.roll(cast.corner, -1, axis=1)) == 18     # E = 3 F / 2, F = 12
    position = light.direction if light.at_infinity else light.position
    g, corner = light_facing(scene, cast, position, light.at_infinity)
    every = shadow_edges(corner, len(cast.vertices), silhouettes=False)
    u, v, weight = shadow_edges(corner, len(cast.vertices))
    print(f"{len(g)} light-facing triangles, {len(every[0])} edges in all, {len(u)} on the silhouette")
    assert len(g) == 2 * faces and len(every[0]) == 3 * len(g)
    # Each face: 4 sides and a diagonal; faces seen together share 3 sides when there are 3.
    assert _undirected(*every[:2]) == 5 * faces - (3 if faces == 3 else 0)
    assert len(u) == silhouette and np.all(np.abs(weight) == 1)
    # The silhouette is one closed loop: every corner on it starts one edge and ends one.
    directed = np.where(weight[:, None] > 0, np.stack([u, v], 1), np.stack([v, u], 1))
    assert sorted(directed[:, 0]) == sorted(directed[:, 1]) and len(set(directed[:, 0])) == silhouette


@pytest.mark.parametrize("segments, rings", [(12, 8), (40, 20)])
def test_a_sphere_lit_from_its_pole_has_the_equator_as_silhouette(segments, rings):
    scene = _scene_of(raster.mesh.sphere(segments=segments, rings=rings), raster.DirectionalLight((0, -1, 0)))
    cast = casters(scene)
    g, corner = light_facing(scene, cast, np.array([0.0, -1.0, 0.0]), True)
    u, v, weight = shadow_edges(corner, len(cast.vertices))
    every = shadow_edges(cast.corner, len(cast.vertices))      # all triangles: a closed mesh cancels out
    assert len(g) == segments * (rings - 1)                   # the upper half of 2 S (R - 1) triangles
    assert _undirected(cast.corner, np.roll(cast.corner, -1, axis=1)) == 3 * segments * (rings - 1)   # 3 F / 2
    assert len(every[0]) == 0
    assert len(u) == segments and np.all(np.abs(weight) == 1)
    assert np.allclose(cast.vertices[u][:, 1], 0) and np.allclose(cast.vertices[v][:, 1], 0)


@pytest.mark.parametrize("name", ["spheres.toml", "pane_shadow.toml", "cornell.toml", "eye_in_shadow.toml"])
def test_silhouette_volumes_cast_the_same_shadow_as_every_polygons_own_volume(name):
    scene = sized(raster.load_scene(SCENE_DIR / name))
    silhouettes = quiet_render(scene, shadows="volume")
    polygons = quiet_render(scene, shadows="volume", silhouettes=False)
    assert silhouettes.shadow.max() == 1
    assert np.array_equal(silhouettes.shadow, polygons.shadow)


@pytest.mark.filterwarnings("ignore:invalid value encountered in scalar subtract")   # percentiles of inf errors
def test_a_moved_occluder_fails_the_comparison(mitsuba_reference):
    """The slab overhead is out of view: moving it in the raster's scene changes the shadows only."""
    scene = sized(raster.load_scene(SCENE_DIR / "eye_in_shadow.toml"))
    objects = [o if o.name != "slab" else raster.Object(o.name, raster.mesh.box((0.5, 3, 2.0), (3, 0.1, 5)),
                                                        o.material) for o in scene.objects]
    moved = scene.replace(objects=objects)
    ref = mitsuba_reference(scene)
    right = validation.compare(scene, reference=ref, shadows="volume")
    wrong = validation.compare(scene, moved, reference=ref, shadows="volume")
    assert right.passed, right.failures()
    assert wrong.visibility["errors"] == 0
    errors = [(s["false_shadow"]["errors"], s["missed_shadow"]["errors"]) for s in wrong.shadows]
    print("false / missed shadow errors per light:", errors)
    assert all(false + missed > 10 for false, missed in errors)
    assert {f"shadow region light {i}" for i in range(2)} <= \
        {f.split(":")[0] for f in wrong.failures() if "shadow errors" in f}


OPAQUE = [pytest.param(name, marks=[pytest.mark.slow] if name == "tiny_polygons.toml" else [])   # Warnock: ~5 s
          for name in SCENES if not any(o.material.kt > 0 for o in raster.load_scene(SCENE_DIR / name).objects)]


@pytest.mark.parametrize("name", OPAQUE)
def test_every_hidden_surface_method_gives_the_zbuffers_shadow(name):
    """On the points where the methods see the same triangle: all of them but where coplanar
    polygons tie (which one is seen is the methods' tie rule, not geometry)."""
    scene = sized(raster.load_scene(SCENE_DIR / name), 64)
    reference = raster.render(scene, shadows="volume")
    for method in hsr_methods.METHODS.values():
        if method.not_exact(scene) is not None:
            continue                                      # back-face detection alone refuses the scene
        img = raster.render(scene, hsr=method.name, shadows="volume")
        same = (img.object_id == reference.object_id) & (img.face == reference.face)
        assert np.all(same) or name == "coplanar.toml", method.name
        assert np.array_equal(img.shadow[same], reference.shadow[same]), method.name


def _segment_blocked(scene, positions, source, light):
    """Brute force: 1 - prod k_t over the triangles the segment from each point to the
    light crosses (the point's own triangle left out)."""
    world = scene.triangles.world
    kt = scene.materials["kt"][scene.triangles.object]
    passed = np.ones(len(positions))
    d = light - positions
    for g, (a, b, c) in enumerate(world):
        e1, e2 = b - a, c - a
        p = np.cross(d, e2)
        det = p @ e1
        s = positions - a
        q = np.cross(s, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v, t = np.sum(s * p, 1) / det, np.sum(d * q, 1) / det, q @ e2 / det
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < 1) & (source != g)
        passed[hit] *= kt[g]
    return 1 - passed


def test_points_off_the_pixel_centres_count_by_the_fill_rule_at_the_point():
    """The A-buffer's shading points (centroids of partly covered pixels) against brute force."""
    scene = raster.load_scene(SCENE_DIR / "pane_shadow.toml").with_size((80, 61))
    geometry = prepare(scene)
    fragments = hsr_methods.get("abuffer").visible(scene, geometry)
    method = ShadowVolumes(scene, geometry, fragments)
    frame = type("Frame", (), {"geometry": geometry})
    light = scene.lights[0]
    off, agree, total = 0, 0, 0
    for _, pts in blocks(geometry, fragments):
        samples = light.samples(pts.position.astype(np.float32), pts.frame)
        blocked = method.blocked(0, samples, pts, pts.normal)[0]
        # The light-facing points by the shading normal, not grazing by the geometric one.
        normal = scene.triangles.face_normal[pts.source] * np.where(geometry.backfacing[pts.source], -1, 1)[:, None]
        facing = (blocked > 0) | (np.einsum("nj,nj->n", normal, samples.direction[0]) > 1e-3)
        facing &= np.einsum("nj,nj->n", pts.normal, samples.direction[0]) > 0
        expected = _segment_blocked(scene, pts.position[facing], pts.source[facing], light.position)
        centre = (pts.x % 1 == 0.5) & (pts.y % 1 == 0.5)
        off += np.count_nonzero(~centre[facing])
        agree += np.count_nonzero(np.abs(blocked[facing] - expected) <= 1e-6)
        total += len(expected)
    print(f"{total} light-facing fragments, {off} off the pixel centres, {agree} agree with brute force")
    assert off > 300 and agree == total


def test_points_that_face_away_from_the_light_are_not_marked(mitsuba_reference):
    scene = sized(raster.load_scene(SCENE_DIR / "spheres.toml"))
    img = raster.render(scene, shadows="volume")
    ref = mitsuba_reference(scene)
    for i, light in enumerate(scene.lights):
        to_light = light.samples(ref.position.reshape(-1, 3)).direction[0].reshape(ref.position.shape)
        away = (img.object_id >= 0) & (np.sum(img.normal * to_light, axis=-1) <= 0)
        print(f"light {i}: {np.count_nonzero(away)} points face away")
        assert np.count_nonzero(away) > 100
        assert np.all(img.shadow[..., i][away] == 0)
        # the reference follows the same convention (its shadow rays from those points would hit
        # the ball itself)
        assert np.all(ref.shadow[..., i][away & (np.sum(ref.normal * to_light, axis=-1) <= 0)] == 0)


def test_an_occluder_cut_by_the_near_plane_keeps_its_caps(mitsuba_reference):
    """A pane cut by the near plane, a light just behind the eye: the floor seen through
    the pane's clipped part is in its shadow, and the rays there cross the pane (its cap)
    before the floor."""
    floor = raster.mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]])
    pane = raster.mesh.polygon([[-1, 1.8, 3.0], [1, 1.8, 3.0], [1, 1.8, 2.2], [-1, 1.8, 2.2]])
    camera = raster.Camera(eye=(0, 2, 3), target=(0, 0, 0), fov=70, size=(64, 49), near=0.7)
    scene = raster.Scene(camera, [raster.Object("floor", floor), raster.Object("pane", pane)],
                         [raster.PointLight((0.1, 2.1, 3.1), (10, 10, 10))])
    geometry = prepare(scene)
    method = ShadowVolumes(scene, geometry, hsr_methods.get("zbuffer").visible(scene, geometry))
    assert geometry.clipped > 0 and method.caps.tolist() == [False, True]
    # Closed form: the pixel rays that meet the pane nearer than the near plane.
    rays, eye = camera.rays()
    t = (1.8 - eye[1]) / rays[..., 1]
    hit = eye + t[..., None] * rays
    on_pane = (np.abs(hit[..., 0]) < 1) & (hit[..., 2] > 2.2) & (hit[..., 2] < 3.0)
    through_clipped = on_pane & ((hit - eye) @ camera.rotation[2] < camera.near)
    ref = mitsuba_reference(scene)
    img = raster.render(scene, shadows="volume")
    seen = through_clipped & (img.object_id == 0) & (ref.shadow[..., 0] == 1)
    print(f"{np.count_nonzero(seen)} floor pixels in shadow seen through the pane's clipped part")
    assert np.count_nonzero(seen) > 50 and np.all(img.shadow[..., 0][seen] == 1)
    result = validation.compare(scene, reference=ref, shadows="volume")
    (s,) = result.shadows
    assert s["errors"] == 0 and s["agreement"] >= THRESHOLDS["shadow_agreement"]


def test_blocked_is_float32_samples_by_points_and_refuses_moving_samples():
    scene = sized(raster.load_scene(SCENE_DIR / "spheres.toml"), 32)
    geometry = prepare(scene)
    method = ShadowVolumes(scene, geometry, hsr_methods.get("zbuffer").visible(scene, geometry))
    _, pts = next(blocks(geometry, hsr_methods.get("zbuffer").visible(scene, geometry)))
    normal = np.tile(np.float32([0, 1, 0]), (len(pts), 1))
    samples = scene.lights[0].samples(pts.position.astype(np.float32), pts.frame)
    out = method.blocked(0, samples, pts, normal)
    assert out.shape == (1, len(pts)) and out.dtype == np.float32 and set(np.unique(out)) == {0.0, 1.0}
    moving = LightSamples(samples.direction, samples.distance, samples.scale, samples.colour,
                          pts.position[None] + np.array([0.0, 3.0, 0.0]))
    with pytest.raises(raster.SceneError, match="fixed sample positions"):
        method.blocked(0, moving, pts, normal)
    with pytest.raises(raster.SceneError, match="silhouettes"):
        raster.render(scene, shadows="volume", silhouettes="yes")


def test_the_command_lines_take_shadows(tmp_path, capsys):
    from raster.cli import main as raster_main
    from raster.output.exr import read_exr
    from validation.cli import main as validation_main

    scene = str(SCENE_DIR / "pane_shadow.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", raster.TransparencyWarning)
        for shadows in ("none", "volume"):
            assert raster_main(["render", scene, "-o", str(tmp_path / f"{shadows}.exr"), "--size", "48x37",
                                "--shadows", shadows]) == 0
        assert "shadows=volume" in capsys.readouterr().out
        lit, shadowed = (read_exr(tmp_path / f"{s}.exr")["rgb"] for s in ("none", "volume"))
        darker = shadowed < lit - 1e-4
        assert np.all(shadowed <= lit + 1e-6) and np.count_nonzero(darker.any(axis=-1)) > 100
        assert validation_main(["compare", scene, "--size", "48x37", "--shadows", "volume", "--check"]) == 0
    out = capsys.readouterr().out
    assert "shadow region, light 0: agreement" in out and "0 errors" in out and "verdict: pass" in out


def test_a_curved_open_transparent_surface_passes_kt_at_each_crossing(mitsuba_reference):
    """A glass bowl (a sphere without its bottom, open, k_t = 0.5) lit from the side: the
    edges where its surface turns away from the light are folds of weight 2, and the
    floor behind one wall gets 0.5, behind two 0.75, as Mitsuba's shadow rays find."""
    ball = raster.mesh.sphere((0, 1.2, 0), 0.6, segments=24, rings=12)
    bowl = raster.Mesh(ball.vertices, ball.faces[~np.all(ball.vertices[ball.faces][:, :, 1] < 1.0, axis=1)])
    floor = raster.mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]])
    camera = raster.Camera(eye=(0, 4, 4.5), target=(0, 0.3, 0), fov=50, size=(96, 73))
    light = raster.PointLight((1.5, 3.5, 0.5), (20, 20, 20))
    glass = raster.Material("glass", kd=(0.2, 0.3, 0.4), kt=0.5)
    scene = raster.Scene(camera, [raster.Object("floor", floor), raster.Object("bowl", bowl, glass)], [light])
    assert not bowl.closed
    cast = casters(scene)
    _, _, weight = shadow_edges(*light_facing(scene, cast, light.position, False)[1:], len(cast.vertices))
    assert set(np.abs(weight)) == {1, 2}
    ref = mitsuba_reference(scene)
    on_floor = np.round(ref.shadow[..., 0][ref.object_id == 0], 6)
    assert {0.5, 0.75} <= set(on_floor.tolist())
    with pytest.warns(raster.TransparencyWarning):
        result = validation.compare(scene, reference=ref, shadows="volume")
    (s,) = result.shadows
    print({k: v for k, v in s.items() if k != "kind"})
    assert s["errors"] == 0 and s["agreement"] >= THRESHOLDS["shadow_agreement"]


def test_shadow_polygons_end_just_beyond_the_farthest_surface_the_camera_sees():
    """cyclic.toml has no background: its sticks' volumes, extruded to infinity, would cover
    35,438 pixel centres; clipped at the far plane, 2,106 (at 160 x 120)."""
    scene = raster.load_scene(SCENE_DIR / "cyclic.toml")
    geometry = prepare(scene)
    fragments = hsr_methods.METHODS["zbuffer"].visible(scene, geometry)
    method = ShadowVolumes(scene, geometry, fragments)
    assert method.far == pytest.approx(geometry.depth.max(), rel=1e-5)
    light = scene.lights[0]
    volume = method.volume(0, light.samples(np.zeros((1, 3))), 0)
    covered = int((volume.centres.x1 - volume.centres.x0).sum())
    print(f"pixel centres covered by shadow polygons: {covered}")
    assert 0 < covered < 5000
