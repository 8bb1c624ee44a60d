"""The per-pixel surface record: what is seen at each pixel centre, in float64.

A visibility method decides only *which* image-space triangle is seen at each pixel
centre; everything else follows from that choice with the same arithmetic for every
method (:mod:`raster.surface`), so methods can be compared pixel for pixel. The record
is made on demand (``Image.record``), for tests and the validation package; rendering
itself works on blocks of fragments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .surface import surface_points


@dataclass
class SurfaceRecord:
    """What is seen at each pixel centre; arrays are (H, W) unless noted."""

    triangle: np.ndarray      # int64 image-space triangle index, -1 = background
    source: np.ndarray        # int64 source triangle index, -1 = background
    object_id: np.ndarray     # int32 object index, -1 = background
    face: np.ndarray          # int32 face index in the object's mesh, -1 = background
    depth: np.ndarray         # float64 distance from the eye along the ray, inf = background
    camera_z: np.ndarray      # float64 camera-space z, inf = background
    bary: np.ndarray          # (H, W, 3) float64 barycentrics in the source triangle

    @property
    def covered(self) -> np.ndarray:
        return self.triangle >= 0


def build_record(geometry, fragments) -> SurfaceRecord:
    """The surface record of the fragments seen at the pixel centres."""
    centre = fragments.centres
    h, w = fragments.height, fragments.width
    x, y = centre.sample_points()
    pts = surface_points(geometry, x, y, centre.triangle)

    def image(values, fill, dtype):
        out = np.full((h * w,) + values.shape[1:], fill, dtype=dtype)
        out[centre.pixel] = values
        return out.reshape((h, w) + values.shape[1:])

    return SurfaceRecord(triangle=image(pts.triangle, -1, np.int64), source=image(pts.source, -1, np.int64),
                         object_id=image(pts.object, -1, np.int32), face=image(geometry.face[pts.source], -1, np.int32),
                         depth=image(pts.depth, np.inf, np.float64), camera_z=image(pts.camera_z, np.inf, np.float64),
                         bary=image(pts.bary, 0.0, np.float64))
