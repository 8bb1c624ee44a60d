"""validation: the raster renderer checked against Mitsuba 3.

>>> import raster, validation
>>> scene = raster.load_scene("scenes/spheres.toml")
>>> result = validation.compare(scene, shading="phong")     # raster vs Mitsuba
>>> result.failures()                                       # [] when every threshold holds
>>> validation.write_report(result, "out/spheres-report")

The variant is chosen before Dr.Jit is imported (:mod:`validation.variant`):
``llvm_ad_rgb`` with an LLVM >= 16, else ``scalar_rgb``; ``VALIDATION_VARIANT`` forces one.

How each textbook quantity maps to Mitsuba
------------------------------------------
Textbook plugins (``plugins="textbook"``) reproduce the raster's local model exactly;
the physical ones (``plugins="physical"``) are Mitsuba's own, the physically based
cross-check. ``I_l`` is a light's intensity, ``f(d)`` its attenuation.

| Textbook (raster)          | Textbook plugins (exact)                       | Physical cross-check                   |
|----------------------------|------------------------------------------------|----------------------------------------|
| triangles, vertex normals  | ``mi.Mesh`` from the same arrays (float32),    | same                                   |
|                            | faces in mesh order; normals for smooth        |                                        |
|                            | objects, none for flat ones                    |                                        |
| camera, fov along x        | ``perspective``, ``fov_axis="x"``, same        | same                                   |
|                            | look-at and near plane                         |                                        |
| one sample per pixel       | ``stratified``, ``jitter=False``, 1 spp,       | same                                   |
| centre                     | ``box`` filter; k*k spp = k x k grid           |                                        |
| diffuse ``k_d N.L``        | ``textbook`` BSDF, ``eval`` =                  | ``diffuse``, reflectance ``k_d``; none |
|                            | ``k_d N.L + k_s spec``                         | for ``k_d > 1`` (named, left out)      |
| specular ``k_s (N.H)^ns``, | ``textbook`` BSDF, ``specular`` blinn or phong | no twin: objects with ``k_s > 0`` left |
| ``k_s (V.R)^ns``           |                                                | out                                    |
| two-sided open surface     | ``textbook`` ``two_sided``: N flipped by the   | ``twosided`` around ``diffuse``        |
|                            | geometric normal (the raster's rule)           |                                        |
| point light, ``f = 1/d^2`` | ``textbook_point``, weight ``I_l f(d)``        | ``point``, intensity ``pi I_l``        |
| ``f = min(1, 1/q(d))``     | ``textbook_point``, ``quadratic``              | no twin: the light is left out         |
| (``q = a0+a1 d+a2 d^2``)   | (or ``none`` for ``f = 1``)                    |                                        |
| Warn spotlight ``cos^p``,  | ``textbook_spot``: ``textbook_point`` weight   | no twin (Mitsuba's ``spot`` ramps      |
| cone, flaps                | times ``cos^p``, 0 outside cone and flaps, in  | linearly to its cutoff, has no flaps): |
|                            | Mitsuba's ``look_at`` light frame              | the light is left out                  |
| directional light          | ``directional``, irradiance ``I_l``, same      | ``directional``, irradiance ``pi I_l`` |
|                            | ``direction`` (where light travels)            |                                        |
| area light ``L_e``,        | one ``textbook_patch`` per sample, weight      | ``area``, radiance ``L_e``, on the     |
| n x n samples              | ``L_e (A/N) max(0, cos theta_j) / (pi d^2)``   | lamp's shape (the limit as n grows)    |
| ambient ``k_a I_a``        | ``k_a I_a`` per object, added at the visible   | ``constant`` environment ``I_a``:      |
|                            | point by the reference integrator              | equals ``k_a I_a`` on unoccluded       |
|                            |                                                | convex objects if ``k_a = k_d``        |
| shadow factor ``s_i``      | shadow ray ``spawn_ray_to`` the light from the | same                                   |
|                            | visible point, traced on through transparent   |                                        |
|                            | surfaces (each passes ``k_t``, a closed one    |                                        |
|                            | once per passage); radiance with or without it |                                        |
| depth                      | distance from ``si.p`` to the eye (rays and    | same                                   |
|                            | ``si.t`` start on the near plane)              |                                        |
| object id                  | ``shape.id()`` = the object's name, never      | same                                   |
|                            | shape order                                    |                                        |
| background                 | radiance of rays that hit nothing              | same                                   |

Why these are exact: under Mitsuba's ``direct`` integrator a delta light contributes
``weight x bsdf.eval``; ``textbook_point``'s weight is ``I_l f(d)`` and the ``textbook``
BSDF's ``eval`` (BSDF times cosine) is ``k_d N.L + k_s spec``, so the product is the
textbook term. Mitsuba's ``point`` gives ``intensity / d^2`` and ``diffuse`` gives
``k_d / pi * N.L``, hence ``pi I_l``; its ``directional`` gives ``irradiance x eval``.
The reference integrator (:mod:`validation.plugins`) evaluates every light in turn
instead of picking one at random, so the reference is noise-free; tests check that it
equals Mitsuba's ``direct`` light by light (:func:`direct`).
"""

from .assertion import MitsubaMismatch, assert_matches_mitsuba
from .cache import ReferenceCache
from .compare import THRESHOLDS, Check, Comparison, Section, compare
from .reference import Reference, ambient_environment, direct, reference
from .report import write_report
from .translate import to_mitsuba
from .variant import choose_variant, chosen

__all__ = [
    "Check", "Comparison", "MitsubaMismatch", "Reference", "ReferenceCache", "Section", "THRESHOLDS",
    "ambient_environment",
    "assert_matches_mitsuba", "choose_variant", "chosen",
    "compare", "direct", "reference", "to_mitsuba", "write_report",
]
