"""The raster command line: help, rendering, errors without tracebacks."""

import subprocess
import sys

import numpy as np
import pytest

from raster.cli import main
from raster.output.exr import read_exr


def run(*args):
    return subprocess.run([sys.executable, "-m", "raster", *args], capture_output=True, text=True)


def test_help_explains_each_option():
    out = run("render", "--help")
    assert out.returncode == 0
    for option in ("--hsr", "--shading", "--size", "--preview", "-o"):
        assert option in out.stdout


def test_render_writes_exr_and_preview(tmp_path):
    exr, png = tmp_path / "c.exr", tmp_path / "c.png"
    assert main(["render", "scenes/cornell.toml", "-o", str(exr), "--size", "48x32", "--preview", str(png),
                 "--shading", "gouraud"]) == 0
    back = read_exr(exr)
    assert back["rgb"].shape == (32, 48, 3) and np.isfinite(back["rgb"]).all()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, fragment", [
    (["render", "missing.toml", "-o", "x.exr"], "missing.toml: scene file not found"),
    (["render", "scenes/cornell.toml", "-o", "x.exr", "--hsr", "backface"], "one closed convex object"),
])
def test_bad_input_exits_nonzero_with_one_line(tmp_path, args, fragment):
    out = subprocess.run([sys.executable, "-m", "raster", *args], capture_output=True, text=True, cwd=None)
    assert out.returncode != 0
    assert fragment in out.stderr
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_bad_size_is_an_argument_error():
    out = run("render", "scenes/cornell.toml", "-o", "x.exr", "--size", "big")
    assert out.returncode == 2 and "WIDTHxHEIGHT" in out.stderr
