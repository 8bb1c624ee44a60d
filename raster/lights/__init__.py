"""Light sources: one interface (:mod:`raster.lights.base`), one module per light type.

``LIGHT_TYPES`` maps a scene file's ``type`` to its class; the loader, the renderer and
the validation package read it, so a new light type is one module and one
:func:`register` call.
"""

from __future__ import annotations

from ..errors import SceneError
from ..registry import Registry
from .area import AreaLight
from .attenuation import Attenuation, NearLightWarning
from .base import Light, LightSamples
from .directional import DirectionalLight
from .point import PointLight
from .spot import SpotLight


def _check(cls):
    if not (isinstance(cls, type) and issubclass(cls, Light)):
        raise SceneError(f"lights.register: expected a subclass of raster.lights.Light, got {cls!r}")


LIGHT_TYPES = Registry("light type", key=lambda cls: cls.kind, check=_check)
register, unregister = LIGHT_TYPES.register, LIGHT_TYPES.unregister

for _cls in (PointLight, DirectionalLight, SpotLight, AreaLight):
    register(_cls)

__all__ = ["AreaLight", "Attenuation", "DirectionalLight", "LIGHT_TYPES", "Light", "LightSamples", "NearLightWarning",
           "PointLight", "SpotLight", "register", "unregister"]
