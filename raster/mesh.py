"""Triangle meshes and the primitive shapes (polygon, box, sphere, cylinder).

A :class:`Mesh` holds world-space vertices, counter-clockwise triangles (seen from
outside), optional vertex normals and, for flat shading, the polygon each triangle
came from (a box face is one polygon of two triangles; a polygon shape is one
polygon however it was triangulated).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from . import budget, validate
from .errors import SceneError


class Mesh:
    """A triangle mesh.

    Parameters
    ----------
    vertices : (N, 3) array of float
        Vertex positions in world units.
    faces : (M, 3) array of int
        Vertex indices, counter-clockwise seen from outside (the front).
    normals : (N, 3) array of float, optional
        Vertex normals, used as given (normalised). Without them, each vertex normal
        is the normalised sum of the unit normals of the faces around it.
    polygons : (M,) array of int, optional
        The polygon each face belongs to (flat shading evaluates once per polygon).
        By default every face is its own polygon.
    closed : bool, optional
        Whether the mesh bounds a solid (one-sided, back faces culled). By default it
        is found from the topology: every edge, with vertices welded by position,
        shared by exactly two faces that traverse it in opposite directions.

    A mesh is immutable: its arrays are read-only copies, so what is derived from them
    (normals, polygon frames, convexity) is computed once and kept.
    """

    #: Vertex normals within this of their face normal count as the face normal (flat).
    FLAT_TOLERANCE = 1e-9

    def __init__(self, vertices, faces, normals=None, *, polygons=None, closed=None):
        vertices = np.array(validate.array(vertices, "mesh vertices", "an (N, 3) array of numbers"))
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
            raise SceneError(f"mesh vertices: expected an (N, 3) array with N >= 3, got shape {vertices.shape}")
        faces = _indices(faces, "mesh faces", (-1, 3), len(vertices))
        if len(faces) == 0:
            raise SceneError("mesh faces: expected at least one face [i, j, k]")
        self.vertices = _frozen(vertices)
        self.faces = _frozen(faces)
        if normals is not None:
            normals = validate.array(normals, "mesh normals", "one normal [x, y, z] per vertex")
            if normals.shape != vertices.shape:
                raise SceneError(f"mesh normals: expected shape {vertices.shape}, got {normals.shape}")
            length = np.max(np.abs(normals), axis=1, keepdims=True)
            if np.any(length == 0):
                raise SceneError("mesh normals: expected non-zero vectors")
            normals = normals / length
            normals = _frozen(normals / np.linalg.norm(normals, axis=1, keepdims=True))
        self.given_normals = normals
        if polygons is None:
            polygons = np.arange(len(faces))
        self.polygons = _frozen(_indices(polygons, "mesh polygons", (len(faces),), None))
        self.closed = _is_closed(vertices, self.faces) if closed is None else bool(closed)

    def __repr__(self):
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, closed={self.closed})"

    @cached_property
    def corners(self) -> np.ndarray:
        """(M, 3, 3) vertex positions of every face."""
        return _frozen(self.vertices[self.faces])

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(M, 3) unit face normals from the counter-clockwise winding (0 for degenerate faces)."""
        p = self.corners
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return _frozen(np.divide(n, length, out=np.zeros_like(n), where=length > 0))

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(N, 3) unit vertex normals: the given ones, else the normalised sum of face normals."""
        if self.given_normals is not None:
            return self.given_normals
        summed = np.zeros_like(self.vertices)
        fn = self.face_normals
        for k in range(3):
            np.add.at(summed, self.faces[:, k], fn)
        length = np.linalg.norm(summed, axis=1, keepdims=True)
        return _frozen(np.divide(summed, length, out=np.zeros_like(summed), where=length > 0))

    @cached_property
    def flat_faces(self) -> np.ndarray:
        """(M,) True where a face's vertex normals are its face normal (to ``FLAT_TOLERANCE``):
        every shading mode then lights it with one normal. Degenerate faces count as flat."""
        fn = self.face_normals
        degenerate = ~np.any(fn != 0, axis=1)
        near = np.abs(self.vertex_normals[self.faces] - fn[:, None, :]) <= self.FLAT_TOLERANCE
        return _frozen(degenerate | near.all(axis=(1, 2)))

    @cached_property
    def is_faceted(self) -> bool:
        """True when every face is flat (see :attr:`flat_faces`): a polyhedron, not a curved surface."""
        return bool(self.flat_faces.all())

    @cached_property
    def polygon_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Per polygon id (0 .. max): its area-weighted centroid (P, 3) and unit normal (P, 3)
        (the sum of its triangles' area vectors, normalised; 0 for an unused id)."""
        p = self.corners
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        area = 0.5 * np.linalg.norm(cross, axis=1)
        count = int(self.polygons.max()) + 1
        weight = np.bincount(self.polygons, area, minlength=count)
        centroid = np.stack([np.bincount(self.polygons, area * c, minlength=count) for c in p.mean(axis=1).T], axis=1)
        centroid /= np.where(weight == 0, 1.0, weight)[:, None]
        normal = np.stack([np.bincount(self.polygons, c, minlength=count) for c in cross.T], axis=1)
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
        return _frozen(centroid), _frozen(normal)

    @cached_property
    def is_convex(self) -> bool:
        """True when no vertex lies in front of any face's plane (beyond 1e-9 of the mesh's size)."""
        return convex(self.vertices, self.faces)

    def moved(self, offset) -> "Mesh":
        """The same mesh moved by ``offset`` (3,)."""
        return Mesh(self.vertices + offset, self.faces, self.given_normals, polygons=self.polygons, closed=self.closed)

    def faceted(self) -> "Mesh":
        """The same surface with every face given its own vertices and its face normal."""
        corners = self.corners.reshape(-1, 3)
        normals = np.repeat(self.face_normals, 3, axis=0)
        normals[np.linalg.norm(normals, axis=1) == 0] = (0.0, 0.0, 1.0)
        faces = np.arange(len(corners)).reshape(-1, 3)
        return Mesh(corners, faces, normals, polygons=self.polygons, closed=self.closed)


def _indices(value, name, shape, count) -> np.ndarray:
    """An int64 array of the given shape (-1: any length) of indices >= 0 (and < ``count``)."""
    try:
        arr = np.array(value)
    except (TypeError, ValueError):                      # ragged lists
        arr = None
    if arr is None or (arr.dtype.kind not in "iu" and arr.size) or arr.ndim != len(shape) \
            or any(want not in (-1, got) for want, got in zip(shape, arr.shape)):
        wanted = "rows [i, j, k]" if shape[-1] == 3 else f"{shape[0]} integers"
        raise SceneError(f"{name}: expected {wanted} of integers, got {validate.show(value)}")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 0 or (count is not None and arr.max() >= count)):
        bound = f"0..{count - 1}" if count is not None else ">= 0"
        raise SceneError(f"{name}: index out of range {bound}, got {arr.min()}..{arr.max()}")
    return arr


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def convex(vertices, faces, tolerance=1e-9) -> bool:
    """True when no vertex lies in front of any face's plane (beyond ``tolerance`` times the size)."""
    p = vertices[faces]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(normal, axis=1)
    good = length > 0
    normal = normal[good] / length[good, None]
    offset = np.einsum("ij,ij->i", normal, p[good, 0])
    scale = tolerance * max(np.ptp(vertices, axis=0).max(), 1e-300)
    points = np.unique(vertices, axis=0)
    chunk = max(1, 2_000_000 // max(len(points), 1))
    for s in range(0, len(normal), chunk):
        if np.any(points @ normal[s:s + chunk].T - offset[s:s + chunk] > scale):
            return False
    return True


def welded(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """The faces (M, 3) as indices into the vertex positions welded (rounded to 9 decimals),
    and for each welded position one vertex of ``vertices`` there: faces that share a corner
    share its index even where each face has a copy of its own (a faceted mesh)."""
    _, first, weld = np.unique(np.round(vertices, 9), axis=0, return_index=True, return_inverse=True)
    return weld.reshape(-1)[faces], first


def _is_closed(vertices, faces) -> bool:
    """True when, vertices welded by position, each directed edge occurs once and its twin once."""
    f, first = welded(vertices, faces)
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    if np.any(directed[:, 0] == directed[:, 1]):
        return False
    n = len(first)
    keys = directed[:, 0] * n + directed[:, 1]
    twins = directed[:, 1] * n + directed[:, 0]
    unique_keys, counts = np.unique(keys, return_counts=True)
    if np.any(counts != 1):
        return False
    return bool(np.all(np.isin(twins, unique_keys)))


# ----------------------------------------------------------------------------- primitives


#: A polygon whose twice-area is below this (relative to its size squared) has none.
AREA_TOLERANCE = 1e-12
#: How far a polygon's vertex may lie off its plane, relative to the polygon's size.
PLANAR_TOLERANCE = 1e-6


def polygon(vertices) -> Mesh:
    """A planar polygon (convex or concave), counter-clockwise seen from its front.

    It is triangulated by ear clipping in its own plane; all its triangles form one
    polygon for flat shading. The surface is open, so it renders two-sided.
    """
    pts = validate.points(vertices, "polygon vertices")
    # In the polygon's own scale (centred, largest extent 1) its size cannot overflow or
    # underflow: the tolerances below are relative to it, plus the rounding of coordinates
    # far from the origin.
    centre = pts.mean(axis=0)
    size = np.ptp(pts, axis=0).max()
    if size == 0:
        raise SceneError("polygon vertices: the polygon has no area (all points are the same)")
    q = (pts - centre) / size
    rounding = 16 * np.finfo(np.float64).eps * np.abs(pts).max() / size
    # Newell's method: robust normal of a (possibly concave) planar polygon.
    nxt = np.roll(q, -1, axis=0)
    normal = np.array([
        np.sum((q[:, 1] - nxt[:, 1]) * (q[:, 2] + nxt[:, 2])),
        np.sum((q[:, 2] - nxt[:, 2]) * (q[:, 0] + nxt[:, 0])),
        np.sum((q[:, 0] - nxt[:, 0]) * (q[:, 1] + nxt[:, 1])),
    ])
    length = np.linalg.norm(normal)
    if length <= AREA_TOLERANCE + rounding:
        raise SceneError("polygon vertices: the polygon has no area (collinear or repeated points)")
    normal /= length
    distance = np.abs(q @ normal).max()
    if distance > PLANAR_TOLERANCE + rounding:
        raise SceneError(f"polygon vertices: not planar (a vertex is {distance:.3g} of the polygon's size off its "
                         f"plane; at most {PLANAR_TOLERANCE:g} allowed)")
    # 2-D frame in the plane with (u, v, normal) right-handed, so CCW stays CCW.
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    flat = np.stack([q @ u, q @ v], axis=1)
    import mapbox_earcut

    tri = mapbox_earcut.triangulate_float64(flat, np.array([len(pts)], dtype=np.uint32))
    faces = np.asarray(tri, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise SceneError("polygon vertices: could not be triangulated (self-intersecting?)")
    a, b, c = (flat[faces[:, k]] for k in range(3))
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    faces[signed < 0] = faces[signed < 0][:, ::-1]
    faces = faces[signed != 0]
    return Mesh(pts, faces, np.tile(normal, (len(pts), 1)), polygons=np.zeros(len(faces), dtype=np.int64),
                closed=False)


def box(center=(0.0, 0.0, 0.0), size=(1.0, 1.0, 1.0)) -> Mesh:
    """An axis-aligned box: six flat faces, each one polygon of two triangles."""
    c = validate.vector(center, "box center")
    s = validate.vector(size, "box size", positive=True)
    validate.reach(c, s.max(), "box size")
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    # Each face: four corner indices counter-clockwise seen from outside.
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    vertices = np.concatenate([corners[list(q)] for q in quads]) * s + c
    faces = np.array([[4 * i, 4 * i + 1, 4 * i + 2] for i in range(6)] +
                     [[4 * i, 4 * i + 2, 4 * i + 3] for i in range(6)])
    polygons = np.concatenate([np.arange(6), np.arange(6)])
    order = np.argsort(polygons, kind="stable")
    return Mesh(vertices, faces[order], polygons=polygons[order], closed=True)


def sphere(center=(0.0, 0.0, 0.0), radius=1.0, *, segments=48, rings=24, smooth=True, memory_budget=None) -> Mesh:
    """A UV sphere of ``segments`` around and ``rings`` from pole to pole.

    Smooth: shared vertices, normals the normalised sums of face normals. Not smooth:
    every face its own vertices and its face normal (a faceted solid). A tessellation
    estimated beyond ``memory_budget`` (:mod:`raster.budget`) is refused.
    """
    c = validate.vector(center, "sphere center")
    r = validate.number(radius, "sphere radius", low=0, low_open=True)
    validate.reach(c, r, "sphere radius")
    segments = validate.number(segments, "sphere segments", low=3, integer=True)
    rings = validate.number(rings, "sphere rings", low=2, integer=True)
    smooth = validate.boolean(smooth, "sphere smooth")
    budget.tessellation(2 * segments * (rings - 1), smooth, memory_budget,
                        f"sphere segments = {segments}, rings = {rings}")
    theta = np.pi * np.arange(1, rings) / rings                     # polar angle of inner rings
    phi = 2 * np.pi * np.arange(segments) / segments
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_pts = np.stack([st * np.cos(phi), ct * np.ones_like(phi), -st * np.sin(phi)], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([[[0, 1, 0]], ring_pts, [[0, -1, 0]]]) * r + c
    top, bottom = 0, len(vertices) - 1
    idx = 1 + np.arange((rings - 1) * segments).reshape(rings - 1, segments)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.full(segments, top), idx[0], nxt[0]], axis=1)]
    for i in range(rings - 2):
        a, b, c2, d = idx[i], idx[i + 1], nxt[i + 1], nxt[i]
        faces += [np.stack([a, b, c2], axis=1), np.stack([a, c2, d], axis=1)]
    faces.append(np.stack([idx[-1], np.full(segments, bottom), nxt[-1]], axis=1))
    mesh = Mesh(vertices, np.concatenate(faces), closed=True)
    return mesh if smooth else mesh.faceted()


def cylinder(center=(0.0, 0.0, 0.0), radius=1.0, height=1.0, axis=(0.0, 1.0, 0.0), *,
             segments=48, smooth=True, memory_budget=None) -> Mesh:
    """A closed cylinder around ``axis`` through ``center`` (its midpoint), with flat caps.

    The side has radial normals (smooth) or face normals (not smooth); the caps are
    flat polygons with their own vertices, so the rim stays a sharp edge. A
    tessellation estimated beyond ``memory_budget`` (:mod:`raster.budget`) is refused.
    """
    c = validate.vector(center, "cylinder center")
    r = validate.number(radius, "cylinder radius", low=0, low_open=True)
    h = validate.number(height, "cylinder height", low=0, low_open=True)
    validate.reach(c, r + h, "cylinder radius")
    w = validate.direction(axis, "cylinder axis")
    segments = validate.number(segments, "cylinder segments", low=3, integer=True)
    smooth = validate.boolean(smooth, "cylinder smooth")
    budget.tessellation(4 * segments, smooth, memory_budget, f"cylinder segments = {segments}")
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    phi = 2 * np.pi * np.arange(segments) / segments
    radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v   # counter-clockwise about w
    bottom_ring = c - 0.5 * h * w + r * radial
    top_ring = c + 0.5 * h * w + r * radial
    k = np.arange(segments)
    n = (k + 1) % segments
    # side: vertices 0..S-1 bottom, S..2S-1 top
    side_faces = np.concatenate([np.stack([k, n, segments + n], 1), np.stack([k, segments + n, segments + k], 1)])
    # caps: their own rings plus a centre vertex each
    base = 2 * segments
    top0, bot0 = base, base + segments
    top_centre, bot_centre = base + 2 * segments, base + 2 * segments + 1
    top_faces = np.stack([np.full(segments, top_centre), top0 + k, top0 + n], 1)
    bot_faces = np.stack([np.full(segments, bot_centre), bot0 + n, bot0 + k], 1)
    vertices = np.concatenate([bottom_ring, top_ring, top_ring, bottom_ring,
                               [c + 0.5 * h * w], [c - 0.5 * h * w]])
    normals = np.concatenate([radial, radial, np.tile(w, (segments, 1)), np.tile(-w, (segments, 1)), [w], [-w]])
    faces = np.concatenate([side_faces, top_faces, bot_faces])
    polygons = np.concatenate([np.arange(2 * segments) % segments, np.full(segments, segments),
                               np.full(segments, segments + 1)])
    mesh = Mesh(vertices, faces, normals, polygons=polygons, closed=True)
    return mesh if smooth else mesh.faceted()


#: Mesh file formats read (through trimesh).
MESH_FORMATS = (".ply", ".obj", ".stl", ".off", ".glb", ".gltf")


def load(path) -> Mesh:
    """A mesh from a PLY, OBJ, STL, OFF or glTF file (read by trimesh; a file of several
    parts is joined into one mesh). Vertex normals in the file are used as given; faces
    with more than three vertices are triangulated, and adjacent coplanar triangles form
    one polygon for flat shading."""
    path = Path(path)
    if path.suffix.lower() not in MESH_FORMATS:
        raise SceneError(f"{path}: expected a mesh file ({', '.join(MESH_FORMATS)})")
    if path.is_dir():
        raise SceneError(f"{path}: is a directory, not a mesh file")
    if not path.is_file():
        raise SceneError(f"{path}: mesh file not found")
    import trimesh

    try:
        data = trimesh.load(path, process=False)
        if isinstance(data, trimesh.Scene):
            data = data.to_geometry()
    except Exception as exc:  # trimesh's readers raise many kinds; report them as one
        raise SceneError(f"{path}: cannot read mesh: {' '.join(str(exc).split())[:200]}") from None
    if not isinstance(data, trimesh.Trimesh) or len(data.faces) == 0:
        raise SceneError(f"{path}: mesh has no triangles")
    try:
        return from_trimesh(data)
    except SceneError as exc:
        raise SceneError(f"{path}: {exc}") from None


def from_trimesh(data) -> Mesh:
    """A :class:`Mesh` from a ``trimesh.Trimesh``: its vertices and faces, its vertex normals if
    it holds given ones (not ones trimesh would compute), polygons from its coplanar facets."""
    vertices = np.asarray(data.vertices, dtype=np.float64)
    faces = np.asarray(data.faces, dtype=np.int64)
    normals = np.asarray(data.vertex_normals, dtype=np.float64) if "vertex_normals" in data._cache else None
    polygons = np.arange(len(faces))
    welded = data.copy()
    welded.merge_vertices(merge_tex=True, merge_norm=True)
    for facet in welded.facets:
        polygons[facet] = facet.min()
    _, polygons = np.unique(polygons, return_inverse=True)
    order = np.argsort(polygons, kind="stable")
    return Mesh(vertices, faces[order], normals, polygons=polygons[order])
