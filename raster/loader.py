"""Scene files: TOML read with the standard library's tomllib (the format: docs/scenes.md).

Every error names the file, the table and the key, and what was expected.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from . import mesh as meshes
from . import validate
from .camera import Camera
from .errors import SceneError, where
from .lights import LIGHT_TYPES
from .scene import Material, Object, Scene

SHAPES = {
    "polygon": {"vertices"},
    "box": {"center", "size"},
    "sphere": {"center", "radius", "smooth", "segments", "rings"},
    "cylinder": {"center", "radius", "height", "axis", "smooth", "segments"},
    "mesh": {"file", "smooth"},
}
TOP_LEVEL = {"camera", "ambient", "background", "material", "object", "light"}


def load_scene(path) -> Scene:
    """Read a scene file; raises :class:`SceneError` with the place of any problem."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise SceneError(f"{path}: scene file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    return scene_from_dict(data, source=str(path), base=path.parent)


def scene_from_dict(data: dict, source: str = "<scene>", base=Path(".")) -> Scene:
    """Build a scene from the parsed TOML tables (the format: docs/scenes.md)."""
    _no_unknown(data, TOP_LEVEL, source, "")
    if "camera" not in data:
        raise SceneError(where(source, "[camera]", "missing table"))
    camera_table = dict(data["camera"]) if isinstance(data["camera"], dict) else data["camera"]
    data = dict(data)
    for key in ("ambient", "background"):
        # Written after [camera] (a common slip), TOML puts these top-level keys in
        # the camera table; take them from there.
        if isinstance(camera_table, dict) and key in camera_table:
            if key in data:
                raise SceneError(where(source, "[camera]", f"key {key!r}", "given both at top level and in [camera]"))
            data[key] = camera_table.pop(key)
    camera = _build(source, "[camera]", camera_table, {"eye", "target", "up", "fov", "size", "near"}, Camera)

    materials = {}
    for i, table in enumerate(_tables(data, "material", source)):
        label = f"[[material]] #{i + 1}"
        name = table.get("name")
        if name in materials:
            raise SceneError(where(source, label, "key 'name'", f"duplicate material name {name!r}"))
        keys = {"name", "kd", "ka", "ks", "ns", "kt", "absorption", "specular"}
        materials[name] = _build(source, label, table, keys, Material)

    objects = []
    for i, table in enumerate(_tables(data, "object", source)):
        label = f"[[object]] {table.get('name', '#' + str(i + 1))!r}"
        objects.append(_object(source, label, table, materials, base))

    lights = []
    for i, table in enumerate(_tables(data, "light", source)):
        label = f"[[light]] #{i + 1}"
        kind = table.get("type", "point")
        if kind not in LIGHT_TYPES:
            raise SceneError(where(source, label, "key 'type'", f"expected one of {', '.join(map(repr, LIGHT_TYPES))}, "
                                   f"got {kind!r}"))
        cls = LIGHT_TYPES[kind]
        rest = {k: v for k, v in table.items() if k != "type"}
        lights.append(_build(source, label, rest, cls.keys, cls))

    try:
        return Scene(camera, objects, lights, ambient=data.get("ambient", (0, 0, 0)),
                     background=data.get("background", (0, 0, 0)))
    except SceneError as exc:
        raise SceneError(where(source, str(exc))) from None


def _tables(data, key, source):
    tables = data.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise SceneError(where(source, key, f"expected an array of tables [[{key}]]"))
    return tables


def _no_unknown(table, allowed, source, label):
    for key in table:
        if key not in allowed:
            listed = ", ".join(sorted(allowed))
            raise SceneError(where(source, label, f"unknown key {key!r} (expected one of: {listed})"))


def _build(source, label, table, allowed, factory, **extra):
    """Call ``factory(**table)``, reporting unknown keys and bad values with their place."""
    if not isinstance(table, dict):
        raise SceneError(where(source, label, "expected a table"))
    _no_unknown(table, allowed, source, label)
    try:
        return factory(**table, **extra)
    except SceneError as exc:
        raise SceneError(where(source, label, _key_hint(str(exc), table), str(exc))) from None
    except TypeError as exc:
        raise SceneError(where(source, label, str(exc))) from None


def _key_hint(message, table):
    """The key a constructor message is about, e.g. 'key 'radius'' for 'sphere radius: ...'."""
    head = message.split(":", 1)[0].split()
    for word in reversed(head):
        if word.strip("'[]") in table:
            return f"key {word.strip(chr(39) + '[]')!r}"
    return ""


def _object(source, label, table, materials, base):
    if not isinstance(table, dict):
        raise SceneError(where(source, label, "expected a table"))
    for key in ("name", "shape"):
        if key not in table:
            raise SceneError(where(source, label, f"missing key {key!r}"))
    shape = table["shape"]
    if shape not in SHAPES:
        raise SceneError(where(source, label, "key 'shape'", f"expected one of {', '.join(SHAPES)}, got {shape!r}"))
    material_name = table.get("material")
    if material_name is None:
        material = Material()
    elif material_name in materials:
        material = materials[material_name]
    else:
        raise SceneError(where(source, label, "key 'material'", f"no [[material]] named {material_name!r}"))
    params = {k: v for k, v in table.items() if k not in ("name", "shape", "material")}
    if shape == "mesh":
        _no_unknown(params, SHAPES["mesh"], source, label)
        if "file" not in params:
            raise SceneError(where(source, label, "missing key 'file'"))
        file = Path(base) / params["file"]
        try:
            mesh = meshes.load(file)
        except SceneError as exc:
            raise SceneError(where(source, label, "key 'file'", str(exc))) from None
        try:
            smooth = validate.boolean(params.get("smooth", True), "mesh smooth")
        except SceneError as exc:
            raise SceneError(where(source, label, "key 'smooth'", str(exc))) from None
        if not smooth:
            mesh = mesh.faceted()
    else:
        mesh = _build(source, label, params, SHAPES[shape], getattr(meshes, shape))
    try:
        return Object(table["name"], mesh, material)
    except SceneError as exc:
        raise SceneError(where(source, label, str(exc))) from None
