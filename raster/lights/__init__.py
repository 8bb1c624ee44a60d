"""Light sources: one interface (:mod:`raster.lights.base`), one module per light type.

``LIGHT_TYPES`` maps a scene file's ``type`` to its class; the loader, the renderer and
the validation package read it, so a new light type is one module and one
:func:`register` call.
"""

from __future__ import annotations

from ..errors import SceneError
from .area import AreaLight
from .attenuation import Attenuation
from .base import Light, LightSamples
from .directional import DirectionalLight
from .point import PointLight

LIGHT_TYPES: dict[str, type[Light]] = {}


def register(cls: type[Light]) -> type[Light]:
    """Make a light type known to the loader and the renderer (by its ``kind``); returns it."""
    if not (isinstance(cls, type) and issubclass(cls, Light)):
        raise SceneError(f"lights.register: expected a subclass of raster.lights.Light, got {cls!r}")
    LIGHT_TYPES[cls.kind] = cls
    return cls


def unregister(kind: str) -> None:
    """Forget the light type ``kind`` (tests that register their own)."""
    LIGHT_TYPES.pop(kind, None)


for _cls in (PointLight, DirectionalLight, AreaLight):
    register(_cls)

__all__ = ["AreaLight", "Attenuation", "DirectionalLight", "LIGHT_TYPES", "Light", "LightSamples", "PointLight",
           "register", "unregister"]
