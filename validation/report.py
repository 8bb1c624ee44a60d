"""The comparison report: a folder that works offline.

``index.html`` opens with the verdict (a green PASS or red FAIL banner, or an amber NOT
AVAILABLE one when a required check had nothing to measure, the failed and missing checks
listed under it), then every check beside its threshold, then the images:

* radiance: the raster, the Mitsuba textbook reference it is compared with (with shadow
  rays when the raster draws shadows), both as sRGB previews; raster - Mitsuba (mean RGB,
  blue-white-red, scaled to the largest magnitude on pixels showing the same triangle);
  the relative error ``|raster - Mitsuba| / |Mitsuba|`` on a log scale with the radiance
  thresholds marked on its colour bar (pixels the radiance metrics leave out in grey);
  the CIEDE2000 colour difference of the two previews (colour-science), 0 to 10;
* visibility: the classes of :func:`validation.metrics.visibility`, with a legend;
* shadows: per light, the raster's shadow mask beside Mitsuba's and their difference by
  the classes of :data:`validation.metrics.SHADOW_KINDS` (with ``shadows="none"``:
  Mitsuba's radiance with shadow rays and its masks);
* falloff: the profile lines drawn on the raster's image and the falloff figure
  (:mod:`validation.plots`), with the thresholds as lines;
* the measurements (:meth:`validation.Comparison.table`), then the extra sections of
  ``Comparison.sections`` (:class:`validation.compare.Section`).

Every false-colour image has a colour bar or a legend. Images are enlarged by a whole
factor in the PNG files themselves (:func:`validation.figures.scale_for`) and drawn with
``image-rendering: pixelated``. Beside them: ``raster.exr`` (:func:`raster.write_exr`),
``mitsuba.exr`` (the reference's arrays, the same channel names: ``R``, ``G``, ``B`` the
compared radiance, ``unshadowed.*`` and ``shadowed.*`` both radiances, ``Z``, ``N.*``,
``object_id``, ``face``, ``shadow.<light>``, ``<light>.R`` ... each light alone) and
``metrics.json`` (every metric, check, threshold and the verdict; infinities as the
strings ``"inf"`` and ``"-inf"``).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from raster import SceneError, write_exr
from raster.files import write_atomically
from raster.output.exr import channels_of, header_of, layers_job
from raster.output.preview import to_srgb8

from . import figures
from .compare import THRESHOLDS, Section
from .metrics import SHADOW_KINDS, VISIBILITY_KINDS, relative_error
from .plots import falloff_figure

#: Visibility classes (the ``kind`` map of :func:`validation.metrics.visibility`, then
#: background in both), colours and names.
VISIBILITY = tuple(zip((np.array([89, 89, 89]), np.array([255, 217, 0]), np.array([26, 89, 255]),
                        np.array([255, 0, 0]), np.array([0, 200, 120]), np.zeros(3)),
                       VISIBILITY_KINDS + ("background in both",)))
#: Colours of the shadow classes (:data:`SHADOW_KINDS`): not compared dark grey, lit in both
#: light grey, in shadow in both mid grey, false / missed boundary ties yellow / cyan, false
#: / missed errors red / blue.
SHADOW_COLOURS = np.array([[31, 31, 31], [217, 217, 217], [115, 115, 115], [255, 217, 0], [0, 217, 217],
                           [255, 0, 0], [26, 64, 255]], dtype=np.uint8)
#: The relative-error map's log range and the ΔE map's linear one.
RELATIVE_RANGE = (1e-8, 1.0)
DELTA_E_RANGE = 10.0
#: Banner colours (also what the browser test looks for); "not available" in amber.
PASS_COLOUR, FAIL_COLOUR, NA_COLOUR = "#1b7d36", "#c62828", "#9a5b00"


class Figure(SimpleNamespace):
    """One image of the page: ``file``, ``caption``, ``pixels`` (uint8, already enlarged),
    ``bar`` (:class:`validation.figures.Bar` or None) and ``legend`` ([(RGB, label)] or None)."""


def _figure(file, caption, rgb8, k, bar=None, legend=None):
    return Figure(file=file, caption=caption, pixels=figures.enlarge(rgb8, k), bar=bar, legend=legend)


def _counted(colours_labels, kinds):
    """Legend entries with the pixel count of each class (``kinds`` indexes the entries)."""
    counts = np.bincount(kinds.ravel(), minlength=len(colours_labels))
    return [(colour, f"{label} ({counts[i]} px)") for i, (colour, label) in enumerate(colours_labels)]


def radiance_figures(c, k, exposure, t):
    """The previews, the signed difference, the relative error and ΔE; also ΔE's summary."""
    shadows = "with shadow rays" if c.shadowed else "no shadows"
    opts = ", ".join(f"{key}={value}" for key, value in c.options.items())
    covered = (c.raster.object_id >= 0) | (c.reference.object_id >= 0)
    signed = np.mean(c.difference, axis=-1)
    same = c.masks["same"]
    scale = float(np.max(np.abs(signed[same]))) if same.any() else 0.0
    diff_rgb, diff_bar = figures.signed_map(signed, scale, "raster - Mitsuba (mean RGB)")
    compared = c.masks["away"] & ~c.masks["terminator"]
    rel_rgb, rel_bar = figures.log_map(relative_error(c.raster.rgb, c.expected), *RELATIVE_RANGE,
                                       "relative error (log scale)",
                                       [(t["radiance_mean"], f"mean threshold {t['radiance_mean']:g}"),
                                        (t["radiance_p99"], f"p99 threshold {t['radiance_p99']:g}")])
    rel_rgb = figures.greyed(rel_rgb, covered & ~compared)
    rel_rgb[~covered] = figures.BACKGROUND
    de = figures.delta_e(c.raster.rgb, c.expected, exposure)
    de_stats = {"method": "CIEDE2000 of the sRGB previews", "exposure": exposure, "pixels": int(de.size),
                "mean": float(de.mean()), "p99": float(np.percentile(de, 99)), "max": float(de.max())}
    de_rgb, de_bar = figures.linear_map(de, 0.0, DELTA_E_RANGE, "ΔE 2000", (0, 2, 4, 6, 8, 10), "Reds",
                                        [(1.0, "1: just noticeable")])
    de_bar.ticks[-1] = (1.0, f"≥{DELTA_E_RANGE:g}")
    background = [(figures.BACKGROUND, "no surface in either")]
    return [
        _figure("raster.png", f"raster ({opts})", to_srgb8(c.raster.rgb, exposure), k),
        _figure("mitsuba.png", f"Mitsuba (textbook plugins, {shadows})", to_srgb8(c.expected, exposure), k),
        _figure("difference.png", f"raster - Mitsuba, mean RGB (scale ±{scale:.2g}: the largest on pixels "
                "showing the same triangle; others clipped)", diff_rgb, k, diff_bar),
        _figure("relative_error.png", "relative error |raster - Mitsuba| / |Mitsuba| per pixel; the radiance "
                "thresholds are marked on the bar", rel_rgb, k, rel_bar,
                [(np.array([150, 150, 150]), "grey: left out of the radiance metrics (id or shadow edges, "
                  "terminator)")] + background),
        _figure("delta_e.png", f"perceptual difference ΔE 2000 of the previews: mean {de_stats['mean']:.3g}, "
                f"p99 {de_stats['p99']:.3g}, max {de_stats['max']:.3g}", de_rgb, k, de_bar),
    ], de_stats


def visibility_figure(c, k):
    kind = c.visibility["kind"].astype(np.intp)
    kind = np.where((kind == 0) & (c.raster.object_id < 0) & (c.reference.object_id < 0), len(VISIBILITY) - 1, kind)
    colours = np.array([colour for colour, _ in VISIBILITY], dtype=np.uint8)
    return _figure("visibility.png", "visibility: which object each renderer sees", colours[kind], k,
                   legend=_counted(VISIBILITY, kind))


def shadow_figures(c, k, exposure):
    """Per light the raster's and Mitsuba's shadow masks and their difference (with
    ``shadows="none"``: Mitsuba's radiance with shadow rays and its masks)."""
    def mask(fraction, covered, caption, file):
        rgb, bar = figures.linear_map(fraction, 0.0, 1.0, "blocked fraction", (0, 0.5, 1), "gray_r")
        rgb[~covered] = figures.BACKGROUND
        return _figure(file, caption, rgb, k, bar, [(figures.BACKGROUND, "no surface")])

    ref_covered, raster_covered = c.reference.object_id >= 0, c.raster.object_id >= 0
    out = []
    if not c.shadowed:
        out.append(_figure("mitsuba_shadows.png", "Mitsuba with shadow rays (the raster draws none)",
                           to_srgb8(c.reference.shadowed, exposure), k))
    shadow_legend = list(zip(SHADOW_COLOURS, SHADOW_KINDS))
    for s in c.shadows:
        i = s["light"]
        if s["available"]:
            out.append(mask(c.raster.shadow[..., i], raster_covered,
                            f"light {i}: raster shadow ({c.options['shadows']})", f"shadow_raster_{i}.png"))
        share = "no covered pixel" if s["mitsuba_fraction"] is None else \
            f"{100 * s['mitsuba_fraction']:.2f} % of covered pixels in shadow"
        out.append(mask(c.reference.shadow[..., i], ref_covered, f"light {i}: Mitsuba shadow rays ({share})",
                        f"shadow_mitsuba_{i}.png"))
        if s["available"]:
            out.append(_figure(f"shadow_difference_{i}.png", f"light {i}: shadow difference on the points facing "
                               "the light", SHADOW_COLOURS[s["kind"]], k,
                               legend=_counted(shadow_legend, s["kind"].astype(np.intp))))
    return out


def falloff_lines(c, k, exposure):
    """The raster's preview with every profile's line drawn on it, and the line colours."""
    colours = figures.line_colours(max(1, len(c.falloff)))
    lines = [(p.pixels, p.axis, colours[j]) for j, p in enumerate(c.falloff)]
    legend = [(colours[j], f"light {p.light}, {p.object!r} {p.axis} {p.line}") for j, p in enumerate(c.falloff)]
    pixels = figures.draw_lines(to_srgb8(c.raster.rgb, exposure), k, lines)
    return Figure(file="falloff_lines.png", caption="the falloff profiles' lines on the raster's image",
                  pixels=pixels, bar=None, legend=legend), colours


def section_figures(sections, exposure):
    """The extra sections as (Section, [Figure]); checks them first."""
    out = []
    for i, section in enumerate(sections):
        where = f"write_report: section {i}"
        if not (isinstance(section, (tuple, list)) and len(section) == 4):
            raise SceneError(f"{where}: expected (title, sentence, {{caption: image}}, {{metric: value}}), "
                             f"got {type(section).__name__}")
        section = Section(*section)
        if not (isinstance(section.title, str) and isinstance(section.sentence, str)
                and isinstance(section.images, dict) and isinstance(section.metrics, dict)):
            raise SceneError(f"{where}: expected a str title and sentence and dict images and metrics")
        where = f"{where} ({section.title!r})"
        for name, value in section.metrics.items():
            if not isinstance(value, (str, int, float, np.number)):
                raise SceneError(f"{where} metric {name!r}: expected a number or a string, got {type(value).__name__}")
        shown = []
        for j, (caption, image) in enumerate(section.images.items()):
            rgb, bar = _section_image(image, str(caption), exposure, f"{where} image {caption!r}")
            shown.append(_figure(f"section{i}_{j}.png", str(caption), rgb, figures.scale_for(rgb.shape[1]), bar))
        out.append((section, shown))
    return out


def _section_image(image, caption, exposure, where):
    if isinstance(image, (str, Path)):
        import imageio.v3 as iio

        path = Path(image)
        if not path.is_file() or path.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
            raise SceneError(f"{where}: {path} is not a PNG file")
        pixels = np.asarray(iio.imread(path))
        pixels = np.repeat(pixels[..., None], 3, axis=-1) if pixels.ndim == 2 else pixels[..., :3]
        return (pixels >> 8).astype(np.uint8) if pixels.dtype == np.uint16 else pixels.astype(np.uint8), None
    array = np.asarray(image)
    if array.ndim == 3 and array.shape[2] == 3 and array.dtype == np.uint8:
        return array, None
    if array.ndim == 3 and array.shape[2] == 3 and np.issubdtype(array.dtype, np.floating):
        return to_srgb8(array, exposure), None
    if array.ndim == 2 and np.issubdtype(array.dtype, np.floating):
        return figures.scalar_map(array, caption)
    raise SceneError(f"{where}: expected a PNG path, an (H, W, 3) float or uint8 array or an (H, W) float array, "
                     f"got {array.dtype} {array.shape}")


def write_reference_exr(path, c) -> Path:
    """The reference's arrays as an EXR with the raster's channel names (see the module
    docstring), atomically."""

    ref = c.reference
    like = SimpleNamespace(rgb=c.expected, depth=ref.depth, normal=ref.normal, object_id=ref.object_id,
                           face=ref.face, shadow=ref.shadow, per_light=ref.lights, scene=c.scene, stats={})
    channels = channels_of(like)
    for name in ("unshadowed", "shadowed"):
        for k, channel in enumerate("RGB"):
            channels[f"{name}.{channel}"] = np.ascontiguousarray(getattr(ref, name)[..., k], dtype=np.float32)
    header = {key: value for key, value in header_of(like).items()
              if key not in ("raster:hsr", "raster:shading", "raster:shadows")}
    settings = ", ".join(f"{key}={value}" for key, value in ref.settings.items())
    header.update(software=f"validation (Mitsuba 3, {c.variant})",
                  comments=f"Mitsuba reference ({settings}); RGB = the radiance the raster is compared with "
                           f"({'shadowed' if c.shadowed else 'unshadowed'}); object_id indexes raster:objects")
    return write_atomically(*layers_job(path, header, channels))


def _plain(value):
    """``value`` with NumPy scalars as Python numbers and infinities as strings, for JSON."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if not isinstance(v, np.ndarray)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None if np.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def metrics_summary(c, checks, thresholds, title, exposure, delta_e, sections) -> dict:
    """What metrics.json holds: the verdict, every check and every metric."""
    return _plain({
        "title": title, "size": list(c.scene.camera.size), "options": c.options, "variant": c.variant,
        "exposure": exposure, "verdict": c.verdict(thresholds), "failures": c.failures(thresholds),
        "exemption": c.exemption, "thresholds": thresholds,
        "checks": [{key: getattr(check, key) for key in ("name", "value", "threshold", "passed", "rule", "at_most",
                                                          "exempt", "required", "status")} for check in checks],
        "visibility": c.visibility, "shadows": c.shadows, "radiance": c.radiance, "colour_difference": delta_e,
        "falloff": [{"light": p.light, "object": p.object, "axis": p.axis, "line": p.line, "samples": len(p.pixels),
                     "errors": p.errors} for p in c.falloff],
        "notes": c.notes,
        "sections": [{"title": s.title, "sentence": s.sentence, "metrics": s.metrics} for s, _ in sections],
        "physical_gap": None if c.gap is None else c.gap.metrics,
    })


# ----------------------------------------------------------------------------- the page

STYLE = f"""
body {{ font-family: sans-serif; font-size: 14px; margin: 1.2em; color: #222; }}
h2 {{ margin: 1.2em 0 0.4em; border-bottom: 1px solid #ccc; }}
.verdict {{ color: white; padding: 0.6em 1em; border-radius: 4px; }}
.verdict.pass {{ background: {PASS_COLOUR}; }} .verdict.fail {{ background: {FAIL_COLOUR}; }}
.verdict.na {{ background: {NA_COLOUR}; }}
.verdict .word {{ font-size: 2.2em; font-weight: bold; letter-spacing: 0.05em; }}
.verdict ul {{ margin: 0.4em 0 0.2em; }} .verdict li {{ font-family: monospace; }}
table {{ border-collapse: collapse; }} th, td {{ border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; }}
td.num {{ text-align: right; font-family: monospace; }}
td.pass {{ color: {PASS_COLOUR}; font-weight: bold; }} td.exempt, td.na {{ color: #777; }}
tr.fail td, tr.missing td {{ background: #fdecea; }}
td.fail, td.missing {{ color: {FAIL_COLOUR}; font-weight: bold; }}
figure {{ display: inline-block; vertical-align: top; margin: 0 1.2em 1.2em 0; }}
figure img.px {{ image-rendering: pixelated; max-width: none; display: block; }}
figcaption {{ font-size: 0.85em; margin-top: 0.3em; }}
.bar {{ position: relative; height: 12px; margin-top: 4px; border: 1px solid #888; }}
.bar .mark {{ position: absolute; top: -3px; bottom: -3px; width: 2px; margin-left: -1px; background: #000; }}
.ticks {{ position: relative; height: 1.3em; font-size: 0.75em; }}
.ticks span {{ position: absolute; transform: translateX(-50%); white-space: nowrap; }}
.ticks span.first {{ transform: none; }} .ticks span.last {{ transform: translateX(-100%); }}
.ticks.marks span {{ color: #000; font-weight: bold; }}
.legend {{ font-size: 0.8em; margin-top: 0.3em; }}
.sw {{ display: inline-block; width: 0.9em; height: 0.9em; border: 1px solid #555; vertical-align: middle;
       margin-right: 0.35em; }}
img.plot {{ max-width: 100%; }}
"""


def _e(text) -> str:
    return html.escape(str(text))


def _number(value, at_most=True) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.6f}" if not at_most else f"{value:.3g}"


def _ticks(entries, extra="", edge=0.0) -> str:
    """Labels at positions along a bar: centred, but starting at (ending at) positions
    within ``edge`` of the left (right) end, so that none sticks out."""
    spans = []
    for pos, label in entries:
        kind = ' class="first"' if pos <= edge else ' class="last"' if pos >= 1.0 - edge else ""
        spans.append(f'<span{kind} style="left:{100 * pos:.2f}%">{_e(label)}</span>')
    return f'<div class="ticks{extra}">{"".join(spans)}</div>'


def _bar_html(bar, width) -> str:
    marks = "".join(f'<div class="mark" style="left:{100 * pos:.2f}%"></div>' for pos, _ in bar.marks)
    rows = "".join(_ticks([mark], " marks", edge=0.3) for mark in bar.marks)
    return (f'<div style="width:{width}px"><div class="bar" style="background:{figures.gradient_css(bar)}">'
            f'{marks}</div>{_ticks(bar.ticks)}{rows}<div class="ticks"><span class="first">{_e(bar.label)}'
            "</span></div></div>")


def _legend_html(legend) -> str:
    return '<div class="legend">' + "".join(
        f'<div><span class="sw" style="background:rgb({int(r)},{int(g)},{int(b)})"></span>{_e(label)}</div>'
        for (r, g, b), label in legend) + "</div>"


def _figure_html(f) -> str:
    h, w = f.pixels.shape[:2]
    parts = [f'<figure style="max-width:{max(w, 200)}px">',
             f'<img class="px" src="{f.file}" width="{w}" height="{h}" alt="{_e(f.caption)}">']
    if f.bar is not None:
        parts.append(_bar_html(f.bar, w))
    if f.legend:
        parts.append(_legend_html(f.legend))
    parts.append(f"<figcaption>{_e(f.caption)}</figcaption></figure>")
    return "".join(parts)


#: CSS class of a check's status where the status is no class name.
STATUS_CLASS = {"not available": "na"}


def _checks_html(checks) -> str:
    rows = []
    for check in checks:
        status = STATUS_CLASS.get(check.status, check.status)
        word = {"pass": "pass", "fail": "FAIL", "exempt": "exempt", "na": "not available",
                "missing": "NOT AVAILABLE (required)"}[status]
        note = f' title="{_e(check.exempt)}"' if check.exempt else ""
        rows.append(f'<tr class="{status}"><td>{_e(check.name)}</td><td class="num">'
                    f'{_number(check.value, check.at_most)}</td><td class="num">{"≤" if check.at_most else "≥"} '
                    f'{_number(check.threshold, check.at_most)}</td><td class="{status}"{note}>{word}'
                    f"{' (exempt)' if check.exempt and check.passed else ''}</td></tr>")
    return ('<table class="checks"><tr><th>check</th><th>value</th><th>threshold</th><th>result</th></tr>'
            + "".join(rows) + "</table>")


def _table_html(rows) -> str:
    return "<table>" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows) + "</table>"


def _banner_html(c, checks, title) -> str:
    failed = [check for check in checks if check.failed]
    missing = [check for check in checks if check.missing]
    size = "{} x {}".format(*c.scene.camera.size)
    opts = ", ".join(f"{key}={value}" for key, value in c.options.items())
    what = f"{_e(title)}, {size} px, {_e(opts)}; Mitsuba {_e(c.variant)}"
    if failed or missing:
        items = "".join(f"<li>{_e(check.failure)}</li>" for check in failed + missing)
        head = "; ".join(([f"{len(failed)} of {len(checks)} checks failed"] if failed else [])
                         + ([f"{len(missing)} required checks had nothing to measure"] if missing else []))
        kind, word = ("fail", "FAIL") if failed else ("na", "NOT AVAILABLE")
        return (f'<div class="verdict {kind}"><div class="word">{word}</div><div>{head}: {what}</div>'
                f"<ul>{items}</ul></div>")
    exempt = f"<div>radiance and falloff checks exempt: {_e(c.exemption)}</div>" if c.exemption else ""
    return (f'<div class="verdict pass"><div class="word">PASS</div><div>all {len(checks)} checks hold: '
            f"{what}</div>{exempt}</div>")


def write_report(comparison, directory, title: str = "scene", exposure: float = 0.0, thresholds=None,
                 progress=None) -> Path:
    """Write the report of ``comparison`` (:class:`validation.Comparison`) into ``directory``
    (created); returns its index.html. ``thresholds`` override :data:`validation.THRESHOLDS`
    by name (as in :meth:`~validation.Comparison.checks`); ``progress`` is called with a
    short line before each long step."""
    say = progress or (lambda line: None)
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(f"{directory}: cannot create the report folder ({exc.strerror})") from None
    c = comparison
    sections = section_figures(c.sections, exposure)
    checks = c.checks(thresholds)
    t = {**THRESHOLDS, **(thresholds or {})}
    k = figures.scale_for(c.raster.rgb.shape[1])
    say("report: images and the colour difference")
    radiance, delta_e = radiance_figures(c, k, exposure, t)
    visibility = visibility_figure(c, k)
    shadows = shadow_figures(c, k, exposure)
    lines, colours = falloff_lines(c, k, exposure)
    for f in radiance + [visibility] + shadows + [lines] + [f for _, shown in sections for f in shown]:
        figures.write_png8(directory / f.file, f.pixels)
    if c.falloff:
        say("report: falloff figure")
        falloff_figure(directory / "falloff.png", c.falloff, t, colours)
        falloff = _figure_html(lines) + '<img class="plot" src="falloff.png" alt="falloff profiles">'
    else:
        falloff = "<p>No lit planar surface to profile.</p>"
    say("report: EXRs and metrics.json")
    write_exr(directory / "raster.exr", c.raster)
    write_reference_exr(directory / "mitsuba.exr", c)
    summary = metrics_summary(c, checks, t, title, exposure, delta_e, sections)
    text = json.dumps(summary, indent=1, allow_nan=False, default=str)
    write_atomically(directory / "metrics.json", lambda tmp: Path(tmp).write_text(text, encoding="utf-8"), ".json")

    measurements = [row for row in c.table() if row[0] != "verdict"]
    last_radiance = max(i for i, (name, _) in enumerate(measurements) if name.startswith("radiance"))
    measurements.insert(last_radiance + 1, ("colour difference (ΔE 2000 of the previews)",
                                            f"mean {delta_e['mean']:.3g}, p99 {delta_e['p99']:.3g}, "
                                            f"max {delta_e['max']:.3g} over {delta_e['pixels']} pixels"))
    extra = "".join(
        f"<h2>{_e(s.title)}</h2><p>{_e(s.sentence)}</p>" + "".join(_figure_html(f) for f in shown)
        + (_table_html((name, value if isinstance(value, str) else _number(value)) for name, value in s.metrics.items())
           if s.metrics else "") for s, shown in sections)
    shadow_title = "Shadow regions" if c.shadowed else "Shadows (Mitsuba only: the raster draws none)"
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_e(title)}: raster against Mitsuba</title>
<style>{STYLE}</style></head>
<body>
{_banner_html(c, checks, title)}
<h2>Checks</h2>
{_checks_html(checks)}
<h2>Radiance</h2>
<p>Previews at exposure {exposure:+g}; images enlarged {k}x, one block per pixel.</p>
<div>{''.join(_figure_html(f) for f in radiance[:3])}</div>
<div>{''.join(_figure_html(f) for f in radiance[3:])}</div>
<h2>Visibility</h2>
{_figure_html(visibility)}
<h2>{shadow_title}</h2>
{''.join(_figure_html(f) for f in shadows)}
<h2>Radiometric falloff</h2>
{falloff}
<h2>Measurements</h2>
{_table_html(measurements)}
{extra}
<h2>Files</h2>
<ul><li><a href="raster.exr">raster.exr</a>: the raster's image, every AOV a layer</li>
<li><a href="mitsuba.exr">mitsuba.exr</a>: the Mitsuba reference's arrays, the same channel names</li>
<li><a href="metrics.json">metrics.json</a>: every metric, check, threshold and the verdict</li></ul>
</body></html>
"""
    return write_atomically(directory / "index.html", lambda tmp: Path(tmp).write_text(page, encoding="utf-8"),
                            ".html")
