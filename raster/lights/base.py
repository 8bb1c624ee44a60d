"""The light interface: every light answers for a batch of points with its samples.

A light source is sampled at points on surfaces. For ``n`` points it returns ``S``
samples each (one for point, directional and spot lights; one per patch of an area
light), as a :class:`LightSamples`: the unit direction from each point towards the
sample, the distance to it, and the intensity arriving there, ``colour * scale``, where
``colour`` is the light's RGB intensity ``I_l`` and ``scale`` folds in the attenuation
``f(d)`` and whatever else the light's model says (Warn's cos^p, cone and flaps, an
area patch's size and angle). ``origin`` is the sample's position, the point a shadow
method tests visibility against (None for a light at infinity: the points see it along
``direction``). Shading never asks what kind of light it is; shadows never live inside
a light.

Points may be given relative to a point of the scene (``samples(points, frame)``: the
points are ``frame`` + each point, and so are the samples' origins): shading passes them
relative to the scene's frame (:attr:`raster.geometry.SourceTriangles.frame`, its centre
where it lies far from the world's origin), so that float32 keeps the digits of a scene
far from the origin (a light at 1e4 seen from a point at 1e4 has a direction worth 1e-3
in float32 world coordinates, 1e-7 in the scene's).

A light type is one class that sets :attr:`Light.kind` (its scene-file ``type``) and
:attr:`Light.keys` (the keys of its ``[[light]]`` table), takes those keys as keyword
arguments, implements :meth:`Light.samples`, :meth:`Light.twin` and :meth:`Light.digest`
(and :meth:`Light.surface` if the light can be seen), and is registered with
:func:`raster.lights.register`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from ..mesh import Mesh


@dataclass
class LightSamples:
    """A light's samples at ``n`` points; arrays (S, n, ...) in the points' float type.

    direction : (S, n, 3) unit vectors from the points towards the samples (``L``).
    distance : (S, n) distance to the samples (inf for a light at infinity).
    scale : (S, n) arriving intensity over ``colour`` (attenuation and the light's model).
    colour : (3,) float64 RGB intensity ``I_l``.
    origin : (S, 1 or n, 3) the samples' positions, or None for a light at infinity
        (relative to the ``frame`` the points were given in).
    """

    direction: np.ndarray
    distance: np.ndarray
    scale: np.ndarray
    colour: np.ndarray
    origin: np.ndarray | None

    @property
    def count(self) -> int:
        """S, the number of samples per point."""
        return self.direction.shape[0]


class Light:
    """Base of the light types (see the module docstring).

    Every light has ``intensity`` (RGB ``I_l``, or the radiance of an area light) and an
    optional ``name`` (the scene names unnamed lights ``light<i>``).
    """

    kind: ClassVar[str]
    keys: ClassVar[frozenset]
    #: True for lights whose direction is the same at every point (N.L constant on a plane).
    at_infinity: ClassVar[bool] = False
    #: The fields of :meth:`_fields` that are points of the world (moved with the scene).
    point_fields: ClassVar[tuple] = ()

    name: str | None
    intensity: np.ndarray

    def samples(self, points: np.ndarray, frame=None) -> LightSamples:
        """The light's samples at points (n, 3): world points, or relative to ``frame`` (3,)
        where given (see the module docstring)."""
        raise NotImplementedError

    def surface(self) -> Mesh | None:
        """The light's own visible surface, or None for a light one cannot see.

        The scene draws it as an object named after the light (``Object.emits_for`` is the
        light's index) that shows the radiance ``intensity`` from its front side and black
        from behind, and lights nothing itself.
        """
        return None

    def shadow_frustum(self) -> dict | None:
        """The view a shadow map of this light needs, or None (the default).

        None: the light shines every way from each sample's ``origin``, so a shadow map is
        a cube of six views around it (or an orthographic view along ``direction`` for a
        light at infinity). A light that shines into a cone returns the perspective view
        that holds it, ``{"eye", "target", "up", "fov"}`` as for :class:`raster.Camera`
        (``fov`` in degrees across the square map); the map is made from each sample's
        origin with that view's direction.
        """
        return None

    def twin(self, plugins: str) -> dict | list[dict] | None:
        """The Mitsuba emitter dictionary that reproduces this light, or a list of them
        that together are the light (one per sample of an area light).

        ``plugins="textbook"``: the exact twin (a Python plugin of ``validation`` where
        Mitsuba has none); ``"physical"``: Mitsuba's own emitter, or None where the model
        has none. Mitsuba's ``area`` emitter lives on a shape: it is given to the shape of
        the light's :meth:`surface`.
        """
        raise NotImplementedError

    def builtin_twin(self) -> tuple[dict | list[dict] | None, list[str]]:
        """The closest emitter(s) among Mitsuba's own plugins, for a scene exported to
        Mitsuba (:func:`raster.to_mitsuba`), and what they change, one line each (empty:
        nothing). The default is the physical twin, taken as exact (None: no counterpart).
        Lights whose model has no exact physical twin override it."""
        return self.twin("physical"), []

    def physical_gap(self) -> str | None:
        """Why Mitsuba's own emitter (``twin("physical")``) does not reproduce this light
        exactly, or None when it does."""
        return None

    def digest(self) -> tuple:
        """Everything the light's effect depends on, for caches of references."""
        raise NotImplementedError

    def __repr__(self):
        fields = ", ".join(f"{k}={_plain(v)!r}" for k, v in self._fields().items())
        return f"{type(self).__name__}({fields})"

    def moved(self, offset) -> "Light":
        """The same light in a scene moved by ``offset`` (3,): its ``point_fields`` shifted."""
        fields = self._fields()
        return type(self)(**{k: np.asarray(v) + offset if k in self.point_fields else v for k, v in fields.items()},
                          name=self.name)

    def _fields(self) -> dict:
        """The constructor's keyword arguments that make this light (but its name)."""
        return {}


def _plain(value):
    return value.tolist() if isinstance(value, np.ndarray) else value


@dataclass(frozen=True)
class LookAt:
    """A ``to_world`` transform in plain numbers: Mitsuba's ``look_at(origin, target, up)``
    (XML ``<lookat>``), made a Mitsuba transform only where a Mitsuba scene is built."""

    origin: tuple
    target: tuple
    up: tuple

    @classmethod
    def of(cls, origin, target, up) -> "LookAt":
        return cls(*(tuple(float(c) for c in v) for v in (origin, target, up)))


def emitter_list(twin) -> list[dict]:
    """A light's twin (:meth:`Light.twin`, :meth:`Light.builtin_twin`) as a list of emitter
    dictionaries: none, one, or one per sample."""
    return [] if twin is None else [twin] if isinstance(twin, dict) else list(twin)


def rgb(value) -> dict:
    """A Mitsuba RGB value dictionary."""
    return {"type": "rgb", "value": np.asarray(value, dtype=np.float64).tolist()}
