"""The scan-line method (raster.scanline): its tables on a hand example, and the same
triangle as the Z-buffer at every pixel centre, except where the textbook method fails."""

import numpy as np
import pytest

import raster
from raster.hsr import scanline, zbuffer
from raster.geometry import prepare
from raster.hsr.rasterize import edge_x, sort_by_y

from conftest import raycast

# The notes' two-surface example, with triangles: S1 = ABC in front (z = 2), S2 = DEF
# behind (z = 4), on a 16 x 12 image. Vertices sit on pixel-centre lines so every
# crossing is a hand-computable number.
HAND_XY = np.array([[[2.5, 0.5], [14.5, 8.5], [2.5, 8.5]],       # S1: A, B, C
                    [[6.0, 2.5], [14.0, 2.5], [10.0, 10.5]]])     # S2: D, E, F
HAND_DEPTH = np.array([[2.0, 2.0, 2.0], [4.0, 4.0, 4.0]])
# Edge ids 3 * polygon + kind (kind 0: top to bottom vertex, 1: top to middle, 2: middle
# to bottom; vertices sorted by y, then x: S1 is A, C, B and S2 is D, E, F).
AB, AC, DF, EF = 0, 1, 3, 5


def hand_table():
    return scanline.edge_table(HAND_XY, 16, 12)


def test_edge_table_of_the_hand_example():
    et = hand_table()
    # CB and DE are horizontal: they cross no scan line and are not in the table.
    assert et.id.tolist() == [AC, AB, DF, EF]            # bucket of row 0 (by x, then dx), then row 2
    assert et.x.tolist() == [2.5, 2.5, 6.0, 14.0]        # x at the end with the smaller y
    assert et.y.tolist() == [0.5, 0.5, 2.5, 2.5]
    assert et.y_max.tolist() == [8.5, 8.5, 10.5, 10.5]
    assert et.dx.tolist() == [0.0, 12 / 8, 4 / 8, -4 / 8]  # 1/m
    assert et.polygon.tolist() == [0, 0, 1, 1]
    assert et.first.tolist() == [0, 0, 2, 2] and et.last.tolist() == [8, 8, 10, 10]
    pt = scanline.polygon_table(HAND_XY, HAND_DEPTH)
    assert np.allclose(pt.coefficients(), [[0, 0, -1, 0.5], [0, 0, -1, 0.25]])


# Hand calculation of the AET: x = x_i + (j + 1/2 - y_i) * dx on row j.
HAND_AET = {
    0: [(AC, 2.5), (AB, 2.5)],
    1: [(AC, 2.5), (AB, 4.0)],                       # like the notes' scan line 1: S1 only
    2: [(AC, 2.5), (AB, 5.5), (DF, 6.0), (EF, 14.0)],
    3: [(AC, 2.5), (DF, 6.5), (AB, 7.0), (EF, 13.5)],  # like scan line 2: S1, both, S2
    4: [(AC, 2.5), (DF, 7.0), (AB, 8.5), (EF, 13.0)],
    5: [(AC, 2.5), (DF, 7.5), (AB, 10.0), (EF, 12.5)],
    6: [(AC, 2.5), (DF, 8.0), (AB, 11.5), (EF, 12.0)],
    7: [(AC, 2.5), (DF, 8.5), (EF, 11.5), (AB, 13.0)],  # S2 now ends inside S1
    8: [(DF, 9.0), (EF, 11.0)],                      # S1's edges left after y_max = 8.5
    9: [(DF, 9.5), (EF, 10.5)],
    10: [], 11: [],
}


def hand_aet_matches():
    et = hand_table()
    rows = 0
    for row, aet, x, x_inc in scanline.active_edges(et, 12):
        assert [(int(e), float(v)) for e, v in zip(et.id[aet], x)] == HAND_AET[row], row
        assert np.allclose(x_inc, x)
        rows += 1
    assert rows == 12


def test_active_edge_table_of_the_hand_example():
    hand_aet_matches()


def test_hand_example_spans_and_statistics():
    stats = {}
    for split in (True, False):
        image, stats[split] = scanline.resolve(HAND_XY, HAND_DEPTH, 16, 12, split)
        # Closed form of the fill rule: columns ceil(x_left - 1/2) .. ceil(x_right - 1/2) - 1.
        expected = np.full((12, 16), -1)
        for j in range(12):
            yc = j + 0.5
            if 2 <= j < 10:
                expected[j, int(np.ceil(6 + (yc - 2.5) / 2 - 0.5)):int(np.ceil(14 - (yc - 2.5) / 2 - 0.5))] = 1
            if j < 8:
                expected[j, 2:int(np.ceil(2.5 + 1.5 * (yc - 0.5) - 0.5))] = 0     # S1 is nearer
        assert np.array_equal(image, expected)
    for s in stats.values():
        assert s["edges"] == 4
        # Non-empty spans with a flag on, per row 0..9: 0, 1, 2, 3, 3, 3, 3, 3, 1, 1.
        assert s["spans"] == 20
        assert s["depth_spans"] == 5                      # rows 3..7, S1 and S2 both "in"
        # Rows whose AET order is the previous row's: 1, 4, 5, 6 and 9.
        assert s["reused_rows"] == 5
    # Depth only where two flags are on: split evaluates both polygons at both ends of the
    # 5 depth spans; the plain method once per span, and not at all on rows 4-6, whose
    # order is row 3's.
    assert stats[True]["depth_evaluations"] == 5 * 2 * 2
    assert stats[False]["depth_evaluations"] == 2 * 2
    assert stats[True]["spans_split"] == 0


@pytest.mark.parametrize("crossings", [1, 4, 10])
def test_hand_example_in_blocks_of_scan_lines(crossings, monkeypatch):
    # The AET advanced a block of rows at a time, here one to four rows per block: the
    # same spans, and the coherence carried across block boundaries (rows 4-6 reuse row
    # 3's order and its depth comparison even when row 3 ends a block).
    monkeypatch.setattr(scanline, "BLOCK_CROSSINGS", crossings)
    assert len(list(scanline._blocks(hand_table(), 12, crossings))) > 2
    hand_aet_matches()
    whole = {}
    for split in (True, False):
        monkeypatch.setattr(scanline, "BLOCK_CROSSINGS", 1 << 20)
        image, whole[split] = scanline.resolve(HAND_XY, HAND_DEPTH, 16, 12, split)
        monkeypatch.setattr(scanline, "BLOCK_CROSSINGS", crossings)
        blocked, stats = scanline.resolve(HAND_XY, HAND_DEPTH, 16, 12, split)
        assert np.array_equal(blocked, image)
        assert stats == whole[split]
    assert whole[False]["reused_rows"] == 5 and whole[False]["depth_evaluations"] == 4


@pytest.mark.parametrize("crossings", [16, 300])
def test_blocks_do_not_change_the_spans(crossings, monkeypatch):
    rng = np.random.default_rng(5)
    xy = rng.uniform(-4, 52, (80, 1, 2)) + rng.normal(0, 10, (80, 3, 2))
    depth = rng.uniform(1, 10, (80, 3))
    one, one_stats = scanline.resolve(xy, depth, 48, 36)
    et = scanline.edge_table(xy, 48, 36)
    rows = [(row, np.sort(edges), x) for row, edges, x, _ in scanline.active_edges(et, 36)]
    monkeypatch.setattr(scanline, "BLOCK_CROSSINGS", crossings)
    image, stats = scanline.resolve(xy, depth, 48, 36)
    assert np.array_equal(image, zbuffer.resolve(xy, depth, 48, 36)) and np.array_equal(image, one)
    for k in ("edges", "spans", "depth_spans", "depth_evaluations", "spans_split", "splits"):
        assert stats[k] == one_stats[k], k
    # Each row's AET: the same edges at the same x (equal crossings may come in another order).
    assert len(list(scanline._blocks(et, 36, crossings))) > 2
    for (row, edges, x, _), (row0, edges0, x0) in zip(scanline.active_edges(et, 36), rows):
        assert row == row0 and np.array_equal(np.sort(edges), edges0) and np.array_equal(x, x0)


def test_far_off_vertices_keep_the_aet_exactly_sorted():
    # Vertices 1e13 pixels to the sides: one float key (row, x) cannot hold the crossings'
    # differences any more, and the exact order must still come out.
    rng = np.random.default_rng(3)
    xy = rng.uniform(-5, 45, (120, 3, 2))
    xy[:4, 0, 0] = [-1e13, 1e13, -3e12, 7e12]
    depth = rng.uniform(1, 10, (120, 3))
    et = scanline.edge_table(xy, 40, 30)
    v = sort_by_y(xy)
    start, end = v[:, [0, 0, 1]].reshape(-1, 2), v[:, [2, 1, 2]].reshape(-1, 2)
    for row, aet, x, _ in scanline.active_edges(et, 30):
        e = et.id[aet]
        assert np.all(np.diff(x) >= 0)
        assert np.array_equal(x, edge_x(start[e, 0], start[e, 1], end[e, 0], end[e, 1], row + 0.5))
    assert np.array_equal(scanline.resolve(xy, depth, 40, 30)[0], zbuffer.resolve(xy, depth, 40, 30))


def test_single_flag_spans_need_no_depth():
    # A row of disjoint triangles at different depths: never two flags on at once.
    x = np.arange(6) * 10.0
    xy = np.stack([np.stack([x + 1, np.full(6, 2.0)], 1), np.stack([x + 9, np.full(6, 5.0)], 1),
                   np.stack([x + 3, np.full(6, 30.0)], 1)], axis=1)
    depth = np.repeat(np.arange(1.0, 7.0)[:, None], 3, axis=1)
    image, stats = scanline.resolve(xy, depth, 64, 32)
    assert np.array_equal(image, zbuffer.resolve(xy, depth, 64, 32))
    assert stats["spans"] > 100
    assert stats["depth_spans"] == 0 and stats["depth_evaluations"] == 0


def test_crossings_are_the_rasterizers_bit_for_bit():
    rng = np.random.default_rng(7)
    xy = rng.uniform(-20, 120, (300, 3, 2))
    et = scanline.edge_table(xy, 100, 80)
    v = sort_by_y(xy)
    start = v[:, [0, 0, 1]].reshape(-1, 2)
    end = v[:, [2, 1, 2]].reshape(-1, 2)
    drift = 0.0
    for row, aet, x, x_inc in scanline.active_edges(et, 80):
        e = et.id[aet]
        # the AET holds exactly the edges that cross the row, sorted by x
        assert np.array_equal(np.sort(aet), np.flatnonzero((et.first <= row) & (et.last > row)))
        assert np.all(np.diff(x) >= 0)
        assert np.array_equal(x, edge_x(start[e, 0], start[e, 1], end[e, 0], end[e, 1], row + 0.5))
        drift = max(drift, np.abs(x_inc - x).max(initial=0))
    # x += dx drifts: why coverage is decided with the exact crossing.
    assert 0 < drift < 1e-9


def equal_to_zbuffer(scene):
    """Both scan-line variants' triangles and the Z-buffer's, for a scene."""
    g = prepare(scene)
    zb, _ = zbuffer.visible_triangles(scene, g)
    split, split_stats = scanline.visible_triangles(scene, g)
    plain, plain_stats = scanline.visible_triangles(scene, g, split_intersections=False)
    return zb, (split, split_stats), (plain, plain_stats)


def test_spheres_scene_equals_the_zbuffer():
    scene = raster.load_scene("scenes/spheres.toml")
    zb, (split, stats), (plain, _) = equal_to_zbuffer(scene)
    assert np.array_equal(split, zb)
    assert np.array_equal(plain, zb)        # no interpenetration: the plain method is exact too
    assert stats["depth_spans"] > 0 and stats["reused_rows"] > 0
    small = scene.with_size((80, 60))
    by_scanline, by_zbuffer = raster.render(small, hsr="scanline"), raster.render(small)
    assert np.array_equal(by_scanline.rgb, by_zbuffer.rgb)
    assert by_scanline.stats["edges"] > 0


@pytest.mark.parametrize("seed", range(6))
def test_random_triangle_soups_equal_the_zbuffer(seed):
    rng = np.random.default_rng(seed)
    width, height = 48, 36
    centres = rng.uniform([-4, -4], [width + 4, height + 4], (80, 1, 2))
    xy = centres + rng.normal(0, 10, (80, 3, 2))
    depth = rng.uniform(1, 10, (80, 3))
    if seed % 2:
        # vertices on the half-pixel grid, integer depths: exact ties of crossings and depths
        xy, depth = np.round(2 * xy) / 2, np.ceil(depth / 3)
    zb = zbuffer.resolve(xy, depth, width, height)
    image, stats = scanline.resolve(xy, depth, width, height)
    assert np.array_equal(image, zb)
    assert stats["spans_split"] > 0          # the soups interpenetrate
    plain, _ = scanline.resolve(xy, depth, width, height, split_intersections=False)
    assert np.count_nonzero(plain != zb) > 0


def test_random_mesh_scene_with_clipping_equals_the_zbuffer():
    rng = np.random.default_rng(11)
    centres = rng.uniform([-2, -1.5, -3], [2, 1.5, 4.5], (80, 1, 3))     # some straddle the near plane
    vertices = (centres + rng.normal(0, 0.8, (80, 3, 3))).reshape(-1, 3)
    soup = raster.Mesh(vertices, np.arange(240).reshape(80, 3))
    camera = raster.Camera((0, 0, 5), (0, 0, 0), (0, 1, 0), 60, (64, 48))
    scene = raster.Scene(camera, [raster.Object("soup", soup)])
    zb, (split, _), _ = equal_to_zbuffer(scene)
    assert prepare(scene).clipped > 0
    assert np.array_equal(split, zb)


def test_interpenetrating_polygons_need_the_split():
    scene = raster.load_scene("scenes/interpenetrating.toml")
    zb, (split, stats), (plain, plain_stats) = equal_to_zbuffer(scene)
    assert np.array_equal(split, zb)
    assert stats["spans_split"] > 0 and stats["splits"] >= stats["spans_split"]
    wrong = int(np.count_nonzero(plain != zb))
    print(f"interpenetrating.toml: plain scan line wrong at {wrong} of {np.count_nonzero(zb >= 0)} covered pixels")
    assert wrong > 0                          # the textbook failure
    assert plain_stats["depth_evaluations"] < stats["depth_evaluations"]
    # an independent second method: the ray caster agrees with the split scan line
    ids, _ = raycast(scene)
    g = prepare(scene)
    seen = np.where(split >= 0, g.object[g.source[np.maximum(split, 0)]], -1)
    assert (seen == ids).mean() > 0.99        # the rest are centres on shared edges
    assert (np.where(plain >= 0, g.object[g.source[np.maximum(plain, 0)]], -1) == ids).mean() < 0.95


def test_cyclic_overlap_is_exact():
    scene = raster.load_scene("scenes/cyclic.toml")
    zb, (split, _), (plain, _) = equal_to_zbuffer(scene)
    assert np.array_equal(split, zb) and np.array_equal(plain, zb)
    # the scene is really cyclic: where sticks i and i+1 overlap, i+1 is seen
    g = prepare(scene)
    seen = np.where(split >= 0, g.object[g.source[np.maximum(split, 0)]], -1)
    for i in range(3):
        cover = [scanline.resolve(g.xy[g.object[g.source] == k], g.depth[g.object[g.source] == k], *scene.camera.size)[0]
                 >= 0 for k in (i, (i + 1) % 3)]
        overlap = cover[0] & cover[1]
        assert overlap.sum() > 20 and (seen[overlap] == (i + 1) % 3).all()


def test_coplanar_polygons_follow_the_tie_rule():
    scene = raster.load_scene("scenes/coplanar.toml")
    g = prepare(scene)
    obj = g.object[g.source]
    first, stats = scanline.visible_triangles(scene, g)
    again, _ = scanline.visible_triangles(scene, g)
    assert np.array_equal(first, again)                  # deterministic
    zb, _ = zbuffer.visible_triangles(scene, g)
    seen = np.where(first >= 0, obj[np.maximum(first, 0)], -1)
    seen_zb = np.where(zb >= 0, obj[np.maximum(zb, 0)], -1)
    size = scene.camera.size
    cover = [scanline.resolve(g.xy[obj == k], g.depth[obj == k], *size)[0] >= 0 for k in range(4)]
    # Facing pair: equal 1/z bit for bit, so the lower index (the first object) wins everywhere.
    facing = cover[0] & cover[1]
    assert facing.sum() > 500
    assert (seen[facing] == 0).all() and (seen_zb[facing] == 0).all()
    # Slanted pair: rounding decides. Each overlap pixel shows one of the pair, and the
    # methods disagree only where the two depths agree to rounding.
    slanted = cover[2] & cover[3]
    assert slanted.sum() > 500 and np.isin(seen[slanted], [2, 3]).all()
    differ = first != zb
    print(f"coplanar.toml: slanted overlap {slanted.sum()} pixels, first object seen at "
          f"{np.count_nonzero(seen[slanted] == 2)} (scan line) and {np.count_nonzero(seen_zb[slanted] == 2)} "
          f"(Z-buffer); methods differ at {differ.sum()}")
    assert slanted[differ].all()
    img_scan, img_zb = raster.render(scene, hsr="scanline"), raster.render(scene)
    assert np.isfinite(img_scan.rgb).all() and np.isfinite(img_scan.depth[seen >= 0]).all()
    assert np.allclose(img_scan.record.camera_z[differ], img_zb.record.camera_z[differ], rtol=1e-12)


def test_bad_option_is_named():
    scene = raster.load_scene("scenes/cyclic.toml")
    with pytest.raises(raster.SceneError, match="split_intersections"):
        scanline.visible_triangles(scene, prepare(scene), split_intersections="no")
