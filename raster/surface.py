"""Surface points: from fragments to the visible points that shading lights.

For a block of fragments (a triangle and an image point each) this gives the source
triangle and object, the camera depth z, the distance from the eye along the pixel ray,
the position relative to the scene's ``frame``
(:attr:`raster.geometry.SourceTriangles.frame`: the world's origin, or the scene's centre
for a scene far from it, so that float32 keeps its digits; lights and shadows are told
the frame) and the unit vector towards the eye; on demand, the perspective-correct
barycentrics in the source triangle and the interpolated vertex normal. Everything comes
from linear functions of the image point per image-space triangle
(:class:`raster.geometry.Planes`), evaluated in float64 and
handed on in the float type asked for: float32 for shading, float64 for the
per-pixel record. Shading works on blocks of about ``BLOCK`` fragments so that its
temporaries stay in the processor's cache.

Vectors are (n, 3) arrays whose components are stored apart (``v[:, 0]`` is contiguous),
which is what NumPy's element-wise arithmetic runs fastest on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .arrays import relative, unit
from .geometry import Geometry, Planes

#: Fragments per block of the stages after visibility.
BLOCK = 1 << 15


@dataclass
class SurfacePoints:
    """Visible points of ``n`` fragments.

    x, y : (n,) float64 image coordinates of the sample points (pixel centres for the
        opaque methods).
    triangle, source : (n,) int64 image-space and source triangle; object : (n,) int32.
    camera_z, depth : (n,) camera z and distance from the eye, in the float type of the
        block; camera_z64 : (n,) camera z in float64 (for depth comparisons).
    origin : the fragments and their rows (a slice) these points are, where :func:`blocks`
        made them (None elsewhere).
    frame : (3,) what ``position`` is relative to (the scene's ``SourceTriangles.frame``;
        None: the world's origin).
    Made on first use: position, to_eye : (n, 3) the point relative to ``frame`` (world
        axes) and the unit vector to the eye; bary : (n, 3) barycentrics in the source
        triangle; normal : (n, 3) the interpolated, renormalised vertex normal, turned
        towards the eye on two-sided faces seen from behind.
    """

    x: np.ndarray
    y: np.ndarray
    triangle: np.ndarray
    source: np.ndarray
    object: np.ndarray
    camera_z: np.ndarray
    depth: np.ndarray
    planes: Planes = field(repr=False)
    ray: tuple = field(repr=False)          # the pixels' camera-space rays (x, y; z = 1) and their lengths
    view: object = field(repr=False)
    camera_z64: np.ndarray = field(repr=False)     # camera z in float64
    frame: np.ndarray | None = field(default=None, repr=False)  # what position is relative to (None: world)
    origin: tuple | None = field(default=None, repr=False)     # (fragments, rows) the points are, from blocks()

    def __len__(self):
        return len(self.triangle)

    @cached_property
    def _world(self):
        """Position relative to ``frame`` and unit vector to the eye: the eye plus z times the
        pixel's world ray."""
        ray_x, ray_y, length = self.ray
        return world_points(self.view, ray_x, ray_y, self.camera_z, length, frame=self.frame)

    @property
    def position(self) -> np.ndarray:
        return self._world[0]

    @property
    def to_eye(self) -> np.ndarray:
        return self._world[1]

    @cached_property
    def bary(self) -> np.ndarray:
        n = evaluate(self.planes.bary, self.triangle, self.x, self.y)
        n *= self.camera_z64
        return n.T.astype(self.camera_z.dtype)

    @cached_property
    def normal(self) -> np.ndarray:
        numerator = evaluate(self.planes.normal, self.triangle, self.x, self.y).astype(self.camera_z.dtype)
        return unit(numerator.T)


def evaluate(table, triangle, x, y) -> np.ndarray:
    """(k, n) values of the k linear functions in ``table`` (3 k, T) of triangles ``triangle``
    (n,) at image points ``x``, ``y`` (n,); takes in ``mode="clip"`` as in :func:`raster.arrays.take_columns`."""
    out = np.empty((len(table) // 3, len(triangle)), dtype=table.dtype)
    for k in range(len(out)):
        np.take(table[3 * k], triangle, out=out[k], mode="clip")
        out[k] *= x
        out[k] += np.take(table[3 * k + 1], triangle, mode="clip") * y
        out[k] += np.take(table[3 * k + 2], triangle, mode="clip")
    return out


def world_points(view, ray_x, ray_y, camera_z, length=None, out=None, frame=None):
    """Points (n, 3) relative to ``frame`` (world points where None), at camera depth
    ``camera_z`` on the pixel rays (``ray_x``, ``ray_y``, 1) of camera ``view``, in the rays'
    float type (into ``out`` (3, n) if given); with ``length`` (the rays' lengths) also the
    unit vectors (n, 3) to the eye."""
    dtype = camera_z.dtype
    rotation = view.rotation.astype(dtype)
    eye = relative(view.eye, frame).astype(dtype)
    position = np.empty((3, len(camera_z)), dtype=dtype) if out is None else out
    to_eye = None if length is None else np.empty_like(position)
    for k in range(3):
        world = rotation[0, k] * ray_x
        world += rotation[1, k] * ray_y
        world += rotation[2, k]
        np.multiply(world, camera_z, out=position[k])
        position[k] += eye[k]
        if to_eye is not None:
            np.divide(world, -length, out=to_eye[k])
    return position.T, None if to_eye is None else to_eye.T


def surface_points(geometry: Geometry, x, y, triangle, dtype=np.float32) -> SurfacePoints:
    """The visible points of image-space triangles ``triangle`` (n,) at image points ``x``, ``y`` (n,)."""
    dtype = np.dtype(dtype).type
    z = _camera_z(geometry, triangle, x, y)
    ray_x, ray_y = _rays(geometry.view, x, y, dtype)
    length = ray_x * ray_x
    length += ray_y * ray_y
    length += 1
    np.sqrt(length, out=length)
    source = np.take(geometry.source, triangle, mode="clip")
    camera_z = z.astype(dtype)
    return SurfacePoints(x=x, y=y, triangle=triangle, source=source, object=np.take(geometry.object, source, mode="clip"),
                         camera_z=camera_z, depth=camera_z * length, planes=geometry.planes,
                         ray=(ray_x, ray_y, length), view=geometry.view, camera_z64=z,
                         frame=geometry.triangles.frame)


def block_rows(count: int, size: int = BLOCK):
    """Slices of consecutive rows, ``size`` at a time, covering ``count`` rows."""
    for start in range(0, count, size):
        yield slice(start, min(start + size, count))


def positions(geometry: Geometry, fragments, dtype=np.float32) -> np.ndarray:
    """(F, 3) every fragment's sample point relative to the scene's ``frame``, bit for bit as
    the :class:`SurfacePoints` of :func:`blocks` give them."""
    out = np.empty((3, len(fragments)), dtype=dtype)
    for rows in block_rows(len(fragments)):
        x, y = fragments.sample_points(rows)
        camera_z = _camera_z(geometry, fragments.triangle[rows], x, y).astype(dtype)
        world_points(geometry.view, *_rays(geometry.view, x, y, np.dtype(dtype).type), camera_z, out=out[:, rows],
                     frame=geometry.triangles.frame)
    return out.T


def _camera_z(geometry, triangle, x, y) -> np.ndarray:
    """(n,) float64 camera z of image-space triangles ``triangle`` at image points (x, y): 1 over their planes' 1/z."""
    return 1 / evaluate(geometry.planes.inv_z, triangle, x, y)[0]


def _rays(cam, x, y, dtype):
    """The pixel rays' camera-space x and y (z = 1) through image points (x, y): ((x - W/2) / f, (y - H/2) / f)."""
    ray_x = (x - 0.5 * cam.width).astype(dtype)
    ray_x *= dtype(1.0 / cam.focal)
    ray_y = (y - 0.5 * cam.height).astype(dtype)
    ray_y *= dtype(1.0 / cam.focal)
    return ray_x, ray_y


def blocks(geometry: Geometry, fragments, size: int = BLOCK, dtype=np.float32):
    """(rows, SurfacePoints) for consecutive blocks of ``size`` fragments."""
    for rows in block_rows(len(fragments), size):
        x, y = fragments.sample_points(rows)
        points = surface_points(geometry, x, y, fragments.triangle[rows], dtype)
        points.origin = (fragments, rows)
        yield rows, points
