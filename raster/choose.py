"""Model no more than a scene needs: the cheapest exact method for a scene, and why.

* Hidden surfaces: of the registered methods (``raster.hsr.METHODS``) that are exact for
  the scene (one closed convex object needs only back-face detection; transparent
  materials need the A-buffer; any opaque scene is exact for a per-pixel depth
  comparison), the one with the lowest measured cost.
* Shading: flat shading (one evaluation per polygon) is exact when the notes'
  conditions hold: every surface is faceted (its vertex normals are its face normals),
  every light is at infinity (so N.L is constant over a polygon) and no material has a
  view-dependent specular term. Otherwise Phong shading is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import hsr as hsr_methods
from .scene import Scene


@dataclass(frozen=True)
class Choice:
    """The chosen methods and a sentence for each on why it suffices."""

    hsr: str
    shading: str
    hsr_reason: str
    shading_reason: str


def choose(scene: Scene) -> Choice:
    """The cheapest hidden-surface method and shading mode that are exact for ``scene``."""
    ranked = sorted(hsr_methods.METHODS.values(), key=lambda m: m.cost)
    passed = []
    for method in ranked:
        why_not = method.not_exact(scene)
        if why_not is None:
            break
        passed.append(f"not {method.name}: {why_not}")
    hsr, hsr_reason = method.name, "; ".join([method.exact_because] + passed)

    faceted = all(o.mesh.is_faceted for o in scene.objects)
    distant = all(light.at_infinity for light in scene.lights)
    no_specular = all(not np.any(o.material.ks > 0) for o in scene.objects)
    if faceted and distant and no_specular:
        shading, shading_reason = "flat", ("faceted surfaces, lights at infinity and no specular term: "
                                           "the intensity is constant over each polygon")
    else:
        missing = [text for ok, text in ((faceted, "curved (smooth-normal) surfaces"),
                                         (distant, "lights at a finite distance (point lights)"), (no_specular, "specular terms"))
                   if not ok]
        shading, shading_reason = "phong", f"{', '.join(missing)} make the intensity vary across a polygon"
    return Choice(hsr, shading, hsr_reason, shading_reason)
