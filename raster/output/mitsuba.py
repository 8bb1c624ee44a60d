"""A raster scene as a plain Mitsuba 3 scene, for rendering it physically based: only
Mitsuba's own plugins, as a dictionary (:func:`to_mitsuba`, for ``mi.load_dict``) or as
an XML file with PLY meshes (:func:`write_mitsuba_xml`, for ``mi.load_file`` or the
``mitsuba`` command). What has no built-in counterpart is replaced or left out and named
(:func:`mitsuba_gaps`, and a :class:`MitsubaGapWarning` per line), never dropped silently.

* Shapes: one per object, with the object's name as its id (``shape.id()``), the same
  float32 vertices and faces in mesh order (``prim_index`` is the raster's face index);
  vertex normals for smooth objects, face normals for faceted ones (a ``mi.Mesh`` in the
  dictionary, a binary PLY file in the XML's ``<name>_meshes/`` folder). Open meshes are
  two-sided (``twosided``).
* Camera: ``perspective``, ``fov`` along x (``fov_axis = "x"``), the same look-at and near
  plane; ``hdrfilm`` of the image size (float32 RGB) with a ``box`` filter, so a pixel is
  the average over its own square, centred where the raster samples it. Samplers:
  ``"independent"`` (Mitsuba's default), ``"stratified"`` (a jittered k x k grid per pixel)
  or ``"grid"`` (the k x k cell centres, no jitter: at ``spp = 1`` exactly the pixel centre
  the raster samples; deterministic, for direct light from point-like lights).
* Materials: ``diffuse`` of reflectance ``k_d``. A specular term ``k_s`` adds a Beckmann
  microfacet lobe of a perfect mirror (``roughconductor``, ``material = "none"``) scaled
  by ``k_s``: ``blendbsdf`` of ``diffuse`` ``k_d / (1 - w)`` and the lobe ``k_s / w``,
  ``w = max k_s / (max k_d + max k_s)``, which is ``k_d / pi + k_s`` times the lobe. Its
  roughness follows the usual correspondence of a cosine power to Beckmann's slope,
  ``alpha = sqrt(2 / (n + 2))`` with ``n = ns`` for Blinn's ``(N.H)^ns`` and ``n = 4 ns``
  for Phong's ``(V.R)^ns``: an approximation (named), with the textbook's exponent but a
  physically based highlight. Reflectances above 1 (``k_d + k_s > 1`` in a channel) are
  divided by the largest sum (named). ``k_t > 0``: ``mask`` of opacity ``1 - k_t``
  (a closed object passes two, ``k_t^2``; absorption is left out: named).
* Lights (:meth:`raster.Light.builtin_twin`): a point light is ``point`` of intensity
  ``pi I_l``; a directional light ``directional`` of irradiance ``pi I_l``; Warn's spot is
  ``spot`` of intensity ``pi I_0`` in the same frame, Warn's cutoff and ``cos^p`` as
  Mitsuba's linear ramp of the same power (:func:`raster.lights.spot.warn_as_ramp`); an
  area light is ``area`` of radiance ``L_e`` on its drawn parallelogram (the shape named
  after the light). Attenuation other than 1/d^2 becomes 1/d^2 and flaps are left out
  (named). Emitters are keyed by the lights' names.
* Ambient ``I_a``: a ``constant`` environment of radiance ``I_a`` (``"ambient"``): equal to
  ``k_a I_a`` on an unoccluded convex object with ``k_a = k_d``, occluded elsewhere, and
  seen behind the objects (named). A ``background`` radiance is left out (named).
* Integrator: ``path`` (``max_depth``: -1, unbounded, by default) or ``direct``.

With these factors of pi a diffuse surface under a point or directional light renders
as the raster's ``k_d I_l N.L f(d)``, the same radiance.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .. import validate
from ..errors import SceneError
from ..files import check_target, write_all_atomically
from ..lights.base import LookAt, emitter_list, rgb
from ..scene import Object, Scene

SAMPLERS = ("independent", "stratified", "grid")
INTEGRATORS = ("path", "direct")
#: The sensor's far clipping plane (world units).
FAR_CLIP = 1e7
#: Where the XML's meshes go: this folder beside it, named after the file.
MESH_FOLDER = "{stem}_meshes"


class MitsubaGapWarning(UserWarning):
    """A feature of the scene that the exported Mitsuba scene replaces or leaves out."""


@dataclass(frozen=True)
class Shape:
    """An object's mesh in a scene description: ``bsdf`` and an ``emitter`` dictionary (or
    None); made a ``mi.Mesh`` for a dictionary, a PLY file for XML."""

    obj: Object
    bsdf: dict
    emitter: dict | None = None


# ----------------------------------------------------------------------------- the mapping


def check_spp(spp) -> int:
    """A positive perfect square (the stratified sampler's k x k grid)."""
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1 or int(np.sqrt(spp)) ** 2 != spp:
        raise SceneError(f"spp: expected a perfect square k*k >= 1 (a k x k grid of samples), got {spp!r}")
    return int(spp)


def sampler(kind: str, spp: int) -> dict:
    """The sampler dictionary of ``kind`` (one of :data:`SAMPLERS`, see the module docstring)."""
    if kind == "independent":
        return {"type": "independent", "sample_count": spp}
    return {"type": "stratified", "sample_count": spp, "jitter": kind == "stratified"}


def sensor(camera, spp: int = 1, kind: str = "grid") -> dict:
    """The ``perspective`` sensor of a :class:`raster.Camera` (module docstring), its
    ``to_world`` a :class:`~raster.lights.base.LookAt`."""
    return {"type": "perspective", "fov": camera.fov, "fov_axis": "x", "near_clip": camera.near,
            "far_clip": FAR_CLIP, "to_world": LookAt.of(camera.eye, camera.target, camera.up),
            "film": {"type": "hdrfilm", "width": camera.width, "height": camera.height, "rfilter": {"type": "box"},
                     "pixel_format": "rgb", "component_format": "float32"},
            "sampler": sampler(kind, spp)}


def energy_conserving(kd, ks) -> tuple[np.ndarray, np.ndarray, float]:
    """(k_d, k_s, s): the coefficients divided by ``s = max(1, max over RGB of k_d + k_s)``."""
    kd, ks = np.asarray(kd, dtype=np.float64), np.asarray(ks, dtype=np.float64)
    s = max(1.0, float(np.max(kd + ks)))
    return kd / s, ks / s, s


def beckmann_alpha(ns: float, specular: str) -> float:
    """Beckmann's RMS slope for a cosine power: ``sqrt(2 / (n + 2))``, ``n = ns`` for Blinn
    (N.H) and ``4 ns`` for Phong (V.R, whose angle is about twice the half vector's)."""
    n = 4 * ns if specular == "phong" else ns
    return float(np.sqrt(2 / (n + 2)))


def builtin_bsdf(obj: Object) -> tuple[dict, list[str]]:
    """The BSDF dictionary of one object (module docstring) and what it changes, one line each."""
    m, notes = obj.material, []
    kd, ks, scale = energy_conserving(m.kd, m.ks)
    if scale > 1:
        notes.append(f"k_d + k_s reaches {scale:.4g} > 1 (it would reflect more than it receives): "
                     f"both divided by it")
    diffuse = {"type": "diffuse", "reflectance": rgb(kd)}
    if ks.max() > 0:
        alpha = beckmann_alpha(m.ns, m.specular)
        weight = float(ks.max() / (kd.max() + ks.max()))
        lobe = {"type": "roughconductor", "material": "none", "distribution": "beckmann", "alpha": alpha,
                "specular_reflectance": rgb(ks / weight)}
        bsdf = lobe if weight == 1 else {"type": "blendbsdf", "weight": weight,
                                         "bsdf_0": {**diffuse, "reflectance": rgb(kd / (1 - weight))},
                                         "bsdf_1": lobe}
        cosine = "(V.R)" if m.specular == "phong" else "(N.H)"
        notes.append(f"{m.specular.capitalize()} specular k_s {cosine}^{m.ns:g} approximated by a Beckmann "
                     f"microfacet lobe of roughness {alpha:.4g} and reflectance k_s (a physically based highlight, "
                     f"not the textbook's)")
    else:
        bsdf = diffuse
    if obj.two_sided:
        bsdf = {"type": "twosided", "material": bsdf}
    if m.kt > 0:
        bsdf = {"type": "mask", "opacity": rgb([1.0 - m.kt] * 3), "material": bsdf}
        if not obj.two_sided:
            notes.append(f"k_t = {m.kt:g} as a mask of opacity 1 - k_t on every face: a ray through the closed "
                         f"object passes k_t^2, not the raster's one layer k_t")
        if m.absorption > 0:
            notes.append(f"absorption {m.absorption:g} has no built-in counterpart here: left out")
    return bsdf, notes


def describe(scene: Scene, spp: int, integrator: str = "path", max_depth: int = -1,
             kind: str = "independent") -> tuple[dict, list[str]]:
    """The scene as a Mitsuba scene description in plain values (:class:`Shape` for meshes,
    :class:`~raster.lights.base.LookAt` for transforms) and its gaps, one line each."""
    out = {"type": "scene", "camera": sensor(scene.camera, spp, kind),
           "integrator": {"type": "path", "max_depth": max_depth} if integrator == "path" else {"type": "direct"}}
    gaps, carried = [], {}
    for i, (name, light) in enumerate(zip(scene.light_names, scene.lights)):
        twin, notes = light.builtin_twin()
        emitters = emitter_list(twin)
        gaps += [f"light {i} ({name}): {note}" for note in notes]
        if not emitters:
            gaps.append(f"light {i} ({name}): a {light.kind} light has no built-in counterpart: left out")
        surface = [k for k, obj in enumerate(scene.objects) if obj.emits_for == i]
        for j, emitter in enumerate(emitters):
            if emitter["type"] == "area" and surface:
                carried[surface[0]] = emitter
            elif emitter["type"] == "area":
                gaps.append(f"light {i} ({name}): an area emitter with no surface to carry it: left out")
            else:
                _add(out, name if len(emitters) == 1 else f"{name} {j}", emitter)
    for k, obj in enumerate(scene.objects):
        bsdf, notes = builtin_bsdf(obj)
        gaps += [f"object {obj.name!r}: {note}" for note in notes]
        emitter = carried.get(k)
        if emitter is None and np.any(obj.material.emission > 0):
            emitter = {"type": "area", "radiance": rgb(obj.material.emission)}
            gaps.append(f"object {obj.name!r}: emission as an area emitter, which lights the scene in Mitsuba "
                        f"(the raster's emission lights nothing)")
        if np.any(scene.ambient > 0) and np.any(obj.material.ka != obj.material.kd):
            gaps.append(f"object {obj.name!r}: k_a differs from k_d: the ambient environment is reflected by k_d")
        _add(out, obj.name, Shape(obj, bsdf, emitter))
    if np.any(scene.ambient > 0):
        _add(out, "ambient", {"type": "constant", "radiance": rgb(scene.ambient)})
        gaps.append(f"ambient I_a = {scene.ambient.tolist()} as a constant environment of that radiance: k_a I_a "
                    f"only on unoccluded convex objects (k_a = k_d), less where occluded, and seen behind the objects")
    if np.any(scene.background > 0):
        gaps.append(f"background {scene.background.tolist()} has no built-in counterpart (Mitsuba shows the "
                    f"environment there): left out")
    if integrator == "direct" and np.any(scene.materials["kt"] > 0):
        gaps.append("the direct integrator does not see through masks (transparent materials): use path")
    return out, gaps


def _add(out: dict, key: str, value):
    if key in out:
        raise SceneError(f"to_mitsuba: {key!r} names two things in the Mitsuba scene (objects, lights and "
                         f"'camera', 'integrator', 'ambient', 'type' share one set of ids): rename one")
    out[key] = value


def _options(scene, spp, integrator, max_depth, kind, caller) -> tuple:
    """The checked arguments of :func:`to_mitsuba` and :func:`write_mitsuba_xml`."""
    if not isinstance(scene, Scene):
        raise SceneError(f"{caller}: expected a raster.Scene, got {type(scene).__name__}")
    integrator = validate.choice(integrator, f"{caller} integrator", INTEGRATORS)
    kind = validate.choice(kind, f"{caller} sampler", SAMPLERS)
    if kind == "independent":
        spp = validate.number(spp, f"{caller} spp", low=1, integer=True)
    else:
        spp = check_spp(spp)
    if max_depth is None:
        max_depth = -1
    elif integrator == "direct":
        raise SceneError(f"{caller} max_depth: applies to integrator='path' only")
    else:
        max_depth = validate.number(max_depth, f"{caller} max_depth", low=-1, integer=True)
        if max_depth == 0:
            raise SceneError(f"{caller} max_depth: expected -1 (unbounded) or a depth >= 1, got 0")
    return scene, int(spp), integrator, int(max_depth), kind


def mitsuba_gaps(scene: Scene, integrator: str = "path") -> list[str]:
    """What the exported Mitsuba scene of ``scene`` replaces or leaves out, one line each,
    naming the light or object (empty: nothing)."""
    return describe(*_options(scene, 1, integrator, None, "independent", "mitsuba_gaps")[:3])[1]


def _warn(gaps):
    for gap in gaps:
        warnings.warn(gap, MitsubaGapWarning, stacklevel=3)


def to_mitsuba(scene: Scene, *, spp: int = 64, integrator: str = "path", max_depth: int | None = None,
               sampler: str = "independent") -> dict:
    """``scene`` as a Mitsuba 3 scene dictionary of Mitsuba's own plugins, for ``mi.load_dict``
    (the mapping: the module docstring, or docs/scenes.md).

    Parameters
    ----------
    spp : samples per pixel (a perfect square k*k for ``"stratified"`` and ``"grid"``).
    integrator : ``"path"`` (path tracing, interreflections) or ``"direct"`` (direct light).
    max_depth : the path length of ``"path"``: None or -1 unbounded (Russian roulette), 2
        for direct light and what the camera sees, ...
    sampler : ``"independent"``, ``"stratified"`` (k x k jittered) or ``"grid"`` (k x k
        cell centres; at ``spp = 1`` the raster's pixel centres).

    Shapes are ``mi.Mesh`` objects, so Mitsuba must be installed and a variant set
    (``mitsuba.set_variant``; ``validation.variant.mitsuba()`` picks one that works here).
    Each gap (:func:`mitsuba_gaps`) is also a :class:`MitsubaGapWarning`.
    """
    options = _options(scene, spp, integrator, max_depth, sampler, "to_mitsuba")
    mi = _mitsuba()
    description, gaps = describe(*options)
    _warn(gaps)
    return mitsuba_objects(mi, description)


def write_mitsuba_xml(path, scene: Scene, *, spp: int = 64, integrator: str = "path", max_depth: int | None = None,
                      sampler: str = "independent") -> Path:
    """Write ``scene`` as a Mitsuba 3 XML scene (``version="3.0.0"``) to ``path`` (ending in
    .xml), its meshes as binary PLY files in the folder ``<stem>_meshes`` beside it; returns
    the path. Options and mapping as :func:`to_mitsuba` (``mi.load_file(path)`` gives the
    same scene); Mitsuba is not needed to write it. The gaps are a comment at the top of
    the file and :class:`MitsubaGapWarning`s. Every file is written atomically and moved
    into place only once all are written (files of an earlier export that this one does
    not name are left in the folder)."""
    options = _options(scene, spp, integrator, max_depth, sampler, "write_mitsuba_xml")
    path = check_target(path, ".xml")
    description, gaps = describe(*options)
    folder = path.parent / MESH_FOLDER.format(stem=path.stem)
    files = {}
    for key, value in description.items():
        if isinstance(value, Shape):
            files[key] = f"{folder.name}/{len(files):03d}-{re.sub(r'[^A-Za-z0-9_.-]+', '_', key)[:40]}.ply"
    text = _xml_scene(description, files, gaps)
    made = not folder.exists()
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise SceneError(f"{folder}: cannot make the meshes' folder: {exc.strerror or exc}") from None
    jobs = [(path.parent / name, _writer(ply_bytes(description[key].obj.mesh, key)), ".ply")
            for key, name in files.items()]
    jobs.append((path, _writer(text.encode("utf-8")), ".xml"))
    try:
        write_all_atomically(jobs)
    except BaseException:
        if made and not any(folder.iterdir()):
            folder.rmdir()
        raise
    _warn(gaps)
    return path


def _writer(data: bytes):
    def write(target):
        with open(target, "wb") as f:
            f.write(data)
    return write


# ----------------------------------------------------------------------------- Mitsuba objects


def _mitsuba():
    """The ``mitsuba`` module, with a variant set (else a SceneError saying how)."""
    try:
        import mitsuba as mi
    except ImportError:
        raise SceneError("to_mitsuba: needs Mitsuba 3 (pip install mitsuba); write_mitsuba_xml writes a scene "
                         "file without it") from None
    if mi.variant() is None:
        raise SceneError("to_mitsuba: no Mitsuba variant is set: call mitsuba.set_variant(...) first, e.g. "
                         "'scalar_rgb' (validation.variant.mitsuba() picks one that works on this machine)")
    return mi


def mitsuba_objects(mi, value):
    """A scene description with its :class:`Shape` made ``mi.Mesh`` and its
    :class:`~raster.lights.base.LookAt` made Mitsuba transforms (the rest as it is)."""
    if isinstance(value, Shape):
        return mesh_shape(mi, value.obj, mi.load_dict(mitsuba_objects(mi, value.bsdf)), value.emitter)
    if isinstance(value, LookAt):
        return mi.ScalarTransform4f().look_at(origin=list(value.origin), target=list(value.target),
                                              up=list(value.up))
    if isinstance(value, dict):
        return {key: mitsuba_objects(mi, item) for key, item in value.items()}
    return value


def mesh_shape(mi, obj: Object, bsdf, emitter: dict | None = None, faces=None, name=None, interior=None):
    """``obj``'s mesh (or its ``faces``) as a Mitsuba shape of id ``name`` (default the
    object's name), with ``bsdf``, an area ``emitter`` dictionary and an ``interior`` medium
    if given: float32 vertices, the faces in mesh order, vertex normals only for smooth
    meshes (Mitsuba then uses face normals, as the raster does on faceted ones)."""
    mesh = obj.mesh
    faces = mesh.faces if faces is None else faces
    name = obj.name if name is None else name
    smooth = not mesh.is_faceted
    props = mi.Properties()
    props.set_id(name)
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = mi.load_dict(emitter)
    if interior is not None:
        props["interior"] = interior
    shape = mi.Mesh(name, len(mesh.vertices), len(faces), props=props, has_vertex_normals=smooth)
    params = mi.traverse(shape)
    params["vertex_positions"] = np.ravel(mesh.vertices).astype(np.float32)
    params["faces"] = np.ravel(faces).astype(np.uint32)
    if smooth:
        params["vertex_normals"] = np.ravel(mesh.vertex_normals).astype(np.float32)
    params.update()
    return shape


# ----------------------------------------------------------------------------- XML and PLY


#: The XML element of each plugin type written here (a light type's own emitter: "emitter").
TAGS = {"perspective": "sensor", "hdrfilm": "film", "box": "rfilter", "independent": "sampler",
        "stratified": "sampler", "path": "integrator", "direct": "integrator", "diffuse": "bsdf",
        "twosided": "bsdf", "blendbsdf": "bsdf", "roughconductor": "bsdf", "mask": "bsdf"}


def _xml_scene(description: dict, files: dict, gaps: list[str]) -> str:
    from .exr import program

    said = ["What it replaces or leaves out of the raster scene:"] + [f"- {gap}" for gap in gaps] if gaps else \
        ["It replaces nothing of the raster scene."]
    comment = [f"Mitsuba 3 scene written by {program()}. Load it with mi.load_file(path, optimize=False) to keep",
               "one shape per object, its id the object's name (optimize=True merges meshes that share a material)."] \
        + said
    lines = ['<?xml version="1.0" encoding="utf-8"?>', "<!--"] + \
        [f"    {line}".replace("--", "- -") for line in comment] + ["-->"]
    lines.append('<scene version="3.0.0">')
    for key, value in description.items():
        if key == "type":
            continue
        if isinstance(value, Shape):
            lines += _xml_shape(key, value, files[key], 1)
        else:
            lines += _xml_object(value, 1, ("id", key))
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def _xml_shape(key, shape: Shape, filename: str, depth: int) -> list[str]:
    pad = "    " * depth
    lines = [f'{pad}<shape type="ply" id={quoteattr(key)}>', f'{pad}    <string name="filename" '
             f'value={quoteattr(filename)}/>']
    if shape.obj.mesh.is_faceted:
        lines.append(f'{pad}    <boolean name="face_normals" value="true"/>')
    lines += _xml_object(shape.bsdf, depth + 1, ("name", "bsdf"))
    if shape.emitter is not None:
        lines += _xml_object(shape.emitter, depth + 1, ("name", "emitter"))
    return lines + [f"{pad}</shape>"]


def _xml_object(plugin: dict, depth: int, label: tuple) -> list[str]:
    """A plugin dictionary as an element (``label``: its id or property name)."""
    pad = "    " * depth
    tag = TAGS.get(plugin["type"], "emitter")
    lines = [f'{pad}<{tag} type={quoteattr(plugin["type"])} {label[0]}={quoteattr(label[1])}>']
    for name, value in plugin.items():
        if name != "type":
            lines += _xml_value(name, value, depth + 1)
    return lines + [f"{pad}</{tag}>"]


def _xml_value(name: str, value, depth: int) -> list[str]:
    pad, attr = "    " * depth, quoteattr(name)
    if isinstance(value, LookAt):
        corners = " ".join(f"{k}={quoteattr(_numbers(getattr(value, k)))}" for k in ("origin", "target", "up"))
        return [f"{pad}<transform name={attr}>", f"{pad}    <lookat {corners}/>", f"{pad}</transform>"]
    if isinstance(value, dict) and value.get("type") == "rgb":
        return [f"{pad}<rgb name={attr} value={quoteattr(_numbers(value['value']))}/>"]
    if isinstance(value, dict):
        return _xml_object(value, depth, ("name", name))
    if isinstance(value, (list, tuple)):                     # 3-vectors: positions and directions
        tag = "point" if name == "position" else "vector"
        return [f"{pad}<{tag} name={attr} value={quoteattr(_numbers(value))}/>"]
    if isinstance(value, bool):
        return [f'{pad}<boolean name={attr} value="{str(value).lower()}"/>']
    if isinstance(value, (int, np.integer)):
        return [f'{pad}<integer name={attr} value="{int(value)}"/>']
    if isinstance(value, (float, np.floating)):
        return [f'{pad}<float name={attr} value="{float(value)!r}"/>']
    return [f"{pad}<string name={attr} value={quoteattr(str(value))}/>"]


def _numbers(values) -> str:
    return ", ".join(repr(float(v)) for v in values)


def ply_bytes(mesh, name: str) -> bytes:
    """``mesh`` as a binary little-endian PLY file: float32 ``x y z`` (and ``nx ny nz`` for
    smooth meshes), the faces as ``vertex_indices`` in mesh order."""
    smooth = not mesh.is_faceted
    fields = ["x", "y", "z"] + (["nx", "ny", "nz"] if smooth else [])
    vertices = np.empty(len(mesh.vertices), dtype=[(f, "<f4") for f in fields])
    for k, f in enumerate(fields):
        vertices[f] = (mesh.vertex_normals if k >= 3 else mesh.vertices)[:, k % 3]
    faces = np.empty(len(mesh.faces), dtype=[("n", "u1"), ("v", "<u4", (3,))])
    faces["n"], faces["v"] = 3, mesh.faces
    comment = re.sub(r"\s+", " ", name).encode("ascii", "backslashreplace").decode("ascii")
    header = ["ply", "format binary_little_endian 1.0", f"comment raster object {comment}",
              f"element vertex {len(vertices)}"] + [f"property float {f}" for f in fields] + \
        [f"element face {len(faces)}", "property list uchar uint vertex_indices", "end_header"]
    return ("\n".join(header) + "\n").encode("utf-8") + vertices.tobytes() + faces.tobytes()
