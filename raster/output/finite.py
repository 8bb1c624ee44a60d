"""No NaN or inf reaches a file: the check every writer makes, and which objects and
lights made a bad value.

``Z`` (the depth) is inf exactly where nothing is seen, by design; every other value,
and ``Z`` where an object is seen, must be finite.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError

#: At most this many of the bad pixels are looked at to find the lights that made them.
SAMPLES = 1 << 16


def require_finite(image, channels: dict, what: str) -> None:
    """Raise SceneError naming the first channel of ``channels`` {name: (H, W) array} with
    a NaN or inf (``Z``: a NaN, or an inf where an object is seen), with the objects seen
    there and the lights whose contribution overflows there (when ``image`` is known)."""
    seen = None if image is None else np.asarray(image.object_id) >= 0
    for name, values in channels.items():
        values = np.asarray(values)
        if name == "Z":
            bad = np.isnan(values) if seen is None else np.isnan(values) | (np.isinf(values) & seen)
        else:
            bad = ~np.isfinite(values)
        if bad.any():
            raise SceneError(f"{what}: channel {name!r} has {np.count_nonzero(bad)} NaN or infinite values"
                             + culprits(image, bad))


def culprits(image, bad) -> str:
    """' (on objects 'a', 'b'; from light 'key')': the objects seen where ``bad`` (H, W) holds
    and the lights whose arriving intensity overflows float32 there."""
    scene = getattr(image, "scene", None)
    if scene is None:
        return ""
    ids = np.unique(np.asarray(image.object_id)[bad])
    objects = [repr(scene.objects[i].name) for i in ids if i >= 0]
    where = f"on objects {', '.join(objects)}" if objects else "on the background"
    lights = [repr(name) for name in _lights(image, bad)]
    return f" ({where}; from lights {', '.join(lights)})" if lights else f" ({where})"


def _lights(image, bad) -> list[str]:
    """The names of the lights whose part of the radiance is not finite where ``bad`` holds."""
    scene = image.scene
    if image.per_light is not None:
        part = np.asarray(image.per_light)[bad]                                 # (n, L, 3)
        return [name for i, name in enumerate(scene.light_names) if not np.isfinite(part[:, i]).all()]
    seen = np.flatnonzero(bad & (np.asarray(image.object_id) >= 0) & np.isfinite(image.depth))
    if not len(seen):
        return []
    seen = seen[::max(1, len(seen) // SAMPLES)]
    camera = scene.camera
    y, x = np.divmod(seen, camera.width)
    rays = camera.pixel_directions(x + 0.5, y + 0.5) @ camera.rotation
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    points = (camera.eye + np.asarray(image.depth).ravel()[seen][:, None] * rays).astype(np.float32)
    materials = scene.materials
    objects = np.asarray(image.object_id).ravel()[seen]
    coefficient = np.maximum(materials["kd"], materials["ks"]).max(axis=1)[objects].astype(np.float32)
    names = []
    with np.errstate(all="ignore"):
        for name, light in zip(scene.light_names, scene.lights):
            arriving = light.samples(points).scale.max(axis=0) * np.float32(light.intensity.max()) * coefficient
            if not np.isfinite(arriving).all():
                names.append(name)
    return names
