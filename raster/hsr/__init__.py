"""Visibility: the hidden-surface methods, one module each, in one registry.

Every method takes the prepared image-space triangles (:mod:`raster.geometry`) and hands
on :class:`raster.fragments.Fragments`. :data:`METHODS` maps each ``hsr=`` name to its
:class:`Method` descriptor (what it is, its options, whether it resolves transparency,
when it is exact for a scene, its cost); a new method is one module and one
:func:`register` call.

Shared by the methods: :mod:`.rasterize` (spans and the fill rule) and :mod:`.depthkey`
(the depth keys that make them agree bit for bit).
"""

from . import abuffer, backface, scanline, warnock, zbuffer
from .registry import METHODS, Method, get, opaque, register, unregister

for _module in (zbuffer, scanline, warnock, abuffer, backface):
    register(_module.METHOD)

__all__ = ["METHODS", "Method", "get", "opaque", "register", "unregister"]
