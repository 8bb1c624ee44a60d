"""Shading: the illumination model (:mod:`.illumination`) applied per polygon, per vertex or
per point (:mod:`.modes`).

:data:`SHADING` maps each ``shading=`` name to its mode class; a new mode is a class
with ``name`` and ``shade(points)`` registered with :func:`register`.
"""

from __future__ import annotations

from ..registry import Registry
from .frame import Frame
from .illumination import Terms, illuminate, light_rgb, light_terms
from .modes import Flat, Gouraud, Phong, Shaded

SHADING = Registry("render shading", also=("auto",))
register, get = SHADING.register, SHADING.lookup

for _mode in (Flat, Gouraud, Phong):
    register(_mode)

#: The shading modes' names.
SHADING_MODES = tuple(SHADING)

__all__ = ["Flat", "Frame", "Gouraud", "Phong", "SHADING", "SHADING_MODES", "Shaded", "Terms", "get", "illuminate",
           "light_rgb", "light_terms", "register"]
