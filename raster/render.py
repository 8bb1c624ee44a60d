"""``raster.render``: the stages in order, with no method-specific branches.

object space (``raster.geometry.prepare``) -> visibility (a ``raster.hsr`` method:
fragments) -> shadows (a ``raster.shadows`` method) -> surface points and shading (a
``raster.shading`` mode, in blocks of fragments) -> composite (``raster.composite``:
one fragment per pixel, or weights from coverage and transparency) -> :class:`Image`.
"""

from __future__ import annotations

import warnings

import numpy as np

from . import budget, composite
from . import hsr as hsr_methods
from . import shading as shading_modes
from . import shadows as shadow_methods
from .errors import SceneError
from .image import Image
from .scene import Scene, is_transparent
from .shading import Frame
from .surface import blocks

#: The hidden-surface methods' names (the registry is ``raster.hsr.METHODS``).
METHODS = tuple(hsr_methods.METHODS)


class TransparencyWarning(UserWarning):
    """A method that resolves opaque surfaces only was given transparent materials (k_t > 0)."""


def render(scene: Scene, hsr: str = "zbuffer", shading: str = "phong", shadows: str = "none", *,
           per_light: bool = False, memory_budget=None, **options) -> Image:
    """Render ``scene``.

    Parameters
    ----------
    hsr : the hidden-surface method, a name in ``raster.hsr.METHODS`` (zbuffer, scanline,
        warnock, abuffer, backface), or ``"auto"`` for the cheapest method exact for the
        scene (``raster.plan``; the plan and its reasons are in ``stats["choice"]``).
    shading : ``"flat"``, ``"gouraud"``, ``"phong"``, or ``"auto"`` (as for ``hsr``).
    shadows : a name in ``raster.shadows.SHADOWS``: ``"none"``, ``"map"`` (shadow maps from
        each light by the project's Z-buffer) or ``"volume"`` (Crow's shadow volumes, exact
        for polygons; transparent occluders pass k_t of the light), or ``"auto"`` (as for
        ``hsr``: none where no occluder can shadow a visible point).
    per_light : also return each light's contribution (``Image.per_light``).
    memory_budget : refuse, before allocating, a render estimated to need more memory
        (bytes, or a text such as ``"16G"``; default ``raster.budget.DEFAULT``, 8 GiB).
    options : keyword options of the chosen method or shadow method, e.g.
        ``split_intersections`` (scanline: False keeps the textbook method that compares
        depths once per span and fails on interpenetrating polygons),
        ``max_fragments`` (abuffer: refuse scenes with more fragments than this) and
        ``map_resolution`` (map); every option is listed below.
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"render: expected a raster.Scene, got {type(scene).__name__}")
    choice = None
    if "auto" in (hsr, shading, shadows):
        from .plan import plan

        choice = plan(scene, given={key: value for key, value in
                                    (("hsr", hsr), ("shading", shading), ("shadows", shadows)) if value != "auto"})
        hsr = choice.hsr if hsr == "auto" else hsr
        shading = choice.shading if shading == "auto" else shading
        shadows = choice.shadows if shadows == "auto" else shadows
    method = hsr_methods.get(hsr)
    mode = shading_modes.get(shading)
    shadow_method = shadow_methods.get(shadows)
    method_options, shadow_options = _route(options, method, shadow_method)
    if not isinstance(per_light, bool):
        raise SceneError(f"render per_light: expected True or False, got {per_light!r}")
    if not method.transparency and is_transparent(scene):
        names = [repr(o.name) for o in scene.objects if o.material.kt > 0]
        listed = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        warnings.warn(f"hsr={hsr!r} resolves opaque surfaces only: transparent materials (k_t > 0) of {listed} "
                      f"are rendered opaque; use hsr=\"abuffer\" for transparency", TransparencyWarning, stacklevel=2)

    geometry = budget.prepared(scene, method, method_options, per_light, memory_budget)
    fragments = method.visible(scene, geometry, **method_options)
    shadow_pass = shadow_method(scene, geometry, fragments, memory_budget=memory_budget, **shadow_options)
    frame = Frame(scene, geometry, fragments, shadow_pass, per_light)
    out = _Output(scene, per_light)
    shading_mode = mode(frame)
    if fragments.coverage is None:
        for rows, pts in blocks(geometry, fragments):
            out.write(fragments.pixel[rows], pts, shading_mode.shade(pts), frame, colour=True)
    else:
        _composite(frame, fragments, shading_mode.shade, out)
    stats = {"triangles": scene.triangle_count, "culled": geometry.culled, "clipped": geometry.clipped,
             "drawn": len(geometry), "hsr": hsr, "shading": shading, "shadows": shadows, **fragments.stats,
             **getattr(frame.shadows, "stats", {})}
    if choice is not None:
        stats["choice"] = choice
    return out.image(scene, fragments, geometry, stats, shading_mode.normals)


def _options_doc() -> str:
    """The keyword options of every method and shadow method, from their ``options``."""
    lines = [f"    {key} ({kind}={owner.name!r}): {doc}" for kind, owners in (("hsr", hsr_methods.METHODS.values()),
                                                                            ("shadows", shadow_methods.SHADOWS.values()))
             for owner in owners for key, doc in owner.options.items()]
    return "\n    Options\n    -------\n" + "\n".join(lines) + "\n"


if render.__doc__:                      # None under python -OO
    render.__doc__ += _options_doc()


def _route(options, method, shadow_method):
    """Split ``render``'s keyword options between the method and the shadow method."""
    method_options, shadow_options = {}, {}
    for key, value in options.items():
        if key in method.options:
            method_options[key] = value
        elif key in shadow_method.options:
            shadow_options[key] = value
        else:
            owners = [f"hsr={m.name!r}" for m in hsr_methods.METHODS.values() if key in m.options]
            owners += [f"shadows={s.name!r}" for s in shadow_methods.SHADOWS.values() if key in s.options]
            if owners:
                raise SceneError(f"render {key}: applies to {' or '.join(owners)} only, not hsr={method.name!r}, "
                                 f"shadows={shadow_method.name!r}")
            raise SceneError(f"render: unknown option {key!r}")
    return method_options, shadow_options


def _composite(frame, fragments, shade, out):
    """Shade every fragment, weigh them by coverage and transparency, and take the AOVs
    from the fragments at the pixel centres."""
    scene, geometry = frame.scene, frame.geometry
    n_lights = len(scene.lights)
    values = np.empty((len(fragments), 3 * (1 + (n_lights if out.per_light is not None else 0))), dtype=np.float32)
    for rows, pts in blocks(geometry, fragments):
        shaded = shade(pts)
        values[rows, :3] = shaded.rgb.T
        if shaded.parts is not None:
            values[rows, 3:] = shaded.parts.reshape(-1, len(pts)).T
    surface = geometry.object[geometry.source[fragments.triangle]]
    opacity = 1.0 - scene.materials["kt"][surface]
    weight, left = composite.coverage_weights(fragments, opacity, surface)
    background = np.concatenate([scene.background, np.zeros(values.shape[1] - 3)])
    blended = composite.blend(fragments, weight, left, values, background)
    out.rgb[:] = blended[:, :3].T
    if out.per_light is not None:
        out.per_light[:] = np.moveaxis(blended[:, 3:].reshape(len(blended), n_lights, 3), 0, -1)
    centre = fragments.centres
    for rows, pts in blocks(geometry, centre):
        out.write(centre.pixel[rows], pts, shade(pts), frame, colour=False)


class _Output:
    """The image's buffers, flat over pixels and with each colour or vector component
    stored apart, filled block by block."""

    def __init__(self, scene, per_light):
        w, h = scene.camera.size
        n, n_lights = w * h, len(scene.lights)
        self.size = (w, h)
        self.rgb = np.empty((3, n), dtype=np.float32)
        for k in range(3):
            self.rgb[k].fill(scene.background[k])
        self.depth = np.full(n, np.inf, dtype=np.float32)
        self.object_id = np.full(n, -1, dtype=np.int32)
        self.shadow = np.zeros((n_lights, n), dtype=np.float32)
        self.per_light = np.zeros((n_lights, 3, n), dtype=np.float32) if per_light else None

    def write(self, pixel, pts, shaded, frame, colour: bool):
        """Store a block's AOVs at ``pixel`` and, with ``colour``, its radiance."""
        if colour:
            _scatter(self.rgb, pixel, shaded.rgb)
            if shaded.parts is not None:
                for i in range(len(shaded.parts)):
                    _scatter(self.per_light[i], pixel, shaded.parts[i])
        self.depth[pixel] = pts.depth
        self.object_id[pixel] = pts.object
        if shaded.blocked is not None:
            _scatter(self.shadow, pixel, shaded.blocked)

    def image(self, scene, fragments, geometry, stats, shading_normals) -> Image:
        w, h = self.size
        n_lights = len(scene.lights)
        return Image(rgb=np.moveaxis(self.rgb.reshape(3, h, w), 0, -1), depth=self.depth.reshape(h, w),
                     object_id=self.object_id.reshape(h, w), shading_normals=shading_normals,
                     shadow=np.moveaxis(self.shadow.reshape(n_lights, h, w), 0, -1),
                     per_light=None if self.per_light is None else
                     np.moveaxis(self.per_light.reshape(n_lights, 3, h, w), (0, 1), (-2, -1)),
                     scene=scene, fragments=fragments, geometry=geometry, stats=stats)


def _scatter(planes, pixel, values):
    """``planes[k][pixel] = values[k]`` for each plane k (one fancy assignment each: fast)."""
    for k in range(len(planes)):
        planes[k][pixel] = values[k]
