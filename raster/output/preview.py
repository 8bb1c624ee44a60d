"""sRGB previews of linear images, encoded through colour-science."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..files import write_atomically


def to_srgb8(rgb, exposure: float = 0.0) -> np.ndarray:
    """Linear RGB (H, W, 3) to 8-bit sRGB: scale by 2**exposure, clip to [0, 1], encode."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    linear = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)) * 2.0 ** exposure, 0.0, 1.0)
    encoded = colour.cctf_encoding(linear, function="sRGB")
    return np.round(encoded * 255).astype(np.uint8)


def write_png(path, rgb, exposure: float = 0.0) -> Path:
    """Write an sRGB PNG preview of linear ``rgb`` atomically; returns the path."""
    import imageio.v3 as iio

    pixels = to_srgb8(rgb, exposure)
    return write_atomically(path, lambda tmp: iio.imwrite(tmp, pixels, extension=".png"), ".png")
