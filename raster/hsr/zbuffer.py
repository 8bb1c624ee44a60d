"""The depth (Z) buffer: every triangle scan-converted, the nearest fragment kept per pixel.

The notes' algorithm with the "sitting at -z looking towards +z" convention: the depth
buffer starts at z_max (infinity), a fragment replaces the stored one when it is
nearer. Each fragment becomes one 64-bit key, its camera depth's float bits above its
triangle index, so the smallest key per pixel is the nearest fragment, ties (equal
depth) going to the lowest triangle index, and the order in which triangles are drawn
cannot change the result. The depth of a fragment is ``1/z = a x + b y + c`` (see
:mod:`raster.rasterize`): 1/z at the centre of the span's first pixel, then the
constant step ``a`` per pixel along the scan line, ``(w(x0) - a x0) + a x``.

Two paths, one arithmetic (the same spans, depths and keys, so the same result):

- large triangles (``LARGE_ROWS`` rows or more, where their bounding boxes hold
  ``TILED_PIXELS`` pixels or more in all) first, front to back (by nearest
  vertex) in batches, tile by tile (``TILE_ROWS`` x ``TILE_COLUMNS`` pixels), with a
  coarse depth per tile, the farthest key it holds: a (triangle, tile) pair whose plane
  cannot come in front of that anywhere on the tile is skipped, the others are evaluated
  densely on the tile. A skipped fragment would have lost the depth test, so the result
  is exact;
- then the small triangles, grouped by their number of rows and drawn in chunks that
  fit the processor's cache: the spans of a chunk on one dense (row, triangle) grid (or
  row after row, where that grid would be more than ``PADDED`` times the rows), then the
  fragments column by column, ``np.minimum.at`` keeping the smallest key per pixel.

Timings: ``raster bench`` (:mod:`raster.bench`).
"""

from __future__ import annotations

import numpy as np

from ..arrays import clipped_extent, expand
from ..errors import SceneError
from ..fragments import Fragments
from . import depthkey
from .depthkey import span_base
from .rasterize import inverse_depth_planes, row_groups, row_range, row_spans, triangle_rows
from .registry import Method

#: Triangles with at least this many rows (in the image) take the tiled path with early
#: rejection.
LARGE_ROWS = 64
#: Large triangles whose bounding boxes (within the image) hold fewer pixels than this in
#: all take the small path instead: there the tiled path's set-up costs more than it saves.
TILED_PIXELS = 1 << 17
#: Tile size in pixels of the tiled path and of its coarse depth.
TILE_ROWS, TILE_COLUMNS = 16, 32
#: Spans (triangles x rows) per chunk of small triangles: the temporaries stay in the
#: processor's last-level cache, and a chunk's fixed cost (some 60 array operations) is paid
#: seldom.
CHUNK_SLOTS = 1 << 17
#: Small triangles of a few rows are drawn with the next size's while that adds at most
#: this many (empty) rows: fewer, larger array operations.
MERGE_ROWS = 1 << 14
#: A group of small triangles whose grid of slots would be more than this many times their rows
#: takes its triangles' rows one after another.
PADDED = 1.1
#: Fragment columns are drawn one step each while this many spans reach them.
STEP_SPANS = 2048
#: Pixels decoded together (keeps the decode in cache).
DECODE_PIXELS = 1 << 16
#: Tiles drawn together on the tiled path (keeps the temporaries in cache).
TILES_PER_PART = 512


def visible_triangles(scene, geometry):
    """The Z-buffer as a hidden-surface method: (H, W) triangle per pixel and statistics.

    Statistics: ``small_triangles`` and ``large_triangles`` (the two paths),
    ``fragments`` (drawn on the small path), ``tiles_drawn`` and ``tiles_skipped``
    ((triangle, tile) pairs of the large path evaluated or rejected by the coarse depth).
    """
    width, height = scene.camera.size
    buffer = _drawn(geometry.xy, geometry.depth, width, height)
    return buffer.decode(depth=False), dict(buffer.stats)


def visible(scene, geometry) -> Fragments:
    """The Z-buffer's fragments: one per covered pixel, read from the depth buffer directly."""
    width, height = scene.camera.size
    buffer = _drawn(geometry.xy, geometry.depth, width, height)
    pixel, triangle = buffer.covered()
    return Fragments(width, height, pixel, triangle, stats=dict(buffer.stats))


def resolve(xy, depth, width, height) -> np.ndarray:
    """Z-buffer visibility of image-space triangles.

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates; depth : (T, 3) camera z (> 0) of the vertices.

    Returns
    -------
    (H, W) int64 index of the triangle seen at each pixel centre, -1 where none.
    """
    _check(xy, depth, width, height)
    return _drawn(xy, depth, width, height).decode(depth=False)


def resolve_depth(xy, depth, width, height) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffer visibility and the depth buffer.

    Returns
    -------
    triangle : (H, W) int64 as :func:`resolve`.
    z : (H, W) float64 camera z of the visible fragment, decoded from its key (rounded down
        by less than 2**(dropped - 52) relative, see :func:`raster.hsr.depthkey.layout`); inf
        where no triangle is seen.
    """
    _check(xy, depth, width, height)
    return _drawn(xy, depth, width, height).decode()


def depth_keys(xy, depth, width, height) -> "KeyBuffer":
    """Z-buffer visibility's depth buffer alone, kept as keys (what a shadow map draws): its
    depths by :meth:`KeyBuffer.depths`."""
    _check(xy, depth, width, height)
    return _drawn(xy, depth, width, height)


def _check(xy, depth, width, height):
    xy, depth = np.asarray(xy), np.asarray(depth)
    if xy.ndim != 3 or xy.shape[1:] != (3, 2) or depth.shape != xy.shape[:2]:
        raise SceneError(f"zbuffer: expected xy (T, 3, 2) and depth (T, 3), got {xy.shape} and {depth.shape}")
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in (width, height)):
        raise SceneError(f"zbuffer: expected a positive integer width and height, got {width!r}, {height!r}")


def _drawn(xy, depth, width, height) -> KeyBuffer:
    buffer = KeyBuffer(width, height, depthkey.layout(max(len(xy), 1)))
    draw(buffer, xy, depth)
    return buffer


class KeyBuffer:
    """The depth buffer of keys: (H', W') uint64, ``empty`` (:func:`raster.hsr.depthkey.empty`)
    where nothing was drawn.

    The image padded to whole ``TILE_ROWS`` x ``TILE_COLUMNS`` tiles; ``tiled`` views it
    as (tile row, row in tile, tile column, column in tile). ``layout`` is the key layout
    (index bits, dropped bits) of :func:`raster.hsr.depthkey.layout`.
    """

    def __init__(self, width, height, layout):
        self.width, self.height, self.layout = width, height, layout
        self.tiles_x, self.tiles_y = -(-width // TILE_COLUMNS), -(-height // TILE_ROWS)
        self.empty = depthkey.empty(layout)
        self.keys = np.full((self.tiles_y * TILE_ROWS, self.tiles_x * TILE_COLUMNS), self.empty, dtype=np.uint64)
        self.tiled = self.keys.reshape(self.tiles_y, TILE_ROWS, self.tiles_x, TILE_COLUMNS)
        self.stats = dict.fromkeys(("small_triangles", "large_triangles", "fragments", "tiles_drawn",
                                    "tiles_skipped"), 0)

    def decode(self, depth=True):
        """(H, W) int64 triangle index of each pixel's key (-1 where nothing was drawn) and, with
        ``depth``, (H, W) float64 camera z (inf where nothing was drawn) decoded in place of the keys.

        Done in blocks of ``DECODE_PIXELS`` so that the keys are read from memory once.
        """
        keys = self.keys if self.keys.shape == (self.height, self.width) else \
            np.ascontiguousarray(self.keys[:self.height, :self.width])
        flat = keys.reshape(-1)
        triangle = np.empty(flat.shape, dtype=np.int64)
        ids = triangle.view(np.uint64)
        for start in range(0, len(flat), DECODE_PIXELS):
            block = flat[start:start + DECODE_PIXELS]
            depthkey.triangle(block, self.layout, out=ids[start:start + DECODE_PIXELS])
            if depth:
                depthkey.depth_in_place(block, self.layout)
        triangle = triangle.reshape(keys.shape)
        return (triangle, keys.view(np.float64)) if depth else triangle

    def depths(self, out=None) -> np.ndarray:
        """(H, W) float64 camera z of the keys (rounded down as in :func:`resolve_depth`), inf
        where nothing was drawn, into ``out`` if given; the keys are kept."""
        out = np.empty((self.height, self.width)) if out is None else out
        return depthkey.depth(self.keys[:self.height, :self.width], self.layout, out)

    def covered(self) -> tuple[np.ndarray, np.ndarray]:
        """The pixels (row * width + column, ascending) where a fragment was kept, and their
        triangles (int64)."""
        keys = self.keys if self.keys.shape == (self.height, self.width) else \
            np.ascontiguousarray(self.keys[:self.height, :self.width])
        flat = keys.reshape(-1)
        pixel = np.flatnonzero(flat != self.empty)
        triangle = flat.take(pixel, mode="clip")
        return pixel, depthkey.triangle(triangle, self.layout, out=triangle)


def draw(buffer: KeyBuffer, xy, depth) -> None:
    """Draw image-space triangles into an empty ``buffer``: the large ones tiled, then the small ones."""
    layout = buffer.layout
    first, last = row_range(xy, buffer.height)
    rows = last - first
    large = np.flatnonzero(rows >= LARGE_ROWS)
    if len(large) and _box_pixels(xy.take(large, axis=0), rows[large], buffer.width) >= TILED_PIXELS:
        buffer.stats["large_triangles"] += len(large)
        _draw_large(buffer, xy, depth, large, first, rows, layout)
        rows[large] = 0                                     # drawn
    small = np.flatnonzero(rows)
    buffer.stats["small_triangles"] += len(small)
    _draw_small(buffer, xy, depth, small, first[small], rows[small], layout)


def _box_pixels(xy, rows, width) -> int:
    """The pixels of the bounding boxes of triangles ``xy`` (T, 3, 2) with ``rows`` rows in the image."""
    return int((clipped_extent(xy[..., 0], width) * rows).sum())


def _draw_small(buffer, xy, depth, small, first, rows, layout):
    """Resolve triangles ``small`` (with their ``first`` row and ``rows`` rows) into ``buffer``.

    Triangles are grouped by their number of rows (see :func:`raster.rasterize.row_groups`)
    and drawn in chunks of about ``CHUNK_SLOTS`` spans, so the temporaries stay in cache. A
    group's spans are found on a grid of (row, triangle) slots as many rows high as its
    largest triangle, or, where that grid would hold more than ``PADDED`` times its
    triangles' rows, row after row with no padding.
    """
    flat, stride = buffer.keys.reshape(-1), buffer.keys.shape[1]
    for group, most in row_groups(rows, merge=MERGE_ROWS):
        total = int(rows[group].sum())
        if len(group) * most > PADDED * total:
            bounds = rows[group].cumsum().searchsorted(np.arange(CHUNK_SLOTS, total, CHUNK_SLOTS))

            def spans(corners, part):
                return _row_spans(corners, first[part], rows[part], buffer.width)
        else:
            bounds = range(CHUNK_SLOTS // most or 1, len(group), CHUNK_SLOTS // most or 1)

            def spans(corners, part):
                return _grid_spans(corners, most, buffer.width, buffer.height)
        bounds = np.unique([0, *bounds, len(group)])
        for start, stop in zip(bounds[:-1], bounds[1:]):
            part = group[start:stop]
            tri = small[part]
            corners = xy.take(tri, axis=0)                      # take: faster than xy[tri]
            buffer.stats["fragments"] += _draw_spans(flat, stride, corners, depth.take(tri, axis=0), tri,
                                                     spans(corners, part), layout)


def _grid_spans(corners, rows, width, height):
    """Spans of triangles on a grid of ``rows`` x T slots (:func:`raster.rasterize.row_spans`):
    x0 and x1 over the slots (flat), and a function giving the (triangle, row) of slots."""
    first, x0, x1 = row_spans(corners, rows, width, height)

    def locate(slot):
        k, triangle = np.divmod(slot, len(first))
        return triangle, first[triangle] + k
    return x0.ravel(), x1.ravel(), locate


def _row_spans(corners, first, rows, width):
    """Spans of triangles row after row (:func:`raster.rasterize.triangle_rows`), as :func:`_grid_spans`."""
    triangle, row, x0, x1 = triangle_rows(corners, first, rows, width)
    return x0, x1, lambda slot: (triangle[slot], row[slot])


def _draw_spans(flat, stride, corners, depth, tri, spans, layout) -> int:
    """Draw the ``spans`` (:func:`_grid_spans`) of triangles ``tri`` (``corners`` and ``depth``
    their vertices' image coordinates and camera z) into the flat key buffer; returns the fragments.

    The spans are put in order of length, longest first, so that the spans with a k-th
    fragment are a leading slice. While that slice is long, fragment k of all of them
    is drawn in one step with no gather; the remaining fragments of the longest spans
    are drawn together.
    """
    x0, x1, locate = spans
    length = x1 - x0
    longest = int(length.max())
    if longest == 0:
        return 0
    having = (len(length) - np.bincount(length).cumsum())[:longest]        # spans longer than k
    key = np.subtract(longest, length, dtype=np.uint8 if longest < 256 else np.uint16 if longest < 1 << 16 else
                      np.int64, casting="unsafe")
    order = key.argsort(kind="stable")[:having[0]]                         # radix sort on small keys
    triangle, row = locate(order)
    x0 = x0[order]
    column = x0.astype(np.float64)
    a, b, c = (p[triangle] for p in inverse_depth_planes(corners, depth))
    base = span_base((a, b, c), row, x0, column)
    start = row * stride + x0
    key_tri = depthkey.index(tri).take(triangle)
    steps = max(1, int(np.count_nonzero(having >= STEP_SPANS)))
    for k in range(steps):
        n = having[k]
        inv_z = column[:n] + k
        inv_z *= a[:n]
        inv_z += base[:n]
        np.minimum.at(flat[k:], start[:n], depthkey.encode(inv_z, key_tri[:n], layout))   # pixel start + k
    rest = having[steps:]
    if len(rest) and rest[0]:
        k = np.arange(steps, longest).repeat(rest)
        span = np.arange(len(k)) - (rest.cumsum() - rest).repeat(rest)
        inv_z = a[span] * (x0[span] + k)
        inv_z += base[span]
        np.minimum.at(flat, start[span] + k, depthkey.encode(inv_z, key_tri[span], layout))
    return int(having.sum())


def _draw_large(buffer, xy, depth, large, first, rows, layout):
    """Resolve triangles ``large`` (with their ``first`` row and ``rows`` rows) into ``buffer``
    tile by tile, front to back, with early rejection.

    Batches of 2, 4, ... up to 64 triangles in order of their nearest vertex. The
    coarse depth of a tile, ``farthest``, is the depth part of its largest key, kept from
    the moment a large triangle is drawn on it (before that the tile rejects nothing). A
    (triangle, tile) pair is skipped when the plane's largest 1/z over the tile's pixel
    centres, plus a margin far above the rounding of the fragments' own arithmetic, puts
    every fragment behind ``farthest``.
    """
    index_bits = layout[0]
    farthest = np.full(buffer.tiles_y * buffer.tiles_x, buffer.empty >> np.uint64(index_bits))
    fresh = np.ones(buffer.tiles_y * buffer.tiles_x, dtype=bool)        # tiles nothing was drawn on
    order = large[np.argsort(depth[large].min(axis=1), kind="stable")]
    planes = inverse_depth_planes(xy.take(order, axis=0), depth.take(order, axis=0))
    half_x, half_y = 0.5 * (TILE_COLUMNS - 1), 0.5 * (TILE_ROWS - 1)
    reach_x, reach_y = buffer.keys.shape[1] + 1, buffer.keys.shape[0] + 1
    start, size = 0, 2
    while start < len(order):
        batch = np.arange(start, min(start + size, len(order)))
        table = _SpanTable(xy.take(order[batch], axis=0), first[order[batch]], rows[order[batch]],
                           tuple(p[batch] for p in planes), buffer)
        local, tile_y, tile_x = table.tiles()
        a, b, c = (p[batch[local]] for p in planes)
        tile = tile_y * buffer.tiles_x + tile_x
        if start:                                   # the first batch: no tile holds a key yet
            w_max = (a * (tile_x * TILE_COLUMNS + 0.5 + half_x) + b * (tile_y * TILE_ROWS + 0.5 + half_y) + c
                     + np.abs(a) * half_x + np.abs(b) * half_y
                     + 1e-12 * (np.abs(a) * reach_x + np.abs(b) * reach_y + np.abs(c)))
            with np.errstate(divide="ignore"):
                nearest = (1.0 / w_max).view(np.uint64) >> np.uint64(index_bits)
            keep = np.flatnonzero((w_max <= 0) | (nearest <= farthest[tile]))
        else:
            keep = np.arange(len(tile))
        start, size = start + size, min(2 * size, 64)
        buffer.stats["tiles_drawn"] += len(keep)
        buffer.stats["tiles_skipped"] += len(tile) - len(keep)
        if len(batch) > 1:
            # Triangles of the batch sharing a tile are drawn in rounds, one of each per round.
            keep = keep[tile[keep].argsort(kind="stable")]
            t = tile[keep]
            rank = np.arange(len(t)) - np.searchsorted(t, t)
            keep = keep[rank.argsort(kind="stable")]
            rounds = np.cumsum(np.bincount(rank))
        else:
            rounds = [len(keep)]
        last = start >= len(order)
        begin = 0
        for end in rounds:
            for part in range(begin, end, TILES_PER_PART):
                k = keep[part:min(part + TILES_PER_PART, end)]
                _draw_tiles(buffer, None if last else farthest, fresh, table, local[k], tile_y[k], tile_x[k],
                            tile[k], a[k], order[batch[local[k]]], layout)
            begin = end


class _SpanTable:
    """A batch of large triangles' spans in dense (triangle, row) tables; x1 = 0 off the triangle."""

    def __init__(self, xy, first, rows, planes, buffer):
        triangle, row, x0, x1 = triangle_rows(xy, first, rows, buffer.width)
        x1 *= x1 > x0
        self.rows, self.columns = buffer.keys.shape
        cell = triangle * self.rows + row
        self.x0, self.x1 = np.zeros((2, len(xy), self.rows), dtype=np.int64)
        self.base = np.ones((len(xy), self.rows))
        for table, value in ((self.x0, x0), (self.x1, x1), (self.base, span_base(tuple(p[triangle] for p in planes),
                                                                                   row, x0))):
            np.put(table, cell, value)

    def tiles(self):
        """(triangle, tile row, tile column) of every tile holding part of a triangle's spans."""
        n = len(self.x0)
        lo = np.where(self.x1 > self.x0, self.x0, self.columns).reshape(n, -1, TILE_ROWS).min(axis=2)
        hi = self.x1.reshape(n, -1, TILE_ROWS).max(axis=2)
        local, tile_y = np.nonzero(hi > lo)
        first = lo[local, tile_y] // TILE_COLUMNS
        run, offset = expand((hi[local, tile_y] - 1) // TILE_COLUMNS - first + 1)
        return local[run], tile_y[run], first[run] + offset


def _draw_tiles(buffer, farthest, fresh, table, local, tile_y, tile_x, tile, a, tri, layout):
    """Dense keys of triangles on distinct tiles, empty outside their spans, then the depth test.

    ``farthest`` (None after the last batch) gets the tiles' new coarse depth. Tiles still
    ``fresh`` (all empty) take the keys as they are.
    """
    left = tile_x * TILE_COLUMNS
    cell = (local * table.rows + tile_y * TILE_ROWS)[:, None] + np.arange(TILE_ROWS)   # (tile, row) in the tables
    lo, hi = (np.minimum(np.maximum(x.take(cell) - left[:, None], 0), TILE_COLUMNS) for x in (table.x0, table.x1))
    # Tiles the triangle covers only in part first: their keys outside the spans are then a slice.
    partial = ~((lo == 0) & (hi == TILE_COLUMNS)).all(axis=1)
    n_partial = int(np.count_nonzero(partial))
    if 0 < n_partial < len(tile):
        first = np.argsort(~partial, kind="stable")
        tile_y, tile_x, tile, a, tri, left, cell = (v[first] for v in (tile_y, tile_x, tile, a, tri, left, cell))
        lo, hi = lo[first[:n_partial]], hi[first[:n_partial]]
    key = table.base.take(cell).repeat(TILE_COLUMNS).reshape(len(tile), TILE_ROWS, TILE_COLUMNS)
    key += (a[:, None] * (left[:, None] + _COLUMNS))[:, None, :]          # 1/z = base + a x
    key = depthkey.encode(key, depthkey.index(tri)[:, None, None], layout)
    if n_partial:
        outside = _OUTSIDE.take(lo * (TILE_COLUMNS + 1) + hi, axis=0)
        np.putmask(key[:n_partial], outside, buffer.empty)
    if fresh[tile].all():
        current = key
    else:
        current = buffer.tiled[tile_y, :, tile_x, :]
        np.minimum(current, key, out=current)
    buffer.tiled[tile_y, :, tile_x, :] = current
    fresh[tile] = False
    if farthest is not None:
        farthest[tile] = current.max(axis=(1, 2)) >> np.uint64(layout[0])


_COLUMNS = np.arange(TILE_COLUMNS)
#: Row ``lo * (TILE_COLUMNS + 1) + hi``: the columns of a tile's row outside the span [lo, hi).
_OUTSIDE = ~((_COLUMNS >= np.arange(TILE_COLUMNS + 1)[:, None, None])
             & (_COLUMNS < np.arange(TILE_COLUMNS + 1)[None, :, None])).reshape(-1, TILE_COLUMNS)


METHOD = Method("zbuffer", visible, "depth buffer: every triangle scan-converted, the nearest "
                "fragment kept per pixel by its depth key", cost=1.0)
