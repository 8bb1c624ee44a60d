"""The memory budget: estimates checked before anything large is allocated, refusals that
give the estimate and the option, and estimates that bound tracemalloc's measured peak."""

import tracemalloc
import warnings

import pytest

import raster
from raster import budget, hsr, mesh


@pytest.mark.parametrize("text, expected", [
    ("8G", 8 * 2**30), ("8g", 8 * 2**30), ("512MiB", 512 * 2**20), ("1.5 GB", 3 * 2**29), ("2e9", 2 * 10**9),
    ("100k", 102400), ("4096", 4096), (1 << 20, 1 << 20), (3.5e9, 3_500_000_000),
])
def test_a_budget_is_bytes_or_a_size_with_a_binary_unit(text, expected):
    assert budget.parse(text) == expected


@pytest.mark.parametrize("text", ["lots", "-1G", "0", "8X", "", True, None, float("nan"), float("inf"), [8]])
def test_a_budget_that_is_not_a_positive_size_is_refused(text):
    with pytest.raises(raster.SceneError, match="memory_budget: expected a positive size in bytes"):
        budget.parse(text)


def test_a_render_beyond_the_budget_is_refused_before_anything_large_is_allocated():
    scene = raster.load_scene("scenes/cornell.toml").with_size((30000, 30000))
    tracemalloc.start()
    try:
        with pytest.raises(raster.SceneError) as info:
            raster.render(scene)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    message = str(info.value)
    print(message, f"peak {peak / 2**20:.1f} MiB")
    assert message.startswith("render (hsr='zbuffer') needs about 62.0 GiB of memory (30000 x 30000 pixels 62.0 GiB")
    assert message.endswith("more than the budget of 8.0 GiB; raise it with memory_budget=SIZE (raster render "
                            "--memory-budget SIZE)")
    assert peak < 16 * 2**20
    with pytest.raises(raster.SceneError, match="more than the budget of 1.0 MiB"):
        raster.render(scene.with_size((256, 256)), memory_budget="1M")
    assert raster.render(scene.with_size((64, 48)), memory_budget="64M").rgb.shape == (48, 64, 3)


def test_a_tessellation_beyond_the_budget_is_refused_in_code_and_from_a_file(tmp_path):
    with pytest.raises(raster.SceneError, match=r"^sphere segments = 100000, rings = 50000 needs about 2.7 TiB"):
        mesh.sphere(segments=100_000, rings=50_000)
    with pytest.raises(raster.SceneError, match=r"^cylinder segments = 10000000000 needs about"):
        mesh.cylinder(segments=10**10)
    with pytest.raises(raster.SceneError, match="more than the budget of 1.0 MiB"):
        mesh.sphere(segments=200, rings=100, memory_budget="1M")
    with pytest.raises(raster.SceneError, match="needs about 30.2 MiB"):
        mesh.sphere(segments=200, rings=100, smooth=False, memory_budget="30M")
    assert len(mesh.sphere(segments=200, rings=100, memory_budget="100M").faces) == 2 * 200 * 99
    path = tmp_path / "s.toml"
    path.write_text('[camera]\n[[object]]\nname = "b"\nshape = "sphere"\nsegments = 400\nrings = 300\n')
    with pytest.raises(raster.SceneError, match=r"s.toml: \[\[object\]\] 'b': key 'rings': sphere segments = 400, "
                                                r"rings = 300 needs about 68.4 MiB"):
        raster.load_scene(path, memory_budget="60M")
    assert raster.load_scene(path, memory_budget="1G").triangle_count == 2 * 400 * 299


def test_the_triangle_table_of_a_scene_is_checked_before_it_is_built():
    big = raster.Object("b", mesh.sphere(segments=300, rings=200))
    scene = raster.Scene(raster.Camera(size=(8, 8)), [big])
    with pytest.raises(raster.SceneError, match=r"^the scene's triangle table needs about 91.1 MiB"):
        raster.render(scene, memory_budget="50M")
    assert "triangles" not in scene.__dict__


@pytest.mark.parametrize("build, faces, smooth", [
    (lambda: mesh.sphere(segments=300, rings=200), 2 * 300 * 199, True),
    (lambda: mesh.sphere(segments=300, rings=200, smooth=False), 2 * 300 * 199, False),
    (lambda: mesh.cylinder(segments=30000), 4 * 30000, True),
    (lambda: mesh.cylinder(segments=30000, smooth=False), 4 * 30000, False),
])
def test_the_tessellation_estimate_bounds_the_measured_peak(build, faces, smooth):
    tracemalloc.start()
    try:
        built = build()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(built.faces) == faces
    per_face = budget.SMOOTH_FACE if smooth else budget.FACETED_FACE
    print(f"{faces} faces, smooth={smooth}: peak {peak / faces:.0f} bytes a face, estimate {per_face}")
    assert peak <= faces * per_face <= 2.5 * peak


@pytest.mark.parametrize("name, hsr_name, size, per_light", [
    ("spheres", "zbuffer", (512, 384), False),
    ("tiny_polygons", "scanline", (512, 384), False),
    ("cornell", "warnock", (512, 384), True),
    ("deep_overlap", "abuffer", (512, 384), False),
    ("transparent", "abuffer", (512, 384), True),
])
def test_the_estimate_bounds_the_measured_peak_within_a_small_factor(name, hsr_name, size, per_light):
    scene = raster.load_scene(f"scenes/{name}.toml").with_size(size)
    count = scene.triangle_count
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = raster.render(scene, hsr=hsr_name, per_light=per_light)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    parts = budget.estimate(scene, img.geometry, hsr.METHODS[hsr_name], {}, per_light)
    estimate = sum(parts.values()) + count * budget.SOURCE_TRIANGLE
    print(f"{name} {hsr_name}: peak {peak / 2**20:.1f} MiB, estimate {estimate / 2**20:.1f} MiB, "
          f"ratio {estimate / peak:.2f}")
    assert peak <= estimate <= 2.5 * peak


def test_the_a_buffer_fragment_estimate_is_capped_by_its_own_bound():
    scene = raster.load_scene("scenes/deep_overlap.toml").with_size((256, 192))
    geometry = raster.prepare(scene)
    free = budget.estimate(scene, geometry, hsr.METHODS["abuffer"], {}, False)
    capped = budget.estimate(scene, geometry, hsr.METHODS["abuffer"], {"max_fragments": 1000}, False)
    count = budget.fragments(scene, geometry)[0]
    real = len(raster.hsr.abuffer.fragment_table(scene, geometry)[0])
    print(f"estimated {count} fragments, made {real}")
    assert real <= count <= 1.2 * real
    assert f"{count:,} fragments" in free and "1,001 fragments" in capped
    assert "fragments" not in " ".join(budget.estimate(scene, geometry, hsr.METHODS["zbuffer"], {}, False))
