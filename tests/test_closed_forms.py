"""Closed forms, written in the tests, for what the mutation check (tests/mutants/run.py)
breaks on purpose: the attenuation clamp where it binds, flat, Gouraud and Phong shading
of a two-sided polygon seen from behind, and the fill rule of every hidden-surface method
against an independent point-in-triangle test on pixel centres on and near edges."""

import numpy as np
import pytest

import raster
from raster.hsr import scanline, warnock, zbuffer

from conftest import plane_points, plane_scene

KD = np.array([0.6, 0.4, 0.2])


def relative(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-12)


def test_the_quadratic_attenuation_is_clamped_to_one_near_the_light():
    a0, a1, a2 = 0.05, 0.0, 1.0
    light = raster.PointLight((0.1, -0.2, 0.3), (2.0, 2.0, 2.0), attenuation=[a0, a1, a2])
    scene = plane_scene(light)
    img = raster.render(scene)
    to_light = light.position - plane_points(scene)
    d = np.linalg.norm(to_light, axis=-1)
    q = a0 + a1 * d + a2 * d * d
    expected = KD * 2.0 * (np.minimum(1.0, 1.0 / q) * to_light[..., 2] / d)[..., None]
    error = relative(img.rgb, expected).max()
    print(f"clamp binds on {np.mean(q < 1):.0%} of the pixels; max relative error {error:.2g}")
    assert np.mean(q < 1) > 0.2 and (1 / q).max() > 5                     # the clamp matters here
    assert error <= 5e-6


def back_scene(light, polygon):
    """``polygon`` (in the plane z = 0, counter-clockwise seen from +z) seen from behind, from z = -3."""
    quad = raster.mesh.polygon(polygon)
    camera = raster.Camera(eye=(0.0, 0.0, -3.0), target=(0, 0, 0), up=(0, 1, 0), fov=50, size=(40, 30))
    return raster.Scene(camera, [raster.Object("pane", quad, raster.Material("m", kd=KD))], [light])


LIGHT = raster.PointLight((0.4, 0.3, -1.2), (3.0, 2.0, 1.0))
BACK_NORMAL = np.array([0.0, 0.0, -1.0])                               # turned towards the eye at z = -3


def lit(points):
    """The textbook diffuse term k_d I_l (N.L) / d^2 with the flipped normal, at points (..., 3)."""
    to_light = LIGHT.position - points
    d = np.linalg.norm(to_light, axis=-1)
    cos = np.maximum(to_light @ BACK_NORMAL / d, 0)
    return KD * LIGHT.intensity * (cos / d**2)[..., None]


def test_flat_shading_of_a_polygon_seen_from_behind_is_its_centroid_lit_with_the_flipped_normal():
    square = [[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]]
    img = raster.render(back_scene(LIGHT, square), shading="flat")
    expected = lit(np.zeros(3))                                        # the centroid of the square
    seen = img.object_id == 0
    assert seen.all() and expected.min() > 0
    print(f"flat from behind: max relative error {relative(img.rgb[seen], expected).max():.2g}")
    assert relative(img.rgb[seen], expected).max() <= 3e-7


TRIANGLE = np.array([[-1.5, -1.0, 0.0], [1.2, -1.3, 0.0], [0.2, 1.4, 0.0]])


def _triangle_pixels(scene):
    """Pixel centres' points on the plane z = 0 and their barycentrics in TRIANGLE (closed form)."""
    p = plane_points(scene)
    a, b, c = TRIANGLE[:, :2]
    m = np.array([b - a, c - a]).T
    uv = np.linalg.solve(m, (p[..., :2] - a)[..., None])[..., 0]
    bary = np.stack([1 - uv[..., 0] - uv[..., 1], uv[..., 0], uv[..., 1]], axis=-1)
    return p, bary


@pytest.mark.parametrize("shading", ["gouraud", "phong"])
def test_gouraud_and_phong_of_a_triangle_seen_from_behind_use_the_flipped_normal(shading):
    scene = back_scene(LIGHT, TRIANGLE)
    img = raster.render(scene, shading=shading)
    points, bary = _triangle_pixels(scene)
    inside = (bary > 1e-6).all(axis=-1)
    if shading == "gouraud":
        expected = bary @ lit(TRIANGLE)                                # vertex intensities, interpolated
    else:
        expected = lit(points)
    assert inside.sum() > 100 and (img.object_id[inside] == 0).all()
    error = relative(img.rgb[inside], expected[inside]).max()
    print(f"{shading} from behind: max relative error {error:.2g}")
    assert error <= 3e-6
    assert np.allclose(img.normal[inside], BACK_NORMAL, atol=1e-6)


# ------------------------------------------------------------------ the fill rule

def covered(xy, width, height):
    """(H, W) coverage of one image-space triangle (3, 2) by the documented rule, decided
    without the renderer's arithmetic: strictly inside, or on an edge line and entered by
    stepping from the centre in the direction (1, epsilon), epsilon -> 0+ (right, then down):
    left and top edges are in, right and bottom edges out."""
    xy = np.asarray(xy, dtype=float)
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    area = (xy[1, 0] - xy[0, 0]) * (xy[2, 1] - xy[0, 1]) - (xy[2, 0] - xy[0, 0]) * (xy[1, 1] - xy[0, 1])
    if area == 0:
        return np.zeros((height, width), dtype=bool)
    sign = np.sign(area)
    inside = np.ones(xs.shape, dtype=bool)
    for k in range(3):
        (ax, ay), (bx, by) = xy[k], xy[(k + 1) % 3]
        edge = sign * ((bx - ax) * (ys - ay) - (by - ay) * (xs - ax))  # > 0 inside
        step = sign * -(by - ay) if by != ay else sign * (bx - ax)      # d edge / dt along (1, 0+)
        inside &= (edge > 0) | ((edge == 0) & (step > 0))
    return inside


def dyadic_triangles(rng, count, width, height):
    """Triangles whose vertices sit on half-pixel grids with rows powers of two apart, so that
    edges pass exactly through pixel centres and every edge crossing is exact in float64."""
    out = []
    for _ in range(count):
        top = rng.integers(0, height // 2) + 0.5 * rng.integers(0, 2)
        step = 2.0 ** rng.integers(0, 4)
        kind = rng.integers(0, 3)                                       # general, flat top, flat bottom
        ys = {0: [top, top + step, top + 2 * step], 1: [top, top, top + step], 2: [top, top + step, top + step]}[kind]
        xs = rng.integers(-4, 2 * width + 4, 3) * 0.5
        tri = np.stack([xs, ys], axis=1)
        out.append(tri[rng.permutation(3)])
    return out


METHODS = {
    "zbuffer": lambda xy, w, h: zbuffer.resolve(xy, np.ones(xy.shape[:2]), w, h),
    "scanline": lambda xy, w, h: scanline.resolve(xy, np.ones(xy.shape[:2]), w, h)[0],
    "warnock": lambda xy, w, h: warnock.resolve(xy, np.ones(xy.shape[:2]), w, h)[0],
}


@pytest.mark.parametrize("method", METHODS)
def test_the_fill_rule_on_pixel_centres_exactly_on_edges_matches_a_point_in_triangle_test(method):
    rng = np.random.default_rng(11)
    width, height = 24, 20
    edges = 0
    for tri in dyadic_triangles(rng, 120, width, height):
        got = METHODS[method](tri[None], width, height) >= 0
        expected = covered(tri, width, height)
        ys, xs = np.mgrid[0:height, 0:width] + 0.5
        edges += sum(np.count_nonzero(((b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0])) == 0)
                     for a, b in zip(tri, np.roll(tri, -1, axis=0)))
        assert np.array_equal(got, expected), f"{tri.tolist()}: {np.argwhere(got != expected)[:4].tolist()}"
    assert edges > 500                                                  # the test is about edges
    print(f"{method}: {edges} pixel centres exactly on edge lines")


@pytest.mark.parametrize("method", METHODS)
def test_the_fill_rule_on_pixel_centres_near_edges_matches_a_point_in_triangle_test(method):
    rng = np.random.default_rng(12)
    width, height = 24, 20
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    near = 0
    for _ in range(200):
        # an edge passing 1e-8 .. 1e-6 px to one side or the other of a pixel centre, at any angle
        centre = rng.integers([0, 0], [width, height]) + 0.5
        angle = rng.uniform(0, 2 * np.pi)
        along, across = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
        offset = rng.choice([-1, 1]) * 10 ** rng.uniform(-8, -6) * across
        tri = np.array([centre + offset - rng.uniform(2, 10) * along, centre + offset + rng.uniform(2, 10) * along,
                        centre + rng.choice([-1, 1]) * rng.uniform(2, 10) * across + rng.uniform(-5, 5) * along])
        got = METHODS[method](tri[None], width, height) >= 0
        expected = covered(tri, width, height)
        distance = np.full(xs.shape, np.inf)
        for a, b in zip(tri, np.roll(tri, -1, axis=0)):
            line = np.abs((b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0])) / np.linalg.norm(b - a)
            distance = np.minimum(distance, line)
        tie = distance <= 1e-9 * max(1.0, np.abs(tri).max())
        near += np.count_nonzero((distance < 1e-6) & ~tie)
        assert np.array_equal(got[~tie], expected[~tie]), f"{tri.tolist()}"
    print(f"{method}: {near} pixel centres within 1e-6 px of an edge (not ties)")
    assert near > 20


@pytest.mark.parametrize("near", [1e-2, 1e-6, 1e-12, 1e-300])
@pytest.mark.parametrize("extent", [10.0, 1e6])
def test_depth_on_a_floor_crossing_the_near_plane_matches_the_ray_plane_intersection(near, extent):
    from conftest import pixel_rays

    floor = raster.mesh.polygon([[-extent, 0, extent], [extent, 0, extent], [extent, 0, -extent],
                                 [-extent, 0, -extent]])
    camera = raster.Camera((0, 1, 0), (0, 0, -3), (0, 1, 0), 60, (32, 24), near=near)
    img = raster.render(raster.Scene(camera, [raster.Object("floor", floor)], [raster.DirectionalLight((0, -1, 0))]))
    rays = pixel_rays(camera.eye, camera.target, camera.up, camera.fov, camera.size)
    t = -1.0 / rays[..., 1]                                            # the eye is 1 above the floor
    hit = camera.eye + t[..., None] * rays
    seen = img.object_id == 0
    on_floor = (t > 0) & (np.abs(hit[..., 0]) < extent) & (np.abs(hit[..., 2]) < extent)
    assert np.array_equal(seen, on_floor) and img.geometry.clipped > 0
    error = relative(img.depth[seen], t[seen]).max()
    print(f"near {near:g}, floor {extent:g}: depth max relative error {error:.2g}")
    assert error <= 2e-6


@pytest.mark.parametrize("scale", [1e-30, 1e-12, 1.0, 1e12, 1e30])
@pytest.mark.parametrize("shading", ["phong", "flat"])
def test_a_point_lit_plane_at_any_scale_matches_the_closed_form(scale, shading):
    light = raster.PointLight((0.3 * scale, 0.2 * scale, 1.0 * scale), (5.0, 4.0, 3.0), attenuation="none")
    quad = raster.mesh.polygon(np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]]) * scale)
    camera = raster.Camera((0, 0, 3 * scale), (0, 0, 0), (0, 1, 0), 50, (48, 36), near=0.01 * scale)
    scene = raster.Scene(camera, [raster.Object("plane", quad, raster.Material("m", kd=KD))], [light])
    img = raster.render(scene, shading=shading)
    points = plane_points(scene) if shading == "phong" else np.zeros(3)   # flat: the polygon's centroid
    to_light = light.position - points
    expected = KD * light.intensity * (to_light[..., 2] / np.linalg.norm(to_light, axis=-1))[..., None]
    error = relative(img.rgb, np.broadcast_to(expected, img.rgb.shape)).max()
    print(f"{shading} at scale {scale:g}: max relative error {error:.2g}")
    assert error <= 3e-6
    assert relative(img.depth / scale, np.linalg.norm(plane_points(scene) - camera.eye, axis=-1) / scale).max() <= 1e-6
