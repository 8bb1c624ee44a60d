"""Shadows: the blocked fraction of each light sample at each shaded point.

A shadow method is a class with a ``name``, a dictionary ``options`` of the keyword
options of ``raster.render`` that belong to it ({name: what it does}), and a
constructor ``method(scene, geometry, fragments, memory_budget=None, **options)`` that
does the per-render work (maps from each light, volumes) once visibility has handed on its
fragments, refusing what would need more than the render's memory budget
(:mod:`raster.budget`); the
instance's ``blocked(light_index, samples, points, normal)`` gives the blocked fraction
(S, n) float32 of each of the light's samples (:class:`raster.lights.LightSamples`) at
a block of surface points (:class:`raster.surface.SurfacePoints`, with their image
coordinates) whose shading normals are ``normal`` (n, 3), and ``none`` is True when it
never blocks anything (so that callers skip sampling); a ``stats`` dictionary, where
a method has one, joins the image's statistics. :data:`SHADOWS`
maps each ``shadows=`` name to its class; a new method is one module and one
:func:`register` call.
"""

from __future__ import annotations

from ..registry import Registry
from .map import ShadowMap, TransparentOccluderWarning
from .none import NoShadows
from .volume import ShadowVolumes

SHADOWS = Registry("render shadows", also=("auto",))
register, get = SHADOWS.register, SHADOWS.lookup

register(NoShadows)
register(ShadowMap)
register(ShadowVolumes)

__all__ = ["NoShadows", "SHADOWS", "ShadowMap", "ShadowVolumes", "TransparentOccluderWarning", "get", "register"]
