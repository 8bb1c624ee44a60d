"""Point lights: an isotropic source at ``position`` with intensity ``I_l``, attenuated by ``f(d)``.

Scene file (``type = "point"``): ``position``, ``intensity`` (RGB, default 1),
``attenuation`` (see :mod:`raster.lights.attenuation`), ``name``.
"""

from __future__ import annotations

import warnings

import numpy as np

from .. import validate
from ..arrays import difference, relative, unit, unit_and_length
from .attenuation import NEAREST, Attenuated, Attenuation, NearLightWarning
from .base import Light, LightSamples, rgb


class PointLight(Attenuated, Light):
    """An isotropic point source at ``position`` with intensity ``I_l`` (RGB)."""

    kind = "point"
    keys = frozenset({"position", "intensity", "attenuation", "name"})
    point_fields = ("position",)

    def __init__(self, position, intensity=(1.0, 1.0, 1.0), attenuation="inverse-square", name=None):
        self.position = validate.vector(position, "point light position")
        self.intensity = validate.vector(intensity, "point light intensity", nonnegative=True)
        self.falloff = Attenuation(attenuation)
        self.name = validate.name(name, "point light name")

    def samples(self, points, frame=None) -> LightSamples:
        return radial_samples(self.position, self.intensity, self.falloff, points, frame)

    def twin(self, plugins):
        if plugins == "physical":
            return self.builtin_twin()[0] if self.falloff.physical else None
        return {"type": "textbook_point", "position": self.position.tolist(), "intensity": self.intensity.tolist(),
                **self.falloff.twin()}

    def builtin_twin(self):
        """Mitsuba's ``point`` of intensity ``pi I_l`` (1/d^2 whatever the attenuation)."""
        return ({"type": "point", "position": self.position.tolist(), "intensity": rgb(np.pi * self.intensity)},
                self.attenuation_notes())

    def physical_gap(self):
        if self.falloff.physical:
            return None
        return f"attenuation {self.attenuation!r} has no physical twin"

    def digest(self):
        return ("point", tuple(self.position), tuple(self.intensity), self.attenuation)

    def _fields(self):
        return {"position": self.position, "intensity": self.intensity, "attenuation": self.attenuation}


def radial_samples(position, intensity, falloff, points, frame=None) -> LightSamples:
    """The one sample of a source at world ``position`` (3,) seen from ``points`` (n, 3) (world,
    or relative to ``frame``), in their float type: direction, distance ``d`` and scale
    ``falloff(d)``.

    Within :data:`~raster.lights.attenuation.NEAREST` of the source the direction is found
    in float64 (in float32 the squared length of a vector shorter than about 1e-19
    underflows); there the inverse-square law is clamped, with a :class:`NearLightWarning`."""
    here = relative(position, frame)
    direction, distance = unit_and_length(difference(here.astype(points.dtype), points))
    if distance.size and distance.min() < NEAREST:
        near = np.flatnonzero(distance < NEAREST)
        to_light = here - points[near].astype(np.float64)
        direction[near] = unit(to_light)
        if falloff.physical and np.any(to_light):            # not only points at the source itself
            warnings.warn(f"a lit point lies within {NEAREST:.2g} of the light at {position.tolist()}: 1/d^2 is "
                          f"clamped at {NEAREST ** -2:.2g} there (attenuation [a0, a1, a2] with a0 > 0 bounds "
                          f"a light near its source)", NearLightWarning, stacklevel=2)
    return LightSamples(direction[None], distance[None], falloff(distance)[None], intensity, here[None, None])
