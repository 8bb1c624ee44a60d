"""What the shading modes share for one render: the scene's tables in float32, the lights,
the shadow stage, and the per-block gathers."""

from __future__ import annotations

import numpy as np

from ..arrays import take_columns, unit
from .illumination import light_terms


class Frame:
    """One render's shading context.

    scene, geometry : what is rendered; fragments : what visibility handed on;
    shadows : the shadow stage (``raster.shadows``), whose ``blocked`` gives each light
    sample's blocked fraction; per_light : the modes also return each light's part.
    Material coefficients are float32 tables by object id; where every object has the
    same material, :meth:`per_object` hands on one column that broadcasts.
    """

    def __init__(self, scene, geometry, fragments, shadows, per_light=False):
        self.scene, self.geometry, self.fragments, self.shadows = scene, geometry, fragments, shadows
        self.per_light = per_light
        self.lights = scene.lights
        m = scene.materials
        # (3, objects) float32, each colour component stored apart
        self.ka_ia_planar, self.kd_planar, self.ks_planar, emission = (
            np.ascontiguousarray(t.T, dtype=np.float32) for t in (m["ka"] * scene.ambient, m["kd"], m["ks"],
                                                                  m["emission"]))
        self.emission_planar = emission if emission.any() else None
        self.ns, self.phong = m["ns"].astype(np.float32), m["phong"]
        self.eye = scene.camera.eye
        #: what the shading stage's float32 points are relative to (``SourceTriangles.frame``)
        self.origin = geometry.triangles.frame
        self.one_material = all(np.all(t == t[:1]) for t in m.values())

    def per_object(self, table, objects) -> np.ndarray:
        """``table[..., objects]`` for a table by object id (its last axis), or ``table[..., :1]``
        where every object has the same material."""
        if self.one_material:
            return table[..., :1]
        return take_columns(table, objects) if table.ndim == 2 else np.take(table, objects, mode="clip")

    def constant_of(self, objects, sources=None, front=None) -> np.ndarray:
        """(3, n) the term that no light varies on ``objects`` (n,): ``k_a I_a``, plus the
        material's emission where seen from the front of source triangles ``sources`` (or
        where ``front``, (n,) bool); (3, 1) where it is the same everywhere."""
        term = self.per_object(self.ka_ia_planar, objects)
        if self.emission_planar is not None:
            if front is None:
                front = ~np.take(self.geometry.backfacing, sources)
            term = term + self.per_object(self.emission_planar, objects) * front
        return term

    def pixel_shadows(self, i, points32, pts, normal, samples=None):
        """Light ``i``'s blocked fractions (S, n) at a block's points, or None where nothing is blocked.

        ``samples`` are the light's samples at the points if already made."""
        if self.shadows.none:
            return None
        if samples is None:
            samples = self.lights[i].samples(points32, self.origin)
        return self.shadows.blocked(i, samples, pts, normal)


def light_rgb(frame: Frame, objects, a, b) -> np.ndarray:
    """(L, 3, n) each light's radiance ``I_l (k_d a + k_s b)`` from its scalars ``a``, ``b`` (L, n)
    at points on ``objects`` (n,)."""
    kd, ks = frame.per_object(frame.kd_planar, objects), frame.per_object(frame.ks_planar, objects)
    out = np.empty((len(a), 3, len(objects)), dtype=np.float32)
    for i, light in enumerate(frame.lights):
        for k in range(3):
            np.multiply(kd[k], a[i], out=out[i, k])
            out[i, k] += ks[k] * b[i]
            out[i, k] *= np.float32(light.intensity[k])
    return out


def corner_rgb(frame: Frame, points, normals, objects) -> np.ndarray:
    """Every light's unshadowed radiance (L, 3, n) at world points (n, 3) with normals (n, 3)
    on objects (n,): what Gouraud and flat shading evaluate once and reuse (in float32,
    relative to the frame's ``origin``)."""
    points = (points - frame.origin).astype(np.float32)
    normals = normals.astype(np.float32)
    to_eye = unit((frame.eye - frame.origin).astype(np.float32) - points)
    a = np.zeros((len(frame.lights), len(points)), dtype=np.float32)
    b = np.zeros_like(a)
    for i, light in enumerate(frame.lights):
        a[i], b[i] = light_terms(light.samples(points, frame.origin), normals, to_eye,
                                 frame.per_object(frame.ns, objects), frame.per_object(frame.phong, objects))
    return light_rgb(frame, objects, a, b)
