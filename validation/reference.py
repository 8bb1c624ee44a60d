"""Mitsuba references for a raster scene: radiance and the per-pixel records.

:func:`reference` renders the scene once at the exact pixel centres with
:func:`validation.plugins.reference_integrator`: object ids by ``scene.ray_intersect``
(shapes mapped back to objects by ``shape.id()``), the face (``prim_index``), depth as
the distance from the eye to ``si.p``, per-light shadow fractions from shadow rays spawned
at the visible points (``spawn_ray_to``, on through transparent surfaces), and radiance
with or without those shadows.
A k x k supersampled radiance (``spp = k*k``) is a second render; the records always
come from the 1-spp one.

Each emitter is evaluated at the centre of its 2-D sample space, which is exact for
delta lights and for the textbook twin of an area light (one delta emitter per
sample). Mitsuba's own ``area`` emitter needs many samples: ``emitter_samples = k``
evaluates every emitter on a k x k grid of its sample space at every pixel centre, the
cell centres or, with ``seed``, one uniform random point per cell (stratified Monte
Carlo, whose noise shows between seeds). With ``seed``, a k x k supersampled radiance is
stratified Monte Carlo over each pixel and each light together: its pixel grid is
jittered (Mitsuba's ``stratified`` sampler seeded with ``seed``) and each camera sample
shifts the emitter grid by its own next 2-D sample (mod 1), so that every sample of a
pixel sees its own copy of the grid; two seeds give two independent estimates.

:func:`direct` renders with Mitsuba's own ``direct`` integrator, one light at a time
(with several lights it would pick one at random per sample), and sums: the
independent check that the plugins under Mitsuba's integrator give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from raster import Scene, SceneError, validate

from .translate import PLUGIN_SETS, check_spp, light_emitters, to_mitsuba


@dataclass
class Reference:
    """A Mitsuba reference; arrays are (H, W, ...) with row 0 at the top, float64.

    rgb : (H, W, 3) radiance, shadowed or not as asked (``settings["shadows"]``).
    unshadowed : (H, W, 3) the local model with no shadow rays (the raster's model today).
    shadowed : (H, W, 3) the same with every light's shadow rays honoured.
    lights : (H, W, L, 3) each light's contribution, unshadowed, without the ambient term.
    object_id : (H, W) int32 index into ``scene.objects``, -1 = background.
    face : (H, W) int32 triangle index in the object's mesh, -1 = background.
    depth : (H, W) distance from the eye to the visible point, inf = background.
    position, normal : (H, W, 3) the visible point and the shading normal used (0 = none).
    shadow : (H, W, L) the blocked fraction of light i's shadow rays from the visible point
        (0 or 1 for a point light behind opaque occluders, ``1 - prod k_t`` behind
        transparent ones, the blocked share of an area light's samples).
    settings : what made it (plugins, spp, shadows, emitter samples, seed, variant).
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


def centred(scene) -> tuple[Scene, np.ndarray]:
    """``scene`` moved to the raster's shading frame (``raster.geometry.SourceTriangles.frame``:
    the scene's centre where it lies farther from the origin than its own size, else the
    origin), and that frame. Mitsuba renders in float32: a scene far from the origin is
    given to it where its digits survive, and what a reference keeps of the world (the
    visible points' ``position``) is moved back."""
    frame = scene.triangles.frame
    return (scene.moved(-frame) if frame.any() else scene), frame


def _check(scene, plugins):
    if not isinstance(scene, Scene):
        raise SceneError(f"reference: expected a raster.Scene, got {type(scene).__name__}")
    if plugins not in PLUGIN_SETS:
        raise SceneError(f"reference plugins: expected one of {', '.join(PLUGIN_SETS)}, got {plugins!r}")


def settings(plugins="textbook", spp=1, shadows=False, emitter_samples=1, seed=None) -> dict:
    """The reference settings as a dictionary (part of the cache key, with the variant)."""
    from .variant import chosen

    return {"plugins": plugins, "spp": check_spp(spp), "shadows": bool(shadows),
            "emitter_samples": validate.number(emitter_samples, "reference emitter_samples", low=1, integer=True),
            "seed": None if seed is None else validate.number(seed, "reference seed", low=0, integer=True),
            "variant": chosen().variant}


def emitter_grid(k: int, seed=None) -> np.ndarray:
    """(k*k, 2) points of a k x k grid over the unit square: the cell centres, or with
    ``seed`` one uniform random point in each cell."""
    cells = np.stack(np.meshgrid(np.arange(k), np.arange(k), indexing="ij"), axis=-1).reshape(-1, 2)
    offset = 0.5 if seed is None else np.random.default_rng(seed).random(cells.shape)
    return (cells + offset) / k


def integrator_for(mi, scene, plugins, shadows, samples, rotate=False):
    """The reference integrator (:func:`validation.plugins.reference_integrator`) for ``scene``:
    its objects, lights, ambient and emission terms; ``samples`` and ``rotate`` as there."""
    from .plugins import reference_integrator

    m = scene.materials
    emitters = [list(light_emitters(scene, i, plugins)) for i in range(len(scene.lights))]
    return reference_integrator(mi, eye=scene.camera.eye, objects=[o.name for o in scene.objects],
                                lights=emitters, ambient=m["ka"] * scene.ambient, background=scene.background,
                                shadows=shadows, emission=m["emission"] if m["emission"].any() else None,
                                samples=samples, transmission=m["kt"], closed=[not o.two_sided for o in scene.objects],
                                rotate=rotate)


def _render(mi, scene, plugins, spp, shadows, samples, seed=None):
    """One render with the reference integrator: (H, W, channels) float64; with ``seed``
    stratified Monte Carlo over pixel and emitter grid (see the module docstring)."""
    d = to_mitsuba(scene, plugins=plugins, spp=spp)
    if seed is not None:
        d["camera"]["sampler"].update(jitter=True, seed=seed)
    integrator = integrator_for(mi, scene, plugins, shadows, samples, rotate=seed is not None)
    image = np.array(mi.render(mi.load_dict(d), integrator=integrator, spp=spp, seed=seed or 0), dtype=np.float64)
    expected = 3 + 9 + 7 * len(scene.lights)
    if image.shape[-1] != expected:
        raise RuntimeError(f"reference render: expected {expected} channels, got {image.shape[-1]}")
    return image


def reference(scene: Scene, plugins: str = "textbook", spp: int = 1, shadows: bool = False,
              emitter_samples: int = 1, seed: int | None = None) -> Reference:
    """Render the Mitsuba reference of ``scene``.

    Parameters
    ----------
    plugins : ``"textbook"`` (exact twin of the raster's local model) or ``"physical"``
        (Mitsuba's ``diffuse``/``point``/``directional``/``area``; point lights without a
        physical twin contribute nothing, see :func:`validation.translate.physical_gaps`).
    spp : k*k samples per pixel for the radiance (records are always at the pixel centres).
    shadows : whether ``rgb`` honours the shadow rays (``shadowed``) or not (``unshadowed``).
    emitter_samples, seed : every emitter evaluated on a k x k grid of its sample space,
        jittered with ``seed`` (see the module docstring); 1 = once, at the centre. With
        ``seed`` and ``spp > 1`` the supersampled radiance is stratified Monte Carlo over
        pixel and light.
    """
    from .variant import mitsuba

    _check(scene, plugins)
    scene, frame = centred(scene)
    config = settings(plugins, spp, shadows, emitter_samples, seed)
    samples = emitter_grid(config["emitter_samples"], config["seed"])
    mi = mitsuba()
    image = _render(mi, scene, plugins, 1, False, samples)
    n = len(scene.lights)
    per_light = image[..., 12:].reshape(image.shape[:2] + (n, 7))
    covered = image[..., 3] >= 0
    shadow = per_light[..., 0]
    lights = per_light[..., 1:4]
    unshadowed = image[..., :3]
    shadowed = unshadowed - np.sum(lights - per_light[..., 4:], axis=2)
    if spp > 1:
        # The supersampled unshadowed radiance; the shadowed one follows from a second pass.
        unshadowed = _render(mi, scene, plugins, spp, False, samples, config["seed"])[..., :3]
        shadowed = _render(mi, scene, plugins, spp, True, samples, config["seed"])[..., :3]
    depth = np.where(covered, image[..., 5], np.inf)
    return Reference(rgb=shadowed if shadows else unshadowed, unshadowed=unshadowed, shadowed=shadowed,
                     lights=lights, object_id=np.rint(image[..., 3]).astype(np.int32),
                     face=np.rint(image[..., 4]).astype(np.int32), depth=depth,
                     position=np.where(covered[..., None], image[..., 6:9] + frame, image[..., 6:9]),
                     normal=image[..., 9:12], shadow=shadow, settings=config)


def direct(scene: Scene, plugins: str = "textbook", spp: int = 1) -> np.ndarray:
    """Direct lighting (H, W, 3) by Mitsuba's ``direct`` integrator, shadows included,
    without the ambient term: one render per light, summed. A light of several emitters
    (an area light's textbook twin) is sampled one emitter at random per pixel sample, and
    an ``area`` emitter by Mitsuba's own light sampling, so those are noisy; Mitsuba adds
    an ``area`` emitter's radiance where the camera sees it."""
    from .variant import mitsuba

    _check(scene, plugins)
    spp = check_spp(spp)
    scene, _ = centred(scene)
    mi = mitsuba()
    cam = scene.camera
    total = np.zeros((cam.height, cam.width, 3))
    for i in range(len(scene.lights)):
        d = to_mitsuba(scene, plugins=plugins, spp=spp, lights=[i])
        d.pop("ambient", None)
        if light_emitters(scene, i, plugins):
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
    scene, _ = centred(scene)
    mi = mitsuba()
    d = to_mitsuba(scene, plugins="physical", spp=spp, lights=[])
    d["integrator"] = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}
    cam = scene.camera
    if "ambient" not in d:
        return np.zeros((cam.height, cam.width, 3))
    return np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)[..., :3]
