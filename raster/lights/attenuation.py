"""Intensity attenuation ``f(d)`` of a light at distance ``d``.

* ``"inverse-square"`` (default): ``f(d) = 1 / d**2``, physical (clamped only below
  :data:`NEAREST`, see below), as Mitsuba's ``point`` emitter of intensity ``pi * I_l``
  gives for a diffuse reflectance;
* ``[a0, a1, a2]``: the notes' ``f(d) = min(1, 1 / (a0 + a1 d + a2 d**2))``;
* ``"none"``: ``f(d) = 1``.

The inverse-square law takes distances below :data:`NEAREST` as ``NEAREST``: 1/d^2 is at
most 2^100 (about 1.3e30), so that radiance times any sensible intensity stays finite in
float32. Only a lit point closer to the light than float32 coordinates resolve (anywhere
but within about 1e-8 of the origin) is affected; :func:`raster.lights.point.radial_samples`
warns (:class:`NearLightWarning`) when it happens.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from ..errors import SceneError

MODES = ("inverse-square", "none")
#: The shortest distance the inverse-square law takes (world units, 2^-50, about 8.9e-16).
NEAREST = 2.0 ** -50


class NearLightWarning(UserWarning):
    """A lit point nearer an inverse-square light than :data:`NEAREST`: 1/d^2 was clamped there."""


class Attenuation:
    """One of the attenuation laws of the module docstring; ``spec`` is how it was given."""

    def __init__(self, value="inverse-square", name="attenuation"):
        if isinstance(value, Attenuation):
            value = value.spec
        if isinstance(value, str):
            self.spec = validate.choice(value, name, MODES)
        else:
            coeffs = validate.vector(value, f"{name} [a0, a1, a2]", nonnegative=True)
            if coeffs.sum() == 0:
                raise SceneError(f"{name} [a0, a1, a2]: expected at least one positive coefficient")
            self.spec = tuple(float(c) for c in coeffs)

    @property
    def physical(self) -> bool:
        """True for the physical law 1/d^2."""
        return self.spec == "inverse-square"

    def __call__(self, d) -> np.ndarray:
        """f(d) for distances ``d`` (array), in their float type."""
        d = np.asarray(d)
        if d.dtype.kind != "f":
            d = d.astype(np.float64)
        if self.spec == "inverse-square":
            return 1 / np.maximum(d * d, d.dtype.type(NEAREST * NEAREST))
        if self.spec == "none":
            return np.ones_like(d)
        a0, a1, a2 = (d.dtype.type(a) for a in self.spec)
        return np.minimum(1, 1 / (a0 + a1 * d + a2 * d * d))

    def twin(self) -> dict:
        """The attenuation's properties of the ``textbook_point`` and ``textbook_spot`` plugins."""
        if isinstance(self.spec, tuple):
            return {"attenuation": "quadratic", "a0": self.spec[0], "a1": self.spec[1], "a2": self.spec[2]}
        return {"attenuation": self.spec}


class Attenuated:
    """Mixin of the lights attenuated by ``self.falloff`` (an :class:`Attenuation`)."""

    falloff: Attenuation

    @property
    def attenuation(self):
        """The attenuation as given: "inverse-square", "none" or (a0, a1, a2)."""
        return self.falloff.spec

    def attenuate(self, d) -> np.ndarray:
        """The factor f(d) for distances ``d`` (array)."""
        return self.falloff(d)

    def attenuation_notes(self) -> list[str]:
        """What a physical twin (Mitsuba's 1/d^2 emitters) changes of the attenuation: one
        line, or none for the inverse-square law."""
        if self.falloff.physical:
            return []
        return [f"attenuation {self.attenuation!r} has no physical twin: 1/d^2 instead"]
