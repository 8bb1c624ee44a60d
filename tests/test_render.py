"""raster.render: the public contract (arrays, conventions, options), and back-face detection alone."""

import numpy as np
import pytest

import raster

from conftest import raycast


def test_image_arrays_follow_the_contract():
    scene = raster.load_scene("scenes/spheres.toml").with_size((64, 48))
    img = raster.render(scene)
    assert img.rgb.dtype == np.float32 and img.rgb.shape == (48, 64, 3)
    assert img.depth.dtype == np.float32 and img.depth.shape == (48, 64)
    assert img.object_id.dtype == np.int32 and img.object_id.shape == (48, 64)
    assert img.shadow.shape == (48, 64, len(scene.lights)) and not img.shadow.any()
    bg = img.object_id == -1
    assert bg.any() and np.isinf(img.depth[bg]).all() and np.isfinite(img.depth[~bg]).all()
    assert np.isfinite(img.rgb).all()
    # row 0 is the top: the floor is at the bottom of the picture, the background on top
    floor = [o.name for o in scene.objects].index("floor")
    assert (img.object_id[-1] == floor).all() and (img.object_id[0] == -1).all()


def test_zbuffer_ids_and_depth_match_a_ray_caster():
    scene = raster.load_scene("scenes/cornell.toml").with_size((48, 48))
    img = raster.render(scene)
    ids, dist = raycast(scene)
    agree = img.object_id == ids
    assert agree.mean() > 0.99           # the rest are pixel centres on shared edges
    both = agree & (ids >= 0)
    assert np.allclose(img.depth[both], dist[both], rtol=1e-5)


@pytest.mark.parametrize("kwargs, message", [
    ({"hsr": "painter"}, "render hsr"), ({"shading": "toon"}, "render shading"),
    ({"shadows": "raytrace"}, "render shadows"),
    ({"shadows": "map", "map_bias": 1e300}, r"render map_bias: expected a number <= 1000000"),
    ({"shadows": "map", "map_slope_bias": -1}, r"render map_slope_bias: expected a number >= 0"),
])
def test_bad_options_are_named(kwargs, message):
    with pytest.raises(raster.SceneError, match=message):
        raster.render(raster.load_scene("scenes/polyhedron.toml"), **kwargs)


def test_backface_alone_is_exact_on_one_convex_object():
    scene = raster.load_scene("scenes/polyhedron.toml")
    alone = raster.render(scene, hsr="backface")
    zbuf = raster.render(scene, hsr="zbuffer")
    assert np.array_equal(alone.object_id, zbuf.object_id)
    assert np.array_equal(alone.face, zbuf.face)
    assert np.array_equal(alone.rgb, zbuf.rgb)


@pytest.mark.parametrize("scene, message", [
    ("scenes/cornell.toml", "7 objects"),
])
def test_backface_alone_refuses_other_scenes(scene, message):
    with pytest.raises(raster.SceneError, match=message):
        raster.render(raster.load_scene(scene), hsr="backface")


def test_backface_alone_refuses_a_concave_or_open_object():
    cam = raster.Camera((0, 0, 5), (0, 0, 0), (0, 1, 0), 40, (16, 16))
    # an L-shaped prism: closed but not convex
    l_shape = raster.mesh.polygon([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]])
    top = l_shape.vertices + [0, 0, 1]
    n = len(l_shape.vertices)
    verts = np.concatenate([l_shape.vertices, top])
    faces = [f[::-1] for f in l_shape.faces] + [f + n for f in l_shape.faces]
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, j + n], [i, j + n, i + n]]
    prism = raster.Mesh(verts, np.array(faces))
    assert prism.closed
    with pytest.raises(raster.SceneError, match="not convex"):
        raster.render(raster.Scene(cam, [raster.Object("L", prism)]), hsr="backface")
    with pytest.raises(raster.SceneError, match="not closed"):
        raster.render(raster.Scene(cam, [raster.Object("L", l_shape)]), hsr="backface")


def test_auto_takes_the_cheapest_exact_method_and_says_why():
    img = raster.render(raster.load_scene("scenes/polyhedron.toml"), hsr="auto", shading="auto")
    assert img.stats["hsr"] == "backface" and img.stats["shading"] == "phong"
    assert "convex" in img.stats["choice"].why["hsr"]
    img = raster.render(raster.load_scene("scenes/transparent.toml").with_size((32, 24)), hsr="auto")
    assert img.stats["hsr"] == "abuffer"


def test_method_options_reach_their_method_and_no_other():
    scene = raster.load_scene("scenes/interpenetrating.toml")
    exact = raster.render(scene, hsr="scanline")
    textbook = raster.render(scene, hsr="scanline", split_intersections=False)
    zbuf = raster.render(scene, hsr="zbuffer")
    assert np.array_equal(exact.object_id, zbuf.object_id)
    assert (textbook.object_id != zbuf.object_id).sum() > 0
    with pytest.raises(raster.SceneError, match="split_intersections: applies to hsr='scanline' only"):
        raster.render(scene, hsr="zbuffer", split_intersections=False)
    with pytest.raises(raster.SceneError, match="max_fragments: applies to hsr='abuffer' only"):
        raster.render(scene, max_fragments=10)
    with pytest.raises(raster.SceneError, match="fragments"):
        raster.render(scene, hsr="abuffer", max_fragments=10)


@pytest.mark.parametrize("name", ["shadow_box", "spotlight"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_a_scene_a_million_units_from_the_origin_renders_as_at_the_origin(name, shading):
    # In float32 world coordinates a point 1e6 from the origin is known to 0.06: the radiance
    # was 2-5 % off and shadow maps covered 3 % of the image in acne. The shading stage now
    # works relative to the scene's centre (SourceTriangles.frame).
    scene = raster.load_scene(f"scenes/{name}.toml").with_size((96, 72))
    far = scene.moved([1e6, 0.5e6, -0.7e6])
    assert np.linalg.norm(far.triangles.frame) > 1e6 and not scene.triangles.frame.any()
    for shadows in ("none", "map", "volume"):
        near_img, far_img = raster.render(scene, shading=shading, shadows=shadows), \
            raster.render(far, shading=shading, shadows=shadows)
        lit = near_img.rgb > 1e-3
        error = np.max(np.abs(far_img.rgb[lit] - near_img.rgb[lit]) / near_img.rgb[lit])
        print(f"{name} {shading} {shadows}: radiance {error:.1e} relative")
        assert error < 5e-6                                              # measured up to 8.1e-7
        assert np.array_equal(far_img.object_id, near_img.object_id)
        assert np.array_equal(far_img.shadow, near_img.shadow)
