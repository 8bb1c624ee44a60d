"""Point lights: an isotropic source at ``position`` with intensity ``I_l``, attenuated by ``f(d)``.

Scene file (``type = "point"``): ``position``, ``intensity`` (RGB, default 1),
``attenuation`` (see :mod:`raster.lights.attenuation`), ``name``.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from ..arrays import unit_and_length
from .attenuation import Attenuation
from .base import Light, LightSamples, rgb


class PointLight(Light):
    """An isotropic point source at ``position`` with intensity ``I_l`` (RGB)."""

    kind = "point"
    keys = frozenset({"position", "intensity", "attenuation", "name"})

    def __init__(self, position, intensity=(1.0, 1.0, 1.0), attenuation="inverse-square", name=None):
        self.position = validate.vector(position, "point light position")
        self.intensity = validate.vector(intensity, "point light intensity", nonnegative=True)
        self.falloff = Attenuation(attenuation)
        self.name = validate.name(name, "point light name")

    @property
    def attenuation(self):
        """The attenuation as given: "inverse-square", "none" or (a0, a1, a2)."""
        return self.falloff.spec

    def attenuate(self, d) -> np.ndarray:
        """The factor f(d) for distances ``d`` (array)."""
        return self.falloff(d)

    def samples(self, points) -> LightSamples:
        direction, distance = unit_and_length(self.position.astype(points.dtype) - points)
        return LightSamples(direction[None], distance[None], self.falloff(distance)[None], self.intensity,
                            self.position[None, None])

    def twin(self, plugins):
        if plugins == "physical":
            if not self.falloff.physical:
                return None
            return {"type": "point", "position": self.position.tolist(), "intensity": rgb(np.pi * self.intensity)}
        return {"type": "textbook_point", "position": self.position.tolist(), "intensity": self.intensity.tolist(),
                **self.falloff.twin()}

    def physical_gap(self):
        if self.falloff.physical:
            return None
        return f"attenuation {self.attenuation!r} has no physical twin"

    def digest(self):
        return ("point", tuple(self.position), tuple(self.intensity), self.attenuation)

    def _fields(self):
        return {"position": self.position, "intensity": self.intensity, "attenuation": self.attenuation}
