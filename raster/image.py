"""The rendered image: linear RGB and the AOVs (arbitrary output variables)."""

from __future__ import annotations

from functools import cached_property

import numpy as np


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

    ``face``, ``normal`` and ``record`` (the float64 per-pixel record) are made from the
    fragments on first use (``shading_normals`` gives the shading mode's normals of a
    block of surface points), so a render pays for them only where they are used.
    """

    def __init__(self, rgb, depth, object_id, shadow, scene, fragments, geometry, stats=None, per_light=None,
                 shading_normals=None, normal=None, face=None):
        self.rgb, self.depth, self.object_id, self.shadow = rgb, depth, object_id, shadow
        self.scene, self.fragments, self.geometry = scene, fragments, geometry
        self.stats = {} if stats is None else stats
        self.per_light = per_light
        self.shading_normals = shading_normals
        if normal is not None:
            self.__dict__["normal"] = normal
        if face is not None:
            self.__dict__["face"] = face

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.rgb.shape[1], self.rgb.shape[0]

    @cached_property
    def face(self) -> np.ndarray:
        centre = self.fragments.centres
        out = np.full(centre.width * centre.height, -1, dtype=np.int32)
        out[centre.pixel] = np.take(self.geometry.face, np.take(self.geometry.source, centre.triangle))
        return out.reshape(centre.height, centre.width)

    @cached_property
    def normal(self) -> np.ndarray:
        from .surface import blocks

        centre = self.fragments.centres
        out = np.zeros((3, centre.width * centre.height), dtype=np.float32)
        for rows, pts in blocks(self.geometry, centre):
            normal = self.shading_normals(pts)
            for k in range(3):
                out[k][centre.pixel[rows]] = normal[:, k]
        return np.moveaxis(out.reshape(3, centre.height, centre.width), 0, -1)

    def replace(self, **changes) -> "Image":
        """A copy with some arrays changed (the others shared)."""
        fields = {"rgb": self.rgb, "depth": self.depth, "object_id": self.object_id, "shadow": self.shadow,
                  "scene": self.scene, "fragments": self.fragments, "geometry": self.geometry, "stats": self.stats,
                  "per_light": self.per_light, "shading_normals": self.shading_normals, "normal": self.normal,
                  "face": self.face}
        fields.update(changes)
        return Image(**fields)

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
