"""The A-buffer (hsr="abuffer"): pixel-centre visibility equal to the Z-buffer's, coverage
masks and fragment areas against closed forms, the resolution's weights (exact areas at
single edges and across mesh edges, the mask's estimate where edges cross, at most 1 in
all), transparency against the notes' formula and Mitsuba's ``mask`` BSDF,
anti-aliasing against Mitsuba's jitter-free 16 x 16 box-filtered reference, the growth
of the fragment lists and the refusal beyond the bound, and the warning of the opaque
methods on transparent scenes.

Closed forms are computed here from the scene's numbers with an independent pinhole
projection and ray casting (``conftest.pixel_rays``); radiance comes from the shared
``raster.illumination`` at those points. The Mitsuba scenes come from
``validation.translate.to_mitsuba`` (``physical`` plugins, ``transparency=True``: the
transparent objects' BSDFs wrapped in ``mask`` with opacity ``1 - k_t``, rendered by
``volpath`` with ``max_depth = 2``: direct light only; ``mask``'s pass-through is a null
interaction that does not count as a bounce).
"""

import warnings

import numpy as np
import pytest

import raster
from raster import composite
from raster.hsr import abuffer, zbuffer
from raster.geometry import prepare
from raster.shading.illumination import illuminate
from raster.render import TransparencyWarning
from raster.scene import material_table

from conftest import SCENES, pixel_rays

SCENE_DIR = SCENES[0].parent if SCENES else None


# ----------------------------------------------------------------------------- closed forms


def grid(n_x, n_y):
    """Offsets (n, 2) of a regular n_x x n_y grid of sample centres in the unit pixel."""
    gx, gy = np.meshgrid((np.arange(n_x) + 0.5) / n_x, (np.arange(n_y) + 0.5) / n_y)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def project(points, scene):
    """Image coordinates of world points for a camera on the +z axis looking at the origin."""
    cam = scene.camera
    w, h = cam.size
    f = 0.5 * w / np.tan(np.radians(cam.fov) / 2)
    p = np.asarray(points, dtype=float)
    depth = cam.eye[2] - p[:, 2]
    return np.stack([0.5 * w + f * p[:, 0] / depth, 0.5 * h - f * p[:, 1] / depth], axis=1)


def inside_convex(poly, pts):
    """Points (n, 2) strictly inside the convex polygon ``poly`` (k, 2), either winding."""
    edge = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None]
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    return np.all(cross > 0, axis=1) | np.all(cross < 0, axis=1)


def intersection(poly, clipper):
    """The convex polygon ``poly`` (k, 2) clipped to the convex polygon ``clipper`` (m, 2)."""
    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    sign = np.sign(cross(clipper[1] - clipper[0], clipper[2] - clipper[1]))
    pts = [np.asarray(v, dtype=float) for v in poly]
    for c, d in zip(clipper, np.roll(clipper, -1, axis=0)):
        side = [sign * cross(d - c, p - c) for p in pts]
        out = []
        for k, (p, q) in enumerate(zip(pts, pts[1:] + pts[:1])):
            fp, fq = side[k], side[(k + 1) % len(pts)]
            if fp >= 0:
                out.append(p)
            if (fp >= 0) != (fq >= 0):
                out.append(p + fp / (fp - fq) * (q - p))
        pts = out
        if not pts:
            return np.zeros((0, 2))
    return np.array(pts)


def clipped_area(poly, px, py):
    """Area of the convex polygon ``poly`` inside the pixel [px, px+1] x [py, py+1]."""
    square = np.array([[px, py], [px + 1, py], [px + 1, py + 1], [px, py + 1]], dtype=float)
    pts = intersection(poly, square)
    if len(pts) == 0:
        return 0.0
    x, y = pts.T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def pixel_coverage(poly, size, n_x, n_y):
    """(H, W) fraction of each pixel's n_x x n_y sample centres inside ``poly``."""
    w, h = size
    offsets = grid(n_x, n_y)
    ys, xs = np.mgrid[0:h, 0:w]
    pts = (np.stack([xs, ys], axis=-1).reshape(-1, 1, 2) + offsets[None]).reshape(-1, 2)
    return inside_convex(poly, pts).reshape(h, w, -1).mean(axis=2)


def exact_coverage(poly, size):
    w, h = size
    return np.array([[clipped_area(poly, x, y) for x in range(w)] for y in range(h)])


def ray_plane_points(scene, z_plane):
    """(H, W, 3) world points where the pixel-centre rays meet the plane z = z_plane."""
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    t = (z_plane - cam.eye[2]) / d[..., 2]
    return cam.eye + t[..., None] * d


def radiance_on_plane(scene, oid, z_plane):
    """(H, W, 3) the illumination model on object ``oid`` (a plane z = z_plane facing +z)."""
    p = ray_plane_points(scene, z_plane).reshape(-1, 3)
    to_eye = scene.camera.eye - p
    to_eye /= np.linalg.norm(to_eye, axis=1, keepdims=True)
    normal = np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    rad = illuminate(p, normal, to_eye, np.full(len(p), oid), material_table(scene), scene.lights,
                     scene.ambient).radiance
    h, w = scene.camera.size[1], scene.camera.size[0]
    return rad.reshape(h, w, 3)


def rect(x0, x1, y0, y1, z):
    return raster.mesh.polygon([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])


def rotated_square(theta_deg, half, z, centre=(0.07, 0.03)):
    t = np.radians(theta_deg)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    rot = corners @ np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
    return np.column_stack([rot + centre, np.full(4, z)])


def edge_scene(theta, size=(32, 32)):
    """A rotated square in front of a large back square, lit along the view axis.

    With a directional light along -z both are lit head-on: constant radiance, so the
    only thing that varies across an edge pixel is coverage; the front square's shadow
    falls exactly behind it (the camera looks along the light), so shadows never show.
    """
    cam = raster.Camera(eye=(0, 0, 4), target=(0, 0, 0), up=(0, 1, 0), fov=30, size=size)
    front = raster.Object("front", raster.mesh.polygon(rotated_square(theta, 0.5, 0.5)),
                          raster.Material("f", kd=(0.8, 0.5, 0.2)))
    back = raster.Object("back", rect(-3, 3, -3, 3, 0.0), raster.Material("b", kd=(0.1, 0.3, 0.6)))
    light = raster.DirectionalLight(direction=(0, 0, -1), intensity=(1.0, 1.0, 1.0))
    return raster.Scene(cam, [front, back], [light])


def object_masks(scene, counts=False):
    """(H, W, objects) uint32: the OR of each object's fragment masks in each pixel, and
    with ``counts`` also the number of its fragments there."""
    geometry = prepare(scene)
    frags, _ = abuffer.fragment_table(scene, geometry)
    n = len(scene.objects)
    w, h = scene.camera.size
    slot = frags.pixel * n + geometry.object[geometry.source[frags.triangle]]
    masks = np.zeros(w * h * n, dtype=np.uint32)
    np.bitwise_or.at(masks, slot, frags.mask)
    if counts:
        return masks.reshape(h, w, n), np.bincount(slot, minlength=w * h * n).reshape(h, w, n)
    return masks.reshape(h, w, n)


def interior(scene, one_triangle=False):
    """(H, W) pixels where one set of objects covers all of this pixel and its 8 neighbours
    (no edge of any object within one pixel); with ``one_triangle``, also by a single
    triangle of each (no mesh edge in the pixel: every fragment is shaded at the centre)."""
    masks, count = object_masks(scene, counts=True)
    full = masks == abuffer.FULL
    clean = np.all((masks == 0) | full, axis=2)
    if one_triangle:
        clean &= np.all(count <= 1, axis=2)
    h, w = clean.shape
    key = np.where(clean, full @ (1 << np.arange(full.shape[2])), -1)
    pad = np.pad(key, 1, constant_values=-2)
    same = np.ones((h, w), dtype=bool)
    for dy in range(3):
        for dx in range(3):
            same &= pad[dy:dy + h, dx:dx + w] == key
    return same & clean


def quiet_render(scene, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TransparencyWarning)
        return raster.render(scene, **kwargs)


# ----------------------------------------------------------------------------- Mitsuba


@pytest.fixture(scope="module")
def mi():
    pytest.importorskip("mitsuba")
    variant = pytest.importorskip("validation.variant")
    return variant.mitsuba()


def mitsuba_image(mi, scene, spp):
    """Mitsuba's (H, W, 3) radiance with k x k jitter-free box-filtered samples (spp = k*k)."""
    from validation.translate import to_mitsuba

    d = to_mitsuba(scene, plugins="physical", spp=spp, transparency=raster.scene.is_transparent(scene))
    return np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)[..., :3]


# ----------------------------------------------------------------------------- pixel centres


def _soup_scene():
    """Random overlapping triangles, some of them exact duplicates (exact depth ties)."""
    rng = np.random.default_rng(11)
    v = rng.uniform(-1, 1, (90, 3)) * [1.2, 1.2, 0.5]
    faces = rng.integers(0, 90, (60, 3))
    objects = [raster.Object(f"soup {i}", raster.Mesh(v, faces[i::3], closed=False)) for i in range(3)]
    objects.append(raster.Object("twin", raster.Mesh(v, faces[::3], closed=False)))     # ties with soup 0
    cam = raster.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), 50, (48, 40))
    return raster.Scene(cam, objects, [raster.PointLight((0, 1, 2), (3, 3, 3))])


@pytest.mark.parametrize("name", [p.name for p in SCENES] + ["soup"])
def test_pixel_centre_choice_is_the_zbuffers_triangle(name):
    scene = _soup_scene() if name == "soup" else raster.load_scene(SCENE_DIR / name).with_size((64, 48))
    geometry = prepare(scene)
    frags = abuffer.visible(scene, geometry)
    chosen, stats = frags.triangle_buffer(), frags.stats
    expected, _ = zbuffer.visible_triangles(scene, geometry)
    assert np.array_equal(chosen, expected)
    img, ref = raster.render(scene, hsr="abuffer"), quiet_render(scene, hsr="zbuffer")
    assert np.array_equal(img.object_id, ref.object_id)
    assert np.array_equal(img.face, ref.face)
    assert np.array_equal(img.depth, ref.depth)
    assert np.array_equal(img.normal, ref.normal)
    assert stats["fragments"] >= np.count_nonzero(expected >= 0)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_single_surface_pixels_shade_exactly_as_the_zbuffer(shading):
    scene = raster.load_scene(SCENE_DIR / "spheres.toml").with_size((80, 60))
    frags = abuffer.visible(scene, prepare(scene))
    w, h = scene.camera.size
    count = np.bincount(frags.pixel, minlength=w * h).reshape(h, w)
    # the notes' single-surface pixels: one whole opaque fragment, nothing kept behind it
    single = (np.bincount(frags.pixel, frags.coverage == 1.0, minlength=w * h).reshape(h, w) > 0) & (count == 1)
    assert frags.stats["single_pixels"] == single.sum() and frags.stats["hidden_fragments"] > 0
    rgb = raster.render(scene, hsr="abuffer", shading=shading).rgb
    ref = raster.render(scene, hsr="zbuffer", shading=shading)
    assert single.sum() > 0.3 * single.size and (~single & (count > 0)).any()
    assert np.allclose(rgb[single], ref.rgb[single], rtol=1e-6, atol=0)
    empty = count == 0
    assert np.array_equal(rgb[empty], np.broadcast_to(scene.background, rgb[empty].shape))
    assert np.isfinite(rgb).all()


# ----------------------------------------------------------------------------- coverage and area


def sides_through(poly, size):
    """(H, W) number of sides of the polygon ``poly`` (k, 2) that cross the open pixel
    square (Liang-Barsky: a piece of positive length inside it), and (H, W) pixels
    holding a vertex."""
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w]
    count = np.zeros((h, w), dtype=int)
    for p, q in zip(poly, np.roll(poly, -1, axis=0)):
        d = q - p
        t0, t1 = np.zeros((h, w)), np.ones((h, w))
        for delta, lo in ((d[0], xs - p[0]), (d[1], ys - p[1])):
            hi = lo + 1
            if delta == 0:
                out = (lo >= 0) | (hi <= 0)
                t1 = np.where(out, -1.0, t1)
                continue
            a, b = lo / delta, hi / delta
            t0, t1 = np.maximum(t0, np.minimum(a, b)), np.minimum(t1, np.maximum(a, b))
        count += t1 - t0 > 1e-12
    corner = np.zeros((h, w), dtype=bool)
    for x, y in poly:
        if 0 <= x < w and 0 <= y < h:
            corner[int(y), int(x)] = True
    return count, corner


def front_faces(scene, oid):
    """Image triangles (n, 3, 2) of object ``oid``'s faces that face the eye."""
    mesh = scene.objects[oid].mesh
    tri = mesh.vertices[mesh.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    facing = np.einsum("nj,nj->n", normal, scene.camera.eye - tri.mean(axis=1)) > 0
    return np.array([project(t, scene) for t in tri[facing]])


def weights(scene, background):
    """(H, W) the sum of the A-buffer's fragment weights plus ``background`` times the
    background's: every fragment's intensity set to 1."""
    geometry = prepare(scene)
    frags = abuffer.visible(scene, geometry)
    surface = geometry.object[geometry.source[frags.triangle]]
    weight, left = composite.coverage_weights(frags, 1.0 - material_table(scene)["kt"][surface], surface)
    w, h = scene.camera.size
    return (np.bincount(frags.pixel, weight, minlength=w * h) + background * left).reshape(h, w)


@pytest.mark.parametrize("theta", [3, 20, 45])
def test_edge_masks_are_the_subsample_centres_and_alone_only_near_the_exact_area(theta):
    scene = edge_scene(theta)
    masks = object_masks(scene)[..., 0]
    poly = project(scene.objects[0].mesh.vertices, scene)
    # Subsample k = 8 j + i at ((i + 0.5) / 8, (j + 0.5) / 4): the mask bits, exactly.
    w, h = scene.camera.size
    ys, xs = np.mgrid[0:h, 0:w]
    pts = (np.stack([xs, ys], axis=-1).reshape(-1, 1, 2) + grid(8, 4)[None]).reshape(-1, 2)
    bits = inside_convex(poly, pts).reshape(h, w, 32)
    expected = (bits.astype(np.uint64) << np.arange(32, dtype=np.uint64)).sum(axis=2)
    assert np.array_equal(masks.astype(np.uint64), expected)
    # The mask alone estimates the area to half a row of its 4 rows: not good enough.
    coverage = np.bitwise_count(masks) / 32
    area = exact_coverage(poly, scene.camera.size)
    edge = (area > 0) & (area < 1)
    error = np.abs(coverage - area)[edge]
    print(f"\n8x4 mask count vs exact area, edges at {theta} deg: {edge.sum()} edge pixels, "
          f"max {error.max():.4f}, mean {error.mean():.4f}")
    assert error.max() <= 1 / 8 + 1e-12
    if theta == 3:
        assert error.max() > 1 / 16


def test_fragments_are_every_overlapped_pixel_with_its_exact_area_and_mask():
    """Per (pixel, triangle) pair, against closed forms computed here with scalars: a
    fragment exists exactly where the clipped area is positive, with that area, and its
    mask is the triangle's subsample centres in that pixel; triangles reaching past the
    image too."""
    offsets = grid(8, 4)
    scenes = [edge_scene(3, size=(24, 20)), _soup_scene().with_size((24, 20))]
    for scene in scenes:
        geometry = prepare(scene)
        frags, _ = abuffer.fragment_table(scene, geometry)
        stats = frags.stats
        w, h = scene.camera.size
        got = {(int(p), int(t)): (a, m) for p, t, a, m in zip(frags.pixel, frags.triangle, frags.coverage, frags.mask)}
        assert len(got) == len(frags)                                  # one fragment per pair
        expected = {}
        for t, tri in enumerate(geometry.xy):
            (x0, y0), (x1, y1) = np.floor(tri.min(axis=0)), np.floor(tri.max(axis=0))
            for py in range(max(int(y0), 0), min(int(y1) + 1, h)):
                for px in range(max(int(x0), 0), min(int(x1) + 1, w)):
                    a = clipped_area(list(tri), px, py)
                    if a > 1e-12:
                        bits = inside_convex(tri, offsets + [px, py]) @ (1 << np.arange(32, dtype=np.uint64))
                        expected[(py * w + px, t)] = (a, bits)
        assert set(expected) <= set(got)
        assert all(abs(got[k][0] - a) <= 1e-9 and got[k][1] == bits for k, (a, bits) in expected.items())
        extra = [k for k in got if k not in expected]                 # touching only, or a tiny area
        assert all(got[k][0] <= 1e-12 for k in extra)
        whole = frags.coverage == 1.0
        assert np.all(frags.mask[whole] == abuffer.FULL) and whole.any()
        assert stats["slivers"] == np.count_nonzero(frags.mask == 0)
        if scene is scenes[0]:
            assert stats["slivers"] > 0                                # area, no subsample
        else:
            assert ((geometry.xy < 0) | (geometry.xy > [w, h])).any()


@pytest.mark.parametrize("theta", [3, 20, 45])
def test_single_edge_pixels_get_the_exact_area(theta):
    """A square in front of a back square, flat constant radiance: each pixel is the exact
    area mix of the two, wherever one layer lies over a whole surface: pixels crossed by
    one side, corners, the mesh diagonals of either square, and slivers (area and no
    subsample), which the mask alone would miss."""
    scene = edge_scene(theta)
    poly = project(scene.objects[0].mesh.vertices, scene)
    area = exact_coverage(poly, scene.camera.size)
    sides, corner = sides_through(poly, scene.camera.size)
    single = (sides == 1) & ~corner
    assert single.sum() > 50 and np.all((area[single] > 0) & (area[single] < 1))
    img = raster.render(scene, hsr="abuffer", shading="flat")
    front, back = np.array([0.8, 0.5, 0.2]), np.array([0.1, 0.3, 0.6])
    expected = area[..., None] * front + (1 - area[..., None]) * back
    error = np.abs(img.rgb - expected).max(axis=2) / np.abs(front - back).max()
    masks = object_masks(scene)[..., 0]
    sliver = (masks == 0) & (area > 0)
    mask_error = np.abs(np.bitwise_count(masks) / 32 - area)[single]
    print(f"\nedges at {theta} deg: {single.sum()} single-edge pixels ({sliver.sum()} slivers), error / contrast "
          f"max {error[single].max():.1e} (the mask's count alone: max {mask_error.max():.4f}); "
          f"corner pixels max {error[corner].max():.1e}")
    assert error[single].max() <= 1e-6
    assert error.max() <= 1e-6
    if theta == 3:
        assert sliver.any()


def test_one_layer_of_a_mesh_weighs_its_exact_area():
    """The front faces of a sphere tile its silhouette: in every pixel their weights sum
    to the silhouette's exact area (vertices, mesh edges and slivers included), the
    background takes the rest, and weight plus background is 1."""
    cam = raster.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), 30, (24, 24))
    ball = raster.Object("ball", raster.mesh.sphere((0.05, 0.02, 0), 0.8, segments=12, rings=6))
    scene = raster.Scene(cam, [ball], [raster.DirectionalLight((0, 0, -1), (1, 1, 1))])
    tris = front_faces(scene, 0)
    silhouette = np.zeros((24, 24))
    for tri in tris:
        for py in range(max(int(tri[:, 1].min()), 0), min(int(tri[:, 1].max()) + 1, 24)):
            for px in range(max(int(tri[:, 0].min()), 0), min(int(tri[:, 0].max()) + 1, 24)):
                silhouette[py, px] += clipped_area(list(tri), px, py)
    total = weights(scene, 0.0)
    assert np.abs(total - silhouette).max() <= 1e-9
    assert np.abs(weights(scene, 1.0) - 1.0).max() <= 1e-12


@pytest.mark.parametrize("name", ["soup", "transparent.toml", "deep_overlap.toml"])
def test_weights_of_a_pixel_never_exceed_one(name):
    """Overlapping triangles, slivers, transparency: weights >= 0 summing to at most 1,
    the background taking exactly the rest."""
    scene = _soup_scene() if name == "soup" else raster.load_scene(SCENE_DIR / name).with_size((48, 36))
    total = weights(scene, 0.0)
    assert total.min() >= 0 and total.max() <= 1 + 1e-12
    assert np.abs(weights(scene, 1.0) - 1.0).max() <= 1e-12


def test_overlapping_edges_fall_back_to_the_mask_estimate():
    """Two squares' edges crossing in one pixel, one square nearer: the split between
    them is the mask's estimate, within its half row (1/8) of the closed form (areas of
    the near square, of the far one less their intersection); pixels crossed by one
    square's sides, over the other square or the back, stay exact."""
    cam = raster.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), 30, (32, 32))
    near = raster.Object("near", raster.mesh.polygon(rotated_square(3, 0.45, 0.6, centre=(-0.12, 0.1))),
                         raster.Material("n", kd=(0.9, 0.2, 0.1)))
    far = raster.Object("far", raster.mesh.polygon(rotated_square(20, 0.45, 0.3, centre=(0.15, -0.1))),
                        raster.Material("f", kd=(0.1, 0.8, 0.3)))
    back = raster.Object("back", rect(-3, 3, -3, 3, 0.0), raster.Material("b", kd=(0.1, 0.2, 0.9)))
    scene = raster.Scene(cam, [near, far, back], [raster.DirectionalLight((0, 0, -1), (1, 1, 1))])
    polys = [project(o.mesh.vertices, scene) for o in scene.objects[:2]]
    both_squares = intersection(polys[0], polys[1])
    share = np.zeros((32, 32, 2))
    for py in range(32):
        for px in range(32):
            overlap = clipped_area(list(both_squares), px, py) if len(both_squares) else 0.0
            share[py, px] = clipped_area(list(polys[0]), px, py), clipped_area(list(polys[1]), px, py) - overlap
    colours = np.array([o.material.kd for o in scene.objects])
    expected = share @ colours[:2] + (1 - share.sum(axis=-1))[..., None] * colours[2]
    img = raster.render(scene, hsr="abuffer", shading="flat")
    error = np.abs(img.rgb - expected).max(axis=2) / np.abs(colours[:, None] - colours[None]).max()
    sides = [sides_through(p, scene.camera.size) for p in polys]
    both = (sides[0][0] > 0) & (sides[1][0] > 0)
    one = ((sides[0][0] > 0) ^ (sides[1][0] > 0)) & ~sides[0][1] & ~sides[1][1]
    print(f"\ncrossing edges: {both.sum()} pixels with both squares' sides, error / contrast max "
          f"{error[both].max():.4f}; {one.sum()} with one square's, max {error[one].max():.1e}")
    assert both.sum() >= 2 and one.sum() > 100
    assert error[both].max() <= 1 / 8
    assert error[one].max() <= 1e-6
    assert error[~(both | sides[0][1] | sides[1][1])].max() <= 1e-6


def test_antialiasing_against_mitsuba_16x16_box_filter(mi):
    """Edge pixels against Mitsuba's 16 x 16 jitter-free box-filtered reference, within
    1/32 of the local contrast: the A-buffer's edge pixels are exact areas, Mitsuba's
    16 x 16 grid is within half a row (1/32) of them, and the whole difference is that."""
    for theta in (3, 20, 45):
        scene = edge_scene(theta)
        ref = mitsuba_image(mi, scene, spp=256)
        img = raster.render(scene, hsr="abuffer", shading="flat")
        point = raster.render(scene, hsr="zbuffer", shading="flat")
        front, back = np.array([0.8, 0.5, 0.2]), np.array([0.1, 0.3, 0.6])
        contrast = np.abs(front - back)
        poly = project(scene.objects[0].mesh.vertices, scene)
        area = exact_coverage(poly, scene.camera.size)
        edge = (area > 0) & (area < 1)
        # Mitsuba behaves as its own 16 x 16 grid of the same geometry.
        c16 = pixel_coverage(poly, scene.camera.size, 16, 16)
        assert np.allclose(ref, c16[..., None] * front + (1 - c16[..., None]) * back, atol=1e-5)
        assert np.allclose(img.rgb[~edge], ref[~edge], rtol=1e-5, atol=1e-6)
        error = (np.abs(img.rgb - ref) / contrast).max(axis=2)[edge]
        point_error = (np.abs(point.rgb - ref) / contrast).max(axis=2)[edge]
        print(f"\nA-buffer vs Mitsuba 16x16, edges at {theta} deg: {edge.sum()} edge pixels, error / contrast "
              f"max {error.max():.4f}, mean {error.mean():.4f} (point sampling: mean {point_error.mean():.4f})")
        assert error.max() <= 1 / 32
        assert np.allclose(error, np.abs(c16 - area)[edge], atol=2e-5)


def test_phong_antialiasing_against_mitsuba_is_measured(mi):
    """A smooth sphere under a point light: the A-buffer shades once per fragment, at the
    centroid of its clipped polygon, weighted by its area; Mitsuba's 16 x 16 averages
    every subsample's true radiance. Interior pixels differ by the curvature of the
    radiance across a fragment, edge pixels also by Mitsuba's grid."""
    cam = raster.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), 30, (32, 32))
    ball = raster.Object("ball", raster.mesh.sphere((0.05, 0.02, 0), 0.7, segments=48, rings=24),
                         raster.Material("m", kd=(0.7, 0.5, 0.3)))
    scene = raster.Scene(cam, [ball], [raster.PointLight((1, 1.5, 4), (12, 12, 12))])
    ref = mitsuba_image(mi, scene, spp=256)
    img = raster.render(scene, hsr="abuffer", shading="phong")
    inner = interior(scene) & (img.object_id == 0)
    masks = object_masks(scene)[..., 0]
    edge = (masks != 0) & (masks != abuffer.FULL)
    lum = ref.max(axis=2)
    lit = lum > 0.05 * lum.max()
    rel = (np.abs(img.rgb - ref).max(axis=2) / np.maximum(lum, 1e-12))[inner & lit]
    # Local contrast at an edge against the black background: the reference's radiance at
    # the nearest interior pixels.
    local = np.max([np.roll(lum * inner, s, axis=a) for a in (0, 1) for s in (-2, -1, 1, 2)], axis=0)
    near = edge & (local > 0.05 * lum.max())
    edge_err = (np.abs(img.rgb - ref).max(axis=2) / np.maximum(local, 1e-12))[near]
    print(f"\nPhong sphere vs Mitsuba 16x16: interior relative error max {rel.max():.2e}, median {np.median(rel):.2e}; "
          f"edges ({near.sum()} px) error / local contrast max {edge_err.max():.4f}, mean {edge_err.mean():.4f}")
    assert np.median(rel) <= 1e-3 and rel.max() <= 2e-3
    assert edge_err.mean() <= 1 / 64 and edge_err.max() <= 1 / 32


# ----------------------------------------------------------------------------- transparency


def _layers_scene(reverse=False):
    """An opaque back quad, two transparent quads in front of it; a point light, ambient,
    a non-black background (seen through the front quad where it overhangs)."""
    cam = raster.Camera((0, 0, 4), (0, 0, 0), (0, 1, 0), 40, (40, 32))
    objects = [
        raster.Object("back", rect(-0.9, 0.9, -0.7, 0.7, 0.0), raster.Material("back", kd=(0.2, 0.6, 0.3))),
        raster.Object("middle", rect(-0.3, 1.1, -0.5, 0.8, 0.5),
                      raster.Material("middle", kd=(0.7, 0.2, 0.6), kt=0.7)),
        raster.Object("front", rect(-1.1, 0.4, -0.6, 0.4, 1.0),
                      raster.Material("front", kd=(0.8, 0.4, 0.1), kt=0.4, ks=0.3, ns=20)),
    ]
    if reverse:
        objects = objects[::-1]
    return raster.Scene(cam, objects, [raster.PointLight((0.6, 1.0, 3.0), (6, 6, 6))], ambient=(0.05, 0.05, 0.05),
                        background=(0.02, 0.03, 0.05))


def _hits(scene, name, bounds):
    x0, x1, y0, y1, z = bounds
    p = ray_plane_points(scene, z)
    return (p[..., 0] > x0) & (p[..., 0] < x1) & (p[..., 1] > y0) & (p[..., 1] < y1)


def test_transparency_is_the_notes_formula_front_to_back():
    scene = _layers_scene()
    names = [o.name for o in scene.objects]
    planes = {"back": (-0.9, 0.9, -0.7, 0.7, 0.0), "middle": (-0.3, 1.1, -0.5, 0.8, 0.5),
              "front": (-1.1, 0.4, -0.6, 0.4, 1.0)}
    img = raster.render(scene, hsr="abuffer", shading="phong")
    # I = (1 - k_t) I_refl + k_t I_trans, from the nearest surface back to the background.
    expected = np.broadcast_to(scene.background, img.rgb.shape).copy()
    for name in ("back", "middle", "front"):
        oid = names.index(name)
        kt = scene.objects[oid].material.kt
        hit = _hits(scene, name, planes[name])[..., None]
        refl = radiance_on_plane(scene, oid, planes[name][4])
        expected = np.where(hit, (1 - kt) * refl + kt * expected, expected)
    inner = interior(scene, one_triangle=True)
    assert inner.sum() > 0.25 * inner.size
    assert np.allclose(img.rgb[inner], expected[inner], rtol=1e-6, atol=1e-9)
    # all three layers, two of them, one, and the background seen through the front quad
    front_only = _hits(scene, "front", planes["front"]) & ~_hits(scene, "back", planes["back"]) \
        & ~_hits(scene, "middle", planes["middle"])
    assert (inner & front_only).any()
    assert (inner & _hits(scene, "front", planes["front"]) & _hits(scene, "middle", planes["middle"])).any()
    # the order of the objects in the scene does not matter (the lists are sorted by depth)
    again = raster.render(_layers_scene(reverse=True), hsr="abuffer", shading="phong")
    assert np.allclose(again.rgb, img.rgb, rtol=1e-12, atol=1e-12)


def test_transparency_against_mitsuba_mask_bsdf(mi):
    """scenes/transparent.toml against ``mask`` (opacity 1 - k_t) under volpath.

    Where the radiance is constant across the pixel (the pane over the box or over the
    background, the box alone: flat faces under the sun) Mitsuba's estimate is exact:
    k_t = 0.5 lets exactly half of the 16 x 16 jitter-free samples through. Over the
    smooth ball it is not: which half passes is decided by a sample dimension independent
    of the sample's position, so the ball's variation across the pixel leaves noise. There
    the A-buffer is compared with the noise-free composite of two Mitsuba renders, the
    pane alone (its (1 - k_t) I_refl over black) plus k_t times the ball and box alone,
    away from the ball's terminator (N.L < 0.1), where Mitsuba's shadow rays from the
    faceted ball hit its own neighbouring facets (a shadow the raster does not have)."""
    scene = raster.load_scene(SCENE_DIR / "transparent.toml").with_size((48, 36))
    names = [o.name for o in scene.objects]
    pane_id, ball_id, block_id = (names.index(n) for n in ("pane", "ball", "block"))
    ref = mitsuba_image(mi, scene, spp=256)
    img = raster.render(scene, hsr="abuffer", shading="phong")
    has = object_masks(scene) == abuffer.FULL
    inner = interior(scene)
    lum = np.maximum(ref.max(axis=2), 1e-12)
    rel = np.abs(img.rgb - ref).max(axis=2) / lum
    flat = inner & ~has[..., ball_id] & (ref.max(axis=2) > 0)
    assert (flat & has[..., pane_id] & has[..., block_id]).sum() > 10
    assert (flat & has[..., pane_id] & ~has[..., block_id]).sum() > 10
    assert rel[flat].max() <= 1e-3

    kt = scene.objects[pane_id].material.kt
    pane_alone = raster.Scene(scene.camera, [scene.objects[pane_id]], scene.lights)
    behind = raster.Scene(scene.camera, [scene.objects[ball_id], scene.objects[block_id]], scene.lights)
    composite = mitsuba_image(mi, pane_alone, spp=256) + kt * mitsuba_image(mi, behind, spp=256)
    facing = raster.render(behind, hsr="zbuffer").normal @ -scene.lights[0].direction
    over_ball = inner & has[..., ball_id] & has[..., pane_id] & (facing >= 0.1)
    assert over_ball.sum() > 20
    rel_comp = (np.abs(img.rgb - composite).max(axis=2) / lum)[over_ball]
    noise = (np.abs(ref - composite).max(axis=2) / lum)[over_ball]
    print(f"\nTransparency vs Mitsuba mask: flat surfaces ({flat.sum()} px) relative error max {rel[flat].max():.2e}; "
          f"pane over the ball ({over_ball.sum()} px) vs the composite max {rel_comp.max():.2e}, "
          f"median {np.median(rel_comp):.2e}; the mask render's own deviation there max {noise.max():.2e}, "
          f"median {np.median(noise):.2e}")
    assert np.median(rel_comp) <= 1e-3 and rel_comp.max() <= 2e-3


# ----------------------------------------------------------------------------- growth and bound


def test_deep_overlap_reports_fragments_per_pixel_and_resolves_every_layer():
    """25 layers (24 panes of k_t = 0.8 and the wall) composited front to back. Flat
    shading, so each pane's radiance is one value (the model at its centre with its
    normal) and the composite is a closed form wherever a pixel lies wholly inside or
    outside every pane's image (axis-aligned rectangles: the panes face the camera)."""
    scene = raster.load_scene(SCENE_DIR / "deep_overlap.toml").with_size((96, 72))
    img = raster.render(scene, hsr="abuffer", shading="flat")
    stats = img.stats
    w, h = scene.camera.size
    ys, xs = np.mgrid[0:h, 0:w]
    inside, outside = [], []
    for o in scene.objects:
        box = project(o.mesh.vertices, scene)
        (x0, y0), (x1, y1) = box.min(axis=0), box.max(axis=0)
        inside.append((xs >= x0) & (xs + 1 <= x1) & (ys >= y0) & (ys + 1 <= y1))
        outside.append((xs + 1 <= x0) | (xs >= x1) | (ys + 1 <= y0) | (ys >= y1))
    inside, outside = np.array(inside), np.array(outside)
    depth_complexity = inside.sum(axis=0)
    assert depth_complexity.max() == len(scene.objects) == 25
    assert stats["fragments_per_pixel_max"] >= 25
    assert stats["fragments_per_pixel_mean"] == pytest.approx(stats["fragments"] / (w * h))
    print(f"\ndeep_overlap at {w}x{h}: {stats['fragments']} fragments, per pixel mean "
          f"{stats['fragments_per_pixel_mean']:.2f}, max {stats['fragments_per_pixel_max']}; "
          f"{stats['list_pixels']} list pixels, {stats['single_pixels']} single-surface pixels")

    # I = (1 - k_t) I_refl + k_t I_trans from the wall (the farthest) to the nearest pane.
    materials = material_table(scene)
    expected = np.broadcast_to(scene.background, img.rgb.shape).copy()
    for oid in np.argsort([o.mesh.vertices[0, 2] for o in scene.objects]):
        o = scene.objects[oid]
        centre = o.mesh.vertices.mean(axis=0)[None]
        to_eye = (scene.camera.eye - centre) / np.linalg.norm(scene.camera.eye - centre)
        refl = illuminate(centre, np.array([[0.0, 0.0, 1.0]]), to_eye, np.array([oid]), materials, scene.lights,
                          scene.ambient).radiance[0]
        kt = o.material.kt
        expected = np.where(inside[oid][..., None], (1 - kt) * refl + kt * expected, expected)
    clean = np.all(inside | outside, axis=0)
    assert (clean & (depth_complexity == 25)).any() and (clean & (depth_complexity == 13)).any()
    assert np.allclose(img.rgb[clean], expected[clean], rtol=1e-6, atol=1e-9)


def test_fragment_bound_refuses_with_a_clear_error(monkeypatch):
    scene = raster.load_scene(SCENE_DIR / "deep_overlap.toml").with_size((64, 48))
    geometry = prepare(scene)
    frags, _ = abuffer.fragment_table(scene, geometry)
    total = frags.stats["fragments"]
    with pytest.raises(raster.SceneError) as info:
        abuffer.visible(scene, geometry, max_fragments=total - 1)
    message = str(info.value)
    assert f"{total} fragments" in message and f"max_fragments={total - 1}" in message
    assert "'wall'" in message and "64x48" in message and "\n" not in message
    abuffer.visible(scene, geometry, max_fragments=total)          # at the bound: fine
    monkeypatch.setattr(abuffer, "MAX_FRAGMENTS", 1000)
    with pytest.raises(raster.SceneError, match="exceed the bound max_fragments=1000"):
        raster.render(scene, hsr="abuffer")
    for bad in (0, -5, 2.5, True, "many"):
        with pytest.raises(raster.SceneError, match="max_fragments"):
            abuffer.fragment_table(scene, geometry, max_fragments=bad)


# ----------------------------------------------------------------------------- the opaque methods


@pytest.mark.parametrize("hsr", ["zbuffer", "scanline", "warnock"])
def test_opaque_methods_warn_on_transparent_scenes(hsr):
    scene = raster.load_scene(SCENE_DIR / "transparent.toml").with_size((32, 24))
    with pytest.warns(TransparencyWarning, match=r"rendered opaque; use hsr=\"abuffer\"") as record:
        img = raster.render(scene, hsr=hsr)
    assert "'pane'" in str(record[0].message)
    # opaque: the pane's own colour where it is in front, nothing of what lies behind
    pane = img.object_id == [o.name for o in scene.objects].index("pane")
    assert pane.any() and np.isfinite(img.rgb).all()


def test_no_warning_for_the_abuffer_or_opaque_scenes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        raster.render(raster.load_scene(SCENE_DIR / "transparent.toml").with_size((32, 24)), hsr="abuffer")
        raster.render(raster.load_scene(SCENE_DIR / "spheres.toml").with_size((32, 24)), hsr="zbuffer")
