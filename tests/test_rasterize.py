"""The fill rule of raster.rasterize: every pixel centre of a mesh covered exactly once.

Coordinates are multiples of 1/4 pixel (or 1/8), so edges pass exactly through pixel
centres and the cross products of the exact inside tests below are exact in float64.
The expected coverage comes from those exact geometric tests and from a per-pixel
evaluation of the rule as written in the module docstring, not from the code under test.
"""

import numpy as np
import pytest

from raster.hsr.rasterize import (edge_x, fragments, row_groups, row_range, row_spans, sort_by_y, spans,
                                  triangle_rows)

W, H = 48, 40


def coverage(xy, width=W, height=H):
    """(H, W) count of triangles covering each pixel centre, from spans."""
    tri, pixel, _ = fragments(*spans(np.asarray(xy, dtype=float), width, height), width)
    return np.bincount(pixel, minlength=width * height).reshape(height, width)


def centres(width=W, height=H):
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    return xs, ys


def strictly_inside(polygon, width=W, height=H):
    """(H, W) pixel centres strictly inside a convex polygon (counter-clockwise, y down)."""
    xs, ys = centres(width, height)
    inside = np.ones(xs.shape, dtype=bool)
    p = np.asarray(polygon, dtype=float)
    for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0)):
        cross = (x1 - x0) * (ys - y0) - (y1 - y0) * (xs - x0)
        inside &= cross > 0 if _orientation(p) > 0 else cross < 0
    return inside


def on_boundary(polygon, width=W, height=H):
    """(H, W) pixel centres exactly on an edge of the polygon (segment, endpoints included)."""
    xs, ys = centres(width, height)
    result = np.zeros(xs.shape, dtype=bool)
    p = np.asarray(polygon, dtype=float)
    for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0)):
        cross = (x1 - x0) * (ys - y0) - (y1 - y0) * (xs - x0)
        within = ((xs - x0) * (xs - x1) <= 0) & ((ys - y0) * (ys - y1) <= 0)
        result |= (cross == 0) & within
    return result


def _orientation(p):
    x, y = p[:, 0], p[:, 1]
    return np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def rule_reference(triangle, width=W, height=H):
    """(H, W) bool coverage of one triangle by the rule as documented, pixel by pixel.

    A centre (xc, yc) is covered when y_top <= yc < y_bottom and x_left <= xc < x_right,
    x_left and x_right the crossings of the long edge (top to bottom vertex) and of the
    short edge above (yc < y_middle) or below the middle vertex, each taken from its
    upper end point by edge_x. Vertices are ordered by y, then x.
    """
    (xa, ya), (xm, ym), (xb, yb) = sorted(map(tuple, np.asarray(triangle, dtype=float)), key=lambda v: (v[1], v[0]))
    out = np.zeros((height, width), dtype=bool)
    for j in range(height):
        yc = j + 0.5
        if not ya <= yc < yb:
            continue
        long = edge_x(xa, ya, xb, yb, yc)
        short = edge_x(xa, ya, xm, ym, yc) if yc < ym else edge_x(xm, ym, xb, yb, yc)
        left, right = min(long, short), max(long, short)
        for i in range(width):
            out[j, i] = left <= i + 0.5 < right
    return out


def quarter(rng, shape, low, high):
    return np.round(rng.uniform(low, high, shape) * 4) / 4


# -- two triangles sharing an edge ------------------------------------------------------------


@pytest.mark.parametrize("quad", [
    [(4.5, 3.5), (30.5, 3.5), (30.5, 30.5), (4.5, 30.5)],     # the diagonal passes through centres
    [(2.0, 5.25), (40.75, 2.5), (44.5, 33.5), (6.25, 36.0)],
    [(10.5, 0.5), (40.5, 20.5), (10.5, 38.5), (0.5, 20.5)],    # every edge through centres
    [(24.0, 1.5), (46.5, 20.5), (24.0, 38.5), (1.5, 20.5)],    # vertical diagonal on a column of centres
])
def test_two_triangles_sharing_an_edge_cover_each_centre_once(quad):
    quad = np.asarray(quad)
    for a, b, c, d in (quad, np.roll(quad, 1, axis=0)):        # both diagonals
        count = coverage([[a, b, c], [a, c, d]])
        assert count.max() <= 1
        assert np.all(count[strictly_inside(quad)] == 1)
        # The shared diagonal's centres (inside the quad) are covered exactly once.
        diagonal = on_boundary([a, c]) & strictly_inside(quad)
        assert np.all(count[diagonal] == 1)
        assert np.all(count[~strictly_inside(quad) & ~on_boundary(quad)] == 0)


def test_a_shared_edge_through_centres_is_owned_by_exactly_one_side():
    # Vertical shared edge x = 20.5 runs through a column of centres; horizontal y = 10.5 too.
    left = [(8.5, 4.5), (20.5, 4.5), (20.5, 30.5)]
    right = [(20.5, 4.5), (32.5, 30.5), (20.5, 30.5)]
    count = coverage([left, right])
    column = count[5:30, 20]
    assert np.all(column == 1)
    # Left-closed, right-open: the column x = 20.5 belongs to the right triangle.
    assert coverage([right])[5:30, 20].all() and not coverage([left])[5:30, 20].any()
    # Top-closed, bottom-open: the row y = 4.5 is drawn, the row y = 30.5 is not.
    square = [(8.5, 4.5), (32.5, 4.5), (32.5, 30.5), (8.5, 30.5)]
    count = coverage([square[:3], [square[0], square[2], square[3]]])
    assert count[4, 8:32].all() and not count[30].any() and not count[:, 32].any()


# -- a fan around a vertex, a grid, random meshes ---------------------------------------------


@pytest.mark.parametrize("centre", [(24.5, 20.5), (24.0, 20.0), (23.25, 19.75)])
def test_a_fan_of_triangles_around_a_vertex_covers_each_centre_once(centre):
    k = 12
    angle = 2 * np.pi * np.arange(k) / k
    ring = np.round(np.stack([centre[0] + 15 * np.cos(angle), centre[1] + 15 * np.sin(angle)], axis=1) * 4) / 4
    fan = [[centre, ring[i], ring[(i + 1) % k]] for i in range(k)]
    count = coverage(fan)
    inside = strictly_inside(ring)
    assert count.max() <= 1
    assert np.all(count[inside] == 1)                       # including the shared vertex itself
    assert np.all(count[~inside & ~on_boundary(ring)] == 0)


def grid_mesh(rng, nx, ny, width, height, jitter):
    """Triangles of a jittered grid of vertices covering [-3, width + 3] x [-3, height + 3]."""
    gx = np.linspace(-3, width + 3, nx + 1)
    gy = np.linspace(-3, height + 3, ny + 1)
    vx, vy = np.meshgrid(gx, gy)
    vx[1:-1, 1:-1] += quarter(rng, (ny - 1, nx - 1), -jitter, jitter)
    vy[1:-1, 1:-1] += quarter(rng, (ny - 1, nx - 1), -jitter, jitter)
    v = np.stack([np.round(vx * 4) / 4, np.round(vy * 4) / 4], axis=-1)
    tris = []
    for j in range(ny):
        for i in range(nx):
            a, b, c, d = v[j, i], v[j, i + 1], v[j + 1, i + 1], v[j + 1, i]
            tris += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    tris = np.array(tris)
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)        # no folded (overlapping) cell
    return tris


@pytest.mark.parametrize("jitter", [0.0, 1.5])
def test_a_grid_of_triangles_covers_the_image_with_no_gap_and_no_overlap(jitter):
    mesh = grid_mesh(np.random.default_rng(3), 9, 7, W, H, jitter)
    assert np.all(coverage(mesh) == 1)


@pytest.mark.parametrize("seed", range(4))
def test_random_meshes_cover_every_centre_once(seed):
    rng = np.random.default_rng(seed)
    nx, ny = (int(v) for v in rng.integers(3, 20, 2))
    spacing = min((W + 6) / nx, (H + 6) / ny)
    mesh = grid_mesh(rng, nx, ny, W, H, jitter=0.3 * spacing)          # jittered, never folded
    mesh = mesh[rng.permutation(len(mesh))]
    assert np.all(coverage(mesh) == 1)


# -- degenerate and off-screen triangles ------------------------------------------------------


@pytest.mark.parametrize("triangle", [
    [(5.5, 5.5), (20.5, 20.5), (35.5, 35.5)],          # collinear, through centres
    [(3.0, 7.5), (30.0, 7.5), (12.0, 7.5)],            # horizontal, on a row of centres
    [(9.5, 2.0), (9.5, 30.0), (9.5, 12.0)],            # vertical, on a column of centres
    [(10.5, 10.5), (10.5, 10.5), (10.5, 10.5)],        # a point on a centre
    [(4.0, 4.0), (20.0, 9.0), (4.0, 4.0)],             # a repeated vertex
])
def test_zero_area_triangles_cover_nothing(triangle):
    assert len(spans(np.array([triangle], dtype=float), W, H)[0]) == 0


def test_off_screen_parts_are_clipped_like_a_crop_of_a_larger_image():
    rng = np.random.default_rng(11)
    xy = quarter(rng, (60, 3, 2), -30, 80)
    big = coverage(xy + [W, H], 3 * W, 3 * H)
    assert np.array_equal(coverage(xy), big[H:2 * H, W:2 * W])
    tri, row, x0, x1 = spans(xy, W, H)
    assert np.all((row >= 0) & (row < H) & (x0 >= 0) & (x1 <= W) & (x0 < x1))


def test_triangles_wholly_off_screen_cover_nothing():
    xy = np.array([[(-20, 5), (-5, 5), (-10, 30)], [(5, -30), (30, -2), (20, -1)],
                   [(60, 5), (90, 9), (70, 30)], [(5, 41), (30, 60), (10, 50)]], dtype=float)
    assert len(spans(xy, W, H)[0]) == 0


# -- the vectorised rule against the rule written out -----------------------------------------


@pytest.mark.parametrize("kind", ["quarter", "free", "thin"])
def test_spans_follow_the_written_rule_on_random_triangles(kind):
    rng = np.random.default_rng({"quarter": 1, "free": 2, "thin": 3}[kind])
    n = 40
    if kind == "quarter":
        xy = quarter(rng, (n, 3, 2), -8, 56)
    elif kind == "free":
        xy = rng.uniform(-8, 56, (n, 3, 2))
    else:                                              # slivers: nearly collinear
        base = rng.uniform(0, 48, (n, 1, 2))
        xy = base + rng.uniform(-20, 20, (n, 1, 2)) * np.array([0, 0.5, 1.0])[None, :, None]
        xy[:, 1] += rng.uniform(-0.3, 0.3, (n, 2))
    tri, pixel, _ = fragments(*spans(xy, W, H), W)
    for t in range(n):
        expected = rule_reference(xy[t])
        got = np.zeros(W * H, dtype=bool)
        got[pixel[tri == t]] = True
        assert np.array_equal(got.reshape(H, W), expected), t


def test_spans_are_ordered_by_triangle_then_row():
    rng = np.random.default_rng(5)
    xy = np.concatenate([quarter(rng, (30, 3, 2), 0, 48), quarter(rng, (5, 3, 2), 0, 12)])   # mixed sizes
    tri, row, _, _ = spans(xy, W, H)
    assert np.all(np.diff(tri) >= 0)
    assert np.all(np.diff(row)[np.diff(tri) == 0] > 0)


def test_row_spans_on_a_grid_agree_with_spans_for_any_number_of_rows():
    rng = np.random.default_rng(6)
    xy = quarter(rng, (25, 3, 2), -5, 45)
    first, last = row_range(xy, H)
    tri, row, x0, x1 = spans(xy, W, H)
    start, gx0, gx1 = row_spans(xy, int((last - first).max()) + 3, W, H)
    k, t = np.nonzero(gx1 > gx0)
    order = np.lexsort((k, t))
    assert np.array_equal(t[order], tri) and np.array_equal(start[t[order]] + k[order], row)
    assert np.array_equal(gx0[k, t][order], x0) and np.array_equal(gx1[k, t][order], x1)


@pytest.mark.parametrize("kind", ["quarter", "thin"])
def test_triangle_rows_are_the_grids_spans_bit_for_bit_without_its_padding(kind):
    rng = np.random.default_rng(8)
    if kind == "quarter":                              # crossings on pixel centres, flat tops and bottoms
        xy = quarter(rng, (60, 3, 2), -6, 54)
    else:                                              # slivers: nearly collinear
        base = rng.uniform(0, 48, (60, 1, 2))
        xy = base + rng.uniform(-20, 20, (60, 1, 2)) * np.array([0, 0.5, 1.0])[None, :, None]
        xy[:, 1] += rng.uniform(-0.3, 0.3, (60, 2))
    first, last = row_range(xy, H)
    some = np.flatnonzero(last > first)
    xy, first, rows = xy[some], first[some], (last - first)[some]
    triangle, row, x0, x1 = triangle_rows(xy, first, rows, W)
    assert np.array_equal(triangle, np.repeat(np.arange(len(xy)), rows))
    k = row - first[triangle]
    assert np.all((k >= 0) & (k < rows[triangle]))
    _, gx0, gx1 = row_spans(xy, int(rows.max()), W, H)
    assert np.array_equal(x0, gx0[k, triangle]) and np.array_equal(x1, gx1[k, triangle])


def test_row_groups_hold_every_triangle_with_rows_once_and_as_many_rows_as_its_largest():
    rng = np.random.default_rng(7)
    count = rng.integers(0, 70, 500)
    for merge in (0, 300, 10 ** 6):
        groups = row_groups(count, merge=merge)
        members = np.concatenate([g for g, _ in groups])
        assert np.array_equal(np.sort(members), np.flatnonzero(count > 0))
        assert all(rows == count[g].max() for g, rows in groups)
        extra = sum(len(g) * rows - count[g].sum() for g, rows in groups)      # empty rows drawn
        print(f"merge {merge}: {len(groups)} groups, {extra} empty rows")
    assert len(row_groups(count, merge=10 ** 6)) == 1
    # a size joins the next while that costs at most ``merge`` empty rows (here 1000 x 3)
    assert [rows for _, rows in row_groups(np.array([6] * 1000 + [9] * 2), merge=3000)] == [9]
    assert [rows for _, rows in row_groups(np.array([6] * 1000 + [9] * 2), merge=2999)] == [6, 9]


def test_sort_by_y_orders_vertices_by_y_then_x():
    rng = np.random.default_rng(8)
    xy = np.round(rng.uniform(0, 4, (200, 3, 2)))                   # many ties
    expected = np.array([sorted(map(tuple, t), key=lambda v: (v[1], v[0])) for t in xy])
    assert np.array_equal(sort_by_y(xy), expected)
