"""Fragments: what every visibility method hands on to shading and compositing.

A fragment is a piece of one image-space triangle seen in one pixel. The opaque methods
(Z-buffer, scan line, Warnock, back-face detection) hand on one fragment per covered
pixel, sampled at the pixel centre. The A-buffer hands on every surface that
contributes to a pixel, each with its coverage (the area of the pixel it covers), its
subsample mask, its depth and its shading point, and separately the fragments seen at
the pixel centres (``centre``), from which the AOVs (object id, depth, normal) come; for
the surfaces of absorbing objects also the share of the light from behind that the
object's interior lets through (``transmittance``).

Everything else about a fragment follows from its triangle and its sample point: the
object, the face, the barycentrics in the source triangle and the surface point
(:mod:`raster.surface`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Fragments:
    """Fragments of one image, (F,) arrays sorted by pixel.

    width, height : the image size in pixels.
    pixel : int64 ``row * width + column``.
    triangle : int64 image-space triangle (an index into the :class:`raster.geometry.Geometry`).
    point : (F, 2) float64 image coordinates of each fragment's sample point, or None
        for pixel centres.
    coverage : float64 area of the pixel the fragment covers, in (0, 1], or None when
        each pixel has one fragment that stands for all of it.
    mask : uint32 subsample coverage bits, or None.
    depth : float64 camera z that orders a pixel's fragments (nearest first), or None.
    transmittance : float64 ``e^{-a d}`` of each fragment's object along the ray through its
        sample point (``a`` its material's absorption, ``d`` the distance to where the ray
        leaves a closed object; 1 for open surfaces and non-absorbing objects; ``k_t`` not
        included), or None: 1 everywhere.
    centre : for methods with several fragments per pixel, the fragment seen at each
        pixel centre (None: these fragments are the centre ones).
    stats : what the method measured.
    """

    width: int
    height: int
    pixel: np.ndarray
    triangle: np.ndarray
    point: np.ndarray | None = None
    coverage: np.ndarray | None = None
    mask: np.ndarray | None = None
    depth: np.ndarray | None = None
    transmittance: np.ndarray | None = None
    centre: "Fragments | None" = None
    stats: dict = field(default_factory=dict)

    @classmethod
    def at_centres(cls, triangle_buffer: np.ndarray, stats: dict | None = None) -> "Fragments":
        """Fragments from an (H, W) buffer of the triangle seen at each pixel centre (-1: none)."""
        height, width = triangle_buffer.shape
        flat = triangle_buffer.reshape(-1)
        pixel = np.flatnonzero(flat >= 0)
        return cls(width, height, pixel, np.take(flat, pixel).astype(np.int64, copy=False), stats=dict(stats or {}))

    def __len__(self) -> int:
        return len(self.pixel)

    @property
    def centres(self) -> "Fragments":
        """The fragments seen at the pixel centres (these, for the opaque methods)."""
        return self if self.centre is None else self.centre

    def sample_points(self, rows=slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates (x, y) (n,) float64 of the sample points of fragments ``rows``."""
        if self.point is not None:
            return self.point[rows, 0], self.point[rows, 1]
        pixel = self.pixel[rows].astype(np.float64)
        # the row by a float division: exact, since a centre lies 0.5 / width inside its row
        y = np.floor((pixel + 0.5) * (1.0 / self.width))
        pixel -= y * self.width
        pixel += 0.5
        y += 0.5
        return pixel, y

    def triangle_buffer(self) -> np.ndarray:
        """(H, W) int64 image-space triangle seen at each pixel centre, -1 where none."""
        centre = self.centres
        out = np.full(self.width * self.height, -1, dtype=np.int64)
        out[centre.pixel] = centre.triangle
        return out.reshape(self.height, self.width)
