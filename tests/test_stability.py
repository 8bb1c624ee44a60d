"""Where the methods are known to fail: each case of the stability report (validation
``stability``) has a test here. Each asserts that the renderer stays finite, that the
failure explains itself (a warning category, a statistic, a SceneError naming the
cause) and that the measured failure is what the report shows, against a closed form
computed here, a second method (the brute-force ray caster of conftest, the Z-buffer)
or Mitsuba. The measured numbers are printed; thresholds sit within about 10x of them."""

import json
import warnings

import numpy as np
import pytest

import raster
from raster.plan import plan
from raster.hsr.backface import without_depth_test
from raster.hsr.scanline import resolve as scanline_resolve
from raster.hsr.zbuffer import resolve as zbuffer_resolve
from raster.lights import NearLightWarning
from raster.lights.attenuation import NEAREST
from validation import metrics, stability
from validation.cli import main as validation_main
from validation.compare import radiance_exemption

from conftest import pixel_rays, plane_points, plane_scene, raycast

SCENES = stability.SCENES
OPAQUE_AND_ABUFFER = ("zbuffer", "scanline", "warnock", "abuffer")


def load(name, size=None):
    scene = raster.load_scene(SCENES / f"{name}.toml")
    return scene if size is None else scene.with_size(size)


def rays(scene):
    """(H, W, 3) unit world rays through the pixel centres (conftest's own look-at formulas)."""
    cam = scene.camera
    return pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)


def forward(scene):
    cam = scene.camera
    return (cam.target - cam.eye) / np.linalg.norm(cam.target - cam.eye)


def plane_hit(scene, point, normal):
    """Per pixel: the distance t along the ray to the plane, the hit point and its camera z."""
    d = rays(scene)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.asarray(point, float) - scene.camera.eye) @ normal / (d @ normal)
    t = np.where(t > 0, t, np.inf)
    p = scene.camera.eye + np.where(np.isfinite(t), t, 0)[..., None] * d
    return t, p, t * (d @ forward(scene))


def project(scene, points):
    """Image coordinates (n, 2) of world points, from the look-at formulas (fov along x)."""
    cam = scene.camera
    f = forward(scene)
    left = np.cross(cam.up, f)
    left /= np.linalg.norm(left)
    up = np.cross(f, left)
    v = np.asarray(points, float) - cam.eye
    scale = (cam.width / 2) / np.tan(np.radians(cam.fov) / 2)
    z = v @ f
    return np.stack([cam.width / 2 - scale * (v @ left) / z, cam.height / 2 - scale * (v @ up) / z], axis=-1)


def finite(img):
    return bool(np.isfinite(img.rgb).all())


# ----------------------------------------------------------------------------- 1. coplanar faces


def test_coplanar_faces_differ_between_methods_only_at_depth_ties(mitsuba_reference):
    scene = load("coplanar")
    names = [o.name for o in scene.objects]
    # The ties by the ray caster, object by object: two coplanar quads hit at the same distance.
    alone = [raycast(scene.replace(objects=[o])) for o in scene.objects]
    ties = {}
    for pair in ("facing", "slanted"):
        (_, ta), (_, tb) = (alone[names.index(f"{pair} {k}")] for k in ("first", "second"))
        both = np.isfinite(ta) & np.isfinite(tb)
        with np.errstate(invalid="ignore"):                           # inf - inf off the quads
            ties[pair] = both & (np.abs(ta - tb) <= 1e-9 * np.where(both, ta, 1))
    tie = ties["facing"] | ties["slanted"]
    print(f"tie pixels: facing {ties['facing'].sum()}, slanted {ties['slanted'].sum()}")
    assert ties["facing"].sum() > 500 and ties["slanted"].sum() > 500
    zbuffer = raster.render(scene)
    for hsr in OPAQUE_AND_ABUFFER:
        img = raster.render(scene, hsr=hsr)
        differ = img.object_id != zbuffer.object_id
        print(f"{hsr}: {differ.sum()} pixels differ from the Z-buffer, {(differ & ~tie).sum()} of them off the ties")
        assert finite(img)
        assert not np.any(differ & ~tie)
        # exact ties (every vertex at camera depth 5) go to the lower index, in every method
        assert np.all(img.object_id[ties["facing"]] == names.index("facing first"))
        assert differ.sum() <= 40                                   # measured: scan line 4, others 0
    with pytest.raises(raster.SceneError, match="exact only for one closed convex object"):
        raster.render(scene, hsr="backface")
    # Mitsuba decides ties by its own traversal: it differs from the raster there, only there,
    # and the comparison names them depth ties and exempts the scene by the coplanar rule.
    ref = mitsuba_reference(scene)
    differ = ref.object_id != zbuffer.object_id
    v = metrics.visibility(scene, zbuffer.geometry, zbuffer.geometry, zbuffer, ref)
    print(f"Mitsuba: {differ.sum()} pixels differ, depth ties {v['depth_ties']}, errors {v['errors']}")
    assert not np.any(differ & ~tie) and differ.sum() > 300       # measured 1626
    assert v["errors"] == 0 and v["depth_ties"] == differ.sum()
    assert radiance_exemption(scene, v, {"hsr": "zbuffer"}).startswith("coplanar surfaces")


# ----------------------------------------------------------------------------- 2. interpenetrating polygons


def test_the_plain_scan_line_paints_interpenetrating_spans_wrong_and_counts_them():
    scene = load("interpenetrating")
    zbuffer = raster.render(scene)
    ids, _ = raycast(scene)
    plain = raster.render(scene, hsr="scanline", split_intersections=False)
    split = raster.render(scene, hsr="scanline")
    assert finite(plain) and finite(split)
    second = (zbuffer.object_id != ids).sum()
    wrong = (plain.object_id != zbuffer.object_id).sum()
    against_rays = (plain.object_id != ids).sum()
    print(f"Z-buffer vs ray caster {second}; plain scan line wrong {wrong} (vs rays {against_rays}); "
          f"spans_misordered {plain.stats['spans_misordered']} of {plain.stats['depth_spans']} deep spans")
    assert second <= 3                                               # edge pixels at most
    assert 190 <= wrong <= 19000 and abs(against_rays - wrong) <= second   # measured 1899 at 160x120
    assert 10 <= plain.stats["spans_misordered"] <= 980              # measured 98
    assert split.stats["spans_misordered"] == 0 and (split.object_id != zbuffer.object_id).sum() == 0


@pytest.mark.parametrize("seed", range(4))
def test_spans_misordered_is_zero_exactly_when_the_plain_scan_line_is_right(seed):
    """A polygon nearest at both ends of a span is nearest over it (the nearest surface is the
    largest of linear functions): the statistic counts every span with a wrong pixel."""
    rng = np.random.default_rng(seed)
    width, height = 40, 30
    n = 30
    centres = rng.uniform([0, 0], [width, height], (n, 1, 2))
    xy = centres + rng.normal(0, 8, (n, 3, 2))
    depth = rng.uniform(1, 10, (n, 3)) if seed % 2 else np.repeat(rng.uniform(1, 10, (n, 1)), 3, axis=1)
    plain, stats = scanline_resolve(xy, depth, width, height, split_intersections=False)
    wrong = np.count_nonzero(plain != zbuffer_resolve(xy, depth, width, height))
    print(f"seed {seed}: {wrong} wrong pixels, {stats['spans_misordered']} misordered spans")
    assert (wrong > 0) == (stats["spans_misordered"] > 0)
    assert stats["spans_misordered"] <= wrong


# ----------------------------------------------------------------------------- 3. slivers and degenerate triangles


def test_slivers_and_degenerate_triangles_stay_finite_and_keep_coverage():
    scene = load("slivers")
    plate = scene.objects[0]
    images = {(h, s): raster.render(scene, hsr=h, shading=s) for h in OPAQUE_AND_ABUFFER
              for s in ("flat", "gouraud", "phong")}
    assert all(finite(img) for img in images.values())
    zb = images["zbuffer", "phong"]
    # The two degenerate faces (a repeated vertex, three collinear points) are dropped.
    assert zb.stats["triangles"] - zb.stats["drawn"] - zb.stats["culled"] == 2
    # No crack between the slivers: the centres inside the square are covered, once, by the plate.
    t, p, _ = plane_hit(scene, (0, 0, 0), np.array([0.0, 0.0, 1.0]))
    inside = np.isfinite(t) & np.all(np.abs(p[..., :2]) < 1 - 1e-9, axis=-1)
    edge = np.isfinite(t) & np.all(np.abs(p[..., :2]) <= 1 + 1e-9, axis=-1) & ~inside
    mismatch = ((zb.object_id == 0) != inside) & ~edge
    print(f"{inside.sum()} centres inside the square, {mismatch.sum()} covered wrongly, {edge.sum()} on its edge")
    assert inside.sum() > 5000 and mismatch.sum() == 0
    for (h, s), img in images.items():
        assert np.array_equal(img.object_id, zb.object_id), (h, s)
    # Phong on the slivers is the closed form of the plane (diffuse + Blinn from one point light).
    light, m = scene.lights[0], plate.material
    n = np.array([0.0, 0.0, 1.0])
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1, keepdims=True)
    l = to_light / d
    v = -rays(scene)
    h = (l + v) / np.linalg.norm(l + v, axis=-1, keepdims=True)
    expected = m.ka * scene.ambient + light.intensity * (m.kd * (l @ n)[..., None] +
                                                          m.ks * np.maximum(h @ n, 0)[..., None] ** m.ns) / d ** 2
    rel = np.linalg.norm(zb.rgb[inside] - expected[inside], axis=-1) / np.linalg.norm(expected[inside], axis=-1)
    print(f"Phong on slivers vs closed form: max relative error {rel.max():.2e}")
    assert rel.max() < 1e-5                                           # measured 1.1e-6
    # The A-buffer: each pixel's coverage adds up to its share of the square.
    ab = images["abuffer", "phong"]
    f = ab.fragments
    sums = np.bincount(f.pixel, weights=f.coverage, minlength=f.width * f.height).reshape(f.height, f.width)
    corners = project(scene, [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)])    # the look-at formulas
    area = stability.shoelace(corners)
    whole = stability.pixels_inside(corners, scene.camera.size)
    total_error = abs(sums.sum() - area) / area
    pixel_error = np.abs(sums[whole] - 1).max()
    print(f"A-buffer: coverage total {sums.sum():.12f} px vs projected area {area:.12f} ({total_error:.1e}); "
          f"{whole.sum()} whole pixels, largest |sum - 1| {pixel_error:.1e}; slivers {ab.stats['slivers']}, "
          f"fragments per pixel max {ab.stats['fragments_per_pixel_max']}")
    assert whole.sum() > 5000
    assert total_error < 2e-14 and pixel_error < 2e-12               # measured 2.2e-15 and 2.2e-13
    assert 750 <= ab.stats["slivers"] <= 76000                       # measured 7579 at 128x96
    assert ab.stats["fragments_per_pixel_max"] >= 31                 # the 61 fan triangles meet at a corner


def test_degenerate_and_sliver_triangles_stay_finite_and_match_a_ray_caster():
    rng = np.random.default_rng(7)
    v = rng.uniform(-1, 1, (60, 3)) * [1, 1, 0.3]
    faces = rng.integers(0, 60, (40, 3))
    faces[:5, 2] = faces[:5, 1]                         # repeated vertex: zero area
    v[faces[5:10, 2]] = v[faces[5:10, 1]] + 1e-9        # almost repeated: a sliver
    mesh = raster.Mesh(v, faces, closed=False)
    cam = raster.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), 50, (48, 48))
    scene = raster.Scene(cam, [raster.Object("soup", mesh)], [raster.PointLight((0, 1, 2), (3, 3, 3))])
    for shading in ("flat", "gouraud", "phong"):
        img = raster.render(scene, shading=shading)
        assert np.isfinite(img.rgb).all() and np.isfinite(img.depth[img.object_id >= 0]).all()
    ids, _ = raycast(scene)
    assert (ids == img.object_id).mean() > 0.99


# ----------------------------------------------------------------------------- 4. near-plane crossings


def _visible_planes(scene, shift=np.zeros(3)):
    """Closed form of near_plane.toml (moved by ``shift``) per pixel: (object id, distance) of
    the nearest of the floor (y = 0, |x| <= 3, |z| <= 4) and the wall (x = 0.55, 0 <= y <= 1.2,
    -2 <= z <= 4) at camera z >= near, the floor's hit point (world), and pixels within 1e-9
    of a boundary (either way)."""
    near = scene.camera.near
    tf, pf, zf = plane_hit(scene, shift, np.array([0.0, 1.0, 0.0]))
    tw, pw, zw = plane_hit(scene, shift + (0.55, 0, 0), np.array([1.0, 0.0, 0.0]))
    world_pf, pf, pw = pf, pf - shift, pw - shift
    eps = 1e-9
    floor = np.isfinite(tf) & (np.abs(pf[..., 0]) <= 3) & (np.abs(pf[..., 2]) <= 4) & (zf >= near)
    wall = np.isfinite(tw) & (pw[..., 1] >= 0) & (pw[..., 1] <= 1.2) & (pw[..., 2] >= -2) & (pw[..., 2] <= 4) & \
        (zw >= near)
    tie = (np.abs(zf - near) <= eps * near) | (np.abs(zw - near) <= eps * near) | \
        (np.abs(pw[..., 1] - 1.2) <= eps) | (np.abs(pw[..., 1]) <= eps) | (np.abs(np.abs(pf[..., 0]) - 3) <= eps)
    tf, tw = np.where(floor, tf, np.inf), np.where(wall, tw, np.inf)
    ids = np.where(np.isfinite(np.minimum(tf, tw)), np.where(tw < tf, 1, 0), -1)
    return ids, np.minimum(tf, tw), world_pf, tie


def test_polygons_cut_by_the_near_plane_keep_the_closed_form_depth_and_radiance():
    base = load("near_plane")
    cam = base.camera
    f = forward(base)
    floor = base.objects[0]
    crossing = sum(int(np.ptp(np.sign((o.mesh.corners - cam.eye) @ f - cam.near), axis=1).astype(bool).sum())
                   for o in base.objects)
    results = {}
    for near in (1e-6, 1e-2, 1.0):
        scene = base.replace(camera=raster.Camera(cam.eye, cam.target, cam.up, cam.fov, cam.size, near))
        img = raster.render(scene)
        ids, t, p, tie = _visible_planes(scene)
        mismatch = (img.object_id != ids) & ~tie
        on_floor = (img.object_id == 0) & (ids == 0)
        depth = np.abs(img.depth[on_floor] - t[on_floor]) / t[on_floor]
        light = scene.lights[0]
        to_light = light.position - p[on_floor]
        dist = np.linalg.norm(to_light, axis=-1)
        m = floor.material
        expected = m.ka * scene.ambient + m.kd * light.intensity * (to_light[:, 1] / dist ** 3)[:, None]
        rad = np.linalg.norm(img.rgb[on_floor] - expected, axis=-1) / np.linalg.norm(expected, axis=-1)
        results[near] = (depth.max(), rad.max(), mismatch.sum())
        print(f"near {near:g}: clipped {img.stats['clipped']} (closed form {crossing if near == cam.near else '-'}), "
              f"{mismatch.sum()} pixels off the closed form, depth error {depth.max():.2e}, radiance {rad.max():.2e}")
        assert finite(img) and img.stats["clipped"] >= 1
    assert base.camera.near == 1.0 and crossing == 4
    # At the scene's near plane and Mitsuba's default the visible surface is the closed form's
    # and depth and radiance are float32-exact ...
    for near in (1.0, 1e-2):
        assert results[near][2] == 0
        assert results[near][0] < 1e-6 and results[near][1] < 5e-6   # measured 1.6e-7, 6.3e-7
    # ... at 1e-6 a clipped vertex lands 2e8 pixels away and the interpolation planes, anchored
    # there, lose digits (measured 2.5e-4, 3.8e-4 and one pixel where the floor meets the wall).
    assert results[1e-6][0] < 2.5e-3 and results[1e-6][1] < 4e-3 and results[1e-6][2] <= 10


# ----------------------------------------------------------------------------- 5. a light almost touching a surface


def test_light_almost_touching_the_surface_stays_finite_and_exact():
    light = raster.PointLight((0.01, 0.0, 1e-4), (1.0, 1.0, 1.0))
    scene = plane_scene(light, size=(33, 33), fov=2.0, eye=(0, 0, 1.0))
    img = raster.render(scene)
    p = plane_points(scene)
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1)
    expected = np.array([0.6, 0.4, 0.2]) * (to_light[..., 2] / d**3)[..., None]
    assert np.isfinite(img.rgb).all()
    assert np.allclose(img.rgb, expected, rtol=1e-5)


def _floor_terms(scene, light):
    """The closed form of one point light's term on near_light.toml's floor, per pixel."""
    _, p, _ = plane_hit(scene, (0, 0, 0), np.array([0.0, 1.0, 0.0]))
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1)
    spec = light.attenuation
    f = 1 / d ** 2 if spec == "inverse-square" else np.minimum(1, 1 / (spec[0] + spec[1] * d + spec[2] * d * d))
    return scene.objects[0].material.kd * light.intensity * (f * to_light[..., 1] / d)[..., None]


def test_a_light_almost_touching_a_surface_peaks_at_the_closed_form_and_stays_finite():
    scene = load("near_light")
    kd = scene.objects[0].material.kd
    with warnings.catch_warnings():
        warnings.simplefilter("error", NearLightWarning)             # nothing is clamped at h = 0.01
        img = raster.render(scene, per_light=True)
    assert finite(img)
    for i, light in enumerate(scene.lights):
        expected = _floor_terms(scene, light)
        got = img.per_light[..., i, :]
        rel = np.abs(got.max() - expected.max()) / expected.max()
        print(f"{light.name}: peak {got.max():.6g}, closed form {expected.max():.6g} ({rel:.1e}); "
              f"whole image {np.max(np.abs(got - expected) / np.maximum(expected, 1e-30)):.1e}")
        assert rel < 1e-5                                           # measured 8e-8 and 7e-7
        assert np.allclose(got, expected, rtol=1e-5, atol=0)
    light = scene.lights[0]
    h = light.position[1]
    assert img.per_light[30, 40, 0, 0] == pytest.approx(kd[0] * light.intensity[0] / h ** 2, rel=1e-6)   # the foot
    # Closer than float32 resolves: 1/d^2 clamped at 2^100, finite, with a NearLightWarning.
    for height in (1e-20, 1e-30):
        low = scene.replace(lights=[raster.PointLight((0, height, 0), (1, 1, 1))])
        with pytest.warns(NearLightWarning, match="clamped"):
            out = raster.render(low)
        peak = out.rgb[..., 0].max() - kd[0] * scene.ambient[0]
        print(f"h = {height:g}: peak {peak:.6g} = k_d I 2^100 ({kd[0] * NEAREST ** -2:.6g})")
        assert finite(out) and peak == pytest.approx(kd[0] * NEAREST ** -2, rel=1e-6)
    # The quadratic law's a0 needs no clamp: min(1, 1/(a0 + a2 h^2)) -> 1/a0, no warning.
    quadratic = scene.replace(lights=[raster.PointLight((0, 1e-30, 0), (1, 1, 1), attenuation=[2, 0, 50])])
    with warnings.catch_warnings():
        warnings.simplefilter("error", NearLightWarning)
        out = raster.render(quadratic)
    assert finite(out) and out.rgb[..., 0].max() - kd[0] * scene.ambient[0] == pytest.approx(kd[0] / 2, rel=1e-6)
    # A light in the floor's own plane lights nothing (N.L = 0), and warns of nothing.
    flat = scene.replace(lights=[raster.PointLight((0, 0, 0), (1, 1, 1))])
    with warnings.catch_warnings():
        warnings.simplefilter("error", NearLightWarning)
        out = raster.render(flat)
    assert np.allclose(out.rgb, scene.objects[0].material.ka * scene.ambient)


# ----------------------------------------------------------------------------- 6. shadow-map bias


def _regions(scene, ref, **options):
    img = raster.render(scene, shadows="map", **options)
    s = metrics.shadow_regions(scene, img, ref, "map")[0]
    false = s["false_shadow"]["ties"] + s["false_shadow"]["errors"]
    missed = s["missed_shadow"]["ties"] + s["missed_shadow"]["errors"]
    return img, s, false, missed


def test_shadow_map_bias_trades_acne_for_peter_panning_and_says_how_much_it_decided(mitsuba_reference):
    grazing = load("grazing", (160, 120))
    ref = mitsuba_reference(grazing, shadows=True)
    bare, s_bare, acne, _ = _regions(grazing, ref, map_bias=0.0, map_slope_bias=0.0)
    default, s_default, false, missed = _regions(grazing, ref)
    biased = default.stats["shadow_map_biased"]
    print(f"grazing: no bias {acne} false of {s_bare['pixels']}, default {false} false / {missed} missed, "
          f"taps the default bias decided {biased}")
    assert finite(bare) and finite(default)
    assert bare.stats["shadow_map_biased"] == 0
    assert acne > 0.3 * s_bare["pixels"] and s_default["agreement"] >= 0.995     # measured 48.6 %, 99.92 %
    # With one tap per point the bias only spares points: what it decided is what no bias blocks more.
    blocked = [np.count_nonzero(img.shadow[..., 0] > 0) for img in (bare, default)]
    assert biased == blocked[0] - blocked[1]
    assert abs(acne - biased) <= 0.05 * biased                      # measured 6430 against 6427
    contact = load("contact", (160, 120))
    ref = mitsuba_reference(contact, shadows=True)
    default, _, _, missed = _regions(contact, ref)
    large, _, _, panned = _regions(contact, ref, map_bias=32.0, map_slope_bias=48.0)
    print(f"contact: missed {missed} at the default bias, {panned} at 32 x; taps decided "
          f"{default.stats['shadow_map_biased']} and {large.stats['shadow_map_biased']}")
    assert finite(large)
    assert panned > 10 * max(missed, 1)                              # measured 233 against 16
    assert large.stats["shadow_map_biased"] - default.stats["shadow_map_biased"] >= panned - missed


# ----------------------------------------------------------------------------- 7. Gouraud: lost highlight, Mach bands


def _spot_term(scene, light, material, p, n):
    """Warn's spot on a plane (normal n): I cos^p(gamma) / d^2 [k_d N.L + k_s (N.H)^ns] in its cone."""
    to_light = light.position - p
    d = np.linalg.norm(to_light, axis=-1, keepdims=True)
    l = to_light / d
    axis = (light.target - light.position) / np.linalg.norm(light.target - light.position)
    cos_gamma = -(l @ axis)
    warn = np.where(cos_gamma >= np.cos(np.radians(light.cutoff)), np.maximum(cos_gamma, 0) ** light.exponent, 0)
    v = scene.camera.eye - p
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    h = (l + v) / np.linalg.norm(l + v, axis=-1, keepdims=True)
    n_dot_l = np.maximum(l @ n, 0)
    spec = np.where(n_dot_l > 0, np.maximum(h @ n, 0) ** material.ns, 0)
    reflected = material.kd * n_dot_l[..., None] + material.ks * spec[..., None]
    return light.intensity * warn[..., None] * reflected / d ** 2


def test_gouraud_loses_the_highlight_inside_a_polygon_and_bends_at_its_edges():
    scene = load("gouraud")
    choice = plan(scene)
    print(f"plan: {choice.shading}, because {choice.why['shading']}")
    assert choice.shading == "phong" and "specular" in choice.why["shading"] and "curved" in choice.why["shading"]
    images = {m: raster.render(scene, shading=m) for m in ("flat", "gouraud", "phong")}
    assert all(finite(img) for img in images.values())
    floor = scene.objects[0]
    spot, sun = scene.lights
    up = np.array([0.0, 1.0, 0.0])
    _, p, _ = plane_hit(scene, (0, 0, 0), up)
    on_floor = images["phong"].object_id == 0
    m = floor.material
    v = scene.camera.eye - p
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    l_sun = -sun.direction / np.linalg.norm(sun.direction)
    h_sun = (l_sun + v) / np.linalg.norm(l_sun + v, axis=-1, keepdims=True)
    sun_term = sun.intensity * (m.kd * (l_sun @ up) + m.ks * np.maximum(h_sun @ up, 0)[..., None] ** m.ns)
    expected = m.ka * scene.ambient + sun_term + _spot_term(scene, spot, m, p, up)
    phong = images["phong"].rgb
    rel = np.linalg.norm(phong[on_floor] - expected[on_floor], axis=-1) / np.linalg.norm(expected[on_floor], axis=-1)
    # Gouraud interpolates the floor's corners, all far outside the spot's cone: its floor
    # can be no brighter than the brightest corner.
    corners = floor.mesh.vertices
    vc = scene.camera.eye - corners
    vc /= np.linalg.norm(vc, axis=-1, keepdims=True)
    hc = (l_sun + vc) / np.linalg.norm(l_sun + vc, axis=-1, keepdims=True)
    corner = (m.ka * scene.ambient + sun.intensity * (m.kd * (l_sun @ up) + m.ks * np.maximum(hc @ up, 0)[:, None] **
                                                         m.ns) + _spot_term(scene, spot, m, corners, up)).mean(axis=-1)
    gouraud = images["gouraud"].rgb.mean(axis=-1)[on_floor]
    peak = expected.mean(axis=-1)[on_floor].max()
    print(f"floor: Phong vs closed form max {rel.max():.1e}, p99 {np.quantile(rel, 0.99):.1e}; peak {peak:.4f}, "
          f"Gouraud's {gouraud.max():.4f} ({gouraud.max() / peak:.3f} of it), brightest corner {corner.max():.4f}")
    assert rel.max() < 1e-4 and np.quantile(rel, 0.99) < 5e-5    # measured 1.2e-5, 5.1e-6: float32 to the 80th power
    assert gouraud.max() <= corner.max() * (1 + 1e-5)
    assert gouraud.max() < 0.3 * peak                                 # measured 0.155
    # Mach bands across the 12 facets of the column: Gouraud's slope jumps at the edges.
    band = stability.mach_band_profile(scene, images)
    jumps = {mode: stability.edge_jumps(band["values"][mode], band["theta"], band["face"]) for mode in images}
    print({mode: {k: (round(v, 4) if isinstance(v, float) else v) for k, v in j.items()} for mode, j in jumps.items()})
    assert jumps["gouraud"]["edges"] >= 3
    assert jumps["gouraud"]["slope_jump"] > 3 * jumps["phong"]["slope_jump"]      # measured 0.86 against 0.13
    assert jumps["flat"]["value_jump"] > 50 * jumps["phong"]["value_jump"]        # measured 0.11 against 1.5e-4
    assert jumps["gouraud"]["value_jump"] < 0.1 * jumps["flat"]["value_jump"]     # continuous, not stepped


# ----------------------------------------------------------------------------- 8. A-buffer depth complexity


def test_the_abuffer_grows_with_depth_complexity_and_refuses_past_its_bound():
    base = load("deep_overlap", (96, 72))
    img = raster.render(base, hsr="abuffer")
    s = img.stats
    print(f"deep_overlap 96x72: {s['fragments']} fragments, per pixel mean {s['fragments_per_pixel_mean']:.2f}, "
          f"max {s['fragments_per_pixel_max']}")
    assert finite(img)
    assert 25 <= s["fragments_per_pixel_max"] <= 50                  # 24 panes and the wall over one pixel: 28
    assert 5066 <= s["fragments"] <= 506620                          # measured 50662
    with pytest.raises(raster.SceneError) as refusal:
        raster.render(base, hsr="abuffer", max_fragments=s["fragments"] - 1)
    message = str(refusal.value)
    assert f"{s['fragments']} fragments" in message and f"max_fragments={s['fragments'] - 1}" in message
    largest = []
    for n in (1, 8, 24):
        out = raster.render(stability.layered(base, n), hsr="abuffer")
        assert finite(out)
        largest.append(out.stats["fragments_per_pixel_max"])
    print("per pixel max at 1, 8, 24 panes:", largest)
    assert largest == sorted(largest) and all(n + 1 <= k <= 2 * (n + 1) for n, k in zip((1, 8, 24), largest))


# ----------------------------------------------------------------------------- 9. Warnock's subdivision depth


def test_warnock_recurses_to_single_pixels_on_tiny_polygons():
    scene = load("tiny_polygons", (64, 48))
    img = raster.render(scene, hsr="warnock")
    s = img.stats
    print(f"64x48: depth {s['max_depth']}, areas per level {s['areas_per_level']}, endings {s['endings']}")
    assert finite(img)
    assert np.array_equal(img.object_id, raster.render(scene).object_id)
    assert s["max_depth"] == int(np.ceil(np.log2(64))) == 6          # down to single pixels
    assert s["endings"]["pixel"] == s["areas_per_level"][-1]          # the last level: pixels resolved by depth
    assert 73 <= s["endings"]["pixel"] <= 7320                        # measured 732
    assert len(s["areas_per_level"]) == s["max_depth"] + 1


# ----------------------------------------------------------------------------- 10. back-face detection alone


def test_backface_alone_refuses_a_non_convex_object_that_it_would_draw_wrong():
    scene = load("nonconvex")
    with pytest.raises(raster.SceneError, match="object 'L block' is not convex"):
        raster.render(scene, hsr="backface")
    choice = plan(scene)
    assert choice.hsr != "backface" and "not convex" in choice.why["hsr"]
    zbuffer = raster.render(scene)
    ids, _ = raycast(scene)
    assert (ids != zbuffer.object_id).sum() <= 10                     # edge pixels
    geometry = zbuffer.geometry
    drawn, _ = without_depth_test(geometry.xy, *scene.camera.size)
    face = np.where(drawn >= 0, geometry.face[geometry.source[np.maximum(drawn, 0)]], -1)
    wrong = np.count_nonzero(face != zbuffer.face)
    covered = np.count_nonzero(zbuffer.object_id >= 0)
    print(f"no depth test: {wrong} of {covered} pixels show the wrong face; {zbuffer.stats['culled']} back faces "
          "culled")
    assert 57 <= wrong <= 5710                                         # measured 571 at 128x96
    assert np.array_equal(drawn >= 0, zbuffer.object_id >= 0)         # the same pixels, other faces
    assert finite(zbuffer)


# ----------------------------------------------------------------------------- 11. the eye inside a closed object


def test_the_eye_inside_a_closed_box_sees_no_walls_where_mitsuba_sees_them_unlit(mitsuba_reference):
    scene = load("conventions/inside_box")
    room, ball = 0, 1
    walls = scene.objects[room].mesh
    corners = scene.objects[ball].mesh.corners
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    ball_back = np.count_nonzero(np.einsum("ij,ij->i", corners[:, 0] - scene.camera.eye, cross) > 0)
    for hsr in OPAQUE_AND_ABUFFER:
        img = raster.render(scene, hsr=hsr)
        assert finite(img)
        assert not np.any(img.object_id == room)
        assert img.stats["culled"] == len(walls.faces) + ball_back    # all 12 of the box, seen from inside
    print(f"culled {img.stats['culled']} = 12 walls + {ball_back} of the ball's back faces")
    ref = mitsuba_reference(scene)
    on_walls = ref.object_id == room
    ka_ia = scene.objects[room].material.ka * scene.ambient
    print(f"Mitsuba: {on_walls.sum()} wall pixels, radiance there {np.unique(ref.rgb[on_walls][:, 0])}")
    assert on_walls.sum() > 0.8 * on_walls.size
    assert np.allclose(ref.rgb[on_walls], ka_ia, rtol=1e-6)          # one-sided: no light, the ambient term
    img = raster.render(scene)
    assert np.all(img.object_id[on_walls] == -1)                      # where the raster shows the background
    same = (img.object_id == ball) & (ref.object_id == ball) & ~metrics.near_edges(img.object_id, ref.object_id)
    rel = metrics.relative_error(img.rgb[same], ref.rgb[same])
    print(f"ball: {same.sum()} pixels, relative error max {rel.max():.1e}")
    assert same.sum() > 500 and rel.max() < 5e-5                      # measured 5e-6
    with pytest.raises(raster.SceneError, match="2 objects"):
        raster.render(scene, hsr="backface")


# ----------------------------------------------------------------------------- the report


def test_validation_stability_writes_an_offline_report(tmp_path, capsys):
    cases = "backface_nonconvex,interpenetrating"
    assert validation_main(["stability", "--quick", "--cases", cases, "--report", str(tmp_path)]) == 0
    assert "report ->" in capsys.readouterr().out
    record = json.loads((tmp_path / "stability.json").read_text())
    assert list(record["cases"]) == cases.split(",") and record["quick"] is True
    page = (tmp_path / "index.html").read_text()
    for key, case in record["cases"].items():
        assert (tmp_path / case["figure"]).stat().st_size > 10_000
        assert f'src="{case["figure"]}"' in page and case["test"].startswith("tests/test_stability.py::test_")
        assert case["test"].split("::")[1] in globals()                  # the test named is here
        assert case["numbers"] and case["explains"]
    assert "http" not in page                                          # offline: nothing fetched
    assert record["cases"]["interpenetrating"]["numbers"]["wrong_pixels_plain"] == 1899     # as the test above
    assert validation_main(["stability", "--cases", "nonsense", "--report", str(tmp_path)]) == 2


@pytest.mark.slow
def test_every_case_of_the_stability_report_has_its_scene_test_and_figure(tmp_path):
    assert validation_main(["stability", "--quick", "--report", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "stability.json").read_text())
    assert list(record["cases"]) == list(stability.CASES)
    for key, case in record["cases"].items():
        assert (tmp_path / case["figure"]).is_file()
        assert case["test"].split("::")[1] in globals()
        for scene in case["scene"].split(", "):
            assert (SCENES.parent / scene.split(" ")[0]).is_file(), scene


# ----------------------------------------------------------------------------- 12. a scene far from the origin


@pytest.mark.parametrize("offset", [1e3, 1e6, 1e7])
def test_a_scene_far_from_the_origin_keeps_its_closed_form_depth_and_radiance(offset):
    # In float32 world coordinates a point 1e6 from the origin is known to 0.06 (radiance was
    # 2-5 % off there); the shading stage works relative to the scene's centre.
    base = load("near_plane")
    shift = offset * stability.DIRECTION
    scene = base.moved(shift)
    img = raster.render(scene)
    ids, t, p, tie = _visible_planes(scene, shift)
    on_floor = (img.object_id == 0) & (ids == 0)
    depth = np.abs(img.depth[on_floor] - t[on_floor]) / t[on_floor]
    light, m = scene.lights[0], base.objects[0].material
    to_light = light.position - p[on_floor]
    diffuse = to_light[:, 1] / np.linalg.norm(to_light, axis=-1) ** 3
    expected = m.ka * scene.ambient + m.kd * light.intensity * diffuse[:, None]
    rad = np.linalg.norm(img.rgb[on_floor] - expected, axis=-1) / np.linalg.norm(expected, axis=-1)
    print(f"moved {offset:g}: frame {scene.triangles.frame}, depth {depth.max():.2e}, radiance {rad.max():.2e}")
    assert np.linalg.norm(scene.triangles.frame) > 0.5 * offset
    assert not ((img.object_id != ids) & ~tie).any() and on_floor.sum() > 1000
    assert depth.max() < 1e-6 and rad.max() < 5e-6                     # measured 1.6e-7, 5.1e-7 (as at the origin)
