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
    bad = image.replace(rgb=np.full_like(image.rgb, np.nan))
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


def test_every_aov_is_a_layer_with_the_names_tools_expect(tmp_path):
    scene = raster.load_scene("scenes/cornell.toml").with_size((32, 24))
    img = raster.render(scene, per_light=True)
    back = read_exr(raster.write_exr(tmp_path / "a.exr", img))
    ch = back["channels"]
    names = list(scene.light_names)
    assert {"R", "G", "B", "Z", "N.X", "N.Y", "N.Z", "object_id", "face"} <= set(ch)
    assert {f"shadow.{n}" for n in names} | {f"{n}.{c}" for n in names for c in "RGB"} <= set(ch)
    assert all(c.dtype == np.float32 for c in ch.values())
    assert np.array_equal(back["normal"], img.normal) and np.array_equal(back["face"], img.face)
    assert np.array_equal(back["shadow"], img.shadow)
    assert np.array_equal(np.stack([ch[f"{n}.{c}"] for n in names for c in "RGB"], -1).reshape(img.per_light.shape),
                          img.per_light)


def test_header_names_the_objects_the_camera_and_what_z_means(tmp_path):
    from conftest import pixel_rays

    scene = raster.load_scene("scenes/cornell.toml").with_size((32, 24))
    header = read_exr(raster.write_exr(tmp_path / "a.exr", raster.render(scene)))["header"]
    assert header["raster:objects"] == [o.name for o in scene.objects]
    assert header["raster:lights"] == list(scene.light_names)
    assert "along the pixel ray" in header["raster:Z"] and header["software"].startswith("raster ")
    assert np.allclose(header["raster:eye"], scene.camera.eye) and header["raster:fov"] == scene.camera.fov
    # worldToNDC (row vectors, OpenEXR's convention) takes a point on a pixel's ray to that pixel's centre
    cam = scene.camera
    rays = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    j, i = 5, 21
    p = np.append(cam.eye + 2.5 * rays[j, i], 1.0) @ header["worldToNDC"].astype(np.float64)
    assert np.allclose(p[:2] / p[3], [(i + 0.5) / cam.width, (j + 0.5) / cam.height], atol=1e-6)
    q = np.append(cam.eye + 2.5 * rays[j, i], 1.0) @ header["worldToCamera"].astype(np.float64)
    assert np.isclose(np.linalg.norm(q[:3]), 2.5, rtol=1e-6) and q[2] > 0 and q[1] > 0      # y up: row 5 is above


def test_an_independent_reader_sees_the_layers_the_metadata_and_integer_ids(tmp_path):
    import shutil
    import subprocess

    if shutil.which("oiiotool") is None:
        pytest.skip("oiiotool (Debian's openimageio-tools) is not installed")
    scene = raster.load_scene("scenes/cornell.toml").with_size((16, 12))
    img = raster.render(scene)
    path = raster.write_exr(tmp_path / "a.exr", img)
    info = subprocess.run(["oiiotool", "--info", "-v", str(path)], capture_output=True, text=True, check=True).stdout
    for text in ("N.X", "object_id", "shadow.", "worldToCamera", "raster:objects", "raster:Z", "software"):
        assert text in info, text
    listed = next(line for line in info.splitlines() if "channel list:" in line).split(":", 1)[1]
    column = [c.strip().split(" ")[0] for c in listed.split(",")].index("object_id")
    dump = subprocess.run(["oiiotool", "--dumpdata", str(path)], capture_output=True, text=True, check=True).stdout
    ids = [float(line.split(":")[1].split()[column]) for line in dump.splitlines() if line.strip().startswith("Pixel")]
    assert np.array_equal(np.array(ids).reshape(img.object_id.shape), img.object_id)
