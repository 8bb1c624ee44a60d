"""Absorption (the notes' T = t e^{-a d}, ``Material(absorption=a)``): the A-buffer's pixels
through closed transparent objects against ``(1 - k_t) I_front + k_t e^{-a d} I_behind``
with ``d`` from a ray-box intersection written here, per layer for several objects and a
non-convex one; ``a = 0`` and open surfaces as before; the back faces adding nothing of
their own; rays that start inside an object; Mitsuba's absorbing medium within its noise;
the scene-file key and its bad values; the shadow volumes' statement that they do not
absorb.

Closed forms use ``conftest.pixel_rays`` (the look-at written out independently) and the
shared ``raster.shading.illumination`` at the points found here, as the A-buffer's other
tests do. The A-buffer shades a fragment that covers its whole pixel at the pixel centre,
so on pixels where every surface covers the whole pixel (:func:`whole_pixels`) the closed
form at the centre is exact.
"""

import numpy as np
import pytest

import raster
from raster.geometry import prepare
from raster.hsr import abuffer
from raster.scene import material_table
from raster.shading.illumination import illuminate

from conftest import SCENES, pixel_rays

SCENE_DIR = SCENES[0].parent
BLOCK = "absorbing_block.toml"


# ----------------------------------------------------------------------------- closed forms


def ray_box(origin, dirs, centre, size):
    """Where unit rays ``dirs`` (..., 3) from ``origin`` enter and leave the axis-aligned box:
    distances t_in, t_out (t_in >= t_out: missed) and the entry face's outward normal."""
    lo, hi = np.asarray(centre) - np.asarray(size) / 2, np.asarray(centre) + np.asarray(size) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / dirs, (hi - origin) / dirs
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    axis = np.argmax(near, axis=-1)
    normal = np.zeros(dirs.shape)
    np.put_along_axis(normal, axis[..., None], -np.sign(np.take_along_axis(dirs, axis[..., None], -1)), -1)
    return near.max(axis=-1), far.min(axis=-1), normal


def shade(scene, oid, points, normals):
    """The illumination model (H, W, 3) of object ``oid`` at world points (H, W, 3)."""
    p, n = points.reshape(-1, 3), normals.reshape(-1, 3)
    to_eye = scene.camera.eye - p
    to_eye /= np.linalg.norm(to_eye, axis=1, keepdims=True)
    return illuminate(p, n, to_eye, np.full(len(p), oid), material_table(scene), scene.lights,
                      scene.ambient).radiance.reshape(points.shape)


def layered(scene, boxes, wall):
    """The notes' law per layer, (H, W, 3), and (H, W) the number of boxes each pixel ray
    crosses: the wall (object ``wall``, the plane z = 0 facing +z) seen through the boxes
    [(object id, centre, size)] from the farthest to the nearest,
    ``I = (1 - k_t) I_front + k_t e^{-a d} I``, d measured along the ray."""
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    t_wall = -cam.eye[2] / d[..., 2]
    image = shade(scene, wall, cam.eye + t_wall[..., None] * d, np.broadcast_to([0.0, 0.0, 1.0], d.shape))
    hits = [(oid,) + ray_box(cam.eye, d, c, s) for oid, c, s in boxes]
    crossed = np.zeros(d.shape[:2], dtype=int)
    for oid, t_in, t_out, normal in sorted(hits, key=lambda h: -np.nanmin(np.where(h[1] < h[2], h[1], np.nan))):
        m = scene.objects[oid].material
        hit = (t_in < t_out) & (t_in > 0)
        front = shade(scene, oid, cam.eye + t_in[..., None] * d, normal)
        law = (1 - m.kt) * front + m.kt * np.exp(-m.absorption * np.maximum(t_out - t_in, 0))[..., None] * image
        image = np.where(hit[..., None], law, image)
        crossed += hit
    return image, crossed


def block_scene(size=(160, 120), **material):
    """scenes/absorbing_block.toml at ``size`` (its own by default), the glass's material changed by ``material``."""
    scene = raster.load_scene(SCENE_DIR / BLOCK).with_size(size)
    glass = scene.objects[0].material
    keys = dict(kd=glass.kd, kt=glass.kt, absorption=glass.absorption) | material
    return scene.replace(objects=[scene.objects[0].with_material(raster.Material("glass", **keys)),
                                  *scene.objects[1:]])


def block_geometry(scene):
    """The block's (object id, centre, size) from its mesh's bounds."""
    v = scene.objects[0].mesh.vertices
    return 0, (v.max(axis=0) + v.min(axis=0)) / 2, v.max(axis=0) - v.min(axis=0)


def whole_pixels(scene):
    """(H, W) pixels whose every fragment (front faces) covers all of the pixel: no edge in them."""
    frags, _ = abuffer.fragment_table(scene, prepare(scene))
    w, h = scene.camera.size
    partial = np.bincount(frags.pixel[frags.coverage < 1], minlength=w * h)
    return ((partial == 0) & (np.bincount(frags.pixel, minlength=w * h) > 0)).reshape(h, w)


def relative(a, b):
    return np.abs(a - b).max(axis=-1) / np.maximum(np.abs(b).max(axis=-1), 1e-12)


# ----------------------------------------------------------------------------- the law


@pytest.mark.parametrize("absorption", [1.5, 0.0])
def test_pixels_through_the_block_are_the_notes_law_with_the_ray_box_distance(absorption):
    scene = block_scene(absorption=absorption)
    img = raster.render(scene, hsr="abuffer")
    expected, crossed = layered(scene, [block_geometry(scene)], wall=1)
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    _, _, entry = ray_box(cam.eye, d, *block_geometry(scene)[1:])
    inner = whole_pixels(scene) & (crossed == 1)
    # entries through the front, the top and the right face, each well sampled
    for axis in range(3):
        assert np.count_nonzero(inner & (entry[..., axis] > 0)) >= 20
    error = relative(img.rgb[inner], expected[inner])
    through = np.linalg.norm(img.rgb[inner] - expected[inner], axis=-1)
    print(f"\na = {absorption}: {inner.sum()} pixels through the block, max relative error {error.max():.2e} "
          f"(absolute {through.max():.2e})")
    assert error.max() <= 5e-6         # float32 shading; asked: 1e-5
    if absorption:
        # the law is not the unabsorbed one: the middle passes e^{-1.5 * 1.1}
        unabsorbed = raster.render(block_scene(absorption=0.0), hsr="abuffer").rgb
        assert np.min(img.rgb[inner].sum(axis=-1) / unabsorbed[inner].sum(axis=-1)) < 0.4


def test_several_objects_and_a_non_convex_one_absorb_per_layer():
    """A block of two disjoint boxes in one mesh (one closed, non-convex object: a ray can
    enter it twice) partly in front of another absorbing block, before a lit wall."""
    cam = raster.Camera((0.6, 0.5, 6), (0, 0, 0), (0, 1, 0), 36, (96, 72))
    near = [((-0.3, 0.15, 2.4), (0.6, 0.7, 0.5)), ((-0.15, 0.0, 1.5), (0.7, 0.6, 0.4))]
    far = ((0.1, 0.0, 0.6), (1.4, 1.2, 0.6))
    parts = [raster.mesh.box(c, s) for c, s in near]
    twin = raster.Mesh(np.concatenate([m.vertices for m in parts]),
                       np.concatenate([parts[0].faces, parts[1].faces + len(parts[0].vertices)]),
                       polygons=np.concatenate([parts[0].polygons, parts[1].polygons + 6]), closed=True)
    objects = [raster.Object("twin", twin, raster.Material("a", kd=(0.1, 0.3, 0.3), kt=0.7, absorption=2.0)),
               raster.Object("far", raster.mesh.box(*far), raster.Material("b", kd=(0.3, 0.1, 0.2), kt=0.6,
                                                                           absorption=0.8)),
               raster.Object("wall", raster.mesh.polygon([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]]),
                             raster.Material("w", kd=(0.8, 0.6, 0.2)))]
    scene = raster.Scene(cam, objects, [raster.PointLight((1.5, 4, 7), (60, 60, 60))], ambient=(0.02, 0.02, 0.02))
    img = raster.render(scene, hsr="abuffer")
    expected, crossed = layered(scene, [(0, *near[0]), (0, *near[1]), (1, *far)], wall=2)
    inner = whole_pixels(scene)
    for layers in (1, 2, 3):
        assert np.count_nonzero(inner & (crossed == layers)) >= 10
    error = relative(img.rgb[inner], expected[inner])
    print(f"\n{inner.sum()} pixels through 0-3 layers: max relative error {error.max():.2e}")
    assert error.max() <= 5e-6         # float32 shading; asked: 1e-5
    assert img.stats["absorbing_no_exit"] == 0


def test_the_composite_passes_k_t_e_ad_per_subsample_of_each_fragment():
    """One pixel: a transparent layer of two triangles (k_t = 0.6), each over half the
    subsamples with its own e^{-a d} (0.5 and 0.2), in front of an opaque surface in two
    halves. Each half behind receives k_t e^{-a d} of the triangle in front of it, and what
    is absorbed goes to no one: weights 0.4 * 0.5 each in front, 0.6 * 0.5 * 0.5 and
    0.6 * 0.2 * 0.5 behind, nothing left for the background."""
    low, high = 0x0000FFFF, 0xFFFF0000
    frags = raster.fragments.Fragments(1, 1, np.zeros(4, dtype=np.int64), np.arange(4),
                                       point=np.full((4, 2), 0.5), coverage=np.full(4, 0.5),
                                       mask=np.array([low, high, low, high], dtype=np.uint32),
                                       depth=np.array([1.0, 1.0, 2.0, 2.0]),
                                       transmittance=np.array([0.5, 0.2, 1.0, 1.0]))
    weight, left = raster.composite.coverage_weights(frags, np.array([0.4, 0.4, 1.0, 1.0]), np.array([0, 0, 1, 1]))
    assert np.allclose(weight, [0.2, 0.2, 0.15, 0.06], rtol=1e-12) and np.allclose(left, 0.0, atol=1e-15)


# ----------------------------------------------------------------------------- what stays as it was


def test_without_absorption_a_closed_block_renders_as_its_front_faces_alone():
    """a = 0: the image is exactly that of the block's faces turned towards the eye as an
    open surface (the one layer of front faces the A-buffer has always composited)."""
    scene = block_scene(absorption=0.0)
    block = scene.objects[0]
    mesh = block.mesh
    corners = mesh.corners
    towards = np.einsum("ij,ij->i", corners[:, 0] - scene.camera.eye,
                        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])) < 0
    shell = raster.Mesh(mesh.vertices, mesh.faces[towards], mesh.vertex_normals, polygons=mesh.polygons[towards],
                        closed=False)
    open_scene = scene.replace(objects=[raster.Object("block", shell, block.material), *scene.objects[1:]])
    img, reference = raster.render(scene, hsr="abuffer"), raster.render(open_scene, hsr="abuffer")
    for aov in ("rgb", "depth", "object_id"):
        assert np.array_equal(getattr(img, aov), getattr(reference, aov))
    assert "exit_fragments" not in img.stats
    # a vanishing absorption goes the other way (back faces rasterised) to the same picture
    faint = raster.render(block_scene(absorption=1e-12), hsr="abuffer")
    assert faint.stats["exit_fragments"] > 0
    print(f"\na = 1e-12 against a = 0: max relative difference {relative(faint.rgb, img.rgb).max():.1e}")
    assert relative(faint.rgb, img.rgb).max() <= 3e-7          # float32 rounding of the output


def test_an_open_surface_with_absorption_is_one_layer_with_d_zero():
    scene = raster.load_scene(SCENE_DIR / "transparent.toml").with_size((48, 36))
    pane = scene.objects[0]
    absorbing = pane.with_material(raster.Material("glass", kd=pane.material.kd, kt=pane.material.kt,
                                                   absorption=3.0))
    img = raster.render(scene.replace(objects=[absorbing, *scene.objects[1:]]), hsr="abuffer")
    assert np.array_equal(img.rgb, raster.render(scene, hsr="abuffer").rgb)
    assert "exit_fragments" not in img.stats


def test_the_back_faces_add_no_colour_or_coverage_and_opaque_objects_stay_one_sided():
    """Over a black background the block shows only (1 - k_t) of its front faces, whatever
    its absorption: the exit fragments add nothing. An opaque closed cube beside it keeps
    its back faces culled: the exit fragments are the block's alone, and the cube's pixels
    are the same with or without the block's absorption."""
    scenes = {a: block_scene(absorption=a) for a in (1.5, 0.0)}
    alone = {a: raster.render(s.replace(objects=s.objects[:1]), hsr="abuffer") for a, s in scenes.items()}
    for aov in ("rgb", "depth", "object_id"):
        assert np.array_equal(getattr(alone[1.5], aov), getattr(alone[0.0], aov))
    assert alone[1.5].stats["exit_fragments"] > 0

    cube = raster.Object("cube", raster.mesh.box((1.6, 0.6, 1.8), (0.6, 0.6, 0.6)),
                         raster.Material("stone", kd=(0.5, 0.5, 0.45)))
    img = {a: raster.render(s.replace(objects=[*s.objects, cube]), hsr="abuffer") for a, s in scenes.items()}
    assert img[1.5].stats["exit_fragments"] == raster.render(scenes[1.5], hsr="abuffer").stats["exit_fragments"]
    seen = img[1.5].object_id == 2
    assert seen.sum() > 100
    assert np.array_equal(img[1.5].rgb[seen], img[0.0].rgb[seen])


# ----------------------------------------------------------------------------- rays that start inside


def test_a_ray_that_starts_inside_absorbs_nothing_there():
    """The eye inside the block, then the near plane cutting it: a pixel ray that meets an
    exit with no entry before it passes what lies behind unchanged (no k_t, no e^{-a d});
    rays that enter beyond the near plane follow the law."""
    scene = block_scene(size=(96, 72))
    wall_only = scene.replace(objects=scene.objects[1:])
    inside = scene.replace(camera=raster.Camera((0.1, 0.0, 2.3), (0, 0, 0), (0, 1, 0), 60, (64, 48)))
    img = raster.render(inside, hsr="abuffer")
    assert np.array_equal(img.rgb, raster.render(inside.replace(objects=inside.objects[1:]), hsr="abuffer").rgb)
    assert img.stats["absorbing_cut"] == 1 and img.stats["absorbing_fragments"] == 0

    cam = scene.camera
    near = 3.5          # the block lies 3.3-4.7 from the eye along the view axis, its front face 3.3-3.7
    cut = scene.replace(camera=raster.Camera(cam.eye, cam.target, cam.up, cam.fov, cam.size, near=near))
    img = raster.render(cut, hsr="abuffer")
    assert img.stats["absorbing_cut"] == 1 and raster.render(scene, hsr="abuffer").stats["absorbing_cut"] == 0
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    t_in, t_out, _ = ray_box(cam.eye, d, *block_geometry(scene)[1:])
    forward = (cam.target - cam.eye) / np.linalg.norm(cam.target - cam.eye)
    z_in, z_out = t_in * (d @ forward), t_out * (d @ forward)
    hit = t_in < t_out
    started_inside = hit & (z_in < near) & (z_out > near)
    entered = hit & (z_in > near)
    expected, _ = layered(cut, [block_geometry(cut)], wall=1)
    wall = raster.render(wall_only, hsr="abuffer").rgb
    inner = whole_pixels(cut)
    # a margin of a pixel from where the near plane cuts the faces (clipped edges)
    assert np.count_nonzero(inner & started_inside) > 50 and np.count_nonzero(inner & entered) > 50
    assert np.array_equal(img.rgb[inner & started_inside], wall[inner & started_inside])
    error = relative(img.rgb[inner & entered], expected[inner & entered])
    print(f"\nnear plane through the block: {np.count_nonzero(inner & started_inside)} pixels start inside "
          f"(= the wall alone), {np.count_nonzero(inner & entered)} enter: max relative error {error.max():.2e}")
    assert error.max() <= 5e-6         # float32 shading; asked: 1e-5


# ----------------------------------------------------------------------------- Mitsuba


def test_the_block_against_mitsubas_absorbing_medium_within_its_noise():
    """scenes/absorbing_block.toml against Mitsuba's twin (``to_mitsuba(transparency=True)``:
    the faces turned to the eye masked with opacity 1 - k_t, the others ``null``, a
    ``homogeneous`` medium of sigma_t = a and albedo 0 inside, ``volpath``), 16 x 16
    jitter-free samples per pixel and two sampler seeds. volpath decides the mask and the
    medium per sample, so its pixels through the block are noisy; the noise of the two
    seeds' mean is measured from their difference. The raster must sit within it: its
    error no larger than that noise (RMS over the pixels), and no bias beyond what the
    noise allows; the law without absorption is far outside it."""
    pytest.importorskip("mitsuba")
    from validation.translate import to_mitsuba
    from validation.variant import mitsuba

    mi = mitsuba()
    scene = raster.load_scene(SCENE_DIR / BLOCK).with_size((48, 36))
    spp = 256
    renders = []
    for seed in (0, 1):
        d = to_mitsuba(scene, plugins="physical", spp=spp, transparency=True)
        assert "Mask" in str(d["block"].bsdf()) and "Null" in str(d["block exit"].bsdf())
        d["camera"]["sampler"]["seed"] = seed
        renders.append(np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)[..., :3])
    mean, noise = (renders[0] + renders[1]) / 2, (renders[0] - renders[1]) / 2
    img = raster.render(scene, hsr="abuffer")
    block = img.object_id == 0
    region = block.copy()
    for dy in (-1, 0, 1):                       # away from the block's silhouette
        for dx in (-1, 0, 1):
            region &= np.roll(np.roll(block, dy, axis=0), dx, axis=1)
    n = int(region.sum())
    scale = mean[region].mean()
    rms_noise = np.sqrt(np.mean(noise[region] ** 2))
    error = img.rgb[region] - mean[region]
    rms_error = np.sqrt(np.mean(error ** 2))
    bias = error.mean()
    unabsorbed = raster.render(block_scene(size=(48, 36), absorption=0.0), hsr="abuffer").rgb
    rms_wrong = np.sqrt(np.mean((unabsorbed[region] - mean[region]) ** 2))
    print(f"\n{n} pixels through the block, {spp} spp x 2 seeds: noise of the mean {rms_noise / scale:.2e} RMS "
          f"(relative to the mean radiance {scale:.3g}); raster - Mitsuba {rms_error / scale:.2e} RMS, mean "
          f"{bias / scale:+.2e} (3 standard errors: {3 * rms_noise / np.sqrt(n) / scale:.1e}); without "
          f"absorption {rms_wrong / scale:.2e} RMS")
    assert rms_error <= 1.5 * rms_noise
    assert abs(bias) <= 3 * rms_noise / np.sqrt(n)      # the channels share their samples: n, not 3 n
    assert rms_wrong >= 10 * rms_noise


def test_mitsubas_twin_masks_where_camera_rays_enter_and_nothing_where_they_leave():
    """A closed transparent object's twin: its faces turned towards the eye (the front,
    top and right faces of the block seen from above right: 6 triangles) keep the mask,
    the other 6 are the ``null`` shape ``"block exit"``, both around the medium when it
    absorbs; an open pane stays one masked shape."""
    pytest.importorskip("mitsuba")
    from validation.translate import to_mitsuba
    from validation.variant import mitsuba

    mi = mitsuba()
    for absorption in (1.5, 0.0):
        d = to_mitsuba(block_scene(size=(16, 12), absorption=absorption), plugins="physical", transparency=True)
        entry, exit_ = d["block"], d["block exit"]
        assert (entry.face_count(), exit_.face_count()) == (6, 6)
        assert "Mask" in str(entry.bsdf()) and "Null" in str(exit_.bsdf())
        media = [shape.interior_medium() for shape in (entry, exit_)]
        if absorption:
            for medium in media:
                params = mi.traverse(medium)
                assert "Homogeneous" in str(medium) and params["scale"] == 1
                assert np.allclose(params["sigma_t.value.value"], absorption) and params["albedo.value.value"] == 0
        else:
            assert media == [None, None]
        assert d["integrator"] == {"type": "volpath", "max_depth": 2}
    pane = to_mitsuba(raster.load_scene(SCENE_DIR / "transparent.toml").with_size((16, 12)), transparency=True)
    assert "Mask" in str(pane["pane"].bsdf()) and "pane exit" not in pane


# ----------------------------------------------------------------------------- shadows, the file, bad values


def test_shadow_volumes_say_that_they_do_not_absorb():
    scene = block_scene(size=(32, 24))
    img = raster.render(scene, hsr="abuffer", shadows="volume")
    assert img.stats["shadow_volume_unabsorbed"] == 1
    assert raster.render(block_scene(size=(32, 24), absorption=0.0), hsr="abuffer",
                         shadows="volume").stats["shadow_volume_unabsorbed"] == 0


def test_the_scene_file_reads_absorption():
    scene = raster.load_scene(SCENE_DIR / BLOCK)
    assert scene.objects[0].material.absorption == 1.5 and scene.objects[1].material.absorption == 0.0
    assert list(scene.materials["absorption"]) == [1.5, 0.0]


@pytest.mark.parametrize("value, expected", [
    (-0.5, "expected a number >= 0, got -0.5"),
    (float("nan"), "expected a finite number"),
    (float("inf"), "expected a finite number"),
    ("thick", "expected a number, got 'thick'"),
    (True, "expected a number, got true"),
])
def test_bad_absorption_values_are_named(value, expected):
    with pytest.raises(raster.SceneError, match=f"material 'glass' absorption: {expected}"):
        raster.Material("glass", kt=0.5, absorption=value)


def test_absorption_on_an_opaque_material_is_refused():
    with pytest.raises(raster.SceneError, match=r"material 'stone' absorption: applies to transparent materials "
                                                r"only \(kt > 0\)"):
        raster.Material("stone", absorption=1.0)
    assert raster.Material("stone", absorption=0.0).absorption == 0.0


@pytest.mark.parametrize("line, expected", [
    ("absorption = -1", "key 'absorption': material 'glass' absorption: expected a number >= 0, got -1"),
    ("absorption = 'lots'", "key 'absorption': expected a number, got 'lots'"),
    ("absorption = 2\nkt = 0.0", "key 'absorption': material 'glass' absorption: applies to transparent"),
])
def test_bad_absorption_in_a_scene_file_names_file_table_and_key(tmp_path, line, expected):
    text = (SCENE_DIR / BLOCK).read_text().replace("kt = 0.8\nabsorption = 1.5                 "
                                                    "# per unit length (world units)", line)
    assert line in text
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(raster.SceneError) as info:
        raster.load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: [[material]] #1: ") and expected in message and "\n" not in message
