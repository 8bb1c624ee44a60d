"""Measured costs of the shading modes and shadow methods: the planner's time model.

The model of one ``raster.render`` in seconds, for an image of ``P`` pixels and a scene of
``T`` triangles in ``O`` objects whose lights have ``S`` samples in all (one per point,
directional or spot light, ``n^2`` per area light), each term a coefficient ``c`` with
its ``pixel``, ``triangle``, ``object`` and ``frame`` (constant) parts:

    t = cost(hsr) (P (base.pixel + shade.pixel + S light.pixel) + c(base) + c(shade) + S c(light))
        + S (cost(hsr) P shadow.pixel + c(shadow))    c(x) = x.triangle T + x.object O + x.frame
        + S_map faces R^2 texel          (shadow maps of lights at a finite distance)
        + S_inf R^2 texel_whole          (shadow maps of lights at infinity)

``base`` is a frame with no light (visibility, surface points, output), ``shade`` a
shading mode's work once per frame (interpolation, the ambient term) and ``light`` its
work per light sample (one light's direct term); they are told apart by renders under one
and under :data:`LIGHTS` point lights.

``cost(hsr)`` is the hidden-surface method's own ``Method.cost`` (its whole-frame time
relative to the Z-buffer's), applied to all but the shadow passes' set-up: a method that
shades more points than pixels (the A-buffer's fragments) tests as many more for shadow.
A shadow map of resolution ``R`` has ``faces R^2`` texels per light sample: six faces for
a light that shines every way, one for a light with a frustum or at infinity. Of a light
at a finite distance only the windows its points reach are drawn, a share of those texels
that ``texel`` averages over; an orthographic map of a light at infinity is drawn whole
(``texel_whole``). The coefficients (seconds per pixel, triangle, object, frame and
texel) are fitted by least squares to renders of spheres on a floor, at two image sizes,
two tessellations and two numbers of spheres (:func:`measure`), and kept in
``costs.json`` beside this module with the machine they were measured on; ``python -m
raster.costs`` measures them again.
"""

from __future__ import annotations

import json
import platform
import time
from functools import cache
from pathlib import Path

import numpy as np

PATH = Path(__file__).with_name("costs.json")
#: Calibration: image sizes, sphere segments, shadow-map resolutions, timed runs per render.
SIZES = ((160, 120), (320, 240))
SEGMENTS = (16, 64)
BALLS = (1, 6)
MAP_RESOLUTIONS = (256, 1024)
REPEATS = 5
#: Point lights of the renders that tell a shading mode's work per light from its work per frame.
LIGHTS = 4


@cache
def load() -> dict:
    """The measured coefficients (see the module docstring)."""
    return json.loads(PATH.read_text())


def cpu_seconds(fn, repeats: int) -> float:
    """The least CPU time (``time.process_time``) of ``repeats`` calls of ``fn`` after one
    warm-up call: on a shared machine the CPU time of a single-threaded call is steadier
    than its wall time."""
    fn()
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return float(best)


def _scene(size, segments, balls, lights=1, at_infinity=False):
    from . import Camera, DirectionalLight, Material, Object, PointLight, Scene, mesh

    floor = mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]])
    objects = [Object("floor", floor, Material("floor", kd=(0.5, 0.5, 0.5)))]
    radius = 0.6 / np.sqrt(balls)
    for k in range(balls):
        centre = (1.6 * (k / max(balls - 1, 1) - 0.5) if balls > 1 else 0.0, radius, 0.3 * (k % 2))
        ball = mesh.sphere(centre, radius, segments=segments, rings=segments // 2)
        objects.append(Object(f"ball {k}", ball, Material("ball", kd=(0.6, 0.3, 0.2), ks=0.3, ns=24)))
    around = np.radians(np.arange(lights) * 360 / max(lights, 1))
    light = [PointLight((1.5 * np.cos(a) - 2 * np.sin(a), 3, 1.5 * np.sin(a) + 2 * np.cos(a)), (6, 6, 6))
             for a in around]
    if at_infinity:
        light = [DirectionalLight((-1.5, -3, -2), (1, 1, 1))]
    return Scene(Camera((0, 1.6, 3.5), (0, 0.5, 0), (0, 1, 0), 50, size), objects, light, ambient=(0.05, 0.05, 0.05))


def _fit(rows, values) -> list[float]:
    """Least-squares coefficients, clipped at 0 (a cost is never negative)."""
    solution, *_ = np.linalg.lstsq(np.asarray(rows, dtype=np.float64), np.asarray(values), rcond=None)
    return [max(float(c), 0.0) for c in solution]


def measure(repeats: int = REPEATS) -> dict:
    """Time the calibration renders and fit the coefficients of the model."""
    from .render import render
    from .shading import SHADING

    modes = list(SHADING)
    rows, texel_rows = [], []
    base, shade, light, volume, maps = [], {m: [] for m in modes}, {m: [] for m in modes}, [], []
    for size in SIZES:
        for segments in SEGMENTS:
            for balls in BALLS:
                lit, dark = _scene(size, segments, balls), _scene(size, segments, balls, lights=0)
                many = _scene(size, segments, balls, lights=LIGHTS)
                sun = _scene(size, segments, balls, at_infinity=True)
                p, t, o = size[0] * size[1], lit.triangle_count, len(lit.objects)
                rows.append([p, t, o, 1])
                base.append(cpu_seconds(lambda: render(dark, shading="flat"), repeats))
                for m in modes:
                    one = cpu_seconds(lambda: render(lit, shading=m), repeats)
                    per_light = (cpu_seconds(lambda: render(many, shading=m), repeats) - one) / (LIGHTS - 1)
                    light[m].append(per_light)
                    shade[m].append(one - per_light - base[-1])
                phong = base[-1] + shade["phong"][-1] + light["phong"][-1]
                volume.append(cpu_seconds(lambda: render(lit, shadows="volume"), repeats) - phong)
                sun_phong = cpu_seconds(lambda: render(sun), repeats)
                for r in MAP_RESOLUTIONS:
                    texel_rows.append([p, t, o, 1, 6 * r * r, 0])
                    maps.append(cpu_seconds(lambda: render(lit, shadows="map", map_resolution=r), repeats) - phong)
                    texel_rows.append([p, t, o, 1, 0, r * r])
                    maps.append(cpu_seconds(lambda: render(sun, shadows="map", map_resolution=r), repeats) - sun_phong)
    keys = ("pixel", "triangle", "object", "frame")
    fitted_map = _fit(texel_rows, maps)
    return {
        "measured": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}",
        "how": f"python -m raster.costs: least CPU time of {repeats} renders after a warm-up, spheres on a floor, "
               f"no, one and {LIGHTS} point lights or a directional light, sizes {SIZES}, sphere segments "
               f"{SEGMENTS}, spheres {BALLS}, maps {MAP_RESOLUTIONS}",
        "base": dict(zip(keys, _fit(rows, base))),
        "shade": {m: dict(zip(keys, _fit(rows, shade[m]))) for m in modes},
        "light": {m: dict(zip(keys, _fit(rows, light[m]))) for m in modes},
        "shadows": {"none": dict.fromkeys(keys + ("texel", "texel_whole"), 0.0),
                    "volume": {**dict(zip(keys, _fit(rows, volume))), "texel": 0.0, "texel_whole": 0.0},
                    "map": dict(zip(keys + ("texel", "texel_whole"), fitted_map))},
    }


def main() -> None:
    data = measure()
    PATH.write_text(json.dumps(data, indent=2) + "\n")
    print(json.dumps(data, indent=2))


if __name__ == "__main__":
    main()
