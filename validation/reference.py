"""Mitsuba references for a raster scene: radiance and the per-pixel records.

:func:`reference` renders the scene once at the exact pixel centres with
:func:`validation.plugins.reference_integrator`: object ids by ``scene.ray_intersect``
(shapes mapped back to objects by ``shape.id()``), the face (``prim_index``), depth as
the distance from the eye to ``si.p``, per-light shadow fractions from shadow rays spawned
at the visible points (``spawn_ray_to``, on through transparent surfaces), and radiance
with or without those shadows.
A k x k supersampled radiance (``spp = k*k``) is a second render; the records always
come from the 1-spp one.

:func:`direct` renders with Mitsuba's own ``direct`` integrator, one light at a time
(with several lights it would pick one at random per sample), and sums: the
independent check that the plugins under Mitsuba's integrator give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from raster import Scene, SceneError

from .translate import PLUGIN_SETS, check_spp, light_key, to_mitsuba


@dataclass
class Reference:
    """A Mitsuba reference; arrays are (H, W, ...) with row 0 at the top, float64.

    rgb : (H, W, 3) radiance, shadowed or not as asked (``settings["shadows"]``).
    unshadowed : (H, W, 3) the local model with no shadow rays (the raster's model today).
    shadowed : (H, W, 3) the same with every light's shadow ray honoured.
    lights : (H, W, L, 3) each light's contribution, unshadowed, without the ambient term.
    object_id : (H, W) int32 index into ``scene.objects``, -1 = background.
    face : (H, W) int32 triangle index in the object's mesh, -1 = background.
    depth : (H, W) distance from the eye to the visible point, inf = background.
    position, normal : (H, W, 3) the visible point and the shading normal used (0 = none).
    shadow : (H, W, L) the blocked fraction of light i's shadow ray from the visible point:
        1 behind an opaque occluder, ``1 - prod k_t`` behind transparent ones, 0 if it passes.
    settings : what made it (plugins, spp, shadows, variant).
    """

    rgb: np.ndarray
    unshadowed: np.ndarray
    shadowed: np.ndarray
    lights: np.ndarray
    object_id: np.ndarray
    face: np.ndarray
    depth: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    shadow: np.ndarray
    settings: dict = field(default_factory=dict)

    ARRAYS = ("rgb", "unshadowed", "shadowed", "lights", "object_id", "face", "depth", "position", "normal", "shadow")

    @property
    def covered(self) -> np.ndarray:
        return self.object_id >= 0


def _check(scene, plugins):
    if not isinstance(scene, Scene):
        raise SceneError(f"reference: expected a raster.Scene, got {type(scene).__name__}")
    if plugins not in PLUGIN_SETS:
        raise SceneError(f"reference plugins: expected one of {', '.join(PLUGIN_SETS)}, got {plugins!r}")


def settings(plugins="textbook", spp=1, shadows=False) -> dict:
    """The reference settings as a dictionary (part of the cache key, with the variant)."""
    from .variant import chosen

    return {"plugins": plugins, "spp": check_spp(spp), "shadows": bool(shadows), "variant": chosen().variant}


def _render(mi, scene, plugins, spp, shadows):
    """One render with the reference integrator: (H, W, channels) float64."""
    from .plugins import reference_integrator

    mi_scene = mi.load_dict(to_mitsuba(scene, plugins=plugins, spp=spp))
    ambient = scene.materials["ka"] * scene.ambient
    closed = [not o.two_sided for o in scene.objects]
    integrator = reference_integrator(mi, eye=scene.camera.eye, objects=[o.name for o in scene.objects],
                                      lights=[light_key(i) for i in range(len(scene.lights))], ambient=ambient,
                                      background=scene.background, shadows=shadows,
                                      transmission=scene.materials["kt"], closed=closed)
    image = np.array(mi.render(mi_scene, integrator=integrator, spp=spp), dtype=np.float64)
    expected = 3 + 9 + 4 * len(scene.lights)
    if image.shape[-1] != expected:
        raise RuntimeError(f"reference render: expected {expected} channels, got {image.shape[-1]}")
    return image


def reference(scene: Scene, plugins: str = "textbook", spp: int = 1, shadows: bool = False) -> Reference:
    """Render the Mitsuba reference of ``scene``.

    Parameters
    ----------
    plugins : ``"textbook"`` (exact twin of the raster's local model) or ``"physical"``
        (Mitsuba's ``diffuse``/``point``/``directional``; point lights without a physical
        twin contribute nothing, see :func:`validation.translate.physical_gaps`).
    spp : k*k samples per pixel for the radiance (records are always at the pixel centres).
    shadows : whether ``rgb`` honours the shadow rays (``shadowed``) or not (``unshadowed``).
    """
    from .variant import mitsuba

    _check(scene, plugins)
    config = settings(plugins, spp, shadows)
    mi = mitsuba()
    image = _render(mi, scene, plugins, 1, False)
    n = len(scene.lights)
    per_light = image[..., 12:].reshape(image.shape[:2] + (n, 4)) if n else np.zeros(image.shape[:2] + (0, 4))
    covered = image[..., 3] >= 0
    shadow = per_light[..., 0]
    lights = per_light[..., 1:]
    unshadowed = image[..., :3]
    shadowed = unshadowed - np.sum(shadow[..., None] * lights, axis=2)
    if spp > 1:
        # The supersampled unshadowed radiance; the shadowed one follows from a second pass.
        unshadowed = _render(mi, scene, plugins, spp, False)[..., :3]
        shadowed = _render(mi, scene, plugins, spp, True)[..., :3]
    depth = np.where(covered, image[..., 5], np.inf)
    return Reference(rgb=shadowed if shadows else unshadowed, unshadowed=unshadowed, shadowed=shadowed,
                     lights=lights, object_id=np.rint(image[..., 3]).astype(np.int32),
                     face=np.rint(image[..., 4]).astype(np.int32), depth=depth, position=image[..., 6:9],
                     normal=image[..., 9:12], shadow=shadow, settings=config)


def direct(scene: Scene, plugins: str = "textbook", spp: int = 1) -> np.ndarray:
    """Direct lighting (H, W, 3) by Mitsuba's ``direct`` integrator, shadows included,
    without the ambient term: one render per light, summed."""
    from .variant import mitsuba

    _check(scene, plugins)
    spp = check_spp(spp)
    mi = mitsuba()
    cam = scene.camera
    total = np.zeros((cam.height, cam.width, 3))
    for i in range(len(scene.lights)):
        d = to_mitsuba(scene, plugins=plugins, spp=spp, lights=[i])
        d.pop("ambient", None)
        if light_key(i) in d:
            total += np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)[..., :3]
    return total


def ambient_environment(scene: Scene, spp: int = 1) -> np.ndarray:
    """The physical twin of the ambient term (H, W, 3): Mitsuba's ``constant`` environment
    of radiance ``I_a`` on ``diffuse`` surfaces, rendered by ``direct`` with BSDF sampling
    only (no lights). Each cosine-weighted sample that escapes returns exactly
    ``k_d I_a``, so on an unoccluded convex object it equals ``k_a I_a`` when
    ``k_a = k_d``; elsewhere it is the physically occluded, noisy value."""
    from .variant import mitsuba

    _check(scene, "physical")
    spp = check_spp(spp)
    mi = mitsuba()
    d = to_mitsuba(scene, plugins="physical", spp=spp, lights=[])
    d["integrator"] = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
    cam = scene.camera
    if "ambient" not in d:
        return np.zeros((cam.height, cam.width, 3))
    return np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)[..., :3]
