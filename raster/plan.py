"""Model no more than a scene needs: the planner.

:func:`plan` chooses, per scene, the hidden-surface method, the shading mode, the shadow
method with its options and the area lights' sample counts, and says in one sentence per
choice why. It chooses among :func:`candidates`, the configurations that apply to the
scene (the same set ``validation chart`` measures), by a time model and, where asked,
an error model:

* Time: :func:`predicted_seconds`, the model of :mod:`raster.costs` (measured costs of
  the shading modes and shadow methods, and each method's ``Method.cost``).
* Without a target, the cheapest configuration that is exact for the scene: the
  cheapest hidden-surface method whose ``not_exact(scene)`` is None (one closed convex
  object needs only back-face detection, transparency needs the A-buffer); flat or
  Gouraud shading, whichever costs less, when the intensity is constant over every
  polygon (faceted surfaces, lights at infinity, no specular term), else Phong; no shadow
  pass when no occluder can shadow a visible point (:func:`shadow_casters`), else the
  cheapest exact method, Crow's volumes; the area lights' sample counts as the scene gives
  them (they are its model).
* With ``max_error`` (the chart's error: the mean relative radiance error of the covered
  pixels against the pixel-area average, see :func:`image_error`), the cheapest candidate
  whose predicted error is at most ``max_error`` / :data:`SAFETY` (of those predicted to
  cost about as much, within :data:`TIME_TOLERANCE` or :data:`TIME_FLOOR_S`, the most
  accurate). The error is predicted
  from a probe (:func:`predicted_errors`): the scene rendered at :data:`PROBE_SCALE` of
  its size by a few candidates, each differing from a reference configuration in one
  choice only. The error of a choice is its probe's error against that reference:
  shading, shadows and light sampling err over areas, which the probe measures at any
  size; aliasing (one sample per pixel, or the A-buffer's one shading point per fragment,
  from the difference to the average of 2 x 2 samples) lies along edges and depends on
  how well the pixels resolve the scene's features, so it is measured on the image
  itself, up to :data:`ALIASING_WIDTH` pixels wide, and scaled by that width over the
  image's beyond (:func:`_aliasing`). Where coplanar objects overlap,
  which is seen is a tie rule, and another renderer may show the other: their difference
  there is added to every candidate (:func:`_ties`). A candidate's error is
  the sum of its choices'.
* With ``budget_s``, the candidate of least predicted error whose predicted time fits
  (with ``max_error`` too: the cheapest that meets the target, if it fits).

``raster.render(scene, hsr="auto", shading="auto", shadows="auto")`` takes the exact plan.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import validate
from .arrays import bounding_sphere
from . import hsr as hsr_methods
from . import shading as shading_modes
from . import shadows as shadow_methods
from .errors import SceneError
from .mesh import welded
from .scene import Scene, is_transparent

#: Shadow-map settings the candidates try: resolutions at the default bias, a bias too
#: small (acne) and one too large (peter-panning).
MAP_SETTINGS = ({"map_resolution": 256}, {"map_resolution": 1024},
                {"map_resolution": 1024, "map_bias": 0.2, "map_slope_bias": 0.2},
                {"map_resolution": 1024, "map_bias": 4.0, "map_slope_bias": 6.0})
#: Area-light sample counts the candidates try (n: an n x n grid).
AREA_SAMPLES = (1, 2, 4, 8, 16)
#: Candidates whose predicted time exceeds this many seconds are left out.
MAX_SECONDS = 2.0
#: Shadow maps are tried with area lights of at most this many samples per side (a map per sample).
MAP_MAX_SAMPLES = 4
#: The probe's size relative to the image's (at least PROBE_MIN_WIDTH pixels wide).
PROBE_SCALE = 0.5
PROBE_MIN_WIDTH = 48
#: A target is met when the predicted error times this is at most ``max_error``.
SAFETY = 1.25
#: One sample's error over its difference from the 2 x 2 average: 2 if the errors along
#: edges fell as 1/k with k x k samples and kept their sign; measured on the shipped scenes
#: against the 8 x 8 average, 1.0 to 1.5 (median 1.3), as the two samplings' errors are
#: nearly independent. The larger end is taken.
RICHARDSON = 1.5
#: Aliasing is measured on the image at most this many pixels wide (its 2 x 2 average on twice that).
ALIASING_WIDTH = 256
#: Candidates predicted within this share of the cheapest, or this many seconds, cost about
#: the same: of those that meet a target, the most accurate is taken (the time model is no
#: closer than that; a frame of a few milliseconds is mostly fixed costs).
TIME_TOLERANCE, TIME_FLOOR_S = 0.3, 0.002
#: Share of the mean covered unshadowed radiance below which a pixel's error is absolute.
ERROR_FLOOR = 0.01


# ----------------------------------------------------------------------------- configurations


@dataclass(frozen=True)
class Config:
    """One way to render a scene: ``raster.render(config.scene(scene), hsr, shading,
    shadows, **config.render_options)``. ``options`` are render keyword options as sorted
    (name, value) pairs; ``samples`` the area lights' n (None: as the scene says)."""

    hsr: str
    shading: str
    shadows: str
    options: tuple = ()
    samples: int | None = None

    @property
    def render_options(self) -> dict:
        return dict(self.options)

    def scene(self, scene: Scene) -> Scene:
        """``scene`` with its area lights sampled ``samples x samples`` (unchanged for None)."""
        return scene if self.samples is None else with_samples(scene, self.samples)

    def render(self, scene: Scene):
        """Render ``scene`` in this configuration (an :class:`raster.Image`)."""
        from .render import render

        return render(self.scene(scene), self.hsr, self.shading, self.shadows, **self.render_options)

    def as_dict(self) -> dict:
        """{hsr, shading, shadows, the options, samples (where set)}."""
        out = {"hsr": self.hsr, "shading": self.shading, "shadows": self.shadows, **self.render_options}
        if self.samples is not None:
            out["samples"] = self.samples
        return out

    @property
    def label(self) -> str:
        """A short name, e.g. ``zbuffer phong map r1024 b0.2/0.2 n4``."""
        parts = [self.hsr, self.shading, self.shadows]
        opts = self.render_options
        if "map_resolution" in opts:
            parts.append(f"r{opts['map_resolution']}")
        if "map_bias" in opts:
            parts.append(f"b{opts['map_bias']:g}/{opts['map_slope_bias']:g}")
        if opts.get("split_intersections") is False:
            parts.append("unsplit")
        if self.samples is not None:
            parts.append(f"n{self.samples}")
        return " ".join(parts)

    def replace(self, **changes) -> "Config":
        return dataclasses.replace(self, **changes)


def config(hsr, shading, shadows, samples=None, **options) -> Config:
    """A :class:`Config` from keyword options."""
    return Config(hsr, shading, shadows, tuple(sorted(options.items())), samples)


def sampled_lights(scene: Scene) -> list[int]:
    """Indices of the lights with a sample count (the ``samples`` key: area lights)."""
    return [i for i, light in enumerate(scene.lights) if "samples" in light.keys]


def with_samples(scene: Scene, n: int) -> Scene:
    """``scene`` with every light that has a sample count sampled ``n x n``."""
    n = validate.number(n, "plan samples", low=1, integer=True)
    lights = list(scene.lights)
    for i in sampled_lights(scene):
        light = lights[i]
        fields = {**light._fields(), "samples": n, "name": light.name}
        lights[i] = type(light)(**fields)
    return scene.replace(lights=lights)


def sample_count(scene: Scene, samples: int | None) -> int:
    """S, the light samples of ``scene`` in all with area lights at ``samples`` (None: theirs)."""
    total = 0
    for i, light in enumerate(scene.lights):
        grid = light._fields().get("samples") if i in sampled_lights(scene) else None
        n = grid if samples is None or grid is None else samples
        total += 1 if n is None else n * n
    return total


# ----------------------------------------------------------------------------- properties


def fast_method(scene: Scene):
    """The cheapest registered hidden-surface method exact for ``scene`` and the sentences
    on the cheaper ones that are not."""
    passed = []
    for method in sorted(hsr_methods.METHODS.values(), key=lambda m: m.cost):
        why_not = method.not_exact(scene)
        if why_not is None:
            return method, passed
        passed.append(f"not {method.name}: {why_not}")
    raise SceneError("plan: no registered hidden-surface method is exact for the scene")


def constant_per_polygon(scene: Scene) -> list[str]:
    """Why the intensity varies across a polygon (empty: it is constant over every one)."""
    lit = [o for o in scene.objects if o.emits_for is None]
    checks = ((all(o.mesh.is_faceted for o in lit), "curved (smooth-normal) surfaces"),
              (all(light.at_infinity for light in scene.lights), "lights at a finite distance"),
              (all(not np.any(o.material.ks > 0) for o in lit), "specular terms"))
    return [text for ok, text in checks if not ok]


def _segment_distance(p, a, b, ray=False) -> float:
    """Distance from ``p`` to the segment ``a b`` (or, with ``ray``, the ray from a along b)."""
    d = b - a if not ray else b
    t = float(np.dot(p - a, d) / max(np.dot(d, d), 1e-300))
    t = max(t, 0.0) if ray else min(max(t, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def _plane(mesh):
    """(point, unit normal) of a planar mesh, or None when its vertices leave one plane."""
    normal, point = mesh.face_normals[0], mesh.vertices[mesh.faces[0, 0]]
    offsets = (mesh.vertices - point) @ normal
    return (point, normal) if np.abs(offsets).max() <= 1e-9 * max(bounding_sphere(mesh.vertices)[1], 1e-300) else None


def _no_concave_edge(mesh) -> bool:
    """A closed mesh none of whose edges is concave: the far vertex of each face lies behind
    (or on) the plane of the face across the edge from it, the faces' corners welded by
    position (a faceted mesh gives each face its own). O(F log F), unlike a test of every
    vertex against every face."""
    faces, first = welded(mesh.vertices, mesh.faces)
    v = mesh.vertices[first]
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)
    far = np.roll(faces, 1, axis=1).reshape(-1)
    face = np.repeat(np.arange(len(faces)), 3)
    key = np.sort(edges, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, far, face = key[order], far[order], face[order]
    pair = np.nonzero(np.all(key[1:] == key[:-1], axis=1))[0]
    a, b = pair, pair + 1
    normals, size = mesh.face_normals, max(bounding_sphere(v)[1], 1e-300)
    ahead = [np.einsum("ij,ij->i", v[far[j]] - v[key[i, 0]], normals[face[i]]) for i, j in ((a, b), (b, a))]
    return bool(np.all(np.concatenate(ahead) <= 1e-9 * size))


def _self_shadowing(obj) -> bool:
    """Whether an object can shadow itself: not closed without a concave edge, not one plane."""
    if obj.mesh.closed:
        return not _no_concave_edge(obj.mesh)
    return _plane(obj.mesh) is None


def _one_side(plane, receiver, light=None, towards=None) -> bool:
    """Whether the ``receiver`` points and the light (its points, or for a light at infinity
    the unit direction ``towards`` it) lie on one side of ``plane`` (or on it)."""
    point, normal = plane
    side = (receiver - point) @ normal
    tolerance = 1e-9 * max(float(np.linalg.norm(receiver - point, axis=1).max()), 1e-300)
    light_side = (light - point) @ normal if light is not None else np.array([towards @ normal])
    side = np.concatenate([side, np.where(np.abs(light_side) <= tolerance, 0.0, light_side)])
    return bool(np.all(side >= -tolerance) or np.all(side <= tolerance))


def _hull_points(points) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (for flat sets, of their hull in their
    plane or along their line)."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centred = points - points.mean(axis=0)
    _, spread, axes = np.linalg.svd(centred, full_matrices=False)
    for dims in (3, 2):
        if spread[dims - 1] <= 1e-9 * spread[0]:
            continue
        try:
            return points[ConvexHull(centred @ axes[:dims].T).vertices]
        except (QhullError, ValueError):
            continue
    along = centred @ axes[0]
    return points[[int(np.argmin(along)), int(np.argmax(along))]]


def _hulls_meet(occluder, receiver, light=None, towards=None) -> bool:
    """Whether the convex hull of ``occluder`` meets that of ``receiver`` and the light's
    points (every segment from the light to the receiver lies in it), or for a light at
    infinity the receiver's hull swept towards it along ``towards``: a linear program for
    convex weights that make one point of both. ``occluder`` and ``receiver`` are their
    hulls' vertices (:func:`_hull_points`)."""
    from scipy.optimize import linprog

    p, q = occluder, receiver if light is None else _hull_points(np.concatenate([receiver, light]))
    sweep = np.zeros((3, 0)) if towards is None else -np.asarray(towards, dtype=np.float64).reshape(3, 1)
    a_eq = np.zeros((5, len(p) + len(q) + sweep.shape[1]))
    a_eq[:3, :len(p)], a_eq[:3, len(p):len(p) + len(q)], a_eq[:3, len(p) + len(q):] = p.T, -q.T, sweep
    a_eq[3, :len(p)], a_eq[4, len(p):len(p) + len(q)] = 1, 1
    result = linprog(np.zeros(a_eq.shape[1]), A_eq=a_eq, b_eq=[0, 0, 0, 1, 1], bounds=(0, None), method="highs")
    return result.status == 0


def shadow_casters(scene: Scene) -> list[list[tuple[str, str]]]:
    """Per light, the (occluder, receiver) object pairs where the occluder may shadow the
    receiver, by conservative tests. Every segment from the light to the receiver lies in
    the convex hull of both, so an occluder can block one only if its bounding sphere meets
    the capsule around the segment between the light's and the receiver's centres of
    radius the larger of their radii (for a light at infinity, the ray from the receiver
    towards it), if a planar occluder does not have the receiver and the light on one side
    of its plane, and if its convex hull meets that hull (:func:`_hulls_meet`); an object
    shadows itself only if it is neither closed without a concave edge nor planar.
    Receivers that reflect nothing (a lamp's black surface) are left out, and so is each
    light's own surface. Kept per set of objects and lights (the camera plays no part)."""
    key = (tuple(o for o in scene.objects if o.emits_for is None), scene.lights)
    if key not in _CASTERS:
        if len(_CASTERS) >= 64:
            _CASTERS.pop(next(iter(_CASTERS)))
        _CASTERS[key] = _casters(scene)
    return [list(pairs) for pairs in _CASTERS[key]]


_CASTERS: dict = {}


def _casters(scene: Scene) -> list[list[tuple[str, str]]]:
    spheres = [bounding_sphere(o.mesh.vertices) for o in scene.objects]
    planes = [_plane(o.mesh) if not o.mesh.closed else None for o in scene.objects]
    vertices = [o.mesh.vertices for o in scene.objects]
    hulls = [_hull_points(v) for v in vertices]
    receivers = [k for k, o in enumerate(scene.objects) if np.any(o.material.kd > 0) or np.any(o.material.ks > 0)]
    out = []
    for i, light in enumerate(scene.lights):
        samples = light.samples(np.zeros((1, 3)))
        surface = light.surface()
        pairs = []
        for b in receivers:
            cb, rb = spheres[b]
            for a, (ca, ra) in enumerate(spheres):
                if scene.objects[a].emits_for == i:
                    continue
                if a == b:
                    hit = _self_shadowing(scene.objects[a])
                elif samples.origin is None:
                    towards = samples.direction[0, 0].astype(np.float64)
                    hit = (_segment_distance(ca, cb, towards, ray=True) < ra + rb
                           and not (planes[a] is not None and _one_side(planes[a], vertices[b], towards=towards))
                           and _hulls_meet(hulls[a], hulls[b], towards=towards))
                else:
                    points = samples.origin.reshape(-1, 3).astype(np.float64)
                    if surface is not None:
                        points = np.concatenate([points, surface.vertices])
                    cl, rl = bounding_sphere(points)
                    hit = (_segment_distance(ca, cl, cb) < ra + max(rl, rb)
                           and not (planes[a] is not None and _one_side(planes[a], vertices[b], light=points))
                           and _hulls_meet(hulls[a], hulls[b], light=points))
                if hit:
                    pairs.append((scene.objects[a].name, scene.objects[b].name))
        out.append(pairs)
    return out


# ----------------------------------------------------------------------------- candidates and time


def candidates(scene: Scene) -> list[Config]:
    """Every configuration that applies to ``scene`` and that the time model expects to
    take at most :data:`MAX_SECONDS`: the cheapest exact method and the A-buffer crossed
    with every shading mode and with no shadows, volumes and shadow maps
    (:data:`MAP_SETTINGS`, the biases at Phong only); with area lights, every count of
    :data:`AREA_SAMPLES` without shadows and with volumes, and the maps at the scene's own
    count (up to :data:`MAP_MAX_SAMPLES`); the other registered methods (and the scan line
    without its span splitting) at Phong and the scene's own count, without shadows and
    with volumes."""
    fast, _ = fast_method(scene)
    main = [fast.name] + ([] if fast.name == "abuffer" else ["abuffer"])
    own = sample_count_of(scene) if sampled_lights(scene) else None
    counts = sorted(set(AREA_SAMPLES) | {own}) if own is not None else [None]
    maps = [("map", s) for s in MAP_SETTINGS] if own is None or own <= MAP_MAX_SAMPLES else []
    out = []
    for n in counts:
        for h in main:
            for mode in shading_modes.SHADING:
                for shadows, opts in [("none", {}), ("volume", {})] + (maps if n == own else []):
                    if "map_bias" in opts and mode != "phong":
                        continue
                    out.append(config(h, mode, shadows, n, **opts))
    for method in hsr_methods.METHODS.values():
        if method.name in main or method.not_exact(scene) is not None and method.name == "backface":
            continue
        for opts in [{}] + [{key: False} for key in method.options if key == "split_intersections"]:
            out.extend(config(method.name, "phong", s, own, **opts) for s in ("none", "volume"))
    return [c for c in out if predicted_seconds(scene, c) <= MAX_SECONDS]


def sample_count_of(scene: Scene) -> int:
    """The n of the scene's first sampled light."""
    return scene.lights[sampled_lights(scene)[0]]._fields()["samples"]


def _map_texels(scene: Scene, resolution: int) -> tuple[int, int]:
    """Texels of the shadow maps per frame at ``resolution``: (of lights at a finite distance, whose
    windows are drawn: faces R^2 per light sample; of lights at infinity, drawn whole: R^2)."""
    finite = infinite = 0
    for light in scene.lights:
        samples = sample_count(scene.replace(lights=[light]), None) * resolution * resolution
        if light.at_infinity:
            infinite += samples
        else:
            finite += samples * (1 if light.shadow_frustum() is not None else 6)
    return finite, infinite


def predicted_seconds(scene: Scene, cfg: Config) -> float:
    """The time model of :mod:`raster.costs` for ``cfg`` on ``scene``."""
    from . import costs

    c = costs.load()
    s = cfg.scene(scene)
    pixels, triangles, objects = s.camera.width * s.camera.height, s.triangle_count, len(s.objects)
    samples = sample_count(s, None)
    shade, light, shadow = c["shade"][cfg.shading], c["light"][cfg.shading], c["shadows"][cfg.shadows]

    def fixed(x):
        return x["triangle"] * triangles + x["object"] * objects + x["frame"]

    cost = hsr_methods.get(cfg.hsr).cost
    frame = (pixels * (c["base"]["pixel"] + shade["pixel"] + samples * light["pixel"]) + fixed(c["base"])
             + fixed(shade) + samples * fixed(light))
    t = cost * frame + samples * (cost * pixels * shadow["pixel"] + fixed(shadow))
    if cfg.shadows == "map":
        finite, infinite = _map_texels(s, cfg.render_options.get("map_resolution", 1024))
        t += finite * shadow["texel"] + infinite * shadow["texel_whole"]
    return float(t)


# ----------------------------------------------------------------------------- the error measure


def image_error(rgb, truth, unshadowed, object_id) -> dict:
    """The chart's error of ``rgb`` (H, W, 3) against ``truth`` (H, W, 3), whose unshadowed
    radiance is ``unshadowed`` and whose object ids at the pixel centres are ``object_id``.

    Per pixel ``|a - t| / max(|u|, f)`` with RGB vectors: ``t`` the truth, ``u`` its
    unshadowed radiance (an error inside a shadow counts as a share of the light lost
    there, not of the little left), ``f`` = :data:`ERROR_FLOOR` times the mean ``|u|``
    of the covered pixels (a pixel no light reaches counts its absolute error against
    that). Means over ``error``: the covered pixels (an object in the 3 x 3 neighbourhood
    of pixel centres, so that the background side of an edge counts); ``error_edges``:
    those near an id edge (the neighbourhood holds more than one id); ``error_interior``:
    the others; ``edge_share`` is the edges' share of the covered pixels.
    """
    from scipy.ndimage import maximum_filter, minimum_filter

    high, low = maximum_filter(object_id, size=3, mode="nearest"), minimum_filter(object_id, size=3, mode="nearest")
    covered = high >= 0
    edges = covered & (high != low)
    u = np.linalg.norm(unshadowed, axis=-1)
    floor = ERROR_FLOOR * float(u[covered].mean()) if covered.any() else 1.0
    floor = floor if floor > 0 else 1.0
    per_pixel = np.linalg.norm(np.asarray(rgb, dtype=np.float64) - truth, axis=-1) / np.maximum(u, floor)

    def mean(mask):
        return float(per_pixel[mask].mean()) if mask.any() else 0.0

    return {"error": mean(covered), "error_edges": mean(edges), "error_interior": mean(covered & ~edges),
            "edge_share": float(edges.sum() / max(covered.sum(), 1))}


# ----------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class Plan:
    """The planner's choice for a scene: ``hsr``, ``shading``, ``shadows``, the render keyword
    ``options``, the area lights' ``samples`` (None without area lights), one sentence
    per choice in ``why`` (keys hsr, shading, shadows, samples), the predicted time in
    seconds and, with a target, the predicted error; ``config`` is the same as a
    :class:`Config`."""

    config: Config
    why: dict
    predicted_s: float
    predicted_error: float | None = None
    probe: dict = field(default_factory=dict, compare=False, repr=False)

    hsr = property(lambda self: self.config.hsr)
    shading = property(lambda self: self.config.shading)
    shadows = property(lambda self: self.config.shadows)
    options = property(lambda self: self.config.render_options)
    samples = property(lambda self: self.config.samples)

    def render(self, scene: Scene):
        """Render ``scene`` as planned."""
        return self.config.render(scene)

    def __str__(self):
        return "; ".join(f"{key}={self.config.as_dict().get(key, 'as given')} ({text})"
                         for key, text in self.why.items())


def plan(scene: Scene, max_error: float | None = None, budget_s: float | None = None, *,
         given: dict | None = None) -> Plan:
    """The planner's configuration for ``scene`` (see the module docstring).

    max_error : the largest acceptable chart error (mean relative radiance error of the
        covered pixels against the converged pixel-area average), or None: exact.
    budget_s : the most seconds a render may take (by the time model), or None.
    given : choices already made, e.g. ``{"shading": "phong", "shadows": "none"}`` (keys
        hsr, shading, shadows): the exact plan decides the others only, and ``why`` names
        those alone. Not with a target.
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"plan: expected a raster.Scene, got {type(scene).__name__}")
    if max_error is not None:
        max_error = validate.number(max_error, "plan max_error", low=0, low_open=True)
    if budget_s is not None:
        budget_s = validate.number(budget_s, "plan budget_s", low=0, low_open=True)
    given = dict(given or {})
    unknown = set(given) - {"hsr", "shading", "shadows"}
    if unknown:
        raise SceneError(f"plan given: unknown choice {sorted(unknown)[0]!r} (expected hsr, shading or shadows)")
    if max_error is None and budget_s is None:
        return _exact(scene, given)
    if given:
        raise SceneError("plan given: applies to the exact plan only, not with max_error or budget_s")
    return _targeted(scene, _exact(scene, {}), max_error, budget_s)


def _exact(scene: Scene, given: dict) -> Plan:
    why = {}
    if "hsr" in given:
        method = hsr_methods.get(given["hsr"])
    else:
        method, passed = fast_method(scene)
        why["hsr"] = "; ".join([method.exact_because] + passed)
    if "shading" in given:
        mode = given["shading"]
    elif varies := constant_per_polygon(scene):
        mode = "phong"
        why["shading"] = f"{', '.join(varies)} make the intensity vary across a polygon: Phong's per-point model"
    else:
        cheap = {m: predicted_seconds(scene, config(method.name, m, "none")) for m in ("flat", "gouraud")}
        mode = min(cheap, key=cheap.get)
        why["shading"] = (f"faceted surfaces, lights at infinity and no specular term: the intensity is constant over "
                          f"each polygon, so {mode} shading (the cheaper of flat and Gouraud) is exact")
    if "shadows" in given:
        shadows = given["shadows"]
    elif not scene.lights:
        shadows, why["shadows"] = "none", "no lights, no shadows"
    elif not (pairs := [p for per_light in shadow_casters(scene) for p in per_light]):
        shadows = "none"
        why["shadows"] = ("no occluder can shadow a visible point (bounding spheres, planes, convex hulls): "
                          "no shadow pass")
    else:
        shadows = "volume"
        shown = ", ".join(f"{a} on {b}" for a, b in sorted(set(pairs))[:3]) + (" ..." if len(set(pairs)) > 3 else "")
        why["shadows"] = f"occluders may shadow visible points ({shown}): Crow's volumes, exact for polygons"
    samples = None
    if sampled_lights(scene):
        samples = sample_count_of(scene)
        why["samples"] = (f"the area lights' {samples} x {samples} samples as the scene gives them (its model; an "
                          f"error target chooses the count)")
    cfg = config(method.name, mode, shadows, samples)
    return Plan(cfg, why, predicted_seconds(scene, cfg))


def at_width(scene: Scene, width: int) -> Scene:
    """``scene`` rendered ``width`` pixels wide, its aspect kept (the scene itself at its own width)."""
    w, h = scene.camera.size
    return scene if width == w else scene.with_size((width, max(1, round(h * width / w))))


def probe_scene(scene: Scene) -> Scene:
    """The scene at the probe's size (:data:`PROBE_SCALE`, at least :data:`PROBE_MIN_WIDTH` wide)."""
    w = scene.camera.width
    return at_width(scene, min(w, max(PROBE_MIN_WIDTH, round(w * PROBE_SCALE))))


def predicted_errors(scene: Scene, configs: list[Config]) -> tuple[dict, dict]:
    """({config: predicted error}, the probe's component errors) for ``configs`` of ``scene``
    (see the module docstring)."""
    probe = probe_scene(scene)
    fast, _ = fast_method(scene)
    casts = any(shadow_casters(scene))
    base_shadows = "volume" if casts else "none"
    counts = sorted({c.samples for c in configs if c.samples is not None})
    top = max(counts) if counts else None
    own = sample_count_of(scene) if counts else None
    ref = config(fast.name, "phong", base_shadows, own)
    images = {}

    def image(cfg):
        if cfg not in images:
            images[cfg] = cfg.render(probe)
        return images[cfg]

    def error(cfg, against=ref):
        r = image(against)
        return image_error(image(cfg).rgb, r.rgb, image(against.replace(shadows="none")).rgb, r.object_id)["error"]

    parts = {"shading": {m: error(ref.replace(shading=m)) for m in {c.shading for c in configs}}}
    volume_s = {n: predicted_seconds(scene, ref.replace(shadows="volume", samples=n)) for n in counts or [None]}
    shadow_errors = {}
    for c in configs:
        key = (c.shadows, tuple(o for o in c.options if o[0].startswith("map_")))
        if key in shadow_errors:
            continue
        probe_cfg = ref.replace(shadows=c.shadows, options=key[1])
        if c.shadows == "map" and predicted_seconds(scene, c) > volume_s[c.samples] * (1 + TIME_TOLERANCE):
            shadow_errors[key] = None      # slower than the exact volumes: never chosen, not probed
        else:
            shadow_errors[key] = error(probe_cfg, ref.replace(shadows="volume"))
    parts["shadows"] = shadow_errors
    if counts:
        top_ref = ref.replace(samples=top)
        parts["samples"] = {n: error(ref.replace(samples=n), top_ref) for n in counts}
    hsr_keys = {(c.hsr, tuple(o for o in c.options if not o[0].startswith("map_"))) for c in configs}
    parts["hsr"] = {key: error(ref.replace(hsr=key[0], options=key[1])) for key in hsr_keys if key[0] != "abuffer"}
    parts["aliasing"] = _aliasing(scene, probe, ref, image)
    parts["ties"] = _ties(probe, ref, image)
    out = {}
    for c in configs:
        shadow = parts["shadows"][(c.shadows, tuple(o for o in c.options if o[0].startswith("map_")))]
        if shadow is None:
            out[c] = np.inf
            continue
        key = (c.hsr, tuple(o for o in c.options if not o[0].startswith("map_")))
        visibility = parts["aliasing"]["abuffer"] if c.hsr == "abuffer" else (
            parts["aliasing"]["one sample"] + parts["hsr"][key])
        samples = parts["samples"][c.samples] if c.samples is not None else 0.0
        out[c] = visibility + parts["ties"] + parts["shading"][c.shading] + shadow + samples
    return out, parts


def coplanar_pairs(scene: Scene) -> list[tuple[int, int]]:
    """Pairs of planar objects in one plane: where both cover a pixel, which is seen is a
    tie rule (or floating-point rounding), not geometry."""
    planes = [(k, _plane(o.mesh)) for k, o in enumerate(scene.objects) if not o.mesh.closed]
    planes = [(k, p) for k, p in planes if p is not None]
    pairs = []
    for i, (a, pa) in enumerate(planes):
        for b, pb in planes[i + 1:]:
            v = scene.objects[b].mesh.vertices
            size = max(bounding_sphere(v)[1], bounding_sphere(scene.objects[a].mesh.vertices)[1])
            if abs(abs(pa[1] @ pb[1]) - 1) <= 1e-6 and np.abs((v - pa[0]) @ pa[1]).max() <= 1e-6 * size:
                pairs.append((a, b))
    return pairs


def _ties(probe: Scene, ref: Config, image) -> float:
    """The error where coplanar objects overlap (:func:`coplanar_pairs`): another renderer
    may show the other surface there, so the difference between the two, each rendered
    alone, on the pixels where both cover and one of them is seen."""
    full = image(ref)
    swapped = full.rgb.copy()
    single = ref.replace(hsr="zbuffer", shadows="none")
    for a, b in coplanar_pairs(probe):
        alone = [single.render(probe.replace(objects=[probe.objects[k]])) for k in (a, b)]
        both = (alone[0].object_id >= 0) & (alone[1].object_id >= 0)
        swapped[both & (full.object_id == a)] = alone[1].rgb[both & (full.object_id == a)]
        swapped[both & (full.object_id == b)] = alone[0].rgb[both & (full.object_id == b)]
    unshadowed = image(ref.replace(shadows="none")).rgb
    return image_error(swapped, full.rgb, unshadowed, full.object_id)["error"]


def _aliasing(scene: Scene, probe: Scene, ref: Config, image) -> dict:
    """The error of one sample per pixel and of the A-buffer against the pixel average.

    The reference configuration on the image (at most :data:`ALIASING_WIDTH` pixels wide)
    against itself rendered at twice that size and averaged over 2 x 2 pixels, times
    :data:`RICHARDSON`. The A-buffer resolves the coverage of id edges exactly but shades
    each fragment once: its share is that of the pixels away from id edges (shadow edges
    and shading inside a pixel). Beyond :data:`ALIASING_WIDTH`, both are scaled by that
    width over the image's: edges are a share of the pixels that falls as they grow."""
    at = at_width(scene, min(scene.camera.width, ALIASING_WIDTH))
    w, h = at.camera.size
    fine = at.with_size((2 * w, 2 * h))

    def average(cfg):
        return cfg.render(fine).rgb.reshape(h, 2, w, 2, 3).mean(axis=(1, 3))

    one = image(ref) if at.camera.size == probe.camera.size else ref.render(at)
    e = image_error(one.rgb, average(ref), average(ref.replace(shadows="none")), one.object_id)
    scale = RICHARDSON * w / scene.camera.width
    return {"one sample": e["error"] * scale, "abuffer": e["error_interior"] * (1 - e["edge_share"]) * scale}


def _targeted(scene: Scene, exact: Plan, max_error, budget_s) -> Plan:
    configs = candidates(scene)
    errors, parts = predicted_errors(scene, configs)
    seconds = {c: predicted_seconds(scene, c) for c in configs}
    fits = [c for c in configs if budget_s is None or seconds[c] <= budget_s] or [min(configs, key=seconds.get)]
    meeting = [c for c in fits if max_error is not None and errors[c] * SAFETY <= max_error]
    if meeting:
        cheapest = min(seconds[c] for c in meeting)
        near = [c for c in meeting if seconds[c] <= max(cheapest * (1 + TIME_TOLERANCE), cheapest + TIME_FLOOR_S)]
        chosen = min(near, key=lambda c: (errors[c], seconds[c]))
        verdict = f"the cheapest candidate whose predicted error {errors[chosen]:.2g} meets {max_error:.2g}"
    else:
        chosen = min(fits, key=lambda c: (errors[c], seconds[c]))
        verdict = (f"the most accurate candidate (predicted error {errors[chosen]:.2g})"
                   + (f" within {budget_s:g} s" if budget_s is not None else "")
                   + (f"; the target {max_error:.2g} is not reached" if max_error is not None else ""))
    probe = probe_scene(scene)
    about = f"predicted on a {probe.camera.width}x{probe.camera.height} probe, {seconds[chosen]:.3g} s predicted"
    why = {"hsr": f"{verdict} ({about})", "shading": _reason("shading", chosen, parts, exact),
           "shadows": _reason("shadows", chosen, parts, exact)}
    if chosen.samples is not None:
        why["samples"] = (f"{chosen.samples} x {chosen.samples} area-light samples: predicted sampling error "
                          f"{parts['samples'][chosen.samples]:.2g} against {max(parts['samples'])}^2")
    return Plan(chosen, why, seconds[chosen], errors[chosen], parts)


#: The sentence for a choice that differs from the exact plan's, by (kind, choice).
_REASONS = {
    ("shading", "gouraud"): "no highlight lost inside a polygon to speak of: Gouraud's predicted error {e:.2g} "
                            "against Phong suffices",
    ("shading", "flat"): "one evaluation per polygon suffices: flat shading's predicted error {e:.2g} against Phong",
    ("shading", "phong"): "Phong shading, the model at every point",
    ("shadows", "none"): "the shadows left out cost a predicted error of {e:.2g} only: no shadow pass",
    ("shadows", "map"): "a shadow map ({label}) reaches the target: predicted error {e:.2g} against the volumes",
    ("shadows", "volume"): "the maps cannot reach the target at less cost: Crow's volumes (predicted error {e:.2g})",
}


def _reason(kind: str, chosen: Config, parts: dict, exact: Plan) -> str:
    """Why ``chosen`` makes its ``kind`` ("shading" or "shadows") choice under a target."""
    value = getattr(chosen, kind)
    if value == getattr(exact, kind):
        return exact.why[kind]
    key = value if kind == "shading" else (value, tuple(o for o in chosen.options if o[0].startswith("map_")))
    return _REASONS.get((kind, value), "{label}").format(e=parts[kind][key], label=chosen.label)
