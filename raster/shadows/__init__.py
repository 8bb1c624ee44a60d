"""Shadows: the blocked fraction of each light sample at each shaded point.

A shadow method is a class with a ``name``, a dictionary ``options`` of the keyword
options of ``raster.render`` that belong to it ({name: what it does}), and a
constructor ``method(scene, geometry, fragments, **options)`` that does the per-render
work (maps from each light, volumes) once visibility has handed on its fragments; the
instance's ``blocked(light_index, samples, points, normal)`` gives the blocked fraction
(S, n) float32 of each of the light's samples (:class:`raster.lights.LightSamples`) at
a block of surface points (:class:`raster.surface.SurfacePoints`, with their image
coordinates) whose shading normals are ``normal`` (n, 3), and ``none`` is True when it
never blocks anything (so that callers skip sampling). :data:`SHADOWS`
maps each ``shadows=`` name to its class; a new method is one module and one
:func:`register` call.
"""

from __future__ import annotations

from ..errors import SceneError
from .none import NoShadows
from .volume import ShadowVolumes

SHADOWS: dict[str, type] = {}


def register(method: type) -> type:
    """Make a shadow method available as ``shadows=method.name``; returns it."""
    SHADOWS[method.name] = method
    return method


def get(name) -> type:
    """The shadow method named ``name``; a SceneError lists the known ones."""
    if name not in SHADOWS:
        raise SceneError(f"render shadows: expected one of {', '.join(SHADOWS)}, got {name!r}")
    return SHADOWS[name]


register(NoShadows)
register(ShadowVolumes)

__all__ = ["NoShadows", "SHADOWS", "ShadowVolumes", "get", "register"]
