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
``shade(points)`` returns a :class:`Shaded` for a block of surface points and
``normals(points)`` the shading normals it uses (the image's normal AOV). Flat and
Gouraud shading keep each light's radiance per polygon or per triangle corner, so a
point costs a look-up or an interpolation and no evaluation of the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arrays import dot, take_columns
from ..surface import evaluate
from .frame import Frame, corner_rgb, light_rgb
from .illumination import light_terms


@dataclass
class Shaded:
    """The shading of n points: ``rgb`` (3, n) their radiance; ``parts`` (L, 3, n) each
    light's share of it (shadows applied), or None unless the frame asks for it; ``blocked``
    (L, n) the blocked share of each light, or None without shadows."""

    rgb: np.ndarray
    parts: np.ndarray | None
    blocked: np.ndarray | None


class _Mode:
    name = ""

    def __init__(self, frame: Frame):
        self.frame = frame

    def _shaded(self, pts, lights, blocked) -> Shaded:
        """The result from each light's radiance (L, 3, n) at the points: the constant term plus their sum."""
        rgb = np.empty((3, len(pts)), dtype=np.float32)
        rgb[:] = self.frame.constant_of(pts.object, pts.source)
        for part in lights:
            rgb += part
        return Shaded(rgb=rgb, parts=lights if self.frame.per_light else None, blocked=blocked)

    def _pixel_shadows(self, pts, lights):
        """Scale each light's radiance (L, 3, n) by the points' own unblocked share of it;
        returns the blocked shares (L, n), or None without shadows."""
        frame = self.frame
        if frame.shadows.none:
            return None
        normal = self.normals(pts)
        blocked = np.zeros((len(frame.lights), len(pts)), dtype=np.float32)
        for i in range(len(frame.lights)):
            fraction = frame.pixel_shadows(i, pts.position, pts, normal)
            if fraction is not None:
                blocked[i] = fraction.mean(axis=0)
                lights[i] *= 1 - blocked[i]
        return blocked


class Phong(_Mode):
    """Normal-vector interpolation: the model at every point."""

    name = "phong"

    def normals(self, pts) -> np.ndarray:
        return pts.normal

    def shade(self, pts) -> Shaded:
        frame = self.frame
        normal, points32, to_eye = pts.normal, pts.position, pts.to_eye
        ns, phong = frame.per_object(frame.ns, pts.object), frame.per_object(frame.phong, pts.object)
        n_dot_v = dot(normal, to_eye)
        n_lights = len(frame.lights)
        a = np.zeros((n_lights, len(pts)), dtype=np.float32)
        b = np.zeros_like(a)
        blocked = None if frame.shadows.none else np.zeros_like(a)
        for i, light in enumerate(frame.lights):
            samples = light.samples(points32, frame.origin)
            fraction = frame.pixel_shadows(i, points32, pts, normal, samples)
            unblocked = None if fraction is None else 1 - fraction
            a[i], b[i] = light_terms(samples, normal, to_eye, ns, phong, unblocked, n_dot_v)
            if fraction is not None:
                blocked[i] = fraction.mean(axis=0)
        return self._shaded(pts, light_rgb(frame, pts.object, a, b), blocked)


class Gouraud(_Mode):
    """Intensity interpolation: the model at the vertices of the visible triangles.

    The intensities at a triangle's corners, blended by the perspective-correct
    barycentrics, are per channel one more linear function of the image point over 1/z
    (:class:`raster.geometry.Planes`): a point costs the evaluation of three of them."""

    name = "gouraud"

    def __init__(self, frame: Frame):
        super().__init__(frame)
        geometry = frame.geometry
        g = geometry.source                     # the image-space triangles' source triangles
        flip = np.where(geometry.backfacing[g], -1.0, 1.0)[:, None, None]
        normals = (flip * np.take(geometry.normals, g, axis=0)).reshape(-1, 3)
        objects = np.repeat(geometry.object[g], 3)
        rgb = corner_rgb(frame, np.take(geometry.world, g, axis=0).reshape(-1, 3), normals, objects)
        # per image-space triangle (L, T, 3 corners, 3 channels)
        self.corners = rgb.reshape(len(rgb), 3, len(g), 3).transpose(0, 2, 3, 1)
        constant = frame.constant_of(geometry.object[g], g).T
        self.total = self.corners.sum(axis=0) + constant[:, None, :]
        self._planes = {}

    def normals(self, pts) -> np.ndarray:
        return pts.normal

    def shade(self, pts) -> Shaded:
        frame = self.frame
        if frame.shadows.none and not frame.per_light:
            return Shaded(rgb=self._interpolate("total", self.total, pts), parts=None, blocked=None)
        lights = np.empty((len(frame.lights), 3, len(pts)), dtype=np.float32)
        for i in range(len(lights)):
            lights[i] = self._interpolate(i, self.corners[i], pts)
        return self._shaded(pts, lights, self._pixel_shadows(pts, lights))

    def _interpolate(self, key, corners, pts) -> np.ndarray:
        """(3, n) the channels of ``corners`` (T, 3 corners, 3 channels) interpolated at the points."""
        if key not in self._planes:
            # per image-space triangle the three linear functions whose values over 1/z they are
            self._planes[key] = self.frame.geometry.planes.interpolating(corners)
        rgb = evaluate(self._planes[key], pts.triangle, pts.x, pts.y)
        rgb *= pts.camera_z64
        return rgb.astype(np.float32)


class Flat(_Mode):
    """Constant shading: the model once per visible polygon."""

    name = "flat"

    def __init__(self, frame: Frame):
        super().__init__(frame)
        tri = frame.geometry.triangles
        polygons = np.zeros(len(tri.polygon_object), dtype=bool)
        polygons[tri.polygon[frame.geometry.source]] = True      # the polygons of the image-space triangles
        used = np.flatnonzero(polygons)
        self.slot = np.full(len(polygons), -1, dtype=np.int64)
        self.slot[used] = np.arange(len(used))
        centroid, normal = tri.polygon_centroid[used], tri.polygon_normal[used]
        # A two-sided polygon seen from behind is lit on the side facing the eye.
        normal = np.where(np.einsum("ij,ij->i", normal, frame.eye - centroid)[:, None] < 0, -normal, normal)
        self.normal = np.ascontiguousarray(normal.T, dtype=np.float32)      # (3, polygons)
        self.lights = corner_rgb(frame, centroid, normal, tri.polygon_object[used])      # (L, 3, polygons)
        front = np.einsum("ij,ij->i", tri.polygon_normal[used], frame.eye - centroid) > 0
        self.total = self.lights.sum(axis=0) + frame.constant_of(tri.polygon_object[used], front=front)

    def _slot(self, pts):
        return np.take(self.slot, np.take(self.frame.geometry.polygon, pts.source, mode="clip"), mode="clip")

    def normals(self, pts) -> np.ndarray:
        return take_columns(self.normal, self._slot(pts)).T

    def shade(self, pts) -> Shaded:
        slot = self._slot(pts)
        if self.frame.shadows.none and not self.frame.per_light:
            return Shaded(rgb=take_columns(self.total, slot), parts=None, blocked=None)
        lights = np.take(self.lights, slot, axis=2)
        return self._shaded(pts, lights, self._pixel_shadows(pts, lights))
