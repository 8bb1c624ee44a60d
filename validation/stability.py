"""The stability suite: every place where a method is known to fail, measured.

Each case (:data:`CASES`, in order) renders its scene from ``scenes/``, measures how the
method fails against a closed form, a second method or Mitsuba, and records how the
renderer explains the failure (a warning category, a statistic, a refusal). A case is
a function ``case(run) -> Case``; :func:`measure` runs them, and
:func:`validation.stability_report.write_report` writes the offline HTML page with a
figure per case and ``stability.json``. ``quick`` runs use small images (the tests'
sizes); the full report renders larger ones. Times are the fastest of a few runs of
``raster.render`` on this machine (the least disturbed by other work): they show a
trend, not a benchmark.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import raster
from raster import SceneError
from raster.plan import plan
from raster.hsr.backface import without_depth_test
from raster.lights.attenuation import NEAREST

from . import metrics

#: The repository's scene folder.
SCENES = Path(__file__).resolve().parent.parent / "scenes"
#: The tests that hold each case to its measurement (in ``tests/test_stability.py``).
TESTS = "tests/test_stability.py"


@dataclass
class Case:
    """One case of the stability report.

    key : its name in ``stability.json`` and the figure's file name.
    title : one line; scene : the scene file(s) it renders (relative to the repository);
    test : the test that checks it; explains : how the renderer says what went wrong;
    numbers : what was measured (plain JSON values); summary : a paragraph on what the
    figure shows; data : the arrays the figure is drawn from (not written to JSON).
    """

    key: str
    title: str
    scene: str
    test: str
    explains: str
    numbers: dict
    summary: str
    data: dict = field(default_factory=dict)


@dataclass
class Run:
    """The settings of one measurement run: ``quick`` (small images), a
    :class:`validation.ReferenceCache` or None (render references afresh)."""

    quick: bool = True
    cache: object = None

    def scene(self, name, quick_width=None, width=None):
        """``scenes/<name>.toml`` at its own size, or ``quick_width`` / ``width`` pixels wide."""
        scene = raster.load_scene(SCENES / f"{name}.toml")
        target = quick_width if self.quick else width
        if target is None:
            return scene
        w, h = scene.camera.size
        return scene.with_size((target, max(3, round(target * h / w))))

    def reference(self, scene, shadows=False):
        """The Mitsuba textbook reference of ``scene`` (shadow rays in ``shadow`` either way)."""
        if self.cache is not None:
            return self.cache.get(scene, shadows=shadows)
        from .reference import reference

        return reference(scene, shadows=shadows)

    @property
    def repeats(self) -> int:
        """Runs per timed render (the fastest is kept)."""
        return 3 if self.quick else 5


def timed(fn, repeats):
    """(fastest seconds, last result) of ``repeats`` calls of ``fn()``."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return float(min(times)), result


def quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` and the warnings it raised (not shown)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn(*args, **kwargs)
    return result, caught


def refusal(scene, **options) -> str | None:
    """The SceneError message of ``raster.render(scene, **options)``, or None when it renders."""
    try:
        raster.render(scene, **options)
    except SceneError as exc:
        return str(exc)
    return None


def finite(*images) -> bool:
    """Whether every image's radiance is finite."""
    return all(bool(np.isfinite(img.rgb).all()) for img in images)


def object_index(scene, name) -> int:
    """The index of the object called ``name``."""
    return [o.name for o in scene.objects].index(name)


# ----------------------------------------------------------------------------- 1. coplanar faces

OPAQUE_AND_ABUFFER = ("zbuffer", "scanline", "warnock", "abuffer")


def depth_ties(scene, first, second) -> np.ndarray:
    """(H, W) pixels whose centre sees objects ``first`` and ``second`` (indices) each alone
    at the same distance (within :data:`validation.metrics.DEPTH_TIE`, relative)."""
    depth = [raster.render(scene.replace(objects=[scene.objects[k]])).record.depth for k in (first, second)]
    both = np.isfinite(depth[0]) & np.isfinite(depth[1])
    with np.errstate(invalid="ignore"):
        return both & (np.abs(depth[0] - depth[1]) <= metrics.DEPTH_TIE * depth[0])


def coplanar(run: Run) -> Case:
    scene = run.scene("coplanar", None, 320)
    pairs = {"facing": ("facing first", "facing second"), "slanted": ("slanted first", "slanted second")}
    ties = {pair: depth_ties(scene, *(object_index(scene, n) for n in names)) for pair, names in pairs.items()}
    any_tie = ties["facing"] | ties["slanted"]
    ref = run.reference(scene)
    images = {m: raster.render(scene, hsr=m) for m in OPAQUE_AND_ABUFFER}
    zbuffer = images["zbuffer"].object_id
    numbers = {"size": list(scene.camera.size),
               "tie_pixels": {pair: int(t.sum()) for pair, t in ties.items()},
               "backface": refusal(scene, hsr="backface"), "methods": {}}
    winners = {}
    for name, img in list(images.items()) + [("mitsuba", ref)]:
        differ = img.object_id != zbuffer
        entry = {"differ_from_zbuffer": int(differ.sum()), "differ_outside_ties": int((differ & ~any_tie).sum()),
                 "first_wins": {pair: float(np.mean(img.object_id[t] == object_index(scene, pairs[pair][0])))
                                for pair, t in ties.items()}}
        if name != "mitsuba":
            v = metrics.visibility(scene, img.geometry, img.geometry, img, ref)
            entry.update(finite=finite(img), mitsuba_depth_ties=v["depth_ties"], mitsuba_edge_ties=v["edge_ties"],
                         mitsuba_errors=v["errors"])
        numbers["methods"][name] = entry
        winners[name] = img.object_id
    return Case("coplanar", "Coplanar faces: which surface wins at a tie", "scenes/coplanar.toml",
                f"{TESTS}::test_coplanar_faces_differ_between_methods_only_at_depth_ties",
                "validation's visibility comparison classes the pixels as depth ties (metrics.visibility "
                "'depth_ties'), and compare() exempts the scene from the radiance thresholds by the named rule "
                "'coplanar surfaces (N depth-tie pixels)'; no method differs from another outside the ties",
                numbers,
                "The object seen at each pixel centre by each method and by Mitsuba, the tie pixels (two "
                "coplanar surfaces at one distance) drawn lighter, and the slanted pair's ties zoomed. On the "
                "facing pair every vertex lies at camera depth "
                "5: the ties are exact and every raster method gives them to the lower index ('facing first'). On "
                "the slanted pair the two planes differ by rounding only: the Z-buffer, Warnock and the A-buffer "
                "decide each pixel by the rounded depths (z-fighting), the scan line per span, Mitsuba by its own "
                "traversal order. The bars give each method's share of the tie pixels won by the first object.",
                {"winners": winners, "ties": ties, "names": [o.name for o in scene.objects]})


# ----------------------------------------------------------------------------- 2. interpenetrating polygons


def interpenetrating(run: Run) -> Case:
    scene = run.scene("interpenetrating", None, 320)
    zbuffer = raster.render(scene)
    plain = raster.render(scene, hsr="scanline", split_intersections=False)
    split = raster.render(scene, hsr="scanline")
    ref = run.reference(scene)
    wrong = plain.object_id != zbuffer.object_id
    numbers = {"size": list(scene.camera.size), "covered": int((zbuffer.object_id >= 0).sum()),
               "wrong_pixels_plain": int(wrong.sum()),
               "wrong_pixels_split": int((split.object_id != zbuffer.object_id).sum()),
               "spans_misordered_plain": plain.stats["spans_misordered"],
               "spans_misordered_split": split.stats["spans_misordered"],
               "depth_spans": plain.stats["depth_spans"], "spans_split": split.stats["spans_split"],
               "mitsuba_errors_plain": metrics.visibility(scene, plain.geometry, plain.geometry, plain, ref)["errors"],
               "mitsuba_errors_zbuffer": metrics.visibility(scene, zbuffer.geometry, zbuffer.geometry, zbuffer,
                                                            ref)["errors"],
               "finite": finite(plain, split, zbuffer)}
    return Case("interpenetrating", "Interpenetrating polygons: the scan line without splitting",
                "scenes/interpenetrating.toml",
                f"{TESTS}::test_the_plain_scan_line_paints_interpenetrating_spans_wrong_and_counts_them",
                "stats['spans_misordered'] of hsr='scanline', split_intersections=False: the spans whose painted "
                "polygon is not the nearest at both ends (0 with splitting)",
                numbers,
                "The Z-buffer's picture, the plain scan line's (one depth comparison per span, reused while the "
                "active edge table keeps its order) and the pixels where they differ. Where polygons pierce each "
                "other the nearest one changes inside a span with no edge there, and the plain method paints the "
                "whole span with the polygon nearest at its start; splitting the span at the planes' crossing "
                "(the default) is exact.",
                {"zbuffer": zbuffer.rgb, "plain": plain.rgb, "wrong": wrong})


# ----------------------------------------------------------------------------- 3. slivers and degenerate triangles


def shoelace(xy) -> float:
    """Area of a polygon (n, 2) of the image plane."""
    x, y = xy[:, 0], xy[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def pixels_inside(xy, size) -> np.ndarray:
    """(H, W) pixels whose whole square lies inside the convex polygon ``xy`` (n, 2) of the
    image plane (either winding): all four corners inside every edge."""
    w, h = size
    gx, gy = np.meshgrid(np.arange(w + 1, dtype=np.float64), np.arange(h + 1, dtype=np.float64))
    edges = np.roll(xy, -1, axis=0) - xy
    side = np.stack([e[0] * (gy - p[1]) - e[1] * (gx - p[0]) for p, e in zip(xy, edges)])
    corner_in = np.all(side > 0, axis=0) | np.all(side < 0, axis=0)
    return corner_in[:-1, :-1] & corner_in[1:, :-1] & corner_in[:-1, 1:] & corner_in[1:, 1:]


def coverage_sums(img) -> np.ndarray:
    """(H, W) the A-buffer's coverage summed over each pixel's fragments."""
    f = img.fragments
    return np.bincount(f.pixel, weights=f.coverage, minlength=f.width * f.height).reshape(f.height, f.width)


def slivers(run: Run) -> Case:
    scene = run.scene("slivers", None, 384)
    cam = scene.camera
    xy = cam.project(np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], dtype=np.float64))
    area = shoelace(xy)
    results = {}
    for hsr in OPAQUE_AND_ABUFFER:
        for shading in ("flat", "gouraud", "phong"):
            img = raster.render(scene, hsr=hsr, shading=shading)
            results[hsr, shading] = img
    ab = results["abuffer", "phong"]
    zb = results["zbuffer", "phong"]
    sums = coverage_sums(ab)
    inside = pixels_inside(xy, cam.size)                    # pixel squares wholly inside the square's image
    numbers = {"size": list(cam.size), "triangles": zb.stats["triangles"], "drawn": zb.stats["drawn"],
               "dropped_degenerate": zb.stats["triangles"] - zb.stats["drawn"] - zb.stats["culled"],
               "finite_everywhere": all(finite(img) for img in results.values()),
               "projected_area_px": area, "coverage_total_px": float(sums.sum()),
               "coverage_total_relative_error": float(abs(sums.sum() - area) / area),
               "interior_pixels": int(inside.sum()),
               "interior_coverage_max_error": float(np.abs(sums[inside] - 1).max()),
               "abuffer_fragments": ab.stats["fragments"], "abuffer_slivers": ab.stats["slivers"],
               "fragments_per_pixel_max": ab.stats["fragments_per_pixel_max"],
               "zbuffer_covered": int((zb.object_id >= 0).sum()),
               "faces_differ_from_zbuffer": {hsr: int((results[hsr, "phong"].face != zb.face).sum())
                                             for hsr in OPAQUE_AND_ABUFFER[1:]}}
    fragments = np.bincount(ab.fragments.pixel, minlength=cam.width * cam.height).reshape(cam.height, cam.width)
    return Case("slivers", "Slivers and degenerate triangles", "scenes/slivers.toml (meshes/slivers.ply)",
                f"{TESTS}::test_slivers_and_degenerate_triangles_stay_finite_and_keep_coverage",
                "degenerate triangles are dropped in object space (stats: 'triangles' - 'drawn' - 'culled'); the "
                "A-buffer counts fragments with area but no subsample (stats['slivers'])",
                numbers,
                "The fan of slivers shaded (Phong, A-buffer), the A-buffer's fragments per pixel (the slivers pile "
                "up along the diagonal to the far corner) and the error of each pixel's summed coverage against 1 "
                "where the pixel lies wholly inside the square (log scale; 0 is drawn at the floor).",
                {"rgb": ab.rgb, "fragments": fragments, "coverage_error": np.where(inside, np.abs(sums - 1), np.nan)})


# ----------------------------------------------------------------------------- 4. near-plane crossings


def plane_hits(camera, point, normal):
    """Per pixel centre: the distance along the ray to the plane (point, normal), the camera
    z of the hit (inf where the ray runs away from it) and the hit point, in float64."""
    w, h = camera.size
    xs, ys = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d = metrics.pixel_rays(camera, xs.ravel(), ys.ravel()).reshape(h, w, 3)
    denom = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.asarray(point) - camera.eye) @ normal / denom
    t = np.where(t > 0, t, np.inf)
    z = t * (d @ camera.rotation[2])
    return t, z, camera.eye + np.where(np.isfinite(t), t, 0)[..., None] * d


def polygon_visibility(scene):
    """Closed form of a scene of convex planar polygons (each object's vertices in order):
    per pixel centre the object seen (-1: none), its distance along the ray and hit point,
    and ``tie``: a hit within 1e-9 (relative) of a polygon's edge or of the near plane,
    which may fall either way."""
    cam = scene.camera
    best = np.full((cam.height, cam.width), np.inf)
    ids = np.full(best.shape, -1)
    point = np.zeros(best.shape + (3,))
    tie = np.zeros(best.shape, dtype=bool)
    for k, obj in enumerate(scene.objects):
        v = obj.mesh.vertices
        normal = np.cross(v[1] - v[0], v[2] - v[0])
        normal /= np.linalg.norm(normal)
        t, z, p = plane_hits(cam, v[0], normal)
        edges = np.roll(v, -1, axis=0) - v
        side = np.stack([np.cross(e, p - a) @ normal / np.linalg.norm(e) for a, e in zip(v, edges)])
        scale = 1e-9 * max(1.0, float(np.abs(v).max()))
        inside = np.isfinite(t) & np.all(side >= 0, axis=0) & (z >= cam.near)
        tie |= np.isfinite(t) & ((np.abs(side).min(axis=0) <= scale) | (np.abs(z - cam.near) <= 1e-9 * cam.near))
        nearer = inside & (t < best)
        best[nearer], ids[nearer], point[nearer] = t[nearer], k, p[nearer]
    return ids, best, point, tie


def diffuse_point_radiance(scene, material, points, normal, light) -> np.ndarray:
    """k_a I_a + k_d I f(d) max(N.L, 0) at points (..., 3) of a plane with unit ``normal``."""
    to_light = light.position - points
    d = np.linalg.norm(to_light, axis=-1)
    cos = np.maximum(to_light @ normal / d, 0)
    return material.ka * scene.ambient + material.kd * (light.intensity * (light.attenuate(d) * cos)[..., None])


def near_plane(run: Run) -> Case:
    base = run.scene("near_plane", None, 320)
    floor = base.objects[object_index(base, "floor")]
    up = np.array([0.0, 1.0, 0.0])
    nears = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.6, 1.0, 1.5, 2.0]
    rows, depth_error = [], None
    for near in nears:
        cam = base.camera
        scene = base.replace(camera=raster.Camera(cam.eye, cam.target, cam.up, cam.fov, cam.size, near))
        img = raster.render(scene)
        ids, t, p, tie = polygon_visibility(scene)
        ok = (img.object_id == 0) & (ids == 0)
        error = np.abs(img.depth[ok] - t[ok]) / t[ok]
        if depth_error is None:                                            # the smallest near plane's
            depth_error = np.full(ok.shape, np.nan)
            depth_error[ok] = error
        rad = diffuse_point_radiance(scene, floor.material, p[ok], up, scene.lights[0])
        rad_error = np.linalg.norm(img.rgb[ok] - rad, axis=-1) / np.linalg.norm(rad, axis=-1)
        _, z, _ = plane_hits(scene.camera, (0, 0, 0), up)
        cut = ok & (z < near * 1.05)                                       # just past the cut
        rows.append({"near": near, "clipped": img.stats["clipped"], "drawn": img.stats["drawn"],
                     "finite": finite(img), "floor_pixels": int(ok.sum()),
                     "visibility_mismatches": int(((img.object_id != ids) & ~tie).sum()),
                     "depth_max_relative_error": float(error.max(initial=0)),
                     "radiance_max_relative_error": float(rad_error.max(initial=0)),
                     "cut_pixels": int(cut.sum()),
                     "cut_depth_max_relative_error": float((np.abs(img.depth[cut] - t[cut]) / t[cut]).max(initial=0))})
    img = raster.render(base)
    return Case("near_plane", "Polygons cut by the near plane", "scenes/near_plane.toml (and a sweep of its near "
                "plane)", f"{TESTS}::test_polygons_cut_by_the_near_plane_keep_the_closed_form_depth_and_radiance",
                "stats['clipped'] counts the triangles cut by the near plane (each becomes one or two)",
                {"size": list(base.camera.size), "scene_near": base.camera.near, "sweep": rows},
                "The scene at its near plane (1.0): the floor and the wall end where the near plane cuts them. "
                "Across a sweep of the near plane from 1e-6 to 2, the largest relative error of the floor's depth "
                "and radiance against the ray-plane intersection and the closed-form diffuse radiance, over all "
                "its pixels and over those just past the cut (camera z within 5 % of the near plane). Right: "
                "where the depth error of the smallest near plane lies: in the one clipped triangle whose cut "
                "vertex projects some 2e8 pixels away, where the float64 interpolation planes (anchored at that "
                "vertex) lose digits; the numbers also count the pixels whose visible surface differs from the "
                "closed form (away from edges and the near plane).",
                {"rgb": img.rgb, "sweep": rows, "depth_error": depth_error})


# ----------------------------------------------------------------------------- 5. a light almost touching a surface

#: The quadratic attenuation [a0, a1, a2] of the sweep (that of near_light.toml's second light).
QUADRATIC = [2, 0, 50]


def near_light(run: Run) -> Case:
    scene = run.scene("near_light", None, 161)
    floor = scene.objects[0]
    up = np.array([0.0, 1.0, 0.0])
    img = raster.render(scene, per_light=True)
    _, _, p = plane_hits(scene.camera, (0, 0, 0), up)
    scene_peaks = []
    for i, light in enumerate(scene.lights):
        expected = diffuse_point_radiance(scene, floor.material, p, up, light) - floor.material.ka * scene.ambient
        got = img.per_light[..., i, :]
        scene_peaks.append({"light": light.name, "attenuation": light.attenuation, "height": float(light.position[1]),
                            "peak": float(got.max()), "closed_form_peak": float(expected.max()),
                            "peak_relative_error": float(abs(got.max() - expected.max()) / expected.max())})
    # The sweep: one light over the middle pixel's foot, lowered from 1 to 1e-24.
    small = scene.with_size((21, 21) if run.quick else (41, 41))
    heights = 10.0 ** -np.arange(0, 25, 1 if run.quick else 0.5)
    sweep = {}
    for label, attenuation in (("inverse-square", "inverse-square"), ("quadratic [2, 0, 50]", QUADRATIC)):
        rows = []
        for h in heights:
            light = raster.PointLight((0, h, 0), (1, 1, 1), attenuation=attenuation)
            out, caught = quiet(raster.render, small.replace(lights=[light]))
            kd = floor.material.kd[0]
            law = 1 / h ** 2 if attenuation == "inverse-square" else min(1.0, 1 / (2 + 50 * h * h))
            clamp = 1 / max(h, NEAREST) ** 2 if attenuation == "inverse-square" else law
            rows.append({"height": float(h), "peak": float(out.rgb[..., 0].max() - floor.material.ka[0] *
                                                            small.ambient[0]),
                         "closed_form": float(kd * law), "clamped_closed_form": float(kd * clamp),
                         "finite": finite(out),
                         "warnings": sorted({type(w.message).__name__ for w in caught})})
        sweep[label] = rows
    return Case("near_light", "A light almost touching a surface", "scenes/near_light.toml (and its light lowered "
                "to 1e-24)",
                f"{TESTS}::test_a_light_almost_touching_a_surface_peaks_at_the_closed_form_and_stays_finite",
                "NearLightWarning (raster.lights) when a lit point is nearer an inverse-square light than "
                f"{NEAREST:.2g} (1/d^2 clamped at {NEAREST ** -2:.2g}); the quadratic attenuation needs none",
                {"size": list(scene.camera.size), "scene_peaks": scene_peaks, "sweep_size": list(small.camera.size),
                 "sweep": sweep},
                "The scene (the inverse-square light at the middle, the quadratic one to the right, both 0.01 "
                "above the floor) and the peak radiance at the light's foot as the light is lowered: under 1/d^2 "
                "it grows as k_d I / h^2 until the clamp at d = 2^-50 holds it (with a NearLightWarning); the "
                "quadratic law min(1, 1/(a0 + a1 d + a2 d^2)) with a0 = 2 stays at k_d I / a0. Points: the raster; "
                "lines: the closed forms.",
                {"rgb": img.rgb, "sweep": sweep})


# ----------------------------------------------------------------------------- 6. shadow-map bias

SHADOW_SCENES = ("grazing", "contact")
#: The bias sweep: both biases at these multiples of their defaults (map_bias 1, map_slope_bias 1.5).
BIAS_SCALES = (0.0, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
RESOLUTIONS = (64, 128, 256, 512, 1024, 2048)


def shadow_counts(scene, ref, **options) -> dict:
    """False (acne) and missed (peter-panning) shadow pixels of ``shadows="map"`` against Mitsuba's
    shadow rays (validation.metrics.shadow_regions), with the map's statistics."""
    img = raster.render(scene, shadows="map", **options)
    s = metrics.shadow_regions(scene, img, ref, "map")[0]
    return {"pixels": s["pixels"], "agreement": s["agreement"],
            "false": s["false_shadow"]["ties"] + s["false_shadow"]["errors"],
            "missed": s["missed_shadow"]["ties"] + s["missed_shadow"]["errors"],
            "errors": s["errors"], "biased": img.stats["shadow_map_biased"], "finite": finite(img)}


def shadow_bias(run: Run) -> Case:
    numbers, bare = {}, {}
    for name in SHADOW_SCENES:
        scene = run.scene(name, 160, 240)
        ref = run.reference(scene, shadows=True)
        bias = [{"scale": k, "map_bias": k, "map_slope_bias": 1.5 * k,
                 **shadow_counts(scene, ref, map_bias=k, map_slope_bias=1.5 * k)} for k in BIAS_SCALES]
        resolution = [{"map_resolution": r, **shadow_counts(scene, ref, map_resolution=r)} for r in RESOLUTIONS]
        numbers[name] = {"size": list(scene.camera.size), "bias": bias, "resolution": resolution}
        bare[name] = raster.render(scene, shadows="map", map_bias=0.0, map_slope_bias=0.0).rgb
    return Case("shadow_bias", "Shadow-map bias: acne and peter-panning",
                "scenes/grazing.toml, scenes/contact.toml",
                f"{TESTS}::test_shadow_map_bias_trades_acne_for_peter_panning_and_says_how_much_it_decided",
                "stats['shadow_map_biased'] counts the map taps the bias decided (the stored depth nearer than the "
                "point by no more than the bias): the acne that no bias would show, and the shadow a too large "
                "one loses",
                numbers,
                "False shadow (acne: the map blocks, Mitsuba's shadow ray does not) and missed shadow "
                "(peter-panning) pixels against the bias, both biases at a multiple of their defaults (map_bias 1, "
                "map_slope_bias 1.5 texels; 0 is drawn at the left edge), the taps the bias decided, and the "
                "agreement with Mitsuba's shadow rays against the map's resolution at the default bias. Left: "
                "both scenes with no bias at all.",
                {"bare": bare, "numbers": numbers})


# ----------------------------------------------------------------------------- 7. Gouraud's lost highlight, Mach bands

MODES = ("flat", "gouraud", "phong")


def gouraud(run: Run) -> Case:
    scene = run.scene("gouraud", None, 480)
    images = {m: raster.render(scene, shading=m) for m in MODES}
    choice = plan(scene)
    phong = images["phong"]
    floor = phong.object_id == object_index(scene, "floor")
    row = int(np.unravel_index(np.argmax(np.where(floor, phong.rgb.mean(axis=-1), -np.inf)), floor.shape)[0])
    highlight = {m: images[m].rgb[row].mean(axis=-1) for m in MODES}
    band = mach_band_profile(scene, images)
    numbers = {"size": list(scene.camera.size), "choose": {"shading": choice.shading, "reason": choice.why["shading"]},
               "highlight_row": row, "highlight_peak": {m: float(v[floor[row]].max()) for m, v in highlight.items()},
               "band_row": band["band_row"], "facet_edges": int(len(band["edges"])),
               "jumps": {m: edge_jumps(band["values"][m], band["theta"], band["face"]) for m in MODES}}
    numbers["gouraud_peak_share"] = numbers["highlight_peak"]["gouraud"] / numbers["highlight_peak"]["phong"]
    return Case("gouraud", "Gouraud's lost highlight and Mach bands", "scenes/gouraud.toml",
                f"{TESTS}::test_gouraud_loses_the_highlight_inside_a_polygon_and_bends_at_its_edges",
                f"raster.plan names Phong shading for the scene and says why: '{choice.why['shading']}'",
                numbers,
                "The three modes side by side; the radiance along the image row through Phong's highlight on the "
                "floor (Gouraud shading evaluates the floor's two triangles at their corners and interpolates, "
                "flat shading once per polygon: both lose it); and along a row across the 12-facet column, the "
                "radiance and its slope against the angle around the column's axis, with the facet edges dashed: "
                "flat shading jumps in value at the edges, Gouraud's slope jumps (the eye sees Mach bands), "
                "Phong's slope stays continuous. The numbers: at each edge the jump of the slope between the "
                "facets on either side, against the typical slope (median over the edges).",
                {"rgb": {m: images[m].rgb for m in MODES}, "highlight": highlight, "floor_row": floor[row],
                 "row": row, **band})


def mach_band_profile(scene, images) -> dict:
    """The radiance of each mode along the image row through the middle of the scene's
    column, against the angle around the column's axis (from the visible points), with
    the facets seen: ``band_row``, ``xs`` (columns), ``theta`` (radians), ``face`` (the polygon
    of each sample: a facet, both of its triangles), ``values`` {mode: (n,)}, ``edges``
    (the angles of the facet edges crossed)."""
    column = object_index(scene, "column")
    img = images["phong"]
    on = img.object_id == column
    rows = np.flatnonzero(on.any(axis=1))
    row = int(rows[len(rows) // 2])
    xs = np.flatnonzero(on[row])[2:-2]                     # away from the silhouette
    cam = scene.camera
    rays = metrics.pixel_rays(cam, xs + 0.5, np.full(len(xs), row + 0.5))
    p = cam.eye + img.record.depth[row, xs][:, None] * rays
    centre = scene.objects[column].mesh.vertices.mean(axis=0)
    theta = np.unwrap(np.arctan2(p[:, 2] - centre[2], p[:, 0] - centre[0]))
    face = img.geometry.polygon[img.record.source[row, xs]]
    change = np.flatnonzero(face[1:] != face[:-1])
    return {"band_row": row, "xs": xs, "theta": theta, "face": face, "edges": 0.5 * (theta[change] + theta[change + 1]),
            "values": {m: images[m].rgb[row, xs].mean(axis=-1).astype(np.float64) for m in MODES}}


def edge_jumps(values, theta, face) -> dict:
    """How a profile (values at angles ``theta``, on facets ``face``) breaks at the facet edges.

    Between neighbouring samples on one facet the slope is dvalue / dtheta. At each edge
    crossed: ``slope_jump`` |slope after - slope before| (from the pairs on either side) and
    ``value_jump`` |the change across the edge - what the mean of those slopes predicts|;
    returned as medians over the edges, ``slope_jump`` relative to the median |slope|.
    """
    dv, dt = np.diff(values), np.diff(theta)
    same = face[1:] == face[:-1]
    slope = np.where(same, dv / np.where(dt == 0, 1.0, dt), np.nan)
    crossings = [k for k in np.flatnonzero(~same) if 0 < k < len(same) - 1 and same[k - 1] and same[k + 1]]
    if not crossings:
        return {"edges": 0, "slope_jump": None, "value_jump": None, "typical_slope": None}
    k = np.array(crossings)
    before, after = slope[k - 1], slope[k + 1]
    typical = float(np.nanmedian(np.abs(slope)))
    return {"edges": len(k), "typical_slope": typical,
            "slope_jump": float(np.median(np.abs(after - before)) / typical) if typical > 0 else None,
            "value_jump": float(np.median(np.abs(dv[k] - 0.5 * (before + after) * dt[k])))}


# ----------------------------------------------------------------------------- 8. A-buffer depth complexity


def layered(base, n) -> raster.Scene:
    """``deep_overlap.toml``'s wall, camera and light with ``n`` panes (k_t 0.8) from z = 1 to
    -1.3, each a little to the right of the one before: all overlap in the middle."""
    wall = base.objects[0]
    pane = base.objects[1].material
    objects = [wall]
    for k in range(n):
        s = k / max(n - 1, 1)
        x0, z = -2.6 + 1.84 * s, 1.0 - 2.3 * s
        objects.append(raster.Object(f"pane {k:02d}", raster.mesh.polygon(
            [[x0, -1.2, z], [x0 + 2.4, -1.2, z], [x0 + 2.4, 1.2, z], [x0, 1.2, z]]), pane))
    return base.replace(objects=objects)


def depth_complexity(run: Run) -> Case:
    base = run.scene("deep_overlap", 96, 320)
    rows = []
    for n in ((1, 4, 16, 24) if run.quick else (1, 2, 4, 8, 16, 24, 32, 48, 64)):
        scene = layered(base, n)
        seconds, img = timed(lambda: raster.render(scene, hsr="abuffer"), run.repeats)
        z_seconds, _ = timed(lambda: quiet(raster.render, scene)[0], run.repeats)
        s = img.stats
        rows.append({"layers": n, "fragments": s["fragments"], "per_pixel_mean": s["fragments_per_pixel_mean"],
                     "per_pixel_max": s["fragments_per_pixel_max"], "list_pixels": s["list_pixels"],
                     "abuffer_seconds": seconds, "zbuffer_seconds": z_seconds, "finite": finite(img)})
    img = raster.render(base, hsr="abuffer")
    bound = img.stats["fragments"] - 1
    message = refusal(base, hsr="abuffer", max_fragments=bound)
    w, h = base.camera.size
    per_pixel = np.bincount(img.fragments.pixel, minlength=w * h).reshape(h, w)
    return Case("depth_complexity", "A-buffer depth complexity", "scenes/deep_overlap.toml (and a sweep of layers)",
                f"{TESTS}::test_the_abuffer_grows_with_depth_complexity_and_refuses_past_its_bound",
                "stats['fragments'], 'fragments_per_pixel_mean' and '_max'; past max_fragments a SceneError "
                "that names the counts and the bound",
                {"size": list(base.camera.size), "deep_overlap": {k: img.stats[k] for k in (
                    "fragments", "fragments_per_pixel_mean", "fragments_per_pixel_max", "list_pixels")},
                 "refusal_bound": bound, "refusal": message, "sweep": rows},
                "The fragments per pixel of deep_overlap.toml (24 panes of k_t 0.8 over a wall), and for a sweep of "
                "pane counts the fragments per pixel (mean and largest) and the time of a whole A-buffer render "
                "against the Z-buffer's (which keeps one surface per pixel). With max_fragments one below the "
                "scene's count the A-buffer refuses before it allocates the table.",
                {"per_pixel": per_pixel, "sweep": rows})


# ----------------------------------------------------------------------------- 9. Warnock subdivision depth


def warnock_depth(run: Run) -> Case:
    base = run.scene("tiny_polygons")
    rows = []
    for width in ((32, 64) if run.quick else (32, 64, 128, 256, 512)):
        scene = base.with_size((width, width * 3 // 4))
        seconds, img = timed(lambda: raster.render(scene, hsr="warnock"), run.repeats)
        z_seconds, zb = timed(lambda: raster.render(scene), run.repeats)
        s = img.stats
        rows.append({"size": list(scene.camera.size), "max_depth": s["max_depth"],
                     "areas_visited": s["areas_visited"], "areas_per_level": s["areas_per_level"],
                     "endings": s["endings"], "pixel_fragments": s["pixel_fragments"],
                     "warnock_seconds": seconds, "zbuffer_seconds": z_seconds,
                     "same_as_zbuffer": bool(np.array_equal(img.object_id, zb.object_id)), "finite": finite(img)})
    return Case("warnock_depth", "Warnock's subdivision on tiny polygons",
                "scenes/tiny_polygons.toml (at several sizes)",
                f"{TESTS}::test_warnock_recurses_to_single_pixels_on_tiny_polygons",
                "stats['max_depth'], 'areas_per_level', 'endings' (how each area ended) and 'pixel_fragments'",
                {"sweep": rows},
                "Warnock's areas per subdivision level, how the areas ended (empty, a single polygon, a surrounding "
                "polygon, one polygon in front of all others, or resolved as single pixels) at each image size, "
                "and the render time against the Z-buffer's: the ~16k polygons of about a pixel each force the "
                "subdivision down to single pixels over the balls.",
                {"sweep": rows})


# ----------------------------------------------------------------------------- 10. back-face detection alone


def backface_nonconvex(run: Run) -> Case:
    scene = run.scene("nonconvex", None, 384)
    zbuffer = raster.render(scene)
    geometry = zbuffer.geometry
    triangles, _ = without_depth_test(geometry.xy, *scene.camera.size)
    polygon = np.where(triangles >= 0, geometry.polygon[geometry.source[np.maximum(triangles, 0)]], -1)
    seen = zbuffer.record.source
    wrong = polygon != np.where(seen >= 0, geometry.polygon[np.maximum(seen, 0)], -1)
    numbers = {"size": list(scene.camera.size), "refusal": refusal(scene, hsr="backface"),
               "culled": zbuffer.stats["culled"], "covered": int((zbuffer.object_id >= 0).sum()),
               "wrong_pixels_without_depth_test": int(wrong.sum()),
               "wrong_share": float(wrong.sum() / max(1, (zbuffer.object_id >= 0).sum())),
               "not_exact": raster.hsr.METHODS["backface"].not_exact(scene)}
    return Case("backface_nonconvex", "Back-face detection alone on a non-convex object", "scenes/nonconvex.toml "
                "(meshes/l_block.ply)",
                f"{TESTS}::test_backface_alone_refuses_a_non_convex_object_that_it_would_draw_wrong",
                "hsr='backface' refuses with a SceneError naming the object that is not convex; "
                "raster.plan gives the same reason for not choosing it",
                numbers,
                "The Z-buffer's picture, the faces drawn with back faces culled but no depth test (the last face "
                "drawn at a pixel wins; each polygon of the block in its own colour), and the pixels where that "
                "shows the wrong face: the near arm's end is painted over by the far arm's inner face.",
                {"rgb": zbuffer.rgb, "polygon": polygon, "wrong": wrong})


# ----------------------------------------------------------------------------- 11. the eye inside a closed object


def inside_closed(run: Run) -> Case:
    scene = run.scene("conventions/inside_box", None, 256)
    ref = run.reference(scene)
    room, ball = object_index(scene, "room"), object_index(scene, "ball")
    shown = {}
    for hsr in OPAQUE_AND_ABUFFER:
        img = raster.render(scene, hsr=hsr)
        shown[hsr] = {"room_pixels": int((img.object_id == room).sum()),
                      "ball_pixels": int((img.object_id == ball).sum()),
                      "background_pixels": int((img.object_id < 0).sum()), "culled": img.stats["culled"],
                      "finite": finite(img)}
    img = raster.render(scene)
    same = (img.object_id == ref.object_id) & (ref.object_id == ball) & ~metrics.near_edges(img.object_id)
    error = metrics.relative_error(img.rgb[same], ref.rgb[same])
    ball_back = int(np.count_nonzero(np.einsum("ij,ij->i", scene.objects[ball].mesh.corners[:, 0] - scene.camera.eye,
                                               scene.objects[ball].mesh.face_normals) > 0))
    numbers = {"size": list(scene.camera.size), "methods": shown, "room_triangles": len(scene.objects[room].mesh.faces),
               "ball_back_faces": ball_back, "backface": refusal(scene, hsr="backface"),
               "mitsuba": {"room_pixels": int((ref.object_id == room).sum()),
                           "ball_pixels": int((ref.object_id == ball).sum()),
                           "room_radiance": [float(v) for v in np.unique(ref.rgb[ref.object_id == room][:, 0])[:3]],
                           "ambient_k_a_I_a": float(scene.objects[room].material.ka[0] * scene.ambient[0])},
               "ball_relative_error_max": float(error.max(initial=0))}
    return Case("inside_closed", "The eye inside a closed object", "scenes/conventions/inside_box.toml",
                f"{TESTS}::test_the_eye_inside_a_closed_box_sees_no_walls_where_mitsuba_sees_them_unlit",
                "stats['culled'] counts every triangle of the box (and the ball's back faces): all of the walls "
                "are back faces from inside",
                numbers,
                "The raster (every method the same) and Mitsuba's textbook reference. Closed meshes are one-sided: "
                "from inside the box every face is a back face, culled, and the raster shows the background there; "
                "Mitsuba's rays hit the walls from behind and its one-sided textbook BSDF gives them no light, only "
                "the ambient term k_a I_a the reference adds at every hit. The ball inside is the same in both.",
                {"rgb": img.rgb, "mitsuba": ref.rgb, "ids": img.object_id, "mitsuba_ids": ref.object_id})


# ----------------------------------------------------------------------------- 12. a scene far from the world's origin

#: How far the scenes are moved, along DIRECTION (0: where they are).
OFFSETS = (0.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7)
DIRECTION = np.array([1.0, 0.5, -0.7])


def far_from_origin(run: Run) -> Case:
    base = run.scene("near_plane", None, 320)
    floor = base.objects[object_index(base, "floor")]
    up = np.array([0.0, 1.0, 0.0])
    box = run.scene("shadow_box", 96, 240)
    unmoved = {shadows: raster.render(box, shadows=shadows).shadow for shadows in ("map", "volume")}
    rows, far_rgb = [], None
    for offset in OFFSETS:
        shift = offset * DIRECTION
        scene = base.moved(shift)
        img = raster.render(scene)
        ids, t, p, tie = polygon_visibility(scene)
        ok = (img.object_id == 0) & (ids == 0)
        rad = diffuse_point_radiance(scene, floor.material, p[ok], up, scene.lights[0])
        rad_error = np.linalg.norm(img.rgb[ok] - rad, axis=-1) / np.linalg.norm(rad, axis=-1)
        far_box = box.moved(shift)
        rows.append({"offset": offset, "frame": scene.triangles.frame.tolist(), "floor_pixels": int(ok.sum()),
                     "visibility_mismatches": int(((img.object_id != ids) & ~tie).sum()),
                     "depth_max_relative_error": float((np.abs(img.depth[ok] - t[ok]) / t[ok]).max(initial=0)),
                     "radiance_max_relative_error": float(rad_error.max(initial=0)),
                     **{f"shadow_{shadows}_pixels_changed": int((raster.render(far_box, shadows=shadows).shadow
                                                                 != unmoved[shadows]).sum())
                        for shadows in ("map", "volume")}})
        far_rgb = img.rgb
    return Case("far_from_origin", "A scene far from the world's origin", "scenes/near_plane.toml (moved up to 1e7 "
                "away), scenes/shadow_box.toml (likewise)",
                f"{TESTS}::test_a_scene_far_from_the_origin_keeps_its_closed_form_depth_and_radiance",
                "nothing to say: the shading stage works relative to the scene's centre "
                "(raster.geometry.SourceTriangles.frame) where the scene lies farther from the origin than its "
                "own size, and its float32 keeps the scene's digits",
                {"size": list(base.camera.size), "shadow_size": list(box.camera.size), "sweep": rows},
                "near_plane.toml moved 1e7 along (1, 0.5, -0.7), and the largest relative error of the floor's "
                "depth and radiance against the ray-plane intersection and the closed-form diffuse radiance as the "
                "scene moves away; the numbers also count the pixels of shadow_box.toml's shadow masks (maps and "
                "volumes) that change when it is moved as far. In float32 world coordinates a point 1e6 from the "
                "origin is known to 0.06: the radiance was 2-5 % off there and shadow maps put acne on 3 % of the "
                "image, before the shading stage took the scene's centre as its origin.",
                {"rgb": far_rgb, "sweep": rows})


CASES = {case.__name__: case for case in (coplanar, interpenetrating, slivers, near_plane, near_light, shadow_bias,
                                           gouraud, depth_complexity, warnock_depth, backface_nonconvex, inside_closed,
                                           far_from_origin)}


def measure(keys=None, quick=False, cache=None) -> list[Case]:
    """Run the cases named in ``keys`` (all of :data:`CASES` by default), in order."""
    keys = list(CASES) if keys is None else list(keys)
    unknown = [k for k in keys if k not in CASES]
    if unknown:
        raise SceneError(f"stability cases: unknown {', '.join(map(repr, unknown))} (expected some of "
                         f"{', '.join(CASES)})")
    run = Run(quick=quick, cache=cache)
    return [CASES[k](run) for k in keys]
