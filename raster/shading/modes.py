"""Flat, Gouraud and Phong shading.

* flat (:class:`Flat`): the model evaluated once per polygon, at its area-weighted
  centroid with its normal (turned towards the eye), the value repeated over it;
* Gouraud (:class:`Gouraud`): the model evaluated at the three vertices of each visible
  triangle with the vertex normals, the intensities interpolated across it;
* Phong (:class:`Phong`): the vertex normals interpolated and renormalised, the model
  evaluated at every point.

Interpolation uses the perspective-correct barycentrics of :mod:`raster.surface`.
Two-sided surfaces seen from behind are shaded with their normals flipped towards the
viewer. Shadows enter every mode per point: Phong weighs each light sample by its own
unblocked fraction; Gouraud and flat multiply each light's interpolated or repeated
term by the point's unblocked share of that light.

A mode is a class built once per render from the :class:`raster.shading.frame.Frame`;
``shade(points)`` returns a :class:`Shaded` for a block of surface points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frame import Frame, corner_terms
from .illumination import light_terms


@dataclass
class Shaded:
    """The shading of n points: ``normal`` (n, 3) the shading normal, ``ambient`` (n, 3)
    k_a I_a, and per light ``a``, ``b`` (L, n), the diffuse and specular scalars with
    shadows applied, and ``blocked`` (L, n), the blocked share of each light."""

    normal: np.ndarray
    ambient: np.ndarray
    a: np.ndarray
    b: np.ndarray
    blocked: np.ndarray


class _Mode:
    name = ""

    def __init__(self, frame: Frame):
        self.frame = frame

    def _shaded(self, pts, normal, a, b, blocked) -> Shaded:
        return Shaded(normal=normal, ambient=np.take(self.frame.ka_ia_planar, pts.object, axis=1).T, a=a, b=b,
                      blocked=blocked)

    def _apply_pixel_shadows(self, pts, normal, a, b):
        """Scale each light's ``a``, ``b`` by the points' own unblocked share; returns the blocked share."""
        frame = self.frame
        blocked = np.zeros_like(a)
        if frame.shadows.none:
            return blocked
        for i in range(len(frame.lights)):
            fraction = frame.pixel_shadows(i, pts.position, pts, normal)
            if fraction is not None:
                blocked[i] = fraction.mean(axis=0)
                a[i] *= 1 - blocked[i]
                b[i] *= 1 - blocked[i]
        return blocked


class Phong(_Mode):
    """Normal-vector interpolation: the model at every point."""

    name = "phong"

    def shade(self, pts) -> Shaded:
        frame = self.frame
        normal, points32, to_eye = pts.normal, pts.position, pts.to_eye
        ns, phong = np.take(frame.ns, pts.object), np.take(frame.phong, pts.object)
        n_lights = len(frame.lights)
        a = np.zeros((n_lights, len(pts)), dtype=np.float32)
        b, blocked = np.zeros_like(a), np.zeros_like(a)
        for i, light in enumerate(frame.lights):
            samples = light.samples(points32)
            fraction = frame.pixel_shadows(i, points32, pts, normal, samples)
            unblocked = None if fraction is None else 1 - fraction
            a[i], b[i] = light_terms(samples, normal, to_eye, ns, phong, unblocked)
            if fraction is not None:
                blocked[i] = fraction.mean(axis=0)
        return self._shaded(pts, normal, a, b, blocked)


class Gouraud(_Mode):
    """Intensity interpolation: the model at the vertices of the visible triangles."""

    name = "gouraud"

    def __init__(self, frame: Frame):
        super().__init__(frame)
        geometry = frame.geometry
        used = np.flatnonzero(frame.used_sources())
        self.slot = np.full(len(geometry.triangles), -1, dtype=np.int64)
        self.slot[used] = np.arange(len(used))
        flip = np.where(geometry.backfacing[used], -1.0, 1.0)[:, None, None]
        normals = (flip * geometry.normals[used]).reshape(-1, 3)
        objects = np.repeat(geometry.object[used], 3)
        a, b = corner_terms(frame, geometry.world[used].reshape(-1, 3), normals, objects)
        self.a, self.b = a.reshape(len(a), len(used), 3), b.reshape(len(b), len(used), 3)   # (L, used, 3 corners)

    def shade(self, pts) -> Shaded:
        normal = pts.normal
        bary, slot = pts.bary, np.take(self.slot, pts.source)
        a, b = _interpolate(self.a, bary, slot), _interpolate(self.b, bary, slot)
        blocked = self._apply_pixel_shadows(pts, normal, a, b)
        return self._shaded(pts, normal, a, b, blocked)


def _interpolate(corner_values, bary, slot) -> np.ndarray:
    """(L, n) values at the points from each light's values at the three corners (L, U, 3)
    of the points' triangles (``slot`` in U)."""
    out = np.empty((len(corner_values), len(slot)), dtype=corner_values.dtype)
    for i, values in enumerate(corner_values):
        v = np.take(values, slot, axis=0)
        out[i] = v[:, 0] * bary[:, 0]
        out[i] += v[:, 1] * bary[:, 1]
        out[i] += v[:, 2] * bary[:, 2]
    return out


class Flat(_Mode):
    """Constant shading: the model once per visible polygon."""

    name = "flat"

    def __init__(self, frame: Frame):
        super().__init__(frame)
        tri = frame.geometry.triangles
        polygons = np.zeros(len(tri.polygon_object), dtype=bool)
        polygons[tri.polygon[frame.used_sources()]] = True
        used = np.flatnonzero(polygons)
        self.slot = np.full(len(polygons), -1, dtype=np.int64)
        self.slot[used] = np.arange(len(used))
        centroid, normal = tri.polygon_centroid[used], tri.polygon_normal[used]
        # A two-sided polygon seen from behind is lit on the side facing the eye.
        normal = np.where(np.einsum("ij,ij->i", normal, frame.eye - centroid)[:, None] < 0, -normal, normal)
        self.normal = normal.astype(np.float32)
        self.a, self.b = corner_terms(frame, centroid, normal, tri.polygon_object[used])

    def shade(self, pts) -> Shaded:
        slot = np.take(self.slot, np.take(self.frame.geometry.polygon, pts.source))
        normal = np.take(self.normal, slot, axis=0)
        a, b = np.take(self.a, slot, axis=1), np.take(self.b, slot, axis=1)
        blocked = self._apply_pixel_shadows(pts, normal, a, b)
        return self._shaded(pts, normal, a, b, blocked)
