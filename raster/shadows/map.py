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
* any other sample with an origin (a point light's one, an area light's): where the
  render's visible points, and their taps, all lie in one 90-degree view from the origin
  towards their centroid (``map_fit``, the default), that one perspective map: a cube face
  turned to face them, at the cube's texel density, with one preparation and one window
  instead of up to six (points other than the render's are looked up in a cube);
* else a cube of six 90-degree perspective maps around it. The outer ``k // 2 + 1``
  texels on every side of a face (``k`` the filter's width) lie beyond its 90 degrees, so
  a point is looked up in the face of its dominant axis and all its taps lie in that face:
  a seam needs no neighbouring face. A face's rotation is a signed permutation, so the
  points of every face are placed in their faces together. A face is drawn when a point
  first needs it;
* of a perspective map (a cube face, a spotlight's frustum) only the window is drawn that
  the taps of the render's visible points reach (texel for texel what the whole map holds
  there), widened should another point ask; objects whose bounding sphere lies beyond the
  window's sides are left out of its preparation;
* a sample at infinity (origin None): an orthographic map along the light's direction,
  fitted to the triangles the camera sees (an occluder of a visible point projects
  inside their extent). The Z-buffer interpolates ``1/z`` linearly over the image,
  which is exact in a perspective view; in an orthographic one the depth ``d`` along the
  light is itself linear over the image. So the map gives the Z-buffer ``z' = 1/(D - d)``
  at the vertices, with ``D`` beyond the scene's farthest point: ``1/z' = D - d`` is
  linear over the image exactly, ``z'`` grows with ``d`` (the nearest surface still wins)
  and the map keeps ``d = D - 1/z'``. Its triangles get the same back-face rule, with the
  light's direction for ``V``, and need no near plane.

The drawn windows of a view's maps are kept together as one array of float64 depths, so
that a block of points is tested against all of them at once; the render's visible points
are placed in a view once, when its windows are fixed, and a block of them is then looked
up where it was placed (within ``PLACEMENT_BYTES`` per render; beyond, at each look-up).
A light of several samples, each with one origin (an area light), is tabled instead: at its
first look-up every point is tested sample by sample, each sample's maps drawn, the
blocked taps and those the bias decided kept per point and sample (two bytes) and the
maps let go, so that one sample's maps are kept at a time, not every sample's; the
look-ups read the table and mask the points that do not face the light.
The Z-buffer's keys round the depths by less than 1e-10 relative for up to a million
triangles, and the points are projected in their own float type (float32 in shading:
6e-8 relative), both far below a bias of a texel. Points and light samples come relative
to the scene's ``frame`` (:attr:`raster.geometry.SourceTriangles.frame`), so that float32
keeps that precision far from the world's origin; the maps' cameras are placed in the
world (the frame added back in float64).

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
mode lights with) are not marked: the model leaves them unlit anyway. Points of a closed
object whose shading normal faces the light but whose geometric normal does not (the band
past the terminator of a smooth surface) are blocked without a look-up: the light's own
back-face test hides their face (a segment from the light reaches them from inside the
object), and the map, drawn without that face, holds whatever lies behind it. Points
outside a map (beyond a frustum) or nearer the light than its near plane are not blocked.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import budget, validate
from ..arrays import apply, dot, take_columns
from ..camera import Camera
from ..geometry import prepare
from ..hsr.zbuffer import depth_keys
from ..surface import block_rows, positions

#: The largest tan(theta) of the slope term (theta about 89.4 degrees: a floor lit from just
#: above it needs that much); points whose geometric normal faces away from the light get it too.
MAX_SLOPE = 100.0
#: The largest depth biases, in texels (far beyond any depth a map holds; float32 keeps them).
MAX_BIAS = 1e6
#: Near plane of the light's perspective views, relative to the scene's bounding-box diagonal.
NEAR = 1e-5
#: Bytes per texel of a window being drawn (the depth keys, their decoded copy, its place
#: among the view's windows), and per texel of a window drawn and kept (measured: 19).
TEXEL, KEPT_TEXEL = 24, 16
#: Bytes a render keeps for the views' placements of the visible points (about 18 per point and view).
PLACEMENT_BYTES = 1 << 26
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
        "map_bias": "constant depth bias, in texels at the point (at most MAX_BIAS, 1e6); default 1",
        "map_slope_bias": "slope-scaled depth bias, in texels per unit tan(theta) (theta between the "
                          "geometric normal and the light), times 1 + the filter's radius; default 1.5",
        "map_filter": "percentage-closer filtering over k x k texels (1: the nearest texel only); "
                      "the blocked fraction is the share of them in shadow; default 1",
        "map_fit": "True: a light sample that shines every way (a point light's, an area light's) whose "
                   "visible points, and their taps, all lie in one 90-degree view towards their centroid is "
                   "mapped by that view (a cube face turned to face them) instead of a cube of six; False: "
                   "always a cube; default True",
    }
    none = False

    def __init__(self, scene, geometry, fragments, memory_budget=None, map_resolution=1024, map_bias=1.0,
                 map_slope_bias=1.5, map_filter=1, map_fit=True):
        self.filter = validate.number(map_filter, "render map_filter", low=1, high=15, integer=True)
        #: texels on each side of a map beyond the view it must cover (the filter's reach)
        self.margin = self.filter // 2 + 1
        self.resolution = validate.number(map_resolution, "render map_resolution", low=2 * self.margin + 1,
                                          high=1 << 14, integer=True)
        self.bias = validate.number(map_bias, "render map_bias", low=0, high=MAX_BIAS)
        self.slope_bias = validate.number(map_slope_bias, "render map_slope_bias", low=0, high=MAX_BIAS)
        self.fit = validate.boolean(map_fit, "render map_fit")
        self.scene, self.geometry, self.fragments = scene, geometry, fragments
        #: what the points and light samples asked about are relative to (``SourceTriangles.frame``)
        self.frame = geometry.triangles.frame
        self.memory_budget = memory_budget
        #: (3, G) float32 geometric normals of the source triangles, on the side the camera sees.
        seen = geometry.face_normal * np.where(geometry.backfacing, -1.0, 1.0)[:, None]
        self.seen_normal = np.ascontiguousarray(seen.T, dtype=np.float32)
        #: (G,) bool: the source triangle is of a closed object (one-sided)
        self.closed = ~geometry.triangles.two_sided
        self.diagonal = max(scene.triangles.diagonal, 1e-300)
        self.frustums = [light.shadow_frustum() for light in scene.lights]
        self._views = {}
        self._maps = []
        #: per light of several samples: (S, n) uint8 blocked and biased taps of ``all_points``
        self._tables = {}
        #: bytes left for the views' placements of ``all_points`` (beyond: placed at each look-up)
        self.room = PLACEMENT_BYTES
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
        parts = [positions(self.geometry, f) for f in self._hint_sets]
        return parts[0] if len(parts) == 1 else np.concatenate([p.T for p in parts], axis=1).T

    @property
    def _hint_sets(self) -> list:
        """The fragments whose points ``all_points`` holds, in its order: the fragments, then
        the pixel centres' where they are others."""
        centres = self.fragments.centres
        return [self.fragments] + ([centres] if centres is not self.fragments else [])

    @property
    def stats(self) -> dict:
        """Maps drawn, their texels, the taps the bias decided and the transparent objects
        that occluded as opaque."""
        drawn = [m.texels for m in self._maps if m.texels]
        return {"shadow_maps": len(drawn), "shadow_map_texels": sum(drawn),
                "shadow_map_biased": self.biased_taps, "shadow_map_transparent": self.transparent}

    def blocked(self, light_index, samples, points, normal):
        hint_rows = self._rows(points)
        if hint_rows is not None and samples.count > 1 and samples.origin is not None:
            if light_index not in self._tables:
                self._tables[light_index] = self._table(light_index)
            if self._tables[light_index] is not None:
                return self._tabled(self._tables[light_index], samples, hint_rows, normal)
        seen, closed = take_columns(self.seen_normal, points.source), np.take(self.closed, points.source)
        position = points.position
        out = np.empty((samples.count, len(points)), dtype=np.float32)
        for s in range(samples.count):
            direction = samples.direction[s]
            facing = dot(direction, normal) > 0
            texels, hidden = self._bias_texels(direction, seen, closed)
            hidden &= facing
            tested = facing & ~hidden
            for view, rows in self._groups(light_index, samples, s, fit=hint_rows is not None):
                if rows is None:
                    out[s] = self._fraction(*view.counts(position, texels, tested, hint_rows))
                else:
                    out[s, rows] = self._fraction(*view.counts(position[rows], texels[rows], tested[rows]))
            np.copyto(out[s], 1, where=hidden)
        return out

    def _bias_texels(self, direction, seen, closed):
        """The bias in texels (n,) of points whose geometric normals are ``seen`` (3, n), towards
        the light along ``direction`` (n, 3), and (n,) whether the light's back-face test hides
        the point's face: on a ``closed`` (n,) object, the normal faces away from the light."""
        cos = direction[:, 0] * seen[0]
        cos += direction[:, 1] * seen[1]
        cos += direction[:, 2] * seen[2]
        away = ~(cos > 0)
        tan = np.maximum(1 - cos * cos, 0)
        np.sqrt(tan, out=tan)
        with np.errstate(over="ignore"):                        # clamped below
            tan /= np.maximum(cos, np.finfo(cos.dtype).tiny)
        np.copyto(tan, MAX_SLOPE, where=away)                   # facing away: MAX_SLOPE
        np.minimum(tan, MAX_SLOPE, out=tan)
        tan *= self.slope_bias * (1 + (self.filter - 1) / 2)
        tan += self.bias
        return tan, away & closed

    def _fraction(self, count, biased):
        """The blocked fraction of points with ``count`` of their k x k taps blocked (and ``biased``
        taps the bias decided, counted in the statistics)."""
        self.biased_taps += int(biased.sum())
        return count / (self.filter * self.filter)

    def _tabled(self, table, samples, rows, normal):
        """Blocked fractions (S, n) of the ``all_points`` rows ``rows`` under a light of several
        samples, read from its ``table`` (:meth:`_table`)."""
        counts, biased = table
        out = np.empty((samples.count, rows.stop - rows.start), dtype=np.float32)
        for s in range(samples.count):
            facing = dot(samples.direction[s], normal) > 0
            out[s] = self._fraction(np.where(facing, counts[s, rows], 0), np.where(facing, biased[s, rows], 0))
        return out

    def _table(self, light_index):
        """(S, n) uint8 blocked taps and taps the bias decided, at every point of ``all_points`` that
        lies in a map, for each sample of light ``light_index`` (points facing the light or not:
        the look-up masks them; points of closed objects whose geometric normal faces away from
        the sample have every tap blocked, untested). The biases first, from the light's own
        samples; then sample by sample, its maps drawn, every point tested and the maps let go:
        one sample's maps are kept at a time, not every sample's. None for a light whose
        samples' origins differ from point to point (its points are grouped by origin at each
        look-up instead)."""
        hint, light = self.all_points, self.scene.lights[light_index]
        sources = self._hint_sources()
        seen, closed = take_columns(self.seen_normal, sources), np.take(self.closed, sources)
        texels, tested, origins = None, None, None
        for rows in block_rows(len(hint)):
            samples = light.samples(hint[rows], self.frame)
            if samples.origin.shape[1] != 1 and np.ptp(samples.origin, axis=1).any():
                return None
            if texels is None:
                texels, origins = np.empty((samples.count, len(hint)), dtype=np.float32), samples.origin[:, 0]
                tested = np.empty(texels.shape, dtype=bool)
            for s in range(samples.count):
                texels[s, rows], hidden = self._bias_texels(samples.direction[s], seen[:, rows], closed[rows])
                tested[s, rows] = ~hidden
        counts = np.zeros((len(origins), len(hint)), dtype=np.uint8)
        biased = np.zeros_like(counts)
        for s, origin in enumerate(origins):
            view = self._view(light_index, np.asarray(origin, dtype=np.float64))
            for rows in block_rows(len(hint)):
                counts[s, rows], biased[s, rows] = view.counts(hint[rows], texels[s, rows], tested[s, rows], rows)
            view.release()
        counts[~tested] = self.filter * self.filter           # hidden from the light: every tap blocked
        return counts, biased

    def _hint_sources(self) -> np.ndarray:
        """The source triangle of every point of ``all_points``."""
        return np.concatenate([np.take(self.geometry.source, f.triangle) for f in self._hint_sets])

    def _groups(self, light_index, samples, s, fit):
        """(view, rows) for sample ``s``: the points grouped by the sample's origin (rows None: all);
        ``fit``: the points are of ``all_points``, so a view fitted to those holds them."""
        if samples.origin is None:
            travel = -np.asarray(samples.direction[s, 0], dtype=np.float64)
            return [(self._view(light_index, travel / np.linalg.norm(travel), at_infinity=True), None)]
        origin = np.asarray(samples.origin[s], dtype=np.float64)
        if len(origin) == 1:
            return [(self._view(light_index, origin[0], fit=fit), None)]
        unique, inverse = np.unique(origin, axis=0, return_inverse=True)
        return [(self._view(light_index, o, fit=fit), np.flatnonzero(inverse.ravel() == k))
                for k, o in enumerate(unique)]

    def _view(self, light_index, where, at_infinity=False, fit=True):
        """The map(s) of light ``light_index`` from origin ``where`` (relative to ``frame``; or
        along ``where`` at infinity), made once: an orthographic map at infinity, the light's
        own frustum if it has one, else (with ``fit`` and ``map_fit``) one view fitted to
        ``all_points`` where it holds them, else a cube."""
        frustum = self.frustums[light_index]
        fit = fit and self.fit and not at_infinity and frustum is None
        key = (light_index, at_infinity, fit, where.tobytes())
        if key not in self._views:
            objects = self.scene.occluders(light_index)
            cube = (light_index, False, False, where.tobytes())
            if at_infinity:
                view = _Along(self, where, objects)
            elif frustum is not None:
                forward = np.asarray(frustum["target"], dtype=np.float64) - np.asarray(frustum["eye"], dtype=np.float64)
                view = _Frustum(self, self._camera(where + self.frame, forward, frustum["up"], frustum["fov"]), objects)
            else:
                view = self._fitted(where, objects) if fit else None
                if view is None:
                    view = self._views[cube] if cube in self._views else _Cube(self, where, objects)
                    self._views[cube] = view
            self._views[key] = view
        return self._views[key]

    def _fitted(self, where, objects):
        """One 90-degree perspective map from ``where`` towards the centroid of ``all_points``
        (a cube face turned to face them, at the cube's texel density), or None where a point
        of them lies outside it or nearer than its near plane: a cube of maps is then needed."""
        hint = self.all_points
        if not len(hint):
            return None
        forward = hint.mean(axis=0, dtype=np.float64) - where
        length = float(np.linalg.norm(forward))
        if not length > 1e-9 * self.diagonal:
            return None
        eye = where + self.frame
        up = np.eye(3)[np.argmin(np.abs(forward))]
        view = _Frustum(self, self._camera(eye, forward / length * _reach(eye), up, 90.0), objects, trial=True)
        return view if view.holds_hint else None

    def _camera(self, eye, forward, up, fov) -> Camera:
        """A light's square view from ``eye``: ``fov`` over all but ``margin`` texels on each side."""
        res = self.resolution
        widened = 2 * np.degrees(np.arctan(np.tan(np.radians(fov) / 2) * res / (res - 2 * self.margin)))
        return Camera(eye, eye + forward, up, widened, (res, res), near=NEAR * self.diagonal)

    def _test(self, flat, first, stride, depth, bias, valid, bounds=None):
        """(n,) of each point's k x k taps at ``flat[first + dy stride + dx]`` (``stride`` the width
        of the point's window), for points at ``depth`` with ``bias`` (world units), where
        ``valid``: how many are blocked (their stored depth nearer than ``depth - bias``) and how
        many the bias decided (nearer than ``depth``, but not by more than the bias). ``bounds``
        (x, y, width, height): the first taps' columns and rows in their windows and the
        windows' sizes, where a point's taps may leave its window (those are not blocked); None
        where every valid point's taps lie in it."""
        k = self.filter
        count = np.zeros(len(first), dtype=np.uint8)            # k * k <= 225 taps
        biased = np.zeros(len(first), dtype=np.uint8)
        if not flat.size:
            return count, biased
        limit = depth - bias
        for dy in range(k):
            rows_in = valid if bounds is None else valid & (bounds[1] + dy >= 0) & (bounds[1] + dy < bounds[3])
            for dx in range(k):
                tap = rows_in if bounds is None else rows_in & (bounds[0] + dx >= 0) & (bounds[0] + dx < bounds[2])
                stored = np.take(flat, first if dy == dx == 0 else first + (dy * stride + dx), mode="clip")
                blocked = tap & (stored < limit)
                count += blocked
                biased += tap & (stored < depth)
        biased -= count
        return count, biased

    def _rows(self, points):
        """The rows of ``all_points`` that ``points`` are (a slice), or None for other points."""
        if points.origin is None:
            return None
        fragments, rows = points.origin
        base = 0
        for hint_set in self._hint_sets:
            if fragments is hint_set:
                return slice(base + rows.start, base + rows.stop)
            base += len(hint_set)
        return None


@dataclass
class _Placed:
    """Points placed in a view once for all: the flat index of each one's first tap, the
    width of its window (``stride``: per point, one int with one map, None for one tap), its
    depth and texel size (world units), whether it is valid, and its map (int8, None with
    one map)."""

    first: np.ndarray
    stride: np.ndarray | int | None
    depth: np.ndarray
    texel: np.ndarray
    valid: np.ndarray
    map: np.ndarray | None

    @property
    def nbytes(self) -> int:
        return sum(f.nbytes for f in (self.first, self.stride, self.depth, self.texel, self.valid, self.map)
                   if isinstance(f, np.ndarray))


class _View:
    """The depth maps of one light sample (a cube's six faces, one frustum, one orthographic
    map) and where points fall in them. The windows of every map are kept as one flat
    float64 array (``flat``; ``table`` (5, maps): each window's offset in it, left column,
    top row, width and height), so that the points of every map are tested together.

    The windows are fixed before any point asks, to the taps of every point that may ask
    (``hint``, the owner's ``all_points``), and widened and drawn again should a point
    outside them ask. The hint's points are placed once (``placed``: where their taps fall
    in ``flat``), so that a block of them is tested without being placed again; each map is
    drawn when a point is first looked up in it."""

    def __init__(self, owner, maps, hint=None, trial=False):
        self.owner, self.maps, self.placed = owner, maps, None
        taps, clipped, lost = [], False, False
        if hint is not None and len(hint):
            for rows in block_rows(len(hint)):              # in blocks: the temporaries stay in cache
                taps.append(self._taps(hint[rows]))
                lost |= not taps[-1][5].all()
                for m, (box, whole) in self._reach(*taps[-1][:3], taps[-1][5]).items():
                    maps[m].widen(box)
                    clipped |= not whole
                if trial and (lost or clipped):
                    break
        #: whether every point of the hint, and each of its taps, lies in a map
        self.holds_hint = not (lost or clipped)
        if trial and not self.holds_hint:
            return                                          # given up: the owner takes another view
        self._lay_out()
        if taps and not clipped:
            self.placed = self._place(taps)

    def locate(self, points):
        """(map, u, v, z, texel, valid): per point (n, 3) the map it is looked up in ((n,)
        int, or None with one map), its map coordinates, depth, texel size (world units) and
        whether it lies beyond the near plane."""
        raise NotImplementedError

    def _taps(self, points):
        """(map, x0, y0, z, texel, valid): the first of each point's k x k taps (map texels)."""
        index, u, v, z, texel, valid = self.locate(points)
        valid &= np.isfinite(u)
        valid &= np.isfinite(v)                            # beyond the float type's range: in no map
        k, invalid = self.owner.filter, ~valid
        corner = []
        for c in (u, v):
            np.copyto(c, 0, where=invalid)
            if k > 1:
                c -= (k - 1) / 2
            corner.append(np.floor(c, out=c).astype(np.int64))
        return index, *corner, z, texel, valid

    def _place(self, taps) -> _Placed | None:
        """The hint's points placed (from their ``taps``, block by block; every valid point's
        taps lie in its window), or None where the owner has no room left for placements."""
        offset, left, top, width, height = self.table
        base = offset - top * width - left                  # the flat index of each map's texel (0, 0)
        first, parts, start = np.empty(sum(len(t[1]) for t in taps), dtype=np.int64), [], 0
        for index, x0, y0, z, texel, valid in taps:
            stride = width[0] if index is None else np.take(width, index)
            into = first[start:start + len(x0)]
            start += len(x0)
            np.multiply(y0, stride, out=into)
            into += x0
            into += base[0] if index is None else np.take(base, index)
            parts.append((None if self.owner.filter == 1 or index is None else stride, z, texel, valid,
                          None if index is None else index.astype(np.int8)))
        fields = [first] + [None if part[0] is None else np.concatenate(part) for part in zip(*parts)]
        size = sum(f.nbytes for f in fields if f is not None)
        if size > self.owner.room:
            return None
        self.owner.room -= size
        if fields[1] is None and self.owner.filter > 1:
            fields[1] = width[0]
        return _Placed(*fields)

    def counts(self, points, texels, facing, rows=None):
        """Blocked taps and taps the bias decided (n,) (see :meth:`ShadowMap._test`) at world points
        (n, 3) whose bias is ``texels`` texels, none where not ``facing`` (None: every point);
        ``rows``: the rows of the hint that the points are, if they are."""
        if self.flat is None:
            self._lay_out()
        if rows is not None and self.placed is not None:
            p = self.placed
            valid = p.valid[rows] if facing is None else p.valid[rows] & facing
            self._draw_asked(None if p.map is None else p.map[rows], valid)
            stride = p.stride[rows] if isinstance(p.stride, np.ndarray) else p.stride
            return self.owner._test(self.flat, p.first[rows], stride, p.depth[rows], p.texel[rows] * texels, valid)
        index, x0, y0, depth, texel, valid = self._taps(points)
        if facing is not None:
            valid &= facing
        (offset, width, height), x, y, inside = self._inside(index, x0, y0)
        if not np.all(inside | ~valid):
            grow = self._reach(index, x0, y0, valid & ~inside, beyond_windows=True)
            for m, (box, _) in grow.items():
                self.maps[m].widen(box)
            if grow:
                self._lay_out()
                self.placed = None
                (offset, width, height), x, y, inside = self._inside(index, x0, y0)
        self._draw_asked(index, valid)
        first = y * width
        first += x
        first += offset
        bounds = None if np.all(inside | ~valid) else (x, y, width, height)
        return self.owner._test(self.flat, first, width, depth, texel * texels, valid, bounds)

    def release(self):
        """Let the drawn maps and the placement go; they are drawn (and points placed) again
        should a point ask."""
        for depth_map in self.maps:
            depth_map.depth = None
        self.flat = None
        if self.placed is not None:
            self.owner.room += self.placed.nbytes
            self.placed = None

    def _draw_asked(self, index, valid):
        """Draw the maps not drawn yet that valid points are looked up in, into their places in ``flat``."""
        pending = [m for m, depth_map in enumerate(self.maps) if depth_map.depth is None and depth_map.window]
        if not pending:
            return
        if index is None:
            asked = pending if valid.any() else []
        else:
            counts = np.bincount(index[valid], minlength=len(self.maps))
            asked = [m for m in pending if counts[m]]
        for m in asked:
            self.maps[m].drawn(self._place_of(m))

    def _inside(self, index, x0, y0):
        """The window (offset, width, height) of each point's map (arrays, or scalars with one
        map), the first taps (x0, y0) relative to it, and (n,) whether all k x k taps lie in it."""
        offset, left, top, width, height = tuple(self.table[:, 0]) if index is None else take_columns(self.table, index)
        k, x, y = self.owner.filter, x0 - left, y0 - top
        return (offset, width, height), x, y, (x >= 0) & (x <= width - k) & (y >= 0) & (y <= height - k)

    def _reach(self, index, x0, y0, valid, beyond_windows=False):
        """{map: ((x0, y0, x1, y1), whole)}: the texels of each map, clipped to it, that the taps
        from (x0, y0) of the valid points reach, and whether all of them lie in the map
        (``beyond_windows``: only the maps where they leave the window)."""
        k, reach = self.owner.filter, {}
        for m, depth_map in enumerate(self.maps):
            rows = valid if index is None else valid & (index == m)
            if not rows.any():
                continue
            width, height = depth_map.size
            xs, ys = (x0, y0) if rows.all() else (x0[rows], y0[rows])
            taps = (int(xs.min()), int(ys.min()), int(xs.max()) + k, int(ys.max()) + k)
            box = tuple(min(max(b, 0), size) for b, size in zip(taps, (width, height, width, height)))
            if box[0] < box[2] and box[1] < box[3] and not (beyond_windows and _inside(box, depth_map.window)):
                reach[m] = (box, box == taps)
        return reach

    def _lay_out(self):
        """``table`` from the maps' windows, each window a place in ``flat``, the drawn ones copied in."""
        windows = [m.window or (0, 0, 0, 0) for m in self.maps]
        widths, heights = [w[2] - w[0] for w in windows], [w[3] - w[1] for w in windows]
        sizes = [w * h for w, h in zip(widths, heights)]
        self.table = np.array([np.cumsum([0] + sizes[:-1]), [w[0] for w in windows], [w[1] for w in windows],
                               widths, heights], dtype=np.int64)
        self.flat = np.empty(sum(sizes))
        for m, depth_map in enumerate(self.maps):
            if depth_map.depth is not None:
                place = self._place_of(m)
                place[...] = depth_map.depth
                depth_map.depth = place

    def _place_of(self, m) -> np.ndarray:
        """Map ``m``'s window's place in ``flat``, (height, width)."""
        offset, _, _, width, height = (int(c) for c in self.table[:, m])
        return self.flat[offset:offset + width * height].reshape(height, width)


class _Map:
    """One depth map of ``size`` (width, height) texels, of which the ``window`` (x0, y0, x1,
    y1; x1 and y1 excluded) is drawn when a point is first looked up in it: ``depth``
    (window height, width) float64, inf where no surface is (its view's place for it); None
    until drawn."""

    def __init__(self, owner, size):
        self.owner, self.size = owner, size
        self.window = self.depth = None
        #: texels of the window when last drawn (0: never drawn)
        self.texels = 0
        owner._maps.append(self)

    def widen(self, box):
        """Take in the texels ``box`` (x0, y0, x1, y1); a map drawn already is drawn again (so
        windows are fixed before drawing)."""
        self.window = box if self.window is None else _union(box, self.window)
        if self.depth is not None:
            self.depth = self._draw_within_budget()

    def drawn(self, out=None) -> bool:
        """Draw the window (into ``out``, its place, if given) if it is not yet; whether it was
        drawn now."""
        if self.depth is not None or self.window is None:
            return False
        self.depth = self._draw_within_budget(out)
        return True

    def _draw_within_budget(self, out=None):
        """``draw(out)`` (a new array if None), refused first if the maps kept so far and this
        window's drawing would need more than the render's memory budget."""
        x0, y0, x1, y1 = self.window
        kept = sum(m.depth.size for m in self.owner._maps if m.depth is not None and m is not self)
        budget.check({f"{kept:,} texels kept": kept * KEPT_TEXEL,
                      f"a {x1 - x0} x {y1 - y0} window": (x1 - x0) * (y1 - y0) * TEXEL},
                     self.owner.memory_budget, f"shadow maps (map_resolution={self.owner.resolution})")
        depth = self.draw(np.empty((y1 - y0, x1 - x0)) if out is None else out)
        self.texels = depth.size
        return depth


class _Perspective(_Map):
    """A perspective map: camera z of the nearest surface at each texel centre. The Z-buffer
    draws its window as the whole map would be drawn, texel for texel (its triangles shifted
    by whole texels)."""

    def __init__(self, owner, camera, objects):
        super().__init__(owner, camera.size)
        self.camera, self.objects = camera, objects
        #: the camera's eye relative to the owner's ``frame``, as the points are
        self.eye = camera.eye - owner.frame

    def draw(self, out):
        cam, (x0, y0, x1, y1) = self.camera, self.window
        geometry = prepare(self.owner.scene, cam, objects=self.objects & self._reaching())
        x, y = geometry.xy[..., 0], geometry.xy[..., 1]
        # the triangles whose bounds reach the window (the others cover none of its texel centres)
        near = (np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2]) > x0) & \
               (np.minimum(np.minimum(x[:, 0], x[:, 1]), x[:, 2]) < x1) & \
               (np.maximum(np.maximum(y[:, 0], y[:, 1]), y[:, 2]) > y0) & \
               (np.minimum(np.minimum(y[:, 0], y[:, 1]), y[:, 2]) < y1)
        xy = geometry.xy[near] - (x0, y0)
        return depth_keys(xy, geometry.depth[near], x1 - x0, y1 - y0).depths(out)

    def _reaching(self) -> np.ndarray:
        """(O,) bool: False for the objects whose bounding sphere lies wholly beyond the near
        plane and beyond one side of the window (by a texel): none of their triangles reaches a
        texel of it. (Objects that reach the near plane are kept: the clipping plane depends on them.)"""
        cam, (x0, y0, x1, y1) = self.camera, self.window
        spheres = self.owner.scene.triangles.object_spheres
        centre, radius = cam.to_camera(spheres[:, :3]), spheres[:, 3]
        f, half_w, half_h = cam.focal, 0.5 * cam.width, 0.5 * cam.height
        # inward normals of the planes through the eye at the window's sides, a texel out
        sides = np.array([[f, 0, half_w - x0 + 1], [-f, 0, x1 + 1 - half_w], [0, f, half_h - y0 + 1],
                          [0, -f, y1 + 1 - half_h]])
        beyond = (centre @ sides.T < -radius[:, None] * np.linalg.norm(sides, axis=1)).any(axis=1)
        reaching = np.ones(len(self.objects), dtype=bool)
        reaching[:len(spheres)] = ~(beyond & (centre[:, 2] - radius >= cam.near))
        return reaching

    def project(self, points):
        """Map coordinates (u, v), camera z, the texel size there (world units) and whether the
        point lies beyond the near plane, for points (n, 3) relative to the owner's ``frame``,
        in their float type."""
        cam, dtype = self.camera, points.dtype
        offset = [points[:, j] - dtype.type(self.eye[j]) for j in range(3)]
        c = []
        for row in cam.rotation:
            terms = [(offset[j], dtype.type(r)) for j, r in enumerate(row) if r != 0]
            value = terms[0][0] * terms[0][1]
            for term, r in terms[1:]:
                value += term * r
            c.append(value)
        return _image(cam, dtype, *c)


def _image(cam, dtype, x, y, z):
    """Map coordinates, z, texel size and validity of camera-space points (x, y, z) of a perspective map."""
    valid = z > cam.near
    with np.errstate(divide="ignore", invalid="ignore"):     # z <= near: not valid, its (u, v) unused
        scale = dtype.type(cam.focal) / z
        u = x * scale
        v = y * scale
    u += dtype.type(0.5 * cam.width)
    v += dtype.type(0.5 * cam.height)
    return u, v, z, z / dtype.type(cam.focal), valid


def _reach(eye) -> float:
    """How far from ``eye`` a light's view puts its target: a power of two at least the eye's
    coordinates, since a unit step would vanish in their rounding far from zero."""
    return float(np.exp2(np.ceil(np.log2(max(1.0, float(np.abs(eye).max()))))))


def _inside(inner, outer) -> bool:
    return outer is not None and outer[0] <= inner[0] and outer[1] <= inner[1] and inner[2] <= outer[2] \
        and inner[3] <= outer[3]


def _union(*windows):
    return (min(w[0] for w in windows), min(w[1] for w in windows), max(w[2] for w in windows),
            max(w[3] for w in windows))


class _Frustum(_View):
    """One perspective map: a light's own frustum (a spotlight's), or one fitted to the
    points (``trial``: given up at the first block of them it does not hold; see
    :meth:`ShadowMap._fitted`)."""

    def __init__(self, owner, camera, objects, trial=False):
        super().__init__(owner, [_Perspective(owner, camera, objects)], owner.all_points, trial)

    def locate(self, points):
        return (None, *self.maps[0].project(points))


class _Cube(_View):
    """Six perspective maps of 90 degrees (and a margin) around ``origin``, one per axis
    direction; a point is looked up in the face of its dominant axis. A face's rotation is a
    signed permutation, so a point's camera coordinates in its face are its own coordinates
    from the origin, reordered and signed (opposite faces read the same axes): every face at once."""

    def __init__(self, owner, origin, objects):
        #: the cube's centre relative to the owner's ``frame``, as the points are
        self.origin = origin
        centre = origin + owner.frame
        reach = _reach(centre)
        faces = [_Perspective(owner, owner._camera(centre, reach * np.array(axis, float), up, 90.0), objects)
                 for axis, up in CUBE]
        rotation = np.array([f.camera.rotation for f in faces])                  # (6, 3, 3)
        assert np.array_equal(np.abs(rotation).sum(axis=2), np.ones((6, 3)))      # one +-1 per row
        #: (6, 3) per face and camera axis: the world axis it reads and its sign
        self.axis, self.sign = np.argmax(np.abs(rotation), axis=2), rotation.sum(axis=2)
        assert np.array_equal(self.axis[0::2], self.axis[1::2])
        super().__init__(owner, faces, owner.all_points)

    def locate(self, points):
        dtype = points.dtype
        d = [points[:, k] - dtype.type(self.origin[k]) for k in range(3)]
        a = [np.abs(c) for c in d]
        along = [(a[0] >= a[1]) & (a[0] >= a[2]), (a[1] > a[0]) & (a[1] >= a[2])]
        along.append(~(along[0] | along[1]))
        negative = (along[0] & (d[0] < 0)) | (along[1] & (d[1] < 0)) | (along[2] & (d[2] < 0))
        face = along[1].view(np.int8) * np.int8(2)
        face += along[2].view(np.int8) * np.int8(4)
        face += negative.view(np.int8)
        face = face.astype(np.intp)
        x, y = (self._camera_axis(k, d, along, face) for k in range(2))
        z = np.maximum(np.maximum(a[0], a[1]), a[2])        # the face's forward axis: the dominant one, signed
        return (face, *_image(self.maps[0].camera, dtype, x, y, z))

    def _camera_axis(self, k, d, along, face):
        """Camera coordinate ``k`` of each point in its face: the world coordinate its face reads, signed."""
        value = d[self.axis[0, k]] * along[0]              # one of the three is the point's
        value += d[self.axis[2, k]] * along[1]
        value += d[self.axis[4, k]] * along[2]
        value *= np.take(self.sign[:, k].astype(value.dtype), face)
        return value


class _Orthographic(_Map):
    """An orthographic map along ``travel`` (unit, the way the light goes), fitted to the triangles
    the camera sees: depth ``d`` along ``travel`` of the nearest surface per texel."""

    def __init__(self, owner, travel, objects):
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
        super().__init__(owner, (int(width), int(height)))
        self.far = float((owner.scene.triangles.world.reshape(-1, 3) @ self.frame[2]).max()) + owner.diagonal
        #: the owner's frame in the map's axes: points are given relative to it
        self.shift = apply(self.frame, owner.frame)

    def draw(self, out):
        """The whole map (its window is all of it, into ``out``): ``d = D - 1/z'`` from the
        Z-buffer's depths z'."""
        tri = self.owner.scene.triangles
        v_dot_n = tri.cross @ self.frame[2]
        keep = np.any(tri.cross != 0, axis=1) & (v_dot_n != 0) & ((v_dot_n < 0) | tri.two_sided)
        keep &= self.objects[tri.object]
        c = apply(self.frame, tri.world[keep])
        xy = (c[..., :2] - self.low) * self.scale + self.owner.margin
        z = depth_keys(xy, 1.0 / (self.far - c[..., 2]), *self.size).depths(out)
        with np.errstate(divide="ignore"):
            np.copyto(z, np.where(np.isinf(z), np.inf, self.far - 1.0 / z))
        return z

    def project(self, points):
        c = apply(self.frame, points)                       # float64, relative to the owner's frame
        c += self.shift
        u, v = ((c[:, :2] - self.low) * self.scale + self.owner.margin).T
        return u, v, c[:, 2], np.full(len(c), 1.0 / self.scale), np.ones(len(c), dtype=bool)


class _Along(_View):
    """A light at infinity: one orthographic map, drawn whole."""

    def __init__(self, owner, travel, objects):
        ortho = _Orthographic(owner, travel, objects)
        ortho.window = (0, 0, *ortho.size)
        super().__init__(owner, [ortho], owner.all_points)

    def locate(self, points):
        return (None, *self.maps[0].project(points))
