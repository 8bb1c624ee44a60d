"""validation chart: the front and its tolerance by hand, a tiny sweep measured end to end
(and the same on a Dask cluster), and, slow, the shipped scenes' charts: the planner's
choices on the measured front, error targets met, Mitsuba's ladder falling as 1/sqrt(spp),
the truth checked by two seeds."""

import glob
import json
from pathlib import Path

import numpy as np
import pytest

import raster
import validation
from raster.plan import SAFETY, config, coplanar_pairs, image_error, plan, with_samples
from validation.chart import RESOLVED, chart, chart_scene, near_front, pareto, raster_points
from validation.cli import main
from validation.truth import mean_truth, truth

TIMING = {"seconds", "wall_s", "peak_mib", "repeats"}
POINT_KEYS = {"scene", "renderer", "options", "label", "seconds", "wall_s", "error", "error_edges", "error_interior",
              "edge_share", "resolved", "peak_mib", "predicted_s", "planned", "repeats"}
TINY = dict(width=32, truth_k=4, truth_m=1, ladder=(1, 4), progress=False)


def _point(seconds, error, label=""):
    return {"seconds": seconds, "error": error, "label": label}


def test_the_pareto_front_and_its_tolerance_by_hand():
    points = [_point(1, 10, "a"), _point(2, 5, "b"), _point(3, 6, "c"), _point(4, 1, "d"), _point(2.05, 5.2, "e"),
              _point(5, 1, "f")]
    assert [p["label"] for p in pareto(points)] == ["a", "b", "d"]
    for p in points:
        assert near_front(points, p) == (p["label"] in "abdef")     # e: within 10 % of b; f: d is not 10 % better
    assert not near_front(points, _point(2.3, 5.6))                 # b is faster and better by more than 10 %
    assert near_front(points, _point(2.3, 5.4))                     # better than b by less than 10 % in error


def _tiny_configs(scene):
    return [config("zbuffer", "flat", "none"), config("zbuffer", "phong", "volume"),
            config("abuffer", "phong", "volume")]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out, cache = tmp_path_factory.mktemp("tiny"), tmp_path_factory.mktemp("tiny-cache")
    result = chart(["scenes/shadow_box.toml", "scenes/transparent.toml"], out, configs=_tiny_configs, workers=1,
                   cache_directory=cache, **TINY)
    return out, cache, result


def test_a_tiny_sweep_measures_every_point_and_writes_every_output(tiny):
    out, cache, result = tiny
    points = json.loads((out / "chart.json").read_text())
    assert points == json.loads(json.dumps(result["points"]))
    assert {p["renderer"] for p in points} == {"raster", "mitsuba"}
    assert all(set(p) == POINT_KEYS and p["scene"] == "shadow_box" for p in points)
    assert [p["options"] for p in points if p["renderer"] == "mitsuba"] == [{"spp": 1}, {"spp": 4}]
    assert all(p["seconds"] > 0 and np.isfinite(p["error"]) and p["error"] > 0 for p in points)
    scene = chart_scene(raster.load_scene("scenes/shadow_box.toml"), 32)
    planned = [p for p in points if p["planned"]]
    assert len(planned) == 1 and planned[0]["options"] == plan(scene).config.as_dict()
    assert "transparent" in result["skipped"]
    for name in ("shadow_box.png", "shadow_box.svg", "index.html", "truth.json"):
        assert (out / name).stat().st_size > 0
    # the truth's resolution: RESOLVED times its seeds' difference, the points below it marked and listed
    t = json.loads((out / "truth.json").read_text())["truths"]["shadow_box"]
    assert t["resolution"] == pytest.approx(RESOLVED * t["seed_agreement"]["error"])
    assert all(p["resolved"] == (p["error"] >= t["resolution"]) for p in points)
    assert t["unresolved"] == [p["label"] for p in points if not p["resolved"]]
    # measured, not typed in: the planned point's error again, from its own render and the cached truths
    cached = validation.ReferenceCache(cache)
    ref = mean_truth(*(truth(scene, cached, 4, 1, seed) for seed in (1, 2)))
    assert cached.hits == 2
    rgb = plan(scene).render(scene).rgb
    assert planned[0]["error"] == pytest.approx(image_error(rgb, ref.rgb, ref.unshadowed, ref.object_id)["error"],
                                                rel=1e-12)


def test_the_dask_path_gives_the_same_chart_as_the_local_pool(tiny, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, _, local = tiny
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = chart(["scenes/shadow_box.toml", "scenes/transparent.toml"], tmp_path / "out", configs=_tiny_configs,
                       scheduler=cluster.scheduler_address, cache_directory=tmp_path / "cache", **TINY)
    strip = [[{k: v for k, v in p.items() if k not in TIMING} for p in r["points"]] for r in (local, remote)]
    assert strip[0] == strip[1]
    assert local["truths"] == remote["truths"] and local["skipped"] == remote["skipped"]


def test_the_truth_of_an_area_light_is_the_limit_of_its_samples(tmp_path):
    """The converged twin (Mitsuba's area emitter at L_e / pi under the textbook BSDF): the
    raster's n x n midpoint sum approaches it as n grows, away from edges (unshadowed, so
    that no shadow edge aliases inside the objects)."""
    scene = raster.load_scene("scenes/area.toml").with_size((40, 30))
    ref = truth(scene, validation.ReferenceCache(tmp_path), 4, 4, 1)
    interior = [image_error(raster.render(with_samples(scene, n)).rgb, ref.unshadowed, ref.unshadowed,
                            ref.object_id)["error_interior"] for n in (1, 4, 16)]
    print("interior error against the converged unshadowed truth at n = 1, 4, 16:", interior)
    assert interior[0] > interior[1] > interior[2]
    assert interior[2] < 0.05             # one sample per 40 x 30 pixel: the shading varies across it


def test_the_command_line_names_a_bad_ladder(tmp_path, capsys):
    assert main(["chart", "scenes/shadow_box.toml", "--out", str(tmp_path), "--ladder", "1,lots"]) == 2
    assert "chart --ladder: expected comma-separated sample counts" in capsys.readouterr().err


# ----------------------------------------------------------------------------- the shipped scenes (slow)

SCENES = sorted(glob.glob("scenes/*.toml"))
TARGETS = (0.3, 0.1, 0.03, 0.01)


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    out = tmp_path_factory.mktemp("chart")
    result = chart(SCENES, out, progress=False)
    return {p.stem: chart_scene(raster.load_scene(p)) for p in map(Path, SCENES)}, result


def _by_options(points, name):
    return {json.dumps(p["options"], sort_keys=True): p for p in points if p["scene"] == name}


@pytest.mark.slow
def test_the_planners_choice_is_on_the_measured_front_of_every_scene(shipped):
    """The exact plan within 10 % of the raster's own front on every scene: 20 of 20 in five
    sweeps in a row since a scene's configurations are timed together in one process
    (before, timed beside Mitsuba's renders and other frames, `area`'s exact plan measured
    67 to 104 ms, 59 ms alone, and fell off in three sweeps of five; `cyclic`'s, where
    aliasing along the thin sticks outweighs their shadows, in some runs)."""
    scenes, result = shipped
    off = []
    for name in result["truths"]:
        points = raster_points([p for p in result["points"] if p["scene"] == name])
        chosen = next(p for p in points if p["planned"])
        beaten = [p["label"] for p in points
                  if p["seconds"] * 1.1 < chosen["seconds"] and p["error"] * 1.1 < chosen["error"]]
        print(f"{name}: planned {chosen['label']} {chosen['seconds']:.4f} s, error {chosen['error']:.3g}; "
              f"beaten by {beaten or 'nothing'}; front: {', '.join(p['label'] for p in pareto(points))}")
        if not near_front(points, chosen):
            off.append(name)
    print("exact plans off the raster's front:", off)
    assert not off, off


@pytest.mark.slow
def test_error_targets_are_met_by_the_measured_error_and_lie_on_the_front(shipped):
    scenes, result = shipped
    cases, off_front = 0, []
    for name in result["truths"]:
        points = [p for p in result["points"] if p["scene"] == name]
        measured = _by_options(points, name)
        reachable = min(q["error"] for q in raster_points(points))
        for target in TARGETS:
            p = plan(scenes[name], max_error=target)
            point = measured[json.dumps(p.config.as_dict(), sort_keys=True)]
            print(f"{name} max_error {target}: {point['label']}, predicted {p.predicted_error:.3g}, "
                  f"measured {point['error']:.3g}, {point['seconds']:.4f} s")
            if reachable <= target or p.predicted_error * SAFETY <= target:
                assert point["error"] <= target, (name, target)
            cases += 1
            if not near_front(raster_points(points), point):
                off_front.append((name, target, point["label"]))
    print(f"off the raster's front (beyond 10 %): {len(off_front)} of {cases}: {off_front}")
    assert not off_front                       # 0 of 80 in five sweeps in a row


@pytest.mark.slow
def test_mitsubas_ladder_falls_as_one_over_the_square_root_of_the_samples(shipped):
    _, result = shipped
    for name in result["truths"]:
        ladder = sorted((p for p in result["points"] if p["scene"] == name and p["renderer"] == "mitsuba"),
                        key=lambda p: p["options"]["spp"])
        spp = np.array([p["options"]["spp"] for p in ladder], dtype=float)
        error = np.array([p["error"] for p in ladder])
        slope = np.polyfit(np.log(spp), np.log(error), 1)[0]
        print(f"{name}: ladder slope {slope:.3f} ({', '.join(f'{e:.3g}' for e in error)})")
        assert -0.6 <= slope <= -0.4, name


@pytest.mark.slow
def test_the_truth_agrees_between_two_seeds_well_below_the_errors_it_measures(shipped):
    """Mitsuba's ladder and every one-sample raster configuration lie at least five times
    above the two seeds' difference; the A-buffer's best points come near it on some scenes
    (printed): there the truth's own noise bounds what they show. Scenes with coplanar
    overlaps are left out of the ladder's check: at a depth tie Mitsuba's own choice changes
    from sample to sample, so its average converges slowly there (the ratio is printed)."""
    scenes, result = shipped
    for name, t in result["truths"].items():
        agreement = t["seed_agreement"]["error"]
        points = [p for p in result["points"] if p["scene"] == name]
        ladder = min(p["error"] for p in points if p["renderer"] == "mitsuba")
        one = min(p["error"] for p in raster_points(points) if p["options"]["hsr"] != "abuffer")
        best = min(p["error"] for p in raster_points(points))
        print(f"{name}: seeds agree to {agreement:.3g}; ladder's least error {ladder / agreement:.1f} times that, "
              f"one sample's {one / agreement:.1f}, the best raster point's {best / agreement:.1f}")
        assert one >= 5 * agreement, name
        if not coplanar_pairs(scenes[name]):
            assert ladder >= 5 * agreement, name
