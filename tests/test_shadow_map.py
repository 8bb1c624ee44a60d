"""Shadow maps (shadows="map"): against Mitsuba's shadow rays at the exact pixel centres.

The truth is the reference's ``shadow`` (H, W, L): 1 where the shadow ray from the visible
point to the light is blocked. Comparisons are made on the points that face each light by
their geometric normal (taken here from the scene's meshes, turned towards the eye on
two-sided surfaces) at pixels where the raster and Mitsuba see the same object. A
disagreement is a false shadow (acne: the raster blocks, Mitsuba does not) or a missed
shadow (peter-panning: the other way round); one within a pixel of the reference's
shadow boundary is an edge tie. The failure modes are shown on the scenes made for
them: acne on the grazing floor without bias, peter-panning at the contact scene's
panel with a large one, a moved occluder, the cube map's seams, filtering. The sweeps
of bias and map resolution are slow-marked and print tables.
"""

import functools
import warnings
from pathlib import Path

import numpy as np
import pytest

import raster
import raster.shadows.map as map_module
from raster.geometry import prepare
from raster.hsr import get as get_method
from raster.lights import LightSamples, PointLight
from raster.plan import with_samples
from raster.shadows import ShadowMap, TransparentOccluderWarning
from raster.render import TransparencyWarning

SCENE_DIR = Path(__file__).parent.parent / "scenes"
SHADOW_SCENES = ("shadow_box", "slats", "grazing", "contact")
SIZE = (160, 120)
#: The brief's bar: agreement with the shadow rays at default settings, on every shadow scene.
AGREEMENT = 0.995


@functools.cache
def _scene(name, size=SIZE):
    return raster.load_scene(SCENE_DIR / f"{name}.toml").with_size(size)


_renders = {}


def _render(scene, **options):
    """raster.render(scene, shadows="map", **options), once per scene and options."""
    key = (id(scene), tuple(sorted(options.items())))
    if key not in _renders:
        _renders[key] = (scene, raster.render(scene, shadows="map", **options))
    return _renders[key][1]


def _to_light(light, points):
    """Unit vectors (..., 3) from points towards a light, in closed form."""
    if isinstance(light, raster.DirectionalLight):
        d = np.broadcast_to(-light.direction, points.shape)
    else:
        d = light.position - points
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _geometric_normals(scene, ref):
    """(H, W, 3) the face normal of the reference's visible triangle, towards the eye where two-sided."""
    normal = np.zeros(ref.position.shape)
    for k, obj in enumerate(scene.objects):
        sel = ref.object_id == k
        n = obj.mesh.face_normals[ref.face[sel]]
        if obj.two_sided:
            behind = np.einsum("ij,ij->i", n, scene.camera.eye - ref.position[sel]) < 0
            n = np.where(behind[:, None], -n, n)
        normal[sel] = n
    return normal


def _near(mask):
    """Pixels within one pixel (8-neighbourhood) of a change of ``mask``."""
    padded = np.pad(mask, 1, mode="edge")
    h, w = mask.shape
    out = np.zeros(mask.shape, dtype=bool)
    for dy in range(3):
        for dx in range(3):
            out |= padded[dy:dy + h, dx:dx + w] != mask
    return out


def _compare(scene, img, ref, light=0):
    """Agreement of the raster's shadow (>= 0.5) with the shadow rays on the compared pixels."""
    facing = np.einsum("...j,...j->...", _geometric_normals(scene, ref), _to_light(scene.lights[light], ref.position))
    compared = (ref.object_id >= 0) & (img.object_id == ref.object_id) & (facing > 0)
    raster_blocked = img.shadow[..., light] >= 0.5
    mitsuba_blocked = ref.shadow[..., light] >= 0.5
    false = compared & raster_blocked & ~mitsuba_blocked
    missed = compared & ~raster_blocked & mitsuba_blocked
    ties = (false | missed) & _near(mitsuba_blocked)
    n = int(compared.sum())
    return {"pixels": n, "shadowed": int((compared & mitsuba_blocked).sum()), "false": int(false.sum()),
            "missed": int(missed.sum()), "ties": int(ties.sum()),
            "agreement": 1 - (false.sum() + missed.sum()) / n, "compared": compared, "false_mask": false,
            "missed_mask": missed}


def _line(name, c):
    return (f"{name}: agreement {100 * c['agreement']:.2f} % of {c['pixels']} pixels ({c['shadowed']} shadowed); "
            f"false {c['false']}, missed {c['missed']}, of them edge ties {c['ties']}")


# ----------------------------------------------------------------------------- against Mitsuba


@pytest.mark.parametrize("name", SHADOW_SCENES)
def test_shadow_maps_agree_with_mitsubas_shadow_rays_at_default_settings(name, mitsuba_reference):
    scene = _scene(name)
    c = _compare(scene, _render(scene), mitsuba_reference(scene, shadows=True))
    print(_line(name, c))
    assert c["shadowed"] > 300                 # the scene has shadows to get right
    assert c["agreement"] >= AGREEMENT
    assert c["false"] + c["missed"] - c["ties"] <= 2   # away from the boundary, (almost) no error


def test_zero_bias_acnes_the_grazing_floor_and_fails_the_comparison(mitsuba_reference):
    scene = _scene("grazing")
    ref = mitsuba_reference(scene, shadows=True)
    default = _compare(scene, _render(scene), ref)
    bare = _compare(scene, _render(scene, map_bias=0.0, map_slope_bias=0.0), ref)
    print(_line("grazing, default bias", default))
    print(_line("grazing, no bias", bare))
    assert bare["agreement"] < AGREEMENT
    assert bare["false"] > 0.3 * bare["pixels"]                     # measured 48 %
    assert bare["false"] > 500 * max(default["false"], 1)           # measured 6,400 against 3
    floor = bare["compared"] & (ref.object_id == [o.name for o in scene.objects].index("floor"))
    assert bare["false_mask"][floor].mean() > 0.4                 # the grazing floor shadows itself


def test_a_large_bias_peter_pans_at_the_contact(mitsuba_reference):
    scene = _scene("contact")
    ref = mitsuba_reference(scene, shadows=True)
    default = _compare(scene, _render(scene), ref)
    large = _compare(scene, _render(scene, map_bias=64.0), ref)
    print(_line("contact, default bias", default))
    print(_line("contact, map_bias=64", large))
    assert large["agreement"] < AGREEMENT
    assert large["missed"] > 20 * max(default["missed"], 1)     # measured 531 against 7
    assert large["false"] <= default["false"]
    # The lost shadow (but for edge ties) lies on the floor next to the occluders' feet.
    p = ref.position[large["missed_mask"] & ~_near(ref.shadow[..., 0] >= 0.5)]
    assert np.all(np.abs(p[:, 1]) < 1e-6)
    panel_x = 0.5
    box_lo, box_hi = np.array([-0.8, -0.0]), np.array([-0.2, 0.6])
    near_panel = np.abs(p[:, 0] - panel_x) < 0.4
    near_box = np.all((p[:, [0, 2]] > box_lo - 0.4) & (p[:, [0, 2]] < box_hi + 0.4), axis=1)
    near_column = np.hypot(p[:, 0] + 0.4, p[:, 2] + 0.8) < 0.15 + 0.4
    assert np.all(near_panel | near_box | near_column)


@pytest.mark.parametrize("shift, wrong", [(0.15, "missed"), (-0.15, "false")])
def test_a_moved_occluder_fails_the_comparison(shift, wrong, mitsuba_reference):
    """The box moved along x in the raster's scene only: moved towards the light (+x), the
    raster misses part of the reference's shadow; moved away (-x), it casts shadow where
    the reference is lit (the other side of each change is hidden from the camera by the
    box, or not compared: the pixels see different objects)."""
    scene = _scene("shadow_box")
    ref = mitsuba_reference(scene, shadows=True)
    box = [o.name for o in scene.objects].index("box")
    objects = list(scene.objects)
    objects[box] = raster.Object("box", raster.mesh.box((-0.2 + shift, 0.5, -1.3), (0.5, 1.0, 0.5)),
                                 scene.objects[box].material)
    moved = scene.replace(objects=objects)
    c = _compare(moved, raster.render(moved, shadows="map"), ref)
    print(_line(f"shadow_box, box moved by {shift} along x", c))
    assert c["agreement"] < AGREEMENT
    assert c[wrong] > 100


@pytest.mark.parametrize("k", [1, 3])
def test_cube_map_seams_show_no_error(k, mitsuba_reference):
    """Points within 3 texels of a seam of the point light's cube (where two of |x|, |y|, |z|
    of the direction to the light are nearly equal), shadowed and lit, agree with the
    shadow rays; filtering must read across the seam (the face's margin)."""
    scene = _scene("shadow_box")
    ref = mitsuba_reference(scene, shadows=True)
    img = _render(scene, map_filter=k)
    c = _compare(scene, img, ref)
    a = np.sort(np.abs(ref.position - scene.lights[0].position), axis=-1)
    texels = (1 - a[..., 1] / a[..., 2]) * 1022 / 2          # distance to the seam in face texels
    seam = (texels < 3) & c["compared"]
    blocked = ref.shadow[..., 0] >= 0.5
    errors = (c["false_mask"] | c["missed_mask"]) & seam
    ties = errors & _near(blocked)
    print(f"filter {k}: {seam.sum()} pixels at a seam, {(seam & blocked).sum()} shadowed; errors {errors.sum()} "
          f"(edge ties {ties.sum()}); fractions there {np.unique(img.shadow[seam, 0])}")
    assert (seam & blocked).sum() > 10 and (seam & ~blocked).sum() > 50
    assert errors.sum() == 0
    inner = seam & blocked & ~_near(blocked)
    assert np.all(img.shadow[inner, 0] == 1)                   # every tap of a shadowed point is shadowed


def test_lights_almost_touching_a_floor_cast_no_acne_on_it(mitsuba_reference):
    """near_light's two lights hang 0.01 above a floor: most of it is lit within a degree of
    grazing (tan(theta) up to 200), where the slope term must keep growing. With it held
    at tan(theta) <= 10 the maps blackened 12 % and 26 % of the floor (false shadow)."""
    scene = raster.load_scene(SCENE_DIR / "near_light.toml")
    ref = mitsuba_reference(scene, shadows=True)
    img = raster.render(scene, shadows="map")
    for light in range(2):
        c = _compare(scene, img, ref, light)
        print(_line(f"near_light, light {light}", c))
        assert c["pixels"] > 4000 and c["false"] == 0


def test_percentage_closer_filtering_gives_fractions_in_0_1_at_the_boundary(mitsuba_reference):
    scene = _scene("slats")
    ref = mitsuba_reference(scene, shadows=True)
    img = _render(scene, map_filter=3)
    s = img.shadow[..., 0]
    assert s.min() >= 0 and s.max() <= 1 and np.isfinite(img.rgb).all()
    assert np.allclose(s * 9, np.rint(s * 9), atol=1e-5)          # shares of 9 taps
    partial = (s > 0) & (s < 1)
    boundary = _near(ref.shadow[..., 0] >= 0.5)
    print(f"{partial.sum()} fractional pixels, {(partial & ~boundary).sum()} of them off the reference's boundary")
    assert partial.sum() > 100
    assert (partial & boundary).sum() >= 0.9 * partial.sum()
    c = _compare(scene, img, ref)
    print(_line("slats, 3 x 3 filter", c))
    assert c["agreement"] >= AGREEMENT


@pytest.mark.parametrize("name", ["shadow_box", "slats"])
def test_shadowed_radiance_matches_mitsubas_shadowed_reference(name, mitsuba_reference):
    scene = _scene(name)
    ref = mitsuba_reference(scene, shadows=True)
    img = _render(scene)
    same = (img.object_id == ref.object_id) & (ref.object_id >= 0) & ~_near(ref.object_id)
    lit = ref.lights[..., 0, :].sum(axis=-1) > 0                  # where the light's term is not 0 anyway
    agreed = same & (~lit | (img.shadow[..., 0] == ref.shadow[..., 0]))
    rel = np.abs(img.rgb[agreed] - ref.shadowed[agreed]) / np.maximum(ref.shadowed[agreed], 1e-3)
    print(f"{name}: {agreed.sum()} of {same.sum()} pixels, relative error mean {rel.mean():.2e}, "
          f"p99 {np.quantile(rel, 0.99):.2e}, max {rel.max():.2e}")
    assert agreed.sum() > 0.99 * same.sum()
    assert rel.mean() < 1e-6 and np.quantile(rel, 0.99) < 5e-6      # measured <= 1.6e-7 and 9.5e-7
    # The shadows matter: the unshadowed reference is far off on the shadowed pixels.
    dark = agreed & lit & (ref.shadow[..., 0] == 1)
    assert dark.sum() > 300
    assert np.median(np.abs(img.rgb[dark] - ref.unshadowed[dark]) / ref.unshadowed[dark]) > 0.5


@pytest.mark.parametrize("hsr, shading", [("scanline", "flat"), ("warnock", "gouraud"), ("abuffer", "phong")])
def test_every_visibility_method_and_shading_mode_gets_the_same_shadows(hsr, shading):
    """The maps depend on the scene and the lights only; the points come from visibility
    (the same for every method at the pixel centres) and the facing test from the mode's
    normal (the face normal everywhere on this scene of flat polygons)."""
    scene = _scene("shadow_box")
    img = raster.render(scene, hsr=hsr, shading=shading, shadows="map")
    assert np.array_equal(img.shadow, _render(scene).shadow)
    assert img.shadow.sum() > 300


@pytest.mark.parametrize("cutoff, views", [(59.0, 1), (61.0, 3), (89.999, 3)])
def test_a_spotlight_wider_than_one_view_casts_through_a_cube_as_its_volumes_do(cutoff, views):
    """A cone of more than MAX_SHADOW_VIEW (120 degrees) takes a cube of views (here three of
    its faces reached): a cone near 180 degrees fits no perspective view, and the one it was
    given (clamped below 180) was refused by the camera once widened by the filter's margin."""
    scene = _scene("spotlight")
    light = scene.lights[0]
    spot = raster.SpotLight(light.position, light.target, up=light.up, intensity=light.intensity, cutoff=cutoff,
                            attenuation=light.attenuation)
    scene = scene.replace(lights=[spot])
    maps, volumes = raster.render(scene, shadows="map"), raster.render(scene, shadows="volume")
    assert maps.stats["shadow_maps"] == views
    mask, exact = maps.shadow[..., 0], volumes.shadow[..., 0]
    agreement = np.mean(mask == exact)
    print(f"cutoff {cutoff}: {views} view(s), agreement with the volumes {agreement:.5f}")
    assert np.mean(exact > 0) > 0.005 and agreement > 0.999             # measured 0.9998-0.9999


# ----------------------------------------------------------------------------- the method's parts


def test_the_orthographic_map_stores_the_planes_exact_depth():
    """A tilted plane under a directional light: the Z-buffer fed z' = 1/(D - d) gives back the
    depth d along the light at each texel centre, against the ray-plane intersection."""
    normal = np.array([0.3, 1.0, -0.2]) / np.linalg.norm([0.3, 1.0, -0.2])
    u = np.cross(normal, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    corners = [1.5 * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    plane = raster.Object("plane", raster.mesh.polygon(corners))
    light = raster.DirectionalLight((0.4, -1.0, 0.3))
    camera = raster.Camera(eye=(0, 4, 0.1), target=(0, 0, 0), fov=60, size=(40, 30))
    scene = raster.Scene(camera, [plane], [light])
    geometry = prepare(scene)
    shadows = ShadowMap(scene, geometry, get_method("zbuffer").visible(scene, geometry), map_resolution=64)
    view = shadows._view(0, light.direction, at_infinity=True).maps[0]
    view.drawn()
    depth = view.depth
    rows, cols = np.nonzero(np.isfinite(depth))
    assert len(rows) > 0.3 * depth.size
    # World points on the light's rays through the texel centres, at depth 0 along the light.
    x = (cols + 0.5 - shadows.margin) / view.scale + view.low[0]
    y = (rows + 0.5 - shadows.margin) / view.scale + view.low[1]
    right, down, travel = view.frame
    start = x[:, None] * right + y[:, None] * down
    d = -(start @ normal) / (travel @ normal)                # where the ray meets the plane
    error = np.abs(depth[rows, cols] - d)
    print(f"orthographic depth: max error {error.max():.2e} (scene size {shadows.diagonal:.2f})")
    assert error.max() < 5e-15 * shadows.diagonal                  # measured 5.5e-16 of it


class _TwoBulbs(raster.Light):
    """A light of two point samples (each half the intensity), for the sample-origin grouping."""

    kind = "two_bulbs"
    keys = frozenset()

    def __init__(self, a, b, intensity, per_point=False):
        self.a, self.b = np.asarray(a, float), np.asarray(b, float)
        self.intensity, self.name, self.per_point = np.asarray(intensity, float), None, per_point

    def samples(self, points, frame=None):
        origin = np.stack([self.a, self.b])[:, None] - (0 if frame is None else frame)
        d = origin.astype(points.dtype) - points[None]
        dist = np.linalg.norm(d, axis=-1)
        if self.per_point:
            origin = np.broadcast_to(origin, (2, len(points), 3))
        return LightSamples(d / dist[..., None], dist, 0.5 / dist ** 2, self.intensity, origin)

    def digest(self):
        return ("two_bulbs", tuple(self.a), tuple(self.b), tuple(self.intensity), self.per_point)


@pytest.mark.parametrize("per_point", [False, True])
def test_a_light_of_several_samples_gets_a_cube_per_sample(per_point):
    scene = _scene("shadow_box")
    a, b = (0.6, 2.2, 0.0), (-0.6, 2.0, 0.4)
    two = raster.render(scene.replace(lights=[_TwoBulbs(a, b, (6, 6, 6), per_point)]), shadows="map",
                        map_resolution=256)
    one = [raster.render(scene.replace(lights=[PointLight(p, (6, 6, 6))]), shadows="map",
                         map_resolution=256).shadow[..., 0] for p in (a, b)]
    values = np.unique(two.shadow)
    print("blocked fractions of the two-sample light:", values, "maps drawn:", two.stats["shadow_maps"])
    assert set(values.tolist()) == {0.0, 0.5, 1.0}
    assert np.array_equal(two.shadow[..., 0], (one[0] + one[1]) / 2)


class _Spot(PointLight):
    """A point light that offers a 90-degree frustum straight down (as a spotlight would)."""

    def shadow_frustum(self):
        return {"eye": self.position, "target": self.position - (0, 1, 0), "up": (0, 0, -1), "fov": 90.0}


def test_a_light_that_offers_a_frustum_gets_one_perspective_map(mitsuba_reference):
    scene = _scene("contact")
    light = scene.lights[0]
    img = raster.render(scene.replace(lights=[_Spot(light.position, light.intensity)]), shadows="map")
    ref = mitsuba_reference(scene, shadows=True)                   # the same point source
    c = _compare(scene, img, ref)
    v = ref.position - light.position
    spread = np.maximum(np.abs(v[..., 0]), np.abs(v[..., 2])) / np.maximum(-v[..., 1], 1e-12)
    inside = (v[..., 1] < 0) & (spread < 0.999) & (ref.object_id >= 0)       # in the 90-degree pyramid
    outside = (ref.object_id >= 0) & ((v[..., 1] >= 0) | (spread > 1.01))   # beyond it and its margin
    errors = (c["false_mask"] | c["missed_mask"]) & inside
    print(_line("contact, frustum map", c), f"; errors inside the frustum {errors.sum()} of {inside.sum()}",
          f"; shadow rays blocked outside it {(outside & (ref.shadow[..., 0] == 1)).sum()}")
    assert img.stats["shadow_maps"] == 1
    assert (outside & (ref.shadow[..., 0] == 1) & c["compared"]).sum() > 50   # the panel's shadow lies outside
    assert not np.any(img.shadow[outside] > 0)                     # and is not marked: no map there
    assert errors.sum() <= (1 - AGREEMENT) * inside.sum()


@pytest.mark.parametrize("name, light", [("eye_in_shadow", 0), ("spheres", 0), ("nonconvex", 0)])
def test_a_point_light_whose_points_fit_one_view_gets_one_map_that_meets_the_default_bar(name, light,
                                                                                         mitsuba_reference):
    """The visible points all lie within a 90-degree view of the light: one map turned
    towards them replaces the cube's faces, with fewer texels, and meets the default bar
    against the shadow rays (the cube, printed beside it, has its texels finer towards its
    faces' edges)."""
    scene = _scene(name)
    point_light_only = scene.replace(lights=[scene.lights[light]])
    fitted, cube = (raster.render(point_light_only, shadows="map", map_fit=fit) for fit in (True, False))
    ref = mitsuba_reference(point_light_only, shadows=True)
    c_fit, c_cube = (_compare(point_light_only, img, ref) for img in (fitted, cube))
    print(_line(f"{name}, fitted", c_fit), f"({fitted.stats['shadow_maps']} map);", _line("cube", c_cube),
          f"({cube.stats['shadow_maps']} maps)")
    assert fitted.stats["shadow_maps"] == 1 < cube.stats["shadow_maps"]
    assert fitted.stats["shadow_map_texels"] < cube.stats["shadow_map_texels"]
    assert c_fit["shadowed"] > 100
    assert c_fit["agreement"] >= AGREEMENT
    assert c_fit["false"] + c_fit["missed"] - c_fit["ties"] <= 2


def test_points_beyond_a_fitted_view_take_a_cube(monkeypatch):
    """shadow_box's floor and wall spread beyond one 90-degree view of the light: a cube, the
    same shadows as with map_fit=False. Points the view was not fitted to (not the render's
    own, here every point) are looked up in a cube too."""
    scene = _scene("shadow_box")
    assert _render(scene).stats["shadow_maps"] == 3
    assert np.array_equal(_render(scene).shadow, _render(scene, map_fit=False).shadow)
    fitted = _scene("nonconvex")
    monkeypatch.setattr(map_module.ShadowMap, "_rows", lambda self, points: None)
    again = raster.render(fitted, shadows="map")
    assert again.stats["shadow_maps"] == 3
    assert np.array_equal(again.shadow, raster.render(fitted, shadows="map", map_fit=False).shadow)


def test_points_facing_away_from_the_light_are_not_marked(mitsuba_reference):
    """The box's faces turned from the light: a shadow ray from there would hit the box
    itself, but img.shadow leaves them 0 (the model already gives them no light), and so
    does the reference."""
    scene = _scene("shadow_box")
    ref = mitsuba_reference(scene, shadows=True)
    img = _render(scene)
    away = (img.object_id >= 0) & (np.einsum("...j,...j->...", img.normal, _to_light(scene.lights[0], ref.position)) <= 0)
    print(f"{away.sum()} pixels face away, {(away & (ref.shadow[..., 0] == 1)).sum()} of them blocked for Mitsuba")
    assert away.sum() > 100
    assert np.all(img.shadow[away, 0] == 0) and np.all(ref.shadow[away, 0] == 0)


@pytest.mark.parametrize("per_sample", [False, True])
def test_points_past_a_smooth_spheres_terminator_are_in_its_shadow(per_sample, mitsuba_reference):
    """Past the terminator of a smooth sphere the interpolated normal still faces the light
    but the face does not: the light's back-face test hides the face, Mitsuba's shadow ray
    starts inside the sphere's silhouette, and both mark it blocked. The map, drawn without
    that face, would hold the floor behind it there. ``per_sample``: the same through the
    table an area light's samples are tested by (two coincident bulbs)."""
    scene = _scene("spheres")
    light = scene.lights[0]
    if per_sample:
        scene = scene.replace(lights=[_TwoBulbs(light.position, light.position, light.intensity, False)]
                              + list(scene.lights[1:]))
    ref = mitsuba_reference(_scene("spheres"), shadows=True)
    img = raster.render(scene, shadows="map")
    to_light = _to_light(light, ref.position)
    geometric = np.einsum("...j,...j->...", _geometric_normals(scene, ref), to_light)
    shading = np.einsum("...j,...j->...", img.normal, to_light)
    band = (img.object_id == ref.object_id) & (ref.object_id >= 0) & (geometric <= 0) & (shading > 0)
    print(f"{band.sum()} pixels past the terminator; blocked for Mitsuba {(ref.shadow[band, 0] == 1).sum()}, "
          f"for the map {(img.shadow[band, 0] == 1).sum()}")
    assert band.sum() > 50
    assert np.all(ref.shadow[band, 0] == 1) and np.all(img.shadow[band, 0] == 1)


def test_transparent_occluders_cast_opaque_shadows_with_a_warning():
    scene = _scene("shadow_box")
    box = [o.name for o in scene.objects].index("box")
    objects = list(scene.objects)
    objects[box] = objects[box].with_material(raster.Material("glass", kd=(0.2, 0.2, 0.2), kt=0.6))
    glass = scene.replace(objects=objects)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TransparencyWarning)
        with pytest.warns(TransparentOccluderWarning, match="'box'"):
            img = raster.render(glass, shadows="map")
    assert img.stats["shadow_map_transparent"] == 1
    assert np.array_equal(img.shadow, _render(scene).shadow)
    assert _render(scene).stats["shadow_map_transparent"] == 0


def test_the_maps_drawn_are_counted_and_only_their_windows_drawn():
    img = _render(_scene("shadow_box"))
    # The visible points lie in 3 faces of the light's cube (-y, -z, -x), of 1024 x 1024 texels,
    # and reach part of each.
    print("texels drawn:", img.stats["shadow_map_texels"], "of", 3 * 1024 ** 2)
    assert img.stats["shadow_maps"] == 3
    assert 0.05 * 3 * 1024 ** 2 < img.stats["shadow_map_texels"] < 0.8 * 3 * 1024 ** 2


@pytest.mark.parametrize("name, options", [("shadow_box", {}), ("contact", {"map_filter": 3}),
                                           ("spotlight", {"map_resolution": 256})])
def test_a_window_gives_the_same_shadows_as_the_whole_map(monkeypatch, name, options):
    scene = _scene(name)
    windowed = raster.render(scene, shadows="map", **options)
    widen = map_module._Perspective.widen
    monkeypatch.setattr(map_module._Perspective, "widen", lambda self, box: widen(self, (0, 0, *self.size)))
    full = raster.render(scene, shadows="map", **options)
    assert full.stats["shadow_map_texels"] > windowed.stats["shadow_map_texels"]
    assert np.array_equal(windowed.shadow, full.shadow)


@pytest.mark.parametrize("name, options", [("shadow_box", {}), ("contact", {"map_filter": 3}), ("slats", {}),
                                           ("area", {"map_resolution": 256}), ("nonconvex", {"map_filter": 3})])
@pytest.mark.parametrize("hsr", ["zbuffer", "abuffer"])
def test_points_placed_once_give_the_shadows_of_points_placed_at_each_look_up(monkeypatch, name, options, hsr):
    scene = _scene(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        placed = raster.render(scene, hsr=hsr, shadows="map", **options)
        monkeypatch.setattr(map_module._View, "_place", lambda self, taps: None)     # as when out of room
        again = raster.render(scene, hsr=hsr, shadows="map", **options)
    assert placed.stats["shadow_map_biased"] == again.stats["shadow_map_biased"]
    assert np.array_equal(placed.shadow, again.shadow) and np.array_equal(placed.rgb, again.rgb)
    assert placed.shadow.any()


def test_maps_beyond_the_memory_budget_are_refused_before_they_are_drawn():
    scene = _scene("shadow_box")
    with pytest.raises(raster.SceneError, match=r"shadow maps \(map_resolution=4096\) needs about .* memory_budget"):
        raster.render(scene, shadows="map", map_resolution=4096, memory_budget="64M")
    img = raster.render(scene, shadows="map", map_resolution=4096, memory_budget="1G")   # 22 M texels, 19 B each
    assert img.stats["shadow_map_texels"] * map_module.TEXEL < 2 ** 30 and img.shadow.any()


class _SplitBulbs(_TwoBulbs):
    """Two samples whose origins move with the side of the scene a point is on (x < 0 or not)."""

    def samples(self, points, frame=None):
        # the side of the scene in world x (points are relative to ``frame``)
        world_x = points[:, 0] + (0 if frame is None else frame[0])
        shift = np.where(world_x < 0, -0.3, 0.3).astype(points.dtype)[None, :, None] * np.array([1, 0, 0])
        origin = (np.stack([self.a, self.b])[:, None] + shift - (0 if frame is None else frame)).astype(points.dtype)
        d = origin - points[None]
        dist = np.linalg.norm(d, axis=-1)
        return LightSamples(d / dist[..., None], dist, 0.5 / dist ** 2, self.intensity, origin)


def test_a_light_whose_sample_origins_differ_from_point_to_point_is_grouped_by_origin(monkeypatch):
    scene = _scene("shadow_box").replace(lights=[_SplitBulbs((0.6, 2.2, 0.0), (-0.6, 2.0, 0.4), (6, 6, 6))])
    grouped = raster.render(scene, shadows="map", map_resolution=256)
    monkeypatch.setattr(map_module.ShadowMap, "_rows", lambda self, points: None)
    again = raster.render(scene, shadows="map", map_resolution=256)
    assert grouped.stats["shadow_maps"] > 6 and grouped.shadow.any()
    assert np.array_equal(grouped.shadow, again.shadow)


def test_an_area_lights_maps_are_kept_one_sample_at_a_time():
    # Its samples' maps together would need four times the budget; one sample's fit.
    scene = with_samples(raster.load_scene("scenes/area.toml"), 3)
    img = raster.render(scene, shadows="map", map_resolution=512, memory_budget="24M")
    print("texels drawn:", img.stats["shadow_map_texels"], "in", img.stats["shadow_maps"], "maps")
    assert img.stats["shadow_map_texels"] * map_module.KEPT_TEXEL > 3 * 24 * 2 ** 20
    assert img.shadow.any() and (img.shadow < 1).any()


@pytest.mark.parametrize("options, message", [
    ({"map_resolution": 0}, "render map_resolution"), ({"map_resolution": 256.0}, "render map_resolution"),
    ({"map_bias": -1}, "render map_bias"), ({"map_slope_bias": float("nan")}, "render map_slope_bias"),
    ({"map_filter": 0}, "render map_filter"), ({"map_filter": 2.5}, "render map_filter"),
])
def test_bad_map_options_are_named(options, message):
    with pytest.raises(raster.SceneError, match=message):
        raster.render(_scene("contact", (32, 24)), shadows="map", **options)


def test_map_options_belong_to_shadow_maps_and_are_listed_in_help():
    for key in ShadowMap.options:
        assert key in raster.render.__doc__
    with pytest.raises(raster.SceneError, match="applies to shadows='map' only"):
        raster.render(_scene("contact", (32, 24)), map_resolution=256)


# ----------------------------------------------------------------------------- measurements


@pytest.mark.slow
def test_acne_and_peter_panning_against_bias_and_agreement_against_resolution(mitsuba_reference):
    """The measurement behind the defaults, printed as tables: false (acne) and missed
    (peter-panning) pixels against the bias, and agreement against the map resolution."""
    scenes = {name: _scene(name, (240, 180)) for name in SHADOW_SCENES}
    refs = {name: mitsuba_reference(s, shadows=True) for name, s in scenes.items()}
    biases = [(0, 0), (0.25, 0.5), (0.5, 1.0), (1.0, 1.5), (2, 1.5), (4, 1.5), (8, 1.5), (16, 1.5), (32, 1.5),
              (64, 1.5), (1.0, 4), (1.0, 8), (1.0, 16)]
    print("\nmap_bias, map_slope_bias: false / missed pixels per scene (" + ", ".join(scenes) + ")")
    table = {}
    for b, s in biases:
        row = [_compare(sc, raster.render(sc, shadows="map", map_bias=b, map_slope_bias=s), refs[n])
               for n, sc in scenes.items()]
        table[b, s] = row
        print(f"{b:5} {s:4}: " + "  ".join(f"{c['false']:6d} / {c['missed']:4d}" for c in row))
    print("map_resolution: agreement % per scene")
    agreement = {}
    for res in (128, 256, 512, 1024, 2048):
        agreement[res] = [_compare(sc, raster.render(sc, shadows="map", map_resolution=res), refs[n])["agreement"]
                          for n, sc in scenes.items()]
        print(f"{res:5}: " + "  ".join(f"{100 * a:6.2f}" for a in agreement[res]))
    # No bias acnes every scene; the default does not; a large constant peter-pans the contact scene.
    assert all(c["false"] > 0.3 * c["pixels"] for c in table[0, 0])
    assert all(c["agreement"] >= AGREEMENT for c in table[1.0, 1.5])
    contact = list(scenes).index("contact")
    missed = [table[b, 1.5][contact]["missed"] for b in (1.0, 8, 32, 64)]
    assert missed == sorted(missed) and missed[-1] > 20 * missed[0]
    # Finer maps agree better (aliasing of the slats' stripes).
    slats = list(scenes).index("slats")
    assert agreement[2048][slats] > agreement[512][slats] > agreement[128][slats]
