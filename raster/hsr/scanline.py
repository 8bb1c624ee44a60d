"""The scan-line method for hidden surfaces: edge table, active edge table, polygon table.

The notes' three tables, for the image-space triangles:

- the edge table (ET, :class:`EdgeTable`): per non-horizontal edge, x at its upper end
  (the end with the smaller y; image y points down), ``y_max``, ``dx = 1/m``, the edge
  id and a pointer to its polygon; bucketed by the first scan line the edge crosses;
- the active edge table (AET, :func:`active_edges`): the edges crossing the current
  scan line, in order of increasing x;
- the polygon table (PT, :class:`PolygonTable`): per polygon its plane coefficients
  and its in/out flag.

Along a scan line the crossings cut the row into spans. The in/out flag of a polygon
turns on at its left crossing and off at its right one; vectorized, the flags are a
running count of polygons "in" (``+1`` at a left crossing, ``-1`` at a right one) and a
running sum of their ids, so a span with one flag on names its polygon without any
depth computation. Only spans with two or more flags on compare depths, from the plane
equations.

Blocks of scan lines. The method is sequential in y, but one Python iteration per scan
line costs about a hundred NumPy calls (some 150 us) whatever the row holds, and that
was nearly all of the time: on W1 of ``raster bench`` (512 rows, 7k triangles) 16 times
the Z-buffer's. So the AET is advanced a block of scan lines per Python iteration, and
every step below is done for all rows of a block at once. The rows are cut into blocks
of equal numbers of (edge, row) crossings, about ``BLOCK_CROSSINGS`` (1 block on W1, 3
on W2): fewer, larger blocks make fewer calls but arrays that no longer stay in the
processor's cache. On W1 and W2 the time changes by a few per cent between 24k and 48k
crossings per block; one block for all of W2 (143k) takes about 40 % more.

- The AET is carried from block to block in the order of the polygons' left crossings
  on the block's last row (the order of the row's spans); the edges that leave (after
  ``y_max``) are dropped and the ET's buckets of the block's rows are merged in at their
  x (``searchsorted``).
- Each polygon crosses a row exactly twice, at its long edge (top to bottom vertex) and
  at one short edge (the upper one above the middle vertex's row, the lower one from
  it). The AET carries the long edges and reaches the short one through the polygon
  (edge ids ``3 p + kind``), so the two crossings of a (polygon, row) are made side by
  side, the left one first: the in/out flags need no search.
- The crossings of all rows, each at its exact x, are generated row by row in the
  carried AET's order and sorted by (row, x) in one stable sort, the block form of the
  textbook's re-sorting of an almost-sorted AET: only polygons that entered inside the
  block and edges that crossed are out of place, which a stable sort (a timsort)
  profits from (on W1 it takes a tenth of its time on shuffled input). Equal crossings
  keep that order: the two of one polygon in order of ``dx`` (their order just below
  the row), otherwise the AET's.
- The flags are running counts and sums over the whole block (they are back to 0 after
  every row's last crossing), and the deep spans of all its rows are resolved together.

Coherence. Between scan lines every active x advances by ``dx``: a crossing's
incremental x is ``x + k dx`` on the k-th row after the edge's first, the recurrence
``x += dx`` in closed form (:meth:`_Block.incremental_x`). When a row's AET order is the
previous row's (tried only on rows where no edge enters or leaves, for all rows of a
block at once and across blocks), its spans have the previous row's structure (which
polygons are "in" in each span), and the plain method reuses each span's visible
polygon without computing any depth (the notes' "scan line 3 has the same active list
of edges as scan line 2"), deciding a span at the first row of the run where it is not
empty. The structure itself comes from the block's running sums for every row alike:
in this form taking it from the previous row would cost as much as computing it.

Exactness. The incremental x differs from the Z-buffer's crossing in the last bits
(measured in the statistics), and a last-bit difference moves a pixel centre in or out
of a span, so where coverage is decided the crossing is taken from the ET as
``x + (y_c - y) dx`` (:meth:`EdgeTable.crossing`), which is :func:`raster.rasterize.edge_x`'s
expression bit for bit: a polygon's span on a row covers exactly the pixel centres the
Z-buffer's span covers. Depths are reciprocal depths ``1/z = a x + b y + c``, evaluated
with the Z-buffer's arithmetic (1/z at the start of the polygon's span on the row, then
the step ``a`` per pixel) and compared as the Z-buffer's keys (the camera depth's float
bits, ties to the lowest triangle index). On any span, the nearest surface ``max_i w_i(x)``
of linear functions is convex, so a polygon that is nearest at both ends of a span is
nearest over the whole span. The plain textbook method compares depths once, at the
first pixel of the span, which is exact while polygons do not interpenetrate. With
``split_intersections`` the nearest polygon is found at both ends; where they differ the
depth order changed inside the span, and the span is split at the intersection of the
two planes (the column where the right one becomes nearer) and both halves are checked
again, until each piece has one nearest polygon. The result is then the Z-buffer's
triangle at every pixel centre, including the tie rule; the one exception is
floating-point near-ties inside a span (coplanar polygons whose planes differ only by
rounding), where the Z-buffer's per-pixel choice flickers ("z-fighting") and the scan
line's per-span choice does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arrays import ranges
from ..errors import SceneError
from . import depthkey
from .rasterize import first_centre, fragments, inverse_depth_planes, sorted_vertices
from .registry import Method, opaque

#: Edge kinds: edge id = 3 * polygon + kind, with the polygon's vertices sorted by y
#: (then x): 0 runs from the top to the bottom vertex, 1 from the top to the middle
#: one, 2 from the middle to the bottom one.
LONG, UPPER, LOWER = 0, 1, 2

#: Crossings (edge, row) per block of scan lines advanced together (see the module
#: docstring); a block holds at least one row.
BLOCK_CROSSINGS = 3 << 14


@dataclass
class EdgeTable:
    """The edge table: one entry per edge that crosses the centre line of some image row.

    x, y : (E,) float, the edge's upper end point (smaller y), in pixels.
    y_max : (E,) float, y of its lower end point.
    dx : (E,) float, 1/m = change of x per unit of y (per scan line).
    id : (E,) int, edge id ``3 * polygon + kind`` (see LONG, UPPER, LOWER).
    polygon : (E,) int, pointer into the polygon table (the image-space triangle).
    first, last : (E,) int, the rows [first, last) whose centres ``j + 1/2`` lie in
        ``y <= j + 1/2 < y_max``, clipped to the image. Horizontal edges cross no row and
        are left out. Entries are sorted by ``first`` (the ET's buckets), then by the
        crossing x on that row, then by ``dx`` (entries equal in all three, an edge
        shared by two polygons, in no particular order).
    """

    x: np.ndarray
    y: np.ndarray
    y_max: np.ndarray
    dx: np.ndarray
    id: np.ndarray
    polygon: np.ndarray
    first: np.ndarray
    last: np.ndarray

    def __len__(self):
        return len(self.id)

    def crossing(self, edges, row) -> np.ndarray:
        """Exact x where ET entries ``edges`` cross the centre line of ``row``.

        ``x + (row + 1/2 - y) * dx``: the expression of :func:`raster.rasterize.edge_x`,
        so the value is bit-identical to the Z-buffer's.
        """
        return self.x[edges] + ((row + 0.5) - self.y[edges]) * self.dx[edges]


@dataclass
class PolygonTable:
    """The polygon table: one row per image-space triangle (its index is the polygon id).

    a, b, c : (T,) the plane in image space, ``1/z = a x + b y + c`` (x, y in pixels, z the
        camera depth): the notes' ``A x + B y + C w + D = 0`` for the reciprocal depth
        ``w = 1/z``, with ``A = a, B = b, C = -1, D = c`` (:meth:`coefficients`).
        Larger ``1/z`` is nearer.

    The in/out flag and the depth along a scan line belong to a (polygon, row): a block
    of scan lines holds them per occurrence (:meth:`_Block.flags`, :class:`_Spans`'s
    ``pair_depth``). The shading information (object, material, normals) is reached
    through the id: the surface record looks up the source triangle of the chosen
    image-space triangle.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def coefficients(self) -> np.ndarray:
        """(T, 4) plane coefficients (A, B, C, D) with ``A x + B y + C / z + D = 0``."""
        return np.stack([self.a, self.b, -np.ones_like(self.a), self.c], axis=1)


def edge_table(xy, width, height) -> EdgeTable:
    """Build the ET of image-space triangles ``xy`` (T, 3, 2) for a width x height image."""
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)               # top, middle, bottom vertex
    row_a, row_m, row_b = (first_centre(y.copy(), height) for y in (ya, ym, yb))
    # Per edge id: the upper end (x0, y0), the lower end's y, the rows [first, last).
    first, last = _by_kind(row_a, row_a, row_m), _by_kind(row_b, row_m, row_b)
    x0, y0, y1 = _by_kind(xa, xa, xm), _by_kind(ya, ya, ym), _by_kind(yb, ym, yb)
    with np.errstate(divide="ignore", invalid="ignore"):        # horizontal edges, left out below
        dx = (_by_kind(xb, xm, xb) - x0) / (y1 - y0)
        x_first = x0 + ((first + 0.5) - y0) * dx
    edges = np.flatnonzero(last > first)
    # By (first, x) in one quicksort of the float key first * S + (x - min), S a power of
    # two above the range of x, which sorts like (first, x) unless rounding makes two
    # close x of a bucket equal; that, and equal x that need the order of dx (two edges
    # from a vertex on a row centre), is checked, and then the exact keys are sorted.
    x = x_first[edges]
    low, high = (x.min(), x.max()) if len(x) else (0.0, 0.0)
    scale = 2.0 ** np.ceil(np.log2(high - low + 1))
    order = edges[np.argsort(first[edges] * scale + (x - low))]
    f, x, d = first[order], x_first[order], dx[order]
    same = f[1:] == f[:-1]
    if (np.any(f[1:] < f[:-1]) or np.any(same & (x[1:] < x[:-1]))
            or np.any(same & (x[1:] == x[:-1]) & (d[1:] < d[:-1]))):
        order = edges[np.lexsort((dx[edges], x_first[edges], first[edges]))]
        f, d = first[order], dx[order]
    return EdgeTable(x=x0[order], y=y0[order], y_max=y1[order], dx=d, id=order, polygon=order // 3, first=f,
                     last=last[order])


def _by_kind(long, upper, lower):
    """(3T,) per edge id ``3 * polygon + kind``: the polygons' values for kinds LONG, UPPER, LOWER."""
    out = np.empty((len(long), 3), dtype=long.dtype)
    out[:, LONG], out[:, UPPER], out[:, LOWER] = long, upper, lower
    return out.ravel()


def polygon_table(xy, depth) -> PolygonTable:
    """Build the PT of image-space triangles ``xy`` (T, 3, 2) with camera depths (T, 3)."""
    return PolygonTable(*inverse_depth_planes(xy, depth))


def _stable_order(keys, bound) -> np.ndarray:
    """Stable argsort of integer ``keys`` in [0, bound]: a radix sort where they fit 8 or 16 bits."""
    small = np.uint8 if bound < 1 << 8 else np.uint16 if bound < 1 << 16 else None
    return np.argsort(keys if small is None else keys.astype(small), kind="stable")


@dataclass
class _Block:
    """The AETs of scan lines ``first`` .. ``last - 1``, advanced together.

    The crossings of all its rows, in order of (row, x): ``x`` (2N,) the exact crossing,
    its ET entry from :meth:`edges`; row ``first + j`` holds crossings
    ``row_start[j]:row_start[j + 1]`` (its AET).
    The N occurrences (polygon, row), two crossings each: ``polygon``, ``row`` (N,); the
    ET entries of its ``long`` and ``short`` edge and ``short_left``, the short one is the
    left crossing; ``x_left`` (N,) the x of the left crossing. ``order`` (2N,): crossing k
    is the ``order[k] % 2``-th (0: left) of occurrence ``order[k] // 2``, its
    ``occurrence``, and ``sign`` (2N,) is +1 at a left crossing, -1 at a right one.
    ``steady`` (rows,): no edge enters or leaves the AET on the row (the previous row's
    edges cross it).
    """

    first: int
    last: int
    row_start: np.ndarray
    x: np.ndarray
    occurrence: np.ndarray
    sign: np.ndarray
    polygon: np.ndarray
    row: np.ndarray
    long: np.ndarray
    short: np.ndarray
    short_left: np.ndarray
    x_left: np.ndarray
    order: np.ndarray
    steady: np.ndarray

    def edges(self, crossings=slice(None)) -> np.ndarray:
        """The ET entries of ``crossings`` (an index into the crossings)."""
        order = self.order[crossings]
        occurrence, right = order >> 1, (order & 1).astype(bool)
        return np.where(right == self.short_left[occurrence], self.long[occurrence], self.short[occurrence])

    def flags(self):
        """The PT's in/out flag of each occurrence: on from crossing ``flag_on`` to ``flag_off`` (N,) each."""
        position = np.empty_like(self.order)
        position[self.order] = np.arange(len(self.order))
        return position[0::2], position[1::2]

    def incremental_x(self, et: EdgeTable) -> np.ndarray:
        """(2N,) the crossings' x by the recurrence ``x += dx`` (see :func:`_incremental`)."""
        return _incremental(et, self.edges(), self.row[self.occurrence])


def _blocks(et: EdgeTable, height: int, crossings: int):
    """The AET advanced over rows 0 .. height-1 a block of rows (about ``crossings`` crossings) at a time.

    Yields a :class:`_Block` per block.
    """
    n = len(et)
    polygons = int(et.polygon.max()) + 1 if n else 0
    edge_of = np.full((polygons, 3), -1, dtype=np.int64)        # polygon -> its ET entries by kind
    edge_of.ravel()[et.id] = np.arange(n)
    long_of, lower_of = edge_of[:, LONG], edge_of[:, LOWER]
    # Per polygon its short edges (upper, lower); the lower one is in the AET from row ``middle`` on.
    short_of = edge_of[:, [UPPER, LOWER]]
    middle = np.where(lower_of >= 0, et.first[lower_of], et.last[long_of])
    x_first = et.crossing(slice(None), et.first)
    enter, leave = np.bincount(et.first, minlength=height + 1), np.bincount(et.last, minlength=height + 1)
    steady = enter + leave == 0
    total = np.cumsum(np.cumsum(enter - leave)[:height])         # crossings in rows 0 .. j
    blocks = max(1, round(int(total[-1]) / crossings))           # of equal size, about ``crossings``
    ends = np.searchsorted(total, int(total[-1]) * np.arange(1, blocks) / blocks) + 1
    bounds = np.unique(np.concatenate([[0], np.minimum(ends, height), [height]]))
    longs = np.flatnonzero(et.id - 3 * et.polygon == LONG)       # in ET order: by first row
    bucket = np.searchsorted(et.first[longs], bounds)
    aet, aet_x = np.zeros(0, dtype=np.int64), np.zeros(0)
    for k in range(len(bounds) - 1):
        first, last = int(bounds[k]), int(bounds[k + 1])
        entering = longs[bucket[k]:bucket[k + 1]]
        entering = entering[np.argsort(x_first[entering], kind="stable")]
        aet = np.insert(aet, np.searchsorted(aet_x, x_first[entering]), entering)
        block = _block(et, aet, first, last, short_of, middle, steady[first:last])
        yield block
        # Carried on: the long edges of the polygons on the last row that cross the next
        # row, in order of the polygons' left crossings (the order of the row's spans).
        tail = slice(block.row_start[-2], block.row_start[-1])
        left = block.sign[tail] > 0
        edge = long_of[block.polygon[block.occurrence[tail][left]]]
        stay = et.last[edge] > last
        aet, aet_x = edge[stay], block.x[tail][left][stay]


def _incremental(et: EdgeTable, edges, row):
    """x of ET entries ``edges`` on ``row`` by the recurrence ``x += dx`` from their first row.

    In closed form, ``x(first) + k dx`` on row ``first + k``, with ``x(first)`` the exact
    crossing of the first row; it differs from the exact crossing by rounding only.
    """
    start = et.first[edges]
    return et.crossing(edges, start) + (row - start) * et.dx[edges]


def _block(et: EdgeTable, aet, first, last, short_of, middle, steady) -> _Block:
    """The crossings of rows [first, last) of the long edges ``aet`` (in AET order) and their polygons' short edges.

    ``short_of`` (T, 2), ``middle`` (T,): per polygon, its upper and lower edge (ET
    entries) and the row where the lower one takes over.
    """
    start = np.maximum(et.first[aet], first)
    rows = np.minimum(et.last[aet], last) - start
    row = ranges(start, rows)
    long = np.repeat(aet, rows)
    by_row = _stable_order(row - first, last - first)          # row by row, each in AET order
    row, long = row[by_row], long[by_row]
    polygon = et.polygon[long]
    short = short_of[polygon, (row >= middle[polygon]).view(np.int8)]
    x_long, x_short = et.crossing(long, row), et.crossing(short, row)
    short_left = x_short < x_long
    tie = np.flatnonzero(x_short == x_long)                     # the two of a polygon: by dx
    short_left[tie] = et.dx[short[tie]] < et.dx[long[tie]]
    pair_x = np.empty((len(row), 2))
    np.minimum(x_long, x_short, out=pair_x[:, 0])
    np.maximum(x_long, x_short, out=pair_x[:, 1])
    row_start = 2 * np.searchsorted(row, np.arange(first, last + 1))
    order, x = _by_row_and_x(pair_x, row - first, row_start)
    sign = (order & 1).astype(np.int8)
    sign *= -2
    sign += 1
    return _Block(first=first, last=last, row_start=row_start, x=x, occurrence=order >> 1, sign=sign,
                  polygon=polygon, row=row, long=long, short=short, short_left=short_left, x_left=pair_x[:, 0],
                  order=order, steady=steady)


def _by_row_and_x(x, row, row_start):
    """Stable order of crossings ``x`` (N, 2) on rows ``row`` (N,) by (row, x), and x in that order.

    The rows' crossings come in row by row, each row almost sorted, so the stable sort (a
    timsort) is close to linear. One float key ``x - min + row * S``, S a power of two
    above the range of x, sorts like (row, x) except where rounding makes two close x of
    a row equal and they came in the wrong order; that is checked (x may fall only where
    a row begins, at ``row_start``), and then the exact key (row, x) is sorted instead.
    """
    if x.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    low = x[:, 0].min()
    scale = 2.0 ** np.ceil(np.log2(x[:, 1].max() - low + 1))
    if np.isfinite(scale * len(row_start)):
        key = x - low
        key += (row * scale)[:, None]
        order = np.argsort(key.ravel(), kind="stable")
        x_sorted = x.ravel()[order]
        begins = np.zeros(x.size + 1, dtype=bool)
        begins[row_start] = True
        if begins[1:-1][x_sorted[1:] < x_sorted[:-1]].all():
            return order, x_sorted
    key = np.empty(x.shape, dtype=np.complex128)                # compared as (real, imag)
    key.real = row[:, None]
    key.imag = x
    order = np.argsort(key.ravel(), kind="stable")
    return order, x.ravel()[order]


def active_edges(et: EdgeTable, height: int):
    """The AET scan line by scan line.

    Yields ``(row, edges, x, x_incremental)`` for rows 0 .. height-1: the ET entries
    crossing the row in order of increasing exact crossing ``x``, and the same edges'
    incrementally advanced x (``x += dx`` per row since the edge entered, in closed form),
    which differs from the exact value only by floating-point drift.
    """
    for block in _blocks(et, height, BLOCK_CROSSINGS):
        edges, x_inc = block.edges(), block.incremental_x(et)
        for j in range(block.last - block.first):
            row = slice(block.row_start[j], block.row_start[j + 1])
            yield block.first + j, edges[row], block.x[row], x_inc[row]


@dataclass
class _Spans:
    """The spans of a block's rows: span k runs from crossing k to the next one.

    count, total (2N,): flags on in span k, and the sum of the ids of the occurrences
        "in" (the occurrence itself when count == 1); both are 0 after a row's last
        crossing, where the span runs on to the next row's first one.
    column (2N + 1,): span k covers pixel columns [column[k], column[k + 1]) (where
        count >= 1); ``column[2N]`` is the width.
    single (S,): the non-empty spans with one flag on, as crossing indices.
    deep (D,): the non-empty spans with count >= 2 (the "deep" spans, numbered in order),
        as crossing indices; their polygons are the pairs ``start[d]:start[d] + size[d]``.
    pair_polygon, pair_a, pair_depth: per (deep span, polygon in it) pair, the polygon,
        its plane's step ``a`` per pixel and its depth on the span's row from the PT
        (:func:`_depths`): its 1/z at column i is ``pair_depth + pair_a * i``.
    """

    count: np.ndarray
    total: np.ndarray
    column: np.ndarray
    single: np.ndarray
    deep: np.ndarray
    start: np.ndarray
    size: np.ndarray
    pair_polygon: np.ndarray
    pair_a: np.ndarray
    pair_depth: np.ndarray


def _span_structure(block: _Block, pt: PolygonTable, width) -> _Spans:
    """In/out flags along the rows as running counts and sums; the polygons of every deep span.

    The running sum of the ids of the occurrences "in" names the one of a span with one
    flag on. With the running sum of their squares it names the two of a span with two
    flags on, ``i, j = (s -+ sqrt(2 q - s^2)) / 2`` for ``s = i + j``, ``q = i^2 + j^2``
    (exact: int64 sums wrap around but their differences do not, and the square root of
    a perfect square below 2**52 is exact). Where three or more flags are on in a
    non-empty span of the block, each occurrence is listed in every deep span between its
    crossings instead.
    """
    signed = block.sign * block.occurrence
    count = np.cumsum(block.sign)
    total = np.cumsum(signed)
    column = np.empty(len(count) + 1, dtype=np.int64)
    column[:-1], column[-1] = first_centre(block.x.copy(), width), width
    wide = column[1:] > column[:-1]
    single = np.flatnonzero(wide & (count == 1))
    is_deep = wide & (count >= 2)
    deep = np.flatnonzero(is_deep)
    size = count[deep]
    if size.max(initial=0) <= 2 and len(block.row) < 1 << 26:
        s = total[deep]
        signed *= block.occurrence
        gap = np.sqrt(2 * np.cumsum(signed)[deep] - s * s).astype(np.int64)
        occurrence = np.stack([s - gap, s + gap], axis=1).ravel() // 2
    else:
        deep_before = np.zeros(len(count) + 1, dtype=np.int64)         # deep spans before span k
        np.cumsum(is_deep, out=deep_before[1:])
        # Occurrence i is "in" over spans flag_on .. flag_off - 1: list it in each deep one of them.
        flag_on, flag_off = block.flags()
        lengths = deep_before[flag_off] - deep_before[flag_on]
        span = ranges(deep_before[flag_on], lengths)
        occurrence = np.repeat(np.arange(len(lengths)), lengths)[_stable_order(span, len(deep))]
    if len(occurrence) > len(block.row):            # more pairs than occurrences: each once
        polygon, a, depth = (arr[occurrence] for arr in _depths(block, pt, slice(None), width))
    else:
        polygon, a, depth = _depths(block, pt, occurrence, width)
    return _Spans(count=count, total=total, column=column, single=single, deep=deep, start=np.cumsum(size) - size,
                  size=size, pair_polygon=polygon, pair_a=a, pair_depth=depth)


def _depths(block: _Block, pt: PolygonTable, occurrence, width):
    """Per occurrence: its polygon, the plane's step ``a`` and the PT's depth on its row.

    The depth is 1/z at the centre of the first pixel of the polygon's span on the row,
    minus ``a`` times that column (the Z-buffer's arithmetic, in its order): 1/z at
    column i is ``depth + a * i``.
    """
    polygon = block.polygon[occurrence]
    a, x0 = pt.a[polygon], first_centre(block.x_left[occurrence], width)
    return polygon, a, (a * (x0 + 0.5) + pt.b[polygon] * (block.row[occurrence] + 0.5) + pt.c[polygon]) - a * x0


def _reused_rows(block: _Block, previous) -> np.ndarray:
    """(rows,) bool: the row's AET order is the previous row's (``previous``: the row before the block's).

    Only a steady row (the same edges as the previous row) can be; its order is compared.
    """
    n = np.diff(block.row_start)
    same = block.steady & (n > 0)
    if same[0]:
        same[0] = np.array_equal(block.edges(slice(n[0])), previous)
    later = np.flatnonzero(same[1:]) + 1
    row = np.repeat(later, n[later])
    k = ranges(block.row_start[later], n[later])
    same[row[block.edges(k) != block.edges(k - n[row])]] = False
    return same


@dataclass
class _Run:
    """The run of rows with an unchanged AET order open at the end of a block.

    edges: its AET order; winner: the plain method's visible polygon of each of its
    spans (by position in the row), -1 = not yet decided.
    """

    edges: np.ndarray
    winner: np.ndarray


def visible_triangles(scene, geometry, split_intersections=True):
    """The scan-line method: (H, W) image-space triangle per pixel centre (-1 = none), statistics.

    ``split_intersections=False`` is the plain textbook method (one depth comparison per
    span, reused while the AET order is unchanged), wrong where polygons interpenetrate.
    """
    if not isinstance(split_intersections, bool):
        raise SceneError(f"scanline split_intersections: expected True or False, got {split_intersections!r}")
    width, height = scene.camera.size
    return resolve(geometry.xy, geometry.depth, width, height, split_intersections)


def resolve(xy, depth, width, height, split_intersections=True):
    """Scan-line visibility of image-space triangles.

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates in pixels; depth : (T, 3) camera z (> 0).
    width, height : image size in pixels.
    split_intersections : split spans where the depth order changes (exact), or compare
        once per span (the plain method).

    Returns
    -------
    triangle : (H, W) int64 index of the triangle seen at each pixel centre, -1 where none.
    stats : dict of counts: ``edges`` (ET entries), ``spans`` (non-empty spans with a flag
        on), ``depth_spans`` (of those, spans with two or more flags on), ``depth_evaluations``
        (plane evaluations at a pixel), ``spans_split`` (depth spans whose nearest polygon
        changes inside), ``splits`` (split points made), ``reused_rows`` (rows whose AET
        order is the previous row's), ``x_drift`` (largest |incremental - exact| crossing
        x on an edge's last row, where the recurrence has run longest, pixels),
        ``spans_misordered`` (the plain method only: deep spans whose painted polygon is
        not the nearest at both of their ends, so some of their pixels are wrong;
        checked apart from ``depth_evaluations``; 0 with splitting).
    """
    stats = {"edges": 0, "spans": 0, "depth_spans": 0, "depth_evaluations": 0, "spans_split": 0, "splits": 0,
             "reused_rows": 0, "x_drift": 0.0, "spans_misordered": 0}
    if len(xy) == 0:
        return np.full((height, width), -1, dtype=np.int64), stats
    et = edge_table(xy, width, height)
    pt = polygon_table(xy, depth)
    stats["edges"] = len(et)
    # Where the recurrence has run longest: each edge's last row.
    every, row = slice(None), et.last - 1
    stats["x_drift"] = float(np.abs(_incremental(et, every, row) - et.crossing(every, row)).max(initial=0))
    layout = depthkey.layout(len(xy))
    runs, pieces = [], []
    run = _Run(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    for block in _blocks(et, height, BLOCK_CROSSINGS):
        reused = _reused_rows(block, run.edges)
        stats["reused_rows"] += int(np.count_nonzero(reused))
        spans = _span_structure(block, pt, width)
        stats["spans"] += len(spans.single) + len(spans.deep)
        stats["depth_spans"] += len(spans.deep)
        if split_intersections:
            visible = _split_spans(block, spans, layout, stats, pieces)
        else:
            visible = _plain_spans(block, spans, reused, run, layout, stats)
            stats["spans_misordered"] += _misordered(spans, visible, layout)
        run.edges = block.edges(slice(block.row_start[-2], None))
        runs.append(_runs(block, spans, visible, width))
    values, lengths = (np.concatenate(arr) for arr in zip(*runs))
    image = np.repeat(values, lengths).reshape(height, width)
    if pieces:
        tri, pixel, _ = fragments(*(np.concatenate(arr) for arr in zip(*pieces)), width)
        image.ravel()[pixel] = tri
    return image, stats


def _runs(block: _Block, spans: _Spans, visible, width):
    """The block's pixels, row after row, as runs (value, length) between successive crossings.

    A deep span's value is ``visible``, its polygon at its first pixel; after a row's last
    crossing the background runs on to the next row's first crossing.
    """
    n = len(spans.count)
    value = np.full(n + 1, -1, dtype=np.int64)
    value[spans.single + 1] = block.polygon[spans.total[spans.single]]
    value[spans.deep + 1] = visible
    pixel = np.empty(n + 2, dtype=np.int64)
    pixel[0], pixel[-1] = block.first * width, block.last * width
    np.add(np.repeat(np.arange(block.first, block.last) * width, np.diff(block.row_start)), spans.column[:-1],
           out=pixel[1:-1])
    return value, np.diff(pixel)


def _nearest(spans: _Spans, deep, column, layout, stats):
    """The polygon nearest at ``column`` in each deep span ``deep``, by the Z-buffer's keys."""
    if len(deep) == 0:
        return np.zeros(0, dtype=np.int64)
    lengths = spans.size[deep]
    pairs = ranges(spans.start[deep], lengths)
    key = depthkey.encode(spans.pair_depth[pairs] + spans.pair_a[pairs] * np.repeat(column, lengths),
                          depthkey.index(spans.pair_polygon[pairs]), layout)
    stats["depth_evaluations"] += len(key)
    return depthkey.triangle(np.minimum.reduceat(key, np.cumsum(lengths) - lengths), layout)


def _nearest_at_ends(spans: _Spans, first, last, layout, stats):
    """The polygons nearest at columns ``first`` and at ``last`` of every deep span (as :func:`_nearest`)."""
    if len(spans.deep) == 0:
        return np.zeros((2, 0), dtype=np.int64)
    inv_z = np.repeat(np.stack([first, last]).astype(np.float64), spans.size, axis=1)
    inv_z *= spans.pair_a
    inv_z += spans.pair_depth
    key = depthkey.encode(inv_z, depthkey.index(spans.pair_polygon), layout)
    stats["depth_evaluations"] += key.size
    if key.shape[1] == 2 * len(spans.deep):                   # two polygons in every span
        nearest = np.minimum(key[:, 0::2], key[:, 1::2])
    else:
        nearest = np.minimum.reduceat(key, spans.start, axis=1)
    return depthkey.triangle(nearest, layout)


def _pair(spans: _Spans, deep, polygon):
    """The pair of ``polygon`` in each deep span ``deep`` (the polygon is in it)."""
    lengths = spans.size[deep]
    pairs = ranges(spans.start[deep], lengths)
    return pairs[spans.pair_polygon[pairs] == np.repeat(polygon, lengths)]


def _plain_spans(block, spans, reused, run: _Run, layout, stats):
    """The plain method: per deep span the polygon nearest at its first pixel, compared once
    per run of rows with an unchanged AET order (``reused``) and span; updates ``run``.
    """
    n = np.diff(block.row_start)
    new = ~reused
    run_of_row = np.cumsum(new)                         # 0: the run open before the block
    size = np.concatenate([[len(run.winner)], n[new]])
    offset = np.cumsum(size) - size
    winner = np.full(int(size.sum()), -1, dtype=np.int64)
    winner[:len(run.winner)] = run.winner
    row = block.row[block.occurrence[spans.deep]] - block.first
    same_span = offset[run_of_row[row]] + spans.deep - block.row_start[row]
    # Decided at the first row of the run where the span is not empty.
    first_row = np.full(len(winner), len(spans.deep))
    np.minimum.at(first_row, same_span, np.arange(len(spans.deep)))
    todo = np.flatnonzero((winner[same_span] < 0) & (first_row[same_span] == np.arange(len(spans.deep))))
    winner[same_span[todo]] = _nearest(spans, todo, spans.column[spans.deep[todo]], layout, stats)
    last = offset[run_of_row[-1]]
    run.winner = winner[last:last + n[-1]]
    return winner[same_span]


def _misordered(spans, visible, layout) -> int:
    """How many deep spans have a painted polygon ``visible`` that is not the nearest at
    both of their ends. The nearest surface is the largest of linear functions of x, so a
    polygon nearest at both ends is nearest over the whole span: these are exactly the
    spans with wrong pixels."""
    lo, hi = spans.column[spans.deep], spans.column[spans.deep + 1]
    left, right = _nearest_at_ends(spans, lo, hi - 1, layout, {"depth_evaluations": 0})
    return int(np.count_nonzero((left != visible) | (right != visible)))


def _split_spans(block, spans, layout, stats, pieces):
    """Resolve the deep spans, splitting each where its nearest polygon changes.

    Returns the polygon nearest at each deep span's first pixel; the spans whose nearest
    polygon changes inside are added to ``pieces`` as (polygon, row, x0, x1) pieces, each
    with one nearest polygon.
    """
    lo, hi = spans.column[spans.deep], spans.column[spans.deep + 1]
    left, right = _nearest_at_ends(spans, lo, hi - 1, layout, stats)
    visible = left
    deep = np.flatnonzero(left != right)
    stats["spans_split"] += len(deep)
    lo, hi, left, right = lo[deep], hi[deep], left[deep], right[deep]
    while len(deep):
        done = left == right
        pieces.append((left[done], block.row[block.occurrence[spans.deep[deep[done]]]], lo[done], hi[done]))
        deep, lo, hi, left, right = (arr[~done] for arr in (deep, lo, hi, left, right))
        if len(deep) == 0:
            break
        # Past the planes' crossing the right end's polygon is the nearer one; where the
        # crossing is not strictly inside (rounding), bisect instead.
        p, q = _pair(spans, deep, left), _pair(spans, deep, right)
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = (spans.pair_depth[p] - spans.pair_depth[q]) / (spans.pair_a[q] - spans.pair_a[p])
            split = np.floor(cross) + 1
        split = np.where((split > lo) & (split < hi), split, (lo + hi) // 2).astype(np.int64)
        stats["splits"] += len(deep)
        # Children [lo, split) and [split, hi): each keeps its parent's known end.
        left, right = (np.concatenate([left, _nearest(spans, deep, split, layout, stats)]),
                       np.concatenate([_nearest(spans, deep, split - 1, layout, stats), right]))
        deep, lo, hi = np.concatenate([deep, deep]), np.concatenate([lo, split]), np.concatenate([split, hi])
    return visible


METHOD = Method("scanline", opaque(visible_triangles), "edge table, active edge table and polygon table with "
                "in/out flags; depths compared only where two flags are on",
                options={"split_intersections": "split spans where the depth order changes (default True); "
                         "False keeps the textbook method, wrong where polygons interpenetrate"}, cost=1.05)
