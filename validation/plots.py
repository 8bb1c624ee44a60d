"""The report's falloff figure (matplotlib's Agg, without pyplot).

One column per light, two panels: above, the light's radiance alone (mean RGB) along
each of its profile lines, against the pixel coordinate along the line: the raster
(line), Mitsuba (black dots) and the closed form (black dashes); below, the relative errors on
a log scale, raster against Mitsuba (dots) and against the closed form (crosses), with
both thresholds as horizontal lines. Each profile has the colour its line is drawn in
on the report's image. A few axes for the whole figure keep it fast (matplotlib's cost
is per axes and per text, not per point).
"""

from __future__ import annotations

import numpy as np

from raster.files import write_atomically

from .metrics import relative_error

FLOOR = 1e-12       # relative errors below it (exact zeros) are drawn on it


def falloff_figure(path, profiles, thresholds: dict, colours):
    """Write the falloff figure of ``profiles`` (:class:`validation.metrics.Profile`) as a
    PNG at ``path``, atomically; ``colours`` (n, 3) uint8 are the profiles' colours.
    Returns the matplotlib ``Figure``."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    lights = sorted({p.light for p in profiles})
    width, height = max(5.6, 3.6 * len(lights)), 5.2
    columns = 4 if width > 7 else 3
    legend_rows = -(-7 // columns)
    fig = Figure(figsize=(width, height), dpi=90)
    axes = fig.subplots(2, len(lights), squeeze=False, sharex="col", gridspec_kw={"height_ratios": [3, 2]})
    fig.subplots_adjust(left=0.6 / width, right=1 - 0.1 / width, bottom=0.5 / height,
                        top=1 - (0.3 + 0.15 * legend_rows) / height, hspace=0.08, wspace=0.25)
    for column, light in enumerate(lights):
        ax, err_ax = axes[0, column], axes[1, column]
        for k, p in enumerate(profiles):
            if p.light != light:
                continue
            colour = colours[k] / 255
            x = p.pixels[:, 0 if p.axis == "row" else 1] + 0.5
            gaps = np.flatnonzero(np.diff(x) > 1) + 1          # break the raster's line where the patch is hidden
            ax.plot(np.insert(x, gaps, np.nan), np.insert(p.raster.mean(axis=1), gaps, np.nan), "-", color=colour,
                    lw=1.5)
            ax.plot(x, p.mitsuba.mean(axis=1), ".", color="k", ms=2, mec="none")
            ax.plot(x, p.closed_form.mean(axis=1), "--", color="k", lw=0.6)
            err_ax.plot(x, np.maximum(relative_error(p.raster, p.mitsuba), FLOOR), ".", color=colour, ms=2.5,
                        mec="none")
            err_ax.plot(x, np.maximum(relative_error(p.raster, p.closed_form), FLOOR), "x", color=colour, ms=2.5,
                        mew=0.6)
        err_ax.set_yscale("log")
        for rule, style in (("falloff_vs_mitsuba", "-"), ("falloff_vs_closed_form", "-.")):
            err_ax.axhline(thresholds[rule], color="0.3", ls=style, lw=0.9)
        err_ax.set_ylim(FLOOR / 3, 1.0)
        err_ax.set_yticks([1e-12, 1e-9, 1e-6, 1e-3])
        ax.set_title(f"light {light}", fontsize=9)
        err_ax.set_xlabel("pixel along the line (x for rows, y for columns)", fontsize=7)
        for a in (ax, err_ax):
            a.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("radiance (mean RGB)", fontsize=7)
    axes[1, 0].set_ylabel("relative error", fontsize=7)
    grey = "0.3"
    handles = [Line2D([], [], color=grey, lw=1.5), Line2D([], [], color="k", marker=".", ls=""),
               Line2D([], [], color="k", ls="--", lw=0.6), Line2D([], [], color=grey, marker=".", ls=""),
               Line2D([], [], color=grey, marker="x", ls="", mew=0.6), Line2D([], [], color=grey, ls="-", lw=0.9),
               Line2D([], [], color=grey, ls="-.", lw=0.9)]
    labels = ["raster", "Mitsuba", "closed form", "error vs Mitsuba", "error vs closed form",
              f"threshold vs Mitsuba {thresholds['falloff_vs_mitsuba']:g}",
              f"threshold vs closed form {thresholds['falloff_vs_closed_form']:g}"]
    fig.legend(handles, labels, loc="upper center", ncol=columns, fontsize=7, frameon=False)
    write_atomically(path, lambda tmp: fig.savefig(tmp, format="png"), ".png")
    return fig
