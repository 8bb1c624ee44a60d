"""``shadows="volume"``: Crow's shadow volumes, counted along every pixel ray.

The shadow volume of a light position ``L`` (for a light at infinity, of its direction of
travel ``D``) is bounded by invisible shadow polygons: the occluders' edges extruded away
from the light to infinity (a quad ``u, v, v + inf (v - L), u + inf (u - L)``; at
infinity a triangle ``u, v, inf D``) and, as caps, the light-facing polygons themselves.

Edges: each triangle of a closed mesh that faces the light, and each triangle of an open
(two-sided) surface turned to face it, gives its three edges counter-clockwise seen from
the light. Two such triangles traverse a shared edge in opposite directions and cancel,
so what is extruded are the silhouette edges of closed meshes and the boundary (and fold)
edges of open surfaces, each with its integer weight (vertices welded by position per
object). ``silhouettes=False`` extrudes every edge of every such triangle instead, each
polygon's own shadow volume: the same counts at more cost.

Counting (z-pass): the count of a point is the number of volumes that contain the eye (a
ray test from the eye to the light against the same triangles, so that an eye in shadow
counts right) plus, for each shadow polygon its pixel ray crosses between the eye and the
point, the polygon's weight, +1 where the ray enters the volume (the eye on the polygon's
outer side) and -1 where it leaves. The polygons are clipped to the camera's viewing
pyramid (four planes through the eye, ``MARGIN`` pixels outside the image) and to a far
plane just beyond the farthest vertex the camera sees (a polygon counts only in front of a
point, so what lies beyond every point is left out: the volumes of a scene with no
background end behind it) in homogeneous camera coordinates, where a vertex at infinity is
its direction (w = 0), so they clip and project exactly; then fan-triangulated and
scan-converted with the project's spans (:mod:`raster.hsr.rasterize`), each fragment with
the polygon's 1/z from its plane. A polygon counts for a point when it is nearer along
the ray by more than ``DEPTH_TIE`` (relative in 1/z): a polygon through the point, such
as its own surface, leaves it on the lit side, as a shadow ray offset off the surface
finds. Points at pixel centres take the fragments of their pixel; other points (the
A-buffer's shading points) test the polygons that meet their pixel, with the same fill
rule at the point itself.

Caps: a pixel ray crosses a light-facing polygon before its visible point only where
that polygon is hidden or seen through: always possible for the A-buffer's fragments,
and for objects the near plane cuts; the visible point of the other methods is the first
surface on its ray. Caps are counted where needed, so the count is exact for polygons.

Transparency: the counts are kept per distinct k_t of the occluders; a sample passes
``prod k_t ** count`` (opaque occluders k_t = 0 block it wholly), so its blocked
fraction is ``1 - prod k_t ** count``. A closed transparent object is one layer per
passage. Absorption is not applied to shadows: counts say how many volumes a shadow ray
is in, not how far it travels inside an object, so an absorbing object passes ``k_t``
per passage like any transparent one, without its ``e^{-a d}``
(``stats["shadow_volume_unabsorbed"]`` counts such objects). Samples whose ``N . L <= 0``
(shading normal) are not marked: the model leaves them unlit already.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import validate
from ..arrays import apply, expand, radix_sort
from ..errors import SceneError
from ..hsr.rasterize import edge_x, sorted_vertices, spans
from ..scene import absorbing

#: Pixels beyond the image at which the viewing pyramid's side planes clip the polygons.
MARGIN = 2.0
#: A shadow polygon counts for a point when its 1/z exceeds the point's by this, relative.
DEPTH_TIE = 1e-9
#: Shadow polygons are clipped at the farthest camera z of the prepared triangles times 1 + this.
FAR_MARGIN = 1e-6


class ShadowVolumes:
    """Crow's shadow volumes (see the module docstring)."""

    name = "volume"
    options = {"silhouettes": "shadows='volume': extrude the silhouette edges only (True, default) or every edge "
                              "of every light-facing polygon (False: each polygon's own volume, same shadow)"}
    none = False

    def __init__(self, scene, geometry, fragments, memory_budget=None, silhouettes=True):
        self.silhouettes = validate.boolean(silhouettes, "render silhouettes")
        self.scene, self.camera = scene, geometry.view
        self.casters = casters(scene)
        self.caps = cap_objects(scene, geometry.view, fragments)
        #: beyond every surface the camera sees (FAR_MARGIN out): shadow polygons are clipped there
        self.far = float(geometry.depth.max(initial=geometry.view.near)) * (1 + FAR_MARGIN)
        self._volumes = {}
        #: the absorbing objects, whose shadows pass k_t without e^{-a d} (module docstring)
        self.stats = {"shadow_volume_unabsorbed": int(np.count_nonzero(absorbing(scene)))}

    def blocked(self, light_index, samples, points, normal):
        facing = np.einsum("snj,nj->sn", samples.direction, normal) > 0
        out = np.zeros(facing.shape, dtype=np.float32)
        kt = self.casters.transmission[:, None]
        for s in range(samples.count):
            rows = np.flatnonzero(facing[s])
            if len(rows):
                counts = self.volume(light_index, samples, s).counts(points, rows)
                out[s, rows] = 1 - np.prod(np.power(kt, np.maximum(counts, 0)), axis=0)
        return out

    def volume(self, light_index, samples, s) -> "Volume":
        """The shadow volumes of sample ``s`` of light ``light_index`` (built once per render)."""
        at_infinity = samples.origin is None
        where = -samples.direction[s] if at_infinity else samples.origin[s]
        if not np.all(where == where[:1]):
            raise SceneError(f"render shadows='volume': light {light_index}'s samples move with the shaded point; "
                             "shadow volumes need fixed sample positions")
        position = where[0].astype(np.float64)
        if not at_infinity:
            position += self.scene.triangles.frame          # the samples' frame (raster.surface)
        key = (light_index, at_infinity, position.tobytes())
        if key not in self._volumes:
            self._volumes[key] = Volume(self, position, at_infinity, self.scene.occluders(light_index))
        return self._volumes[key]


# ----------------------------------------------------------------------------- casters


@dataclass(frozen=True)
class Casters:
    """A scene's triangles as shadow casters.

    vertices (V, 3): positions welded per object; corner (G, 3): each source triangle's
    welded vertex ids; vertex_class (V,), triangle_class (G,): index into transmission
    (C,), the distinct k_t of the objects (0: opaque).
    """

    vertices: np.ndarray
    corner: np.ndarray
    vertex_class: np.ndarray
    triangle_class: np.ndarray
    transmission: np.ndarray


_CASTERS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def casters(scene) -> Casters:
    """The :class:`Casters` of ``scene`` (made once per scene)."""
    if scene not in _CASTERS:
        transmission, object_class = np.unique(scene.materials["kt"], return_inverse=True)
        vertices, corner, vertex_class = [], [], []
        base = 0
        for oid, obj in enumerate(scene.objects):
            welded, weld = np.unique(obj.mesh.vertices, axis=0, return_inverse=True)
            vertices.append(welded)
            corner.append(base + weld.reshape(-1)[obj.mesh.faces])
            vertex_class.append(np.full(len(welded), object_class[oid]))
            base += len(welded)
        _CASTERS[scene] = Casters(np.concatenate(vertices), np.concatenate(corner), np.concatenate(vertex_class),
                                  object_class[scene.triangles.object], transmission)
    return _CASTERS[scene]


def cap_objects(scene, camera, fragments) -> np.ndarray:
    """(O,) bool: the objects whose light-facing polygons a pixel ray may cross before its
    point: all of them behind the A-buffer's fragments (``coverage``), else those the near
    plane cuts."""
    if fragments.coverage is not None:
        return np.ones(len(scene.objects), dtype=bool)
    z = (scene.triangles.world - camera.eye) @ camera.rotation[2]
    cut = (z.min(axis=1) < camera.near) & (z.max(axis=1) > 0)
    caps = np.zeros(len(scene.objects), dtype=bool)
    caps[scene.triangles.object[cut]] = True
    return caps


def light_facing(scene, cast: Casters, position, at_infinity, objects=None) -> tuple[np.ndarray, np.ndarray]:
    """The triangles that bound the volumes of light position ``position`` (the direction
    of travel if ``at_infinity``), of all objects or those where ``objects`` (O,) bool holds:
    source ids (n,) and welded corners (n, 3), counter-clockwise seen from the light (open
    surfaces' triangles turned to face it)."""
    tri = scene.triangles
    towards = -position if at_infinity else position - tri.world[:, 0]
    facing = np.sum(towards * tri.cross, axis=-1)
    turned = tri.two_sided & (facing < 0)
    casting = (facing > 0) | turned
    if objects is not None:
        casting &= objects[tri.object]
    g = np.flatnonzero(casting)
    corner = cast.corner[g]
    corner[turned[g]] = corner[turned[g]][:, ::-1]
    return g, corner


def shadow_edges(corner, vertex_count, silhouettes=True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges to extrude: (u, v) welded vertex ids (E,) and weights (E,) int64.

    ``corner`` (n, 3) are triangles counter-clockwise seen from the light. With
    ``silhouettes`` an undirected edge's weight is the sum of +1 per triangle traversing
    it u -> v (u < v) and -1 per triangle traversing it v -> u; edges of weight 0 are
    dropped. Without, every directed edge of every triangle, weight 1.
    """
    a = corner.reshape(-1)
    b = np.roll(corner, -1, axis=1).reshape(-1)
    if not silhouettes:
        return a, b, np.ones(len(a), dtype=np.int64)
    key, inverse = np.unique(np.minimum(a, b) * vertex_count + np.maximum(a, b), return_inverse=True)
    weight = np.rint(np.bincount(inverse.reshape(-1), weights=np.where(a < b, 1.0, -1.0))).astype(np.int64)
    keep = weight != 0
    u, v = np.divmod(key[keep], vertex_count)
    return u, v, weight[keep]


def eye_count(world, classes, eye, position, at_infinity, class_count) -> np.ndarray:
    """(C,) per transmission class, the triangles ``world`` (n, 3, 3) of classes (n,) that
    the segment from the eye to the light (the ray towards it, at infinity) crosses."""
    d = -position if at_infinity else position - eye
    a = world[:, 0]
    e1, e2 = world[:, 1] - a, world[:, 2] - a
    p = np.cross(d, e2)
    det = np.sum(e1 * p, axis=1)
    s = eye - a
    q = np.cross(s, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v, t = (np.sum(s * p, axis=1) / det, (q @ d) / det, np.sum(e2 * q, axis=1) / det)
        hit = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < (np.inf if at_infinity else 1.0))
    return np.bincount(classes[hit], minlength=class_count)


# ----------------------------------------------------------------------------- shadow polygons


@dataclass
class ShadowPolygons:
    """The shadow polygons of one light position, F of them.

    groups : [(faces (F_k,), corners (F_k, K, 4))], polygons of K corners, homogeneous world
        coordinates (w = 0: a point at infinity, given by its direction).
    normal (F, 3) : the normal pointing out of the volume; anchor (F, 3) : a point of the plane.
    weight (F,) int64; cls (F,) transmission class; source (F,) : a cap's source triangle, -1
    for an extruded edge.
    """

    groups: list
    normal: np.ndarray
    anchor: np.ndarray
    weight: np.ndarray
    cls: np.ndarray
    source: np.ndarray


def _points(p) -> np.ndarray:
    return np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)


def _directions(d) -> np.ndarray:
    return np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], axis=-1)


def shadow_polygons(cast: Casters, g, corner, position, at_infinity, edges, caps) -> ShadowPolygons:
    """The extruded ``edges`` (u, v, weight) and the caps of triangles ``g`` (welded
    ``corner``, counter-clockwise seen from the light) whose objects are in ``caps``."""
    u, v, weight = edges
    pu, pv = cast.vertices[u], cast.vertices[v]
    if at_infinity:
        far = _directions(np.broadcast_to(position, pu.shape))
        corners = np.stack([_points(pu), _points(pv), far], axis=1)
        normal = np.cross(position, pv - pu)
    else:
        corners = np.stack([_points(pu), _points(pv), _directions(pv - position), _directions(pu - position)], axis=1)
        normal = np.cross(pu - position, pv - pu)
    n_edges = len(u)
    groups = [(np.arange(n_edges), corners)]
    parts = [(normal, pu, weight, cast.vertex_class[u], np.full(n_edges, -1))]
    capped = g[caps]
    if len(capped):
        p = cast.vertices[corner[caps]]
        groups.append((n_edges + np.arange(len(capped)), _points(p)))
        parts.append((np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 0], np.ones(len(capped), dtype=np.int64),
                      cast.triangle_class[capped], capped))
    normal, anchor, weight, cls, source = (np.concatenate(c) for c in zip(*parts))
    return ShadowPolygons(groups, normal, anchor, weight, cls, source)


def view_planes(camera, far, margin=MARGIN) -> np.ndarray:
    """(5, 4) planes ``p . (x, y, z, w) >= 0`` on homogeneous camera-space corners: the viewing
    pyramid's four sides through the eye, ``margin`` pixels outside the image, and the far
    plane ``z <= far``."""
    w, h, f = camera.width, camera.height, camera.focal
    return np.array([[f, 0, 0.5 * w + margin, 0], [-f, 0, 0.5 * w + margin, 0],
                     [0, f, 0.5 * h + margin, 0], [0, -f, 0.5 * h + margin, 0], [0, 0, -1, far]])


def _dot3(v, n):
    """v (..., 3) . n (3,), elementwise (the same bits for the same v wherever it occurs)."""
    return v[..., 0] * n[0] + v[..., 1] * n[1] + v[..., 2] * n[2]


def _dot4(v, p):
    """v (..., 4) . p (4,), elementwise, as :func:`_dot3` plus the w term."""
    return _dot3(v, p) + v[..., 3] * p[3]


def to_camera(corners, camera) -> np.ndarray:
    """Homogeneous world corners (..., 4) to homogeneous camera-space corners (..., 4): points as
    seen from the eye, directions rotated, w kept."""
    d = corners[..., :3] - corners[..., 3:] * camera.eye
    return np.stack([_dot3(d, r) for r in camera.rotation] + [corners[..., 3]], axis=-1)


def clip(groups, planes) -> tuple[np.ndarray, np.ndarray]:
    """Sutherland-Hodgman of convex polygons of homogeneous camera-space corners (x, y, z, w)
    against planes ``p . (x, y, z, w) >= 0`` (:func:`view_planes`): [(faces, corners (F, K,
    4))] -> (faces, corners), one array of them, every polygon padded to the most corners by
    repeating its last one.

    A crossing is computed from the edge's inside end, so two polygons sharing an edge get
    the same new vertex; a clipped polygon has one slot more, repeated vertices filling it.
    A crossing is a homogeneous corner up to a positive scale, which neither a plane's
    side nor the projection sees; a repeated corner adds an edge of no length, which
    neither crosses a plane nor covers a pixel.
    """
    k = max(poly.shape[1] for _, poly in groups)
    faces = np.concatenate([f for f, _ in groups])
    poly = np.concatenate([_padded(poly, k) for _, poly in groups])
    for plane in planes:
        f = _dot4(poly, plane)
        inside = f >= 0
        whole = inside.all(axis=1)
        cut = ~whole & inside.any(axis=1)
        if not cut.any():
            faces, poly = faces[whole], poly[whole]
            continue
        clipped = _clip_polygons(poly[cut], f[cut], inside[cut])
        faces = np.concatenate([faces[whole], faces[cut]])
        poly = np.concatenate([_padded(poly[whole], clipped.shape[1]), clipped])
    return faces, poly


def _padded(poly, k):
    """Polygons (F, K, ...) with their last corner repeated to ``k`` slots."""
    if poly.shape[1] == k:
        return poly
    return np.concatenate([poly, np.repeat(poly[:, -1:], k - poly.shape[1], axis=1)], axis=1)


def _clip_polygons(poly, f, inside):
    n, k = inside.shape
    if n == 0:
        return poly
    nxt, f_nxt, in_nxt = (np.concatenate((a[:, 1:], a[:, :1]), axis=1) for a in (poly, f, inside))  # next corner
    first = inside[..., None]
    p_in, p_out = np.where(first, poly, nxt), np.where(first, nxt, poly)
    f_in, f_out = np.where(inside, f, f_nxt), np.where(inside, f_nxt, f)
    with np.errstate(divide="ignore", invalid="ignore"):     # t is used where the edge crosses
        t = f_in / (f_in - f_out)
        crossing = p_in + t[..., None] * (p_out - p_in)
    slots = np.empty((n, k, 2, poly.shape[2]))              # per edge: its crossing, then its end
    slots[:, :, 0], slots[:, :, 1] = crossing, nxt
    valid = np.empty((n, k, 2), dtype=bool)
    np.not_equal(inside, in_nxt, out=valid[:, :, 0])
    valid[:, :, 1] = in_nxt
    valid = valid.reshape(n, 2 * k)
    order = np.argsort(~valid, axis=1, kind="stable")
    pick = np.minimum(np.arange(k + 1), valid.sum(axis=1, keepdims=True) - 1)
    rows = np.arange(n)[:, None]
    return slots.reshape(n, 2 * k, poly.shape[2])[rows, order[rows, pick]]


# ----------------------------------------------------------------------------- one light position


@dataclass
class _Spans:
    """Spans of fan triangles sorted by row: triangle, row, first and one-past-the-last column (R,)."""

    tri: np.ndarray
    row: np.ndarray
    x0: np.ndarray
    x1: np.ndarray

    @classmethod
    def by_row(cls, tri, row, x0, x1) -> "_Spans":
        order = radix_sort(np.arange(len(row)), row)
        return cls(tri[order], row[order], x0[order], x1[order])

    def fragments(self, first_row, last_row, width) -> tuple[np.ndarray, np.ndarray]:
        """(triangle, pixel) of the spans on rows ``first_row .. last_row``."""
        lo, hi = np.searchsorted(self.row, [first_row, last_row + 1])
        tri, row, x0, x1 = self.tri[lo:hi], self.row[lo:hi], self.x0[lo:hi], self.x1[lo:hi]
        span, offset = expand(x1 - x0)
        return tri[span], (row * width + x0)[span] + offset


class Volume:
    """The shadow volumes of one light position, scan-converted in the camera's image.

    eye_count (C,) : the volumes containing the eye, per transmission class. polygons :
    the :class:`ShadowPolygons`; contribution (F,) : weight, signed +1 entering, -1 leaving;
    plane (3, F) : 1/z = a x + b y + c of each polygon; triangles (T, 3, 2), face (T,) : the
    clipped polygons' fan triangles in image coordinates and their polygon; centres : their
    spans (pixel centres covered), by row.
    """

    def __init__(self, method: ShadowVolumes, position, at_infinity, objects):
        scene, cam, cast = method.scene, method.camera, method.casters
        self.width, self.height = cam.size
        g, corner = light_facing(scene, cast, position, at_infinity, objects)
        self.eye_count = eye_count(scene.triangles.world[g], cast.triangle_class[g], cam.eye, position,
                                   at_infinity, len(cast.transmission))
        edges = shadow_edges(corner, len(cast.vertices), method.silhouettes)
        polys = shadow_polygons(cast, g, corner, position, at_infinity, edges, method.caps[scene.triangles.object[g]])
        self.polygons = polys
        self.caps = bool(np.any(polys.source >= 0))
        outward = np.sum(polys.normal * (cam.eye - polys.anchor), axis=1)
        self.contribution = polys.weight * np.sign(outward).astype(np.int64)
        self.plane = _inverse_depth_planes(polys.normal, polys.anchor, cam)
        faces, poly = clip([(faces, to_camera(c, cam)) for faces, c in polys.groups], view_planes(cam, method.far))
        ok = np.all(poly[..., 2] > 0, axis=1) & (self.contribution[faces] != 0)
        xy = cam.camera_to_image(poly[ok])
        fans = range(1, xy.shape[1] - 1)
        tris = np.concatenate([np.zeros((0, 3, 2))] + [xy[:, [0, k, k + 1]] for k in fans])
        face = np.concatenate([np.zeros(0, dtype=np.int64)] + [faces[ok]] * len(fans))
        # fan triangles with a repeated corner (the polygons' padding) cover nothing: left out
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        kept = ~((a == b).all(axis=1) | (b == c).all(axis=1) | (a == c).all(axis=1))
        self.triangles, self.face = tris[kept], face[kept]
        self.centres = _Spans.by_row(*spans(self.triangles, self.width, self.height))

    @cached_property
    def covers(self) -> _Spans:
        """Per fan triangle and row, the columns of the pixels whose squares it meets, by row."""
        return _Spans.by_row(*cover(self.triangles, self.width, self.height))

    def counts(self, points, rows) -> np.ndarray:
        """(C, m) the count of each transmission class's volumes containing points ``rows`` (m,)
        of the :class:`raster.surface.SurfacePoints` ``points``.

        Points at pixel centres take the fragments of their pixel's centre; the others those
        of the fan triangles meeting their pixel, tested by the fill rule at the point."""
        x, y = points.x[rows], points.y[rows]
        inv_z = 1.0 / points.camera_z64[rows]
        column, row = np.floor(x), np.floor(y)
        centre = (x - column == 0.5) & (y - row == 0.5)
        pixel = row.astype(np.int64) * self.width + column.astype(np.int64)
        m, classes = len(rows), len(self.eye_count)
        total = np.zeros(classes * m)
        for at, exact in ((np.flatnonzero(centre), False), (np.flatnonzero(~centre), True)):
            if not len(at):
                continue
            tri, k = self._pairs(self.covers if exact else self.centres, at, pixel[at])
            if exact:
                inside = covered(self.triangles[tri], x[k], y[k])
                tri, k = tri[inside], k[inside]
            face = self.face[tri]
            a, b, c = (p[face] for p in self.plane)
            front = a * x[k] + b * y[k] + c > inv_z[k] * (1 + DEPTH_TIE)
            if self.caps:
                front &= self.polygons.source[face] != points.source[rows][k]
            face, k = face[front], k[front]
            total += np.bincount(self.polygons.cls[face] * m + k, weights=self.contribution[face],
                                 minlength=classes * m)
        return total.reshape(classes, m) + self.eye_count[:, None]

    def _pairs(self, table: _Spans, at, pixel) -> tuple[np.ndarray, np.ndarray]:
        """(fan triangle, point) for every fragment of ``table`` in the pixel of a point ``at``
        (m,) at ``pixel`` (m,): the spans of the points' rows expanded, matched by pixel (by a
        look-up table where no two points share a pixel, as with the opaque methods)."""
        first_row, last_row = pixel.min() // self.width, pixel.max() // self.width
        base = first_row * self.width
        tri, frag_pixel = table.fragments(first_row, last_row, self.width)
        local = frag_pixel - base
        point_at = np.full((last_row - first_row + 1) * self.width, -1)
        point_at[pixel - base] = at
        if np.count_nonzero(point_at >= 0) == len(at):
            k = point_at[local]
            hits = np.flatnonzero(k >= 0)
            return tri[hits], k[hits]
        order = np.argsort(pixel, kind="stable")
        number = np.bincount(pixel - base, minlength=len(point_at))
        start = np.cumsum(number) - number
        hits = np.flatnonzero(number[local])
        run, offset = expand(number[local[hits]])
        return tri[hits][run], at[order[start[local[hits]][run] + offset]]


def _inverse_depth_planes(normal, anchor, camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per plane (normal, anchor) in world space, (a, b, c) with ``1/z = a x + b y + c`` over
    image coordinates; zero for planes through the eye (seen edge-on)."""
    n = apply(camera.rotation, normal)
    d = -np.sum(n * apply(camera.rotation, anchor - camera.eye), axis=1)
    f, cx, cy = camera.focal, 0.5 * camera.width, 0.5 * camera.height
    scale = np.divide(-1.0, d, out=np.zeros_like(d), where=d != 0)
    return n[:, 0] * scale / f, n[:, 1] * scale / f, (n[:, 2] - (n[:, 0] * cx + n[:, 1] * cy) / f) * scale


# ----------------------------------------------------------------------------- points off the pixel centres


def cover(xy, width, height) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Spans (triangle, row, c0, c1) of the pixels whose squares meet each triangle (T, 3, 2):
    its x extent over a row's band ``[j, j + 1]`` is reached at the band's ends or at the
    middle vertex."""
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
    first = np.clip(np.floor(ya), 0, height).astype(np.int64)
    last = np.where(yb > ya, np.clip(np.ceil(yb), 0, height), 0).astype(np.int64)
    run, offset = expand(np.maximum(last - first, 0))
    row = first[run] + offset
    xa, ya, xm, ym, xb, yb = (v[run] for v in (xa, ya, xm, ym, xb, yb))
    y0, y1 = np.maximum(row, ya), np.minimum(row + 1.0, yb)
    ends = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for y in (y0, y1):
            long = edge_x(xa, ya, xb, yb, y)
            short = np.where(y < ym, edge_x(xa, ya, xm, ym, y), edge_x(xm, ym, xb, yb, y))
            ends += [long, np.where(np.isfinite(short), short, long)]
    middle = np.where((y0 <= ym) & (ym <= y1), xm, ends[0])
    lo = np.minimum.reduce(ends + [middle])
    hi = np.maximum.reduce(ends + [middle])
    c0 = np.clip(np.floor(lo), 0, width).astype(np.int64)
    c1 = np.maximum(np.clip(np.floor(hi) + 1, 0, width).astype(np.int64), c0)
    return run, row, c0, c1


def covered(xy, x, y) -> np.ndarray:
    """(n,) True where point (x, y) lies in triangle xy (n, 3, 2) by the fill rule of
    :mod:`raster.hsr.rasterize` (rows ``y_top <= y < y_bottom``, ``x_left <= x < x_right``)."""
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
    with np.errstate(divide="ignore", invalid="ignore"):
        long = edge_x(xa, ya, xb, yb, y)
        short = np.where(y < ym, edge_x(xa, ya, xm, ym, y), edge_x(xm, ym, xb, yb, y))
    return (ya <= y) & (y < yb) & (np.minimum(long, short) <= x) & (x < np.maximum(long, short))
