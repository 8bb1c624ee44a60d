"""``shadows="map"``: shadow maps, the hidden-surface calculation repeated from each light.

The notes find shadows by repeating the hidden-surface calculation with the light source
as the viewpoint: the surfaces it sees are lit, the ones hidden from it are in shadow.
Here that calculation is the project's own Z-buffer
(:func:`raster.hsr.zbuffer.depth_keys`) on the triangles of the same object-space
stage as the camera's (:func:`raster.geometry.prepare`, back faces, near-plane clipping,
projection), kept as a depth map: the depth of the nearest surface at every texel
centre. A visible point is in shadow when it lies farther from the light than the map's
depth at its texel, by more than a bias.

Views, for each light sample (``LightSamples.origin``; the light is never asked its type):

* a light whose :meth:`raster.lights.Light.shadow_frustum` gives a view: one perspective
  map with that view's field and direction from each sample's origin;
* any other sample with an origin (a point light's one): a cube of six 90-degree
  perspective maps around it. The outer ``k // 2 + 1`` texels on every side of a face
  (``k`` the filter's width) lie beyond its 90 degrees, so a point is looked up in the
  face of its dominant axis and all its taps lie in that face: a seam needs no
  neighbouring face. A face is drawn when a point first needs it;
* of a perspective map (a cube face, a spotlight's frustum) only the window is drawn that
  the taps of the render's visible points reach (texel for texel what the whole map holds
  there), widened should another point ask;
* a sample at infinity (origin None): an orthographic map along the light's direction,
  fitted to the triangles the camera sees (an occluder of a visible point projects
  inside their extent). The Z-buffer interpolates ``1/z`` linearly over the image,
  which is exact in a perspective view; in an orthographic one the depth ``d`` along the
  light is itself linear over the image. So the map gives the Z-buffer ``z' = 1/(D - d)``
  at the vertices, with ``D`` beyond the scene's farthest point: ``1/z' = D - d`` is
  linear over the image exactly, ``z'`` grows with ``d`` (the nearest surface still wins)
  and the map keeps ``d = D - 1/z'``. Its triangles get the same back-face rule, with the
  light's direction for ``V``, and need no near plane.

Stored depths are float64; the Z-buffer's keys round them by less than 1e-10 relative
for up to a million triangles, and the points are projected in their own float type
(float32 in shading: 6e-8 relative), both far below a bias of a texel.

Which surfaces occlude: every object, through the same preparation as for the camera,
closed meshes one-sided (the light sees their front faces) and open surfaces two-sided.
That is the notes' test itself, and it is enough: a segment from the light that crosses
a closed object enters it through a face turned towards the light. Back faces instead
(the second-depth idea) would spare lit closed surfaces the comparison with themselves,
but not open ones (floors, walls), and would move every stored depth to where the light
leaves an object, nearer the surface behind it: more peter-panning where objects touch.
Transparent materials (k_t > 0) occlude like opaque ones, with a
:class:`TransparentOccluderWarning` and ``stats["shadow_map_transparent"]`` counting them:
a map keeps one depth per texel, not the product of k_t along the ray.

The depth test at a point P: with ``w`` the size of a texel at P (world units: camera z
over the focal length in a perspective map, constant in an orthographic one) and
``theta`` the angle between P's geometric normal (the plane the map's depths come from)
and the direction to the light, P is
blocked at a tap whose stored depth is nearer than P's by more than

    bias = w (map_bias + map_slope_bias (1 + r) tan(theta)),    tan(theta) <= MAX_SLOPE.

The map holds depths at texel centres, and a plane tilted by ``theta`` changes depth by
``w tan(theta)`` per texel: a point that reads its own surface part of a texel away needs
the slope term, and the taps of a filter of radius ``r = (k - 1) / 2`` texels read it
``r`` texels further. The constant covers where the neighbouring texel sees another
surface: the next facet of a curved surface, the wall at a concave corner. Too little bias
shows as acne (false shadow on lit surfaces), too much as peter-panning (shadows pulled
away from where occluders touch). Percentage-closer filtering (``map_filter = k``): the
``k x k`` texels whose centres are nearest P are tested, and the blocked fraction is the
share of them in shadow. ``stats``: ``shadow_maps`` and ``shadow_map_texels`` drawn,
``shadow_map_biased`` (taps the bias decided, over every test made: the stored depth
nearer than the point, but by no more than the bias, so lit only because of it: acne
without it, or where it is too large the lost shadow of peter-panning),
``shadow_map_transparent``.

Points whose shading normal faces away from the light (N.L <= 0, the normal the shading
mode lights with) are not marked: the model leaves them unlit anyway. Points outside a
map (beyond a frustum) or nearer the light than its near plane are not blocked.
"""

from __future__ import annotations

import warnings
from functools import cached_property

import numpy as np

from .. import validate
from ..arrays import apply
from ..camera import Camera
from ..geometry import prepare
from ..hsr.zbuffer import depth_keys
from ..surface import blocks

#: The largest tan(theta) of the slope term (theta about 84 degrees); points whose geometric
#: normal faces away from the light get it too.
MAX_SLOPE = 10.0
#: Near plane of the light's perspective views, relative to the scene's bounding-box diagonal.
NEAR = 1e-5
#: Cube faces: (view axis, up).
CUBE = (((1, 0, 0), (0, 1, 0)), ((-1, 0, 0), (0, 1, 0)), ((0, 1, 0), (0, 0, 1)), ((0, -1, 0), (0, 0, 1)),
        ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))


class TransparentOccluderWarning(UserWarning):
    """Shadow maps of a scene with transparent materials: they occlude like opaque ones."""


class ShadowMap:
    """Depth maps from each light sample, compared with a bias and optionally filtered."""

    name = "map"
    options = {
        "map_resolution": "texels along a side of each map (a cube face, a light's frustum, the "
                          "longer side of an orthographic map), a few of them a margin for the filter; "
                          "default 1024",
        "map_bias": "constant depth bias, in texels at the point; default 1",
        "map_slope_bias": "slope-scaled depth bias, in texels per unit tan(theta) (theta between the "
                          "geometric normal and the light), times 1 + the filter's radius; default 1.5",
        "map_filter": "percentage-closer filtering over k x k texels (1: the nearest texel only); "
                      "the blocked fraction is the share of them in shadow; default 1",
    }
    none = False

    def __init__(self, scene, geometry, fragments, map_resolution=1024, map_bias=1.0, map_slope_bias=1.5,
                 map_filter=1):
        self.filter = validate.number(map_filter, "render map_filter", low=1, high=15, integer=True)
        #: texels on each side of a map beyond the view it must cover (the filter's reach)
        self.margin = self.filter // 2 + 1
        self.resolution = validate.number(map_resolution, "render map_resolution", low=2 * self.margin + 1,
                                          high=1 << 14, integer=True)
        self.bias = validate.number(map_bias, "render map_bias", low=0)
        self.slope_bias = validate.number(map_slope_bias, "render map_slope_bias", low=0)
        self.scene, self.geometry, self.fragments = scene, geometry, fragments
        #: (G, 3) float32 geometric normals of the source triangles, on the side the camera sees.
        self.seen_normal = (geometry.face_normal * np.where(geometry.backfacing, -1.0, 1.0)[:, None]).astype(np.float32)
        world = scene.triangles.world.reshape(-1, 3)
        self.diagonal = max(float(np.linalg.norm(world.max(axis=0) - world.min(axis=0))), 1e-300)
        self.frustums = [light.shadow_frustum() for light in scene.lights]
        self._views = {}
        self._maps = []
        self.biased_taps = 0
        transparent = [o.name for o in scene.objects if o.material.kt > 0]
        self.transparent = len(transparent)
        if transparent:
            listed = ", ".join(repr(n) for n in transparent[:3]) + (" ..." if len(transparent) > 3 else "")
            warnings.warn(f"transparent materials (k_t > 0) of {listed} occlude as opaque ones",
                          TransparentOccluderWarning, stacklevel=3)

    @cached_property
    def all_points(self) -> np.ndarray:
        """(n, 3) float32 every point a map may be asked about: the fragments' sample points
        and the pixel centres', as the shading stage computes them (the maps' windows)."""
        sets = [self.fragments] + ([self.fragments.centres] if self.fragments.centres is not self.fragments else [])
        return np.concatenate([pts.position for f in sets for _, pts in blocks(self.geometry, f)] or
                              [np.empty((0, 3), dtype=np.float32)])

    @property
    def stats(self) -> dict:
        """Maps drawn, their texels, the taps the bias decided and the transparent objects
        that occluded as opaque."""
        drawn = [m.drawn for m in self._maps if m.drawn is not None]
        return {"shadow_maps": len(drawn), "shadow_map_texels": sum(d.width * d.height for d in drawn),
                "shadow_map_biased": self.biased_taps, "shadow_map_transparent": self.transparent}

    def blocked(self, light_index, samples, points, normal):
        facing = np.einsum("snj,nj->sn", samples.direction, normal) > 0
        cos = np.einsum("snj,nj->sn", samples.direction, self.seen_normal[points.source])
        with np.errstate(divide="ignore", invalid="ignore"):
            tan = np.where(cos > 0, np.sqrt(np.maximum(1 - cos * cos, 0)) / cos, MAX_SLOPE)
        texels = self.bias + self.slope_bias * (1 + (self.filter - 1) / 2) * np.minimum(tan, MAX_SLOPE)
        out = np.zeros(facing.shape, dtype=np.float32)
        for s in range(samples.count):
            for view, rows in self._groups(light_index, samples, s, np.flatnonzero(facing[s])):
                out[s, rows] = view.blocked(points.position[rows], texels[s, rows])
        return out

    def _groups(self, light_index, samples, s, rows):
        """(view, rows) for sample ``s`` at points ``rows``: the points grouped by the sample's origin."""
        if len(rows) == 0:
            return []
        if samples.origin is None:
            travel = -np.asarray(samples.direction[s, 0], dtype=np.float64)
            return [(self._view(light_index, travel / np.linalg.norm(travel), at_infinity=True), rows)]
        origin = np.asarray(samples.origin[s], dtype=np.float64)
        if len(origin) == 1:
            return [(self._view(light_index, origin[0]), rows)]
        unique, inverse = np.unique(origin[rows], axis=0, return_inverse=True)
        return [(self._view(light_index, o), rows[inverse.ravel() == k]) for k, o in enumerate(unique)]

    def _view(self, light_index, where, at_infinity=False):
        """The map(s) of light ``light_index`` from origin ``where`` (or along ``where`` at infinity), made once."""
        key = (light_index, at_infinity, where.tobytes())
        if key not in self._views:
            frustum = self.frustums[light_index]
            objects = self.scene.occluders(light_index)
            if at_infinity:
                view = _Orthographic(self, where, objects)
            elif frustum is not None:
                forward = np.asarray(frustum["target"], dtype=np.float64) - np.asarray(frustum["eye"], dtype=np.float64)
                view = _Perspective(self, self._camera(where, forward, frustum["up"], frustum["fov"]), objects,
                                    self.all_points)
            else:
                view = _Cube(self, where, objects)
            self._views[key] = view
        return self._views[key]

    def _camera(self, eye, forward, up, fov) -> Camera:
        """A light's square view from ``eye``: ``fov`` over all but ``margin`` texels on each side."""
        res = self.resolution
        widened = 2 * np.degrees(np.arctan(np.tan(np.radians(fov) / 2) * res / (res - 2 * self.margin)))
        return Camera(eye, eye + forward, up, widened, (res, res), near=NEAR * self.diagonal)

    def _test(self, depth_map, u, v, depth, bias, valid):
        """Blocked fraction (n,) of k x k taps around image points (u, v) (finite) of a depth map
        (``depth_at(rows, columns)``), for points at ``depth`` with ``bias`` (world units), where ``valid``."""
        k = self.filter
        height, width = depth_map.height, depth_map.width
        x0 = np.floor(u - (k - 1) / 2).astype(np.int64)
        y0 = np.floor(v - (k - 1) / 2).astype(np.int64)
        limit = depth - bias
        count = np.zeros(len(u), dtype=np.int64)
        for dy in range(k):
            y = y0 + dy
            rows_in = valid & (y >= 0) & (y < height)
            for dx in range(k):
                x = x0 + dx
                inside = rows_in & (x >= 0) & (x < width)
                stored = depth_map.depth_at(np.where(inside, y, 0), np.where(inside, x, 0))
                count += inside & (stored < limit)
                self.biased_taps += int(np.count_nonzero(inside & (stored < depth) & (stored >= limit)))
        return count / (k * k)


class _DepthMap:
    """One depth map: ``project`` puts points in it; ``depth`` (its ``depth_at(rows, columns)``
    gives float64 depths, inf where none) is drawn on first use."""

    def __init__(self, owner):
        self.owner, self.drawn = owner, None
        owner._maps.append(self)

    @property
    def depth(self) -> np.ndarray:
        if self.drawn is None:
            self.drawn = self.draw()
        return self.drawn

    def blocked(self, points, texels):
        """Blocked fraction (n,) at world points (n, 3) whose bias is ``texels`` texels."""
        u, v, depth, texel, valid = self.project(points)
        return self.owner._test(self.depth, u, v, depth, texel * texels, valid)


class _Perspective(_DepthMap):
    """A perspective map: camera z of the nearest surface at each texel centre, inf where none.

    Only a window of it is drawn: the texels that the taps of ``hint`` points (n, 3) reach
    (all the points that may ask, so that it is drawn once), widened and drawn again should
    a point outside ask. The Z-buffer draws the window as the whole map would be drawn,
    texel for texel (its triangles shifted by whole texels)."""

    def __init__(self, owner, camera, objects, hint=None):
        super().__init__(owner)
        self.camera, self.objects = camera, objects
        self.window = None                  # (x0, y0, x1, y1) texels drawn, x1 and y1 excluded
        self.hint = None if hint is None or len(hint) == 0 else self._reach(*self.project(hint))

    @property
    def depth(self):
        return self.drawn

    def blocked(self, points, texels):
        u, v, depth, texel, valid = self.project(points)
        need = self._reach(u, v, depth, texel, valid)
        if need is None:
            return np.zeros(len(points))
        if self.window is None or not _inside(need, self.window):
            self.window = _union(need, self.hint, self.window)
            self.drawn = self.draw()
        x0, y0 = self.window[:2]
        return self.owner._test(self.drawn, u - x0, v - y0, depth, texel * texels, valid)

    def _reach(self, u, v, depth, texel, valid):
        """The texels (x0, y0, x1, y1) that the filter's taps around the valid (u, v) reach, in
        the map; None where none does."""
        k, res = self.owner.filter, self.camera.width
        u, v = u[valid], v[valid]
        if len(u) == 0:
            return None
        low = np.floor(np.array([u.min(), v.min()]) - (k - 1) / 2)
        high = np.floor(np.array([u.max(), v.max()]) - (k - 1) / 2) + k
        x0, y0 = np.clip(low, 0, res).astype(int)
        x1, y1 = np.clip(high, 0, res).astype(int)
        return None if x0 >= x1 or y0 >= y1 else (x0, y0, x1, y1)

    def draw(self):
        cam, (x0, y0, x1, y1) = self.camera, self.window
        geometry = prepare(self.owner.scene, cam, objects=self.objects)
        x, y = geometry.xy[..., 0], geometry.xy[..., 1]
        # the triangles whose bounds reach the window (the others cover none of its texel centres)
        near = (x.max(axis=1) > x0) & (x.min(axis=1) < x1) & (y.max(axis=1) > y0) & (y.min(axis=1) < y1)
        xy = geometry.xy[near] - (x0, y0)
        return depth_keys(xy, geometry.depth[near], x1 - x0, y1 - y0)

    def project(self, points):
        """Map coordinates (u, v), camera z, the texel size there (world units) and whether the
        point lies beyond the near plane, for points (n, 3), in their float type."""
        cam, dtype = self.camera, points.dtype
        offset = [points[:, j] - dtype.type(cam.eye[j]) for j in range(3)]
        # camera coordinates: a cube face's rotation is a signed permutation, so skip its zeros
        c = []
        for row in cam.rotation:
            terms = [(offset[j], dtype.type(r)) for j, r in enumerate(row) if r != 0]
            value = terms[0][0] * terms[0][1]
            for term, r in terms[1:]:
                value += term * r
            c.append(value)
        z = c[2]
        valid = z > cam.near
        scale = dtype.type(cam.focal) / np.where(valid, z, 1)
        u = c[0] * scale
        u += dtype.type(0.5 * cam.width)
        v = c[1] * scale
        v += dtype.type(0.5 * cam.height)
        return u, v, z, z / dtype.type(cam.focal), valid


def _inside(inner, outer) -> bool:
    return outer[0] <= inner[0] and outer[1] <= inner[1] and inner[2] <= outer[2] and inner[3] <= outer[3]


def _union(*windows):
    given = [w for w in windows if w is not None]
    return (min(w[0] for w in given), min(w[1] for w in given), max(w[2] for w in given), max(w[3] for w in given))


class _Cube:
    """Six perspective maps of 90 degrees (and a margin) around ``origin``, one per axis direction."""

    def __init__(self, owner, origin, objects):
        self.origin = origin
        hint = owner.all_points
        face = self._faces_of(hint)
        order = np.argsort(face, kind="stable")
        ends = np.cumsum(np.bincount(face, minlength=6))
        self.faces = [_Perspective(owner, owner._camera(origin, np.array(axis, float), up, 90.0), objects,
                                   hint[order[(ends[f - 1] if f else 0):ends[f]]]) for f, (axis, up) in enumerate(CUBE)]

    def _faces_of(self, points) -> np.ndarray:
        """(n,) int8 the face of each point: that of its dominant axis from the origin."""
        x, y, z = (points[:, k] - points.dtype.type(self.origin[k]) for k in range(3))
        ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
        along_x, along_y = (ax >= ay) & (ax >= az), (ay > ax) & (ay >= az)
        return np.where(along_x, x < 0, np.where(along_y, 2 + (y < 0), 4 + (z < 0))).astype(np.int8)

    def blocked(self, points, texels):
        face = self._faces_of(points)
        order = np.argsort(face, kind="stable")            # the points face by face
        ends = np.cumsum(np.bincount(face, minlength=6))
        points, texels = points[order], texels[order]
        by_face = np.empty(len(points))
        for f in np.flatnonzero(np.diff(ends, prepend=0)):
            part = slice(ends[f - 1] if f else 0, ends[f])
            by_face[part] = self.faces[f].blocked(points[part], texels[part])
        out = np.empty(len(points))
        out[order] = by_face
        return out


class _Orthographic(_DepthMap):
    """An orthographic map along ``travel`` (unit, the way the light goes), fitted to the triangles
    the camera sees: depth ``d`` along ``travel`` of the nearest surface per texel, inf where none."""

    def __init__(self, owner, travel, objects):
        super().__init__(owner)
        self.objects = objects
        #: rows: the map's x, y axes and the light's direction (a look-at frame).
        self.frame = Camera((0, 0, 0), travel, np.eye(3)[np.argmin(np.abs(travel))]).rotation
        geometry, fragments = owner.geometry, owner.fragments
        used = np.zeros(len(geometry), dtype=bool)
        used[fragments.triangle] = True
        used[fragments.centres.triangle] = True
        seen = apply(self.frame, geometry.view.eye + apply(geometry.view.rotation.T, geometry.camera[used]).reshape(-1, 3))
        self.low = seen[:, :2].min(axis=0)
        extent = seen[:, :2].max(axis=0) - self.low
        inner = owner.resolution - 2 * owner.margin
        self.scale = inner / max(float(extent.max()), 1e-12 * owner.diagonal)
        width, height = np.minimum(np.ceil(extent * self.scale), inner).astype(int) + 2 * owner.margin
        self.shape = (int(height), int(width))
        self.far = float((owner.scene.triangles.world.reshape(-1, 3) @ self.frame[2]).max()) + owner.diagonal

    def draw(self):
        tri = self.owner.scene.triangles
        v_dot_n = tri.cross @ self.frame[2]
        keep = np.any(tri.cross != 0, axis=1) & (v_dot_n != 0) & ((v_dot_n < 0) | tri.two_sided)
        keep &= self.objects[tri.object]
        c = apply(self.frame, tri.world[keep])
        xy = (c[..., :2] - self.low) * self.scale + self.owner.margin
        return _AlongLight(depth_keys(xy, 1.0 / (self.far - c[..., 2]), self.shape[1], self.shape[0]), self.far)

    def project(self, points):
        c = apply(self.frame, points)
        u, v = ((c[:, :2] - self.low) * self.scale + self.owner.margin).T
        return u, v, c[:, 2], np.full(len(c), 1.0 / self.scale), np.ones(len(c), dtype=bool)


class _AlongLight:
    """An orthographic map's depths ``d = D - 1/z'`` from the Z-buffer's keys of ``z'``."""

    def __init__(self, keys, far):
        self.keys, self.far = keys, far
        self.width, self.height = keys.width, keys.height

    def depth_at(self, rows, columns) -> np.ndarray:
        z = self.keys.depth_at(rows, columns)
        with np.errstate(divide="ignore"):
            return np.where(np.isinf(z), np.inf, self.far - 1.0 / z)
