"""The raster command line: help, rendering, every expected failure one line and a non-zero
exit status, without a traceback, in a real process too."""

import subprocess
import sys

import numpy as np
import pytest

from raster.cli import main
from raster.output.exr import read_exr


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "raster", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_help_explains_each_option():
    out = run("render", "--help")
    assert out.returncode == 0
    for option in ("--hsr", "--shading", "--size", "--preview", "-o", "--exposure", "--memory-budget", ".exr", ".png"):
        assert option in out.stdout


def test_render_writes_exr_and_preview(tmp_path):
    exr, png = tmp_path / "c.exr", tmp_path / "c.png"
    assert main(["render", "scenes/cornell.toml", "-o", str(exr), "--size", "48x32", "--preview", str(png),
                 "--shading", "gouraud", "--exposure", "-1.5", "--memory-budget", "1G"]) == 0
    back = read_exr(exr)
    assert back["rgb"].shape == (32, 48, 3) and np.isfinite(back["rgb"]).all()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.exr", "c.png"]


def one_line(code, err, fragment):
    print(err)
    assert code != 0
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert fragment in err


@pytest.mark.parametrize("args, fragment", [
    (["--exposure", "nan"], "--exposure: expected a finite number of stops in [-1000, 1000], got 'nan'"),
    (["--exposure", "inf"], "--exposure: expected a finite number of stops"),
    (["--exposure=-1e400"], "--exposure: expected a finite number of stops"),
    (["--exposure", "1001"], "--exposure: expected a finite number of stops"),
    (["--exposure", "bright"], "got 'bright'"),
    (["--memory-budget", "lots"], "--memory-budget: expected a positive size in bytes such as 8G"),
    (["--memory-budget=-1G"], "--memory-budget: expected a positive size"),
    (["--memory-budget", "0"], "--memory-budget: expected a positive size"),
    (["--memory-budget", "100K"], "scenes/cornell.toml: render (hsr='zbuffer') needs about"),
    (["--size", "100000x100000"], "needs about 689.2 GiB of memory (100000 x 100000 pixels 689.2 GiB"),
    (["--size", "3000x3000", "--hsr", "abuffer", "--memory-budget", "256M"], "fragments"),
    (["--size", "40000000x1"], "scenes/cornell.toml: camera size: expected at most 16777216 pixels a side"),
    (["--hsr", "backface"], "scenes/cornell.toml: hsr 'backface': exact only for one closed convex object"),
])
def test_bad_options_and_refused_renders_are_one_line_and_write_nothing(tmp_path, capsys, args, fragment):
    out = tmp_path / "x.exr"
    code = main(["render", "scenes/cornell.toml", "-o", str(out), "--preview", str(tmp_path / "x.png"), *args])
    one_line(code, capsys.readouterr().err, fragment)
    assert list(tmp_path.iterdir()) == []


def test_the_budget_refusal_names_the_estimate_and_how_to_raise_it(tmp_path, capsys):
    code = main(["render", "scenes/cornell.toml", "-o", str(tmp_path / "x.exr"), "--size", "1000x1000",
                 "--memory-budget", "20M"])
    err = capsys.readouterr().err
    one_line(code, err, "more than the budget of 20.0 MiB; raise it with memory_budget=SIZE (raster render "
                        "--memory-budget SIZE)")
    assert main(["render", "scenes/cornell.toml", "-o", str(tmp_path / "x.exr"), "--size", "1000x1000",
                 "--memory-budget", "200M"]) == 0


def test_an_interrupted_render_says_so_in_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(sys.modules["raster.render"], "render", interrupted)
    code = main(["render", "scenes/cornell.toml", "-o", str(tmp_path / "x.exr")])
    err = capsys.readouterr().err
    assert code == 130 and err == "raster: interrupted; nothing was written\n"
    assert list(tmp_path.iterdir()) == []


def test_a_transparency_warning_is_one_line_and_the_render_goes_on(tmp_path, capsys):
    assert main(["render", "scenes/transparent.toml", "-o", str(tmp_path / "t.exr"), "--size", "16x12",
                 "--hsr", "zbuffer"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("raster: warning: scenes/transparent.toml: hsr='zbuffer' resolves opaque surfaces only")
    assert len(err.strip().splitlines()) == 1


def test_the_default_method_renders_transparency_and_says_why(tmp_path, capsys):
    assert main(["render", "scenes/transparent.toml", "-o", str(tmp_path / "t.exr"), "--size", "16x12"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "hsr=abuffer" in out
    assert "auto: hsr=abuffer (its fragment lists resolve transparency" in out and "shading=" not in out.split("auto:")[1]


@pytest.mark.parametrize("content, fragment", [
    (b"[camera]\neye = [0, 1, \xff]\n", "bad.toml: line 2, column 14: not valid UTF-8 (byte 0xff)"),
    (b"[camera]\nfov = " + b"[" * 3000 + b"]" * 3000 + b"\n", "bad.toml: not valid TOML here: arrays or tables nested"),
    (None, "bad.toml: is a directory, not a scene file"),
    (b'[camera]\n[[object]]\nname = "x"\nshape = "sphere"\nradius = "big"\n',
     "bad.toml: [[object]] 'x': key 'radius': expected a number, got 'big'"),
])
def test_a_malformed_scene_is_one_line_from_a_real_process(tmp_path, content, fragment):
    scene = tmp_path / "bad.toml"
    if content is None:
        scene.mkdir()
    else:
        scene.write_bytes(content)
    out = run("render", scene, "-o", tmp_path / "x.exr")
    one_line(out.returncode, out.stderr, fragment)
    assert out.returncode == 2 and out.stdout == ""
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]


def test_a_missing_scene_exits_nonzero_with_one_line():
    out = run("render", "missing.toml", "-o", "x.exr")
    one_line(out.returncode, out.stderr, "missing.toml: scene file not found")


def test_bad_size_is_an_argument_error():
    out = run("render", "scenes/cornell.toml", "-o", "x.exr", "--size", "big")
    assert out.returncode == 2 and "WIDTHxHEIGHT" in out.stderr
