"""The comparison report: one folder with ``index.html``, its PNG images and the falloff plot.

Images: the raster, the Mitsuba textbook reference it is compared with (unshadowed, or
with shadow rays when the raster draws shadows) and, for an unshadowed raster, the
reference with shadow rays too, as sRGB previews (``raster.preview``); the signed
difference raster - Mitsuba (mean over RGB) as a blue-white-red colour map scaled to its
largest magnitude; the visibility map (grey = same object, yellow = edge tie, blue = depth
tie, red = error, black = background in both). When the raster draws shadows, per light
its shadow mask beside Mitsuba's (grey = 1 - blocked fraction: white lit, black blocked;
blue-grey = background) and their difference (:data:`SHADOW_COLOURS` by the classes of
:data:`validation.metrics.SHADOW_KINDS`). The falloff plot (matplotlib, Agg) shows each
profile's radiance along its image line (titles give the ranges of distance from the
light and angle of incidence): raster, Mitsuba and the closed form, and their relative
errors.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from raster import SceneError
from raster.files import write_atomically
from raster import write_png

from .metrics import SHADOW_KINDS, relative_error

VISIBILITY_COLOURS = np.array([[0.35, 0.35, 0.35], [1.0, 0.85, 0.0], [0.1, 0.35, 1.0], [1.0, 0.0, 0.0]])
#: Per class of the shadow comparison (``SHADOW_KINDS``): not compared dark grey, lit in
#: both light grey, in shadow in both mid grey, false / missed shadow boundary ties yellow /
#: cyan, false / missed shadow errors red / blue.
SHADOW_COLOURS = np.array([[0.12, 0.12, 0.12], [0.85, 0.85, 0.85], [0.45, 0.45, 0.45], [1.0, 0.85, 0.0],
                           [0.0, 0.85, 0.85], [1.0, 0.0, 0.0], [0.1, 0.25, 1.0]])
BACKGROUND_COLOUR = np.array([0.25, 0.3, 0.4])


def _display_to_linear(rgb8_like):
    """Display-referred (sRGB-encoded) colours in [0, 1] to linear, so write_png re-encodes them."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    return colour.cctf_decoding(np.clip(rgb8_like, 0.0, 1.0), function="sRGB")


def difference_map(diff, mask) -> tuple[np.ndarray, float]:
    """Signed difference (H, W, 3) to a colour map (display RGB) and its scale: the largest
    |mean RGB| where ``mask`` holds (pixels showing the same triangle); others are clipped."""
    from matplotlib import colormaps

    signed = np.mean(diff, axis=-1)
    scale = float(np.max(np.abs(signed[mask]))) if np.any(mask) else 0.0
    norm = np.clip(0.5 + 0.5 * signed / (scale if scale > 0 else 1.0), 0.0, 1.0)
    return colormaps["RdBu_r"](norm)[..., :3], scale


def visibility_map(kind, raster_ids, reference_ids) -> np.ndarray:
    """The visibility classes (see the module docstring) as display RGB."""
    rgb = VISIBILITY_COLOURS[kind]
    rgb[(kind == 0) & (raster_ids < 0) & (reference_ids < 0)] = 0.0
    return rgb


def shadow_mask(fraction, covered) -> np.ndarray:
    """A blocked fraction (H, W) as display RGB: grey 1 - fraction, background blue-grey."""
    rgb = np.repeat(1.0 - np.clip(fraction, 0.0, 1.0)[..., None], 3, axis=-1)
    rgb[~covered] = BACKGROUND_COLOUR
    return rgb


def shadow_images(c) -> list:
    """(file, caption, display RGB) of each light's raster and Mitsuba shadow masks and their
    difference, for a comparison whose raster draws shadows."""
    legend = ", ".join(f"{name} {kind}" for name, kind in zip(
        ("dark grey", "light grey", "mid grey", "yellow", "cyan", "red", "blue"), SHADOW_KINDS))
    images = []
    for s in c.shadows:
        if not s["available"]:
            continue
        i = s["light"]
        images += [
            (f"shadow_raster_{i}.png", f"light {i}: raster shadow ({c.options['shadows']}), white lit, black blocked",
             shadow_mask(c.raster.shadow[..., i], c.raster.object_id >= 0)),
            (f"shadow_mitsuba_{i}.png", f"light {i}: Mitsuba shadow rays", shadow_mask(c.reference.shadow[..., i],
                                                                                    c.reference.object_id >= 0)),
            (f"shadow_difference_{i}.png", f"light {i}: shadow difference on light-facing points: {legend}",
             SHADOW_COLOURS[s["kind"]]),
        ]
    return images


def falloff_plot(path, profiles) -> Path:
    """Write the falloff figure (PNG) atomically; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(profiles))
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(2 * rows, cols, figsize=(4 * cols, 5 * rows), squeeze=False)
    for k in range(rows * cols):
        ax, err_ax = axes[2 * (k // cols), k % cols], axes[2 * (k // cols) + 1, k % cols]
        if k >= len(profiles):
            ax.axis("off")
            err_ax.axis("off")
            if not profiles and k == 0:
                ax.text(0.5, 0.5, "no lit planar surface to profile", ha="center", va="center")
            continue
        p = profiles[k]
        x = p.pixels[:, 0 if p.axis == "row" else 1] + 0.5
        gaps = np.flatnonzero(np.diff(x) > 1) + 1             # break the raster's line where the patch is hidden
        ax.plot(np.insert(x, gaps, np.nan), np.insert(p.raster.mean(axis=1), gaps, np.nan), "-", lw=2,
                label="raster")
        ax.plot(x, p.mitsuba.mean(axis=1), "o", ms=3, label="Mitsuba")
        ax.plot(x, p.closed_form.mean(axis=1), "k--", lw=1, label="closed form")
        where = (f"d {p.distance.min():.3g}..{p.distance.max():.3g}, " if np.all(np.isfinite(p.distance))
                 else "directional, ")
        ax.set_title(f"light {p.light} on {p.object!r}, {p.axis} {p.line}\n"
                     f"{where}incidence {p.angle.min():.0f}..{p.angle.max():.0f} deg", fontsize=9)
        ax.set_ylabel("radiance (mean RGB)")
        ax.legend(fontsize=7)
        for label, a, b in (("raster vs Mitsuba", p.raster, p.mitsuba),
                            ("raster vs closed form", p.raster, p.closed_form)):
            err_ax.semilogy(x, np.maximum(relative_error(a, b), 1e-12), ".", ms=3, label=label)
        err_ax.set_xlabel(f"pixel {'x' if p.axis == 'row' else 'y'} along the line")
        err_ax.set_ylabel("relative error")
        err_ax.legend(fontsize=7)
    fig.tight_layout()
    try:
        return write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=80, format="png"), ".png")
    finally:
        plt.close(fig)


def write_report(comparison, directory, title: str = "scene", exposure: float = 0.0) -> Path:
    """Write the report of ``comparison`` into ``directory`` (created); returns index.html."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(f"{directory}: cannot create the report folder ({exc.strerror})") from None
    c = comparison
    diff_rgb, scale = difference_map(c.difference, c.masks["same"])
    images = [
        ("raster.png", "raster", c.raster.rgb, True),
        ("mitsuba.png", f"Mitsuba (textbook plugins, {'with shadow rays' if c.shadowed else 'no shadows'})",
         c.expected, True),
        ("difference.png", f"raster - Mitsuba, mean RGB, blue -{scale:.2g} .. red +{scale:.2g} (scale from pixels "
                           "showing the same triangle)", diff_rgb, False),
        ("visibility.png", "visibility: grey same, yellow edge tie, blue depth tie, red error",
         visibility_map(c.visibility["kind"], c.raster.object_id, c.reference.object_id), False),
    ]
    if not c.shadowed:
        images.append(("mitsuba_shadows.png", "Mitsuba with shadow rays", c.reference.shadowed, True))
    images += [(name, caption, rgb, False) for name, caption, rgb in shadow_images(c)]
    for name, _, rgb, linear in images:
        write_png(directory / name, rgb if linear else _display_to_linear(rgb), exposure if linear else 0.0)
    falloff_plot(directory / "falloff.png", c.falloff)
    width = max(256, c.raster.rgb.shape[1])
    figures = "\n".join(
        f'<figure><img src="{name}" width="{width}" alt="{html.escape(caption)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>" for name, caption, _, _ in images)
    rows = "\n".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in c.table())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}: raster against Mitsuba</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
figure {{ display: inline-block; margin: 0 1em 1em 0; vertical-align: top; }}
figure img {{ image-rendering: pixelated; border: 1px solid #ccc; }}
figcaption {{ font-size: 0.85em; max-width: {width}px; }}
table {{ border-collapse: collapse; }} th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }}
</style></head>
<body>
<h1>{html.escape(title)}: raster against Mitsuba 3</h1>
<p>{c.raster.rgb.shape[1]} x {c.raster.rgb.shape[0]} pixels, previews at exposure {exposure:+g}.</p>
{figures}
<h2>Metrics</h2>
<table>
{rows}
</table>
<h2>Radiometric falloff</h2>
<p><img src="falloff.png" alt="falloff profiles"></p>
</body></html>
"""
    return write_atomically(directory / "index.html", lambda tmp: Path(tmp).write_text(page, encoding="utf-8"),
                            ".html")
