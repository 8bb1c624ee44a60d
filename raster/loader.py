"""Scene files: TOML read with the standard library's tomllib (the format: docs/scenes.md).

Every value's type and shape is checked, key by key (the ``*_KINDS`` tables), before
anything else reads it; the constructors then check ranges and relations. Every error
is one line naming the file, the table and the key, and what was expected; a file that
cannot be read, decoded (UTF-8) or parsed is named with the line and column.
"""

from __future__ import annotations

import inspect
import re
import tomllib
from pathlib import Path

from . import mesh as meshes
from . import validate
from .camera import Camera
from .errors import SceneError, where
from .lights import LIGHT_TYPES
from .scene import Material, Object, Scene

TOP_LEVEL = {"camera", "ambient", "background", "material", "object", "light"}


def _point(value):
    if validate.array(value, "", "3 numbers [x, y, z]").shape != (3,):
        raise SceneError(f"expected 3 numbers [x, y, z], got {validate.show(value)}")


def _colour(value):
    if validate.array(value, "", "a number or 3 numbers [r, g, b]").shape not in ((), (3,)):
        raise SceneError(f"expected a number or 3 numbers [r, g, b], got {validate.show(value)}")


def _number(value):
    validate.number(value, "")


def _integer(value):
    validate.number(value, "", integer=True)


def _size(value):
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                                 for v in value)):
        raise SceneError(f"expected [width, height], two integers, got {validate.show(value)}")


def _attenuation(value):
    if not isinstance(value, str):
        try:
            _point(value)
        except SceneError:
            raise SceneError(f'expected "inverse-square", "none" or [a0, a1, a2], got {validate.show(value)}') from None


def _flaps(value):
    if not isinstance(value, dict):
        raise SceneError(f"expected a table such as {{ x = [-1, 1], z = [0.5, 10] }}, got {validate.show(value)}")
    for axis, bounds in value.items():
        if validate.array(bounds, f"flaps {axis}", "2 numbers [low, high]").shape != (2,):
            raise SceneError(f"flaps {axis}: expected 2 numbers [low, high], got {validate.show(bounds)}")


def _string(value):
    validate.string(value, "")


def _boolean(value):
    validate.boolean(value, "")


def _points(value):
    validate.points(value, "")


CAMERA_KINDS = {"eye": _point, "target": _point, "up": _point, "fov": _number, "size": _size, "near": _number}
SCENE_KINDS = {"ambient": _colour, "background": _colour}
MATERIAL_KINDS = {"name": _string, "kd": _colour, "ka": _colour, "ks": _colour, "ns": _number, "kt": _number,
                  "absorption": _number, "specular": _string}
OBJECT_KINDS = {"name": _string, "shape": _string, "material": _string}
SHAPES = {
    "polygon": {"vertices": _points},
    "box": {"center": _point, "size": _point},
    "sphere": {"center": _point, "radius": _number, "smooth": _boolean, "segments": _integer, "rings": _integer},
    "cylinder": {"center": _point, "radius": _number, "height": _number, "axis": _point, "smooth": _boolean,
                 "segments": _integer},
    "mesh": {"file": _string, "smooth": _boolean},
}
#: Keys of the light types: a light type's keys not listed here are left to its constructor.
LIGHT_KINDS = {"type": _string, "name": _string, "position": _point, "target": _point, "up": _point,
               "direction": _point, "intensity": _colour, "attenuation": _attenuation, "exponent": _number,
               "cutoff": _number, "flaps": _flaps, "vertices": _points, "radiance": _colour, "samples": _integer}


def load_scene(path, memory_budget=None) -> Scene:
    """Read a scene file; raises :class:`SceneError` with the place of any problem.

    ``memory_budget`` bounds the tessellations the file asks for (:mod:`raster.budget`)."""
    path = Path(path)
    return scene_from_dict(read_toml(path), source=str(path), base=path.parent, memory_budget=memory_budget)


def read_toml(path) -> dict:
    """The tables of a TOML file; SceneError names the file and, for bad text, the line and column."""
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{path}: scene file not found") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a directory, not a scene file") from None
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: cannot read the scene file: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SceneError(f"{path}: line {line}, column {column}: not valid UTF-8 (byte 0x{raw[exc.start]:02x}); "
                         f"a scene file is UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        at = re.search(r" \(at line (\d+), column (\d+)\)$", message)
        place = f"line {at.group(1)}, column {at.group(2)}" if at else ""
        raise SceneError(where(path, place, f"not valid TOML: {message[:at.start()] if at else message}")) from None
    except RecursionError:
        raise SceneError(f"{path}: not valid TOML here: arrays or tables nested too deeply") from None


def scene_from_dict(data: dict, source: str = "<scene>", base=Path("."), memory_budget=None) -> Scene:
    """Build a scene from the parsed TOML tables (the format: docs/scenes.md)."""
    _no_unknown(data, TOP_LEVEL, source, "top level")
    if "camera" not in data:
        raise SceneError(where(source, "[camera]", "missing table"))
    camera_table = _table(data["camera"], source, "[camera]")
    top = {k: data[k] for k in SCENE_KINDS if k in data}
    _check(top, SCENE_KINDS, source, "top level")
    for key in SCENE_KINDS:
        # Written after [camera] (a common slip), TOML puts these top-level keys in
        # the camera table; take them from there.
        if key in camera_table:
            if key in top:
                raise SceneError(where(source, "[camera]", f"key {key!r}", "given both at top level and in [camera]"))
            _check({key: camera_table[key]}, SCENE_KINDS, source, "[camera]")
            top[key] = camera_table[key]
    camera_table = {k: v for k, v in camera_table.items() if k not in SCENE_KINDS}
    camera = _build(source, "[camera]", _check(camera_table, CAMERA_KINDS, source, "[camera]"), Camera)

    materials = {}
    for i, table in enumerate(_tables(data, "material", source)):
        label = _label("material", i, table)
        _check(table, MATERIAL_KINDS, source, label, required=("name",))
        if table["name"] in materials:
            raise SceneError(where(source, label, "key 'name'",
                                   f"duplicate material name {validate.show(table['name'])}"))
        materials[table["name"]] = _build(source, label, table, Material)

    objects, names = [], set()
    for i, table in enumerate(_tables(data, "object", source)):
        label = _label("object", i, table)
        objects.append(_object(source, label, table, materials, base, memory_budget))
        if objects[-1].name in names:
            raise SceneError(where(source, label, "key 'name'",
                                   f"duplicate object name {validate.show(objects[-1].name)}"))
        names.add(objects[-1].name)
    if not objects:
        raise SceneError(where(source, "[[object]]", "expected at least one object"))

    lights, light_names = [], set()
    for i, table in enumerate(_tables(data, "light", source)):
        label = _label("light", i, table)
        lights.append(_light(source, label, table))
        name = lights[-1].name or f"light{i}"
        if name in light_names:
            raise SceneError(where(source, label, "key 'name'", f"duplicate light name {validate.show(name)}"))
        light_names.add(name)

    try:
        return Scene(camera, objects, lights, ambient=top.get("ambient", (0, 0, 0)),
                     background=top.get("background", (0, 0, 0)))
    except SceneError as exc:
        raise SceneError(where(source, "top level", _key_hint(str(exc), top), str(exc))) from None


def _label(kind, index, table) -> str:
    """'[[object]] 'ball'' for an object with a usable name, else '[[light]] #3' (counting from 1)."""
    name = table.get("name") if isinstance(table, dict) and kind == "object" else None
    if isinstance(name, str) and name and len(name) <= 60:
        return f"[[{kind}]] {name!r}"
    return f"[[{kind}]] #{index + 1}"


def _table(value, source, label) -> dict:
    if not isinstance(value, dict):
        raise SceneError(where(source, label, f"expected a table, got {validate.show(value)}"))
    return value


def _tables(data, key, source):
    tables = data.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise SceneError(where(source, f"[[{key}]]", f"expected an array of tables [[{key}]], got "
                               f"{validate.show(tables)}"))
    return tables


def _no_unknown(table, allowed, source, label):
    for key in table:
        if key not in allowed:
            listed = ", ".join(sorted(allowed))
            raise SceneError(where(source, label, f"unknown key {validate.show(key)} (expected one of: {listed})"))


def _check(table, kinds, source, label, required=()) -> dict:
    """``table`` after checking it has only the keys of ``kinds``, the ``required`` ones
    among them, and each of the type and shape its kind says."""
    _table(table, source, label)
    for key in required:
        if key not in table:
            raise SceneError(where(source, label, f"missing key {key!r}"))
    _no_unknown(table, kinds, source, label)
    for key, value in table.items():
        try:
            kinds[key](value)
        except SceneError as exc:
            raise SceneError(where(source, label, f"key {key!r}", str(exc))) from None
    return table


def _build(source, label, table, factory, **extra):
    """``factory(**table, **extra)``, its errors reported with their place; keys it needs
    that the table lacks are named first."""
    missing = [name for name, p in inspect.signature(factory).parameters.items()
               if p.default is p.empty and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
               and name not in table and name not in extra]
    if missing:
        raise SceneError(where(source, label, f"missing key {missing[0]!r}"))
    try:
        return factory(**table, **extra)
    except SceneError as exc:
        raise SceneError(where(source, label, _key_hint(str(exc), table), str(exc))) from None


def _key_hint(message, table):
    """The key a constructor message is about, e.g. 'key 'radius'' for 'sphere radius: ...'."""
    head = message.split(":", 1)[0].split()
    for word in reversed(head):
        key = word.strip("'[],=")
        if key in table:
            return f"key {key!r}"
    return ""


def _light(source, label, table):
    kind = table.get("type", "point")
    try:
        validate.choice(kind, "", list(LIGHT_TYPES))
    except SceneError as exc:
        raise SceneError(where(source, label, "key 'type'", str(exc))) from None
    cls = LIGHT_TYPES[kind]
    kinds = {key: LIGHT_KINDS.get(key, lambda value: None) for key in cls.keys | {"type"}}
    rest = {k: v for k, v in _check(table, kinds, source, label).items() if k != "type"}
    return _build(source, label, rest, cls)


def _object(source, label, table, materials, base, memory_budget):
    _check({k: v for k, v in _table(table, source, label).items() if k in OBJECT_KINDS}, OBJECT_KINDS, source, label,
           required=("name", "shape"))
    shape = table["shape"]
    if shape not in SHAPES:
        raise SceneError(where(source, label, "key 'shape'", f"expected one of {', '.join(map(repr, SHAPES))}, "
                               f"got {validate.show(shape)}"))
    _check(table, {**OBJECT_KINDS, **SHAPES[shape]}, source, label)
    material_name = table.get("material")
    if material_name is not None and material_name not in materials:
        raise SceneError(where(source, label, "key 'material'", f"no [[material]] named {material_name!r}"))
    material = materials.get(material_name, Material())
    params = {k: v for k, v in table.items() if k not in OBJECT_KINDS}
    if shape == "mesh":
        if "file" not in params:
            raise SceneError(where(source, label, "missing key 'file'"))
        try:
            mesh = meshes.load(Path(base) / params["file"])
            if not params.get("smooth", True):
                mesh = mesh.faceted()
        except SceneError as exc:
            raise SceneError(where(source, label, "key 'file'", str(exc))) from None
    else:
        extra = {"memory_budget": memory_budget} if shape in ("sphere", "cylinder") else {}
        mesh = _build(source, label, params, getattr(meshes, shape), **extra)
    try:
        return Object(table["name"], mesh, material)
    except SceneError as exc:
        raise SceneError(where(source, label, _key_hint(str(exc), table), str(exc))) from None
