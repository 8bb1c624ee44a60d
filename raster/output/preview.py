"""sRGB previews of linear images.

The sRGB encoding is the standard's two-piece transfer function (IEC 61966-2-1):
``12.92 v`` for ``v <= 0.0031308``, else ``1.055 v^(1/2.4) - 0.055``, on linear values
clipped to [0, 1] after scaling by ``2**exposure``. (colour-science, which the
comparison reports use for colour differences, is far too heavy to import for this.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import validate
from ..errors import SceneError
from ..files import check_target, write_atomically
from .finite import require_finite


def srgb_encode(linear) -> np.ndarray:
    """The sRGB transfer function of linear values in [0, 1] (float64)."""
    v = np.asarray(linear, dtype=np.float64)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0031308), 1 / 2.4) - 0.055)


#: Exposures in stops are at most this far from 0 (2**1000 still scales any float32 finitely).
MAX_STOPS = 1000


def to_srgb8(rgb, exposure: float = 0.0) -> np.ndarray:
    """Linear RGB (H, W, 3) to 8-bit sRGB: scale by 2**exposure, clip to [0, 1], encode
    (NaN as 0)."""
    exposure = validate.number(exposure, "preview exposure", low=-MAX_STOPS, high=MAX_STOPS)
    linear = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)) * 2.0 ** exposure, 0.0, 1.0)
    return np.round(srgb_encode(linear) * 255).astype(np.uint8)


def write_png(path, rgb, exposure: float = 0.0) -> Path:
    """Write an sRGB PNG preview (``path`` ending in .png) of linear ``rgb`` (H, W, 3), or of
    a :class:`raster.Image`'s, atomically; returns the path. SceneError when the path
    cannot be written or a value is not finite."""
    return write_atomically(*png_job(path, rgb, exposure))


def png_job(path, rgb, exposure: float = 0.0) -> tuple:
    """``(path, write, suffix)`` for :func:`raster.files.write_all_atomically`: the path
    checked, the PNG encoded in memory, nothing written yet."""
    import imageio.v3 as iio

    path = check_target(path, ".png")
    image = rgb if hasattr(rgb, "rgb") else None
    values = np.asarray(rgb.rgb if image is not None else rgb)
    if values.ndim != 3 or values.shape[2] != 3:
        raise SceneError(f"write_png: expected rgb of shape (H, W, 3), got {values.shape}")
    require_finite(image, {c: values[..., k] for k, c in enumerate("RGB")}, "write_png")
    data = iio.imwrite("<bytes>", to_srgb8(values, exposure), extension=".png")
    return path, lambda tmp: Path(tmp).write_bytes(data), ".png"
