"""Directional lights: parallel light along ``direction`` (where it travels, Mitsuba's
convention) with intensity ``I_l``, not attenuated.

Scene file (``type = "directional"``): ``direction``, ``intensity`` (RGB, default 1), ``name``.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from .base import Light, LightSamples, rgb


class DirectionalLight(Light):
    """Parallel light travelling along ``direction`` with intensity ``I_l`` (RGB)."""

    kind = "directional"
    keys = frozenset({"direction", "intensity", "name"})
    at_infinity = True

    def __init__(self, direction, intensity=(1.0, 1.0, 1.0), name=None):
        self.direction = validate.direction(direction, "directional light direction")
        self.intensity = validate.vector(intensity, "directional light intensity", nonnegative=True)
        self.name = validate.name(name, "directional light name")

    def samples(self, points, frame=None) -> LightSamples:
        n = len(points)
        direction = np.broadcast_to((-self.direction).astype(points.dtype), (1, n, 3))
        return LightSamples(direction, np.full((1, n), np.inf, dtype=points.dtype),
                            np.ones((1, n), dtype=points.dtype), self.intensity, None)

    def twin(self, plugins):
        scale = np.pi if plugins == "physical" else 1.0
        return {"type": "directional", "direction": self.direction.tolist(), "irradiance": rgb(scale * self.intensity)}

    def digest(self):
        return ("directional", tuple(self.direction), tuple(self.intensity))

    def _fields(self):
        return {"direction": self.direction, "intensity": self.intensity}
