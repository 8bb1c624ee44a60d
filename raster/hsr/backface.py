"""Back-face detection alone as a hidden-surface method (``hsr="backface"``).

After back faces are culled (``V . N > 0``, done in object space), the front faces of a
single closed convex object never overlap on the image, so they can be drawn in any
order with no depth comparison at all. For any other scene that is wrong, so this
method checks that the scene is one closed convex object and refuses otherwise.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from .rasterize import fragments, spans
from .registry import Method, exact_unless_transparent, opaque


def not_one_convex_object(scene) -> str | None:
    """None when the scene is one closed, convex object, else why not."""
    if len(scene.objects) != 1:
        return f"exact only for one closed convex object; the scene has {len(scene.objects)} objects"
    obj = scene.objects[0]
    if not obj.mesh.closed:
        return f"object {obj.name!r} is not closed"
    if not obj.mesh.is_convex:
        return f"object {obj.name!r} is not convex"
    return None


def not_exact(scene) -> str | None:
    """None when back-face detection alone gives the exact picture of ``scene``, else why not."""
    return not_one_convex_object(scene) or exact_unless_transparent(scene)


def visible_triangles(scene, geometry):
    """Draw every remaining front face with no depth test (last writer wins); refuses (SceneError)
    any scene but one closed convex object."""
    reason = not_one_convex_object(scene)
    if reason is not None:
        raise SceneError(f"hsr 'backface': {reason} (use hsr='zbuffer')")
    width, height = scene.camera.size
    return without_depth_test(geometry.xy, width, height)


def without_depth_test(xy, width, height):
    """Image-space triangles ``xy`` (T, 3, 2) drawn in order with no depth test, the last
    one drawn at a pixel winning: (H, W) triangle per pixel centre (-1 = none), statistics.
    Exact only where no two triangles overlap; what any other scene would get."""
    tri, row, x0, x1 = spans(xy, width, height)
    frag_tri, pixel, _ = fragments(tri, row, x0, x1, width)
    out = np.full(width * height, -1, dtype=np.int64)
    out[pixel] = frag_tri
    return out.reshape(height, width), {"fragments": int(len(pixel))}


METHOD = Method("backface", opaque(visible_triangles), "back-face detection alone: front faces drawn with no "
                "depth test; refuses any scene but one closed convex object", cost=0.8, not_exact=not_exact,
                exact_because="one closed convex object: its front faces never overlap")
