"""EXR output: round trip of every channel, atomic writes, refusal of bad images."""

import os

import numpy as np
import pytest

import raster
from raster.output.exr import read_exr
from raster.output.preview import to_srgb8


@pytest.fixture(scope="module")
def image():
    return raster.render(raster.load_scene("scenes/spheres.toml").with_size((40, 30)))


def test_round_trip_keeps_rgb_depth_and_ids_exactly(tmp_path, image):
    path = raster.write_exr(tmp_path / "a.exr", image)
    back = read_exr(path)
    assert np.array_equal(back["rgb"], image.rgb)
    assert np.array_equal(back["depth"], image.depth)          # inf for background survives
    assert np.isinf(back["depth"][image.object_id < 0]).all()
    assert np.array_equal(back["object_id"], image.object_id)   # -1 survives
    assert back["object_id"].min() == -1
    assert [p.name for p in tmp_path.iterdir()] == ["a.exr"]     # no temporary left behind
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask          # not the temporary's 0600


def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path, image):
    path = raster.write_exr(tmp_path / "a.exr", image)
    before = path.read_bytes()
    bad = raster.Image(**{**image.__dict__, "rgb": np.full_like(image.rgb, np.nan)})
    with pytest.raises(raster.SceneError, match="NaN"):
        raster.write_exr(path, bad)
    assert path.read_bytes() == before
    with pytest.raises(raster.SceneError, match="does not exist"):
        raster.write_exr(tmp_path / "no" / "b.exr", image)
    assert sorted(os.listdir(tmp_path)) == ["a.exr"]


def test_preview_is_srgb_encoded():
    # sRGB: 0.0031308 and below is linear (12.92 x), 0.18 -> 0.4614, 1 -> 1
    values = np.array([[[0.0, 0.002, 0.18]], [[1.0, 4.0, -1.0]]])
    out = to_srgb8(values)
    assert out.tolist() == [[[0, round(0.002 * 12.92 * 255), round(0.4614 * 255)]], [[255, 255, 0]]]
