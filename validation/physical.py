"""How far the textbook's local model is from a physically based one, with numbers.

The *physical reference* of a scene is Mitsuba's path tracer on the same triangles,
camera and lights, with every textbook term replaced by its energy-conserving twin:

| Textbook term                        | Physical twin                                                        |
|--------------------------------------|----------------------------------------------------------------------|
| diffuse ``k_d N.L``                  | Lambertian ``k_d / pi`` (Mitsuba's ``diffuse``, reflectance ``k_d``) |
| Blinn ``k_s (N.H)^ns``               | ``k_s C_b(ns) (N.H)^ns``, ``C_b(n) = (n+2)(n+4) / (8 pi (n + 2^(-n/2)))`` |
| Phong ``k_s (V.R)^ns``               | ``k_s C_p(ns) (V.R)^ns``, ``C_p(n) = (n+2) / (2 pi)``                |
| ``k_d + k_s`` above 1 in a channel   | both scaled by ``1 / max(k_d + k_s)`` (named)                        |
| point light ``I_l``, any ``f(d)``    | ``point`` of intensity ``pi I_l``, ``1/d^2`` only                    |
| Warn spot ``I_0 cos^p``, cone, flaps | a point of radiant intensity ``pi I_0 cos^p(gamma)`` inside the      |
|                                      | cone, ``1/d^2``, no flaps (``textbook_spot``; Mitsuba's ``spot``     |
|                                      | ramps linearly to its cutoff instead)                                |
| directional ``I_l``                  | ``directional`` of irradiance ``pi I_l``                             |
| area light ``L_e``, n x n samples    | ``area`` emitter of radiance ``L_e`` on the same parallelogram       |
| ambient ``k_a I_a``                  | none: the light that bounces (``path``, interreflections)            |
| transparency ``k_t``                 | none: opaque (named)                                                 |

Both lobes use the textbook's own exponent ``n = ns``. ``C(n)`` makes the lobe's
directional albedo ``int C cos^n cos(theta_o) d omega_o`` exactly 1 at normal incidence
and less at every other angle, so with ``k_d + k_s <= 1`` no surface reflects more than
it receives. (The common ``(n+8) / (8 pi)`` for Blinn is an approximation of ``C_b``
whose albedo exceeds 1 at normal incidence.) The BSDF, ``normalised``, is a Python
plugin: it samples the diffuse lobe (cosine-weighted) or the specular one (``cos^n``
around the mirror direction, or half vectors around the normal for Blinn) in proportion
to the mean of ``k_d`` and ``k_s``. Under a point light it gives ``pi I_l`` times
``(k_d / pi + k_s C spec) N.L / d^2`` = the textbook's diffuse term plus
``k_s pi C N.L spec I_l / d^2``: the highlight is ``pi C(ns) N.L`` times the textbook's.
Lights whose model has no physical twin (attenuation other than ``1/d^2``, Warn's flaps)
get the twin above, and each replacement is named (:attr:`PhysicalGap.notes`).

Renders (:func:`render`): ``path`` with ``max_depth = 2`` (*physical direct*: emitters
seen, shadows, one bounce) and unbounded depth (*physical global illumination*, Russian
roulette from depth 5), a ``box`` filter, no ambient term, no environment. Direct light
is sampled by the ``stratified`` sampler (k x k jittered). Global illumination is the
direct light plus the bounced light, sampled by the ``independent`` sampler as the
difference of an unbounded render and a ``max_depth = 2`` one with the same seed (the
same first bounce, so the difference carries none of the direct light's noise):
Mitsuba's ``stratified`` and ``multijitter`` samplers share their strata across a
path's dimensions, and their global illumination drifts with the sample count beyond its
noise (image means 1 % apart between 4 and 16 samples per pixel on the Cornell box),
where independent samples agree at every count. The textbook side is the textbook
reference supersampled on a 4 x 4 grid per pixel (:data:`TEXTBOOK_SPP`), so both sides
are pixel-area averages.

Noise: each render is :data:`PARTS` = 8 independent parts of ``spp`` samples per pixel,
part k with seed ``8 seed + k``; the estimate is their mean. Squared sums (the RMS
numbers) are estimated from products of different parts, which the noise does not bias.
The *noise* of a number estimates its standard error: for a net sum from its spread
over the parts, for an RMS from the difference of its values on the two halves of the
parts. Same seeds, same numbers.

The decomposition (:func:`physical_gap`) is measured on the *measured pixels*: objects
that are not lamps, away from object edges and from the edges of hard shadows (where a
pixel's average depends on how it is sampled, not on the model). Each number is given
as a *net* share (the sum of the difference over those pixels, mean of RGB, over the
sum of the physical global image) and as an *RMS* (its root mean square over the
pixels, RGB, over the physical global image's):

* model gap: physical direct minus textbook direct (the textbook reference with shadow
  rays, without ``k_a I_a``): lobe, attenuation, flaps, lamp sampling; its attenuation
  part is the textbook reference of :func:`inverse_square` (``1/d^2`` for every light)
  minus the textbook's;
* indirect gap: physical global minus physical direct, the light that bounces, which
  the textbook's ambient term ``k_a I_a`` stands in for;
* fitted ambient: per channel the ``I_a`` minimising ``sum (k_a I_a - indirect)^2`` over
  the measured pixels, and what it leaves of the indirect gap (split into its grey part,
  the mean of RGB: corners and open sides; and its colour: colour bleeding);
* shadows: per light, the raster's blocked fraction against the physical one, the
  hidden share of the lamp (an area light: of 16 x 16 jittered points on it, Mitsuba's
  shadow rays; a point-like light: its one shadow ray), on the pixels the light reaches,
  and the light it misplaces (the difference times the light's textbook contribution).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from raster import Scene, SceneError, validate
from raster.lights import AreaLight, PointLight, SpotLight
from raster.lights.base import emitter_list, rgb
from raster.output.mitsuba import check_spp, energy_conserving, mesh_shape, sampler as sampler_dict

from .reference import centred

#: Samples per pixel of each part (k*k); PARTS independent parts.
SPP = 144
PARTS = 8
SEED = 0
#: Pairs of different parts, whose products estimate squared sums without the noise; two
#: groups of them on disjoint halves of the parts, whose estimates differ by the noise.
PAIRS = tuple(itertools.combinations(range(PARTS), 2))
GROUPS = tuple(tuple(itertools.combinations(half, 2)) for half in (range(PARTS // 2), range(PARTS // 2, PARTS)))
#: Samples per pixel of the textbook reference (a k x k grid): pixel-area averages.
TEXTBOOK_SPP = 16
#: k: an area light's physical shadow from k x k jittered points on it.
SHADOW_GRID = 16
#: Scene-file ``type`` of the BSDF plugin.
BSDF = "normalised"
#: Depth of the global-illumination render (-1: unbounded, Russian roulette ends paths).
GLOBAL_DEPTH = -1


def lobe_normalisation(ns: float, specular: str) -> float:
    """``C(n)`` of the module docstring (per steradian): Blinn (N.H)^n or Phong (V.R)^n."""
    n = float(ns)
    if specular == "phong":
        return (n + 2) / (2 * np.pi)
    return (n + 2) * (n + 4) / (8 * np.pi * (n + 2.0 ** (-n / 2)))


# ----------------------------------------------------------------------------- the BSDF


_registered: set = set()


def register(mi) -> None:
    """Register the ``normalised`` BSDF (once per variant)."""
    if mi.variant() in _registered:
        return
    bsdf = _bsdf_class(mi)
    mi.register_bsdf(BSDF, lambda props: bsdf(props))
    _registered.add(mi.variant())


def _bsdf_class(mi):
    import drjit as dr

    class NormalisedBSDF(mi.BSDF):
        """Lambertian ``k_d / pi`` plus ``k_s C(ns)`` times the Blinn or Phong cosine power
        (module docstring), one-sided; properties ``kd``, ``ks`` (RGB), ``ns``, ``specular``."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            kd = np.array(props.get("kd", [0.5, 0.5, 0.5]), dtype=np.float64)
            ks = np.array(props.get("ks", [0.0, 0.0, 0.0]), dtype=np.float64)
            self.kd, self.ks = mi.Color3f(kd / np.pi), mi.Color3f(ks)
            self.ns = float(props.get("ns", 32.0))
            self.phong = props.get("specular", "blinn") == "phong"
            self.norm = lobe_normalisation(self.ns, "phong" if self.phong else "blinn")
            total = kd.mean() + ks.mean()
            self.p_spec = float(ks.mean() / total) if total > 0 else 0.0
            self.m_components = [mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide,
                                 mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide]
            self.m_flags = self.m_components[0] | self.m_components[1]

        def _cosine(self, wi, wo):
            """The lobe's cosine (N.H or V.R) and, for Blinn, wo.H (local frame)."""
            if self.phong:
                return mi.Vector3f(-wi.x, -wi.y, wi.z) @ wo, mi.Float(1.0)
            half = dr.normalize(wi + wo)
            return half.z, dr.dot(wo, half)

        def _value_pdf(self, si, wo, active):
            cos_i, cos_o = si.wi.z, wo.z
            ok = active & (cos_i > 0) & (cos_o > 0)
            cos, wo_h = self._cosine(si.wi, wo)
            power = dr.select(cos > 0, dr.power(dr.maximum(cos, 1e-30), self.ns), 0.0)
            value = (self.kd + self.ks * (self.norm * power)) * cos_o
            lobe = (self.ns + 1) / (2 * dr.pi) * power
            if not self.phong:
                lobe = lobe / (4 * dr.maximum(wo_h, 1e-30))
            pdf = (1 - self.p_spec) * cos_o / dr.pi + self.p_spec * lobe
            return dr.select(ok, mi.Spectrum(value), mi.Spectrum(0.0)), dr.select(ok, pdf, 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self._value_pdf(si, wo, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            return self._value_pdf(si, wo, active)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            return self._value_pdf(si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            specular = sample1 < self.p_spec
            cos_t = dr.power(sample2.x, 1.0 / (self.ns + 1))
            sin_t = dr.safe_sqrt(1 - cos_t * cos_t)
            sin_p, cos_p = dr.sincos(2 * dr.pi * sample2.y)
            around = mi.Vector3f(sin_t * cos_p, sin_t * sin_p, cos_t)
            if self.phong:
                lobe = mi.Frame3f(mi.Vector3f(-si.wi.x, -si.wi.y, si.wi.z)).to_world(around)
            else:
                lobe = 2 * dr.dot(si.wi, around) * around - si.wi
            bs = dr.zeros(mi.BSDFSample3f) if dr.is_array_v(mi.Float) else mi.BSDFSample3f()
            bs.wo = dr.select(specular, lobe, mi.warp.square_to_cosine_hemisphere(sample2))
            value, bs.pdf = self._value_pdf(si, bs.wo, active)
            bs.eta = 1.0
            bs.sampled_type = dr.select(specular, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                        mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
            bs.sampled_component = dr.select(specular, mi.UInt32(1), mi.UInt32(0))
            ok = active & (bs.pdf > 0)
            return bs, dr.select(ok, value / dr.maximum(bs.pdf, 1e-30), mi.Spectrum(0.0))

        def traverse(self, callback):
            pass

        def to_string(self):
            return f"NormalisedBSDF[ns={self.ns}, {'phong' if self.phong else 'blinn'}, C={self.norm:.6g}]"

    return NormalisedBSDF


# ----------------------------------------------------------------------------- the scene


def light_twin(light) -> tuple[list[dict], list[str]]:
    """The physical twin of one light: (emitter dictionaries, what was replaced or left
    out, one line each). An area light's list holds one ``area`` emitter, given to the
    shape of its drawn surface."""
    if not isinstance(light, SpotLight):                 # Mitsuba's own emitter (point lights: 1/d^2)
        twin, notes = light.builtin_twin()
        if twin is None:
            return [], [f"{light.kind} light has no physical twin: left out"]
        return emitter_list(twin), notes
    notes = ["Warn's spot as a point of radiant intensity pi I_0 cos^p inside its cone"]
    if light.flaps:
        notes.append(f"flaps {sorted(light.flaps)} have no physical twin: left out")
    return [{"type": "textbook_spot", "position": light.position.tolist(), "target": light.target.tolist(),
             "up": light.up.tolist(), "intensity": (np.pi * light.intensity).tolist(),
             "exponent": light.exponent, "cutoff": light.cutoff, "attenuation": "inverse-square"}], \
        notes + light.attenuation_notes()


def material_twin(obj) -> tuple[dict, list[str]]:
    """The physical BSDF dictionary of one object, and what was changed (one line each)."""
    m, notes = obj.material, []
    kd, ks, scale = energy_conserving(m.kd, m.ks)
    if scale > 1:
        notes.append(f"k_d + k_s reaches {scale:.3g} > 1: both divided by it (energy conservation)")
    if m.kt > 0:
        notes.append(f"k_t = {m.kt:g}: opaque (no transmission)")
    if obj.emits_for is None and np.any(m.emission > 0):
        notes.append("emission of a surface that is no lamp: left out")
    if np.any(ks > 0):
        bsdf = {"type": BSDF, "kd": kd.tolist(), "ks": ks.tolist(), "ns": m.ns, "specular": m.specular}
    else:
        bsdf = {"type": "diffuse", "reflectance": rgb(kd)}
    if obj.two_sided:
        bsdf = {"type": "twosided", "material": bsdf}
    return bsdf, notes


def notes(scene: Scene) -> list[str]:
    """Every replacement and omission of the physical reference, one line each (named
    lights and objects)."""
    out = [f"light {i} ({name}): {line}" for i, (name, light) in enumerate(zip(scene.light_names, scene.lights))
           for line in light_twin(light)[1]]
    out += [f"object {o.name!r}: {line}" for o in scene.objects for line in material_twin(o)[1]]
    if np.any(scene.ambient > 0):
        out.append(f"ambient I_a = {scene.ambient.tolist()}: no physical twin (the bounced light replaces it)")
    if np.any(scene.background > 0):
        out.append("background radiance: not an emitter in the physical reference (it lights nothing there)")
    return out


SAMPLERS = ("stratified", "independent")


def to_physical(scene: Scene, spp: int = SPP, max_depth: int = GLOBAL_DEPTH, sampler: str = "stratified") -> dict:
    """The Mitsuba scene dictionary of the physical reference (module docstring): ``path``
    of ``max_depth`` (2: direct light), ``spp`` samples per pixel of ``sampler``:
    ``"stratified"`` (k*k, jittered) or ``"independent"``."""
    from .translate import light_key, to_mitsuba
    from .variant import mitsuba

    if not isinstance(scene, Scene):
        raise SceneError(f"to_physical: expected a raster.Scene, got {type(scene).__name__}")
    max_depth = validate.number(max_depth, "to_physical max_depth", low=-1, integer=True)
    sampler = validate.choice(sampler, "to_physical sampler", SAMPLERS)
    spp = check_spp(spp) if sampler == "stratified" else validate.number(spp, "to_physical spp", low=1, integer=True)
    mi = mitsuba()
    register(mi)
    result = to_mitsuba(scene, plugins="physical", spp=spp, lights=[])
    result.pop("ambient", None)
    result["camera"]["sampler"] = sampler_dict(sampler, spp)
    result["integrator"] = {"type": "path", "max_depth": max_depth}
    for i, light in enumerate(scene.lights):
        for j, emitter in enumerate(light_twin(light)[0]):
            if emitter["type"] != "area":
                result[light_key(i) if j == 0 else f"{light_key(i)} sample {j}"] = emitter
    for obj in scene.objects:
        emitter = None
        if obj.emits_for is not None:
            area = [e for e in light_twin(scene.lights[obj.emits_for])[0] if e["type"] == "area"]
            emitter = {**area[0], "id": light_key(obj.emits_for)} if area else None
        result[obj.name] = mesh_shape(mi, obj, mi.load_dict(material_twin(obj)[0]), emitter)
    return result


@dataclass
class Estimate:
    """A Monte Carlo image as :data:`PARTS` independent renders (each (H, W, 3) float64)."""

    parts: tuple
    settings: dict

    @property
    def mean(self) -> np.ndarray:
        """(H, W, 3) the estimate: the mean of the parts."""
        return np.mean(self.parts, axis=0)

    @property
    def noise(self) -> np.ndarray:
        """(H, W, 3) the standard error of :attr:`mean` per pixel, from the parts' spread."""
        return np.std(self.parts, axis=0, ddof=1) / np.sqrt(len(self.parts))


def _parts(scene, spp, max_depth, sampler, seed) -> list[np.ndarray]:
    from .variant import mitsuba

    mi = mitsuba()
    mi_scene = mi.load_dict(to_physical(centred(scene)[0], spp, max_depth, sampler))
    return [np.array(mi.render(mi_scene, spp=spp, seed=PARTS * seed + k), dtype=np.float64)[..., :3]
            for k in range(PARTS)]


def render(scene: Scene, spp: int = SPP, seed: int = SEED) -> tuple[Estimate, Estimate]:
    """The physical direct and global illumination of ``scene`` (module docstring), each
    :data:`PARTS` parts of ``spp`` samples per pixel, part k with seed ``PARTS seed + k``.

    Direct: stratified, ``max_depth = 2``. Global: the direct parts plus the bounced light,
    an independent-sampler render of unbounded depth minus one of depth 2 with the same
    seed (the same first bounce, so the difference holds no noise of the direct light).
    """
    seed = validate.number(seed, "physical seed", low=0, integer=True)
    direct = _parts(scene, spp, 2, "stratified", seed)
    bounced = [g - d for g, d in zip(_parts(scene, spp, GLOBAL_DEPTH, "independent", seed),
                                     _parts(scene, spp, 2, "independent", seed))]
    settings = {"spp": PARTS * spp, "seed": seed}
    return (Estimate(tuple(direct), {**settings, "max_depth": 2}),
            Estimate(tuple(d + b for d, b in zip(direct, bounced)), {**settings, "max_depth": GLOBAL_DEPTH}))


# ----------------------------------------------------------------------------- the decomposition


class Section(NamedTuple):
    """A report section: title, one sentence, {caption: (H, W, 3) uint8 sRGB image},
    {metric: value as text}."""

    title: str
    sentence: str
    images: dict
    metrics: dict


@dataclass
class PhysicalGap:
    """The textbook against the physical reference on one scene (module docstring).
    Images are (H, W, 3) float64 radiance unless said.

    textbook : the textbook direct light (shadow rays, no ``k_a I_a``); ambient : the
    scene's ``k_a I_a``; direct, global_ : :class:`Estimate` of the physical direct light
    and global illumination; attenuation : the textbook direct light with ``1/d^2`` for
    every light; lights : (H, W, L, 3) each light's textbook contribution, unshadowed;
    ka : per pixel ``k_a``; fitted_ambient : (3,) the least-squares ``I_a``; shadows :
    (H, W, L) the raster's blocked fractions, drawn by ``shadow_method``, and
    physical_shadows the physical ones; object_id : (H, W) the object seen (-1: none);
    mask : (H, W) the measured pixels; shadow_mask : (H, W) the same with the hard shadow
    edges (where the blocked fractions, both at pixel centres, are compared); metrics :
    the JSON-ready numbers (:meth:`section` shows them); notes : what the physical
    reference replaced or left out.
    """

    scene: Scene
    textbook: np.ndarray
    ambient: np.ndarray
    direct: Estimate
    global_: Estimate
    attenuation: np.ndarray
    lights: np.ndarray
    ka: np.ndarray
    fitted_ambient: np.ndarray
    shadows: np.ndarray
    physical_shadows: np.ndarray
    shadow_method: str
    object_id: np.ndarray
    mask: np.ndarray
    shadow_mask: np.ndarray
    metrics: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def indirect(self) -> np.ndarray:
        """(H, W, 3) physical global minus physical direct: the light that bounces."""
        return self.global_.mean - self.direct.mean

    @property
    def fitted(self) -> np.ndarray:
        """(H, W, 3) ``k_a I_a`` with the fitted ``I_a``."""
        return self.ka * self.fitted_ambient

    def rows(self) -> dict:
        """{metric: value as text}, the rows of :meth:`section` (no images made)."""
        return _texts(self)[1]

    def section(self) -> Section:
        """This gap as a report section. Radiance previews are scaled by a power of two
        (:func:`gain`, of the physical global image; of the indirect light for it and the
        fitted ambient), which their captions give."""
        return _section(self)


def fit_ambient(ka, indirect, mask) -> np.ndarray:
    """(3,) per channel the ``I_a`` minimising ``sum over mask (k_a I_a - indirect)^2``."""
    k, y = ka[mask], indirect[mask]
    den = np.sum(k * k, axis=0)
    return np.divide(np.sum(k * y, axis=0), den, out=np.zeros(3), where=den > 0)


def inverse_square(scene: Scene) -> Scene:
    """The scene with every point and spot light attenuated by ``1/d^2`` (the same scene
    when they all are)."""
    lights = []
    for light in scene.lights:
        if isinstance(light, PointLight) and not light.falloff.physical:
            light = PointLight(light.position, light.intensity, name=light.name)
        elif isinstance(light, SpotLight) and not light.falloff.physical:
            light = SpotLight(light.position, light.target, light.up, light.intensity, light.exponent, light.cutoff,
                              light.flaps or None, name=light.name)
        lights.append(light)
    return scene if all(a is b for a, b in zip(lights, scene.lights)) else scene.replace(lights=lights)


def _reference(cache, scene, **settings):
    """:func:`validation.reference` of ``scene``, from ``cache`` (a ReferenceCache) if given."""
    from .reference import reference

    return reference(scene, **settings) if cache is None else cache.get(scene, **settings)


def physical_shadows(scene, reference, seed: int = SEED, cache=None) -> np.ndarray:
    """(H, W, L) the physical blocked fractions at the reference's visible points: the
    reference's own shadow rays for point-like lights; for area lights Mitsuba's shadow
    rays to ``SHADOW_GRID`` x ``SHADOW_GRID`` jittered points on the lamp."""
    out = np.array(reference.shadow, dtype=np.float64)
    area = [i for i, light in enumerate(scene.lights) if isinstance(light, AreaLight)]
    if area:
        lamp = _reference(cache, scene, plugins="physical", emitter_samples=SHADOW_GRID, seed=seed)
        out[..., area] = lamp.shadow[..., area]
    return out


def physical_gap(scene: Scene, shadows=None, shadow_method: str = "exact", spp: int = SPP, seed: int = SEED,
                 cache=None) -> PhysicalGap:
    """Measure how far the textbook is from the physical reference on ``scene``.

    shadows : (H, W, L) the raster's blocked fractions (``Image.shadow``), drawn by
        ``shadow_method``; default the textbook reference's own shadow rays (``"exact"``).
    spp, seed : samples per pixel of each part of the physical renders, and their seed
        (:func:`render`).
    cache : a :class:`validation.ReferenceCache` for the textbook reference, or None.
    """
    from .metrics import near_edges, shadow_edge

    if not isinstance(scene, Scene):
        raise SceneError(f"physical_gap: expected a raster.Scene, got {type(scene).__name__}")
    reference = _reference(cache, scene, spp=TEXTBOOK_SPP)
    shadows = reference.shadow if shadows is None else np.asarray(shadows, dtype=np.float64)
    if shadows.shape != reference.shadow.shape:
        raise SceneError(f"physical_gap shadows: expected shape {reference.shadow.shape} (H, W, lights), "
                         f"got {shadows.shape}")
    ids = reference.object_id
    covered = ids >= 0
    m = scene.materials
    lamp = np.array([o.emits_for is not None for o in scene.objects])
    ka = np.where(covered[..., None], m["ka"][np.maximum(ids, 0)], 0.0)
    ambient = ka * scene.ambient
    textbook = reference.shadowed - ambient
    shadow_mask = covered & ~lamp[np.maximum(ids, 0)] & ~near_edges(ids)
    mask = shadow_mask.copy()
    for i, light in enumerate(scene.lights):
        if not isinstance(light, AreaLight):             # a hard shadow's edge: pixel sampling, not the model
            mask &= ~shadow_edge(reference.shadow[..., i], covered)
    direct, global_ = render(scene, spp, seed)
    changed = inverse_square(scene)
    attenuation = textbook if changed is scene else _reference(cache, changed, spp=TEXTBOOK_SPP).shadowed - ambient
    physical = physical_shadows(scene, reference, seed, cache)
    gap = PhysicalGap(scene=scene, textbook=textbook, ambient=ambient, direct=direct, global_=global_,
                      attenuation=attenuation, lights=reference.lights, ka=ka, fitted_ambient=np.zeros(3),
                      shadows=shadows, physical_shadows=physical, shadow_method=shadow_method, object_id=ids,
                      mask=mask, shadow_mask=shadow_mask, notes=notes(scene))
    gap.fitted_ambient = fit_ambient(ka, gap.indirect, mask)
    gap.metrics = _metrics(gap)
    return gap


def _differences(gap) -> dict:
    """{metric: function of part k -> (n, 3) difference on the measured pixels}."""
    mask = gap.mask
    d = [p[mask] for p in gap.direct.parts]
    g = [p[mask] for p in gap.global_.parts]
    textbook, ambient, attenuation, fitted = (a[mask] for a in (gap.textbook, gap.ambient, gap.attenuation,
                                                                  gap.fitted))

    def grey(x):
        return np.repeat(np.mean(x, axis=-1, keepdims=True), 3, axis=-1)

    return {
        "model_gap": lambda k: d[k] - textbook,
        "attenuation_gap": lambda k: attenuation - textbook,
        "lobe_gap": lambda k: d[k] - attenuation,
        "indirect_gap": lambda k: g[k] - d[k],
        "fitted_residual": lambda k: g[k] - d[k] - fitted,
        "fitted_residual_grey": lambda k: grey(g[k] - d[k] - fitted),
        "fitted_residual_colour": lambda k: (g[k] - d[k] - fitted) - grey(g[k] - d[k] - fitted),
        "scene_ambient_residual": lambda k: g[k] - d[k] - ambient,
        "textbook_vs_physical": lambda k: g[k] - textbook - ambient,
        "fitted_textbook_vs_physical": lambda k: g[k] - textbook - fitted,
        "total": lambda k: g[k],
    }


def _estimates(differences, pairs) -> dict:
    """Per metric (net, squared sum) from the parts in ``pairs``: the net sum over the mean
    of those parts, and the mean over the pairs of the sum of products (no noise in it)."""
    used = sorted({k for pair in pairs for k in pair})
    out = {}
    for name, f in differences.items():
        parts = {k: f(k) for k in used}
        net = float(np.sum(np.mean([parts[k] for k in used], axis=0)) / 3)
        squared = float(np.mean([np.sum(parts[i] * parts[j]) for i, j in pairs]))
        out[name] = (net, squared)
    return out


def _metrics(gap) -> dict:
    """The numbers of the decomposition, each with its noise (module docstring)."""
    differences = _differences(gap)

    def measures(pairs):
        e = _estimates(differences, pairs)
        total, total_squared = e.pop("total")
        out = {name: {"net": net / total if total else 0.0,
                      "rms": float(np.sqrt(max(squared, 0.0) / total_squared)) if total_squared > 0 else 0.0}
               for name, (net, squared) in e.items()}
        indirect = e["indirect_gap"][1]
        out["fitted_r2"] = 1 - e["fitted_residual"][1] / indirect if indirect > 0 else 1.0
        return out

    value = measures(PAIRS)
    groups = [measures(pairs) for pairs in GROUPS]
    singles = [measures(((k, k),)) for k in range(PARTS)]

    def noise(name):
        """Net: the standard error of the mean of the parts' values; RMS (and R^2): half the
        difference between the groups' values."""
        spread = 0.5 * abs(np.subtract(*[_flat(g[name]) for g in groups]))
        if isinstance(value[name], dict):
            nets = [p[name]["net"] for p in singles]
            return {"net": float(np.std(nets, ddof=1) / np.sqrt(PARTS)), "rms": float(spread[1])}
        return float(spread[0])

    out = {name: {"value": v, "noise": noise(name)} for name, v in value.items()}
    fits = [fit_ambient(gap.ka, gap.global_.parts[k] - gap.direct.parts[k], gap.mask) for k in range(PARTS)]
    out["fitted_ambient"] = {"value": gap.fitted_ambient.tolist(),
                             "noise": (np.std(fits, axis=0, ddof=1) / np.sqrt(PARTS)).tolist()}
    out["scene_ambient"] = gap.scene.ambient.tolist()
    level = float(np.mean(gap.global_.mean[gap.mask])) if gap.mask.any() else 0.0
    out["pixel_noise"] = {name: float(np.sqrt(np.mean(e.noise[gap.mask] ** 2)) / level) if level > 0 else 0.0
                          for name, e in (("direct", gap.direct), ("global", gap.global_))}
    out["shadows"] = _shadow_metrics(gap)
    out["pixels"] = int(gap.mask.sum())
    out["settings"] = {"spp": gap.global_.settings["spp"], "parts": PARTS, "seed": gap.global_.settings["seed"],
                       "global_max_depth": GLOBAL_DEPTH, "shadow_method": gap.shadow_method}
    return out


def _flat(entry) -> np.ndarray:
    return np.array([entry["net"], entry["rms"]] if isinstance(entry, dict) else [entry])


def _shadow_metrics(gap) -> list[dict]:
    """Per light, on the pixels of ``shadow_mask`` the light sends light to: the mean |raster -
    physical| blocked fraction, the light's textbook radiance it misplaces (``sum |diff|
    contribution``, a share of the physical global image), and the penumbra (physical
    fraction strictly between 1 % and 99 %): its pixels and mean |difference| there."""
    total = float(np.sum(np.mean(gap.global_.mean, axis=-1)[gap.mask]))
    out = []
    for i, name in enumerate(gap.scene.light_names):
        contribution = np.mean(gap.lights[..., i, :], axis=-1)
        reach = gap.shadow_mask & (contribution > 0)
        physical = gap.physical_shadows[..., i]
        diff = np.abs(gap.shadows[..., i] - physical)
        penumbra = reach & (physical > 0.01) & (physical < 0.99)
        out.append({"light": i, "name": name, "kind": gap.scene.lights[i].kind, "pixels": int(reach.sum()),
                    "mean_difference": float(diff[reach].mean()) if reach.any() else 0.0,
                    "misplaced": float(np.sum((diff * contribution)[reach]) / total) if total > 0 else 0.0,
                    "penumbra_pixels": int(penumbra.sum()),
                    "penumbra_difference": float(diff[penumbra].mean()) if penumbra.any() else 0.0})
    return out


# ----------------------------------------------------------------------------- the report section


def signed_map(values, mask, scale=None) -> tuple[np.ndarray, float]:
    """(H, W) signed values as (H, W, 3) uint8 (blue negative, white 0, red positive,
    dark grey outside ``mask``) and the scale: the 99th percentile of |value| on ``mask`` unless given (beyond it the
    colours saturate)."""
    from matplotlib import colormaps

    if scale is None:
        scale = float(np.percentile(np.abs(values[mask]), 99)) if mask.any() else 0.0
    norm = np.clip(0.5 + 0.5 * values / (scale if scale > 0 else 1.0), 0.0, 1.0)
    out = colormaps["RdBu_r"](norm)[..., :3]
    out[~mask] = 0.15
    return np.round(out * 255).astype(np.uint8), scale


def gain(image, mask) -> float:
    """A power of two that brings the 90th percentile of ``image`` (largest channel) on
    ``mask`` into [0.5, 1) (brighter pixels clip)."""
    level = float(np.percentile(np.max(image[mask], axis=-1), 90)) if mask.any() else 0.0
    return float(2.0 ** np.floor(np.log2(1 / level))) if level > 0 else 1.0


def _pct(entry, key) -> str:
    return f"{100 * entry['value'][key]:.2f} % ± {100 * entry['noise'][key]:.2f}"


def _both(entry) -> str:
    return f"RMS {_pct(entry, 'rms')}, net {100 * entry['value']['net']:+.2f} % ± {100 * entry['noise']['net']:.2f}"


def _section(gap) -> Section:
    from raster.output.preview import to_srgb8

    m, mask, covered = gap.metrics, gap.mask, gap.object_id >= 0
    level, boost = gain(gap.global_.mean, mask), gain(gap.indirect, mask)
    fitted = np.round(gap.fitted_ambient, 4).tolist()
    model_map, model_scale = signed_map(np.mean(gap.direct.mean - gap.textbook, axis=-1), mask)
    residual = gap.indirect - gap.fitted
    fail_map, fail_scale = signed_map(np.mean(residual, axis=-1), mask)
    colour = residual - np.mean(residual, axis=-1, keepdims=True)
    colour = np.where(mask[..., None], np.clip(0.5 + boost * colour, 0, 1), 0.15)
    images = {
        f"textbook: direct light with shadow rays + k_a I_a, x {level:g}": to_srgb8(level * (gap.textbook + gap.ambient)),
        f"physical: direct light (path tracer, max_depth 2), x {level:g}": to_srgb8(level * gap.direct.mean),
        f"physical: global illumination (path tracer), x {level:g}": to_srgb8(level * gap.global_.mean),
        f"model gap: physical direct - textbook direct, mean RGB, blue -{model_scale:.2g} .. red "
        f"+{model_scale:.2g}": model_map,
        f"indirect light: physical global - direct, x {boost:g}": to_srgb8(boost * gap.indirect),
        f"fitted ambient k_a I_a, I_a = {fitted}, x {boost:g}": to_srgb8(boost * gap.fitted),
        f"where ambient fails: indirect - fitted ambient, mean RGB, blue -{fail_scale:.2g} (too much ambient) .. "
        f"red +{fail_scale:.2g} (too little)": fail_map,
        f"colour bleeding: the residual's colour, 0.5 + x {boost:g} (display values)":
            np.round(colour * 255).astype(np.uint8),
    }
    for s in m["shadows"]:
        i = s["light"]
        diff = gap.shadows[..., i] - gap.physical_shadows[..., i]
        if s["mean_difference"] == 0 and s["penumbra_pixels"] == 0:
            continue
        images[f"light {i} ({s['name']}): blocked fraction, raster ({gap.shadow_method}) - physical, "
               f"blue -1 .. red +1"] = signed_map(diff, covered & (gap.lights[..., i, :].max(axis=-1) > 0), 1.0)[0]
        if s["kind"] == "area":
            images[f"light {i} ({s['name']}): physical blocked fraction (penumbra), white lit"] = \
                np.round(np.repeat(1 - gap.physical_shadows[..., i, None], 3, axis=-1) * 255).astype(np.uint8)
    sentence, metrics = _texts(gap)
    return Section("Textbook against physics", sentence, images, metrics)


def _texts(gap) -> tuple[str, dict]:
    """The section's sentence and its {metric: value as text}."""
    m = gap.metrics
    fitted = np.round(gap.fitted_ambient, 4).tolist()
    rms = m["indirect_gap"]["value"]["rms"]
    removed = 1 - m["fitted_residual"]["value"]["rms"] / rms if rms > 0 else 0.0
    settings = m["settings"]
    metrics = {
        "physical reference": f"Mitsuba path tracer, {settings['spp']} samples per pixel (direct light stratified, "
                              f"bounced light independent) in {settings['parts']} parts, seeds "
                              f"{settings['parts'] * settings['seed']}..{settings['parts'] * (settings['seed'] + 1) - 1}; "
                              "± = the noise (standard error: of a net share from the parts' spread, of an RMS from "
                              "its two halves of the parts)",
        "measured pixels": f"{m['pixels']} (objects that are not lamps, away from object and hard shadow edges); net = share of the "
                           "physical image's light there, RMS = root mean square over the pixels relative to the "
                           "physical image's (noise removed)",
        "per-pixel noise": f"direct {100 * m['pixel_noise']['direct']:.2f} %, global "
                           f"{100 * m['pixel_noise']['global']:.2f} % (RMS standard error / mean radiance)",
        "model gap (physical - textbook direct)": f"{_both(m['model_gap'])}; 1/d^2 for the textbook's attenuation "
                                                  f"alone {_both(m['attenuation_gap'])}; the rest (lobe, flaps, lamp "
                                                  f"sampling) {_both(m['lobe_gap'])}",
        "indirect gap (physical global - direct)": _both(m["indirect_gap"]),
        "fitted ambient I_a": f"{fitted} ± {np.round(m['fitted_ambient']['noise'], 4).tolist()} "
                              f"(the scene's {m['scene_ambient']})",
        "what the fitted ambient leaves": f"{_both(m['fitted_residual'])}: it removes {100 * removed:.0f} % of the "
                                          f"indirect gap's RMS (R^2 {m['fitted_r2']['value']:.3f}); grey part RMS "
                                          f"{_pct(m['fitted_residual_grey'], 'rms')}, colour bleeding RMS "
                                          f"{_pct(m['fitted_residual_colour'], 'rms')}",
        "what the scene's ambient leaves": _both(m["scene_ambient_residual"]),
        "textbook image vs physical": f"with the scene's I_a {_both(m['textbook_vs_physical'])}; with the fitted "
                                      f"one {_both(m['fitted_textbook_vs_physical'])}",
    }
    for s in m["shadows"]:
        metrics[f"shadows, light {s['light']} ({s['name']}, {s['kind']})"] = (
            f"raster ({gap.shadow_method}) vs physical blocked fraction: mean |difference| "
            f"{s['mean_difference']:.4f} over {s['pixels']} pixels, misplacing {100 * s['misplaced']:.2f} % of the "
            f"light; penumbra {s['penumbra_pixels']} pixels (mean |difference| {s['penumbra_difference']:.3f})")
    if gap.notes:
        metrics["replaced or left out"] = "; ".join(gap.notes)
    sentence = (f"Against Mitsuba's path tracer with energy-conserving twins of every term, the textbook's direct "
                f"light is off by {100 * m['model_gap']['value']['rms']:.1f} % (RMS), the light that bounces, which "
                f"the ambient term stands in for, is {100 * m['indirect_gap']['value']['net']:.1f} % of the physical "
                f"image's light, and the best ambient (I_a = {fitted}) removes {100 * removed:.0f} % of that gap, "
                f"leaving {100 * m['fitted_residual']['value']['rms']:.1f} % (RMS) in corners and colour bleeding.")
    return sentence, metrics


def write_figure(gap, path) -> "Path":
    """A small PNG figure (matplotlib) of the gap: textbook, physical, indirect light,
    fitted ambient and where it fails, titled with the numbers; returns the path."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from raster.files import write_atomically

    section = gap.section()
    m = gap.metrics
    keys = list(section.images)
    panels = [(keys[0], "textbook (direct + k_a I_a)"),
              (keys[2], f"physical (path traced)\nmodel gap {100 * m['model_gap']['value']['rms']:.1f} % RMS"),
              (keys[4], f"indirect light (x{gain(gap.indirect, gap.mask):g})\n"
                        f"{100 * m['indirect_gap']['value']['net']:.1f} % of the light"),
              (keys[5], f"fitted ambient k_a I_a\nI_a = {np.round(gap.fitted_ambient, 3).tolist()}"),
              (keys[6], f"where ambient fails\n{100 * m['fitted_residual']['value']['rms']:.1f} % RMS left (red: too little)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.2 * len(panels), 2.6))
    for ax, (key, title) in zip(axes, panels):
        ax.imshow(section.images[key], interpolation="nearest")
        ax.set_title(title, fontsize=7)
        ax.axis("off")
    fig.tight_layout()
    try:
        return write_atomically(Path(path), lambda tmp: fig.savefig(tmp, dpi=100, format="png"), ".png")
    finally:
        plt.close(fig)
