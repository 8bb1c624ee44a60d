"""The rendered image: linear RGB and the AOVs (arbitrary output variables)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass
class Image:
    """A rendered image and its AOVs; row 0 is the top of the image.

    rgb : (H, W, 3) float32 linear radiance.
    depth : (H, W) float32 distance from the eye along the pixel ray; inf = background.
    object_id : (H, W) int32 index into ``scene.objects``; -1 = background.
    face : (H, W) int32 face index in the object's mesh; -1 = background.
    normal : (H, W, 3) float32 unit shading normal (world space); 0 = background.
    shadow : (H, W, number of lights) float32 blocked share of each light (0 = lit).
    per_light : (H, W, number of lights, 3) float32 each light's contribution to ``rgb``
        (shadows applied, no ambient term), or None unless ``render(per_light=True)``.
    scene, fragments, geometry : what was rendered, what visibility handed on, and the
        object-space stage it came from.
    stats : what the stages measured (counts, fragments, subdivision, choices, ...).
    """

    rgb: np.ndarray
    depth: np.ndarray
    object_id: np.ndarray
    face: np.ndarray
    normal: np.ndarray
    shadow: np.ndarray
    per_light: np.ndarray | None
    scene: object
    fragments: object
    geometry: object
    stats: dict = field(default_factory=dict)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.rgb.shape[1], self.rgb.shape[0]

    def _repr_png_(self) -> bytes:
        """The sRGB preview as PNG bytes (notebooks show an Image by it)."""
        import imageio.v3 as iio

        from .output.preview import to_srgb8

        return iio.imwrite("<bytes>", to_srgb8(self.rgb), extension=".png")

    @cached_property
    def record(self):
        """The float64 :class:`raster.record.SurfaceRecord` at the pixel centres (made on first use)."""
        from .record import build_record

        return build_record(self.geometry, self.fragments)
