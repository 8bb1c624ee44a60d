"""Surface points: from fragments to the visible points that shading lights.

For a block of fragments (a triangle and an image point each) this gives the source
triangle and object, the perspective-correct barycentrics in the source triangle (from
three linear functions per image-space triangle, ``Geometry.interpolation``), the
camera depth z, the distance from the eye along the pixel ray, the world position
(the eye plus z times the pixel's ray) and the unit vector towards the eye, all in
float64. Shading works on blocks of about ``BLOCK`` fragments so that its temporaries
stay in the processor's cache.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Geometry

#: Fragments per block of the stages after visibility.
BLOCK = 1 << 15


@dataclass
class SurfacePoints:
    """Visible points of ``n`` fragments (float64 arrays).

    x, y : (n,) image coordinates of the sample points (pixel centres for the opaque methods).
    triangle, source : (n,) int64 image-space and source triangle; object : (n,) int32.
    bary : (n, 3) barycentrics in the source triangle; camera_z, depth : (n,) camera z and
    distance from the eye; position, to_eye : (n, 3) world point, unit vector to the eye.
    """

    x: np.ndarray
    y: np.ndarray
    triangle: np.ndarray
    source: np.ndarray
    object: np.ndarray
    bary: np.ndarray
    camera_z: np.ndarray
    depth: np.ndarray
    position: np.ndarray
    to_eye: np.ndarray

    def __len__(self):
        return len(self.triangle)


def surface_points(geometry: Geometry, x, y, triangle) -> SurfacePoints:
    """The visible points of image-space triangles ``triangle`` (n,) at image points ``x``, ``y`` (n,)."""
    anchor, coeff = geometry.interpolation
    c = coeff[triangle]
    a = anchor[triangle]
    dx, dy = x - a[:, 0], y - a[:, 1]
    n = c[:, :, 0] * dx[:, None]
    n += c[:, :, 1] * dy[:, None]
    n += c[:, :, 2]
    inv_z = n.sum(axis=1)
    z = 1.0 / inv_z
    bary = n * z[:, None]
    cam = geometry.view
    ray = cam.pixel_directions(x, y)                                   # camera space, z = 1
    length = np.sqrt(np.einsum("ij,ij->i", ray, ray))
    world_ray = ray @ cam.rotation
    source = geometry.source[triangle]
    return SurfacePoints(x=x, y=y, triangle=triangle, source=source, object=geometry.object[source], bary=bary, camera_z=z,
                         depth=z * length, position=cam.eye + z[:, None] * world_ray,
                         to_eye=world_ray / -length[:, None])


def blocks(geometry: Geometry, fragments, size: int = BLOCK):
    """(rows, SurfacePoints) for consecutive blocks of ``size`` fragments."""
    for start in range(0, len(fragments), size):
        rows = slice(start, min(start + size, len(fragments)))
        x, y = fragments.sample_points(rows)
        yield rows, surface_points(geometry, x, y, fragments.triangle[rows])
