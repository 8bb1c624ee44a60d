"""Spotlights, Warn's model: a point source aimed along an axis, with a hard cone and flaps.

The light sits at ``position`` and its axis runs towards ``target``. Its light frame is
Mitsuba's ``look_at(position, target, up)``: +z along the axis, +x = normalize(up x z),
+y = z x x. A lit point ``p`` has light-frame coordinates ``(x, y, z)`` (of ``p - position``),
and ``gamma`` is the angle between the axis and the direction from the light to ``p``,
``cos gamma = z / |p - position|``. The intensity arriving at ``p`` is

    I_0 cos^p(gamma) f(d)    where gamma <= cutoff and every given flap holds,
    0                        elsewhere,

``I_0`` the intensity along the axis, ``p`` the exponent, ``f(d)`` the attenuation at
the distance ``d`` (:mod:`raster.lights.attenuation`). A flap ``x = [x0, x1]`` keeps the
points with ``x0 <= x <= x1`` (likewise ``y`` and ``z``): together they confine the light
to a box in the light frame. Cone and flaps are decided in float64 on the points given.

Scene file (``type = "spot"``): ``position``, ``target``, ``up`` (default [0, 1, 0]; not
along the axis), ``intensity`` (RGB ``I_0``, default 1), ``exponent`` (``p >= 0``, default
0), ``cutoff`` (cone half-angle in degrees, in (0, 90], default 90), ``flaps`` (optional
table with any of ``x``, ``y``, ``z``, each ``[low, high]``), ``attenuation``, ``name``.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from ..arrays import apply, relative
from ..errors import SceneError
from .attenuation import Attenuated, Attenuation
from .base import Light, LightSamples, LookAt, rgb
from .point import radial_samples

AXES = ("x", "y", "z")
#: The widest cone (its full angle, degrees) whose shadow map is one perspective view: the
#: texels at the edge of a wider view are more than 4 times the size of those at its
#: centre, and a cone near 180 degrees fits no view; a wider cone takes a cube of six.
MAX_SHADOW_VIEW = 120.0


class SpotLight(Attenuated, Light):
    """Warn's spotlight at ``position`` aimed at ``target`` (see the module docstring).

    ``frame`` is the (3, 3) light frame, its rows the x, y, z axes in world coordinates;
    ``flaps`` maps each given axis to its (low, high) bounds.
    """

    kind = "spot"
    keys = frozenset({"position", "target", "up", "intensity", "exponent", "cutoff", "flaps", "attenuation", "name"})
    point_fields = ("position", "target")

    def __init__(self, position, target, up=(0.0, 1.0, 0.0), intensity=(1.0, 1.0, 1.0), exponent=0.0, cutoff=90.0,
                 flaps=None, attenuation="inverse-square", name=None):
        self.position = validate.vector(position, "spot light position")
        self.target = validate.vector(target, "spot light target")
        self.up = validate.vector(up, "spot light up")
        axis = self.target - self.position
        if not np.any(axis):
            raise SceneError(f"spot light target: expected a point other than the position {self.position.tolist()}")
        z = axis / np.linalg.norm(axis)
        x = np.cross(self.up, z)
        if np.linalg.norm(x) <= 1e-9 * np.linalg.norm(self.up):
            raise SceneError(f"spot light up: expected a direction across the axis from position to target, "
                             f"got {self.up.tolist()} along {z.tolist()}")
        x /= np.linalg.norm(x)
        self.frame = np.stack([x, np.cross(z, x), z])
        self.intensity = validate.vector(intensity, "spot light intensity", nonnegative=True)
        self.exponent = validate.number(exponent, "spot light exponent", low=0)
        self.cutoff = validate.number(cutoff, "spot light cutoff", low=0, low_open=True, high=90)
        self.cos_cutoff = float(np.cos(np.radians(self.cutoff)))
        self.flaps = _flaps(flaps)
        self.falloff = Attenuation(attenuation, "spot light attenuation")
        self.name = validate.name(name, "spot light name")

    def warn(self, points, frame=None) -> np.ndarray:
        """Warn's factor (n,) float64 at points (n, 3) (world, or relative to ``frame``):
        cos^p(gamma) inside the cone and the flaps, 0 outside."""
        local = apply(self.frame, np.asarray(points, dtype=np.float64) - relative(self.position, frame))
        length = np.sqrt(np.einsum("ij,ij->i", local, local))
        cos = np.divide(local[:, 2], length, out=np.zeros_like(length), where=length > 0)
        inside = cos >= self.cos_cutoff
        for axis, (low, high) in self.flaps.items():
            coordinate = local[:, AXES.index(axis)]
            inside &= (coordinate >= low) & (coordinate <= high)
        return np.where(inside, np.maximum(cos, 0.0) ** self.exponent, 0.0)

    def samples(self, points, frame=None) -> LightSamples:
        out = radial_samples(self.position, self.intensity, self.falloff, points, frame)
        out.scale *= self.warn(points, frame).astype(points.dtype)
        return out

    def twin(self, plugins):
        if plugins == "physical":
            return None
        bounds = {f"{axis}{end}": bound for axis, pair in self.flaps.items() for end, bound in zip("01", pair)}
        return {"type": "textbook_spot", "position": self.position.tolist(), "target": self.target.tolist(),
                "up": self.up.tolist(), "intensity": self.intensity.tolist(), "exponent": self.exponent,
                "cutoff": self.cutoff, **bounds, **self.falloff.twin()}

    def builtin_twin(self):
        """Mitsuba's ``spot`` (full intensity to ``beam_width``, a linear ramp to 0 at
        ``cutoff_angle``) of intensity ``pi I_0`` on the axis, in the light's frame, with
        the ramp of :func:`warn_as_ramp`; 1/d^2 and no flaps."""
        beam, cutoff = warn_as_ramp(self.exponent, self.cutoff)
        emitter = {"type": "spot", "intensity": rgb(np.pi * self.intensity), "cutoff_angle": cutoff,
                   "beam_width": beam, "to_world": LookAt.of(self.position, self.target, self.up)}
        notes = []
        if self.exponent > 0:
            notes.append(f"Warn's cos^{self.exponent:g} falloff (cutoff {self.cutoff:g} deg) as Mitsuba's linear "
                         f"ramp of the same peak intensity and power: full to {beam:.4g} deg, 0 at {cutoff:.4g} deg")
        if self.flaps:
            notes.append(f"flaps {sorted(self.flaps)} have no built-in counterpart: left out (the whole cone is lit)")
        return emitter, notes + self.attenuation_notes()

    def physical_gap(self):
        return ("Warn's spotlight has no physical twin: Mitsuba's spot ramps linearly from the beam width "
                "to the cutoff angle instead of falling off as cos^p, and has no flaps")

    def shadow_frustum(self) -> dict | None:
        """The one perspective view that holds the cone, for a shadow map: ``eye``, ``target``,
        ``up`` (3-vectors) and ``fov``, the full cone angle 2 * cutoff in degrees; None for a
        cone wider than ``MAX_SHADOW_VIEW`` (a cube of six views holds it instead)."""
        if 2 * self.cutoff > MAX_SHADOW_VIEW:
            return None
        return {"eye": self.position.copy(), "target": self.target.copy(), "up": self.up.copy(),
                "fov": 2 * self.cutoff}

    def digest(self):
        return ("spot", tuple(self.position), tuple(self.target), tuple(self.up), tuple(self.intensity),
                self.exponent, self.cutoff, tuple(self.flaps.items()), self.attenuation)

    def _fields(self):
        return {"position": self.position, "target": self.target, "up": self.up, "intensity": self.intensity,
                "exponent": self.exponent, "cutoff": self.cutoff, "flaps": self.flaps, "attenuation": self.attenuation}


def warn_as_ramp(exponent: float, cutoff: float) -> tuple[float, float]:
    """(beam_width, cutoff_angle) in degrees of Mitsuba's linear spot ramp (1 up to the beam
    width, falling linearly in the angle to 0 at the cutoff) that emits the power of
    Warn's ``cos^p`` inside ``cutoff`` for the same peak intensity.

    Per unit intensity, Warn's cone emits ``2 pi (1 - cos^(p+1) c) / (p + 1)`` and the ramp
    ``2 pi (1 - (sin c - sin b) / (c - b))`` (``2 pi (1 - cos c)`` at ``b = c``, so ``p = 0``
    is the hard cone itself). The ramp keeps Warn's cutoff and takes the beam width that
    matches; a beam so narrow that even ``b = 0`` emits more narrows the cutoff instead,
    with ``b = 0``. Solved by bisection (the ramp's power grows with ``b`` and ``c``).
    """
    if exponent == 0:
        return float(cutoff), float(cutoff)
    c = np.radians(cutoff)
    target = -np.expm1((exponent + 1) * np.log(np.cos(c))) / (exponent + 1)

    def power(b, c):                  # 1 - (sin c - sin b) / (c - b), without the cancellation near b = c
        return 1 - np.cos((c + b) / 2) * np.sinc((c - b) / (2 * np.pi))

    if power(0.0, c) > target:        # narrow the cone with b = 0
        return 0.0, float(np.degrees(_bisect(lambda x: power(0.0, x), target, c)))
    return float(np.degrees(_bisect(lambda x: power(x, c), target, c))), float(cutoff)


def _bisect(f, target: float, high: float) -> float:
    """The x in [0, high] where the increasing function f reaches ``target``."""
    low = 0.0
    for _ in range(100):
        middle = (low + high) / 2
        low, high = (middle, high) if f(middle) < target else (low, middle)
    return (low + high) / 2


def _flaps(value) -> dict:
    """{axis: (low, high)} in x, y, z order from a table of [low, high] pairs (None: no flaps)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SceneError(f"spot light flaps: expected a table such as {{ x = [-1, 1], z = [0.5, 10] }}, got {value!r}")
    for axis in value:
        if axis not in AXES:
            raise SceneError(f"spot light flaps: unknown axis {axis!r} (expected x, y or z)")
    flaps = {}
    for axis in AXES:
        if axis in value:
            low, high = validate.vector(value[axis], f"spot light flaps {axis}", length=2)
            if not low < high:
                raise SceneError(f"spot light flaps {axis}: expected [{axis}0, {axis}1] with {axis}0 < {axis}1, "
                                 f"got {value[axis]!r}")
            flaps[axis] = (float(low), float(high))
    return flaps
