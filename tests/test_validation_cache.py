"""The reference cache and the pytest fixtures registered through the entry point."""

from pathlib import Path

import numpy as np

import raster
from validation.cache import ReferenceCache, cache_key, default_directory, scene_digest
from validation.reference import settings


def _scene(kd=(0.6, 0.4, 0.2)):
    quad = raster.mesh.polygon([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]])
    camera = raster.Camera(eye=(0, 0.5, 3), target=(0, 0, 0), size=(24, 17))
    return raster.Scene(camera, [raster.Object("plane", quad, raster.Material(kd=kd))],
                        [raster.PointLight((0, 1, 2), (3, 3, 3))])


def test_key_follows_the_scene_and_the_settings():
    a, b = _scene(), _scene()
    assert scene_digest(a) == scene_digest(b)
    assert scene_digest(_scene(kd=(0.6, 0.4, 0.21))) != scene_digest(a)
    assert scene_digest(a.with_size((24, 19))) != scene_digest(a)
    assert cache_key(a, settings()) == cache_key(b, settings())
    assert cache_key(a, settings(spp=4)) != cache_key(a, settings())
    assert cache_key(a, settings(plugins="physical")) != cache_key(a, settings())


def test_key_does_not_follow_numpys_print_options():
    """colour-science switches NumPy to its 1.13 printing on import, which prints a light's
    np.float64 position as 0.59999999999999998 instead of np.float64(0.6): the key must not
    change with it (a process that had imported colour missed every cached reference)."""
    scene = _scene()
    scene = scene.replace(lights=[raster.PointLight((0.6, 2.2, 0.0), (3, 3, 3))])
    key = cache_key(scene, settings())
    with np.printoptions(legacy="1.13"):
        assert cache_key(scene, settings()) == key


def test_cache_stores_reads_back_and_rebuilds_on_change(tmp_path):
    cache = ReferenceCache(tmp_path)
    first = cache.get(_scene())
    assert (cache.hits, cache.misses) == (0, 1) and len(list(tmp_path.glob("*.npz"))) == 1
    again = cache.get(_scene())
    assert (cache.hits, cache.misses) == (1, 1)
    for name in first.ARRAYS:
        assert np.array_equal(getattr(first, name), getattr(again, name))
    assert again.settings == first.settings
    changed = cache.get(_scene(kd=(0.3, 0.4, 0.2)))
    assert cache.misses == 2 and not np.array_equal(changed.rgb, first.rgb)
    cache.get(_scene(), refresh=True)
    assert cache.misses == 3


def test_default_folder_is_outside_the_source_tree(monkeypatch, tmp_path):
    monkeypatch.delenv("VALIDATION_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_directory() == tmp_path / "xdg" / "raster-validation"
    monkeypatch.setenv("VALIDATION_CACHE_DIR", str(tmp_path / "mine"))
    assert default_directory() == tmp_path / "mine"
    monkeypatch.delenv("VALIDATION_CACHE_DIR")
    monkeypatch.delenv("XDG_CACHE_HOME")
    root = Path(__file__).resolve().parent.parent
    assert root not in default_directory().resolve().parents


def test_fixtures_come_from_the_entry_point_plugin(pytestconfig, mitsuba_reference, mitsuba_variant):
    assert pytestconfig.pluginmanager.has_plugin("raster_validation")
    ref = mitsuba_reference(_scene())
    assert ref.settings["variant"] == mitsuba_variant.variant
    assert ref.rgb.shape == (17, 24, 3) and np.all(ref.object_id == 0)
