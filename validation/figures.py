"""The report's images, made with NumPy: false-colour maps, their colour bars and legends.

Every image is an 8-bit display-RGB array at the scene's resolution, enlarged by an
integer factor (:func:`scale_for`, nearest neighbour: each scene pixel a k x k block)
before it is written, so that a browser shows it pixel for pixel. Colour maps are
matplotlib's look-up tables (256 entries), applied by indexing; nothing is plotted.
A :class:`Bar` describes a colour bar (a gradient with ticks and threshold marks, drawn by
the page in CSS); a legend is a list of (RGB colour, label) swatches.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np

from raster.files import write_atomically
from raster.output.preview import srgb_encode

#: Display width (pixels) an image is enlarged towards, by a whole factor.
TARGET_WIDTH = 256
#: Pixels where neither image sees a surface, in the maps that leave them out.
BACKGROUND = np.array([64, 77, 102], dtype=np.uint8)


@dataclass
class Bar:
    """A colour bar: ``colours`` (n, 3) uint8 from left (``ticks`` position 0) to right (1);
    ``ticks`` and ``marks`` are (position in [0, 1], label); marks are thresholds."""

    colours: np.ndarray
    ticks: list
    label: str
    marks: list = field(default_factory=list)


def scale_for(width: int) -> int:
    """The whole enlargement factor of an image ``width`` pixels wide (at least 1)."""
    return max(1, -(-TARGET_WIDTH // int(width)))


def enlarge(rgb8, k: int) -> np.ndarray:
    """Nearest-neighbour enlargement by the whole factor ``k`` (each pixel a k x k block)."""
    return np.repeat(np.repeat(rgb8, k, axis=0), k, axis=1)


def write_png8(path, rgb8):
    """Write a uint8 (H, W, 3) display-RGB array as a PNG, atomically; returns the path."""
    import imageio.v3 as iio

    return write_atomically(path, lambda tmp: iio.imwrite(tmp, np.ascontiguousarray(rgb8), extension=".png"), ".png")


@cache
def lut(name: str) -> np.ndarray:
    """The (256, 3) uint8 look-up table of matplotlib's colour map ``name``."""
    from matplotlib import colormaps

    return np.round(colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


def coloured(name: str, t) -> np.ndarray:
    """Positions ``t`` in [0, 1] (clipped; NaN counts as 0) through colour map ``name``:
    uint8 (..., 3); entry ``floor(256 t)`` of the table (1 to the last), as matplotlib does."""
    t = np.clip(np.nan_to_num(np.asarray(t, dtype=np.float64)), 0.0, 1.0)
    return lut(name)[np.minimum((t * 256).astype(np.intp), 255)]


def display8(rgb01) -> np.ndarray:
    """Display RGB in [0, 1] (float) to uint8."""
    return np.round(np.clip(rgb01, 0.0, 1.0) * 255).astype(np.uint8)


def bar_of(name: str, label: str, ticks, marks=()) -> Bar:
    """A :class:`Bar` of colour map ``name``."""
    return Bar(lut(name), list(ticks), label, list(marks))


def signed_map(signed, scale: float, label: str) -> tuple[np.ndarray, Bar]:
    """Signed values (H, W) on a blue-white-red map from ``-scale`` to ``+scale`` (clipped)."""
    s = scale if scale > 0 else 1.0
    ticks = [(0.0, f"-{scale:.2g}"), (0.5, "0"), (1.0, f"+{scale:.2g}")]
    return coloured("RdBu_r", 0.5 + 0.5 * np.asarray(signed) / s), bar_of("RdBu_r", label, ticks)


def log_position(values, low: float, high: float) -> np.ndarray:
    """Where positive ``values`` fall on a log scale from ``low`` (0) to ``high`` (1); 0 and
    below go to 0, inf to 1."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.log10(np.asarray(values, dtype=np.float64)) - np.log10(low)) / (np.log10(high) - np.log10(low))
    return np.where(np.asarray(values) > 0, np.clip(np.nan_to_num(t, posinf=1.0), 0.0, 1.0), 0.0)


def log_map(values, low: float, high: float, label: str, marks=(), name: str = "viridis") -> tuple[np.ndarray, Bar]:
    """Positive values (H, W) on a log colour scale from ``low`` to ``high`` (powers of ten;
    values outside are clipped). ``marks``: (value, label) thresholds shown on the bar."""
    lo, hi = int(round(np.log10(low))), int(round(np.log10(high)))
    step = 1 if hi - lo <= 6 else 2
    ticks = [((e - lo) / (hi - lo), f"1e{e}") for e in range(lo, hi + 1, step)]
    ticks[0] = (0.0, f"≤1e{lo}")
    ticks[-1] = (ticks[-1][0], f"≥1e{hi}" if ticks[-1][0] == 1.0 else ticks[-1][1])
    marks = [(float(log_position(v, low, high)), text) for v, text in marks]
    return coloured(name, log_position(values, low, high)), bar_of(name, label, ticks, marks)


def linear_map(values, low: float, high: float, label: str, ticks, name: str, marks=()) -> tuple[np.ndarray, Bar]:
    """Values (H, W) on a linear colour scale from ``low`` to ``high`` (clipped); ``ticks`` and
    ``marks`` are values (with labels for marks)."""
    span = (high - low) or 1.0
    bar = bar_of(name, label, [((v - low) / span, f"{v:g}") for v in ticks],
                 [((v - low) / span, text) for v, text in marks])
    return coloured(name, (np.asarray(values, dtype=np.float64) - low) / span), bar


def scalar_map(values, label: str) -> tuple[np.ndarray, Bar]:
    """Any finite map (H, W) on a linear scale over its own range (NaN and inf as background)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    low, high = (float(values[finite].min()), float(values[finite].max())) if finite.any() else (0.0, 1.0)
    rgb, bar = linear_map(values, low, high, label, (), "magma")
    bar.ticks = [(0.0, f"{low:.3g}"), (0.5, f"{(low + high) / 2:.3g}"), (1.0, f"{high:.3g}")]
    rgb[~finite] = BACKGROUND
    return rgb, bar


def greyed(rgb8, mask) -> np.ndarray:
    """``rgb8`` with the pixels of ``mask`` replaced by their own grey (luminance), so that
    left-out pixels read as such without hiding their values."""
    out = rgb8.copy()
    grey = np.round(rgb8[mask].astype(np.float64) @ [0.2126, 0.7152, 0.0722]).astype(np.uint8)
    out[mask] = grey[:, None]
    return out


def delta_e(raster_rgb, reference_rgb, exposure: float = 0.0) -> np.ndarray:
    """(H, W) CIEDE2000 colour difference of the two images' sRGB previews (linear radiance
    scaled by ``2**exposure`` and clipped to [0, 1], sRGB-encoded, to CIE L*a*b* under D65),
    by colour-science."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour

    def lab(rgb):
        encoded = srgb_encode(np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)) * 2.0 ** exposure, 0.0, 1.0))
        xyz = colour.sRGB_to_XYZ(encoded, apply_cctf_decoding=True)
        return colour.XYZ_to_Lab(xyz, colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])

    return np.asarray(colour.delta_E(lab(raster_rgb), lab(reference_rgb), method="CIE 2000"), dtype=np.float64)


def draw_lines(rgb8, k: int, lines) -> np.ndarray:
    """An enlarged (by ``k``) image with each line drawn on it: ``lines`` are (pixels (n, 2)
    of (x, y), axis "row" or "column", uint8 colour); the line runs through the pixel
    centres, over each listed pixel only (gaps stay open), ``max(1, k // 3)`` pixels wide."""
    out = enlarge(rgb8, k)
    width = max(1, k // 3)
    offsets = np.arange(k)
    across = k // 2 - width // 2 + np.arange(width)
    for pixels, axis, colour in lines:
        x, y = pixels[:, 0], pixels[:, 1]
        if axis == "row":
            rows = (y[:, None, None] * k + across[None, :, None])
            cols = (x[:, None, None] * k + offsets[None, None, :])
        else:
            rows = (y[:, None, None] * k + offsets[None, None, :])
            cols = (x[:, None, None] * k + across[None, :, None])
        rows, cols = np.broadcast_arrays(rows, cols)
        out[rows.ravel(), cols.ravel()] = colour
    return out


@cache
def line_colours(n: int) -> np.ndarray:
    """(n, 3) uint8 colours telling ``n`` lines apart (matplotlib's tab10, repeated)."""
    from matplotlib import colormaps

    tab = np.asarray(colormaps["tab10"].colors)
    return display8(tab[np.arange(n) % len(tab)])


def gradient_css(bar: Bar, stops: int = 33) -> str:
    """A CSS ``linear-gradient`` (left to right) through ``stops`` colours of ``bar``."""
    index = np.round(np.linspace(0, len(bar.colours) - 1, stops)).astype(np.intp)
    parts = ", ".join(f"rgb({r},{g},{b}) {100 * k / (stops - 1):.1f}%"
                      for k, (r, g, b) in enumerate(bar.colours[index]))
    return f"linear-gradient(to right, {parts})"
