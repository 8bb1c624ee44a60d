"""A disk cache of Mitsuba references, keyed by the scene and the reference settings.

The key is a SHA-256 over everything that determines a reference: the scene (camera,
every object's vertices, faces, vertex normals, sidedness and material, the lights,
the ambient and background terms), the settings (plugins, spp, shadows, variant), the
Mitsuba version and the source of the modules that make references. A change to any of
them gives a new key, so a stale entry is never read; it is rebuilt instead.

The folder is outside the source tree: ``$VALIDATION_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/raster-validation``, else ``~/.cache/raster-validation``. Entries are
``.npz`` files written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib.metadata import version
from pathlib import Path

import numpy as np

from raster import Scene
from raster.files import write_atomically

from .reference import Reference

CACHE_ENV = "VALIDATION_CACHE_DIR"
FORMAT = 1
_SOURCES = ("plugins.py", "translate.py", "reference.py", "cache.py")


def default_directory() -> Path:
    """The cache folder (see the module docstring)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "raster-validation"


def scene_digest(scene: Scene) -> str:
    """SHA-256 of everything in ``scene`` that a reference depends on."""
    h = hashlib.sha256()

    def put(*values):
        for v in values:
            if isinstance(v, np.ndarray):
                h.update(str((v.dtype.str, v.shape)).encode())
                h.update(np.ascontiguousarray(v).tobytes())
            else:
                with np.printoptions(legacy=False):     # colour-science sets 1.13's repr on import
                    h.update(repr(v).encode())
            h.update(b"|")

    cam = scene.camera
    put("camera", cam.eye, cam.target, cam.up, cam.fov, cam.size, cam.near)
    for obj in scene.objects:
        m = obj.material
        put("object", obj.name, obj.mesh.vertices, obj.mesh.faces, obj.mesh.vertex_normals, obj.two_sided,
            obj.emits_for, m.kd, m.ka, m.ks, m.ns, m.kt, m.specular, m.emission, m.absorption)
    for name, light in zip(scene.light_names, scene.lights):
        put("light", name, *light.digest())
    put("ambient", scene.ambient, "background", scene.background)
    return h.hexdigest()


def cache_key(scene: Scene, settings: dict) -> str:
    """The key of the reference of ``scene`` made with ``settings``."""
    h = hashlib.sha256()
    h.update(scene_digest(scene).encode())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(f"format {FORMAT} mitsuba {version('mitsuba')} drjit {version('drjit')}".encode())
    for name in _SOURCES:
        h.update((Path(__file__).parent / name).read_bytes())
    return h.hexdigest()


class ReferenceCache:
    """References on disk in ``directory`` (default :func:`default_directory`).

    ``refresh``: render every reference again (and store it) instead of reading it.
    ``hits`` and ``misses`` count the lookups of this instance.
    """

    def __init__(self, directory=None, refresh: bool = False):
        self.directory = Path(directory) if directory is not None else default_directory()
        self.refresh = bool(refresh)
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        return self.directory / f"{key}.npz"

    def get(self, scene: Scene, plugins: str = "textbook", spp: int = 1, shadows: bool = False,
            refresh: bool | None = None, emitter_samples: int = 1, seed: int | None = None) -> Reference:
        """The reference of ``scene`` (see :func:`validation.reference`), from the cache, or
        rendered and stored (``refresh``: always rendered; default the cache's own setting)."""
        refresh = self.refresh if refresh is None else refresh
        from .reference import reference, settings

        key = cache_key(scene, settings(plugins, spp, shadows, emitter_samples, seed))
        path = self.path(key)
        if path.exists() and not refresh:
            try:
                with np.load(path, allow_pickle=False) as data:
                    arrays = {name: data[name] for name in Reference.ARRAYS}
                    config = json.loads(str(data["settings"]))
                self.hits += 1
                return Reference(**arrays, settings=config)
            except (OSError, KeyError, ValueError):
                pass                              # unreadable entry: render again below
        self.misses += 1
        ref = reference(scene, plugins=plugins, spp=spp, shadows=shadows, emitter_samples=emitter_samples, seed=seed)
        self.directory.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(ref, name) for name in Reference.ARRAYS}
        write_atomically(path, lambda tmp: _savez(tmp, arrays, ref.settings), ".npz")
        return ref


def _savez(tmp, arrays, config):
    with open(tmp, "wb") as f:
        np.savez_compressed(f, settings=np.array(json.dumps(config)), **arrays)
