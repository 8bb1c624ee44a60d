"""Shared test helpers: small scenes built in code, a brute-force ray caster that serves as
an independent second method for visibility, a camera whose projection is exact, and the
comparisons of the shipped scenes with Mitsuba (made once per session)."""

import warnings

import numpy as np
import pytest

import raster

SCENES = sorted((__import__("pathlib").Path(__file__).parent.parent / "scenes").glob("*.toml"))
_COMPARISONS = {}


def sized(scene, width):
    """The scene at ``width`` (even) by an odd height of about the same aspect: with an even
    width and an odd height no pixel centre lies on the image's centre lines or diagonals,
    where symmetric scenes put edges exactly through pixel centres."""
    w, h = scene.camera.size
    return scene.with_size((width, max(3, round(width * h / w)) | 1))


@pytest.fixture(scope="session")
def shipped_comparison(mitsuba_reference):
    """``get(name, width, **options)``: :func:`validation.compare` of ``scenes/<name>`` at
    :func:`sized` ``width`` with the render ``options``, references from the cache, made
    once per session (the opaque methods' warning about transparent materials silenced:
    they draw them opaque, as the reference does)."""
    import validation

    def get(name, width, **options):
        key = (name, width, tuple(sorted(options.items())))
        if key not in _COMPARISONS:
            scene = sized(raster.load_scene(SCENES[0].parent / name), width)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", raster.TransparencyWarning)
                _COMPARISONS[key] = validation.compare(scene, reference=mitsuba_reference(scene),
                                                       physical=mitsuba_reference(scene, plugins="physical"),
                                                       **options)
        return _COMPARISONS[key]

    return get


#: The size and depth of :func:`exact_camera`'s images: a focal length of 32 pixels.
EXACT_SIZE, EXACT_DEPTH = (48, 37), 32.0


def exact_camera():
    """A 48 x 37 camera at the origin looking down -z whose projection is exact in float64:
    its focal length is 32 pixels, so the world point (X, Y, -32) is seen at the image
    point (24 + X, 18.5 - Y) without rounding (:func:`exact_world`)."""
    fov = float(2 * np.degrees(np.arctan(0.5 * EXACT_SIZE[0] / EXACT_DEPTH)))
    return raster.Camera((0, 0, 0), (0, 0, -1), (0, 1, 0), fov, EXACT_SIZE)


def exact_world(image_points):
    """World points (n, 3) at depth 32 that :func:`exact_camera` sees at image points (n, 2)."""
    p = np.asarray(image_points, dtype=np.float64)
    return np.stack([p[:, 0] - EXACT_SIZE[0] / 2, EXACT_SIZE[1] / 2 - p[:, 1], np.full(len(p), -EXACT_DEPTH)], axis=1)


def pixel_rays(eye, target, up, fov, size):
    """World ray directions (H, W, 3) through pixel centres, written out from the look-at
    formulas independently of raster.Camera (Mitsuba's convention: fov along x)."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    w, h = size
    forward = (target - eye) / np.linalg.norm(target - eye)
    left = np.cross(up, forward)
    left /= np.linalg.norm(left)
    true_up = np.cross(forward, left)
    half = np.tan(np.radians(fov) / 2)
    u = (np.arange(w) + 0.5) / w                 # 0 at the left edge of the image
    v = (np.arange(h) + 0.5) / h                 # 0 at the top
    x = (1 - 2 * u) * half                        # along +left
    y = (1 - 2 * v) * half * h / w                # along +up
    d = forward + x[None, :, None] * left + y[:, None, None] * true_up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def raycast(scene):
    """Nearest object id and distance per pixel centre by brute-force ray-triangle tests.

    One-sided (closed) objects are hit only on their front faces, like the renderer.
    """
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size).reshape(-1, 3)
    best = np.full(len(d), np.inf)
    ids = np.full(len(d), -1)
    for oid, obj in enumerate(scene.objects):
        tris = obj.mesh.vertices[obj.mesh.faces]
        for a, b, c in tris:
            e1, e2 = b - a, c - a
            n = np.cross(e1, e2)
            if not obj.two_sided and np.dot(a - cam.eye, n) >= 0:
                continue
            p = np.cross(d, e2)
            det = p @ e1
            ok = np.abs(det) > 1e-14
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            s = cam.eye - a
            bu = (p @ s) * inv
            q = np.cross(s, e1)
            bv = (d @ q) * inv
            t = (q @ e2) * inv
            hit = ok & (bu >= 0) & (bv >= 0) & (bu + bv <= 1) & (t > cam.near) & (t < best)
            best[hit] = t[hit]
            ids[hit] = oid
    h, w = cam.size[1], cam.size[0]
    return ids.reshape(h, w), best.reshape(h, w)


def plane_scene(light, material=None, size=(48, 36), fov=50.0, eye=(0.0, 0.0, 3.0), ambient=(0, 0, 0)):
    """A large square polygon in the plane z = 0 facing +z, seen from ``eye``."""
    quad = raster.mesh.polygon([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]])
    material = material or raster.Material("m", kd=(0.6, 0.4, 0.2))
    camera = raster.Camera(eye=eye, target=(0, 0, 0), up=(0, 1, 0), fov=fov, size=size)
    return raster.Scene(camera, [raster.Object("plane", quad, material)], [light] if light else [], ambient=ambient)


def plane_points(scene):
    """World points (H, W, 3) where the pixel rays meet the plane z = 0 (closed form)."""
    cam = scene.camera
    d = pixel_rays(cam.eye, cam.target, cam.up, cam.fov, cam.size)
    t = -cam.eye[2] / d[..., 2]
    return cam.eye + t[..., None] * d


@pytest.fixture(params=[p.name for p in SCENES])
def scene_path(request):
    return next(p for p in SCENES if p.name == request.param)
