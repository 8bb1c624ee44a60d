"""sRGB previews of linear images.

The sRGB encoding is the standard's two-piece transfer function (IEC 61966-2-1):
``12.92 v`` for ``v <= 0.0031308``, else ``1.055 v^(1/2.4) - 0.055``, on linear values
clipped to [0, 1] after scaling by ``2**exposure``. (colour-science, which the
comparison reports use for colour differences, is far too heavy to import for this.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import write_atomically


def srgb_encode(linear) -> np.ndarray:
    """The sRGB transfer function of linear values in [0, 1] (float64)."""
    v = np.asarray(linear, dtype=np.float64)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0031308), 1 / 2.4) - 0.055)


def to_srgb8(rgb, exposure: float = 0.0) -> np.ndarray:
    """Linear RGB (H, W, 3) to 8-bit sRGB: scale by 2**exposure, clip to [0, 1], encode."""
    linear = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)) * 2.0 ** exposure, 0.0, 1.0)
    return np.round(srgb_encode(linear) * 255).astype(np.uint8)


def write_png(path, rgb, exposure: float = 0.0) -> Path:
    """Write an sRGB PNG preview of linear ``rgb`` atomically; returns the path."""
    import imageio.v3 as iio

    pixels = to_srgb8(rgb, exposure)
    return write_atomically(path, lambda tmp: iio.imwrite(tmp, pixels, extension=".png"), ".png")
