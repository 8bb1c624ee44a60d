"""The benchmark's standard workloads.

Visibility (image-space triangles prepared once, outside the timing):

- W1: 512x512, a ~20k-triangle UV sphere on a floor quad (back faces culled: 7,323
  triangles are drawn);
- W2: the same scene at 1024x1024;
- W3: 1M random small triangles (a few pixels each) at 1024x1024;
- W4: 100 large overlapping, tilted triangles, each covering about 30 % of 1024x1024.

Whole frames (lit): W1-lit is W1's scene with the material ``kd = (0.6, 0.5, 0.4)``,
``ks = 0.3``, ``ns = 32`` (Blinn) on both objects, point lights at (2, 3, 4) of intensity 10
and at (-2, 3, 1) of intensity 5 (inverse-square attenuation) and ambient 0.05; W2-lit
the same at 1024x1024.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..errors import SceneError
from ..geometry import Geometry, prepare
from ..hsr.rasterize import spans
from ..lights import PointLight
from ..mesh import Mesh, polygon, sphere
from ..scene import Material, Object, Scene

WORKLOADS = ("W1", "W2", "W3", "W4")
FRAME_WORKLOADS = ("W1-lit", "W2-lit")

LIT_MATERIAL = Material("lit", kd=(0.6, 0.5, 0.4), ks=0.3, ns=32.0)
LIT_LIGHTS = (PointLight((2.0, 3.0, 4.0), intensity=10.0), PointLight((-2.0, 3.0, 1.0), intensity=5.0))
LIT_AMBIENT = 0.05


@dataclass
class Workload:
    """A prepared benchmark input: the scene, its geometry and contiguous image-space arrays."""

    name: str
    description: str
    scene: Scene
    geometry: Geometry
    xy: np.ndarray          # (T, 3, 2) float64 image coordinates, contiguous
    depth: np.ndarray       # (T, 3) float64 camera z, contiguous
    fragments: int          # pixel centres covered, summed over the triangles

    @property
    def size(self) -> tuple[int, int]:
        return self.scene.camera.size


def _prepared(name, description, scene) -> Workload:
    geometry = prepare(scene)
    xy = np.ascontiguousarray(geometry.xy)
    depth = np.ascontiguousarray(geometry.depth)
    _, _, x0, x1 = spans(xy, *scene.camera.size)
    return Workload(name, description, scene, geometry, xy, depth, int((x1 - x0).sum()))


def sphere_scene(size, segments, lit=False) -> Scene:
    """W1's scene at ``size`` x ``size``: a sphere of ``segments`` x ``segments // 2`` on a floor quad;
    ``lit`` gives both objects the lit material and adds the lights and the ambient term."""
    camera = Camera(eye=(0.0, 2.0, 5.0), target=(0.0, 0.8, 0.0), fov=40.0, size=(size, size))
    ball = sphere(center=(0.0, 1.0, 0.0), radius=1.0, segments=segments, rings=segments // 2)
    floor = polygon([[-3.0, 0.0, 3.0], [3.0, 0.0, 3.0], [3.0, 0.0, -3.0], [-3.0, 0.0, -3.0]])
    if not lit:
        return Scene(camera, [Object("ball", ball), Object("floor", floor)])
    return Scene(camera, [Object("ball", ball, LIT_MATERIAL), Object("floor", floor, LIT_MATERIAL)], LIT_LIGHTS,
                 ambient=(LIT_AMBIENT,) * 3)


def _image_space_scene(size, xy, z) -> Scene:
    """A scene whose triangles project to image points ``xy`` (T, 3, 2) at camera depths ``z``.

    The camera looks along world +z with world y down, so world space is camera space.
    """
    camera = Camera(eye=(0.0, 0.0, 0.0), target=(0.0, 0.0, 1.0), up=(0.0, -1.0, 0.0), fov=90.0,
                    size=(size, size))
    points = np.concatenate([(xy - 0.5 * size) * (z / camera.focal)[..., None], z[..., None]], axis=-1)
    vertices = points.reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    normal = np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0])
    normals = np.repeat(normal / np.linalg.norm(normal, axis=1, keepdims=True), 3, axis=0)
    return Scene(camera, [Object("triangles", Mesh(vertices, faces, normals, closed=False))])


def sphere_segments(scale: float = 1.0) -> int:
    """Segments around W1's sphere: 142 at scale 1 (2 * 142 * 70 = 19,880 triangles)."""
    return max(8, round(142 * scale))


def build_workload(name: str, scale: float = 1.0, seed: int = 1) -> Workload:
    """Build workload ``name`` (one of WORKLOADS or FRAME_WORKLOADS); ``scale`` shrinks image
    sizes and the sphere's tessellation (tests)."""
    rng = np.random.default_rng(seed)
    full = max(16, round(1024 * scale))
    if name in ("W1", "W2", "W1-lit", "W2-lit"):
        size = full // 2 if name.startswith("W1") else full
        lit = name.endswith("-lit")
        scene = sphere_scene(size, sphere_segments(scale), lit)
        lighting = (", lit by two point lights (Blinn, kd (0.6, 0.5, 0.4), ks 0.3, ns 32, ambient 0.05)"
                    if lit else "")
        return _prepared(name, f"{size}x{size}, a sphere of {scene.objects[0].mesh.faces.shape[0]:,} triangles "
                         f"on a floor quad (back faces culled){lighting}", scene)
    if name == "W3":
        count = max(16, round(1_000_000 * scale * scale))
        centre = rng.uniform(0, full, (count, 1, 2))
        angle = rng.uniform(0, 2 * np.pi, (count, 1)) + np.array([0, 2, 4]) * np.pi / 3
        radius = rng.uniform(1.0, 2.2, (count, 1))
        xy = centre + radius[..., None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        z = rng.uniform(1.0, 3.0, (count, 1)) * rng.uniform(0.99, 1.01, (count, 3))
        return _prepared(name, f"{full}x{full}, {count:,} random small triangles (a few pixels each)",
                         _image_space_scene(full, xy, z))
    if name == "W4":
        xy = _large_triangles(rng, full, 100, coverage=(0.27, 0.33))
        z = rng.uniform(2.0, 10.0, (100, 1)) * rng.uniform(0.8, 1.2, (100, 3))
        return _prepared(name, f"{full}x{full}, 100 large overlapping triangles (~30 % of the frame each)",
                         _image_space_scene(full, xy, z))
    raise SceneError(f"bench workload: expected one of {', '.join(WORKLOADS + FRAME_WORKLOADS)}, got {name!r}")


def _large_triangles(rng, size, count, coverage):
    """``count`` random triangles (T, 3, 2) each covering a fraction in ``coverage`` of the frame."""
    found = []
    while sum(len(f) for f in found) < count:
        xy = rng.uniform(-0.25 * size, 1.25 * size, (4 * count, 3, 2))
        tri, _, x0, x1 = spans(xy, size, size)
        covered = np.bincount(tri, x1 - x0, minlength=len(xy)) / (size * size)
        found.append(xy[(covered >= coverage[0]) & (covered <= coverage[1])])
    return np.concatenate(found)[:count]
