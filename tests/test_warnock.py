"""Warnock's area subdivision: classification, stopping rules, and exactness against the Z-buffer."""

from pathlib import Path

import numpy as np
import pytest

import raster
from raster.hsr import warnock, zbuffer
from raster.geometry import prepare
from raster.hsr.rasterize import fragments, spans
from raster.hsr.warnock import INSIDE, OUTSIDE, OVERLAPPING, SURROUNDING

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def both(scene):
    """(Warnock's triangle ids, its stats, the Z-buffer's triangle ids) for a scene."""
    geometry = prepare(scene)
    ids, stats = warnock.visible_triangles(scene, geometry)
    return ids, stats, zbuffer.visible_triangles(scene, geometry)[0]


def covered_pixels(xy, width, height):
    """Per triangle, the set of pixel indices the fill rule covers (from rasterize.spans)."""
    tri, pixel, _ = fragments(*spans(xy, width, height), width)
    return [set(pixel[tri == t].tolist()) for t in range(len(xy))]


# -- classification ---------------------------------------------------------------------

AREA = (4, 4, 8, 8)        # pixels 4..7 in x and y: centres 4.5 .. 7.5


@pytest.mark.parametrize("triangle, expected", [
    ([(-10, -10), (30, -10), (-10, 30)], SURROUNDING),
    ([(5, 5), (7, 5), (5, 7)], INSIDE),
    ([(6, 6), (12, 6), (6, 12)], OVERLAPPING),
    ([(20, 20), (25, 20), (20, 25)], OUTSIDE),
    # Bounding box overlaps the area, the triangle misses every centre (x + y <= 8.5 < 9):
    # a bounding-box test alone would call it overlapping.
    ([(0, 0), (8.5, 0), (0, 8.5)], OUTSIDE),
    ([(8.5, 0), (0, 8.5), (0, 0)], OUTSIDE),          # same, other winding
    # The same hypotenuse pushed past the first centre (4.5, 4.5): overlapping.
    ([(0, 0), (9.5, 0), (0, 9.5)], OVERLAPPING),
    # Fill rule rows are half-open: a bottom vertex exactly on the first centre row covers no
    # centre of it, a flat top edge exactly on the last centre row covers that row.
    ([(0, 0), (20, 0), (10, 4.5)], OUTSIDE),
    ([(0, 7.5), (20, 7.5), (10, 20)], OVERLAPPING),
    # A surrounding triangle whose edge runs exactly through the last centre column does not
    # surround under the half-open rule (x < x_right fails there).
    ([(7.5, -40), (7.5, 40), (-40, 0)], OVERLAPPING),
    # Degenerate (zero area) across the area: never surrounding, never outside by its edges.
    ([(0, 0), (12, 12), (6, 6)], OVERLAPPING),
])
def test_classify_hand_cases(triangle, expected):
    assert warnock.classify(np.array([triangle], dtype=float), AREA)[0] == expected


def test_classify_agrees_with_the_fill_rule():
    # Outside must cover no centre of the area, surrounding all, inside none outside it; the
    # coverage comes from rasterize.spans, not from the classifier.
    rng = np.random.default_rng(7)
    width = height = 24
    centre = rng.uniform(-4, 28, (400, 1, 2))
    xy = centre + rng.uniform(-1, 1, (400, 3, 2)) * rng.choice([1.0, 4.0, 30.0], (400, 1, 1))
    xy[::7] = np.round(xy[::7] * 2) / 2                 # vertices on pixel centres and corners
    cover = covered_pixels(xy, width, height)
    seen = set()
    for x0, y0, x1, y1 in [(0, 0, 24, 24), (3, 5, 11, 9), (8, 8, 12, 12), (10, 2, 11, 3), (5, 17, 7, 23)]:
        area = {y * width + x for y in range(y0, y1) for x in range(x0, x1)}
        relation = warnock.classify(xy, (x0, y0, x1, y1))
        for t in range(len(xy)):
            inside_area = cover[t] & area
            if relation[t] == OUTSIDE:
                assert not inside_area, t
            elif relation[t] == SURROUNDING:
                assert inside_area == area, t
            elif relation[t] == INSIDE:
                assert cover[t] <= area, t
        seen |= set(relation.tolist())
    assert seen == {OUTSIDE, OVERLAPPING, INSIDE, SURROUNDING}


def test_classify_rejects_bad_input():
    with pytest.raises(raster.SceneError, match="area"):
        warnock.classify(np.zeros((1, 3, 2)), (4, 4, 4, 8))
    with pytest.raises(raster.SceneError, match="xy"):
        warnock.classify(np.zeros((1, 2, 2)), AREA)


# -- the stopping rules -----------------------------------------------------------------

def flat(triangles, depths, width=16, height=16):
    """Warnock on image-space triangles (pixels) at constant camera depths, and the Z-buffer."""
    xy = np.array(triangles, dtype=float)
    depth = np.repeat(np.array(depths, dtype=float)[:, None], 3, axis=1)
    ids, stats = warnock.resolve(xy, depth, width, height)
    assert np.array_equal(ids, zbuffer.resolve(xy, depth, width, height))
    return ids, stats


BIG = [(-40, -40), (80, -40), (-40, 80)]      # covers the whole 16 x 16 image


def test_no_polygon_is_one_empty_area():
    ids, stats = flat([[(30, 30), (40, 30), (30, 40)]], [1])
    assert (ids == -1).all()
    assert stats["areas_visited"] == 1 and stats["endings"]["empty"] == 1 and stats["max_depth"] == 0


def test_numpy_integer_image_size():
    xy, depth = np.array([BIG, BIG[::-1]], dtype=float), np.array([[2.0] * 3, [1.0, 3.0, 3.0]])
    ids, stats = warnock.resolve(xy, depth, np.int64(16), np.int32(12))
    assert np.array_equal(ids, zbuffer.resolve(xy, depth, 16, 12))
    assert stats == warnock.resolve(xy, depth, 16, 12)[1]


def test_no_triangles_at_all():
    ids, stats = warnock.resolve(np.zeros((0, 3, 2)), np.zeros((0, 3)), 5, 3)
    assert ids.shape == (3, 5) and (ids == -1).all() and stats["endings"]["empty"] == 1
    with pytest.raises(raster.SceneError, match="depth"):
        warnock.resolve(np.zeros((2, 3, 2)), np.ones((1, 3)), 5, 3)


def test_one_surrounding_polygon_fills_the_image_at_once():
    ids, stats = flat([BIG], [1])
    assert (ids == 0).all()
    assert stats["areas_visited"] == 1 and stats["endings"]["surrounding"] == 1


def test_nearer_surrounding_polygon_ends_the_root():
    # The far polygon comes first, so the lowest-index tie rule would pick it: only the
    # front test can give the nearer one.
    ids, stats = flat([BIG, BIG], [3, 2])
    assert (ids == 1).all()
    assert stats["areas_visited"] == 1 and stats["endings"]["front"] == 1


def test_equal_depth_goes_to_pixels_and_lowest_index_wins():
    # Coplanar duplicates: no polygon is strictly in front, so every pixel is decided by
    # depth at its centre and the tie goes to the lower index, as in the Z-buffer.
    ids, stats = flat([BIG, BIG[::-1]], [2, 2], 8, 8)
    assert (ids == 0).all()
    assert stats["endings"]["pixel"] == 64 and stats["endings"]["front"] == 0
    assert stats["max_depth"] == 3


def test_lone_small_polygon_is_scan_converted_in_its_area():
    # Alone the polygon would end the root; with a second one in the opposite quadrant the root
    # splits and each of the two quadrants ends "single", its coverage the fill rule's.
    triangles = np.array([[(1.2, 1.7), (6.3, 2.1), (2.5, 6.8)], [(9.5, 9.5), (15.2, 11.1), (10.1, 14.9)]])
    ids, stats = flat(triangles[:1], [1])
    assert stats["areas_visited"] == 1 and stats["endings"]["single"] == 1
    ids, stats = flat(triangles, [1, 1])
    assert stats["endings"]["single"] == 2 and stats["endings"]["empty"] == 2
    assert stats["areas_per_level"] == [1, 4]
    expected = np.full(256, -1)
    for t, pixels in enumerate(covered_pixels(triangles, 16, 16)):
        expected[list(pixels)] = t
    assert np.array_equal(ids.ravel(), expected)


def test_interpenetrating_polygons_reach_single_pixels():
    # Two planes crossing along a slanted line: areas on the line never have a polygon in
    # front everywhere, so they recurse to single pixels.
    xy = np.array([BIG, BIG], dtype=float)
    depth = np.array([[2, 2, 2], [1, 3, 3]], dtype=float)
    ids, stats = warnock.resolve(xy, depth, 16, 16)
    assert np.array_equal(ids, zbuffer.resolve(xy, depth, 16, 16))
    assert set(np.unique(ids)) == {0, 1}
    assert stats["endings"]["front"] > 0 and stats["endings"]["pixel"] > 0
    assert stats["max_depth"] == 4


def test_spheres_scene_exercises_every_ending():
    ids, stats, reference = both(raster.load_scene(SCENES / "spheres.toml"))
    assert np.array_equal(ids, reference)
    assert all(stats["endings"][name] > 0 for name in warnock.ENDINGS), stats["endings"]
    # 320 x 240 halves down to single pixels in ceil(log2(320)) = 9 levels.
    assert stats["max_depth"] == 9
    assert stats["areas_per_level"][:2] == [1, 4]


# -- the machinery: level grids, painting, spans on demand, parts --------------------------

@pytest.mark.parametrize("size", [1, 2, 3, 7, 16, 37, 320])
def test_axis_levels_halve_every_interval(size):
    levels = warnock.axis_levels(size, max(1, (size - 1).bit_length()))
    assert (levels[0].start.tolist(), levels[0].stop.tolist()) == ([0], [size])
    for axis, below in zip(levels, levels[1:]):
        # Each interval is cut at its ceil-half; its halves are the next level's entries
        # ``first`` and (when not empty) ``first + 1``, in order, tiling the axis.
        for s, e, m, f, n in zip(axis.start, axis.stop, axis.mid, axis.first, axis.halves):
            assert m == s + -(-(e - s) // 2)
            assert below.start[f] == s and below.stop[f] == m
            assert n == (2 if m < e else 1)
            if n == 2:
                assert below.start[f + 1] == m and below.stop[f + 1] == e
        assert below.start[0] == 0 and below.stop[-1] == size and (below.stop[:-1] == below.start[1:]).all()
    assert (levels[-1].stop - levels[-1].start).max() <= 2


def test_paint_fills_the_cells_of_each_level():
    # Solid areas at levels 0..3 of a 13 x 7 image, disjoint as the subdivision makes them:
    # painted from the grids, the image must equal filling each area's rectangle directly.
    width, height = 13, 7
    axes = list(zip(warnock.axis_levels(width, 4), warnock.axis_levels(height, 4)))
    rng = np.random.default_rng(3)
    expected = np.full((height, width), -1)
    taken = np.zeros((height, width), dtype=bool)
    solid = [[] for _ in axes]
    for level, (x_axis, y_axis) in enumerate(axes[1:], start=1):
        for ix in range(len(x_axis.start)):
            for iy in range(len(y_axis.start)):
                rows = slice(y_axis.start[iy], y_axis.stop[iy])
                columns = slice(x_axis.start[ix], x_axis.stop[ix])
                if taken[rows, columns].any() or rng.random() > 0.3:
                    continue
                taken[rows, columns] = True
                expected[rows, columns] = tri = int(rng.integers(0, 1000))
                solid[level].append((np.array([tri]), np.array([ix]), np.array([iy])))
    assert taken.any() and not taken.all()
    assert np.array_equal(warnock.paint(axes, solid).reshape(height, width), expected)


def test_row_spans_are_the_fill_rules_spans():
    # Spans on demand against raster.rasterize.spans, row by row, including rows outside the
    # triangles and the image, flat edges and vertices on pixel centres.
    rng = np.random.default_rng(11)
    width, height = 30, 20
    xy = rng.uniform(-6, 36, (300, 3, 2))
    xy[::5] = np.round(xy[::5] * 2) / 2
    xy[1::7, 1, 1] = xy[1::7, 0, 1]                     # a flat edge
    xy[2::11] = xy[2::11, :1]                           # a point
    expected = {}
    for t, r, x0, x1 in zip(*spans(xy, width, height)):
        expected[t, r] = (x0, x1)
    tri, row = (v.ravel() for v in np.meshgrid(np.arange(len(xy)), np.arange(-2, height + 2), indexing="ij"))
    [(x0, x1)] = warnock.RowSpans(xy, height)(tri, row)
    for t, r, start, stop in zip(tri, row, x0, x1):
        stop = min(stop, width)
        if not stop > start:                                # empty (NaN for a triangle without rows)
            assert (t, r) not in expected, (t, r)
        else:
            assert (start, stop) == expected[t, r], (t, r)  # the start exactly: the fragment depth uses it


def test_parts_split_between_areas():
    rng = np.random.default_rng(2)
    area = np.sort(rng.integers(0, 50, 400))
    area = area[(area < 10) | (area > 14)]              # areas without pairs
    parts = warnock.parts(area, 60, 64)
    assert parts[0][0] == 0 and parts[-1][1] == 60 and len(parts) > 2
    for (lo, hi, first, end), following in zip(parts, parts[1:] + [(60, 60, len(area), len(area))]):
        assert hi == following[0] and end == following[2]
        assert ((area[first:end] >= lo) & (area[first:end] < hi)).all()
    assert warnock.parts(area, 60, 10_000) == [(0, 60, 0, len(area))]


def test_small_parts_give_the_same_result(monkeypatch):
    # The scenes are too small for a level to be settled in several parts, or for the single
    # pixels to take several passes: force both, and nothing may change.
    scene = raster.load_scene(SCENES / "spheres.toml")
    geometry = prepare(scene)
    ids, stats = warnock.visible_triangles(scene, geometry)
    monkeypatch.setattr(warnock, "PART_PAIRS", 50)
    monkeypatch.setattr(warnock, "PIXEL_PAIRS", 30)
    again, again_stats = warnock.visible_triangles(scene, geometry)
    assert np.array_equal(again, ids) and again_stats == stats
    assert np.array_equal(again, zbuffer.visible_triangles(scene, geometry)[0])


def test_children_inherit_surrounding_and_inside():
    # What a child is told it knows must be what classifying the child from scratch finds.
    rng = np.random.default_rng(4)
    xy = np.concatenate([[BIG], rng.uniform(0, 16, (60, 1, 2)) + rng.uniform(-2.5, 2.5, (60, 3, 2))])
    polygons = warnock.polygon_table(xy, 16)
    levels = warnock.axis_levels(16, 4)
    root = warnock.area_frames(*(np.array([v]) for v in (0, 0, 16, 16)), polygons.margin)
    pairs = warnock.candidates(polygons, root)
    pairs.known = warnock.relate(polygons, pairs, root)
    pairs = warnock.Pairs(*(v[pairs.known != OUTSIDE] for v in (pairs.area, pairs.tri, pairs.known)))
    (cx, cy), below = warnock.children(polygons, pairs, levels[0], levels[0], np.array([0]), np.array([0]))
    assert len(cx) == 4
    seen = set()
    for child in range(4):
        x, y = levels[1], levels[1]
        area = (int(x.start[cx[child]]), int(y.start[cy[child]]), int(x.stop[cx[child]]), int(y.stop[cy[child]]))
        direct = warnock.classify(xy, area)
        mine = below.area == child
        assert set(np.flatnonzero(direct != OUTSIDE)) <= set(below.tri[mine].tolist())
        for t, k in zip(below.tri[mine], below.known[mine]):
            if k != OVERLAPPING:
                assert direct[t] == k, (child, t, k)
        seen |= set(below.known[mine].tolist())
    assert {SURROUNDING, INSIDE, OVERLAPPING} <= seen


# -- exactness against the Z-buffer -----------------------------------------------------

@pytest.mark.parametrize("seed", range(4))
def test_random_soup_matches_zbuffer(seed):
    # Interpenetrating two-sided triangles, some crossing the near plane (eye at z = 5).
    rng = np.random.default_rng(seed)
    n = 60
    centres = rng.uniform([-2, -2, -2], [2, 2, 5.5], (n, 1, 3))
    vertices = (centres + rng.normal(0, 0.8, (n, 3, 3))).reshape(-1, 3)
    mesh = raster.Mesh(vertices, np.arange(3 * n).reshape(n, 3))
    camera = raster.Camera(eye=(0, 0, 5), target=(0, 0, 0), fov=60, size=(67, 41))
    ids, stats, reference = both(raster.Scene(camera=camera, objects=[raster.Object("soup", mesh)]))
    assert np.array_equal(ids, reference)
    assert (ids >= 0).any() and stats["endings"]["pixel"] > 0


@pytest.mark.parametrize("seed", range(3))
def test_image_space_soup_with_ties_matches_zbuffer(seed):
    # Shared edges, coplanar duplicates in reverse order, vertices on pixel centres.
    rng = np.random.default_rng(100 + seed)
    grid = np.stack(np.meshgrid(np.linspace(-2, 35, 6), np.linspace(-2, 27, 5)), axis=-1)
    grid += rng.normal(0, 0.4, grid.shape)
    grid[1::2, 1::2] = np.round(grid[1::2, 1::2]) + 0.5
    depth = rng.uniform(2, 3, grid.shape[:2])
    i, j = np.meshgrid(np.arange(4), np.arange(5), indexing="ij")
    quads = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
    corners = [np.stack([grid[a, b] for a, b in (quads[0], quads[1], quads[2])], axis=-2).reshape(-1, 3, 2),
               np.stack([grid[a, b] for a, b in (quads[0], quads[2], quads[3])], axis=-2).reshape(-1, 3, 2)]
    zs = [np.stack([depth[a, b] for a, b in (quads[0], quads[1], quads[2])], axis=-1).reshape(-1, 3),
          np.stack([depth[a, b] for a, b in (quads[0], quads[2], quads[3])], axis=-1).reshape(-1, 3)]
    xy, z = np.concatenate(corners), np.concatenate(zs)
    extra = rng.uniform(-5, 38, (30, 3, 2))
    xy = np.concatenate([xy, extra, xy[::3, ::-1]])
    z = np.concatenate([z, rng.uniform(1.5, 3.5, (30, 3)), z[::3, ::-1]])
    order = rng.permutation(len(xy))
    ids, _ = warnock.resolve(xy[order], z[order], 33, 25)
    assert np.array_equal(ids, zbuffer.resolve(xy[order], z[order], 33, 25))


def test_render_with_warnock_matches_zbuffer_image():
    scene = raster.load_scene(SCENES / "spheres.toml")
    image = raster.render(scene, hsr="warnock")
    reference = raster.render(scene, hsr="zbuffer")
    assert np.array_equal(image.object_id, reference.object_id)
    assert np.array_equal(image.rgb, reference.rgb)
    assert image.stats["areas_visited"] > 1


def test_tiny_polygons_scene_recurses_to_single_pixels():
    scene = raster.load_scene(SCENES / "tiny_polygons.toml")
    geometry = prepare(scene)
    ids, stats = warnock.visible_triangles(scene, geometry)
    assert np.array_equal(ids, zbuffer.visible_triangles(scene, geometry)[0])
    width, height = scene.camera.size
    # Sub-pixel triangles: the recursion reaches single pixels, ceil(log2(128)) = 7 levels,
    # and settles most pixels of the balls (objects 1 and 2) there.
    assert stats["max_depth"] == int(np.ceil(np.log2(max(width, height)))) == 7
    on_balls = np.count_nonzero(geometry.object[geometry.source[ids[ids >= 0]]] > 0)
    assert stats["endings"]["pixel"] > 0.5 * on_balls > 0
    print(f"tiny_polygons: depth {stats['max_depth']}, {stats['areas_visited']} areas visited, "
          f"per level {stats['areas_per_level']}, endings {stats['endings']}")
    image = raster.render(scene, hsr="warnock")
    assert np.isfinite(image.rgb).all()
