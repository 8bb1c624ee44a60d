"""Scene files: every shipped scene loads; every malformed file gets one line naming the
file, the table and the key (or the line and column of bad text) from the loader and from
`raster render`, which exits non-zero and writes nothing; every degenerate but valid file
renders finite values in every channel of its EXR."""

import re

import numpy as np
import pytest

import raster
from raster.cli import main
from raster.output.exr import read_exr

BASE = """
ambient = [0.05, 0.05, 0.05]

[camera]
eye = [0, 1, 4]
target = [0, 1, 0]
up = [0, 1, 0]
fov = 40
size = [32, 24]

[[material]]
name = "red"
kd = [0.6, 0.1, 0.1]
ks = 0.2

[[object]]
name = "ball"
shape = "sphere"
center = [0, 1, 0]
radius = 0.5
material = "red"

[[object]]
name = "floor"
shape = "polygon"
vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]

[[light]]
type = "point"
position = [0, 3, 2]
intensity = [10, 10, 10]

[[light]]
type = "spot"
name = "lamp"
position = [0, 3, 0]
target = [0, 0, 0]
up = [0, 0, -1]
cutoff = 30
"""



def edit(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


def shape(new):
    """The ball's table with its shape keys replaced by ``new``."""
    return edit('shape = "sphere"\ncenter = [0, 1, 0]\nradius = 0.5\n', new)


#: (scene file text, a fragment the one-line message must hold: the table and key, then what
#: was expected). Bytes are written as they are (invalid UTF-8).
MALFORMED = [
    # [camera]
    (edit("up = [0, 1, 0]", "up = [0, 0, 0]"), "[camera]: key 'up': camera up: expected a non-zero direction"),
    (edit("up = [0, 1, 0]", "up = [0, 1e-200, 0]"), "[camera]: key 'up': camera up: expected a non-zero direction"),
    (edit("up = [0, 1, 0]", "up = [0, 0, 1]"), "[camera]: key 'up': camera up: must not be parallel"),
    (edit("up = [0, 1, 0]", "up = [0, 1e-12, -1]"), "[camera]: key 'up': camera up: must not be parallel"),
    (edit("up = [0, 1, 0]", 'up = "y"'), "[camera]: key 'up': expected 3 numbers [x, y, z], got 'y'"),
    (edit("up = [0, 1, 0]", "up = [0, 1]"), "[camera]: key 'up': expected 3 numbers [x, y, z], got [0, 1]"),
    (edit("up = [0, 1, 0]", "up = [0, true, 0]"), "[camera]: key 'up': expected 3 numbers [x, y, z]"),
    (edit("eye = [0, 1, 4]", 'eye = [0, "1", 4]'), "[camera]: key 'eye': expected 3 numbers [x, y, z]"),
    (edit("eye = [0, 1, 4]", "eye = [[0, 1], 4, 5]"), "[camera]: key 'eye': expected 3 numbers [x, y, z]"),
    (edit("eye = [0, 1, 4]", "eye = { x = 0 }"), "[camera]: key 'eye': expected 3 numbers [x, y, z], got { x = 0 }"),
    (edit("eye = [0, 1, 4]", "eye = [nan, 1, 4]"), "[camera]: key 'eye': expected finite numbers"),
    (edit("eye = [0, 1, 4]", "eye = [1e37, 1, 4]"), "[camera]: key 'eye': expected finite numbers of magnitude"),
    (edit("eye = [0, 1, 4]", "eye = 1979-05-27"), "[camera]: key 'eye': expected 3 numbers [x, y, z]"),
    (edit("target = [0, 1, 0]", "target = [0, 1, 4]"), "[camera]: key 'target': camera target: must differ"),
    (edit("fov = 40", 'fov = "wide"'), "[camera]: key 'fov': expected a number, got 'wide'"),
    (edit("fov = 40", "fov = true"), "[camera]: key 'fov': expected a number, got true"),
    (edit("fov = 40", "fov = 0"), "[camera]: key 'fov': camera fov: expected a number > 0"),
    (edit("fov = 40", "fov = 180"), "[camera]: key 'fov': camera fov: expected a number <= 179.9"),
    (edit("fov = 40", "fov = nan"), "[camera]: key 'fov': expected a finite number"),
    (edit("fov = 40", "fov = 99999999999999999999"), "[camera]: key 'fov': camera fov: expected a number <="),
    (edit("size = [32, 24]", "size = [32]"), "[camera]: key 'size': expected [width, height], two integers"),
    (edit("size = [32, 24]", "size = [32.5, 24]"), "[camera]: key 'size': expected [width, height], two integers"),
    (edit("size = [32, 24]", 'size = "32x24"'), "[camera]: key 'size': expected [width, height], two integers"),
    (edit("size = [32, 24]", "size = [0, 24]"), "[camera]: key 'size': camera size: expected [width, height] as two "
                                                "positive integers"),
    (edit("size = [32, 24]", "size = [100000000, 1]"), "[camera]: key 'size': camera size: expected at most"),
    (edit("fov = 40", "fov = 40\nnear = 0"), "[camera]: key 'near': camera near: expected a number > 0"),
    (edit("fov = 40", 'fov = 40\nnear = "close"'), "[camera]: key 'near': expected a number"),
    (edit("fov = 40", "fov = 40\nzoom = 2"), "[camera]: unknown key 'zoom'"),
    (edit("[camera]", "[[camera]]"), "[camera]: expected a table, got [{ eye = "),
    (BASE.split("[camera]")[0] + "camera = 3\n" + BASE.split("size = [32, 24]")[1],
     "[camera]: expected a table, got 3"),
    (BASE.split("[camera]")[0], "[camera]: missing table"),
    # top level
    (edit("ambient = [0.05, 0.05, 0.05]", "ambient = [0.05, 0.05]"), "top level: key 'ambient': expected a number or "
                                                                      "3 numbers [r, g, b]"),
    (edit("ambient = [0.05, 0.05, 0.05]", 'ambient = "dim"'), "top level: key 'ambient': expected a number or 3"),
    (edit("ambient = [0.05, 0.05, 0.05]", "ambient = [-1, 0, 0]"), "top level: key 'ambient': scene ambient: expected "
                                                                   "numbers >= 0"),
    (edit("ambient = [0.05, 0.05, 0.05]", "background = { r = 1 }"), "top level: key 'background': expected a number"),
    (edit("ambient = [0.05, 0.05, 0.05]", "scale = 2"), "top level: unknown key 'scale'"),
    (edit("size = [32, 24]", "size = [32, 24]\nambient = 0.1"), "[camera]: key 'ambient': given both at top level"),
    # [[material]]
    (edit("kd = [0.6, 0.1, 0.1]", "kd = [0.6, 0.1]"), "[[material]] #1: key 'kd': expected a number or 3 numbers"),
    (edit("kd = [0.6, 0.1, 0.1]", 'kd = "red"'), "[[material]] #1: key 'kd': expected a number or 3 numbers"),
    (edit("kd = [0.6, 0.1, 0.1]", "kd = [0.6, -0.1, 0.1]"), "[[material]] #1: key 'kd': material 'red' kd: expected "
                                                            "numbers >= 0"),
    (edit("ks = 0.2", "ks = [[0.2]]"), "[[material]] #1: key 'ks': expected a number or 3 numbers"),
    (edit("ks = 0.2", 'ks = 0.2\nns = "shiny"'), "[[material]] #1: key 'ns': expected a number, got 'shiny'"),
    (edit("ks = 0.2", "ks = 0.2\nns = -1"), "[[material]] #1: key 'ns': material 'red' ns: expected a number >= 0"),
    (edit("ks = 0.2", "ks = 0.2\nkt = 1.5"), "[[material]] #1: key 'kt': material 'red' kt: expected a number <= 1"),
    (edit("ks = 0.2", 'ks = 0.2\nspecular = "cook"'), "[[material]] #1: key 'specular': material 'red' specular: "
                                                     "expected one of 'blinn', 'phong'"),
    (edit("ks = 0.2", "ks = 0.2\nspecular = 3"), "[[material]] #1: key 'specular': expected a non-empty string"),
    (edit('name = "red"', 'name = ["red"]'), "[[material]] #1: key 'name': expected a non-empty string"),
    (edit('name = "red"\n', ""), "[[material]] #1: missing key 'name'"),
    (edit("[[object]]", '[[material]]\nname = "red"\n\n[[object]]'), "[[material]] #2: key 'name': duplicate material"),
    (edit("ks = 0.2", "ks = 0.2\nshine = 1"), "[[material]] #1: unknown key 'shine'"),
    ("material = 3\n" + edit('material = "red"\n', "").replace('[[material]]\nname = "red"\nkd = [0.6, 0.1, 0.1]\n'
                                                                'ks = 0.2\n', ""),
     "[[material]]: expected an array of tables [[material]], got 3"),
    # [[object]]
    (edit("radius = 0.5", 'radius = "big"'), "[[object]] 'ball': key 'radius': expected a number, got 'big'"),
    (edit("radius = 0.5", "radius = -0.5"), "[[object]] 'ball': key 'radius': sphere radius: expected a number > 0"),
    (edit("radius = 0.5", "radius = [0.5]"), "[[object]] 'ball': key 'radius': expected a number, got [0.5]"),
    (edit("radius = 0.5", "radius = 1e300"), "[[object]] 'ball': key 'radius': sphere radius: expected a shape within"),
    (edit("center = [0, 1, 0]", 'center = "origin"'), "[[object]] 'ball': key 'center': expected 3 numbers"),
    (edit("radius = 0.5", "radius = 0.5\nsegments = 2.5"), "[[object]] 'ball': key 'segments': expected an integer"),
    (edit("radius = 0.5", "radius = 0.5\nsegments = 2"), "[[object]] 'ball': key 'segments': sphere segments: "
                                                         "expected a number >= 3"),
    (edit("radius = 0.5", "radius = 0.5\nsegments = 100000\nrings = 100000"),
     "[[object]] 'ball': key 'rings': sphere segments = 100000, rings = 100000 needs about 5.5 TiB of memory"),
    (edit("radius = 0.5", "radius = 0.5\nsmooth = 3"), "[[object]] 'ball': key 'smooth': expected true or false"),
    (edit('shape = "sphere"', 'shape = "teapot"'), "[[object]] 'ball': key 'shape': expected one of 'polygon'"),
    (edit('shape = "sphere"', 'shape = ["sphere"]'), "[[object]] 'ball': key 'shape': expected a non-empty string"),
    (edit('shape = "sphere"\n', ""), "[[object]] 'ball': missing key 'shape'"),
    (edit('name = "ball"\n', ""), "[[object]] #1: missing key 'name'"),
    (edit('name = "ball"', "name = 3"), "[[object]] #1: key 'name': expected a non-empty string, got 3"),
    (edit('name = "ball"', 'name = ""'), "[[object]] #1: key 'name': expected a non-empty string"),
    (edit('name = "floor"', 'name = "ball"'), "[[object]] 'ball': key 'name': duplicate object name 'ball'"),
    (edit('material = "red"', 'material = ["red"]'), "[[object]] 'ball': key 'material': expected a non-empty string"),
    (edit('material = "red"', 'material = "blue"'), "[[object]] 'ball': key 'material': no [[material]] named 'blue'"),
    (edit("radius = 0.5", "radius = 0.5\ncolour = 1"), "[[object]] 'ball': unknown key 'colour'"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]", 'vertices = "square"'),
     "[[object]] 'floor': key 'vertices': expected a list of >= 3 points [x, y, z], got 'square'"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]", "vertices = { a = 1 }"),
     "[[object]] 'floor': key 'vertices': expected a list of >= 3 points"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]", "vertices = [[0, 0, 0], [1, 0, 0]]"),
     "[[object]] 'floor': key 'vertices': expected a list of >= 3 points"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]", "vertices = [[0, 0, 0], [1, 0], [1, 1, 0]]"),
     "[[object]] 'floor': key 'vertices': expected a list of >= 3 points"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
          "vertices = [[0, 0, 0], [1, 1, 1], [2, 2, 2]]"),
     "[[object]] 'floor': key 'vertices': polygon vertices: the polygon has no area"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
          "vertices = [[-2, 0, 2], [2, 0, 2], [2, 0.5, -2], [-2, 0, -2]]"),
     "[[object]] 'floor': key 'vertices': polygon vertices: not planar"),
    (edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
          "vertices = [[-2, 0, 2], [2e37, 0, 2], [2, 0, -2]]"),
     "[[object]] 'floor': key 'vertices': expected finite numbers of magnitude at most"),
    (shape('shape = "mesh"\nfile = 3\n'), "[[object]] 'ball': key 'file': expected a non-empty string, got 3"),
    (shape('shape = "mesh"\nfile = "missing.ply"\n'), "missing.ply: mesh file not found"),
    (shape('shape = "mesh"\nfile = "../outside/x.obj"\n'), "x.obj: mesh file not found"),
    (shape('shape = "mesh"\nfile = "meshes.ply"\n'), "meshes.ply: is a directory, not a mesh file"),
    (shape('shape = "mesh"\nfile = "notes.txt"\n'), "notes.txt: expected a mesh file (.ply, .obj, .stl"),
    (shape('shape = "mesh"\nfile = "garbage.ply"\n'), "garbage.ply: cannot read mesh: "),
    (shape('shape = "mesh"\n'), "[[object]] 'ball': missing key 'file'"),
    (shape('shape = "box"\nsize = [1, 0, 1]\n'), "[[object]] 'ball': key 'size': box size: expected positive numbers"),
    (shape('shape = "box"\nsize = 2\n'), "[[object]] 'ball': key 'size': expected 3 numbers [x, y, z], got 2"),
    (shape('shape = "cylinder"\naxis = [0, 0, 0]\n'), "[[object]] 'ball': key 'axis': cylinder axis: expected a "
                                                      "non-zero direction"),
    (shape('shape = "cylinder"\nheight = -1\n'), "[[object]] 'ball': key 'height': cylinder height: expected a number"),
    ("object = { name = 'x' }\n" + BASE.split("[[object]]")[0] + "[[light]]" + BASE.split("[[light]]", 1)[1],
     "[[object]]: expected an array of tables [[object]], got { name = 'x' }"),
    (BASE.split("[[object]]")[0], "[[object]]: expected at least one object"),
    # [[light]]
    (edit('type = "point"', 'type = "laser"'), "[[light]] #1: key 'type': expected one of 'point', 'directional'"),
    (edit('type = "point"', "type = 3"), "[[light]] #1: key 'type': expected one of"),
    (edit("position = [0, 3, 2]", "position = [0, 3]"), "[[light]] #1: key 'position': expected 3 numbers [x, y, z]"),
    (edit("position = [0, 3, 2]", 'position = "up"'), "[[light]] #1: key 'position': expected 3 numbers"),
    (edit("position = [0, 3, 2]\n", ""), "[[light]] #1: missing key 'position'"),
    (edit("intensity = [10, 10, 10]", "intensity = [10, -1, 10]"), "[[light]] #1: key 'intensity': point light "
                                                                   "intensity: expected numbers >= 0"),
    (edit("intensity = [10, 10, 10]", 'intensity = "bright"'), "[[light]] #1: key 'intensity': expected a number or 3"),
    (edit("intensity = [10, 10, 10]", "attenuation = [0, 0, 0]"), "[[light]] #1: key 'attenuation': attenuation "
                                                                  "[a0, a1, a2]: expected at least one positive"),
    (edit("intensity = [10, 10, 10]", 'attenuation = "linear"'), "[[light]] #1: key 'attenuation': attenuation: "
                                                                 "expected one of 'inverse-square', 'none'"),
    (edit("intensity = [10, 10, 10]", "attenuation = { a0 = 1 }"), "[[light]] #1: key 'attenuation': expected "
                                                                   '"inverse-square", "none" or [a0, a1, a2]'),
    (edit("intensity = [10, 10, 10]", "attenuation = [1, 2]"), "[[light]] #1: key 'attenuation': expected "
                                                               '"inverse-square", "none" or [a0, a1, a2]'),
    (edit("intensity = [10, 10, 10]", "colour = 1"), "[[light]] #1: unknown key 'colour'"),
    (edit("cutoff = 30", "cutoff = 95"), "[[light]] #2: key 'cutoff': spot light cutoff: expected a number <= 90"),
    (edit("up = [0, 0, -1]", "up = [0, 1, 0]"), "[[light]] #2: key 'up': spot light up: expected a "
                                                                 "direction across the axis"),
    (edit("cutoff = 30", "cutoff = 30\nflaps = 3"), "[[light]] #2: key 'flaps': expected a table such as"),
    (edit("cutoff = 30", "cutoff = 30\nflaps = { x = [1] }"), "[[light]] #2: key 'flaps': flaps x: expected 2 numbers"),
    (edit("target = [0, 0, 0]\nup", "target = [0, 3, 0]\nup"), "[[light]] #2: key 'target': spot light target: "
                                                               "expected a point other than the position"),
    (edit('type = "point"\nposition = [0, 3, 2]', 'type = "directional"\ndirection = [0, 0, 0]'),
     "[[light]] #1: key 'direction': directional light direction: expected a non-zero direction"),
    (edit('type = "point"', 'type = "point"\nname = "lamp"'), "[[light]] #2: key 'name': duplicate light name 'lamp'"),
    (edit('name = "lamp"', "name = 5"), "[[light]] #2: key 'name': expected a non-empty string, got 5"),
    ('light = "sun"\n' + BASE.split("[[light]]")[0], "[[light]]: expected an array of tables [[light]], got 'sun'"),
    # the file itself
    (edit("fov = 40", "fov = 40\n# caf\xe9").encode("latin-1"),
     "line 9, column 6: not valid UTF-8 (byte 0xe9)"),
    (edit("fov = 40", "fov = = 40"), "line 8, column 7: not valid TOML"),
    (edit("fov = 40", "fov = 40\nfov = 41"), "line 9, column 9: not valid TOML: Cannot overwrite a value"),
    (edit("fov = 40", "fov = " + "[" * 3000 + "]" * 3000), "not valid TOML here: arrays or tables nested too deeply"),
]
assert len(MALFORMED) >= 60

#: How a message names the place: a table and a key (or the table's own problem), or the
#: line and column of text that is not UTF-8 or TOML.
PLACE = re.compile(r": (\[camera\]|top level|\[\[(material|object|light)\]\]( '[^']+'| #\d+)?): "
                   r"(key '\w+': |unknown key '|missing |expected |duplicate )"
                   r"|: line \d+, column \d+: |nested too deeply")


def write(tmp_path, text, name="scene.toml"):
    """The scene file, beside the files its mesh objects name: a folder named like a mesh, a
    text file, a broken PLY."""
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    (tmp_path / "meshes.ply").mkdir(exist_ok=True)
    (tmp_path / "notes.txt").write_text("not a mesh")
    (tmp_path / "garbage.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\xff\xfe")
    return path


@pytest.mark.parametrize("text, fragment", MALFORMED, ids=[f"{i:03d}" for i in range(len(MALFORMED))])
def test_every_malformed_scene_exits_nonzero_with_one_line_naming_file_table_and_key(tmp_path, capsys, text,
                                                                                      fragment):
    scene, out, preview = write(tmp_path, text), tmp_path / "out.exr", tmp_path / "out.png"
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["render", str(scene), "-o", str(out), "--preview", str(preview)])
    err = capsys.readouterr().err
    print(err)
    assert code != 0
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"raster: error: {scene}: ")
    assert fragment in err and PLACE.search(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before            # no output, no temporary


def test_the_api_reports_malformed_scenes_as_the_command_line_does(tmp_path):
    for text, fragment in MALFORMED[::5]:
        path = write(tmp_path, text)
        with pytest.raises(raster.SceneError) as info:
            raster.load_scene(path)
        assert str(info.value).startswith(f"{path}: ") and fragment in str(info.value)


def test_a_folder_an_unreadable_path_and_a_missing_file_are_named(tmp_path):
    with pytest.raises(raster.SceneError, match=f"^{tmp_path}: is a directory, not a scene file$"):
        raster.load_scene(tmp_path)
    with pytest.raises(raster.SceneError, match="nope.toml: scene file not found$"):
        raster.load_scene(tmp_path / "nope.toml")
    (tmp_path / "file.toml").write_text("")
    with pytest.raises(raster.SceneError, match="below: cannot read the scene file: Not a directory$"):
        raster.load_scene(tmp_path / "file.toml" / "below")          # a path through a file


def test_every_shipped_scene_loads_and_renders(scene_path):
    scene = raster.load_scene(scene_path)
    img = raster.render(scene.with_size((40, 30)), hsr="auto")     # abuffer where transparent
    assert img.rgb.shape == (30, 40, 3) and np.all(np.isfinite(img.rgb))
    assert (img.object_id >= 0).any()


def test_design_example_values_are_read(tmp_path):
    scene = raster.load_scene(write(tmp_path, BASE))
    assert scene.camera.size == (32, 24) and scene.camera.fov == 40
    assert np.allclose(scene.ambient, 0.05)
    mat = scene.objects[0].material
    assert mat.name == "red" and np.allclose(mat.ka, mat.kd) and mat.specular == "blinn" and np.allclose(mat.ks, 0.2)
    light = scene.lights[0]
    assert light.attenuation == "inverse-square" and np.allclose(light.intensity, 10)
    assert scene.light_names == ("light0", "lamp")


def test_a_byte_order_mark_and_top_level_keys_written_after_the_camera_are_accepted(tmp_path):
    text = edit("size = [32, 24]", "size = [32, 24]\nbackground = [0.1, 0.2, 0.3]")
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    scene = raster.load_scene(path)
    assert np.allclose(scene.background, [0.1, 0.2, 0.3]) and np.allclose(scene.ambient, 0.05)


def test_bad_values_in_code_are_named():
    with pytest.raises(raster.SceneError, match="kt"):
        raster.Material("glass", kt=1.5)
    with pytest.raises(raster.SceneError, match="directional light direction"):
        raster.DirectionalLight((0, 0, 0))
    with pytest.raises(raster.SceneError, match="raster.Camera"):
        raster.Scene("camera", [raster.Object("b", raster.mesh.box())])
    with pytest.raises(raster.SceneError, match="raster.Mesh"):
        raster.Object("b", "mesh")
    with pytest.raises(raster.SceneError, match="camera up: expected a non-zero direction"):
        raster.Camera(up=(0.0, 1e-320, 0.0))
    with pytest.raises(raster.SceneError, match="camera up: must not be parallel"):
        raster.Camera(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1e-12, 1))
    with pytest.raises(raster.SceneError, match="camera eye: expected 3 numbers"):
        raster.Camera(eye=(0, True, 5))


# ------------------------------------------------------------------ degenerate but valid

PLY_SOUP = """ply
format ascii 1.0
element vertex 7
property float x
property float y
property float z
element face 4
property list uchar int vertex_indices
end_header
-1 0 0
1 0 0
0 1 0
0 1 0
1 1e-9 0
-1 -1e-9 0
0.5 0.5 0
3 0 1 2
3 2 3 2
3 0 1 4
3 5 1 6
"""


def _scaled(s, near=None):
    """BASE with every length times ``s`` (lights without attenuation, so the picture is the same)."""
    text = BASE
    for old, new in [("eye = [0, 1, 4]", f"eye = [0, {s}, {4 * s}]"), ("target = [0, 1, 0]", f"target = [0, {s}, 0]"),
                     ("center = [0, 1, 0]", f"center = [0, {s}, 0]"), ("radius = 0.5", f"radius = {0.5 * s}"),
                     ("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
                      f"vertices = [[{-2 * s}, 0, {2 * s}], [{2 * s}, 0, {2 * s}], [{2 * s}, 0, {-2 * s}], "
                      f"[{-2 * s}, 0, {-2 * s}]]"),
                     ("position = [0, 3, 2]\nintensity = [10, 10, 10]",
                      f'position = [0, {3 * s}, {2 * s}]\nintensity = [10, 10, 10]\nattenuation = "none"'),
                     ("position = [0, 3, 0]\ntarget = [0, 0, 0]", f"position = [0, {3 * s}, 0]\ntarget = [0, 0, 0]\n"
                                                                  "attenuation = [1, 0, 0]")]:
        text = edit(old, new, text)
    return edit("fov = 40", f"fov = 40\nnear = {near if near is not None else 0.01 * s}", text)


#: (name, scene file text) of scenes that are degenerate but valid.
DEGENERATE = [
    ("near plane 1e-300, eye inside the scene", edit("eye = [0, 1, 4]", "eye = [0, 0.3, 0.2]", edit(
        "fov = 40", "fov = 100\nnear = 1e-300"))),
    ("near plane 1e300", edit("fov = 40", "fov = 40\nnear = 1e300")),
    ("near plane 1e-300 looking along the floor", edit("eye = [0, 1, 4]", "eye = [0, 1e-9, 1.9]", edit(
        "target = [0, 1, 0]", "target = [0, 1e-9, 0]", edit("fov = 40", "fov = 40\nnear = 1e-300")))),
    ("huge coordinates (1e30)", _scaled(1e30)),
    ("tiny coordinates (1e-30)", _scaled(1e-30)),
    ("huge coordinates, near plane 1e-300", _scaled(1e30, near=1e-300)),
    ("a point light on the floor", edit("position = [0, 3, 2]", "position = [0, 0, 0]")),
    ("a point light on the floor under the eye", edit("position = [0, 3, 2]", "position = [0.5, 0, 1]", edit(
        "eye = [0, 1, 4]", "eye = [0.5, 3, 1]", edit("target = [0, 1, 0]", "target = [0.5, 0, 1]", edit(
            "up = [0, 1, 0]", "up = [0, 0, -1]", edit("size = [32, 24]", "size = [33, 33]")))))),
    ("a spotlight inside the ball", edit("position = [0, 3, 0]", "position = [0, 1, 0]")),
    ("slivers and degenerate triangles from a mesh file", shape('shape = "mesh"\nfile = "soup.ply"\n')),
    ("a sliver polygon", edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
                              "vertices = [[-2, 0, 0], [2, 0, 0], [2, 1e-6, 0]]")),
    ("a polygon edge-on to the eye", edit("vertices = [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]",
                                          "vertices = [[-2, 1, 2], [2, 1, 2], [2, 1, -2], [-2, 1, -2]]")),
    ("a sphere of three segments and two rings", edit("radius = 0.5", "radius = 0.5\nsegments = 3\nrings = 2")),
    ("black, shiny and transparent materials", edit("kd = [0.6, 0.1, 0.1]", "kd = [0, 0, 0]\nns = 0\nkt = 1.0")),
    ("a 1 x 1 image with a 179.9 degree view",
     edit("size = [32, 24]", "size = [1, 1]", edit("fov = 40", "fov = 179.9"))),
    ("no lights", BASE.split("[[light]]")[0]),
]


@pytest.mark.parametrize("shadows", ["map", "volume"])
@pytest.mark.parametrize("scale", [1e30, 1e-30])
def test_shadows_of_the_scene_scaled_to_huge_or_tiny_lengths_are_its_shadows_at_unit_scale(tmp_path, scale, shadows):
    # At 1e30 a cube face's target one unit from the light vanished in the rounding of its
    # position: every shadow map refused the scene ("camera target: must differ from camera eye").
    unit = raster.load_scene(write(tmp_path, _scaled(1.0), "unit.toml"))
    scaled = raster.load_scene(write(tmp_path, _scaled(scale), "scaled.toml"))
    expected = np.asarray(raster.render(unit, shadows=shadows).shadow)
    assert 0.02 < np.mean(expected > 0) < 0.5                      # the ball's shadow, and light around it
    assert np.array_equal(np.asarray(raster.render(scaled, shadows=shadows).shadow), expected)


@pytest.mark.parametrize("hsr", ["zbuffer", "scanline", "warnock", "abuffer"])
@pytest.mark.parametrize("name, text", DEGENERATE, ids=[d[0] for d in DEGENERATE])
def test_every_degenerate_but_valid_scene_writes_finite_values_in_every_channel(tmp_path, capsys, name, text, hsr):
    scene = write(tmp_path, text)
    (tmp_path / "soup.ply").write_text(PLY_SOUP)
    out = tmp_path / "out.exr"
    shading = {"zbuffer": "phong", "scanline": "gouraud", "warnock": "flat", "abuffer": "phong"}[hsr]
    assert main(["render", str(scene), "-o", str(out), "--hsr", hsr, "--shading", shading]) == 0, capsys.readouterr()
    back = read_exr(out)
    seen = back["object_id"] >= 0
    for channel, values in back["channels"].items():
        ok = np.isfinite(values[seen]) if channel == "Z" else np.isfinite(values)
        assert ok.all(), f"{channel}: {np.count_nonzero(~ok)} values not finite"
    assert np.isinf(back["depth"][~seen]).all()


@pytest.mark.parametrize("scale, offset", [(1e-30, 0.0), (1.0, 0.0), (1e30, 0.0), (1e-30, 1e-28), (1.0, 1e9),
                                           (1e20, 1e30)])
def test_planarity_and_area_are_judged_relative_to_the_polygons_size(scale, offset):
    square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0.0]]) * scale + offset
    flat = raster.mesh.polygon(square)
    assert len(flat.faces) == 2 and np.allclose(flat.vertex_normals, [0, 0, 1])
    bent = square.copy()
    bent[2, 2] += 1e-3 * scale                                       # 1e-3 of the size off the plane
    with pytest.raises(raster.SceneError, match="polygon vertices: not planar"):
        raster.mesh.polygon(bent)
    line = square.copy()
    line[:, 1] = square[0, 1]                                        # all on one line
    with pytest.raises(raster.SceneError, match="polygon vertices: the polygon has no area"):
        raster.mesh.polygon(line)
