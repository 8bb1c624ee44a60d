"""raster bench (structure, not times) and the Z-buffer against a brute-force reference."""

import importlib.util
import io
import json
from types import SimpleNamespace

import numpy as np
import pytest

import raster
from raster.hsr import depthkey, zbuffer
from raster.bench import WORKLOADS, build_workload, run_bench, timing
from raster.hsr.rasterize import edge_x

# -- the benchmark command ----------------------------------------------------------------------


def test_run_bench_prints_the_table_and_writes_json(tmp_path, monkeypatch):
    monkeypatch.setattr(timing, "WARM_UP_SECONDS", 0.0)             # three warm-up runs are enough here
    out = io.StringIO()
    path = tmp_path / "bench.json"
    code = run_bench(workloads=list(WORKLOADS), repeats=2, methods=["zbuffer", "scanline"], use_gl=False,
                     json_path=path, scale=1 / 32, out=out)
    assert code == 0
    text = out.getvalue()
    for column in ("workload", "triangles", "fragments", "median s", "tri/s", "frag/s", "GL median s", "ratio"):
        assert column in text
    assert "not run (--no-gl)" in text
    result = json.loads(path.read_text())
    assert [r["workload"] for r in result["workloads"]] == list(WORKLOADS)
    for row in result["workloads"]:
        assert row["triangles"] > 0 and row["fragments"] > 0
        assert len(row["times_s"]) == 2 and row["median_s"] > 0
        assert row["fragments_per_s"] == pytest.approx(row["fragments"] / row["median_s"])
        assert "ratio" not in row
        assert set(row["zbuffer"]) >= {"small_triangles", "large_triangles", "tiles_skipped"}
    methods = [(r["workload"], r["method"]) for r in result["methods"]]
    assert methods == [(w, m) for w in WORKLOADS for m in ("zbuffer", "scanline")]
    for row in result["methods"]:
        assert 0 <= row["agreement"] <= 1 and row["ratio"] > 0 and row["render_ratio"] > 0
        assert row["method"] != "zbuffer" or row["ratio"] == row["render_ratio"] == row["agreement"] == 1.0
    assert result["numpy_timed"].startswith("raster.zbuffer.resolve_depth")


def test_run_bench_notes_methods_that_do_not_apply():
    out = io.StringIO()
    run_bench(workloads=["W1"], repeats=1, methods=["backface"], use_gl=False, scale=1 / 32, out=out)
    assert "not applicable" in out.getvalue()          # a sphere on a floor is not one convex object


def test_run_bench_rejects_bad_arguments():
    with pytest.raises(raster.SceneError, match="workloads"):
        run_bench(workloads=["W9"], use_gl=False)
    with pytest.raises(raster.SceneError, match="methods"):
        run_bench(workloads=["W1"], methods=["painter"], use_gl=False)
    with pytest.raises(raster.SceneError, match="repeats"):
        run_bench(workloads=["W1"], repeats=0, use_gl=False)


def test_workloads_are_what_the_issue_describes():
    w1, w3, w4 = build_workload("W1", 1 / 8), build_workload("W3", 1 / 8), build_workload("W4", 1 / 8)
    assert w1.size == (64, 64) and len(w1.scene.objects) == 2 and w1.scene.objects[1].mesh.faces.shape[0] == 2
    assert w3.size == (128, 128) and len(w3.xy) == round(1_000_000 / 64)
    assert w3.fragments / len(w3.xy) < 10                                   # a few pixels each
    assert len(w4.xy) == 100
    assert 0.25 < w4.fragments / (100 * 128 * 128) < 0.35                   # ~30 % of the frame each


@pytest.mark.skipif(importlib.util.find_spec("moderngl") is None, reason="moderngl is not installed")
def test_run_bench_times_the_opengl_peer_in_the_same_run(tmp_path):
    path = tmp_path / "bench.json"
    out = io.StringIO()
    run_bench(workloads=["W1", "W4"], repeats=2, json_path=path, scale=1 / 16, out=out)
    result = json.loads(path.read_text())
    if result["gl"] is None and result["gl_note"].startswith("OpenGL peer unavailable"):
        pytest.skip(f"no OpenGL context here: {result['gl_note']}")
    assert "llvmpipe" in result["gl"]["renderer"]
    for row in result["workloads"]:
        assert row["gl_median_s"] > 0 and row["ratio"] == pytest.approx(row["median_s"] / row["gl_median_s"])
        # The peer draws the same triangles: the ids differ only along edges and near-ties.
        assert row["gl_agreement"] > 0.95
    assert "LP_NUM_THREADS=0" in out.getvalue()


# -- the Z-buffer against a brute-force per-pixel reference ------------------------------------


def covered(triangle, width, height):
    """(H, W) pixel centres covered by one triangle under the fill rule, written out per row."""
    (xa, ya), (xm, ym), (xb, yb) = sorted(map(tuple, triangle), key=lambda v: (v[1], v[0]))
    out = np.zeros((height, width), dtype=bool)
    xs = np.arange(width) + 0.5
    for j in range(height):
        yc = j + 0.5
        if ya <= yc < yb:
            long = edge_x(xa, ya, xb, yb, yc)
            short = edge_x(xa, ya, xm, ym, yc) if yc < ym else edge_x(xm, ym, xb, yb, yc)
            out[j] = (min(long, short) <= xs) & (xs < max(long, short))
    return out


def plane_depth(triangle, z, width, height):
    """(H, W) camera z of the triangle's plane at every pixel centre: 1/z interpolated linearly."""
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    (x0, y0), (x1, y1), (x2, y2) = triangle
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    l1 = ((xs - x0) * (y2 - y0) - (x2 - x0) * (ys - y0)) / area
    l2 = ((x1 - x0) * (ys - y0) - (xs - x0) * (y1 - y0)) / area
    return 1.0 / ((1 - l1 - l2) / z[0] + l1 / z[1] + l2 / z[2])


def reference(xy, depth, width, height):
    """Nearest triangle per pixel centre (lowest index on equal depth) and the pixels where two
    different depths are too close to call (relative 1e-9)."""
    best = np.full((height, width), np.inf)
    ids = np.full((height, width), -1)
    close = np.zeros((height, width), dtype=bool)
    for t in range(len(xy)):
        mask = covered(xy[t], width, height)
        z = np.where(mask, plane_depth(xy[t], depth[t], width, height), np.inf)
        with np.errstate(invalid="ignore"):                       # inf - inf off the triangle
            near = mask & (np.abs(z - best) <= 1e-9 * z) & (z != best)
        close |= near
        better = mask & (z < best)
        ids[better], best[better] = t, z[better]
    return ids, best, close


def random_scene(seed, n, width, height, large, tilt=0.2):
    """``n`` random triangles, a fraction ``large`` of them as big as the image, the rest a few
    pixels; vertex depths vary by ``tilt`` around each triangle's, so many interpenetrate."""
    rng = np.random.default_rng(seed)
    size = np.where(rng.random(n) < large, max(width, height), 6.0)
    centre = rng.uniform(-0.1, 1.1, (n, 1, 2)) * (width, height)
    xy = centre + rng.uniform(-1, 1, (n, 3, 2)) * size[:, None, None]
    depth = rng.uniform(2, 8, (n, 1)) * rng.uniform(1 - tilt, 1 + tilt, (n, 3))
    return xy, depth


@pytest.mark.parametrize("seed, large", [(0, 0.0), (1, 0.1), (2, 0.5), (3, 1.0)])
def test_zbuffer_ids_equal_the_brute_force_nearest_plane(seed, large):
    width, height = 150, 110
    xy, depth = random_scene(seed, 70, width, height, large)
    ids, best, close = reference(xy, depth, width, height)
    assert close.mean() < 1e-3
    got = zbuffer.resolve(xy, depth, width, height)
    assert np.array_equal(got[~close], ids[~close])
    triangle, z = zbuffer.resolve_depth(xy, depth, width, height)
    assert np.array_equal(triangle, got)
    seen = got >= 0
    assert np.all(np.isinf(z[~seen])) and np.all(np.isinf(best[~seen]))
    _, shift = depthkey.layout(len(xy))
    assert np.allclose(z[seen], best[seen], rtol=2.0 ** (int(shift) - 52) + 1e-12, atol=0)


@pytest.mark.parametrize("seed", range(3))
def test_the_tiled_path_rejects_tiles_and_stays_exact(seed):
    # Large interpenetrating triangles: a bound that only held at the tile centre fails here.
    width, height = 160, 128
    xy, depth = random_scene(seed, 80, width, height, large=1.0, tilt=0.5)
    scene = SimpleNamespace(camera=SimpleNamespace(size=(width, height)))
    ids, stats = zbuffer.visible_triangles(scene, SimpleNamespace(xy=xy, depth=depth))
    assert stats["large_triangles"] > 0 and stats["tiles_skipped"] > 0
    expected, _, close = reference(xy, depth, width, height)
    assert np.array_equal(ids[~close], expected[~close])


@pytest.mark.parametrize("tiled_pixels", [0, 1 << 40])
def test_equal_depth_goes_to_the_lowest_triangle_index_on_both_paths(tiled_pixels, monkeypatch):
    monkeypatch.setattr(zbuffer, "TILED_PIXELS", tiled_pixels)      # 0: large triangles tiled; 2^40: none
    width, height = 120, 100
    rng = np.random.default_rng(9)
    small = rng.uniform(10, 30, (1, 3, 2))
    large = np.array([[(0, 0), (200, 10), (10, 150)]], dtype=float)
    xy = np.concatenate([small, large, small, large])          # 2 and 3 repeat 0 and 1
    depth = np.concatenate([np.full((1, 3), 2.0), np.full((1, 3), 3.0)] * 2)
    ids = zbuffer.resolve(xy, depth, width, height)
    assert set(np.unique(ids)) == {-1, 0, 1}
    # Reversed order: still the lowest index of each identical pair.
    ids = zbuffer.resolve(xy[::-1].copy(), depth[::-1].copy(), width, height)
    assert set(np.unique(ids)) == {-1, 0, 1}
    _, stats = zbuffer.visible_triangles(SimpleNamespace(camera=SimpleNamespace(size=(width, height))),
                                         SimpleNamespace(xy=xy, depth=depth))
    assert stats["large_triangles"] == (2 if tiled_pixels == 0 else 0)


@pytest.mark.parametrize("seed", range(2))
def test_large_triangles_over_few_pixels_take_the_small_path_with_the_same_keys(seed, monkeypatch):
    width, height = 96, 80
    xy, depth = random_scene(seed, 12, width, height, large=1.0, tilt=0.5)
    keys = {}
    for tiled_pixels in (0, 1 << 40):
        monkeypatch.setattr(zbuffer, "TILED_PIXELS", tiled_pixels)
        buffer = zbuffer.depth_keys(xy, depth, width, height)
        keys[tiled_pixels] = buffer.keys.copy()
        assert (buffer.stats["large_triangles"] > 0) == (tiled_pixels == 0)
    assert np.array_equal(keys[0], keys[1 << 40])
    monkeypatch.setattr(zbuffer, "TILED_PIXELS", 1 << 17)                     # the default: these are few pixels
    assert zbuffer.depth_keys(xy, depth, width, height).stats["large_triangles"] == 0


@pytest.mark.parametrize("seed, chunk", [(0, None), (1, None), (2, None), (3, 40)])
def test_small_triangles_drawn_row_after_row_give_the_grids_keys(seed, chunk, monkeypatch):
    if chunk:                                           # many chunks, some of a single triangle
        monkeypatch.setattr(zbuffer, "CHUNK_SLOTS", chunk)
    width, height = 120, 96
    rng = np.random.default_rng(seed)
    xy, depth = random_scene(seed, 300, width, height, large=0.0)
    xy[:40] = xy[:40, :1] + (xy[:40] - xy[:40, :1]) * rng.uniform(2, 6, (40, 1, 1))   # a few taller ones
    keys = {}
    for padded in (np.inf, 0.0):                       # inf: every group on a grid; 0: all row after row
        monkeypatch.setattr(zbuffer, "PADDED", padded)
        keys[padded] = zbuffer.depth_keys(xy, depth, width, height).keys.copy()
    assert np.array_equal(keys[0.0], keys[np.inf])
    ids, _, close = reference(xy, depth, width, height)
    got = zbuffer.resolve(xy, depth, width, height)
    assert np.array_equal(got[~close], ids[~close])


def test_resolve_rejects_malformed_input():
    with pytest.raises(raster.SceneError, match="xy"):
        zbuffer.resolve(np.zeros((3, 2)), np.ones((3, 3)), 8, 8)
    with pytest.raises(raster.SceneError, match="width"):
        zbuffer.resolve(np.zeros((1, 3, 2)), np.ones((1, 3)), 0, 8)


def test_no_triangles_give_an_empty_image():
    ids, z = zbuffer.resolve_depth(np.zeros((0, 3, 2)), np.zeros((0, 3)), 7, 5)
    assert ids.shape == (5, 7) and np.all(ids == -1) and np.all(np.isinf(z))
