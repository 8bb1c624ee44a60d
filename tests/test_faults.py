"""Output faults: every one is one clean line, the previous output stays intact and no
temporary file is left, whether the path is wrong, the disk is full or read-only, a write
fails half way or the writer is killed in the middle (SIGTERM, SIGINT, SIGKILL). And no NaN
or inf reaches a file: the objects and lights that made one are named."""

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import raster
from raster import files
from raster.cli import main

SCENE = "scenes/cornell.toml"
PREVIOUS = b"the previous output"


def run_cli(capsys, *args):
    code = main(["render", SCENE, "--size", "24x16", *map(str, args)])
    err = capsys.readouterr().err
    print(err)
    return code, err


def assert_one_clean_line(code, err, fragment):
    assert code != 0
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("raster: error: ") and fragment in err


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


@pytest.fixture
def previous(tmp_path):
    """An earlier EXR and PNG at the output paths."""
    exr, png = tmp_path / "out.exr", tmp_path / "out.png"
    exr.write_bytes(PREVIOUS)
    png.write_bytes(PREVIOUS)
    return exr, png


def assert_untouched(previous):
    for path in previous:
        assert path.read_bytes() == PREVIOUS
    assert listing(previous[0].parent) == ["out.exr", "out.png"]          # no temporary left


@pytest.mark.parametrize("output, preview, fragment", [
    ("{d}", None, "{d}: is a folder; expected a file name ending in .exr"),
    ("", None, "output path: expected a file name, got ''"),
    ("{d}/out.png", None, "out.png: expected a file name ending in .exr"),
    ("{d}/out", None, "out: expected a file name ending in .exr"),
    ("{d}/out.exr", "{d}/out.exr.exr", "out.exr.exr: expected a file name ending in .png"),
    ("{d}/out.exr", "{d}", "is a folder; expected a file name ending in .png"),
    ("{d}/no/such/out.exr", None, "out.exr: folder {d}/no/such does not exist"),
    ("{d}/out.exr", "{d}/no/out.png", "out.png: folder {d}/no does not exist"),
    ("{d}/out.png/x.exr", None, "x.exr: {d}/out.png is not a folder"),
])
def test_a_bad_output_path_is_one_line_before_rendering_and_changes_nothing(tmp_path, capsys, previous, output,
                                                                            preview, fragment):
    args = ["-o", output.format(d=tmp_path)] + (["--preview", preview.format(d=tmp_path)] if preview else [])
    code, err = run_cli(capsys, *args)
    assert_one_clean_line(code, err, fragment.format(d=tmp_path))
    assert_untouched(previous)


def test_a_failing_preview_path_is_found_before_the_exr_is_written(tmp_path, capsys, previous, monkeypatch):
    rendered = []
    monkeypatch.setattr(sys.modules["raster.render"], "render", lambda *a, **k: rendered.append(1))
    code, err = run_cli(capsys, "-o", previous[0], "--preview", tmp_path / "missing" / "p.png")
    assert_one_clean_line(code, err, "folder")
    assert rendered == [] and previous[0].read_bytes() == PREVIOUS


def _fail_on(monkeypatch, name, number, when=lambda *args: True):
    """Make ``os.<name>`` raise OSError(``number``) when ``when(*args)``."""
    real = getattr(os, name)

    def failing(*args, **kwargs):
        if when(*args):
            raise OSError(number, os.strerror(number))
        return real(*args, **kwargs)
    monkeypatch.setattr(os, name, failing)


@pytest.mark.parametrize("number", [errno.EROFS, errno.EACCES, errno.ENOSPC])
def test_a_folder_that_takes_no_new_file_is_one_line_before_rendering(tmp_path, capsys, previous, monkeypatch,
                                                                     number):
    _fail_on(monkeypatch, "open", number, lambda path, *rest: str(path) == str(tmp_path))       # O_TMPFILE
    _fail_on(monkeypatch, "mkdir", number)
    def no_mkstemp(**kwargs):
        raise OSError(number, os.strerror(number))
    monkeypatch.setattr(files.tempfile, "mkstemp", no_mkstemp)
    code, err = run_cli(capsys, "-o", previous[0], "--preview", previous[1])
    assert_one_clean_line(code, err, f"out.exr: cannot write in folder {tmp_path}: {os.strerror(number)}")
    assert_untouched(previous)


@pytest.mark.parametrize("step", ["link", "replace"])
@pytest.mark.parametrize("number", [errno.ENOSPC, errno.EROFS, errno.EIO])
def test_a_disk_that_fills_or_turns_read_only_while_moving_files_into_place_is_one_line(tmp_path, capsys, previous,
                                                                                        monkeypatch, step, number):
    _fail_on(monkeypatch, step, number)
    code, err = run_cli(capsys, "-o", previous[0], "--preview", previous[1])
    assert_one_clean_line(code, err, os.strerror(number))
    assert_untouched(previous)


def test_a_preview_that_fails_half_way_leaves_the_exr_unchanged_too(tmp_path, capsys, previous, monkeypatch):
    from raster.output import preview

    real = preview.png_job

    def full_disk(*args):
        path, write, suffix = real(*args)

        def half(tmp):
            Path(tmp).write_bytes(b"\x89PNG half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return path, half, suffix
    monkeypatch.setattr(preview, "png_job", full_disk)
    code, err = run_cli(capsys, "-o", previous[0], "--preview", previous[1])
    assert_one_clean_line(code, err, "out.png: cannot write: No space left on device; nothing was changed")
    assert_untouched(previous)


@pytest.mark.parametrize("named", [False, True], ids=["anonymous", "named"])
def test_a_write_that_fails_half_way_keeps_the_old_file_and_leaves_no_temporary(tmp_path, named, monkeypatch):
    if named:
        monkeypatch.delattr(os, "O_TMPFILE")                      # file systems without anonymous files
    target = tmp_path / "a.exr"
    target.write_bytes(PREVIOUS)

    def half(tmp):
        Path(tmp).write_bytes(b"half a file")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with pytest.raises(raster.SceneError, match=r"a.exr: cannot write: No space left on device; nothing was changed$"):
        files.write_atomically(target, half, ".exr")
    assert target.read_bytes() == PREVIOUS and listing(tmp_path) == ["a.exr"]
    files.write_atomically(target, lambda tmp: Path(tmp).write_bytes(b"new"), ".exr")
    assert target.read_bytes() == b"new" and listing(tmp_path) == ["a.exr"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


WRITER = """
import os, signal, sys, time
from pathlib import Path
signal.signal(signal.SIGINT, signal.default_int_handler)      # a shell may start tests with these ignored
signal.signal(signal.SIGHUP, signal.SIG_DFL)
if sys.argv[2] == "named":
    del os.O_TMPFILE
from raster import files

def slow(tmp):
    with open(tmp, "wb") as f:
        f.write(b"x" * 65536)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)

files.write_atomically(sys.argv[1], slow, ".exr")
"""


def _writer(tmp_path, named):
    """A subprocess in the middle of writing ``tmp_path / out.exr`` (over the previous one)."""
    target = tmp_path / "out.exr"
    target.write_bytes(PREVIOUS)
    child = subprocess.Popen([sys.executable, "-c", WRITER, str(target), "named" if named else "anonymous"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert child.stdout.readline() == "writing\n"
    return child, target


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, -signal.SIGTERM), (signal.SIGHUP, -signal.SIGHUP),
                                       (signal.SIGINT, -signal.SIGINT), (signal.SIGKILL, -signal.SIGKILL)],
                         ids=["SIGTERM", "SIGHUP", "SIGINT", "SIGKILL"])
def test_killing_a_writer_mid_write_leaves_the_previous_file_and_no_temporary(tmp_path, sig, code):
    child, target = _writer(tmp_path, named=False)
    child.send_signal(sig)
    assert child.wait(timeout=30) == code
    assert target.read_bytes() == PREVIOUS and listing(tmp_path) == ["out.exr"]


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, -signal.SIGTERM), (signal.SIGINT, -signal.SIGINT)],
                         ids=["SIGTERM", "SIGINT"])
def test_a_named_temporary_is_removed_when_the_writer_is_terminated(tmp_path, sig, code):
    child, target = _writer(tmp_path, named=True)
    hidden = [p for p in listing(tmp_path) if p != "out.exr"]
    assert len(hidden) == 1 and hidden[0].startswith(".out.exr.")          # the temporary while it is written
    child.send_signal(sig)
    assert child.wait(timeout=30) == code
    assert target.read_bytes() == PREVIOUS and listing(tmp_path) == ["out.exr"]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killing_raster_render_while_it_writes_a_large_exr_leaves_the_previous_file(tmp_path, sig):
    target = tmp_path / "big.exr"
    target.write_bytes(PREVIOUS)
    child = subprocess.Popen([sys.executable, "-m", "raster", "render", "scenes/tiny_polygons.toml", "-o", str(target),
                              "--size", "4096x4096"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and child.poll() is None:     # an anonymous file open in the folder: writing
        links = []
        for fd in Path(f"/proc/{child.pid}/fd").glob("*"):
            try:
                links.append(os.readlink(fd))
            except OSError:
                pass
        if any(link.startswith(str(tmp_path)) and "(deleted)" in link for link in links):
            break
        time.sleep(0.005)
    assert child.poll() is None, "the render ended before its write was seen"
    child.send_signal(sig)
    assert child.wait(timeout=60) == -sig
    assert target.read_bytes() == PREVIOUS and listing(tmp_path) == ["big.exr"]


def _mount_tmpfs(folder, size):
    folder.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")


@pytest.fixture
def tiny_disk(tmp_path):
    """A 256 KiB file system (a tmpfs; needs root) holding an earlier out.exr and out.png."""
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "256k")
    (disk / "out.exr").write_bytes(PREVIOUS)
    (disk / "out.png").write_bytes(PREVIOUS)
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def test_a_really_full_disk_is_one_line_and_keeps_the_previous_output(tiny_disk, capsys):
    code = main(["render", SCENE, "--size", "512x512", "-o", str(tiny_disk / "out.exr"),
                 "--preview", str(tiny_disk / "out.png")])
    err = capsys.readouterr().err
    print(err)
    assert_one_clean_line(code, err, "out.exr: cannot write: No space left on device; nothing was changed")
    assert_untouched((tiny_disk / "out.exr", tiny_disk / "out.png"))


def test_a_really_read_only_disk_is_one_line_before_rendering(tiny_disk, capsys):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], check=True)
    try:
        code = main(["render", SCENE, "--size", "16x16", "-o", str(tiny_disk / "out.exr")])
        err = capsys.readouterr().err
        print(err)
        assert_one_clean_line(code, err, f"out.exr: cannot write in folder {tiny_disk}: Read-only file system")
        assert_untouched((tiny_disk / "out.exr", tiny_disk / "out.png"))
    finally:
        subprocess.run(["mount", "-o", "remount,rw", str(tiny_disk)], check=True)


# -------------------------------------------------------------- no NaN or inf in a file

OVERFLOW = textwrap.dedent("""
    [camera]
    eye = [0, 1, 4]
    target = [0, 0, 0]
    size = [16, 12]

    [[material]]
    name = "hot"
    kd = [1e20, 1e20, 1e20]

    [[object]]
    name = "floor"
    shape = "polygon"
    vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]
    material = "hot"

    [[object]]
    name = "ball"
    shape = "sphere"
    center = [0, 0.5, 0]
    radius = 0.5

    [[light]]
    name = "sun"
    type = "directional"
    direction = [0, -1, 0]
    intensity = [1e20, 1e20, 1e20]

    [[light]]
    name = "candle"
    position = [0, 2, 0]
    """)


def test_radiance_that_overflows_float32_names_the_scene_the_object_and_the_light(tmp_path, capsys):
    scene = tmp_path / "hot.toml"
    scene.write_text(OVERFLOW)
    code = main(["render", str(scene), "-o", str(tmp_path / "hot.exr"), "--preview", str(tmp_path / "hot.png")])
    err = capsys.readouterr().err
    print(err)
    assert_one_clean_line(code, err, f"{scene}: write_exr: channel 'R' has")
    assert "NaN or infinite values (on objects 'floor'; from lights 'sun')" in err
    assert listing(tmp_path) == ["hot.toml"]


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("per_light", [False, True])
def test_write_exr_and_write_png_refuse_non_finite_values_and_name_their_sources(tmp_path, per_light):
    scene = raster.loader.scene_from_dict(__import__("tomllib").loads(OVERFLOW))
    img = raster.render(scene, per_light=per_light)
    bad = ~np.isfinite(img.rgb).all(axis=2)
    assert bad.any() and set(np.unique(img.object_id[bad])) == {0}
    for write in (lambda: raster.write_exr(tmp_path / "a.exr", img), lambda: raster.write_png(tmp_path / "a.png", img)):
        with pytest.raises(raster.SceneError, match=r"channel 'R' has \d+ NaN or infinite values \(on objects "
                                                    r"'floor'; from lights 'sun'\)$"):
            write()
    assert listing(tmp_path) == []


def test_depth_is_inf_exactly_where_nothing_is_seen_and_finite_elsewhere(tmp_path):
    img = raster.render(raster.load_scene(SCENE).with_size((24, 16)))
    back = raster.read_exr(raster.write_exr(tmp_path / "a.exr", img))
    assert np.array_equal(np.isinf(back["depth"]), back["object_id"] < 0)
    broken = raster.Image(**{**img.__dict__, "depth": np.where(img.object_id == 2, np.inf, img.depth)})
    with pytest.raises(raster.SceneError, match=r"channel 'Z' has \d+ NaN or infinite values \(on objects "):
        raster.write_exr(tmp_path / "b.exr", broken)
