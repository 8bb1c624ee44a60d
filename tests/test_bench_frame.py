"""raster bench --frame: the GLSL peer against the raster, the table and JSON, memory and the exponent fit."""

import importlib.util
import io
import json

import numpy as np
import pytest

import raster
from raster.bench import FRAME_WORKLOADS, build_workload, run_bench, timing
from raster.bench.frame import (MAX_RADIANCE_DIFFERENCE, MIN_ID_AGREEMENT, compare, frame_exponent, peak_memory,
                                peer_arrays, shaders, supported)
from raster.bench.gl import GLPeer, PeerError, started_peer
from raster.cli import main
from raster.shading import SHADING_MODES

NO_MODERNGL = importlib.util.find_spec("moderngl") is None


def lit_scene(size=(96, 72)):
    """A small lit scene that exercises what the peer must get right: two objects with different
    materials, a two-sided card seen from behind (its normal flipped towards the eye) with a
    broad highlight (ns = 2, so a specular term left on where N.L <= 0 would show), a
    coloured light, points facing away from a light; not square."""
    camera = raster.Camera(eye=(0.5, 2.0, 5.0), target=(0.0, 0.7, 0.0), fov=45.0, size=size)
    ball = raster.mesh.sphere(center=(0.0, 1.0, 0.0), radius=1.0, segments=24, rings=12)
    floor = raster.mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]])
    # Counter-clockwise seen from -z: the camera (at +z) sees its back.
    card = raster.mesh.polygon([[1.2, 0.2, 1.0], [1.2, 1.6, 1.0], [2.4, 1.6, 0.6], [2.4, 0.2, 0.6]])
    objects = [raster.Object("ball", ball, raster.Material("a", kd=(0.6, 0.5, 0.4), ks=0.3, ns=32)),
               raster.Object("floor", floor, raster.Material("b", kd=(0.2, 0.5, 0.3), ks=(0.5, 0.4, 0.1), ns=8)),
               raster.Object("card", card, raster.Material("c", kd=(0.7, 0.2, 0.6), ks=0.6, ns=2, ka=0.1))]
    lights = [raster.PointLight((2.0, 3.0, 4.0), intensity=(10.0, 8.0, 6.0)), raster.PointLight((-2.0, 3.0, 1.0), 5.0)]
    return raster.Scene(camera, objects, lights, ambient=(0.05, 0.04, 0.06))


@pytest.fixture(scope="module")
def lit_peer(tmp_path_factory):
    """The GLSL peer of ``lit_scene()``; skips where moderngl or an EGL context is not available."""
    if NO_MODERNGL:
        pytest.skip("moderngl is not installed (pip install 'raster[bench]')")
    scene = lit_scene()
    geometry = raster.prepare(scene)
    assert supported(scene, geometry) is None
    with started_peer("lit", "raster.bench.frame:gl_setup", peer_arrays(scene, geometry), scene.camera.size,
                      str(tmp_path_factory.mktemp("peer")), None) as (peer, note):
        if peer is None and note.startswith("OpenGL peer unavailable"):
            pytest.skip(f"no OpenGL context here: {note}")
        assert peer is not None, note                       # the context works, the peer's set-up did not
        yield scene, peer


def test_the_test_scene_shows_a_two_sided_back_and_unlit_sides():
    scene = lit_scene()
    img = raster.render(scene, shading="phong")
    geometry = img.geometry
    card = img.object_id == 2
    assert card.sum() > 100
    assert geometry.backfacing[geometry.source[img.fragments.triangle_buffer()[card]]].all()   # its back, all of it
    rays, eye = scene.camera.rays()
    ball = img.object_id == 0
    points = eye + img.depth[ball][:, None] * rays[ball]
    for light in scene.lights:
        cosine = np.einsum("ij,ij->i", light.position - points, img.normal[ball])
        assert (cosine < 0).mean() > 0.05 and (cosine > 0).mean() > 0.05           # lit and unlit sides seen


@pytest.mark.parametrize("mode", SHADING_MODES)
def test_the_glsl_model_agrees_with_the_raster(lit_peer, mode):
    scene, peer = lit_peer
    peer.time(mode)
    gl = peer.result(mode)
    img = raster.render(scene, shading=mode)
    result = compare(img, gl)
    print(f"{mode}: ids agree on {100 * result['id_agreement']:.3f} % of pixels, "
          f"mean relative radiance difference {result['radiance_difference']:.2e}")
    assert gl["rgb"].shape == img.rgb.shape and gl["ids"].shape == img.rgb.shape[:2]
    assert result["id_agreement"] >= MIN_ID_AGREEMENT
    assert result["radiance_difference"] <= MAX_RADIANCE_DIFFERENCE
    # Closer than the benchmark's gate: float32 rounding on both sides (measured about 2e-7).
    assert result["radiance_difference"] <= 2e-6
    assert result["agree"]
    assert set(np.unique(img.object_id)) == {-1, 0, 1, 2} and np.all(gl["rgb"][gl["ids"] < 0] == 0)


def test_compare_sees_a_wrong_image(lit_peer):
    scene, peer = lit_peer
    peer.time("phong")
    gl = peer.result("phong")
    img = raster.render(scene, shading="phong")
    darker = dict(gl, rgb=gl["rgb"] * np.float32(1 - 1e-3))
    assert not compare(img, darker)["agree"]
    assert compare(img, darker)["radiance_difference"] == pytest.approx(1e-3, rel=1e-3)
    shifted = dict(gl, ids=np.roll(gl["ids"], 1, axis=1))
    assert compare(img, shifted)["id_agreement"] < MIN_ID_AGREEMENT


def test_shaders_bake_the_light_count_into_the_loop():
    for mode in SHADING_MODES:
        vertex, fragment = shaders(mode, 3)
        for source in (vertex, fragment):
            assert "const int LIGHTS = 3;" in source and "i < LIGHTS" in source
            assert "uniform int" not in source


def test_the_peer_refuses_what_its_glsl_does_not_model():
    scene = lit_scene()
    geometry = raster.prepare(scene)
    assert supported(scene, geometry) is None
    directional = scene.replace(lights=[raster.DirectionalLight((0, -1, 0))])
    assert "point lights" in supported(directional, geometry)
    quadratic = scene.replace(lights=[raster.PointLight((0, 3, 0), attenuation=[1, 0, 1])])
    assert "1/d^2" in supported(quadratic, geometry)
    phong = scene.replace(objects=[o.with_material(raster.Material("p", specular="phong")) for o in scene.objects])
    assert "Blinn" in supported(phong, geometry)
    assert "black" in supported(scene.replace(background=(0.1, 0.1, 0.1)), geometry)
    near = scene.replace(camera=raster.Camera(eye=(0, 0.5, 1.5), target=(0, 0.5, 0), fov=90, size=(32, 32)))
    assert "near plane" in supported(near, raster.prepare(near))


def test_a_peer_that_cannot_start_leaves_a_note(tmp_path):
    with started_peer("bad", "raster.bench.frame:no_such_setup", {}, (8, 8), str(tmp_path), None) as (peer, note):
        assert peer is None
        if NO_MODERNGL:
            assert note.startswith("OpenGL peer unavailable") and "moderngl" in note
        elif not note.startswith("OpenGL peer unavailable"):          # the context works: the set-up fails
            assert note.startswith("OpenGL peer set-up failed") and "no_such_setup" in note
    with started_peer("off", "raster.bench.frame:gl_setup", {}, (8, 8), str(tmp_path), "not run") as (peer, note):
        assert peer is None and note == "not run"
    with pytest.raises(PeerError):
        GLPeer("bad", "raster.bench.frame:no_such_setup", {}, (8, 8), str(tmp_path))


# -- the table and the JSON ----------------------------------------------------------------------

FRAME_COLUMNS = ("workload", "size", "mode", "raster ms", "GL ms", "ratio", "paired", "ids agree", "radiance diff",
                 "peak MiB")


def test_run_bench_frame_prints_the_table_and_writes_json(tmp_path, monkeypatch):
    monkeypatch.setattr(timing, "WARM_UP_SECONDS", 0.0)             # three warm-up runs are enough here
    out = io.StringIO()
    path = tmp_path / "frame.json"
    assert run_bench(frame=True, repeats=2, use_gl=False, json_path=path, scale=1 / 16, out=out) == 0
    text = out.getvalue()
    header = next(line for line in text.splitlines() if line.startswith("workload"))
    assert all(column in header for column in FRAME_COLUMNS)
    assert "W2-lit phong: peak memory" in text and "frame-time exponent" in text and "not run (--no-gl)" in text
    result = json.loads(path.read_text())
    assert result["benchmark"] == "frame" and result["gl"] is None
    assert [(r["workload"], r["mode"]) for r in result["frames"]] == [(w, m) for w in FRAME_WORKLOADS
                                                                      for m in SHADING_MODES]
    for row in result["frames"]:
        assert len(row["times_s"]) == 2 and row["median_s"] == pytest.approx(np.median(row["times_s"]))
        assert row["peak_bytes"] > row["width"] * row["height"] * 12          # at least the RGB image
        assert "ratio" not in row and "id_agreement" not in row
    fit = result["exponent"]
    assert fit["sizes"] == [16, 32, 64, 128] and fit["pixels"] == [s * s for s in fit["sizes"]]
    assert len(fit["median_s"]) == 4 and all(len(t) == 2 for t in fit["times_s"])
    assert fit["exponent"] == pytest.approx(frame_exponent(fit["pixels"], fit["median_s"]))
    assert f"{fit['exponent']:.3f}" in text
    shadows = result["shadows"]
    assert shadows["methods"] == ["none", "map", "volume"] and shadows["ratio"][0] == 1.0
    assert all(len(t) == 2 for t in shadows["times_s"]) and "shadows (W1-lit, one point light" in text
    area = result["area"]
    assert area["samples"] == [1, 4, 16, 64] and area["per_sample_s"] > 0 and "ms per sample" in text


@pytest.mark.skipif(NO_MODERNGL, reason="moderngl is not installed (pip install 'raster[bench]')")
def test_run_bench_frame_times_the_peer_and_checks_the_images(tmp_path):
    path = tmp_path / "frame.json"
    out = io.StringIO()
    run_bench(workloads=["W1-lit"], frame=True, shading=["phong"], repeats=2, exponent=False, json_path=path,
              scale=1 / 8, out=out)
    result = json.loads(path.read_text())
    if result["gl"] is None and result["gl_note"].startswith("OpenGL peer unavailable"):
        pytest.skip(f"no OpenGL context here: {result['gl_note']}")
    assert "llvmpipe" in result["gl"]["renderer"] and result["exponent"] is None
    for row in result["frames"]:
        print(f"{row['mode']}: ids {row['id_agreement']:.5f}, radiance {row['radiance_difference']:.2e}")
        assert row["agree"] and row["gl_median_s"] > 0 and len(row["gl_times_s"]) == 2
        assert row["ratio"] == pytest.approx(row["median_s"] / row["gl_median_s"])
        assert row["paired_ratio"] == pytest.approx(np.median(np.divide(row["times_s"], row["gl_times_s"])))
        assert f"{row['ratio']:.2f}" in out.getvalue()
    assert "LP_NUM_THREADS=0" in out.getvalue()


def test_the_cli_runs_the_frame_bench_and_keeps_the_visibility_one(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(timing, "WARM_UP_SECONDS", 0.0)
    path = tmp_path / "frame.json"
    assert main(["bench", "--frame", "--workloads", "W1-lit", "--shading", "flat,phong", "--no-exponent",
                 "--no-shadows", "--repeats", "1", "--scale", "0.0625", "--no-gl", "--json", str(path)]) == 0
    result = json.loads(path.read_text())
    assert [r["mode"] for r in result["frames"]] == ["flat", "phong"] and result["exponent"] is None
    assert result["shadows"] is None and result["area"] is None
    assert main(["bench", "--workloads", "W1", "--repeats", "1", "--scale", "0.0625", "--no-gl"]) == 0
    assert "Z-buffer visibility" in capsys.readouterr().out
    for argv, message in ((["bench", "--shading", "flat"], "--frame only"),
                          (["bench", "--no-exponent"], "--frame only"),
                          (["bench", "--no-shadows"], "--frame only"),
                          (["bench", "--frame", "--methods", "scanline"], "visibility benchmark"),
                          (["bench", "--frame", "--workloads", "W1"], "W1-lit"),
                          (["bench", "--frame", "--shading", "toon"], "shading"),
                          (["bench", "--json", str(tmp_path / "none" / "x.json")], "does not exist")):
        assert main(argv) == 2
        assert message in capsys.readouterr().err


# -- memory and the exponent ------------------------------------------------------------------------


def test_peak_memory_counts_numpy_buffers_alive_at_the_peak():
    def two_arrays():
        a = np.ones(1_000_000)              # 8 MB
        b = np.ones(500_000)                # 4 MB more while a lives
        del a, b
        return np.ones(10)

    peak = peak_memory(two_arrays)
    print(f"peak {peak} bytes")
    assert 12_000_000 <= peak < 12_100_000


def test_peak_memory_works_while_tracemalloc_already_runs():
    import tracemalloc

    tracemalloc.start()
    try:
        kept = np.ones(2_000_000)
        assert 8_000_000 <= peak_memory(lambda: np.ones(1_000_000)) < 8_100_000
        assert tracemalloc.is_tracing()
        del kept
    finally:
        tracemalloc.stop()


def test_frame_exponent_fits_the_power_law_of_synthetic_times():
    pixels = np.array([256, 512, 1024, 2048]) ** 2
    assert frame_exponent(pixels, 3e-8 * pixels ** 1.0) == pytest.approx(1.0, abs=1e-12)
    assert frame_exponent(pixels, 2e-9 * pixels ** 1.25) == pytest.approx(1.25, abs=1e-12)
    # A fixed cost bends the curve below 1: 20 ms + 10 ns per pixel, fitted by hand below.
    t = 0.02 + 1e-8 * pixels
    x, y = np.log(pixels), np.log(t)
    slope = ((x - x.mean()) * (y - y.mean())).sum() / ((x - x.mean()) ** 2).sum()
    assert frame_exponent(pixels, t) == pytest.approx(slope, rel=1e-12) and slope < 0.9
    with pytest.raises(raster.SceneError, match="two or more"):
        frame_exponent([64, 64], [1.0, 2.0])
    with pytest.raises(raster.SceneError, match="positive"):
        frame_exponent([64, 128], [1.0, 0.0])


def test_lit_workloads_are_what_the_issue_describes():
    w1, w2 = build_workload("W1-lit"), build_workload("W2-lit", 1 / 4)
    assert w1.size == (512, 512) and w2.size == (256, 256)
    scene = w1.scene
    assert scene.objects[0].mesh.faces.shape[0] == 19_880 and len(scene.objects) == 2
    for obj in scene.objects:
        m = obj.material
        assert m.kd.tolist() == [0.6, 0.5, 0.4] and m.ks.tolist() == [0.3] * 3 and m.ns == 32
        assert m.specular == "blinn" and m.ka.tolist() == m.kd.tolist()
    assert [(l.position.tolist(), l.intensity.tolist(), l.attenuation) for l in scene.lights] == [
        ([2, 3, 4], [10] * 3, "inverse-square"), ([-2, 3, 1], [5] * 3, "inverse-square")]
    assert scene.ambient.tolist() == [0.05] * 3
    assert len(w1.geometry) == len(build_workload("W1").geometry)        # the same triangles as W1


def test_in_rounds_times_each_function_in_turn_after_warming_all(monkeypatch):
    monkeypatch.setattr(timing, "WARM_UP_SECONDS", 0.0)
    calls = []
    times = timing.in_rounds([lambda: calls.append("a"), lambda: calls.append("b")], 3)
    warm = timing.WARM_UP_RUNS
    assert calls == ["a"] * warm + ["b"] * warm + ["a", "b"] * 3
    assert [len(t) for t in times] == [3, 3] and all(s >= 0 for t in times for s in t)
