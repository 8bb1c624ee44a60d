"""Speed against accuracy: every method and option on one chart per scene.

For each scene, every configuration the planner can choose (:func:`raster.plan.candidates`:
each hidden-surface method, each shading mode, no shadows, shadow maps at several
resolutions and biases, shadow volumes, the A-buffer's anti-aliasing, area-light sample
counts) is rendered and timed, and so is Mitsuba at a ladder of sample counts
(:data:`LADDER`, its ``independent`` sampler: :func:`validation.truth.mitsuba_sampled`).
Each is a point: CPU seconds per frame (x) against its error to the truth (y), both on
log scales; the Pareto front (the points no other point beats in both) is drawn, and the
raster's own front (its configurations only: what the planner chooses among), and the
planner's own choice (:func:`raster.plan`, no target) is marked. Every number is measured in
the run that draws the chart (:mod:`validation.sweep`). In the local pool Mitsuba's tasks
run first, on every worker; then the raster's, one scene at a time (``RASTER_WORKERS``), a
scene's configurations timed together in rounds, so that what they are compared with
shares their conditions.

The truth is Mitsuba's converged pixel-area average with the textbook plugins and every
shadow ray honoured (:mod:`validation.truth`): the mean of two renders of
``TRUTH_K x TRUTH_K`` stratified samples per pixel with independent seeds, area lights
as their limit (``TRUTH_M x TRUTH_M`` light samples per camera sample). The two seeds'
difference on the same error measure is written beside the chart (``truth.json``): the
truth is trusted where it lies well below the errors it measures. An error below
:data:`RESOLVED` times that difference (the mean's own error is about half of it) is not
resolved by the truth: such a point is marked (``resolved`` false, drawn faint on the
chart's resolution line with a caret down), its error an upper bound of what it shows, not
a measurement. The error measure
is :func:`raster.plan.image_error`: ``error`` over the covered pixels, and apart
``error_edges`` (pixels near an id edge) and ``error_interior``.

Scenes with transparent materials are left out: the reference integrator sees the
nearest surface of a pixel ray only, so there is no truth to chart them against.

Outputs in ``out``: ``chart.json`` (a list of points, each ``{scene, renderer: "raster" |
"mitsuba", options: {hsr, shading, shadows, ...} or {spp}, label, seconds, wall_s,
error, error_edges, error_interior, resolved, peak_mib, predicted_s, planned}``),
``truth.json`` (per scene: the truth's settings, its seeds' agreement, the resolution, the
smallest error and the smallest resolved one, the points not resolved),
``<scene>.png`` and ``<scene>.svg`` (the charts) and ``index.html``.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from raster import Scene, SceneError, load_scene, validate
from raster.files import write_atomically
from raster.plan import at_width, candidates, image_error, plan, predicted_seconds
from raster.scene import is_transparent

from .sweep import REPEATS, Ladder, Raster, Truth, run_dask, run_local

#: Mitsuba's sample counts per pixel on the chart.
LADDER = (1, 4, 16, 64, 256)
#: The truth: TRUTH_K x TRUTH_K samples per pixel, TRUTH_M x TRUTH_M per area light per
#: camera sample, two seeds.
TRUTH_K, TRUTH_M, SEEDS = 32, 6, (1, 2)
#: Charts render each scene this many pixels wide (never wider than the scene says).
WIDTH = 160
#: A point is near the front when no point is faster and more accurate both by this share.
TOLERANCE = 0.1
#: An error is resolved by the truth when it is at least this many times the two seeds' difference.
RESOLVED = 5.0
#: Processes timing the raster's configurations in the local pool: one, so that no other task
#: shares the processor's caches and memory with a timed frame (beside a Mitsuba task a frame
#: was measured up to 1.6 times slower, beside another frame about 1.15 times).
RASTER_WORKERS = 1


def chart_scene(scene: Scene, width: int = WIDTH) -> Scene:
    """``scene`` at most ``width`` pixels wide, its aspect kept."""
    return at_width(scene, min(scene.camera.width, width))


def _scenes(scenes, width) -> tuple[list, dict]:
    """[(name, scene)] to chart and {name: why left out} from paths or (name, Scene) pairs."""
    chosen, skipped = [], {}
    for item in scenes:
        name, scene = (Path(item).stem, load_scene(item)) if isinstance(item, (str, Path)) else item
        if not isinstance(scene, Scene):
            raise SceneError(f"chart: expected scene files or (name, raster.Scene) pairs, got {item!r}")
        if is_transparent(scene):
            skipped[name] = ("transparent materials: Mitsuba's reference sees the nearest surface of each pixel ray "
                             "only, so there is no truth to chart against")
            continue
        chosen.append((name, chart_scene(scene, width)))
    return chosen, skipped


def pareto(points: list[dict]) -> list[dict]:
    """The points that no other point beats in both seconds and error, by seconds."""
    front, best = [], np.inf
    for p in sorted(points, key=lambda p: (p["seconds"], p["error"])):
        if p["error"] < best:
            front.append(p)
            best = p["error"]
    return front


def raster_points(points: list[dict]) -> list[dict]:
    """The raster's points: the configurations the planner chooses among."""
    return [p for p in points if p["renderer"] == "raster"]


def near_front(points: list[dict], point: dict, tolerance: float = TOLERANCE) -> bool:
    """Whether ``point`` is on the front of ``points`` or within ``tolerance`` of it in both
    time and error: no point is faster by that share and more accurate by that share."""
    scale = 1 + tolerance
    return not any(q["seconds"] * scale < point["seconds"] and q["error"] * scale < point["error"] for q in points)


def chart(scenes, out, *, width: int = WIDTH, truth_k: int = TRUTH_K, truth_m: int = TRUTH_M, ladder=LADDER,
          repeats: int = REPEATS, configs=None, workers: int | None = None, scheduler=None, cache_directory=None,
          progress: bool = True, figures: bool = True) -> dict:
    """Measure and draw the charts of ``scenes`` (scene files, or (name, raster.Scene) pairs)
    into the folder ``out`` (see the module docstring).

    configs : ``configs(scene) -> [raster.plan.Config]``, the raster points (default
        :func:`raster.plan.candidates`; the planner's choice is always added).
    workers : processes of the local pool for Mitsuba's tasks (default: this machine's
        processors); the raster's are timed in ``RASTER_WORKERS``.
    scheduler : the address of a Dask scheduler (or a ``distributed.Client``): run the
        sweep there instead of the local pool.
    Returns {"points", "truths", "skipped"}.
    """
    width = validate.number(width, "chart width", low=8, integer=True)
    truth_k = validate.number(truth_k, "chart truth_k", low=2, integer=True)
    truth_m = validate.number(truth_m, "chart truth_m", low=1, integer=True)
    ladder = [validate.number(spp, "chart ladder", low=1, integer=True) for spp in ladder]
    chosen, skipped = _scenes(scenes, width)
    if not chosen:
        raise SceneError("chart: no scene to chart" + (f" ({'; '.join(f'{k}: {v}' for k, v in skipped.items())})"
                                                       if skipped else ""))
    mitsuba_tasks, raster_tasks, planned = [], [], {}
    for name, scene in chosen:
        planned[name] = plan(scene).config
        raster_configs = list(configs(scene) if configs is not None else candidates(scene))
        if planned[name] not in raster_configs:
            raster_configs.append(planned[name])
        mitsuba_tasks += [Truth(name, scene, truth_k, truth_m, seed) for seed in SEEDS]
        mitsuba_tasks += [Ladder(name, scene, spp) for spp in ladder]
        raster_tasks.append(Raster(name, scene, tuple(raster_configs), repeats))
    tasks = mitsuba_tasks + raster_tasks
    if scheduler is not None:
        results = run_dask(tasks, scheduler, cache_directory, progress)
    else:
        # Mitsuba's tasks on every worker first; then the raster's, timed one scene at a time.
        results = run_local(mitsuba_tasks, workers, cache_directory, progress) + \
            run_local(raster_tasks, RASTER_WORKERS, cache_directory, progress)
    points, truths = _points(chosen, tasks, results, planned)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "chart.json", points)
    _write_json(out / "truth.json", {"truths": truths, "skipped": skipped})
    if figures:
        for name, _ in chosen:
            draw(name, [p for p in points if p["scene"] == name], out, truths[name]["resolution"])
        write_html(out, points, truths, skipped)
    return {"points": points, "truths": truths, "skipped": skipped}


def _points(chosen, tasks, results, planned) -> tuple[list, dict]:
    from .truth import mean_truth, truth_agreement

    scenes = dict(chosen)
    refs = {}
    for task, result in zip(tasks, results):
        if isinstance(task, Truth):
            refs.setdefault(task.name, []).append(result)
    truth = {name: mean_truth(*pair) for name, pair in refs.items()}
    points = []
    for task, result in zip(tasks, results):
        if isinstance(task, Truth):
            continue
        ref = truth[task.name]
        measured = zip(task.configs, result) if isinstance(task, Raster) else [(None, result)]
        for config, one in measured:
            point = {"scene": task.name}
            if config is not None:
                point.update(renderer="raster", options=config.as_dict(), label=config.label)
            else:
                point.update(renderer="mitsuba", options={"spp": task.spp}, label=f"mitsuba {task.spp} spp")
            point.update(seconds=one["seconds"], wall_s=one["wall_s"],
                         **image_error(one["rgb"], ref.rgb, ref.unshadowed, ref.object_id),
                         peak_mib=one["peak_mib"], repeats=one["repeats"])
            if config is not None:
                point.update(predicted_s=predicted_seconds(scenes[task.name], config),
                             planned=config == planned[task.name])
            else:
                point.update(predicted_s=None, planned=False)
            points.append(point)
    order = {name: k for k, (name, _) in enumerate(chosen)}
    points.sort(key=lambda p: (order[p["scene"]], p["renderer"] == "mitsuba"))      # per scene, as rendered
    truths = {}
    for name, (a, b) in refs.items():
        agreement = truth_agreement(a, b)
        resolution = RESOLVED * agreement["error"]
        mine = [p for p in points if p["scene"] == name]
        for p in mine:
            p["resolved"] = p["error"] >= resolution
        smallest = min(p["error"] for p in mine)
        truths[name] = {"settings": {k: a.settings[k] for k in ("spp", "emitter_samples", "variant")},
                        "seeds": list(SEEDS), "seed_agreement": agreement, "resolution": resolution,
                        "smallest_error": smallest, "ratio": smallest / max(agreement["error"], 1e-300),
                        "smallest_resolved": min((p["error"] for p in mine if p["resolved"]), default=None),
                        "unresolved": [p["label"] for p in mine if not p["resolved"]]}
    return points, truths


def _write_json(path, data):
    write_atomically(Path(path), lambda tmp: Path(tmp).write_text(json.dumps(data, indent=1) + "\n"), ".json")


# ----------------------------------------------------------------------------- figures and page


def _style(point):
    if point["renderer"] == "mitsuba":
        return "black", "s"
    colours = {"zbuffer": "tab:blue", "backface": "tab:cyan", "abuffer": "tab:red", "scanline": "tab:green",
               "warnock": "tab:purple"}
    markers = {"flat": "v", "gouraud": "D", "phong": "o"}
    o = point["options"]
    return colours.get(o["hsr"], "tab:gray"), markers.get(o["shading"], "o")


def draw(name: str, points: list[dict], out, resolution: float | None = None) -> list[Path]:
    """The chart of one scene as ``<name>.png`` and ``<name>.svg`` in ``out``. A point below the
    truth's ``resolution`` (an error) is drawn faint on the dotted line at it, with a caret
    down: its error is at most that, the truth cannot tell how much less."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def shown(error):
        return max(error, resolution or 1e-12)

    fig, ax = plt.subplots(figsize=(11, 7.5))
    for p in points:
        colour, marker = _style(p)
        hollow = p["renderer"] == "raster" and p["options"]["shadows"] == "none"
        resolved = p.get("resolved", True)
        ax.scatter(p["seconds"], shown(p["error"]), c="white" if hollow else colour, edgecolors=colour,
                   marker=marker, s=90 if p["planned"] else 26, zorder=3, linewidths=1.0,
                   alpha=1.0 if resolved else 0.3)
        if not resolved:
            ax.scatter(p["seconds"], shown(p["error"]), marker=7, s=30, c=colour, alpha=0.5, zorder=3)
        ax.annotate(p["label"], (p["seconds"], shown(p["error"])), fontsize=4.5, xytext=(3, 2),
                    textcoords="offset points", color="0.25")
    ladder = sorted((p for p in points if p["renderer"] == "mitsuba"), key=lambda p: p["seconds"])
    ax.plot([p["seconds"] for p in ladder], [shown(p["error"]) for p in ladder], color="black", lw=0.8, zorder=2,
            label="Mitsuba, independent sampler, 1 ... 256 spp")
    right = max(p["seconds"] for p in points) * 1.5
    if resolution is not None:
        ax.axhline(resolution, color="0.4", ls=":", lw=0.9, zorder=1,
                   label=f"the truth's resolution ({RESOLVED:g} x its seeds' difference); faint on it: below it")
    for subset, style, text in ((points, "-", "Pareto front"), (raster_points(points), "--", "the raster's own front")):
        front = pareto(subset)
        errors = [shown(p["error"]) for p in front]
        ax.step([p["seconds"] for p in front] + [right], errors + errors[-1:], where="post", color="tab:orange",
                ls=style, lw=1.2, zorder=1, label=text)
    for p in points:
        if p["planned"]:
            ax.scatter(p["seconds"], shown(p["error"]), marker="*", s=260, facecolors="none", edgecolors="gold",
                       linewidths=1.5, zorder=4, label=f"planner's choice: {p['label']}")
    for hsr, colour in (("zbuffer", "tab:blue"), ("abuffer", "tab:red"), ("scanline", "tab:green"),
                        ("warnock", "tab:purple"), ("backface", "tab:cyan")):
        if any(p["renderer"] == "raster" and p["options"]["hsr"] == hsr for p in points):
            ax.scatter([], [], c=colour, marker="o", s=20, label=hsr)
    for mode, marker in (("flat", "v"), ("gouraud", "D"), ("phong", "o")):
        ax.scatter([], [], c="0.5", marker=marker, s=20, label=f"{mode} (hollow: no shadows)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU seconds per frame (least of the timed runs)")
    ax.set_ylabel("error to the converged truth (mean relative, covered pixels)")
    ax.set_title(f"{name}: speed against accuracy")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    out = Path(out)
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    plt.close(fig)
    return paths


def _resolution_note(t) -> str:
    if not t["unresolved"]:
        return f"Every error is resolved (at least {RESOLVED:g} times the seeds' difference)."
    return (f"{len(t['unresolved'])} points lie below the truth's resolution ({t['resolution']:.2g}, {RESOLVED:g} "
            f"times the seeds' difference): their errors bound what they show, they do not measure it.")


def write_html(out, points, truths, skipped) -> Path:
    """``index.html``: per scene its chart, the truth's check and the points by time."""
    rows = []
    for name, t in truths.items():
        scene_points = sorted((p for p in points if p["scene"] == name), key=lambda p: p["seconds"])
        front = {id(p) for p in pareto(scene_points)}
        own = {id(p) for p in pareto(raster_points(scene_points))}
        agreement = t["seed_agreement"]["error"]
        rows.append(f"<h2>{html.escape(name)}</h2><img src='{html.escape(name)}.png' width='900'>"
                    f"<p>Truth: {t['settings']['spp']} spp, two seeds agree to {agreement:.2g}; the smallest error "
                    f"plotted is {t['smallest_error']:.2g} ({t['ratio']:.1f} times that). "
                    f"{_resolution_note(t)}</p>"
                    "<table><tr><th>point</th><th>CPU s</th><th>wall s</th><th>error</th><th>edges</th>"
                    "<th>interior</th><th>peak MiB</th><th></th></tr>")
        for p in scene_points:
            marks = " ".join(m for m, on in (("front", id(p) in front), ("raster front", id(p) in own),
                                             ("planned", p["planned"]), ("not resolved", not p["resolved"])) if on)
            peak = "" if p["peak_mib"] is None else f"{p['peak_mib']:.1f}"
            rows.append(f"<tr><td>{html.escape(p['label'])}</td><td>{p['seconds']:.4f}</td><td>{p['wall_s']:.4f}</td>"
                        f"<td>{p['error']:.3g}</td><td>{p['error_edges']:.3g}</td><td>{p['error_interior']:.3g}</td>"
                        f"<td>{peak}</td><td>{marks}</td></tr>")
        rows.append("</table>")
    left_out = "".join(f"<li>{html.escape(k)}: {html.escape(v)}</li>" for k, v in skipped.items())
    page = ("<!doctype html><meta charset='utf-8'><title>speed against accuracy</title>"
            "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}td,th{padding:1px 8px;font-size:12px}"
            "</style><h1>Speed against accuracy</h1><p>Each point: one configuration, its CPU seconds per frame "
            "against its mean relative error to Mitsuba's converged pixel-area average; chart.json has the numbers."
            f"</p>{''.join(rows)}" + (f"<h2>Left out</h2><ul>{left_out}</ul>" if left_out else ""))
    path = Path(out) / "index.html"
    write_atomically(path, lambda tmp: Path(tmp).write_text(page), ".html")
    return path
