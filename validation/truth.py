"""The chart's truth and its error axis: Mitsuba's converged pixel-area average, and Mitsuba
itself as a Monte Carlo renderer at a given sample count.

The truth (:func:`truth`) is :func:`validation.reference` with the textbook plugins and
every shadow ray honoured, ``spp = k*k`` samples per pixel on Mitsuba's ``stratified``
sampler jittered by a seed, box filter, and at each camera sample each area light
sampled on an ``m x m`` grid shifted by the sampler's own point: the average over each
pixel's area and over each area light's surface. An area light enters as its limit, not
its ``n x n`` points: the :class:`ConvergedAreaLight` twin is Mitsuba's ``area`` emitter
on the same parallelogram with radiance ``L_e / pi`` (the textbook BSDF's ``eval`` is
``k_d N.L + k_s spec``, not divided by pi), whose integral the raster's midpoint sum
approaches as ``samples`` grows. The chart's truth is the mean of two such renders with
independent seeds (:func:`mean_truth`); their difference on the chart's own error
measure (:func:`truth_agreement`) is about twice the mean's own error.

The error of an image against the truth (:func:`errors`) is :func:`raster.plan.image_error`
(the measure the planner predicts): per pixel ``|a - t| / max(|u|, f)`` with RGB vectors,
``t`` the truth, ``u`` the truth without shadows (an error inside a shadow counts as a
share of the light lost there, not of the little that is left), ``f`` 1 % of the mean
``|u|`` of the covered pixels (a pixel no light reaches counts its absolute error),
averaged over

* ``error``: the covered pixels, those whose 3 x 3 neighbourhood of pixel centres sees
  an object in the truth's records (so that the background side of an object's edge,
  partly covered, counts too);
* ``error_edges``: the covered pixels near an id edge (the 3 x 3 neighbourhood holds
  more than one object id, background included), where one sample per pixel aliases;
* ``error_interior``: the other covered pixels, where only the shading, shadows and
  light sampling differ.

:func:`mitsuba_sampled` is Mitsuba as its users run it: the ``independent`` sampler
with a seed, ``spp`` samples per pixel, box filter, each light sampled once per sample,
shadows honoured (the same integrator and plugins as the truth).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from raster import AreaLight, Scene
from raster.lights.base import rgb
from raster.plan import image_error

from .reference import centred, integrator_for
from .translate import to_mitsuba


class ConvergedAreaLight(AreaLight):
    """An area light whose Mitsuba twin is the limit of its samples: the ``area`` emitter of
    radiance ``L_e / pi`` on its parallelogram (the textbook plugins' units)."""

    @classmethod
    def of(cls, light: AreaLight) -> "ConvergedAreaLight":
        return cls(light.vertices, light.intensity, light.grid, light.name)

    def twin(self, plugins):
        if plugins == "physical":
            return super().twin(plugins)
        return {"type": "area", "radiance": rgb(self.intensity / np.pi)}

    def digest(self):
        return ("converged area",) + super().digest()[1:3]


def converged(scene: Scene) -> Scene:
    """``scene`` with every area light replaced by its :class:`ConvergedAreaLight`."""
    if not any(isinstance(light, AreaLight) for light in scene.lights):
        return scene
    return scene.replace(lights=[ConvergedAreaLight.of(light) if isinstance(light, AreaLight) else light
                                 for light in scene.lights])


def truth(scene: Scene, cache, k: int, m: int, seed: int):
    """The converged reference of ``scene`` (see the module docstring): a
    :class:`validation.Reference` whose ``rgb`` is the shadowed k x k pixel average, area
    lights on an m x m grid per camera sample, from ``cache`` (a
    :class:`validation.ReferenceCache`) or rendered and stored."""
    area = any(isinstance(light, AreaLight) for light in scene.lights)
    return cache.get(converged(scene), spp=k * k, shadows=True, emitter_samples=m if area else 1, seed=seed)


def errors(rgb: np.ndarray, ref) -> dict:
    """``error``, ``error_edges`` and ``error_interior`` of ``rgb`` (H, W, 3) against the
    truth ``ref`` (a :class:`validation.Reference`; see the module docstring)."""
    return image_error(rgb, ref.rgb, ref.unshadowed, ref.object_id)


def mitsuba_sampled(scene: Scene, spp: int, seed: int = 0, repeats: int = 1) -> tuple[np.ndarray, float, float]:
    """Mitsuba as a Monte Carlo renderer (see the module docstring): (rgb (H, W, 3) float64,
    CPU seconds, wall seconds) of ``mi.render``, the best of ``repeats`` after one warm-up
    (Dr.Jit compiles its kernels on the first); loading the scene is not timed."""
    from .variant import mitsuba

    mi = mitsuba()
    scene, _ = centred(converged(scene))
    d = to_mitsuba(scene, plugins="textbook", spp=spp)
    d["camera"]["sampler"] = {"type": "independent", "sample_count": spp, "seed": seed}
    mi_scene = mi.load_dict(d)
    integrator = integrator_for(mi, scene, "textbook", True, [(0.5, 0.5)], rotate=True)

    def run():
        return mi.render(mi_scene, integrator=integrator, spp=spp, seed=seed)

    run()
    cpu, wall = np.inf, np.inf
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        image = run()
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
    return np.array(image, dtype=np.float64)[..., :3], cpu, wall


def mean_truth(a, b):
    """The mean of two truths of independent seeds (radiance and unshadowed radiance; the
    records of ``a``)."""
    return dataclasses.replace(a, rgb=(a.rgb + b.rgb) / 2, unshadowed=(a.unshadowed + b.unshadowed) / 2,
                               shadowed=(a.shadowed + b.shadowed) / 2)


def truth_agreement(a, b) -> dict:
    """The chart's errors of truth ``a`` against truth ``b`` (two seeds): their mean is off
    the converged truth by about half of this."""
    return errors(a.rgb, b)
