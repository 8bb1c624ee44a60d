"""Linear OpenEXR output (and input, for round trips and tests).

Channels: ``R``, ``G``, ``B`` (float32 linear radiance), ``Z`` (float32 distance from the
eye, inf for background) and ``object_id`` (uint32 holding the int32 object index's
bits, so background -1 is stored as 4294967295). Files are written to a temporary
file in the same folder and renamed into place, so a reader never sees half a file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..files import write_atomically


def write_exr(path, image) -> Path:
    """Write ``image`` (a :class:`raster.Image`) to ``path`` atomically; returns the path."""
    import OpenEXR

    path = Path(path)
    rgb = np.asarray(image.rgb, dtype=np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise SceneError(f"write_exr: expected rgb of shape (H, W, 3), got {rgb.shape}")
    if not np.all(np.isfinite(rgb)):
        raise SceneError("write_exr: the image has NaN or infinite radiance")
    channels = {
        "R": np.ascontiguousarray(rgb[..., 0]),
        "G": np.ascontiguousarray(rgb[..., 1]),
        "B": np.ascontiguousarray(rgb[..., 2]),
        "Z": np.ascontiguousarray(image.depth, dtype=np.float32),
        "object_id": np.ascontiguousarray(image.object_id, dtype=np.int32).view(np.uint32),
    }
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}

    def write(tmp):
        with OpenEXR.File(header, channels) as f:
            f.write(tmp)

    return write_atomically(path, write, ".exr")


def read_exr(path) -> dict[str, np.ndarray]:
    """The channels of an EXR file written by :func:`write_exr`: ``rgb``, ``depth``, ``object_id``."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = {name: c.pixels for name, c in f.channels().items()}
    out = {"rgb": np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)}
    if "Z" in ch:
        out["depth"] = ch["Z"]
    if "object_id" in ch:
        out["object_id"] = ch["object_id"].astype(np.uint32).view(np.int32)
    return out
