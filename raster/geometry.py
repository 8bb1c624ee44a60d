"""Object space: world triangles to image-space triangles ready for a visibility method.

The stage does, in order: gather every object's triangles into one table (the *source*
triangles); back-face detection with ``V . N`` where ``V`` runs from the eye to the
triangle (exact under perspective, unlike the sign of ``N_z``); transform to camera
space; clip against the near plane ``z = near`` (Sutherland-Hodgman against one plane,
so a triangle becomes none, one or two); project to image coordinates.

Clipped triangles remember, for each of their vertices, the barycentric coordinates
in their source triangle, so shading always interpolates the source triangle's
attributes and clipping never shows in the picture.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .arrays import apply, bounding_sphere, planar
from .camera import Camera
from .scene import Scene


@dataclass(frozen=True)
class SourceTriangles:
    """Every triangle of a scene's objects, in object order (index ``g``); made once per scene.

    world (G, 3, 3): vertex positions; normals (G, 3, 3): unit vertex normals;
    cross (G, 3): the winding's area vector (edge 1 x edge 2); face_normal (G, 3): its
    unit direction (0 for degenerate faces); object (G,) int32: object id; face (G,)
    int32: index of the face in its object's mesh; polygon (G,) int64: scene-wide
    polygon id; two_sided (G,) bool: the object is open; flat (G,) bool: lit with one
    normal in every shading mode (see ``Mesh.flat_faces``). Per scene-wide polygon id:
    polygon_centroid (P, 3) and polygon_normal (P, 3) (area-weighted), polygon_object (P,).
    """

    world: np.ndarray
    normals: np.ndarray
    cross: np.ndarray
    face_normal: np.ndarray
    object: np.ndarray
    face: np.ndarray
    polygon: np.ndarray
    two_sided: np.ndarray
    flat: np.ndarray
    polygon_centroid: np.ndarray
    polygon_normal: np.ndarray
    polygon_object: np.ndarray

    @cached_property
    def normals32(self) -> np.ndarray:
        """``normals`` as float32, for shading."""
        return self.normals.astype(np.float32)

    @cached_property
    def object_spheres(self) -> np.ndarray:
        """(max object id + 1, 4) a sphere around each object's triangles: its centre (the
        middle of their bounding box) and radius (zeros for an object without triangles)."""
        count = int(self.object.max(initial=-1)) + 1
        ends = np.searchsorted(self.object, np.arange(count + 1))
        spheres = np.zeros((count, 4))
        for o in range(count):
            if ends[o + 1] > ends[o]:
                centre, radius = bounding_sphere(self.world[ends[o]:ends[o + 1]])
                spheres[o] = *centre, radius
        return spheres

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,), (3,) the corners of the triangles' bounding box (zeros without triangles)."""
        if not len(self.world):
            return np.zeros(3), np.zeros(3)
        vertices = self.world.reshape(-1, 3)
        return vertices.min(axis=0), vertices.max(axis=0)

    @cached_property
    def diagonal(self) -> float:
        """The length of the diagonal of the triangles' bounding box (world units)."""
        low, high = self.bounds
        return float(np.linalg.norm(high - low))

    @cached_property
    def frame(self) -> np.ndarray:
        """(3,) float64 the point the shading stage gives its float32 points relative to: the
        middle of the triangles' bounding box where that lies farther from the world's origin
        than the box's diagonal (float32 world coordinates would lose the scene's own digits),
        else the origin (world coordinates themselves)."""
        low, high = self.bounds
        centre = 0.5 * (low + high)
        return centre if np.linalg.norm(centre) > self.diagonal else np.zeros(3)

    @cached_property
    def world_components(self) -> np.ndarray:
        """``world`` with each coordinate stored apart, (3, G, 3): what a camera's view gathers."""
        return np.ascontiguousarray(self.world.transpose(2, 0, 1))

    @cached_property
    def facing(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What back-face detection reads, made once: the first vertices (3, G) and ``cross``
        (3, G) with each component stored apart, and (G,) bool: the face has an area vector."""
        return (np.ascontiguousarray(self.world[:, 0].T), np.ascontiguousarray(self.cross.T),
                np.any(self.cross != 0, axis=1))

    @classmethod
    def of(cls, scene: Scene) -> "SourceTriangles":
        parts = {k: [] for k in ("world", "normals", "face_normal", "object", "face", "polygon", "two_sided", "flat",
                                 "polygon_centroid", "polygon_normal", "polygon_object")}
        base = 0
        for oid, obj in enumerate(scene.objects):
            mesh = obj.mesh
            m = len(mesh.faces)
            centroid, normal = mesh.polygon_frames
            parts["world"].append(mesh.corners)
            parts["normals"].append(mesh.vertex_normals[mesh.faces])
            parts["face_normal"].append(mesh.face_normals)
            parts["object"].append(np.full(m, oid, dtype=np.int32))
            parts["face"].append(np.arange(m, dtype=np.int32))
            parts["polygon"].append(mesh.polygons + base)
            parts["two_sided"].append(np.full(m, obj.two_sided))
            parts["flat"].append(mesh.flat_faces)
            parts["polygon_centroid"].append(centroid)
            parts["polygon_normal"].append(normal)
            parts["polygon_object"].append(np.full(len(centroid), oid, dtype=np.int32))
            base += len(centroid)
        table = {k: np.concatenate(v) for k, v in parts.items()}
        w = table["world"]
        table["cross"] = np.cross(w[:, 1] - w[:, 0], w[:, 2] - w[:, 0])
        for array in table.values():
            array.setflags(write=False)
        return cls(**table)

    def __len__(self):
        return len(self.object)


@dataclass
class Geometry:
    """A scene's source triangles (index ``g``) and the image-space triangles (index ``t``)
    made from them for one camera (``view``).

    Source triangles: ``triangles`` (:class:`SourceTriangles`; its fields ``world``,
    ``normals``, ``face_normal``, ``object``, ``face``, ``polygon`` are also attributes
    here) and ``backfacing`` (G,): the eye sees the triangle's back (``V . N > 0``).
    Image-space triangles (the front faces and all faces of two-sided objects, clipped):
    source (T,): the source triangle; camera (T, 3, 3): camera-space vertices (x right,
    y down, z forward); xy (T, 3, 2): image coordinates in pixels; bary (T, 3, 3): row k
    holds vertex k's barycentrics in the source triangle.
    """

    triangles: SourceTriangles
    view: Camera
    backfacing: np.ndarray
    source: np.ndarray
    camera: np.ndarray
    xy: np.ndarray
    bary: np.ndarray
    culled: int            # back faces removed
    clipped: int           # triangles that crossed the near plane

    world = property(lambda self: self.triangles.world)
    normals = property(lambda self: self.triangles.normals)
    face_normal = property(lambda self: self.triangles.face_normal)
    object = property(lambda self: self.triangles.object)
    face = property(lambda self: self.triangles.face)
    polygon = property(lambda self: self.triangles.polygon)

    @property
    def depth(self) -> np.ndarray:
        """(T, 3) camera-space z of every image-space vertex (> 0)."""
        return self.camera[..., 2]

    def __len__(self):
        return len(self.source)

    @cached_property
    def edge_planes(self) -> np.ndarray:
        """(3 k, 3 c, T): coefficient c of ``l_k / z_k``, the screen-space barycentric of
        vertex k over its camera z, as ``c0 x + c1 y + c2`` at image point (x, y), each row
        contiguous over the image-space triangles.

        Screen-space barycentrics ``l_k`` are linear in (x, y), ``l_k / z_k`` too, and so are
        their sums with the clipped vertices' barycentrics ``bary``: everything a fragment
        needs is three linear functions. They are set up relative to an anchor for
        precision: the first vertex, or for a triangle reaching far outside the image
        (clipped at the near plane, its functions huge there) its farthest vertex (the
        smallest values), moved into the image; then carried to the image origin, which
        costs nothing in float64 since every value asked for lies in the image.
        """
        x, y = np.ascontiguousarray(self.xy[..., 0].T), np.ascontiguousarray(self.xy[..., 1].T)   # (3, T)
        inv_z = 1.0 / self.depth.T
        w, h = self.view.size
        outside = ((x < -w) | (x > 2 * w) | (y < -h) | (y > 2 * h)).any(axis=0)
        if outside.any():
            anchor = np.where(outside, np.argmax(self.depth, axis=1), 0)[None]
            ax, ay = np.take_along_axis(x, anchor, axis=0)[0], np.take_along_axis(y, anchor, axis=0)[0]
        else:
            ax, ay = x[0], y[0]
        ax, ay = np.clip(ax, 0, w), np.clip(ay, 0, h)
        dx, dy = x - ax, y - ay
        # Edge function of the side (i, j) opposite vertex k: l_k = (y_i - y_j) x + (x_j - x_i) y + ...
        i, j = [1, 2, 0], [2, 0, 1]
        at_anchor = dx[i] * dy[j] - dx[j] * dy[i]
        twice_area = at_anchor.sum(axis=0)
        scale = inv_z / np.where(twice_area == 0, 1.0, twice_area)
        planes = np.empty((3, 3, len(ax)))
        np.multiply(y[i] - y[j], scale, out=planes[:, 0])
        np.multiply(x[j] - x[i], scale, out=planes[:, 1])
        np.multiply(at_anchor, scale, out=planes[:, 2])
        planes[:, 2] -= planes[:, 0] * ax + planes[:, 1] * ay
        return planes

    @cached_property
    def planes(self) -> "Planes":
        """The interpolation tables (:class:`Planes`)."""
        return Planes(self)


class Planes:
    """Linear functions of the image point per image-space triangle, float64, each table
    made on first use: a value at image point (x, y) is ``c0 x + c1 y + c2``. (Float64,
    because across a triangle that reaches from the near plane to far away 1 / z varies a
    thousandfold, and so would float32's rounding of it.)

    A table of m functions is (3 m, T): rows 3 f, 3 f + 1, 3 f + 2 hold function f's c0, c1,
    c2, each contiguous over the triangles. inv_z (3, T): 1 / camera z; bary (9, T): the
    numerators of the three barycentrics in the source triangle (divided by 1 / z they are
    the perspective-correct barycentrics); normal (9, T): the numerator of the interpolated
    vertex normal (x, y, z), turned towards the eye on two-sided faces seen from behind;
    :meth:`interpolating` makes the table of any values given at the source triangles' corners.
    """

    def __init__(self, geometry: Geometry):
        self.geometry = geometry

    @cached_property
    def inv_z(self) -> np.ndarray:
        return self.geometry.edge_planes.sum(axis=0)       # the l_k sum to 1

    @cached_property
    def _bary(self) -> np.ndarray:
        """(3 j, 3 c, T) the barycentrics' numerators (clipped triangles' vertices carry
        barycentrics of their own)."""
        g = self.geometry
        if g.clipped == 0:                      # every vertex is its source triangle's own
            return g.edge_planes
        return _combine(g.bary, g.edge_planes)

    @cached_property
    def bary(self) -> np.ndarray:
        return self._bary.reshape(9, -1)

    def interpolating(self, values) -> np.ndarray:
        """(3 m, T) the functions whose values over 1 / z blend ``values`` (T, 3 corners, m),
        given at each image-space triangle's source corners, by the perspective-correct
        barycentrics."""
        return _combine(values, self._bary).reshape(-1, self._bary.shape[-1])

    @cached_property
    def normal(self) -> np.ndarray:
        # The normal's numerator sum_j n_j N_j is linear too.
        g = self.geometry
        normals = np.take(g.triangles.normals, g.source, axis=0)
        normals[g.backfacing[g.source]] *= -1
        return self.interpolating(normals)


def _combine(weights, planes) -> np.ndarray:
    """(m, 3, T): ``sum_k weights[:, k, f] planes[k]`` for weights (T, 3, m) and planes (3, 3, T)."""
    weights = np.ascontiguousarray(weights.transpose(2, 1, 0))          # (m, 3, T)
    out = np.empty((len(weights),) + planes.shape[1:])
    for f, w in enumerate(weights):
        np.multiply(planes[0], w[0], out=out[f])
        out[f] += planes[1] * w[1]
        out[f] += planes[2] * w[2]
    return out


def prepare(scene: Scene, camera: Camera | None = None, cull_backfaces: bool = True, objects=None) -> Geometry:
    """Run the object-space stage for ``scene`` seen by ``camera`` (default the scene's), for
    all objects or those where ``objects`` (O,) bool holds (a shadow map's occluders)."""
    cam = scene.camera if camera is None else camera
    tri = scene.triangles
    # Back-face detection: V from the eye to the polygon; V . N > 0 means a back face.
    first, cross, has_area = tri.facing
    v_dot_n = (first[0] - cam.eye[0]) * cross[0]
    v_dot_n += (first[1] - cam.eye[1]) * cross[1]
    v_dot_n += (first[2] - cam.eye[2]) * cross[2]
    backfacing = v_dot_n > 0
    keep = has_area & (v_dot_n != 0)
    if objects is not None:
        keep &= np.asarray(objects, dtype=bool)[tri.object]
    if cull_backfaces:
        keep &= ~backfacing | tri.two_sided
    culled = int(np.count_nonzero(backfacing & ~tri.two_sided)) if cull_backfaces else 0

    source = np.nonzero(keep)[0]
    offset = planar((len(source), 3), np.float64)            # the vertices from the eye, each coordinate apart
    for k in range(3):
        np.subtract(np.take(tri.world_components[k], source, axis=0), cam.eye[k], out=offset[..., k])
    camera_pts = apply(cam.rotation, offset)                   # as cam.to_camera, bit for bit
    source, camera_pts, bary, clipped = clip_near(source, camera_pts, cam.clip_distance(camera_pts))
    return Geometry(triangles=tri, view=cam, backfacing=backfacing, source=source, camera=camera_pts,
                    xy=cam.camera_to_image(camera_pts), bary=bary, culled=culled, clipped=clipped)


def clip_near(source, pts, near):
    """Clip camera-space triangles (T, 3, 3) against the plane z = near.

    Returns the surviving ``source`` ids, their vertices, the barycentrics of every vertex
    in its source triangle (a read-only view of the identity where none is cut), and how
    many triangles were cut. The intersection on an edge
    is always computed from its inside end towards its outside end, so two triangles that
    share a clipped edge get bit-identical new vertices (no crack along the cut).
    """
    if not len(pts) or pts[..., 2].min() >= near:       # nothing to clip: every vertex its source's own
        return source, pts, np.broadcast_to(np.eye(3), pts.shape), 0
    eye3 = np.broadcast_to(np.eye(3), pts.shape).copy()
    inside = pts[..., 2] >= near
    n_in = inside.sum(axis=1)
    whole = n_in == 3
    out_src, out_pts, out_bary = [source[whole]], [pts[whole]], [eye3[whole]]

    def cut(p_in, b_in, p_out, b_out):
        t = (near - p_in[:, 2]) / (p_out[:, 2] - p_in[:, 2])
        p = p_in + t[:, None] * (p_out - p_in)
        p[:, 2] = near
        return p, b_in + t[:, None] * (b_out - b_in)

    for count in (1, 2):
        sel = np.nonzero(n_in == count)[0]
        if len(sel) == 0:
            continue
        # Rotate each triangle so the lone vertex (inside for 1, outside for 2) comes first,
        # keeping the winding.
        lone = np.argmax(inside[sel] if count == 1 else ~inside[sel], axis=1)
        order = (lone[:, None] + np.arange(3)) % 3
        p = np.take_along_axis(pts[sel], order[..., None], axis=1)
        b = np.take_along_axis(eye3[sel], order[..., None], axis=1)
        if count == 1:          # inside vertex 0 keeps a smaller triangle
            p01, b01 = cut(p[:, 0], b[:, 0], p[:, 1], b[:, 1])
            p02, b02 = cut(p[:, 0], b[:, 0], p[:, 2], b[:, 2])
            out_src.append(source[sel])
            out_pts.append(np.stack([p[:, 0], p01, p02], axis=1))
            out_bary.append(np.stack([b[:, 0], b01, b02], axis=1))
        else:                   # outside vertex 0 is cut off: a quad, two triangles
            p10, b10 = cut(p[:, 1], b[:, 1], p[:, 0], b[:, 0])
            p20, b20 = cut(p[:, 2], b[:, 2], p[:, 0], b[:, 0])
            out_src += [source[sel], source[sel]]
            out_pts += [np.stack([p10, p[:, 1], p[:, 2]], axis=1), np.stack([p10, p[:, 2], p20], axis=1)]
            out_bary += [np.stack([b10, b[:, 1], b[:, 2]], axis=1), np.stack([b10, b[:, 2], b20], axis=1)]
    clipped = int(np.count_nonzero((n_in == 1) | (n_in == 2)))
    return (np.concatenate(out_src), np.concatenate(out_pts), np.concatenate(out_bary), clipped)
