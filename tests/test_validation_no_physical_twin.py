"""Materials the textbook model takes and Mitsuba's ``diffuse`` does not (k_d > 1): the
textbook comparison runs as usual, the physically based cross-check names the object as
having no physical twin and leaves it out, and nothing raises."""

import numpy as np
import pytest

import raster
import validation
from validation.cli import main
from validation.physical import to_physical
from validation.translate import material_gaps

pytest.importorskip("mitsuba")

SCENE = """ambient = [0.05, 0.05, 0.05]
[camera]
eye = [0, 0, 3]
target = [0, 0, 0]
fov = 50
size = [32, 23]
[[material]]
name = "hot"
kd = [1.5, 0.5, 0.2]
[[material]]
name = "dull"
kd = [0.5, 0.5, 0.5]
[[object]]
name = "bright"
shape = "polygon"
vertices = [[-2, -2, 0], [0, -2, 0], [0, 2, 0], [-2, 2, 0]]
material = "hot"
[[object]]
name = "grey"
shape = "polygon"
vertices = [[0, -2, 0], [2, -2, 0], [2, 2, 0], [0, 2, 0]]
material = "dull"
[[light]]
type = "point"
position = [0.3, 0.2, 2]
intensity = [3, 3, 3]
"""


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "hot.toml"
    path.write_text(SCENE)
    return path, raster.load_scene(path)


def test_a_diffuse_coefficient_of_one_and_a_half_is_named_as_having_no_physical_twin(scene, reference_cache):
    _, scene = scene
    assert list(material_gaps(scene)) == [0] and "'bright'" in material_gaps(scene)[0]
    c = validation.compare(scene, cache=reference_cache)
    for row in c.table():
        print(*row, sep=": ")
    assert c.passed, c.failures()
    # the textbook plugins take k_d = 1.5: the bright half is compared like any other surface
    bright = c.masks["away"] & (c.reference.object_id == 0)
    assert np.count_nonzero(bright) > 100 and c.radiance["textbook_lit"]["pixels"] > 200
    light = c.reference.lights[bright][:, 0]                             # (n, 3) the light's term alone
    assert np.allclose(light[:, 0] / light[:, 1], 3.0, rtol=1e-6)         # k_d red / green = 1.5 / 0.5, not clipped
    # the physical cross-check: the grey half only, the bright half named
    assert 0 < c.radiance["physical"]["pixels"] < c.radiance["textbook_lit"]["pixels"]
    assert c.physical.object_id[bright].min() == 0                       # still seen (and casting shadows) ...
    assert np.all(c.physical.lights[bright] == 0)                        # ... in black
    assert any("'bright'" in note and "no physical twin" in note for note in c.notes)


def test_the_physical_cross_check_is_not_available_when_no_object_has_a_twin(reference_cache):
    light = raster.PointLight((0.3, 0.2, 2), (3, 3, 3))
    quad = raster.mesh.polygon([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]])
    camera = raster.Camera((0, 0, 3), (0, 0, 0), (0, 1, 0), 50, (24, 17))
    scene = raster.Scene(camera, [raster.Object("plane", quad, raster.Material("m", kd=(1.5, 1.5, 1.5)))], [light])
    c = validation.compare(scene, cache=reference_cache)
    assert c.passed, c.failures()
    assert c.radiance["physical"] is None
    assert dict(c.table())["radiance physical"] == "not available"
    assert any("'plane'" in note for note in c.notes)
    assert any(note.startswith("physical cross-check not available") for note in c.notes)


def test_the_command_line_compares_such_a_scene_and_names_the_object(scene, capsys):
    path, _ = scene
    assert main(["compare", str(path), "--quiet", "--check"]) == 0
    out = capsys.readouterr().out
    print(out)
    assert "verdict: pass" in out and "object 'bright': k_d = [1.5, 0.5, 0.2] exceeds 1, no physical twin" in out


def test_the_pytest_assertion_passes_on_such_a_scene(scene, assert_matches_mitsuba):
    _, scene = scene
    assert assert_matches_mitsuba(scene).passed


def test_the_physical_gap_divides_such_a_material_for_energy_conservation(scene):
    _, scene = scene
    d = to_physical(scene, spp=1)                 # builds every Mitsuba object; nothing refuses k_d = 1.5
    assert {"bright", "grey"} <= set(d)
    assert any("'bright'" in note and "divided" in note for note in validation.physical.notes(scene))
