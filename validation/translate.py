"""A raster scene as a Mitsuba scene dictionary: the same triangles, camera and lights.

* Shapes: one ``mi.Mesh`` per object, built from the object's NumPy arrays (float32
  vertices, the faces in mesh order, so Mitsuba's ``prim_index`` is the raster's face
  index), keyed in the dictionary and identified (``shape.id()``) by the object's name.
  Smooth objects carry their vertex normals; flat ones (every vertex normal equal to
  its face's normal: boxes, polygons, faceted solids) carry none, so Mitsuba uses the
  face normal, exactly as the raster does.
* Camera: ``perspective`` with ``fov_axis = "x"``, the same look-at and near plane;
  ``hdrfilm`` with a ``box`` filter, RGB, float32; the ``stratified`` sampler without
  jitter, which samples the exact pixel centres at 1 spp and a k x k grid at k^2 spp.
  Camera and shapes are those of :func:`raster.to_mitsuba` (the export of a scene to
  Mitsuba's own plugins, :mod:`raster.output.mitsuba`), with its ``"grid"`` sampler.
* Materials and lights, ``plugins="textbook"``: the ``textbook`` BSDF (two-sided for open
  meshes), ``textbook_point`` and ``textbook_spot`` emitters (any attenuation),
  ``directional`` emitters of irradiance ``I_l``. ``plugins="physical"``: ``diffuse`` of
  reflectance ``k_d`` (inside ``twosided`` for open meshes), ``point`` of intensity
  ``pi I_l`` for inverse-square lights, ``directional`` of irradiance ``pi I_l``, and a
  ``constant`` environment of radiance ``I_a``. Lights with no physical twin (attenuation
  other than inverse-square, Warn's spotlights) are left out; :func:`physical_gaps` names
  them. A material Mitsuba's ``diffuse`` cannot take (``k_d`` above 1 in a channel, which
  the textbook model allows) has no physical twin: its object keeps its shape, so it is
  seen and casts shadows, with a black ``diffuse``; :func:`material_gaps` names them.
  Each light gives its own emitter (``light.twin``). With
  ``transparency=True`` materials with ``k_t > 0`` are wrapped in ``mask``.
* Closed transparent objects, ``transparency=True``: the raster's one layer, ``(1 - k_t)
  I_front + k_t e^{-a d} I_behind``. A ``mask`` on every face would apply ``k_t`` where a
  camera ray enters and again where it leaves (``k_t^2``), so the mesh is split by the
  raster's back-face test from the eye: the faces turned towards the eye (where camera
  rays enter) keep the masked BSDF under the object's name, the others (where they leave)
  get Mitsuba's ``null`` BSDF as a second shape, ``"<name> exit"``. With absorption ``a >
  0`` both carry the object's interior, a ``homogeneous`` medium of ``sigma_t = a`` and
  ``albedo = 0`` (pure absorption: ``volpath`` passes a ray through a length ``d`` of it
  with probability ``e^{-a d}``). The split is made for the camera: a shadow ray crossing
  such an object meets the mask once per eye-facing face it crosses (0 to 2 per passage,
  where the raster's shadow volumes pass ``k_t`` once and do not absorb), and ``prim_index``
  counts the faces of each part.
* Lights come from ``light.twin(plugins)``, one emitter or several (an area light's
  textbook twin is one ``textbook_patch`` per sample), keyed by :func:`light_emitters`.
  Mitsuba's ``area`` emitter (an area light's physical twin) lives on a shape: it is given
  to the shape of the light's drawn surface (the object whose ``emits_for`` is the
  light), so that shape is both what the camera sees and what emits.
"""

from __future__ import annotations

import numpy as np

from raster import Scene, SceneError
from raster.lights.base import emitter_list, rgb
from raster.output.mitsuba import check_spp, mesh_shape, mitsuba_objects, sensor
from raster.scene import is_transparent

PLUGIN_SETS = ("textbook", "physical")


def light_key(i: int) -> str:
    """Dictionary key (and emitter id) of light ``i``."""
    return f"light {i}"


def twin_emitters(light, plugins: str) -> list[dict]:
    """The emitter dictionaries of ``light.twin(plugins)``: none, one, or one per sample."""
    return emitter_list(light.twin(plugins))


def light_emitters(scene: Scene, i: int, plugins: str) -> dict[str, dict]:
    """Light ``i``'s twin as {emitter id: emitter dictionary}: ``light i`` for one emitter,
    ``light i sample j`` for the j-th of several; empty where it has no twin."""
    emitters = twin_emitters(scene.lights[i], plugins)
    if len(emitters) == 1:
        return {light_key(i): emitters[0]}
    return {f"{light_key(i)} sample {j}": emitter for j, emitter in enumerate(emitters)}


def physical_gaps(scene: Scene) -> dict[int, str]:
    """{light index: why} for the lights the physical plugins cannot reproduce (empty: none)."""
    gaps = {i: light.physical_gap() for i, light in enumerate(scene.lights)}
    return {i: f"light {i}: {gap}" for i, gap in gaps.items() if gap is not None}


def has_physical_twin(material) -> bool:
    """Whether Mitsuba's ``diffuse`` takes the material's ``k_d`` (reflectances in [0, 1])."""
    return bool(np.all(material.kd <= 1))


def material_gaps(scene: Scene) -> dict[int, str]:
    """{object index: why} for the objects whose material has no physical twin (empty: none)."""
    return {k: f"object {o.name!r}: k_d = {o.material.kd.tolist()} exceeds 1, no physical twin (Mitsuba's "
               "diffuse reflectance lies in [0, 1])" for k, o in enumerate(scene.objects)
            if not has_physical_twin(o.material)}


def to_mitsuba(scene: Scene, plugins: str = "textbook", spp: int = 1, lights=None, transparency: bool = False) -> dict:
    """The Mitsuba scene dictionary for ``scene`` (load it with ``mi.load_dict``).

    Parameters
    ----------
    plugins : ``"textbook"`` (the Python plugins that reproduce the raster's local model)
        or ``"physical"`` (Mitsuba's own ``diffuse``, ``point``, ``directional``, ``area``,
        ``constant``; objects of :func:`material_gaps` black).
    spp : samples per pixel, k*k for a k x k supersampled reference.
    lights : indices of the lights to include (default: all).
    transparency : wrap the BSDF of every material with ``k_t > 0`` in ``mask`` of opacity
        ``1 - k_t`` (closed objects: on the faces turned towards the eye only, the others
        ``null``, with an absorbing medium inside when ``absorption > 0``; see the module
        docstring) and use ``volpath`` with ``max_depth = 2`` (direct light seen through
        the masks, which are null interactions, not bounces). Otherwise transparent
        materials are opaque, as in the raster's opaque methods.

    The dictionary's ``integrator`` is otherwise Mitsuba's ``direct`` with one emitter
    sample and no BSDF sample: exact for scenes with one light (with several it picks one
    light per sample); :func:`validation.reference` uses its own integrator instead.
    """
    from .variant import mitsuba

    if not isinstance(scene, Scene):
        raise SceneError(f"to_mitsuba: expected a raster.Scene, got {type(scene).__name__}")
    if plugins not in PLUGIN_SETS:
        raise SceneError(f"to_mitsuba plugins: expected one of {', '.join(PLUGIN_SETS)}, got {plugins!r}")
    spp = check_spp(spp)
    chosen = range(len(scene.lights)) if lights is None else list(lights)
    for i in chosen:
        if not (isinstance(i, (int, np.integer)) and 0 <= i < len(scene.lights)):
            raise SceneError(f"to_mitsuba lights: expected indices 0..{len(scene.lights) - 1}, got {i!r}")
    mi = mitsuba()
    result = {
        "type": "scene",
        "camera": mitsuba_objects(mi, sensor(scene.camera, spp, "grid")),
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
    }
    emitters, carried = {}, {}
    for i in chosen:
        for key, emitter in light_emitters(scene, i, plugins).items():
            if emitter["type"] != "area":
                emitters[key] = emitter
                continue
            surface = [k for k, obj in enumerate(scene.objects) if obj.emits_for == i]
            if not surface:
                raise SceneError(f"to_mitsuba: light {i}'s twin is an area emitter, but the light has no surface")
            carried[surface[0]] = {**emitter, "id": key}
    reserved = set(result) | {light_key(i) for i in range(len(scene.lights))} | set(emitters) | {"ambient"}
    tri = scene.triangles                   # the raster's back-face test: faces turned towards the eye
    towards = np.einsum("ij,ij->i", tri.world[:, 0] - scene.camera.eye, tri.cross) < 0
    for k, obj in enumerate(scene.objects):
        bsdf = _bsdf(mi, obj, plugins, transparency)
        if transparency and obj.material.kt > 0 and not obj.two_sided:
            shapes = _one_layer(mi, obj, bsdf, towards[tri.object == k])
        else:
            shapes = {obj.name: mesh_shape(mi, obj, bsdf, carried.get(k))}
        for key, shape in shapes.items():
            if key in reserved or key in result:
                raise SceneError(f"to_mitsuba: object name {key!r} is reserved in the Mitsuba scene dictionary")
            result[key] = shape
    if transparency and is_transparent(scene):
        result["integrator"] = {"type": "volpath", "max_depth": 2}
    result.update(emitters)
    if plugins == "physical" and np.any(scene.ambient > 0):
        result["ambient"] = {"type": "constant", "radiance": {"type": "rgb", "value": scene.ambient.tolist()}}
    return result


def _bsdf(mi, obj, plugins, transparency):
    m = obj.material
    if plugins == "textbook":
        bsdf = {"type": "textbook", "kd": m.kd.tolist(), "ks": m.ks.tolist(), "ns": m.ns, "specular": m.specular,
                "two_sided": obj.two_sided}
    else:
        bsdf = {"type": "diffuse", "reflectance": rgb(m.kd if has_physical_twin(m) else np.zeros(3))}
        if obj.two_sided:
            bsdf = {"type": "twosided", "material": bsdf}
    if transparency and m.kt > 0:
        bsdf = {"type": "mask", "opacity": rgb([1.0 - m.kt] * 3), "material": bsdf}
    return mi.load_dict(bsdf)


def _one_layer(mi, obj, bsdf, entry) -> dict:
    """A closed transparent object's twin (see the module docstring): {key: shape} for its
    faces where ``entry`` (M,) holds, turned towards the eye (masked ``bsdf``), and the
    others (``null``), each with the absorbing interior when the material absorbs; a part
    without faces is left out."""
    mesh, a = obj.mesh, obj.material.absorption
    interior = mi.load_dict({"type": "homogeneous", "sigma_t": a, "albedo": 0.0}) if a > 0 else None
    parts = {obj.name: (entry, bsdf), f"{obj.name} exit": (~entry, mi.load_dict({"type": "null"}))}
    return {key: mesh_shape(mi, obj, part_bsdf, faces=mesh.faces[faces], name=key, interior=interior)
            for key, (faces, part_bsdf) in parts.items() if faces.any()}
