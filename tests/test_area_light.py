"""Area lights: the N-sample estimate against closed forms written out here, against
Mitsuba's exact twin (one ``textbook_patch`` per sample) and against Mitsuba's own
``area`` emitter as the grid grows; the drawn parallelogram; the scene file."""

import numpy as np
import pytest

import raster
import validation
from validation.metrics import near_edges, relative_error

# A 1 x 1 lamp at height 1, counter-clockwise seen from below: it faces -y.
LAMP = [[-0.5, 1.0, -0.5], [0.5, 1.0, -0.5], [0.5, 1.0, 0.5], [-0.5, 1.0, 0.5]]
HSR = [m for m in raster.METHODS if m != "backface"]


def grid(vertices, n):
    """The n x n cell centres of a parallelogram, written out."""
    v0, v1, _, v3 = np.asarray(vertices, dtype=np.float64)
    return np.array([v0 + (a + 0.5) / n * (v1 - v0) + (b + 0.5) / n * (v3 - v0) for a in range(n) for b in range(n)])


def n_sample_sum(vertices, radiance, n, x, normal):
    """sum_j I_j max(0, cos theta_x) / d_j^2, I_j = L_e (A/N) max(0, cos theta_j) / pi, at one point x."""
    v0, v1, _, v3 = np.asarray(vertices, dtype=np.float64)
    cross = np.cross(v1 - v0, v3 - v0)
    area = np.linalg.norm(cross)
    total = np.zeros(3)
    for p in grid(vertices, n):
        d = np.linalg.norm(p - x)
        to_light = (p - x) / d
        cos_emitter = max(0.0, -to_light @ cross / area)
        cos_surface = max(0.0, to_light @ normal)
        total += np.asarray(radiance) * (area / n**2) * cos_emitter * cos_surface / (np.pi * d * d)
    return total


def lambert_irradiance(vertices, radiance, x, normal):
    """The exact irradiance (k, 3) of a uniform Lambertian polygon of radiance L seen from its
    front by points x (k, 3) with unit normals (3,), wholly above their tangent planes:
    Lambert's formula E = (L / 2) |sum_k Theta_k (u_k . N)|, Theta_k the angle the edge k
    subtends at x and u_k the unit normal of the plane through x and that edge."""
    v = np.asarray(vertices, dtype=np.float64)
    total = np.zeros(len(x))
    for k in range(len(v)):
        a, b = v[k] - x, v[(k + 1) % len(v)] - x
        u = np.cross(a, b)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        total += np.arccos(np.clip(cos, -1, 1)) * (u @ normal)
    return 0.5 * np.abs(total)[:, None] * np.asarray(radiance, dtype=np.float64)


# ----------------------------------------------------------------------------- the estimate


def test_n_sample_sum_equals_its_closed_form_at_points():
    light = raster.AreaLight(LAMP, radiance=(2.0, 3.0, 4.0), samples=3)
    points = np.array([[0.0, 0.0, 0.0], [0.7, 0.2, -0.3], [2.0, 0.9, 0.1], [0.1, 1.5, 0.0]])
    normals = np.array([[0.0, 1.0, 0.0], [0.6, 0.8, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    s = light.samples(points)
    assert s.count == 9 and np.allclose(s.origin[:, 0], grid(LAMP, 3), rtol=0, atol=1e-15)
    # The textbook's sum over the samples: I_l sum_s scale_s max(0, N . L_s).
    got = light.intensity * np.einsum("sn,sn->n", s.scale, np.maximum(np.einsum("snj,nj->sn", s.direction,
                                                                                normals), 0))[:, None]
    expected = np.array([n_sample_sum(LAMP, (2.0, 3.0, 4.0), 3, x, nrm) for x, nrm in zip(points, normals)])
    err = relative_error(got[:3], expected[:3])
    print("n-sample sum vs closed form, relative:", err)
    assert err.max() < 3e-15
    assert np.all(expected[2] > 0)                            # a grazing normal: some samples below its horizon
    assert np.all(s.direction[:, 3, 1] < 0) and np.all(got[3] == 0)  # facing the lamp's back: it emits nothing
    single = light.samples(points.astype(np.float32))
    assert single.direction.dtype == single.scale.dtype == np.float32
    assert np.allclose(single.scale, s.scale, rtol=1e-5, atol=0)


def test_points_in_the_lamps_plane_get_nothing_even_at_a_sample():
    light = raster.AreaLight(LAMP, radiance=3.0, samples=1)          # its one sample at (0, 1, 0)
    with np.errstate(all="raise"):
        s = light.samples(np.array([[0.0, 1.0, 0.0], [0.3, 1.0, 0.2]], dtype=np.float32))
    assert np.array_equal(s.scale, [[0.0, 0.0]]) and np.array_equal(s.distance[0, 0], 0.0)
    # The camera looks straight up at that sample: the centre pixel's point is the sample.
    camera = raster.Camera(eye=(0, 0, 0), target=(0, 1, 0), up=(0, 0, -1), fov=60, size=(5, 5))
    scene = raster.Scene(camera, [], [light])                        # the drawn lamp alone
    for shading in ("flat", "gouraud", "phong"):
        img = raster.render(scene, shading=shading)
        assert img.object_id[2, 2] == 0 and np.array_equal(img.rgb[2, 2], [3, 3, 3]) and np.isfinite(img.rgb).all()


@pytest.mark.parametrize("size", [1e30, 1e-30])
def test_a_lamp_scaled_to_huge_or_tiny_lengths_lights_its_scaled_points_as_at_unit_scale(size):
    # cos theta / d^2 (A / N) is a pure number: at 1e30 A / d^3 overflowed float32 and the
    # image was NaN, at 1e-30 it underflowed to 0 / 0.
    points = np.array([[0.0, 0.0, 0.0], [0.7, 0.2, -0.3], [2.0, 0.9, 0.1]], dtype=np.float32)
    unit = raster.AreaLight(LAMP, samples=3).samples(points)
    with np.errstate(all="raise"):
        scaled = raster.AreaLight(np.array(LAMP) * size, samples=3).samples(points * np.float32(size))
    print("scaled lamp's sample scale, relative to the unit lamp's:", relative_error(scaled.scale, unit.scale).max())
    assert np.allclose(scaled.scale, unit.scale, rtol=2e-6, atol=0)
    floor = raster.Object("floor", raster.mesh.polygon(np.array([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]])))
    camera = raster.Camera(eye=(0, 3, 4), target=(0, 0, 0), fov=50, size=(20, 15))
    images = [raster.render(raster.Scene(raster.Camera(eye=np.multiply(camera.eye, k), target=(0, 0, 0), fov=50,
                                                       size=(20, 15), near=0.01 * k),
                                         [raster.Object("floor", raster.mesh.polygon(floor.mesh.vertices * k))],
                                         [raster.AreaLight(np.array(LAMP) * k, samples=2)]), shadows="volume").rgb
              for k in (1.0, size)]
    assert np.isfinite(images[1]).all() and images[0].max() > 0
    assert np.allclose(images[1], images[0], rtol=5e-6, atol=0)                   # measured 8e-7


def test_n_sample_estimate_converges_to_lamberts_formula():
    x = np.array([[0.3, 0.0, -0.2], [1.2, 0.0, 0.4]])
    exact = lambert_irradiance(LAMP, (1.0, 1.0, 1.0), x, np.array([0.0, 1.0, 0.0]))
    errors = []
    for n in (1, 2, 4, 8, 16):
        s = raster.AreaLight(LAMP, samples=n).samples(x)
        estimate = np.pi * np.einsum("sn,sn->n", s.scale, np.maximum(s.direction[..., 1], 0))
        errors.append(np.max(np.abs(estimate - exact[:, 0]) / exact[:, 0]))
    print("relative error against Lambert's formula, n = 1, 2, 4, 8, 16:", errors)
    assert all(b < a / 3 for a, b in zip(errors, errors[1:]))     # the midpoint rule: about 1/n^2
    assert errors[-1] < 1e-3


# ----------------------------------------------------------------------------- against Mitsuba


def _room(n, size=(64, 47), point_light=True):
    """A floor and a tilted back wall under the lamp (nothing between the lamp and them),
    seen from below the lamp so that its front shows; optionally a point light too."""
    floor = raster.Object("floor", raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]),
                          raster.Material("floor", kd=(0.6, 0.5, 0.4)))
    wall = raster.Object("wall", raster.mesh.polygon([[-2, 0, -1.5], [2, 0, -1.5], [2, 2, -2.5], [-2, 2, -2.5]]),
                         raster.Material("wall", kd=(0.3, 0.5, 0.7)))
    lights = [raster.AreaLight(LAMP, radiance=(4.0, 3.5, 3.0), samples=n, name="lamp")]
    if point_light:
        lights.append(raster.PointLight((1.5, 1.5, 1.0), (2.0, 2.0, 2.0)))
    camera = raster.Camera(eye=(0.2, 0.6, 3.0), target=(0.0, 0.5, 0.0), fov=70, size=size)
    return raster.Scene(camera, [floor, wall], lights)


@pytest.mark.parametrize("n", [1, 3, 4])
def test_raster_equals_mitsubas_textbook_twin_sample_for_sample(n, mitsuba_reference):
    scene = _room(n)
    img = raster.render(scene, hsr="zbuffer", shading="phong", shadows="none", per_light=True)
    ref = mitsuba_reference(scene)
    lamp = [o.name for o in scene.objects].index("lamp")
    assert np.count_nonzero(ref.object_id == lamp) > 20          # the lamp's front is in view
    away = (img.object_id == ref.object_id) & (ref.object_id >= 0) & ~near_edges(img.object_id, ref.object_id)
    assert np.mean(img.object_id == ref.object_id) > 0.995
    err = relative_error(img.rgb, ref.rgb)[away]
    area_err = relative_error(img.per_light[:, :, 0], ref.lights[:, :, 0])[away & (ref.object_id != lamp)]
    print(f"n = {n}: raster vs textbook twin, relative: mean {err.mean():.2e}, max {err.max():.2e}; "
          f"the area light's channel alone: max {area_err.max():.2e}")
    assert err.max() <= 1e-5 and area_err.max() <= 1e-4
    assert np.all(ref.rgb[away & (ref.object_id == lamp)] == [4.0, 3.5, 3.0])
    # The lamp's own mesh is in Mitsuba's scene, yet no shadow ray to its samples is blocked.
    assert np.all(mitsuba_reference(scene, shadows=True).shadow[..., 0] == 0)


def test_reference_shadow_of_an_area_light_is_the_blocked_share_of_its_samples():
    """A box between the lamp and the floor: at each floor point, the reference's shadow is
    the fraction of the segments to the N samples that cross the box (slab test), and its
    shadowed radiance the closed-form sum over the unblocked samples."""
    n = 3
    lo, hi = np.array([-0.2, 0.4, -0.2]), np.array([0.2, 0.6, 0.2])
    box = raster.Object("box", raster.mesh.box((lo + hi) / 2, hi - lo), raster.Material("box", kd=0.0))
    floor = raster.Object("floor", raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]),
                          raster.Material("floor", kd=(0.5, 0.5, 0.5)))
    camera = raster.Camera(eye=(0, 2.5, 2.0), target=(0, 0, 0), fov=50, size=(48, 37))
    scene = raster.Scene(camera, [floor, box], [raster.AreaLight(LAMP, (2.0, 2.0, 2.0), n)])
    ref = validation.reference(scene, shadows=True)
    on_floor = ref.object_id == 0
    p = ref.position[on_floor]
    blocked = np.zeros(len(p))
    shadowed = np.zeros(len(p))
    clear = np.ones(len(p), dtype=bool)                   # no segment grazes the box
    for q in grid(LAMP, n):
        d = q - p
        with np.errstate(divide="ignore"):
            t0, t1 = (lo - p) / d, (hi - p) / d
        near, far = np.minimum(t0, t1).max(axis=1), np.maximum(t0, t1).min(axis=1)
        hit = (near < far) & (far > 0) & (near < 1)
        clear &= np.abs(far - near) > 1e-3
        blocked += hit / n**2
        dist = np.linalg.norm(d, axis=1)
        term = 2.0 * (1.0 / n**2) * (d[:, 1] / dist) * (d[:, 1] / dist) / (np.pi * dist**2)   # cos_e = cos_x here
        shadowed += np.where(hit, 0.0, 0.5 * term)
    fractions = np.unique(np.round(blocked[clear] * n**2))
    print(f"blocked samples per floor point: {fractions.astype(int).tolist()} of {n * n}")
    assert len(fractions) > 3 and np.any((blocked > 0) & (blocked < 1))
    assert np.allclose(ref.shadow[on_floor, 0][clear], blocked[clear], rtol=0, atol=1e-6)
    err = np.abs(ref.shadowed[on_floor][clear, 0] - shadowed[clear]) / ref.unshadowed[on_floor][clear, 0]
    print(f"shadowed radiance against the sum over the unblocked samples: max {err.max():.2e} of the unshadowed")
    assert err.max() < 3e-6


def test_delta_lights_give_the_same_reference_at_any_emitter_sample_count():
    scene = _room(2)
    one, many = validation.reference(scene), validation.reference(scene, emitter_samples=3, seed=5)
    err = relative_error(many.rgb, one.rgb)
    print(f"reference with 3 x 3 emitter samples against 1: max relative {err.max():.2e}")
    assert err.max() < 1e-6 and np.array_equal(many.object_id, one.object_id)
    with pytest.raises(raster.SceneError, match="reference emitter_samples: expected a number >= 1"):
        validation.reference(scene, emitter_samples=0)


def _convergence(mitsuba_reference, sizes, emitter_samples, size):
    """Mean relative error on the floor of the raster's area light against Mitsuba's area
    emitter (stratified, ``emitter_samples``^2 samples per pixel centre, seed 1) for each n,
    and the reference's own noise (seed 1 against seed 2)."""
    refs = [mitsuba_reference(_room(1, size, point_light=False), plugins="physical", emitter_samples=emitter_samples,
                              seed=seed) for seed in (1, 2)]
    floor = (refs[0].object_id == 0) & ~near_edges(refs[0].object_id)
    noise = np.mean(relative_error(refs[0].lights[:, :, 0], refs[1].lights[:, :, 0])[floor]) / np.sqrt(2)
    errors, worst = {}, {}
    for n in sizes:
        img = raster.render(_room(n, size, point_light=False), per_light=True)
        error = relative_error(img.per_light[:, :, 0], refs[0].lights[:, :, 0])[floor]
        errors[n], worst[n] = np.mean(error), np.max(error)
    exact = lambert_irradiance(LAMP, (4.0, 3.5, 3.0), refs[0].position[floor], np.array([0.0, 1.0, 0.0]))
    bias = np.mean(relative_error(refs[0].lights[:, :, 0][floor], np.array([0.6, 0.5, 0.4]) / np.pi * exact))
    print(f"Mitsuba area emitter, {emitter_samples}^2 stratified samples per pixel centre: noise {noise:.2e} "
          f"(seed 1 vs 2), against Lambert's formula {bias:.2e}")
    print(f"  n   N   relative error on {floor.sum()} floor pixels: mean, max")
    for n, e in errors.items():
        print(f"{n:3d} {n * n:4d}   {e:.3e}  {worst[n]:.3e}")
    return errors, noise


def test_error_against_mitsubas_area_emitter_falls_with_more_samples(mitsuba_reference):
    errors, noise = _convergence(mitsuba_reference, (1, 4), 32, (32, 23))
    assert errors[4] < errors[1] / 8 and errors[4] < 2e-2
    assert noise < errors[4] / 5


@pytest.mark.slow
def test_error_against_mitsubas_area_emitter_falls_as_n_grows_to_16(mitsuba_reference):
    errors, noise = _convergence(mitsuba_reference, (1, 2, 4, 8, 16), 256, (64, 47))
    values = list(errors.values())
    assert all(b < a / 3 for a, b in zip(values, values[1:]))      # about 1/n^2
    assert errors[16] < 1e-3
    assert noise < errors[16] / 10


# ----------------------------------------------------------------------------- the drawn lamp


def _lamp_scene(eye, n=2):
    floor = raster.Object("floor", raster.mesh.polygon([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]))
    camera = raster.Camera(eye=eye, target=(0.0, 1.0, 0.0), fov=60, size=(40, 31))
    return raster.Scene(camera, [floor], [raster.PointLight((0, 3, 0)), raster.AreaLight(LAMP, (5, 4, 3), n)])


def _inside(mask):
    """Pixels of ``mask`` whose four neighbours are in it too (no edge pixels)."""
    padded = np.pad(mask, 1)
    return mask & padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("hsr", HSR)
def test_drawn_lamp_shows_its_radiance_from_the_front_and_black_from_behind(hsr, shading):
    below, above = _lamp_scene((0.3, 0.2, 1.6)), _lamp_scene((0.3, 2.5, 1.6))
    lamp = below.objects[-1]
    assert lamp.name == "light1" and lamp.emits_for == 1 and len(below.objects) == 2
    for scene, expected in ((below, [5, 4, 3]), (above, [0, 0, 0])):
        img = raster.render(scene, hsr=hsr, shading=shading)
        seen = _inside(img.object_id == 1)
        print(f"{hsr} {shading}: {seen.sum()} lamp pixels showing {np.unique(img.rgb[seen], axis=0).tolist()}")
        assert seen.sum() > 30
        # (the A-buffer's coverage weights leave ~1e-16 of the floor behind the lamp's diagonal)
        assert np.allclose(img.rgb[seen], expected, rtol=1e-7, atol=1e-12)
        assert np.all(img.rgb[img.object_id == 0].sum(axis=1) > 0)       # the floor is lit, not drawn as a lamp


def test_backface_alone_refuses_a_scene_with_a_drawn_lamp():
    with pytest.raises(raster.SceneError, match="one closed convex object"):
        raster.render(_lamp_scene((0.3, 0.2, 1.6)), hsr="backface")


def test_drawn_lamps_are_made_once_by_the_scene():
    scene = _lamp_scene((0.3, 0.2, 1.6))
    again = raster.Scene(scene.camera, scene.objects, scene.lights)
    assert [o.name for o in again.objects] == [o.name for o in scene.with_size((8, 6)).objects] == ["floor", "light1"]
    assert [o.name for o in scene.replace(lights=scene.lights[:1]).objects] == ["floor"]
    assert np.array_equal(scene.objects[1].material.emission, [5, 4, 3]) and not scene.objects[1].material.kd.any()
    assert scene.objects[1].with_material(raster.Material()).emits_for == 1
    with pytest.raises(raster.SceneError, match="duplicate object name 'floor'"):
        raster.Scene(scene.camera, scene.objects, [raster.AreaLight(LAMP, name="floor")])


# ----------------------------------------------------------------------------- the scene file

FILE = """
[camera]
eye = [0.3, 0.2, 1.6]
target = [0, 1, 0]
fov = 60
size = [40, 31]

[[object]]
name = "floor"
shape = "polygon"
vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]

[[light]]
type = "point"
position = [0, 3, 0]

[[light]]
type = "area"
vertices = [[-0.5, 1, -0.5], [0.5, 1, -0.5], [0.5, 1, 0.5], [-0.5, 1, 0.5]]
radiance = [5, 4, 3]
samples = 2
"""


def _write(tmp_path, text):
    path = tmp_path / "area.toml"
    path.write_text(text)
    return path


def test_scene_file_area_light_is_the_one_built_in_code(tmp_path):
    scene = raster.load_scene(_write(tmp_path, FILE))
    light = scene.lights[1]
    assert isinstance(light, raster.AreaLight) and light.grid == 2 and scene.light_names == ("light0", "light1")
    assert np.array_equal(light.vertices, LAMP) and np.array_equal(light.radiance, [5, 4, 3])
    assert [(o.name, o.emits_for) for o in scene.objects] == [("floor", None), ("light1", 1)]
    assert np.array_equal(raster.render(scene).rgb, raster.render(_lamp_scene((0.3, 0.2, 1.6))).rgb)
    named = raster.load_scene(_write(tmp_path, FILE + 'name = "lamp"\n'))
    assert named.objects[-1].name == "lamp" and named.light_names[1] == "lamp"


@pytest.mark.parametrize("old, new, message", [
    ("samples = 2", "samples = 2\npower = 3", r"\[\[light\]\] #2: unknown key 'power' \(expected one of: name, "
                                              r"radiance, samples, type, vertices\)"),
    ("[0.5, 1, 0.5], [-0.5", "[0.6, 1, 0.5], [-0.5", r"\[\[light\]\] #2: key 'vertices': area light vertices: not a "
                                                     r"parallelogram"),
    (", [-0.5, 1, 0.5]]", "]", r"key 'vertices': area light vertices: expected 4 points"),
    ("[[-0.5, 1, -0.5], [0.5, 1, -0.5], [0.5, 1, 0.5], [-0.5, 1, 0.5]]", "[[0, 1, 0], [1, 1, 0], [2, 1, 0], [1, 1, 0]]",
     r"key 'vertices': area light vertices: the parallelogram has no area"),
    ("samples = 2", "samples = 0", r"key 'samples': area light samples: expected a number >= 1"),
    ("samples = 2", "samples = 2.5", r"key 'samples': expected an integer, got 2.5"),
    ("radiance = [5, 4, 3]", "radiance = [5, -4, 3]", r"key 'radiance': area light radiance: expected numbers >= 0"),
    ("samples = 2", 'samples = 2\nname = "floor"', r"duplicate object name 'floor' \(a drawn light"),
])
def test_bad_area_light_keys_are_named(tmp_path, old, new, message):
    assert old in FILE
    with pytest.raises(raster.SceneError, match=message):
        raster.load_scene(_write(tmp_path, FILE.replace(old, new)))
