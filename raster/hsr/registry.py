"""The hidden-surface methods as a registry of descriptors.

``render``, ``plan``, the command line, the benchmark and the cross-method tests all
read :data:`METHODS`: a new method is one module that builds a :class:`Method` and one
:func:`register` call.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..errors import SceneError
from ..fragments import Fragments
from ..registry import Registry


def exact_unless_transparent(scene) -> str | None:
    """The opaque methods' rule: exact for every scene without k_t > 0."""
    names = [o.name for o in scene.objects if o.material.kt > 0]
    if names:
        return f"transparent materials (k_t > 0) of {', '.join(repr(n) for n in names[:3])} would be drawn opaque"
    return None


@dataclass(frozen=True)
class Method:
    """A hidden-surface method.

    name : its ``hsr=`` name.
    visible : ``visible(scene, geometry, **options) -> Fragments``.
    summary : one line on what it is.
    options : keyword options of ``raster.render`` that belong to it: {name: what it does}.
    transparency : it composites several fragments per pixel (coverage, k_t).
    cost : its whole-frame time relative to the Z-buffer's, as measured by ``raster bench``
        (the planner's hint).
    not_exact : ``not_exact(scene)``: None when the method gives the exact visible surface
        of ``scene``, else a sentence saying why not.
    exact_because : the sentence saying why it is exact where it is.
    """

    name: str
    visible: Callable[..., Fragments]
    summary: str
    options: dict = field(default_factory=dict)
    transparency: bool = False
    cost: float = 1.0
    not_exact: Callable = exact_unless_transparent
    exact_because: str = "a depth comparison per pixel is exact for any opaque scene"


def opaque(visible_triangles) -> Callable[..., Fragments]:
    """A method's ``visible`` from its ``visible_triangles(scene, geometry, **options)``, which
    returns the (H, W) triangle seen at each pixel centre and its statistics."""
    def visible(scene, geometry, **options) -> Fragments:
        buffer, stats = visible_triangles(scene, geometry, **options)
        return Fragments.at_centres(buffer, stats)

    visible.__doc__ = visible_triangles.__doc__
    return visible


def _check(method):
    if not isinstance(method, Method):
        raise SceneError(f"hsr.register: expected a raster.hsr.Method, got {type(method).__name__}")


METHODS = Registry("render hsr", check=_check, also=("auto",))
register, unregister, get = METHODS.register, METHODS.unregister, METHODS.lookup
