"""Area lights (the notes' distributed source): a planar parallelogram that emits radiance
``L_e`` from its front side, sampled on a fixed grid.

The parallelogram's vertices ``v0 v1 v2 v3`` run counter-clockwise seen from the front,
so its unit normal is ``n = (e1 x e2) / |e1 x e2|`` with ``e1 = v1 - v0``, ``e2 = v3 - v0``,
and its area is ``A = |e1 x e2|``. With ``samples = n`` it is cut into an ``n x n`` grid of
cells; the sample ``p_ab = v0 + (a + 1/2)/n e1 + (b + 1/2)/n e2`` (``a, b = 0 .. n-1``, sample
``j = a n + b``) stands for a patch of area ``A/N``, ``N = n^2``, and acts as a point light
of intensity

    I_j = L_e (A/N) max(0, cos theta_j) / pi,    cos theta_j = n . (x - p_j) / |x - p_j|

towards the lit point ``x``, attenuated by ``1/d^2``. The sum over the samples is the
midpoint rule for the irradiance of a Lambertian emitter of radiance ``L_e`` (the same
units as Mitsuba's ``area`` emitter), so it converges to that emitter as ``n`` grows.

The light is also seen: the scene draws its parallelogram as an object named after the
light (:meth:`AreaLight.surface`), showing ``L_e`` from the front and black from behind.

Scene file (``type = "area"``): ``vertices`` (4 points), ``radiance`` (RGB ``L_e``, default
1), ``samples`` (``n``, default 4), ``name``.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from ..arrays import dot, relative, unit_and_length
from ..errors import SceneError
from ..mesh import Mesh, polygon
from .base import Light, LightSamples, rgb

#: Vertices may miss a parallelogram (``v0 + v2 = v1 + v3``) by this fraction of its size.
PARALLELOGRAM_TOLERANCE = 1e-6


class AreaLight(Light):
    """A parallelogram emitting radiance ``radiance`` (RGB ``L_e``) from its front, sampled on
    an ``samples x samples`` grid of cell centres (see the module docstring)."""

    kind = "area"
    keys = frozenset({"vertices", "radiance", "samples", "name"})
    point_fields = ("vertices",)

    def __init__(self, vertices, radiance=(1.0, 1.0, 1.0), samples=4, name=None):
        self.vertices = _parallelogram(vertices)
        self.intensity = validate.vector(radiance, "area light radiance", nonnegative=True)
        self.grid = validate.number(samples, "area light samples", low=1, integer=True)
        self.name = validate.name(name, "area light name")
        v0, v1, _, v3 = self.vertices
        e1, e2 = v1 - v0, v3 - v0
        normal, self.area = unit_and_length(np.cross(e1, e2))
        self.normal = normal
        centres = (np.arange(self.grid) + 0.5) / self.grid
        a, b = np.meshgrid(centres, centres, indexing="ij")
        #: (N, 3) the sample points p_j, j = a n + b.
        self.points = v0 + a.reshape(-1, 1) * e1 + b.reshape(-1, 1) * e2
        for array in (self.vertices, self.intensity, self.normal, self.points):
            array.setflags(write=False)

    @property
    def radiance(self) -> np.ndarray:
        """(3,) the emitted radiance ``L_e`` (the light's ``intensity``)."""
        return self.intensity

    def samples(self, points, frame=None) -> LightSamples:
        dtype = points.dtype
        origin = relative(self.points, frame).astype(dtype)
        direction, distance = unit_and_length(origin[:, None, :] - points[None])
        # Every p_j lies in the light's plane, so cos theta_j / d_j^2 = h / d_j^3 with h the
        # point's height above that plane; a point in the plane (h = 0, even at a sample
        # point, d = 0) or behind it gets nothing. The scale (A / N pi) h / d^3 is taken as
        # (h / d) (r / d)^2, r^2 = A / (N pi): each factor is of order one at any scale, where
        # A / d^3 over- or underflows float32 for lengths of 1e30 or 1e-30.
        height = np.maximum(dot(points - relative(self.vertices[0], frame).astype(dtype), self.normal.astype(dtype)), 0)
        d = np.where(distance > 0, distance, 1)
        ratio = dtype.type(np.sqrt(self.area / (len(origin) * np.pi))) / d
        scale = height / d
        scale *= ratio
        scale *= ratio
        return LightSamples(direction, distance, scale, self.intensity, origin[:, None, :])

    def surface(self) -> Mesh:
        return polygon(self.vertices)

    def twin(self, plugins):
        if plugins == "physical":
            return {"type": "area", "radiance": rgb(self.intensity)}
        intensity = (self.intensity * self.area / (len(self.points) * np.pi)).tolist()
        return [{"type": "textbook_patch", "position": p.tolist(), "normal": self.normal.tolist(),
                 "intensity": intensity} for p in self.points]

    def physical_gap(self):
        return (f"area light sampled at N = {len(self.points)} points: the estimate converges to Mitsuba's area "
                f"emitter as samples grows but does not equal it")

    def digest(self):
        return ("area", tuple(self.vertices.ravel()), tuple(self.intensity), self.grid)

    def _fields(self):
        return {"vertices": self.vertices, "radiance": self.intensity, "samples": self.grid}


def _parallelogram(vertices) -> np.ndarray:
    """Four finite points (4, 3) forming a parallelogram with an area, else a SceneError."""
    try:
        v = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"area light vertices: expected 4 points [x, y, z], got {vertices!r}") from None
    if v.shape != (4, 3):
        raise SceneError(f"area light vertices: expected 4 points [x, y, z], got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise SceneError("area light vertices: expected finite numbers")
    size = max(np.linalg.norm(v[2] - v[0]), np.linalg.norm(v[3] - v[1]))
    gap = np.linalg.norm(v[0] + v[2] - v[1] - v[3])
    if gap > PARALLELOGRAM_TOLERANCE * size:
        raise SceneError(f"area light vertices: not a parallelogram (v0 + v2 - v1 - v3 has length {gap:.3g}, "
                         f"expected 0 within {PARALLELOGRAM_TOLERANCE:g} of its size {size:.3g})")
    if np.linalg.norm(np.cross(v[1] - v[0], v[3] - v[0])) <= 1e-12 * size * size:
        raise SceneError("area light vertices: the parallelogram has no area (collinear or repeated points)")
    return v
