"""A new light type, hidden-surface method or shading mode needs only its own code and its
registry entry: the loader, render, the planner, the command line and the benchmark find it."""

import io

import numpy as np
import pytest

import raster
from raster.bench import run_bench
from raster.cli import main
from raster.hsr import zbuffer
from raster.lights.base import Light, LightSamples
from raster.loader import scene_from_dict


class PairLight(Light):
    """Test-only: two isotropic points sharing an intensity, one sample each (S = 2)."""

    kind = "test-pair"
    keys = frozenset({"first", "second", "intensity", "name"})

    def __init__(self, first, second, intensity=(1.0, 1.0, 1.0), name=None):
        self.points = np.array([first, second], dtype=float)
        self.intensity = np.asarray(intensity, dtype=float)
        self.name = name

    def samples(self, points, frame=None):
        origin = self.points if frame is None else self.points - frame
        to_light = origin[:, None, :].astype(points.dtype) - points[None]
        distance = np.linalg.norm(to_light, axis=-1)
        return LightSamples(to_light / distance[..., None], distance, 1 / distance**2, self.intensity,
                            origin[:, None, :])

    def twin(self, plugins):
        return None

    def digest(self):
        return ("test-pair", self.points.tobytes(), tuple(self.intensity))


@pytest.fixture
def pair_light():
    raster.lights.register(PairLight)
    yield PairLight
    raster.lights.unregister(PairLight.kind)


SCENE = {
    "camera": {"eye": [0, 1.5, 4], "target": [0, 0.5, 0], "up": [0, 1, 0], "fov": 45, "size": [48, 36]},
    "material": [{"name": "m", "kd": [0.6, 0.5, 0.4], "ks": 0.3, "ns": 20}],
    "object": [{"name": "ball", "shape": "sphere", "center": [0, 0.6, 0], "radius": 0.6, "material": "m"},
               {"name": "floor", "shape": "polygon", "material": "m",
                "vertices": [[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]]}],
}


def test_a_light_type_registered_from_a_test_loads_and_renders_as_its_samples_say(pair_light):
    data = dict(SCENE, light=[{"type": "test-pair", "first": [1, 2, 2], "second": [-1, 2, 1], "intensity": [4, 4, 4]}])
    scene = scene_from_dict(data)
    assert isinstance(scene.lights[0], PairLight) and scene.light_names == ("light0",)
    # a second method: the same light as two point lights
    twins = scene.replace(lights=[raster.PointLight((1, 2, 2), (4, 4, 4)), raster.PointLight((-1, 2, 1), (4, 4, 4))])
    for shading in ("flat", "gouraud", "phong"):
        got, expected = raster.render(scene, shading=shading), raster.render(twins, shading=shading)
        assert np.allclose(got.rgb, expected.rgb, rtol=1e-6, atol=1e-7)
    with pytest.raises(raster.SceneError, match="unknown key 'third'"):
        scene_from_dict(dict(SCENE, light=[{"type": "test-pair", "first": [0, 1, 0], "second": [0, 2, 0],
                                            "third": [0, 3, 0]}]))


def test_unregistered_light_types_are_refused_by_name():
    with pytest.raises(raster.SceneError, match="key 'type'.*'point'.*got 'test-pair'"):
        scene_from_dict(dict(SCENE, light=[{"type": "test-pair"}]))


def _reversed_visible(scene, geometry):
    """Test-only method: the Z-buffer drawing the triangles in reverse order."""
    w, h = scene.camera.size
    ids = zbuffer.resolve(geometry.xy[::-1], geometry.depth[::-1], w, h)
    return np.where(ids >= 0, len(geometry) - 1 - ids, -1), {"reversed": True}


@pytest.fixture
def reversed_method():
    method = raster.hsr.Method("test-reversed", raster.hsr.opaque(_reversed_visible), "the Z-buffer backwards",
                               cost=0.9)
    raster.hsr.register(method)
    yield method
    raster.hsr.unregister(method.name)


def test_an_hsr_method_registered_from_a_test_is_rendered_chosen_and_benchmarked(reversed_method, tmp_path):
    scene = scene_from_dict(dict(SCENE, light=[{"position": [1, 2, 2], "intensity": [4, 4, 4]}]))
    img, ref = raster.render(scene, hsr="test-reversed"), raster.render(scene, hsr="zbuffer")
    assert img.stats["reversed"] and np.array_equal(img.object_id, ref.object_id)
    assert np.array_equal(img.rgb, ref.rgb)
    assert raster.plan(scene).hsr == "test-reversed"          # exact and cheaper than the Z-buffer
    assert main(["render", "scenes/spheres.toml", "-o", str(tmp_path / "r.exr"), "--size", "24x16",
                 "--hsr", "test-reversed"]) == 0
    out = io.StringIO()
    run_bench(workloads=["W1"], repeats=1, methods=["zbuffer", "test-reversed"], use_gl=False,
                           scale=0.1, out=out)
    assert "test-reversed" in out.getvalue()


def test_a_shading_mode_registered_from_a_test_is_rendered():
    class Unlit(raster.shading.modes.Flat):
        """Test-only: flat shading with the lights' terms dropped (ambient only)."""

        name = "test-unlit"

        def shade(self, pts):
            return self._shaded(pts, [], None)

    raster.shading.register(Unlit)
    try:
        scene = scene_from_dict(dict(SCENE, ambient=[0.2, 0.2, 0.2],
                                     light=[{"position": [1, 2, 2], "intensity": [4, 4, 4]}]))
        img = raster.render(scene, shading="test-unlit")
        seen = img.object_id >= 0
        assert np.allclose(img.rgb[seen], [0.12, 0.1, 0.08], rtol=1e-6)
    finally:
        raster.shading.SHADING.unregister("test-unlit")
