"""raster.to_mitsuba and raster.write_mitsuba_xml: the scene for Mitsuba 3's own plugins.

The exported scenes are loaded and rendered by Mitsuba; what they show is checked against
raster.render (object ids at the pixel centres, radiance of diffuse surfaces under delta
lights, the ambient term on a lone ball) and against closed forms (the spot's power)."""

import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import raster
from raster import Material, Object, PointLight, SceneError, mesh
from raster.lights.spot import warn_as_ramp
from raster.output.mitsuba import MESH_FOLDER, MitsubaGapWarning
from validation.metrics import near_edges, shadow_edge, visibility
from validation.variant import mitsuba

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def ball_on_floor(lights, size=(40, 30), ball=Material("ball", kd=(0.7, 0.3, 0.2)), floor=True, ambient=(0, 0, 0)):
    """A smooth ball above a flat two-sided floor, seen from above and in front."""
    camera = raster.Camera(eye=(0, 1.6, 3.2), target=(0, 0.4, 0), up=(0, 1, 0), fov=45, size=size)
    objects = [Object("ball", mesh.sphere((0, 0.5, 0), 0.5, segments=24, rings=12), ball)]
    if floor:
        objects.append(Object("floor", mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]]),
                              Material("floor", kd=(0.5, 0.6, 0.4))))
    return raster.Scene(camera, objects, lights, ambient=ambient)


def quiet(function, *args, **kwargs):
    """``function(*args, **kwargs)`` with the gap warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MitsubaGapWarning)
        return function(*args, **kwargs)


def render(loaded, seed=0) -> np.ndarray:
    return np.array(mitsuba().render(loaded, seed=seed), dtype=np.float64)[..., :3]


def cast(mi, loaded, scene):
    """What the loaded scene's own sensor sees at the pixel centres, by ``ray_intersect``:
    (object_id by ``shape.id()``, face, depth from the eye), as a reference for
    :func:`validation.metrics.visibility`."""
    w, h = scene.camera.size
    x, y = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    ray, _ = loaded.sensors()[0].sample_ray(0.0, 0.5, mi.Point2f(x.ravel(), y.ravel()), mi.Point2f(0.5, 0.5))
    si = loaded.ray_intersect(ray)
    names = [o.name for o in scene.objects]
    ids = np.full(w * h, -1, dtype=np.int32)
    for shape in loaded.shapes():
        ids[np.array(si.shape == mi.ShapePtr(shape), dtype=bool)] = names.index(shape.id())
    p = np.array(si.p, dtype=np.float64).reshape(3, -1).T
    depth = np.where(ids >= 0, np.linalg.norm(p - scene.camera.eye, axis=1), np.inf)
    face = np.where(ids >= 0, np.array(si.prim_index), -1)
    return SimpleNamespace(object_id=ids.reshape(h, w), face=face.reshape(h, w), depth=depth.reshape(h, w))


def load(how, scene, tmp_path, **options):
    """The exported scene loaded by Mitsuba: ``how`` = "dict" (mi.load_dict) or "xml"
    (mi.load_file of the written file, one shape per object)."""
    mi = mitsuba()
    if how == "dict":
        return mi.load_dict(quiet(raster.to_mitsuba, scene, **options))
    path = quiet(raster.write_mitsuba_xml, tmp_path / "scene.xml", scene, **options)
    return mi.load_file(str(path), optimize=False)


# ----------------------------------------------------------------------------- ids


@pytest.mark.parametrize("how", ["dict", "xml"])
@pytest.mark.parametrize("name", ["cornell.toml", "spheres.toml", "area.toml", "spotlight.toml"])
def test_every_pixel_centre_sees_the_object_raster_render_sees(how, name, tmp_path):
    scene = raster.load_scene(SCENES / name).with_size((96, 72))
    mi = mitsuba()
    loaded = load(how, scene, tmp_path, spp=1)
    assert sorted(s.id() for s in loaded.shapes()) == sorted(o.name for o in scene.objects)
    image = raster.render(scene)
    geometry = raster.prepare(scene)
    v = visibility(scene, geometry, geometry, image, cast(mi, loaded, scene))
    print(f"{name} ({how}): agreement {v['agreement']:.5f}, edge ties {v['edge_ties']}, depth ties "
          f"{v['depth_ties']}, errors {v['errors']}, faces {v['face_agreement']:.5f}")
    assert v["errors"] == 0 and v["determinate_agreement"] == 1.0
    assert v["agreement"] >= 0.998
    assert v["face_agreement"] >= 0.99          # prim_index is the face index (ties on shared diagonals)


def test_shapes_and_emitters_are_named_as_the_objects_and_lights():
    scene = raster.load_scene(SCENES / "area.toml").with_size((16, 12))
    loaded = mitsuba().load_dict(quiet(raster.to_mitsuba, scene, spp=1))
    assert {s.id() for s in loaded.shapes()} == {o.name for o in scene.objects}
    lamp = next(o for o in scene.objects if o.emits_for is not None)
    emitting = [s.id() for s in loaded.shapes() if s.is_emitter()]
    assert emitting == [lamp.name] and lamp.name == scene.light_names[lamp.emits_for]
    assert {e.id() for e in loaded.emitters() if not e.get_shape()} <= set(scene.light_names) | {"ambient"}


# ----------------------------------------------------------------------------- radiance


def direct_light(scene, tmp_path=None, how="dict"):
    """The exported scene's direct light at the exact pixel centres (``direct``, ``grid``, 1 spp)."""
    return render(load(how, scene, tmp_path, spp=1, integrator="direct", sampler="grid"))


@pytest.mark.parametrize("light", [PointLight((1.0, 2.5, 1.5), (6.0, 5.0, 4.0)),
                                   raster.DirectionalLight((-0.3, -1.0, -0.4), (0.8, 0.9, 1.0)),
                                   raster.SpotLight((0.3, 2.5, 0.5), (0, 0, 0), intensity=(9, 8, 7), cutoff=25)],
                         ids=["point", "directional", "hard spot"])
def test_a_diffuse_scene_under_one_delta_light_has_the_rasters_radiance(light):
    scene = ball_on_floor([light])
    image = raster.render(scene, shading="phong", shadows="volume")
    exported = direct_light(scene)
    covered = image.object_id >= 0
    compared = covered & ~near_edges(image.object_id) & ~shadow_edge(image.shadow[..., 0], covered)
    if isinstance(light, raster.SpotLight):            # the cone's edge: a pixel centre on either side
        compared &= ~near_edges(image.rgb.sum(axis=-1) > 0)
    error = np.abs(exported - image.rgb).max(axis=-1) / np.maximum(image.rgb.max(axis=-1), 1e-3)
    print(f"{type(light).__name__}: {compared.sum()} of {compared.size} pixels, relative error max "
          f"{error[compared].max():.2e}, median {np.median(error[compared]):.2e}")
    assert compared.sum() > 0.3 * compared.size
    assert error[compared].max() < 1e-4
    assert np.all(exported[covered & (image.rgb.max(axis=-1) == 0) & compared] == 0)


def test_warns_spot_keeps_its_peak_on_the_axis():
    spot = raster.SpotLight((0, 3, 0), (0, 0, 0), up=(0, 0, -1), intensity=(9, 9, 9), exponent=8, cutoff=30)
    camera = raster.Camera(eye=(0, 3.0, 0.001), target=(0, 0, 0), up=(0, 0, -1), fov=20, size=(9, 9))
    floor = Object("floor", mesh.polygon([[-3, 0, 3], [3, 0, 3], [3, 0, -3], [-3, 0, -3]]), Material("m", kd=0.5))
    scene = raster.Scene(camera, [floor], [spot])
    exported, textbook = direct_light(scene)[4, 4], raster.render(scene).rgb[4, 4]
    print(f"on the axis: exported {exported}, raster {textbook}")
    assert np.allclose(exported, textbook, rtol=1e-6)     # cos^8 = 1 - 4e-7 at the pixel, 0.02 deg off the axis


def test_warn_as_ramp_emits_warns_power_by_quadrature():
    def quad(f, a, b):
        """The integral of f(gamma) sin(gamma) over [a, b] (trapezoids)."""
        gamma = np.linspace(a, b, 200_001)
        y = f(gamma) * np.sin(gamma)
        return np.sum((y[1:] + y[:-1]) / 2) * (gamma[1] - gamma[0])

    for p, cutoff in [(1, 30), (8, 30), (6, 60), (50, 30), (8, 90), (0.5, 10)]:
        c = np.radians(cutoff)
        beam, edge = (np.radians(a) for a in warn_as_ramp(p, cutoff))
        warn = quad(lambda g: np.cos(g) ** p, 0, c)
        mitsuba_ramp = quad(np.ones_like, 0, beam) + quad(lambda g: (edge - g) / (edge - beam), beam, edge)
        print(f"p = {p}, cutoff {cutoff}: beam {np.degrees(beam):.3f}, edge {np.degrees(edge):.3f}, "
              f"power {mitsuba_ramp:.7f} vs Warn's {warn:.7f}, relative difference {abs(mitsuba_ramp / warn - 1):.1e}")
        assert abs(mitsuba_ramp - warn) < 2e-10 * warn
        assert edge <= c + 1e-12 and 0 <= beam <= edge
    assert warn_as_ramp(0, 40) == (40.0, 40.0)


def test_the_ambient_environment_is_ka_ia_on_a_lone_convex_ball():
    scene = ball_on_floor([], floor=False, ambient=(0.3, 0.4, 0.5))
    d = quiet(raster.to_mitsuba, scene, spp=4, integrator="direct", sampler="grid")
    d["integrator"] = {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1}   # each sample escapes: k_d I_a
    exported = render(mitsuba().load_dict(d))
    image = raster.render(scene)
    inside = (image.object_id == 0) & ~near_edges(image.object_id)
    error = np.abs(exported - image.rgb)[inside].max() / image.rgb[inside].max()
    print(f"ambient on the ball: relative error max {error:.2e}; background {exported[0, 0]}")
    assert error < 1e-6
    assert np.allclose(exported[0, 0], scene.ambient, rtol=1e-6)       # and the environment is seen behind


def test_the_area_light_emits_its_radiance_from_its_drawn_quad():
    scene = raster.load_scene(SCENES / "area.toml").with_size((48, 36))
    image = raster.render(scene)
    exported = direct_light(scene)
    lamp = next(k for k, o in enumerate(scene.objects) if o.emits_for is not None)
    seen = (image.object_id == lamp) & ~near_edges(image.object_id)
    assert seen.any()
    print(f"lamp pixels {seen.sum()}: exported {exported[seen].mean(axis=0)}, raster {image.rgb[seen].mean(axis=0)}")
    assert np.allclose(exported[seen], image.rgb[seen], rtol=1e-6)


@pytest.mark.slow
def test_the_area_lights_diffuse_light_converges_to_the_rasters_sampled_estimate():
    scene = raster.load_scene(SCENES / "area.toml").with_size((48, 36))
    fine = scene.replace(ambient=(0, 0, 0), lights=[raster.AreaLight(light.vertices, light.radiance, samples=32)
                                                    for light in scene.lights])
    image = raster.render(fine, shadows="volume")
    exported = render(mitsuba().load_dict(quiet(raster.to_mitsuba, fine, spp=1024, integrator="path", max_depth=2)))
    compared = (image.object_id >= 0) & ~near_edges(image.object_id) & (image.rgb.max(axis=-1) > 0.05)
    relative = (exported - image.rgb)[compared] / image.rgb[compared]
    floor = relative[image.object_id[compared] == 0]
    print(f"area light, 32 x 32 samples against 1024 spp: |relative error| median {np.median(np.abs(relative)):.2e}; "
          f"on the floor mean {floor.mean():.2e}")
    assert np.median(np.abs(relative)) < 0.02           # the noise of 1024 spp: 0.75 %
    assert abs(floor.mean()) < 3e-3


def test_a_specular_material_reflects_k_d_diffusely_and_k_s_in_its_lobe():
    import drjit as dr

    mi = mitsuba()
    kd, ks = np.array([0.5, 0.3, 0.2]), 0.4
    scene = ball_on_floor([PointLight((1, 2, 1))], ball=Material("b", kd=kd, ks=ks, ns=1000))
    bsdf = quiet(raster.to_mitsuba, scene, spp=1)["ball"].bsdf()
    n = 200_000
    u = np.random.default_rng(1).random((3, n))
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(0.0, 0.0, 1.0)
    _, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    albedo = np.array(weight).mean(axis=1)             # at normal incidence
    away = mi.Vector3f(float(np.sin(np.radians(60))), 0.0, 0.5)   # 60 degrees off the mirror direction
    one = dr.zeros(mi.SurfaceInteraction3f, 1)
    one.wi = mi.Vector3f(0.0, 0.0, 1.0)
    value = np.array(bsdf.eval(mi.BSDFContext(), one, away)).ravel()
    print(f"albedo {albedo} (k_d + k_s = {kd + ks}); off the lobe {value} (k_d cos / pi = {kd * 0.5 / np.pi})")
    assert np.allclose(albedo, kd + ks, atol=3e-3)
    assert np.allclose(value, kd * 0.5 / np.pi, rtol=1e-5)


# ----------------------------------------------------------------------------- the XML file


def test_the_xml_file_gives_the_dictionarys_image(tmp_path):
    scene = ball_on_floor([PointLight((1.0, 2.5, 1.5), (6.0, 5.0, 4.0))],
                          ball=Material("ball", kd=(0.6, 0.3, 0.2), ks=0.3, ns=40))
    deterministic = [direct_light(scene, tmp_path, how) for how in ("dict", "xml")]
    traced = [render(load(how, scene, tmp_path, spp=4, max_depth=3), seed=7) for how in ("dict", "xml")]
    for name, (a, b) in (("direct, grid", deterministic), ("path, 4 spp, seed 7", traced)):
        diff = np.abs(a - b).max() / a.max()
        print(f"{name}: XML against dictionary, max |difference| / max {diff:.2e}, "
              f"{np.count_nonzero(a != b)} of {a.size} values differ")
        assert diff < 2e-6
    assert np.abs(traced[0] - deterministic[0]).max() > 1e-3          # the specular lobe and bounces do something
    text = (tmp_path / "scene.xml").read_text()
    assert '<scene version="3.0.0">' in text and "Beckmann microfacet lobe" in text.split("-->")[0]
    meshes = sorted((tmp_path / MESH_FOLDER.format(stem="scene")).iterdir())
    assert [m.name for m in meshes] == ["000-ball.ply", "001-floor.ply"]
    assert all(m.read_bytes().startswith(b"ply\nformat binary_little_endian 1.0\n") for m in meshes)


def test_write_mitsuba_xml_refuses_a_bad_path_and_writes_nothing(tmp_path):
    scene = ball_on_floor([PointLight((1, 2, 1))])
    with pytest.raises(SceneError, match=r"ending in \.xml"):
        raster.write_mitsuba_xml(tmp_path / "scene.txt", scene)
    with pytest.raises(SceneError, match="does not exist"):
        raster.write_mitsuba_xml(tmp_path / "missing" / "scene.xml", scene)
    assert list(tmp_path.iterdir()) == []


def test_the_export_command_writes_the_xml_and_prints_the_gaps(tmp_path):
    out = tmp_path / "spot.xml"
    done = subprocess.run([sys.executable, "-m", "raster", "export", str(SCENES / "spotlight.toml"), "-o", str(out),
                           "--size", "32x24", "--spp", "16"], capture_output=True, text=True, check=False)
    print(done.stdout, done.stderr)
    assert done.returncode == 0 and out.exists()
    assert "raster: warning:" in done.stderr and "flaps" in done.stderr
    assert '<integer name="sample_count" value="16"/>' in out.read_text()
    bad = subprocess.run([sys.executable, "-m", "raster", "export", str(SCENES / "spotlight.toml"), "-o",
                          str(tmp_path / "spot.exr")], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "ending in .xml" in bad.stderr


# ----------------------------------------------------------------------------- gaps and checks


def test_gaps_name_flaps_attenuation_and_reflectance_above_one():
    spot = raster.SpotLight((0, 3, 0), (0, 0, 0), up=(0, 0, -1), exponent=4, cutoff=40, flaps={"x": [-1, 1]},
                            name="warn")
    scene = ball_on_floor([spot, PointLight((1, 2, 1), attenuation=[1, 0.5, 0.2], name="lamp")],
                          ball=Material("bright", kd=(1.2, 0.5, 0.5)))
    gaps = raster.mitsuba_gaps(scene)
    print("\n".join(gaps))
    text = "\n".join(gaps)
    assert "light 0 (warn): flaps ['x']" in text and "Warn's cos^4" in text
    assert "light 1 (lamp): attenuation (1.0, 0.5, 0.2) has no physical twin: 1/d^2 instead" in text
    assert "object 'ball': k_d + k_s reaches 1.2 > 1" in text
    with pytest.warns(MitsubaGapWarning) as caught:
        d = raster.to_mitsuba(scene, spp=1)
    assert [str(w.message) for w in caught] == gaps
    reflectance = np.array(mitsuba().traverse(d["ball"].bsdf())["reflectance.value"]).ravel()
    assert np.allclose(reflectance, [1, 0.5 / 1.2, 0.5 / 1.2])        # divided by 1.2


def test_a_physical_scene_has_no_gaps():
    scene = ball_on_floor([PointLight((1, 2, 1), (3, 3, 3)), raster.DirectionalLight((0, -1, 0))])
    assert raster.mitsuba_gaps(scene) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", MitsubaGapWarning)
        raster.to_mitsuba(scene, spp=1)


@pytest.mark.parametrize("options, message", [
    ({"integrator": "bdpt"}, "integrator"), ({"sampler": "grid", "spp": 5}, "perfect square"),
    ({"spp": 0}, "spp"), ({"integrator": "direct", "max_depth": 3}, "max_depth"), ({"max_depth": 0}, "max_depth"),
    ({"sampler": "sobol"}, "sampler")])
def test_bad_options_are_named(options, message):
    with pytest.raises(SceneError, match=message):
        raster.to_mitsuba(ball_on_floor([]), **options)


def test_an_object_and_a_light_of_the_same_name_are_refused():
    scene = ball_on_floor([PointLight((1, 2, 1), name="ball")])
    with pytest.raises(SceneError, match="'ball' names two things"):
        raster.mitsuba_gaps(scene)


def test_raster_imports_and_writes_xml_without_mitsuba(tmp_path):
    code = ("import sys; sys.modules['mitsuba'] = sys.modules['drjit'] = None\n"
            "import raster\n"
            "s = raster.load_scene(sys.argv[1]).with_size((8, 6))\n"
            "raster.write_mitsuba_xml(sys.argv[2], s)\n"
            "try:\n    raster.to_mitsuba(s)\nexcept raster.SceneError as e:\n    print(e)\n")
    done = subprocess.run([sys.executable, "-W", "ignore", "-c", code, str(SCENES / "cornell.toml"),
                           str(tmp_path / "c.xml")], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "needs Mitsuba 3" in done.stdout and (tmp_path / "c.xml").exists()
