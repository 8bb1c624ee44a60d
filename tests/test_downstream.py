"""Written as a user of the installed packages would, in their own project: the pytest
fixture ``assert_matches_mitsuba`` (registered by the package's pytest plugin) passes on a
right picture and, on a wrong one, fails with a message that names the metric, its value
and threshold, the object at fault, and the report written."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import raster
import validation
from validation import THRESHOLDS

pytest.importorskip("mitsuba")

SCENES = Path(__file__).parent.parent / "scenes"


def test_a_right_picture_passes(assert_matches_mitsuba):
    scene = raster.load_scene(SCENES / "cornell.toml").with_size((64, 64))
    result = assert_matches_mitsuba(scene, shading="phong")
    assert result.passed


def test_a_wrong_picture_fails_naming_metric_value_threshold_object_and_report(assert_matches_mitsuba):
    scene = raster.load_scene(SCENES / "cornell.toml").with_size((64, 64))
    darker = [o.with_material(raster.Material("dim", kd=o.material.kd * 0.9)) if o.name == "tall box" else o
              for o in scene.objects]
    with pytest.raises(validation.MitsubaMismatch) as failure:
        assert_matches_mitsuba(scene, scene.replace(objects=darker))
    message = str(failure.value)
    print(message)
    threshold = re.escape(str(THRESHOLDS["radiance_mean"]))
    assert re.search(rf"radiance textbook_lit: mean relative error [0-9.e-]+ > {threshold}", message)
    assert "'tall box'" in message.split("radiance furthest off on objects")[1].split(",")[0]
    report = Path(re.search(r"report: (\S+)", message).group(1))
    assert report.is_file() and report.name == "index.html"
    assert failure.value.comparison.failures() and failure.value.report == report


def test_the_fixture_works_in_a_project_of_its_own(tmp_path):
    (tmp_path / "test_mine.py").write_text(
        "import raster\n"
        f"SCENE = {str(SCENES / 'polyhedron.toml')!r}\n"
        "def test_it(assert_matches_mitsuba):\n"
        "    assert_matches_mitsuba(raster.load_scene(SCENE).with_size((32, 32)))\n")
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
