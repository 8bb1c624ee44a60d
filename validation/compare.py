"""``validation.compare``: the raster against Mitsuba on one scene.

Three comparisons and a full-image one:

* visibility: the fraction of pixels with the same object id; every disagreement is an
  edge tie, a depth tie (coplanar surfaces), the eye inside a closed object (a
  convention: the raster culls the one-sided faces Mitsuba sees from behind) or an error
  (see :mod:`validation.metrics`); the threshold applies to the determinate agreement
  (ties and conventions left out: what geometry does not decide) and there must be no
  error;
* shadow regions: per light, on the visible points that face it and that it sends light
  to, the raster's blocked fractions against Mitsuba's shadow rays: agreement, IoU of the shadowed sets, and each
  disagreement a false or missed shadow, a boundary tie (within a pixel of Mitsuba's
  shadow edge) or an error; the determinate agreement (ties left out) must reach
  ``shadow_agreement`` and, for ``shadows="volume"`` (exact for polygons), there must be
  no error (``shadow_errors_<method>`` bounds a method's errors). With ``shadows="none"``
  the Mitsuba shadow fraction, marked not available;
* radiometric falloff: each light's radiance along lines across lit planar patches,
  raster against Mitsuba against the closed form;
* full-image relative error on pixels lit by every light and away from id edges, against
  the textbook plugins (``textbook_lit``; ``textbook_all`` widens it to every comparable
  pixel off the terminator); when the raster draws shadows the reference is
  ``Reference.shadowed`` and pixels within a pixel of a shadow edge are left out. The
  reference is the per-pixel model, which flat and Gouraud shading equal only where it is
  one constant over a polygon (:func:`validation.metrics.exact_shading`): in those modes
  radiance and falloff are compared there only (a note says on how many pixels);
* the physically based cross-check (``physical``): each light that has a physical twin
  (inverse-square point, directional), alone, on the diffuse objects (k_s = 0) it lights,
  raster against Mitsuba's ``diffuse`` + ``point`` (``pi I_l``) / ``directional``;
  an object whose material has no physical twin (``k_d`` above 1: Mitsuba's ``diffuse``
  refuses it) is left out of it, named in the notes
  (:func:`validation.translate.material_gaps`);
* with ``physical_gap``, how far the textbook is from physics (:mod:`validation.physical`):
  the model gap, the indirect gap, the fitted ambient and the shadows against Mitsuba's
  path tracer with energy-conserving twins; measurements, not thresholds.

The thresholds the tests hold every scene to are :data:`THRESHOLDS`;
:meth:`Comparison.failures` names each one a comparison misses.

Nothing to measure: a check over an empty set of pixels is *not available* and never
counts as passed. It is *required* when the scene has pixels of the kind it measures and
only the exclusions (ties, conventions, id and shadow edges) leave none: the object-id
agreement always (every pixel is one of its kind); a radiance check when both images see
the same triangle somewhere it applies (off the terminator; lit by every light for
``textbook_lit``; a diffuse object with a physical twin, lit, for ``physical``; where the
shading mode gives the per-pixel model); a shadow agreement when some visible point faces
the light. A required check left without a value makes the verdict "not available" (and
is listed by :meth:`Comparison.failures`, so assertions and ``--check`` fail); one not
required (no lit pixel, no point facing a light) is shown as not available and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

import raster
from raster import Scene, SceneError, prepare
from raster.scene import is_transparent

from . import metrics
from .translate import material_gaps, physical_gaps

THRESHOLDS = {
    "id_agreement": 0.9999,            # fraction of pixels with the same object id
    "radiance_mean": 5e-6,             # mean relative error, lit pixels away from id edges
    "radiance_p99": 4e-5,              # 99th percentile of the same
    "falloff_vs_mitsuba": 1e-4,        # max relative error along every profile
    "falloff_vs_closed_form": 1e-5,
    "shadow_agreement": 0.999,         # shadow agreement on the points that are not boundary ties
    "shadow_errors_volume": 0,         # shadow errors allowed to shadows="volume" (exact for polygons)
}


class Check(NamedTuple):
    """One threshold test of a comparison (:meth:`Comparison.checks`).

    name : what is checked, and where; value : the measurement, or None when there is
    nothing to measure (an empty set of pixels: *not available*); threshold : its bound;
    passed : whether the value is within it (never for a value that is not available);
    rule : the :data:`THRESHOLDS` key (None for the fixed rule of no visibility error);
    at_most : True when the value must not exceed the threshold, False when it must reach
    it; exempt : the named exemption that waives the check (:func:`radiance_exemption`),
    or None; failure : the line :meth:`Comparison.failures` gives when the check fails or
    is missing; required : whether the scene gives the check something to measure (see
    :class:`Comparison`), so that it must not be left without a value.
    """

    name: str
    value: float | None
    threshold: float
    passed: bool
    rule: str | None
    at_most: bool
    exempt: str | None
    failure: str
    required: bool = True

    @property
    def available(self) -> bool:
        """Whether there was something to measure."""
        return self.value is not None

    @property
    def failed(self) -> bool:
        """Measured, missed and not exempt: the check counts against the verdict."""
        return self.available and not self.passed and self.exempt is None

    @property
    def missing(self) -> bool:
        """Required, not available and not exempt: the verdict cannot be a pass."""
        return not self.available and self.required and self.exempt is None

    @property
    def status(self) -> str:
        """"pass", "fail", "exempt", "not available" (nothing to measure, nothing required)
        or "missing" (nothing to measure where something is required)."""
        if not self.available:
            return "missing" if self.missing else "not available"
        return "pass" if self.passed else "exempt" if self.exempt else "fail"


class Section(NamedTuple):
    """An extra section of the comparison report (``Comparison.sections``), shown after the
    main ones by :func:`validation.write_report`.

    title : its heading; sentence : one sentence saying what it shows; images : {caption:
    image}, each image a PNG file's path, a float (H, W, 3) linear radiance (shown as an
    sRGB preview), a uint8 (H, W, 3) display-ready RGB, or a float (H, W) map (shown in
    false colour with a colour bar of its range); metrics : {name: value}, numbers or
    strings, shown in a table and written to metrics.json. A plain 4-tuple works too.
    """

    title: str
    sentence: str
    images: dict
    metrics: dict


def radiance_exemption(scene: Scene, visibility: dict, options: dict) -> str | None:
    """The named rule that exempts a comparison from the radiance thresholds, or None.

    Transparent materials (k_t > 0) drawn by the A-buffer: the reference has no
    transmission (the other methods draw them opaque, as the reference does). Depth ties
    (coplanar surfaces): which surface is seen is a tie-break convention, not a fact.
    Visibility thresholds apply to every scene regardless.
    """
    if is_transparent(scene) and options["hsr"] == "abuffer":
        return "transparent materials (k_t > 0) through the A-buffer: the reference does not model transmission"
    if visibility["depth_ties"]:
        return f"coplanar surfaces ({visibility['depth_ties']} depth-tie pixels): the visible one is a convention"
    return None


@dataclass
class Comparison:
    """The metrics of one comparison and the images behind them.

    scene, options : what was compared (``options`` are the raster's render options).
    raster : the raster's :class:`raster.Image`; reference : the textbook
    :class:`validation.Reference` (its ``shadowed`` radiance is compared when the raster
    draws shadows, else ``unshadowed``); physical : the physically based reference, or None
    when the scene has no diffuse object or a light with no physical twin.
    visibility, shadows, radiance : metric dictionaries; falloff : list of
    :class:`validation.metrics.Profile`; masks : the (H, W) masks the radiance used;
    variant : the Mitsuba variant; exemption : why radiance thresholds do not apply, or None.
    notes : lines the report adds to its measurements; sections : extra report sections
    (:class:`Section`), rendered after the main ones.
    gap : the :class:`validation.physical.PhysicalGap` when asked for (``gap.metrics`` the
    JSON-ready numbers, ``gap.section()`` the report section), else None.
    """

    scene: Scene
    options: dict
    raster: raster.Image
    reference: object
    physical: object
    visibility: dict
    shadows: list
    radiance: dict
    falloff: list
    masks: dict
    variant: str
    exemption: str | None = None
    notes: list = field(default_factory=list)
    sections: list = field(default_factory=list)
    gap: object = None

    @property
    def shadowed(self) -> bool:
        """Whether the raster drew shadows (and so is compared with shadowed references)."""
        return self.options["shadows"] != "none"

    @property
    def expected(self) -> np.ndarray:
        """(H, W, 3) the textbook reference's radiance the raster is compared with."""
        return self.reference.shadowed if self.shadowed else self.reference.unshadowed

    @property
    def difference(self) -> np.ndarray:
        """(H, W, 3) raster minus the textbook reference (:attr:`expected`)."""
        return self.raster.rgb.astype(np.float64) - self.expected

    def checks(self, thresholds=None) -> list[Check]:
        """Every threshold test of this comparison, in the order :meth:`failures` names them."""
        t = {**THRESHOLDS, **(thresholds or {})}
        out = []

        def check(name, value, limit, rule, at_most, failure, exempt=None, required=True, empty=""):
            if value is None:
                failure = f"{name}: not available ({empty})" + (", where the scene requires it" if required else "")
                passed = False
            else:
                passed = value <= limit if at_most else value >= limit
            out.append(Check(name, value, limit, bool(passed), rule, at_most, exempt, failure, required))

        v = self.visibility
        agreement = v["determinate_agreement"]
        check("object-id agreement (ties left out)", agreement, t["id_agreement"], "id_agreement", False,
              f"object-id agreement {_num(agreement, '.6f')} < {t['id_agreement']} (ties left out)",
              empty="every pixel is a tie or a convention difference: geometry decides none")
        check("visibility errors", v["errors"], 0, None, True,
              f"{v['errors']} visibility errors (disagreements that are neither ties nor conventions)")
        allowed = t.get(f"shadow_errors_{self.options['shadows']}")
        for s in self.shadows:
            if not s["available"]:
                continue
            where = f"shadow region light {s['light']}"
            facing = s["pixels"] > 0
            none = "no visible point faces the light" if not facing else "every compared point is a boundary tie"
            check(f"{where}: agreement (boundary ties left out)", s["determinate_agreement"],
                  t["shadow_agreement"], "shadow_agreement", False,
                  f"{where}: agreement {_num(s['determinate_agreement'], '.6f')} < {t['shadow_agreement']} "
                  "(boundary ties left out)", required=facing, empty=none)
            if allowed is not None:
                check(f"{where}: shadow errors", s["errors"] if facing else None, allowed,
                      f"shadow_errors_{self.options['shadows']}", True,
                      f"{where}: {s['errors']} shadow errors ({s['false_shadow']['errors']} false, "
                      f"{s['missed_shadow']['errors']} missed) > {allowed}", required=False, empty=none)
        exempt = self.exemption
        for name, stats in self.radiance.items():
            if stats is None:
                continue
            required, none = stats["candidates"] > 0, _no_pixels(stats)
            check(f"radiance {name}: mean relative error", stats["mean"], t["radiance_mean"], "radiance_mean", True,
                  f"radiance {name}: mean relative error {_num(stats['mean'])} > {t['radiance_mean']}", exempt,
                  required, none)
            check(f"radiance {name}: 99th percentile", stats["p99"], t["radiance_p99"], "radiance_p99", True,
                  f"radiance {name}: 99th percentile {_num(stats['p99'])} > {t['radiance_p99']}", exempt,
                  required, none)
        for p in self.falloff:
            e = p.errors
            where = f"falloff light {p.light} on {p.object!r} {p.axis} {p.line}"
            check(f"{where}: raster vs Mitsuba", e["raster_vs_mitsuba"], t["falloff_vs_mitsuba"],
                  "falloff_vs_mitsuba", True,
                  f"{where}: raster vs Mitsuba {e['raster_vs_mitsuba']:.3g} > {t['falloff_vs_mitsuba']}", exempt)
            check(f"{where}: raster vs closed form", e["raster_vs_closed_form"], t["falloff_vs_closed_form"],
                  "falloff_vs_closed_form", True, f"{where}: raster vs closed form {e['raster_vs_closed_form']:.3g} > "
                  f"{t['falloff_vs_closed_form']}", exempt)
        return out

    def failures(self, thresholds=None) -> list[str]:
        """One line per threshold missed and per required check left without a value (empty:
        the comparison passes); exempt checks never fail."""
        return [c.failure for c in self.checks(thresholds) if c.failed or c.missing]

    def verdict(self, thresholds=None) -> str:
        """"fail" when a measured check misses its threshold, else "not available" when a
        required check has nothing to measure, else "pass"."""
        checks = self.checks(thresholds)
        if any(c.failed for c in checks):
            return "fail"
        return "not available" if any(c.missing for c in checks) else "pass"

    @property
    def passed(self) -> bool:
        return not self.failures()

    def table(self) -> list[tuple[str, str]]:
        """(metric, value) rows for reports; "not available" where there was nothing to measure."""
        v = self.visibility
        rows = [("Mitsuba variant", self.variant),
                ("raster options", ", ".join(f"{k}={val}" for k, val in self.options.items())),
                ("object-id agreement", f"{100 * v['agreement']:.4f} % of {v['pixels']} pixels; "
                                        f"{_pct(v['determinate_agreement'])} of the pixels that are not ties "
                                        "or conventions"),
                ("disagreements", f"{v['disagreements']}: {v['edge_ties']} edge ties, {v['depth_ties']} depth ties, "
                                  f"{v['inside']} with the eye inside a closed object, {v['errors']} errors")]
        for name, where in v["inside_objects"].items():
            box = "" if not where["pixels"] else f" (columns {'-'.join(map(str, where['columns']))}, rows " \
                                                f"{'-'.join(map(str, where['rows']))})"
            rows.append((f"eye inside closed object {name!r}", f"{where['pixels']} pixels{box} where Mitsuba sees its "
                         "faces from behind, which the raster culls (closed meshes are one-sided): a convention "
                         "difference, not an error"))
        rows += [("same triangle (where same object)", _pct(v["face_agreement"])),
                 ("depth relative difference (same triangle)",
                  f"p99 {_num(v['depth_p99_relative'])}, max {_num(v['depth_max_relative'])}")]
        for s in self.shadows:
            if s["available"]:
                iou = "n/a (in shadow in neither)" if s["iou"] is None else f"{s['iou']:.4f}"
                value = (f"agreement {_pct(s['agreement'])} of {s['pixels']} light-facing pixels, "
                         f"{_pct(s['determinate_agreement'])} of those that are not ties; IoU {iou}; "
                         f"false shadow {s['false_shadow']['ties']} ties / {s['false_shadow']['errors']} errors, "
                         f"missed shadow {s['missed_shadow']['ties']} ties / {s['missed_shadow']['errors']} errors; "
                         f"largest fraction difference {_num(s['max_difference'])}")
            else:
                value = f"not available ({s['reason']}); Mitsuba shadow fraction {_pct(s['mitsuba_fraction'], 2)}"
            rows.append((f"shadow region, light {s['light']}", value))
        for name, stats in self.radiance.items():
            if stats is None:
                rows.append((f"radiance {name}", "not available"))
            elif stats["pixels"] == 0:
                rows.append((f"radiance {name}", f"not available ({_no_pixels(stats)})"))
            else:
                rows.append((f"radiance {name}", f"mean {stats['mean']:.3g}, p99 {stats['p99']:.3g}, "
                                                 f"max {stats['max']:.3g} over {stats['pixels']} pixels"))
        for p in self.falloff:
            e = p.errors
            rows.append((f"falloff light {p.light}, {p.object!r} {p.axis} {p.line}",
                         f"vs Mitsuba {e['raster_vs_mitsuba']:.3g}, vs closed form {e['raster_vs_closed_form']:.3g}, "
                         f"Mitsuba vs closed form {e['mitsuba_vs_closed_form']:.3g} ({len(p.pixels)} samples)"))
        if self.exemption:
            rows.append(("radiance thresholds", f"exempt: {self.exemption}"))
        for note in self.notes:
            rows.append(("note", note))
        if self.gap is not None:
            rows += [(f"physical gap: {name}", value) for name, value in self.gap.rows().items()]
        verdict, failures = self.verdict(), "; ".join(self.failures())
        rows.append(("verdict", {"pass": "pass", "fail": f"FAIL: {failures}",
                                 "not available": f"not available: {failures}"}[verdict]))
        return rows


def _pct(x, digits=4):
    return "n/a" if x is None else f"{100 * x:.{digits}f} %"


def _num(x, spec=".3g"):
    return "n/a" if x is None else f"{x:{spec}}"


def _no_pixels(stats) -> str:
    """Why a radiance set is empty."""
    if stats["candidates"]:
        return f"each of its {stats['candidates']} pixels is next to an id or shadow edge"
    return "no pixel of its kind"


def compare(scene: Scene, raster_scene: Scene | None = None, *, reference=None, physical=None, cache=None,
            progress=None, physical_gap=False, **render_options) -> Comparison:
    """Compare the raster's rendering of ``scene`` with Mitsuba's.

    Parameters
    ----------
    scene : the scene Mitsuba renders (the truth).
    raster_scene : the scene the raster renders, by default ``scene`` (pass a modified
        one to check that a wrong raster is caught).
    reference, physical : precomputed references; rendered (or taken from ``cache``, a
        :class:`validation.ReferenceCache`) if None.
    progress : called with a short line (``"raster render"``...) before each long step.
    physical_gap : True, or a dictionary of :func:`validation.physical.physical_gap`'s
        ``spp`` and ``seed``: also measure how far the textbook is from the physically based
        reference (``Comparison.gap``; the raster's own shadows are compared there).
    render_options : keyword options of :func:`raster.render` (hsr, shading, shadows and
        their options). With shadows the radiance is compared with ``Reference.shadowed``.
    """
    from .reference import reference as render_reference
    from .variant import chosen

    def make_reference(scene, plugins="textbook"):
        say(f"Mitsuba reference, {plugins} plugins" + ("" if cache is None else " (or from the cache)"))
        return render_reference(scene, plugins=plugins) if cache is None else cache.get(scene, plugins=plugins)

    say = progress or (lambda line: None)
    if not isinstance(scene, Scene):
        raise SceneError(f"compare: expected a raster.Scene, got {type(scene).__name__}")
    raster_scene = scene if raster_scene is None else raster_scene
    if not isinstance(raster_scene, Scene):
        raise SceneError(f"compare raster_scene: expected a raster.Scene, got {type(raster_scene).__name__}")
    if raster_scene.camera.size != scene.camera.size:
        raise SceneError(f"compare: raster_scene size {raster_scene.camera.size} differs from {scene.camera.size}")
    gap_options = _gap_options(physical_gap)
    say("raster render")
    image = raster.render(raster_scene, per_light=True, **render_options)
    # The methods actually used ("auto" resolved by the raster).
    options = {"hsr": image.stats["hsr"], "shading": image.stats["shading"], "shadows": image.stats["shadows"],
               **{k: v for k, v in render_options.items() if k not in ("hsr", "shading", "shadows")}}
    shadowed = options["shadows"] != "none"
    geometry = image.geometry
    ref = reference if reference is not None else make_reference(scene)
    gaps, materials = physical_gaps(scene), material_gaps(scene)
    notes = [f"physical cross-check leaves out {gap}" for gap in [*gaps.values(), *materials.values()]]
    twins = [i for i in range(len(scene.lights)) if i not in gaps]
    diffuse = np.array([np.all(o.material.ks == 0) and k not in materials for k, o in enumerate(scene.objects)])
    if not diffuse.any() or not twins:
        notes.append("physical cross-check not available: " + ("no light has a physical twin" if not twins else
                     "no diffuse object (k_s = 0) with a physical twin (k_d <= 1)"))
    elif physical is None:
        physical = make_reference(scene, plugins="physical")

    say("metrics")
    vis = metrics.visibility(scene, geometry, geometry if raster_scene is scene else prepare(scene), image, ref)
    masks = metrics.comparable(scene, image, ref, shadowed, options["shading"])
    seen = masks["same"]
    if (seen & ~masks["exact_all"]).any():
        notes.append(f"shading={options['shading']!r} gives the per-pixel model only where it is one constant over "
                     "a polygon (planar polygons of k_s = 0 lit by lights at infinity): radiance compared on "
                     f"{np.count_nonzero(seen & masks['exact_all'])} of the {np.count_nonzero(seen)} pixels where "
                     "both see the same triangle")
    error = metrics.relative_error(image.rgb, ref.shadowed if shadowed else ref.unshadowed)
    singles = [image.per_light[:, :, i] for i in range(len(raster_scene.lights))]
    lit, everywhere = masks["lit"] & masks["exact_all"], ~masks["terminator"] & masks["exact_all"]
    radiance = {
        "textbook_lit": metrics.summarize(error[masks["away"] & lit], np.count_nonzero(masks["same"] & lit)),
        "textbook_all": metrics.summarize(error[masks["away"] & everywhere],
                                          np.count_nonzero(masks["same"] & everywhere)),
        "physical": None,
    }
    if physical is not None and diffuse.any() and twins:
        radiance["physical"] = metrics.physical_errors(scene, singles, physical, masks, diffuse, twins, shadowed)
    profiles = metrics.falloff(scene, geometry, image, ref, singles, masks, shadowed)
    gap = None
    if gap_options is not None:
        from .physical import physical_gap as measure_gap

        gap = measure_gap(scene, shadows=image.shadow, shadow_method=options["shadows"], cache=cache, **gap_options)
    return Comparison(scene=scene, options=options, raster=image, reference=ref, physical=physical, visibility=vis,
                      shadows=metrics.shadow_regions(scene, image, ref, options["shadows"]), radiance=radiance,
                      falloff=profiles, masks=masks, variant=chosen().variant,
                      exemption=radiance_exemption(scene, vis, options), notes=notes, gap=gap,
                      sections=[] if gap is None else [gap.section()])


def _gap_options(value) -> dict | None:
    """``physical_gap`` as the options of :func:`validation.physical.physical_gap`, or None (off)."""
    if value is False or value is None:
        return None
    if value is True:
        return {}
    if isinstance(value, dict) and set(value) <= {"spp", "seed"}:
        return dict(value)
    raise SceneError(f"compare physical_gap: expected True, False or a dictionary of spp and seed, got {value!r}")
