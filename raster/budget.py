"""The memory budget: what a render or a tessellation will need, estimated before it is
allocated, and refused beyond the budget with a :class:`raster.SceneError` that gives
the estimate and the option that raises the budget (instead of a MemoryError part way).

A render's estimate is a sum of measured costs (peak bytes under ``tracemalloc``, rounded
up) times what the scene holds: the image's pixels and lights, the triangles the
camera sees, the scene's triangle table when it is not built yet, and, for methods that
keep fragment lists (the A-buffer), the fragments the triangles' areas and outlines
come to in the image, at most the method's own ``max_fragments``. A budget is a number
of bytes or a text such as ``"8G"``, ``"512 MiB"`` or ``"2e9"``.
"""

from __future__ import annotations

import re

import numpy as np

from . import composite
from .arrays import clipped_extent
from .errors import SceneError

#: The default budget: sized for a machine of 24 GiB shared by two processes.
DEFAULT = 8 * 2**30
#: Bytes per pixel of an opaque render (output buffers, depth keys, the fragments at the
#: pixel centres), per light (its shadow AOV), and per light again with ``per_light``.
PIXEL, LIGHT_PIXEL, PER_LIGHT_PIXEL = 64, 5, 14
#: Bytes per image-space triangle (object-space output, interpolation planes, a method's tables).
TRIANGLE = 800
#: Bytes per source triangle for the scene's triangle table (made by the first render)
#: and the object-space stage.
SOURCE_TRIANGLE = 800
#: Bytes per fragment of a method with fragment lists, and per light with ``per_light``.
FRAGMENT, PER_LIGHT_FRAGMENT = 190, 48
#: Bytes per fragment of the lists composited together (at most ``composite.CHUNK`` at a time).
COMPOSITE_FRAGMENT = 700
#: Shading's temporaries for one block of fragments, and per light.
BLOCK, LIGHT_BLOCK = 8 << 20, 1 << 20
#: Bytes per face to tessellate a sphere or a cylinder, smooth or faceted (every face its
#: own vertices and normals).
SMOOTH_FACE, FACETED_FACE = 300, 800

_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse(value, name="memory_budget") -> int:
    """A budget in bytes from an int, a float or a text like "8G", "512MiB", "1.5 GB", "2e9"
    (K, M, G, T are powers of 1024)."""
    number = None
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        number = float(value)
    elif isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9.]+(?:e[0-9]+)?)\s*([kmgt]?)(?:i?b)?\s*", value.lower())
        if match:
            try:
                number = float(match.group(1)) * _UNITS[match.group(2)]
            except ValueError:
                number = None
    if number is None or not np.isfinite(number) or number <= 0:
        raise SceneError(f"{name}: expected a positive size in bytes such as 8G, 512M or 2e9, got {value!r}")
    return int(number)


def size(n: float) -> str:
    """Bytes as a short text: '8.0 GiB', '12.3 MiB', '512 B'."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def check(parts: dict, budget, what: str) -> int:
    """Refuse ``what`` when the estimated ``parts`` {label: bytes} add up to more than
    ``budget`` (None: :data:`DEFAULT`); returns the estimate."""
    limit = DEFAULT if budget is None else parse(budget)
    need = sum(parts.values())
    if need > limit:
        listed = ", ".join(f"{label} {size(n)}" for label, n in parts.items() if n)
        raise SceneError(f"{what} needs about {size(need)} of memory ({listed}), more than the budget of "
                         f"{size(limit)}; raise it with memory_budget=SIZE (raster render --memory-budget SIZE)")
    return need


def tessellation(faces: int, smooth: bool, budget, what: str) -> None:
    """Refuse a tessellation of ``faces`` triangles beyond the budget."""
    check({f"{faces:,} faces": faces * (SMOOTH_FACE if smooth else FACETED_FACE)}, budget, what)


def prepared(scene, method, options: dict, per_light: bool, budget):
    """The object-space stage of ``scene`` (:func:`raster.geometry.prepare`), each step
    checked against the budget before it allocates: the triangle table and object space
    first, then the render of ``method`` with its ``options``."""
    from .geometry import prepare

    if budget is not None:
        parse(budget)
    if "triangles" not in scene.__dict__:                    # the table is not built yet
        check({f"{scene.triangle_count:,} triangles": scene.triangle_count * SOURCE_TRIANGLE}, budget,
              "the scene's triangle table")
    geometry = prepare(scene)
    check(estimate(scene, geometry, method, options, per_light), budget, f"render (hsr={method.name!r})")
    return geometry


def estimate(scene, geometry, method, options: dict, per_light: bool) -> dict:
    """The parts of a render's memory {label: bytes} (see the module docstring)."""
    w, h = scene.camera.size
    lights = len(scene.lights)
    per_pixel = PIXEL + lights * (LIGHT_PIXEL + (PER_LIGHT_PIXEL if per_light else 0))
    parts = {f"{w} x {h} pixels": w * h * per_pixel, f"{len(geometry):,} triangles": len(geometry) * TRIANGLE,
             "shading": BLOCK + lights * LIGHT_BLOCK}
    if method.transparency:
        count, lists = fragments(scene, geometry)
        bound = options.get("max_fragments")
        if isinstance(bound, (int, np.integer)) and not isinstance(bound, bool) and bound > 0:
            count, lists = min(count, int(bound) + 1), min(lists, int(bound) + 1)
        parts[f"{count:,} fragments"] = count * (FRAGMENT + (lights * PER_LIGHT_FRAGMENT if per_light else 0))
        parts["compositing"] = min(lists, composite.CHUNK) * COMPOSITE_FRAGMENT
    return parts


def fragments(scene, geometry) -> tuple[int, int]:
    """About how many (pixel, triangle) pairs the image-space triangles overlap, and how
    many of them are in lists (not one opaque surface over the whole pixel): per triangle
    its area plus its clipped bounding box's width and height plus one, the area at most
    the box's (only the outline's part for an opaque one)."""
    width, height = scene.camera.size
    x, y = geometry.xy[..., 0], geometry.xy[..., 1]
    w, h = clipped_extent(x, width), clipped_extent(y, height)
    area = 0.5 * np.abs((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0]))
    inside, outline = np.minimum(area, w * h), w + h + 1
    transparent = scene.materials["kt"][geometry.object[geometry.source]] > 0
    return int(np.sum(inside + outline)), int(np.sum(outline) + np.sum(inside[transparent]))
