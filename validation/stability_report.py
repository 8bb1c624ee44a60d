"""The stability report: one folder with ``index.html``, a PNG figure per case and
``stability.json``, readable offline.

:func:`write_report` takes the :class:`validation.stability.Case` list that
:func:`validation.stability.measure` returns. Each case's figure is drawn by the function
of the same name in :data:`FIGURES` (matplotlib, Agg); images are sRGB previews of the
linear radiance (``raster.output.preview``), exposure 0 unless a caption says otherwise.
``stability.json`` holds every case's title, scene, test, explanation, summary and numbers.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from raster import SceneError
from raster.files import write_atomically
from raster.output.preview import to_srgb8

#: A colour per object id (cycled); background black.
PALETTE = np.array([[0.85, 0.3, 0.2], [0.2, 0.45, 0.85], [0.95, 0.75, 0.2], [0.3, 0.7, 0.35], [0.6, 0.35, 0.75],
                    [0.2, 0.75, 0.8], [0.9, 0.5, 0.7], [0.55, 0.55, 0.5]])


def ids_to_rgb(ids) -> np.ndarray:
    """An (H, W) id image (-1 = none) as display RGB, one palette colour per id."""
    rgb = PALETTE[np.maximum(ids, 0) % len(PALETTE)]
    rgb[ids < 0] = 0.0
    return rgb


def show(ax, image, title, linear=True, exposure=0.0):
    """An image on an axis without ticks: linear radiance as its sRGB preview, else display RGB."""
    ax.imshow(to_srgb8(image, exposure) if linear else np.clip(image, 0, 1), interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def mask_over(image, mask, colour=(1.0, 0.0, 0.0)) -> np.ndarray:
    """A linear image's sRGB preview (as display RGB in [0, 1]) with ``mask`` painted in ``colour``."""
    out = to_srgb8(image) / 255.0
    out[mask] = colour
    return out


def render_times(ax, x, rows, series, xlabel, log=False):
    """Whole-render times in ms (fastest of the runs) of ``series`` ({label: key of rows}) against ``x``."""
    plot = ax.loglog if log else ax.plot
    for (label, key), style in zip(series.items(), ("o-", "s-")):
        plot(x, [1e3 * r[key] for r in rows], style, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("whole render (ms, fastest run)")
    ax.legend(fontsize=7)


def coplanar(fig, case):
    d = case.data
    names = list(d["winners"])
    tie = d["ties"]["facing"] | d["ties"]["slanted"]
    grid = fig.add_gridspec(2, 6)
    for k, name in enumerate(names):
        rgb = ids_to_rgb(d["winners"][name])
        rgb[tie] = 0.55 * rgb[tie] + 0.45               # tie pixels lighter
        show(fig.add_subplot(grid[0, k]), rgb, f"{name} (ties lighter)", linear=False)
    rows, cols = np.nonzero(d["ties"]["slanted"])
    zoom = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    for k, name in enumerate(("zbuffer", "scanline", "mitsuba")):
        show(fig.add_subplot(grid[1, k]), ids_to_rgb(d["winners"][name])[zoom], f"{name}: slanted ties, zoomed",
             linear=False)
    ax = fig.add_subplot(grid[1, 3:])
    pairs = list(d["ties"])
    width = 0.8 / len(pairs)
    for k, pair in enumerate(pairs):
        share = [case.numbers["methods"][n]["first_wins"][pair] for n in names]
        ax.bar(np.arange(len(names)) + k * width, share, width, label=f"{pair} pair "
               f"({case.numbers['tie_pixels'][pair]} tie pixels)")
    ax.set_xticks(np.arange(len(names)) + width / 2, names, fontsize=8)
    ax.set_ylabel("share of tie pixels won by the first object", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)


def interpenetrating(fig, case):
    d = case.data
    axes = fig.subplots(1, 3)
    show(axes[0], d["zbuffer"], "Z-buffer (exact)")
    show(axes[1], d["plain"], "scan line, split_intersections=False")
    show(axes[2], mask_over(d["plain"], d["wrong"]), f"wrong pixels: {case.numbers['wrong_pixels_plain']}",
         linear=False)


def slivers(fig, case):
    from matplotlib.colors import LogNorm

    d = case.data
    axes = fig.subplots(1, 3)
    show(axes[0], d["rgb"], "A-buffer, Phong")
    im = axes[1].imshow(np.where(d["fragments"] > 0, d["fragments"], np.nan), norm=LogNorm(), cmap="viridis",
                        interpolation="nearest")
    axes[1].set_title("A-buffer fragments per pixel", fontsize=9)
    fig.colorbar(im, ax=axes[1], shrink=0.7)
    error = d["coverage_error"]
    floor = 1e-17
    im = axes[2].imshow(np.maximum(error, floor), norm=LogNorm(vmin=floor, vmax=max(np.nanmax(error), 1e-16)),
                        cmap="magma", interpolation="nearest")
    axes[2].set_title(f"|sum of coverage - 1| inside (max {case.numbers['interior_coverage_max_error']:.1e})",
                      fontsize=9)
    fig.colorbar(im, ax=axes[2], shrink=0.7)
    for ax in axes[1:]:
        ax.set_xticks([])
        ax.set_yticks([])


def near_plane(fig, case):
    from matplotlib.colors import LogNorm

    rows = case.data["sweep"]
    near = [r["near"] for r in rows]
    axes = fig.subplots(1, 3)
    show(axes[0], case.data["rgb"], f"near plane {case.numbers['scene_near']}")
    for key, label in (("depth_max_relative_error", "depth, all floor pixels"),
                       ("radiance_max_relative_error", "radiance, all floor pixels"),
                       ("cut_depth_max_relative_error", "depth, just past the cut")):
        values = np.array([r[key] for r in rows], dtype=float)
        ok = values > 0
        axes[1].loglog(np.array(near)[ok], values[ok], "o-", label=label)
    axes[1].axhline(np.finfo(np.float32).eps, color="grey", lw=0.8, ls=":", label="float32 epsilon")
    axes[1].set_xlabel("camera near plane")
    axes[1].set_ylabel("largest relative error vs closed form")
    axes[1].legend(fontsize=7)
    error = case.data["depth_error"]
    im = axes[2].imshow(error, norm=LogNorm(vmin=max(np.nanmin(error), 1e-9), vmax=np.nanmax(error)), cmap="magma",
                        interpolation="nearest")
    axes[2].set_title(f"floor depth relative error, near plane {near[0]:g}", fontsize=9)
    axes[2].set_xticks([])
    axes[2].set_yticks([])
    fig.colorbar(im, ax=axes[2], shrink=0.7)


def near_light(fig, case):
    axes = fig.subplots(1, 2)
    show(axes[0], case.data["rgb"], "near_light.toml (exposure -2)", exposure=-2.0)
    ax = axes[1]
    for (label, rows), colour in zip(case.data["sweep"].items(), ("C0", "C1")):
        h = np.array([r["height"] for r in rows])
        ax.loglog(h, [r["peak"] for r in rows], "o", color=colour, ms=4, label=f"{label}: raster")
        ax.loglog(h, [r["clamped_closed_form"] for r in rows], "-", color=colour, lw=1,
                  label=f"{label}: closed form (with the clamp)")
        if label == "inverse-square":
            ax.loglog(h, [r["closed_form"] for r in rows], ":", color=colour, lw=1, label="k_d I / h^2 unclamped")
        warned = [r["height"] for r in rows if "NearLightWarning" in r["warnings"]]
        if warned:
            ax.axvspan(min(warned), max(warned), color="0.9", zorder=0)
    ax.axhline(float(np.finfo(np.float32).max), color="grey", lw=0.8, ls="--", label="largest float32")
    ax.invert_xaxis()
    ax.set_xlabel("height of the light above the floor (the middle pixel's foot)")
    ax.set_ylabel("peak radiance (red channel, ambient removed)")
    ax.set_title("grey: NearLightWarning, 1/d^2 clamped", fontsize=9)
    ax.legend(fontsize=7)


def shadow_bias(fig, case):
    d = case.data
    names = list(d["bare"])
    grid = fig.add_gridspec(2, 3)
    for k, name in enumerate(names):
        show(fig.add_subplot(grid[k, 0]), d["bare"][name], f"{name}: no bias")
    ax = fig.add_subplot(grid[:, 1])
    for name, colour in zip(names, ("C0", "C1")):
        rows = d["numbers"][name]["bias"]
        scale = np.array([r["scale"] for r in rows])
        x = np.where(scale > 0, scale, scale[scale > 0].min() / 2)
        ax.loglog(x, [max(r["false"], 0.5) for r in rows], "o-", color=colour, label=f"{name}: false (acne)")
        ax.loglog(x, [max(r["missed"], 0.5) for r in rows], "s--", color=colour, label=f"{name}: missed "
                  "(peter-panning)")
        ax.loglog(x, [max(r["biased"], 0.5) for r in rows], ":", color=colour, lw=1, label=f"{name}: taps the "
                  "bias decided")
    ax.axvline(1.0, color="grey", lw=0.8)
    ax.set_xlabel("bias, in multiples of the defaults (0 at the left edge)")
    ax.set_ylabel("pixels (0 drawn at 0.5)")
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    ax = fig.add_subplot(grid[:, 2])
    for name in names:
        rows = d["numbers"][name]["resolution"]
        ax.semilogx([r["map_resolution"] for r in rows], [100 * r["agreement"] for r in rows], "o-", label=name)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("map resolution (texels per side)")
    ax.set_ylabel("agreement with Mitsuba's shadow rays (%)")
    ax.legend(fontsize=7)


def gouraud(fig, case):
    d = case.data
    grid = fig.add_gridspec(3, 3)
    for k, mode in enumerate(d["rgb"]):
        ax = fig.add_subplot(grid[0, k])
        show(ax, d["rgb"][mode], mode)
        ax.axhline(d["row"] + 0.5, color="w", lw=0.5)
        ax.axhline(d["band_row"] + 0.5, color="c", lw=0.5)
    ax = fig.add_subplot(grid[1, :])
    xs = np.arange(len(d["floor_row"]))
    for mode, values in d["highlight"].items():
        ax.plot(xs[d["floor_row"]], values[d["floor_row"]], ".-", ms=2, lw=1, label=mode)
    ax.set_xlabel(f"column along row {d['row']} (white line), floor pixels")
    ax.set_ylabel("radiance (mean RGB)")
    ax.legend(fontsize=7)
    ax = fig.add_subplot(grid[2, :2])
    slope = fig.add_subplot(grid[2, 2])
    theta = np.degrees(d["theta"])
    same = d["face"][1:] == d["face"][:-1]
    middle = 0.5 * (theta[1:] + theta[:-1])
    for mode, values in d["values"].items():
        ax.plot(theta, values, ".-", ms=2, lw=1, label=mode)
        s = np.diff(values) / np.radians(np.diff(theta))
        slope.plot(middle[same], s[same], ".", ms=3, label=mode)
    for a in (ax, slope):
        for edge in np.degrees(d["edges"]):
            a.axvline(edge, color="grey", lw=0.6, ls="--")
        a.set_xlabel(f"angle around the column (degrees), row {d['band_row']} (cyan line)")
    ax.set_ylabel("radiance (mean RGB)")
    slope.set_ylabel("slope d radiance / d angle")
    ax.legend(fontsize=7)


def depth_complexity(fig, case):
    rows = case.data["sweep"]
    axes = fig.subplots(1, 3)
    im = axes[0].imshow(case.data["per_pixel"], cmap="viridis", interpolation="nearest")
    axes[0].set_title("deep_overlap.toml: fragments per pixel", fontsize=9)
    axes[0].set_xticks([])
    axes[0].set_yticks([])
    fig.colorbar(im, ax=axes[0], shrink=0.7)
    layers = [r["layers"] for r in rows]
    axes[1].plot(layers, [r["per_pixel_mean"] for r in rows], "o-", label="mean")
    axes[1].plot(layers, [r["per_pixel_max"] for r in rows], "s-", label="largest")
    axes[1].set_xlabel("panes")
    axes[1].set_ylabel("A-buffer fragments per pixel")
    axes[1].legend(fontsize=7)
    render_times(axes[2], layers, rows, {"A-buffer": "abuffer_seconds", "Z-buffer": "zbuffer_seconds"}, "panes")


def warnock_depth(fig, case):
    from raster.hsr.warnock import ENDINGS

    rows = case.data["sweep"]
    axes = fig.subplots(1, 3)
    for r in rows:
        axes[0].semilogy(r["areas_per_level"], "o-", ms=3, label=f"{r['size'][0]}x{r['size'][1]}")
    axes[0].set_xlabel("subdivision level (0 = the whole image)")
    axes[0].set_ylabel("areas classified")
    axes[0].legend(fontsize=7)
    labels = [f"{r['size'][0]}x{r['size'][1]}" for r in rows]
    bottom = np.zeros(len(rows))
    for ending in ENDINGS:
        values = np.array([r["endings"][ending] for r in rows], dtype=float)
        axes[1].bar(labels, values, bottom=bottom, label=ending)
        bottom += values
    axes[1].set_yscale("log")
    axes[1].set_ylabel("areas by how they ended ('pixel': pixels resolved by depth)")
    axes[1].legend(fontsize=7)
    axes[1].tick_params(axis="x", labelsize=7)
    render_times(axes[2], [r["size"][0] * r["size"][1] for r in rows], rows,
                 {"Warnock": "warnock_seconds", "Z-buffer": "zbuffer_seconds"}, "pixels", log=True)


def backface_nonconvex(fig, case):
    d = case.data
    axes = fig.subplots(1, 3)
    show(axes[0], d["rgb"], "Z-buffer (exact)")
    show(axes[1], ids_to_rgb(d["polygon"]), "back faces culled, no depth test (a colour per face)", linear=False)
    show(axes[2], mask_over(d["rgb"], d["wrong"]), f"wrong face: {case.numbers['wrong_pixels_without_depth_test']} "
         "pixels", linear=False)


def inside_closed(fig, case):
    d = case.data
    axes = fig.subplots(2, 2)
    show(axes[0, 0], d["rgb"], "raster (every method)")
    show(axes[0, 1], d["mitsuba"], "Mitsuba, textbook plugins")
    show(axes[1, 0], ids_to_rgb(d["ids"]), "raster object ids (black: background)", linear=False)
    show(axes[1, 1], ids_to_rgb(d["mitsuba_ids"]), "Mitsuba object ids", linear=False)


def far_from_origin(fig, case):
    rows = case.data["sweep"]
    offset = np.array([r["offset"] for r in rows])
    axes = fig.subplots(1, 2)
    show(axes[0], case.data["rgb"], f"moved {offset[-1]:g} from the origin")
    for key, label in (("depth_max_relative_error", "depth"), ("radiance_max_relative_error", "radiance")):
        values = np.array([r[key] for r in rows], dtype=float)
        axes[1].loglog(np.maximum(offset, 1.0), np.maximum(values, 1e-12), "o-", label=label)
    axes[1].axhline(np.finfo(np.float32).eps, color="grey", lw=0.8, ls=":", label="float32 epsilon")
    changed = sum(r["shadow_map_pixels_changed"] + r["shadow_volume_pixels_changed"] for r in rows)
    axes[1].set_title(f"shadow pixels that change, maps and volumes: {changed}", fontsize=9)
    axes[1].set_xlabel("distance moved from the origin (0 drawn at 1)")
    axes[1].set_ylabel("largest relative error vs closed form")
    axes[1].legend(fontsize=7)


FIGURES = {f.__name__: f for f in (coplanar, interpenetrating, slivers, near_plane, near_light, shadow_bias, gouraud,
                                    depth_complexity, warnock_depth, backface_nonconvex, inside_closed,
                                    far_from_origin)}
#: Figure sizes in inches (width, height) where the default does not fit.
SIZES = {"coplanar": (14, 7), "gouraud": (13, 10), "shadow_bias": (14, 6), "inside_closed": (9, 7)}


def draw(case, path) -> Path:
    """Write the figure of ``case`` to ``path`` (PNG) atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=SIZES.get(case.key, (14, 4.5)))
    try:
        FIGURES[case.key](fig, case)
        fig.tight_layout()
        return write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"), ".png")
    finally:
        plt.close(fig)


def _json(value):
    """``value`` with NumPy scalars made plain, for json."""
    if isinstance(value, dict):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _rows(numbers, prefix=""):
    """(key path, value) rows of a nested dictionary, lists of dictionaries by index."""
    for key, value in numbers.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _rows(value, f"{name}.")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for k, item in enumerate(value):
                yield from _rows(item, f"{name}[{k}].")
        else:
            yield name, value


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def write_report(cases, directory, *, variant: str | None = None, quick: bool = False) -> Path:
    """Write the stability report of ``cases`` into ``directory`` (created); returns index.html."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(f"{directory}: cannot create the report folder ({exc.strerror})") from None
    sections, index, record = [], [], {"variant": variant, "quick": quick, "cases": {}}
    for case in cases:
        figure = f"{case.key}.png"
        draw(case, directory / figure)
        record["cases"][case.key] = {"title": case.title, "scene": case.scene, "test": case.test,
                                     "explains": case.explains, "summary": case.summary, "figure": figure,
                                     "numbers": _json(case.numbers)}
        rows = "\n".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(_format(v))}</td></tr>"
                         for k, v in _rows(_json(case.numbers)))
        index.append(f'<li><a href="#{case.key}">{html.escape(case.title)}</a></li>')
        sections.append(f"""<section id="{case.key}">
<h2>{html.escape(case.title)}</h2>
<p><b>Scene:</b> {html.escape(case.scene)}. <b>Test:</b> <code>{html.escape(case.test)}</code>.</p>
<p><b>How the renderer says so:</b> {html.escape(case.explains)}.</p>
<figure><img src="{figure}" alt="{html.escape(case.title)}">
<figcaption>{html.escape(case.summary)}</figcaption></figure>
<details><summary>numbers</summary><table>
{rows}
</table></details>
</section>""")
    write_atomically(directory / "stability.json",
                     lambda tmp: Path(tmp).write_text(json.dumps(record, indent=1), encoding="utf-8"), ".json")
    size = "small images (quick)" if quick else "report sizes"
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>raster: where the methods fail</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; max-width: 75em; }}
figure {{ margin: 0.5em 0; }} figure img {{ max-width: 100%; border: 1px solid #ccc; }}
figcaption {{ font-size: 0.9em; }}
table {{ border-collapse: collapse; font-size: 0.85em; }}
th, td {{ border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; }}
</style></head>
<body>
<h1>raster: where the methods fail, measured</h1>
<p>Each case renders a scene made to break a method, measures the failure against a closed form, a second
method or Mitsuba 3 ({html.escape(str(variant))}), and names how the renderer explains it. Rendered at
{size}; every number is also in <a href="stability.json">stability.json</a>.</p>
<ol>
{chr(10).join(index)}
</ol>
{chr(10).join(sections)}
</body></html>
"""
    return write_atomically(directory / "index.html", lambda tmp: Path(tmp).write_text(page, encoding="utf-8"),
                            ".html")
