"""The perspective camera, with Mitsuba 3's conventions.

Look-at frame: ``forward = normalize(target - eye)``, ``right = normalize(forward x up)``,
``down = forward x right``. Camera space is (right, down, forward): right-handed, the
eye at the origin, looking along +z, so that image x grows with camera x and image y
with camera y. ``fov`` is the full horizontal field of view in degrees (Mitsuba's
``fov_axis = "x"``); pixels are square; pixel (0, 0) is the top-left one and its centre
is at image coordinates (0.5, 0.5).
"""

from __future__ import annotations

import numpy as np

from . import validate
from .arrays import apply
from .errors import SceneError

#: The widest field of view a camera takes, in degrees.
MAX_FOV = 179.9
#: The longest image side, in pixels (pixel indices stay far inside int64).
MAX_SIDE = 1 << 24
#: ``up`` within this angle (radians) of the view direction leaves no image plane.
PARALLEL = 1e-9
#: Triangles crossing the near plane are clipped no nearer to the eye than this fraction
#: of their largest camera-space coordinate (:meth:`Camera.clip_distance`): nearer, their
#: image coordinates, and products of them, would overflow.
NEAR_FLOOR = 1e-9


class Camera:
    """A pinhole camera.

    Parameters
    ----------
    eye, target, up : 3-vectors
        Look-at placement in world units.
    fov : float
        Horizontal field of view in degrees, 0 < fov < 180.
    size : (width, height)
        Image size in pixels.
    near : float
        Distance of the near clipping plane along the view axis (Mitsuba's default 0.01).

    Raises SceneError for a value of the wrong type, an ``up`` that is zero, too short to
    normalise or parallel to the view, and an ``eye`` equal to the ``target``.
    """

    def __init__(self, eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
                 size=(256, 256), near=1e-2):
        self.eye = validate.vector(eye, "camera eye")
        self.target = validate.vector(target, "camera target")
        self.up = validate.vector(up, "camera up")
        self.fov = validate.number(fov, "camera fov", low=0, low_open=True, high=MAX_FOV)
        self.near = validate.number(near, "camera near", low=0, low_open=True)
        if (not isinstance(size, (list, tuple)) or len(size) != 2
                or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s > 0 for s in size)):
            raise SceneError(f"camera size: expected [width, height] as two positive integers, got "
                             f"{validate.show(size)}")
        if max(size) > MAX_SIDE:
            raise SceneError(f"camera size: expected at most {MAX_SIDE} pixels a side, got {validate.show(size)}")
        self.size = (int(size[0]), int(size[1]))
        forward = validate.unit(self.target - self.eye)
        if forward is None:
            raise SceneError("camera target: must differ from camera eye")
        up_unit = validate.direction(self.up, "camera up")
        right = np.cross(forward, up_unit)
        if np.linalg.norm(right) < PARALLEL:
            raise SceneError(f"camera up: must not be parallel to the view direction (target - eye), got "
                             f"{validate.show(up)} along {validate.show(forward.tolist())}")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        #: (3, 3) rows are the camera axes (right, down, forward) in world coordinates.
        self.rotation = np.stack([right, down, forward])
        #: focal length in pixels: image x = cx + focal * X / Z.
        self.focal = 0.5 * self.size[0] / np.tan(np.radians(self.fov) / 2)

    @property
    def width(self) -> int:
        return self.size[0]

    @property
    def height(self) -> int:
        return self.size[1]

    def moved(self, offset) -> "Camera":
        """The same camera moved by ``offset`` (3,)."""
        return Camera(self.eye + offset, self.target + offset, self.up, self.fov, self.size, self.near)

    def with_size(self, size) -> "Camera":
        """The same camera with another image size (same horizontal field of view)."""
        return Camera(self.eye, self.target, self.up, self.fov, size, self.near)

    def clip_distance(self, points) -> float:
        """The distance from the eye of the plane that camera-space triangles ``points``
        (T, 3, 3) are clipped at: ``near``, or, when larger, ``NEAR_FLOOR`` times the largest
        camera-space coordinate of the triangles that cross it."""
        z = points[..., 2]
        if z.size == 0 or z.min() >= self.near:
            return self.near
        cut = z.min(axis=1) < self.near
        return max(self.near, NEAR_FLOOR * float(np.abs(points[cut]).max(initial=0.0)))

    def to_camera(self, points) -> np.ndarray:
        """World points (..., 3) to camera space (right, down, forward)."""
        return apply(self.rotation, np.asarray(points, dtype=np.float64) - self.eye)

    def project(self, points) -> np.ndarray:
        """World points (..., 3) to image coordinates (..., 2) in pixels (x right, y down).

        Only meaningful for points in front of the eye (camera z > 0).
        """
        p = self.to_camera(points)
        return self.camera_to_image(p)

    def camera_to_image(self, p) -> np.ndarray:
        """Camera-space points (..., 3) to image coordinates (..., 2)."""
        x = 0.5 * self.width + self.focal * p[..., 0] / p[..., 2]
        y = 0.5 * self.height + self.focal * p[..., 1] / p[..., 2]
        return np.stack([x, y], axis=-1)

    def pixel_directions(self, x, y) -> np.ndarray:
        """Camera-space ray directions (..., 3) with z = 1 through image points (x, y)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        dx = (x - 0.5 * self.width) / self.focal
        dy = (y - 0.5 * self.height) / self.focal
        return np.stack(np.broadcast_arrays(dx, dy, np.ones_like(dx)), axis=-1)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit world-space ray directions (H, W, 3) through every pixel centre, and the origin."""
        ys, xs = np.mgrid[0:self.height, 0:self.width] + 0.5
        d = apply(self.rotation.T, self.pixel_directions(xs, ys))
        return d / np.linalg.norm(d, axis=-1, keepdims=True), self.eye.copy()

    def __repr__(self):
        return (f"Camera(eye={self.eye.tolist()}, target={self.target.tolist()}, up={self.up.tolist()}, "
                f"fov={self.fov}, size={list(self.size)})")
