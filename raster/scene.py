"""Materials, objects and the scene that holds them with a camera and lights."""

from __future__ import annotations

import sys
from functools import cached_property

import numpy as np

from . import validate
from .camera import Camera
from .errors import SceneError
from .lights import Light
from .mesh import Mesh, from_trimesh

SPECULAR_MODELS = ("blinn", "phong")


class Material:
    """Coefficients of the illumination model, RGB where a colour is meant.

    Parameters
    ----------
    kd : RGB, diffuse reflection coefficient (Mitsuba's ``diffuse`` reflectance).
    ka : RGB, ambient reflection coefficient; defaults to ``kd``.
    ks : RGB or scalar, specular coefficient (the specular colour); default 0.
    ns : float, the specular (Phong) exponent; default 32.
    kt : float in [0, 1], transparency coefficient; default 0 (opaque).
    absorption : float >= 0, the absorption coefficient ``a`` per unit length (world units);
        default 0. A closed object then passes ``k_t e^{-a d}`` of what lies behind it,
        ``d`` the distance the pixel ray travels inside it (``hsr="abuffer"``); an open
        surface has ``d = 0``. Only for transparent materials (``kt > 0``).
    specular : ``"blinn"`` (N.H, default) or ``"phong"`` (V.R).
    emission : RGB radiance the surface shows from its front side (black from behind),
        whatever lights it; default 0. It lights nothing: an area light's drawn surface
        carries its radiance here, while the light itself does the lighting.

    A material is immutable (scenes keep tables made from it).
    """

    def __init__(self, name="default", kd=(0.5, 0.5, 0.5), ka=None, ks=0.0, ns=32.0, kt=0.0, specular="blinn",
                 emission=0.0, absorption=0.0):
        if not isinstance(name, str) or not name:
            raise SceneError(f"material name: expected a non-empty string, got {name!r}")
        self.name = name
        self.kd = validate.vector(kd, f"material {name!r} kd", nonnegative=True)
        self.ka = self.kd.copy() if ka is None else validate.vector(ka, f"material {name!r} ka", nonnegative=True)
        self.ks = validate.vector(ks, f"material {name!r} ks", nonnegative=True)
        self.ns = validate.number(ns, f"material {name!r} ns", low=0)
        self.kt = validate.number(kt, f"material {name!r} kt", low=0, high=1)
        self.absorption = validate.number(absorption, f"material {name!r} absorption", low=0)
        if self.absorption > 0 and self.kt == 0:
            raise SceneError(f"material {name!r} absorption: applies to transparent materials only (kt > 0); "
                             f"this material is opaque (kt = 0)")
        self.specular = validate.choice(specular, f"material {name!r} specular", SPECULAR_MODELS)
        self.emission = validate.vector(emission, f"material {name!r} emission", nonnegative=True)
        for array in (self.kd, self.ka, self.ks, self.emission):
            array.setflags(write=False)
        self._frozen = True

    def __setattr__(self, key, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"material {self.name!r} is immutable: make a new raster.Material")
        super().__setattr__(key, value)

    def __repr__(self):
        return (f"Material({self.name!r}, kd={self.kd.tolist()}, ka={self.ka.tolist()}, ks={self.ks.tolist()}, "
                f"ns={self.ns}, kt={self.kt}, absorption={self.absorption}, specular={self.specular!r}, "
                f"emission={self.emission.tolist()})")


class Object:
    """A named mesh (a :class:`raster.Mesh`, or a ``trimesh.Trimesh``, converted) with a material.
    Closed meshes are one-sided, open ones two-sided.

    ``emits_for`` is the index of the light whose own surface the object is (an area
    light's parallelogram), None for the scene's ordinary objects. The scene makes these
    objects from its lights; shadow methods leave an object out of its own light's
    shadow test (a light is never blocked by itself).

    Immutable, like the scene that holds it (:meth:`with_material` makes a changed copy)."""

    def __init__(self, name, mesh, material=None, *, emits_for=None):
        if not isinstance(name, str) or not name:
            raise SceneError(f"object name: expected a non-empty string, got {name!r}")
        trimesh = sys.modules.get("trimesh")
        if trimesh is not None and isinstance(mesh, trimesh.Trimesh):
            mesh = from_trimesh(mesh)
        if not isinstance(mesh, Mesh):
            raise SceneError(f"object {name!r} mesh: expected a raster.Mesh or a trimesh.Trimesh, got "
                             f"{type(mesh).__name__}")
        if material is None:
            material = Material()
        if not isinstance(material, Material):
            raise SceneError(f"object {name!r} material: expected a raster.Material, got {type(material).__name__}")
        if emits_for is not None:
            emits_for = validate.number(emits_for, f"object {name!r} emits_for", low=0, integer=True)
        self._name, self._mesh, self._material, self._emits_for = name, mesh, material, emits_for

    name = property(lambda self: self._name)
    mesh = property(lambda self: self._mesh)
    material = property(lambda self: self._material)
    emits_for = property(lambda self: self._emits_for, doc="Index of the light this object is the surface of, or None.")

    def moved(self, offset) -> "Object":
        """The same object moved by ``offset`` (3,)."""
        return Object(self.name, self.mesh.moved(offset), self.material, emits_for=self.emits_for)

    def with_material(self, material) -> "Object":
        """The same object with another material."""
        return Object(self.name, self.mesh, material, emits_for=self.emits_for)

    @property
    def two_sided(self) -> bool:
        return not self.mesh.closed

    def __repr__(self):
        return f"Object({self.name!r}, {self.mesh!r}, material={self.material.name!r})"


class Scene:
    """Camera, objects, lights and the ambient intensity ``I_a`` (RGB).

    ``background`` is the radiance of pixels that see no object (default black). A
    scene is immutable (``objects`` and ``lights`` are tuples), so what is derived from
    it (the triangle table, the material table) is computed once; :meth:`with_size`
    and :meth:`replace` make changed copies.

    Lights are named ``light.name`` or ``light<i>`` (:attr:`light_names`). A light that
    can be seen (an area light: ``light.surface()``) is drawn as an object of its name,
    appended after the given objects in light order, with ``emits_for`` its light index
    and a black material whose ``emission`` is the light's radiance. Given objects with
    ``emits_for`` set (another scene's drawn lights) are left out and made anew.
    """

    def __init__(self, camera, objects, lights=(), ambient=(0.0, 0.0, 0.0), background=(0.0, 0.0, 0.0)):
        if not isinstance(camera, Camera):
            raise SceneError(f"scene camera: expected a raster.Camera, got {type(camera).__name__}")
        objects = tuple(objects)
        for obj in objects:
            if not isinstance(obj, Object):
                raise SceneError(f"scene objects: expected raster.Object items, got {type(obj).__name__}")
        lights = tuple(lights)
        for light in lights:
            if not isinstance(light, Light):
                raise SceneError(f"scene lights: expected raster light objects (PointLight, DirectionalLight, ...), "
                                 f"got {type(light).__name__}")
        light_names = tuple(light.name or f"light{i}" for i, light in enumerate(lights))
        if len(set(light_names)) != len(light_names):
            raise SceneError(f"scene lights: duplicate light names in {list(light_names)}")
        objects = tuple(o for o in objects if o.emits_for is None) + _drawn_lights(lights, light_names)
        if not objects:
            raise SceneError("scene objects: expected at least one object")
        names = set()
        for obj in objects:
            if obj.name in names:
                clash = " (a drawn light has its light's name)" if obj.emits_for is not None else ""
                raise SceneError(f"scene objects: duplicate object name {obj.name!r}{clash}")
            names.add(obj.name)
        self._camera = camera
        self._objects = objects
        self._lights = lights
        self.light_names = light_names
        self._ambient = validate.vector(ambient, "scene ambient", nonnegative=True)
        self._background = validate.vector(background, "scene background", nonnegative=True)
        for array in (self._ambient, self._background):
            array.setflags(write=False)

    camera = property(lambda self: self._camera, doc="The :class:`raster.Camera`.")
    objects = property(lambda self: self._objects, doc="The objects, a tuple; the object id is the index.")
    lights = property(lambda self: self._lights, doc="The lights, a tuple; the light index is the position.")
    ambient = property(lambda self: self._ambient, doc="(3,) the ambient intensity I_a.")
    background = property(lambda self: self._background, doc="(3,) radiance of pixels that see nothing.")

    @property
    def triangle_count(self) -> int:
        return sum(len(o.mesh.faces) for o in self.objects)

    @cached_property
    def triangles(self):
        """The scene-wide table of source triangles (:class:`raster.geometry.SourceTriangles`)."""
        from .geometry import SourceTriangles

        return SourceTriangles.of(self)

    @cached_property
    def materials(self) -> dict[str, np.ndarray]:
        """Per-object material coefficients stacked into arrays indexed by object id (see
        :func:`material_table`)."""
        mats = [o.material for o in self.objects]
        table = {
            "ka": np.array([m.ka for m in mats]),
            "kd": np.array([m.kd for m in mats]),
            "ks": np.array([m.ks for m in mats]),
            "ns": np.array([m.ns for m in mats]),
            "kt": np.array([m.kt for m in mats]),
            "absorption": np.array([m.absorption for m in mats]),
            "phong": np.array([m.specular == "phong" for m in mats]),
            "emission": np.array([m.emission for m in mats]),
        }
        for array in table.values():
            array.setflags(write=False)
        return table

    def occluders(self, light_index) -> np.ndarray:
        """(O,) bool: the objects that can shadow light ``light_index`` (all but its own drawn surface)."""
        return np.array([o.emits_for != light_index for o in self.objects])

    def with_size(self, size) -> "Scene":
        """The same scene seen by the same camera at another image size."""
        return self.replace(camera=self.camera.with_size(size))

    def moved(self, offset) -> "Scene":
        """The same scene moved by ``offset`` (3,): its camera, objects and lights (the drawn
        lights are made anew from the moved ones)."""
        offset = validate.vector(offset, "scene moved offset")
        return self.replace(camera=self.camera.moved(offset),
                            objects=[o.moved(offset) for o in self.objects if o.emits_for is None],
                            lights=[light.moved(offset) for light in self.lights])

    def replace(self, **changes) -> "Scene":
        """A copy with some of ``camera``, ``objects``, ``lights``, ``ambient``, ``background`` changed."""
        fields = {"camera": self.camera, "objects": self.objects, "lights": self.lights, "ambient": self.ambient,
                  "background": self.background}
        unknown = set(changes) - set(fields)
        if unknown:
            raise SceneError(f"scene replace: unknown fields {sorted(unknown)} (expected {sorted(fields)})")
        fields.update(changes)
        return Scene(**fields)

    def __repr__(self):
        return f"Scene({len(self.objects)} objects, {len(self.lights)} lights, {self.camera!r})"


def _drawn_lights(lights, names) -> tuple:
    """The objects that draw the lights one can see (see :class:`Scene`)."""
    drawn = []
    for i, (light, name) in enumerate(zip(lights, names)):
        mesh = light.surface()
        if mesh is not None:
            black = Material(name, kd=0.0, ka=0.0, emission=light.intensity)
            drawn.append(Object(name, mesh, black, emits_for=i))
    return tuple(drawn)


def is_transparent(scene) -> bool:
    """True when any object's material lets light through (k_t > 0)."""
    return any(o.material.kt > 0 for o in scene.objects)


def absorbing(scene) -> np.ndarray:
    """(O,) bool: the closed objects whose material absorbs (``absorption > 0``, so ``k_t > 0``);
    an open surface has no inside to absorb in."""
    return (scene.materials["absorption"] > 0) & np.array([not o.two_sided for o in scene.objects])


def material_table(scene) -> dict[str, np.ndarray]:
    """Per-object material coefficients stacked into arrays indexed by object id:
    ``ka``, ``kd``, ``ks``, ``emission`` (O, 3), ``ns``, ``kt``, ``absorption`` (O,), ``phong`` (O,) bool."""
    return scene.materials
