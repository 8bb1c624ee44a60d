"""Cross-checks between the hidden-surface methods: on every scene, every method sees the
same surface as the Z-buffer at every pixel centre.

The one documented exception is coplanar.toml, built to break methods: there two polygons
have the same depth at a pixel centre up to rounding, and which one wins is decided by the
last bits of each method's arithmetic. Any pixel where a method differs must be such a tie
(depths equal to 1e-9 relative); on every other scene there must be none.

The methods are those of the registry (``raster.hsr.METHODS``), so a new method is checked
here as soon as it is registered. A method that refuses a scene must say, through its
descriptor, that it is not exact for it.
"""

import warnings

import numpy as np
import pytest

import raster

from conftest import SCENES

METHODS = [name for name in raster.hsr.METHODS if name != "zbuffer"]
TIE_SCENES = {"coplanar.toml"}


@pytest.fixture(scope="module")
def zbuffer_images():
    cache = {}

    def get(path):
        if path not in cache:
            cache[path] = _render(path, "zbuffer")
        return cache[path]
    return get


def _render(path, hsr):
    scene = raster.load_scene(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # transparent scenes warn for opaque methods
        return raster.render(scene, hsr=hsr)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_every_method_sees_what_the_zbuffer_sees(path, method, zbuffer_images):
    ref = zbuffer_images(path)
    try:
        img = _render(path, method)
    except raster.SceneError as refusal:
        reason = raster.hsr.METHODS[method].not_exact(raster.load_scene(path))
        assert reason is not None and reason.split(";")[0] in str(refusal)
        pytest.skip(f"{method} refuses {path.name}: {refusal}")
    differ = img.object_id != ref.object_id
    if path.name in TIE_SCENES:
        d_ref, d_img = ref.record.depth[differ], img.record.depth[differ]
        assert np.all(np.isfinite(d_ref)) and np.allclose(d_img, d_ref, rtol=1e-9, atol=0)
        assert differ.mean() < 0.01
    else:
        assert not differ.any(), f"{differ.sum()} pixels differ"
    same = ~differ & (ref.object_id >= 0)
    assert np.array_equal(img.depth[same], ref.depth[same])
    assert np.isfinite(img.rgb).all()
    if not raster.hsr.METHODS[method].transparency:      # the same fragments: the same arithmetic
        assert np.array_equal(img.rgb[same], ref.rgb[same])
