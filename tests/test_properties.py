"""Properties of random small scenes built through the public API (hypothesis): a few
objects of every shape, random materials, lights and cameras, small images.

* every render either raises raster.SceneError (never another exception) or gives finite
  values in every AOV (depth inf exactly where nothing is seen);
* every hidden-surface method that accepts the scene sees, at every pixel centre, the
  Z-buffer's triangle, except at the project's ties (tests/test_methods_agree.py): a pixel
  centre within ~1e-9 px of an edge of either triangle, or depths equal to 1e-9 relative;
* two renders of one scene are identical.

Some scenes are scaled to lengths of 1e-30 .. 1e30 (their lights unattenuated) or moved 1e6 from the origin.

The default suite runs a fixed, small set of examples; ``-m slow`` runs hundreds.
"""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import raster
from raster import mesh

QUICK = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow])
MANY = settings(max_examples=1000, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

#: Pixel centres this close to an edge (relative to the size of the coordinates) and depths
#: this close (relative) are ties that methods may break differently.
EDGE_TIE, DEPTH_TIE = 1e-9, 1e-9

#: Coordinates, some of them on a coarse grid (shared planes and edges through pixel centres).
coordinate = st.floats(-2, 2) | st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0])
point = st.tuples(coordinate, coordinate, coordinate)
positive = st.floats(0.05, 2.0)
unit_interval = st.floats(0, 1)
colour = st.tuples(unit_interval, unit_interval, unit_interval)
direction = point.map(lambda v: v if max(map(abs, v)) > 0.1 else (v[0], v[1] + 1.0, v[2]))


@st.composite
def materials(draw, index):
    return raster.Material(f"m{index}", kd=draw(colour), ka=draw(st.none() | colour), ks=draw(st.one_of(unit_interval,
                           colour)), ns=draw(st.sampled_from([0, 1, 8, 32]) | st.floats(0, 200)),
                           kt=draw(st.sampled_from([0.0, 0.0, 0.0, 0.5]) | unit_interval),
                           specular=draw(st.sampled_from(["blinn", "phong"])))


@st.composite
def polygons(draw):
    """A planar polygon: a regular or star-shaped n-gon in a random plane."""
    n = draw(st.integers(3, 8))
    centre, normal = np.array(draw(point)), np.array(draw(direction))
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    angle = 2 * np.pi * np.arange(n) / n
    radius = draw(positive) * np.where((np.arange(n) % 2 == 1) & draw(st.booleans()) & (n > 4), 0.4, 1.0)
    return mesh.polygon(centre + radius[:, None] * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v))


@st.composite
def soups(draw):
    """An open triangle soup, slivers and repeated vertices included."""
    count = draw(st.integers(1, 6))
    vertices = np.array(draw(st.lists(point, min_size=3 * count, max_size=3 * count)), dtype=np.float64)
    faces = np.arange(3 * count).reshape(-1, 3)
    if draw(st.booleans()):
        faces[0, 2] = faces[0, 1]                         # a degenerate face
    return raster.Mesh(vertices, faces, closed=False)


@st.composite
def shapes(draw):
    kind = draw(st.sampled_from(["sphere", "box", "cylinder", "polygon", "soup"]))
    if kind == "sphere":
        return mesh.sphere(draw(point), draw(positive), segments=draw(st.integers(3, 12)),
                           rings=draw(st.integers(2, 8)), smooth=draw(st.booleans()))
    if kind == "box":
        return mesh.box(draw(point), draw(st.tuples(positive, positive, positive)))
    if kind == "cylinder":
        return mesh.cylinder(draw(point), draw(positive), draw(positive), draw(direction),
                             segments=draw(st.integers(3, 12)), smooth=draw(st.booleans()))
    return draw(polygons() if kind == "polygon" else soups())


attenuation = st.sampled_from(["inverse-square", "none"]) | st.tuples(unit_interval, unit_interval, unit_interval).map(
    lambda c: (c[0] + 0.01, c[1], c[2]))


@st.composite
def lights(draw, index):
    kind = draw(st.sampled_from(["point", "directional", "spot"]))
    intensity = draw(st.tuples(*[st.floats(0, 10)] * 3))
    name = f"l{index}"
    if kind == "point":
        return raster.PointLight(draw(point), intensity, attenuation=draw(attenuation), name=name)
    if kind == "directional":
        return raster.DirectionalLight(draw(direction), intensity, name=name)
    flaps = draw(st.none() | st.fixed_dictionaries({}, optional={
        axis: st.tuples(st.floats(-3, 0), st.floats(0.1, 3)) for axis in "xyz"}))
    return raster.SpotLight(draw(point), draw(point), up=draw(direction), intensity=intensity,
                            exponent=draw(st.floats(0, 50)), cutoff=draw(st.floats(1, 90)),
                            flaps=flaps, attenuation=draw(attenuation), name=name)


def scaled(scene, s):
    """``scene`` with every length times ``s`` and its lights unattenuated (so that the
    picture is the same at any scale)."""
    cam = scene.camera
    camera = raster.Camera(cam.eye * s, cam.target * s, cam.up, cam.fov, cam.size, cam.near * s)
    objects = [raster.Object(o.name, raster.Mesh(o.mesh.vertices * s, o.mesh.faces, o.mesh.given_normals,
                                                 polygons=o.mesh.polygons, closed=o.mesh.closed), o.material)
               for o in scene.objects]
    lights = []
    for light in scene.lights:
        if isinstance(light, raster.SpotLight):
            light = raster.SpotLight(light.position * s, light.target * s, light.up, light.intensity, light.exponent,
                                     light.cutoff, {k: (lo * s, hi * s) for k, (lo, hi) in light.flaps.items()},
                                     "none", light.name)
        elif isinstance(light, raster.PointLight):
            light = raster.PointLight(light.position * s, light.intensity, "none", light.name)
        lights.append(light)
    return raster.Scene(camera, objects, lights, scene.ambient, scene.background)


@st.composite
def scenes(draw):
    """A random scene, at unit scale, scaled by 1e-30 .. 1e30 or moved 1e6 from the origin, or
    the SceneError its construction raised."""
    try:
        target = np.array(draw(point)) * 0.5
        towards = np.array(draw(direction))
        eye = target + draw(st.floats(0.3, 8)) * towards / np.linalg.norm(towards)
        camera = raster.Camera(eye=eye, target=target, up=draw(direction), fov=draw(st.floats(10, 120)),
                               size=(draw(st.integers(1, 24)), draw(st.integers(1, 24))),
                               near=draw(st.sampled_from([1e-2, 1e-2, 1e-6, 1e-300, 0.5])))
        count = draw(st.integers(1, 5))
        objects = [raster.Object(f"o{i}", draw(shapes()), draw(materials(i))) for i in range(count)]
        light_list = [draw(lights(i)) for i in range(draw(st.integers(0, 3)))]
        scene = raster.Scene(camera, objects, light_list, ambient=draw(colour), background=draw(colour))
        scale = draw(st.sampled_from([1.0] * 6 + [1e-30, 1e-12, 1e12, 1e30, "far"]))
        if scale == "far":                                   # a million units from the origin
            return scene.moved([1e6, 5e5, -7e5])
        return scene if scale == 1 else scaled(scene, scale)
    except raster.SceneError as refusal:
        return refusal


def render(scene, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", raster.TransparencyWarning)
        warnings.simplefilter("ignore", raster.shadows.TransparentOccluderWarning)
        return raster.render(scene, **kwargs)


AOVS = ("rgb", "depth", "object_id", "face", "normal", "shadow", "per_light")


def check_finite(img):
    seen = img.object_id >= 0
    assert np.array_equal(np.isinf(img.depth), ~seen)
    for name in AOVS:
        values = getattr(img, name)
        if values is not None:
            assert np.isfinite(values[seen] if name == "depth" else values).all(), name


def edge_distance(xy, x, y):
    """Distance (n,) in pixels from points (x, y) (n,) to the nearest edge of triangles xy (n, 3, 2)."""
    p = np.stack([x, y], axis=-1)[:, None, :]
    a, b = xy, np.roll(xy, -1, axis=1)
    ab = b - a
    t = np.clip(np.einsum("nkc,nkc->nk", p - a, ab) / np.maximum(np.einsum("nkc,nkc->nk", ab, ab), 1e-300), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(axis=1)


def assert_same_triangles(ref, img):
    """``img`` sees the Z-buffer's (``ref``) image-space triangle at every pixel centre but ties."""
    mine, theirs = ref.fragments.triangle_buffer(), img.fragments.triangle_buffer()
    differ = np.flatnonzero(mine.ravel() != theirs.ravel())
    if len(differ) == 0:
        return
    y, x = np.divmod(differ, mine.shape[1])
    cx, cy = x + 0.5, y + 0.5
    xy = ref.geometry.xy
    tie = np.zeros(len(differ), dtype=bool)
    for tri in (mine.ravel()[differ], theirs.ravel()[differ]):
        has = tri >= 0
        corners = xy[tri[has]]
        scale = np.maximum(1.0, np.abs(corners).max(axis=(1, 2)))
        tie[has] |= edge_distance(corners, cx[has], cy[has]) <= EDGE_TIE * scale
    d_ref, d_img = ref.record.depth.ravel()[differ], img.record.depth.ravel()[differ]
    both = np.isfinite(d_ref) & np.isfinite(d_img)
    tie[both] |= np.abs(d_ref[both] - d_img[both]) <= DEPTH_TIE * np.abs(d_ref[both])
    assert tie.all(), f"{np.count_nonzero(~tie)} pixels differ without a tie at {list(zip(x[~tie], y[~tie]))[:5]}"


def check_scene(scene):
    if isinstance(scene, raster.SceneError):
        return f"refused: {str(scene).split(':')[0]}"
    try:
        ref = render(scene, per_light=True)
    except raster.SceneError as refusal:
        return f"render refused: {str(refusal)[:40]}"
    check_finite(ref)
    again = render(scene, per_light=True)
    for name in AOVS:
        assert np.array_equal(getattr(ref, name), getattr(again, name)), f"{name} differs between two renders"
    for shading in ("flat", "gouraud"):
        check_finite(render(scene, shading=shading, per_light=True))
    for shadows in ("map", "volume"):                   # a scene that renders casts shadows too
        img = render(scene, shadows=shadows)
        check_finite(img)
        assert ((img.shadow >= 0) & (img.shadow <= 1)).all(), f"shadows={shadows}: a blocked share outside [0, 1]"
        assert np.all(img.rgb <= ref.rgb + 1e-6 * np.abs(ref.rgb) + 1e-30), f"shadows={shadows} added light"
    for method in raster.hsr.METHODS:
        if method == "zbuffer":
            continue
        try:
            img = render(scene, hsr=method, shading="phong")
        except raster.SceneError:
            assert raster.hsr.METHODS[method].not_exact(scene) is not None, f"{method} refused an exact scene"
            continue
        check_finite(img)
        assert_same_triangles(ref, img)
    return "rendered, something seen" if (ref.object_id >= 0).any() else "rendered, nothing seen"


@QUICK
@given(scenes())
def test_random_scenes_render_finite_deterministic_and_agree_across_methods(scene):
    event(check_scene(scene))


@pytest.mark.slow
@MANY
@given(scenes())
def test_hundreds_of_random_scenes_render_finite_deterministic_and_agree_across_methods(scene):
    event(check_scene(scene))
