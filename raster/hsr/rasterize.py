"""Scan conversion of image-space triangles into spans and fragments, vectorized.

The fill rule: a pixel centre (i + 0.5, j + 0.5) is covered when it lies in the
half-open extent of the triangle on its scan line, ``x_left <= x < x_right``, for a row
with ``y_top <= y < y_bottom``. Every edge crossing is evaluated from the edge's upper
end point (lower y, then lower x) with the same expression, so two triangles that
share an edge compute the bit-identical crossing and each pixel centre along it is
covered by exactly one of them: no gaps, no double cover.

The depth of a fragment comes from the triangle's plane. In camera space the plane
``A X + B Y + C Z + D = 0`` seen through the pixel ray ``(X, Y, Z) = Z (dx, dy, 1)`` gives
``1/Z = -(A dx + B dy + C) / D``: linear in the image coordinates, so along a scan
line it steps by a constant, the notes' ``z' = z - A/C`` in reciprocal depth.
"""

from __future__ import annotations

import numpy as np

from ..arrays import expand


def inverse_depth_planes(xy, depth):
    """Per triangle, (a, b, c) with ``1/z = a x + b y + c`` over image coordinates.

    ``xy`` (T, 3, 2) image coordinates, ``depth`` (T, 3) camera z. Zero-area triangles
    get a = b = 0 (the constant 1/z of their first vertex).
    """
    (x0, x1, x2), (y0, y1, y2) = xy.transpose(2, 1, 0).copy()         # contiguous per vertex
    w0, w1, w2 = np.divide(1.0, depth.T)
    e1x, e1y, e1w = x1 - x0, y1 - y0, w1 - w0
    e2x, e2y, e2w = x2 - x0, y2 - y0, w2 - w0
    det = e1x * e2y
    det -= e2x * e1y
    flat = det == 0
    det[flat] = 1.0
    a = e1w * e2y
    a -= e2w * e1y
    a /= det
    b = e2w * e1x
    b -= e1w * e2x
    b /= det
    a[flat], b[flat] = 0.0, 0.0
    c = w0 - a * x0
    c -= b * y0
    return a, b, c


def sorted_vertices(xy):
    """Per triangle its vertices ordered by y, ties by x (top first): (xa, ya, xm, ym, xb, yb).

    Six (T,) arrays from a three-comparator sorting network, branch-free: a pair of
    vertices trades places by a bitwise select, so the values are moved, never recomputed.
    """
    v = xy.transpose(1, 2, 0).copy()                 # (vertex, x or y, triangle)
    x, y, bits = list(v[:, 0]), list(v[:, 1]), list(v.view(np.int64))
    for i, j in ((0, 1), (1, 2), (0, 1)):
        mask = _all_ones((y[j] < y[i]) | ((y[j] == y[i]) & (x[j] < x[i])))
        diff = bits[i] ^ bits[j]
        diff &= mask
        bits[i] ^= diff
        bits[j] ^= diff
    return x[0], y[0], x[1], y[1], x[2], y[2]


def _all_ones(condition):
    """int64 mask: all bits set where ``condition``, none elsewhere."""
    return np.negative(condition, dtype=np.int64)


def sort_by_y(xy):
    """(T, 3, 2) vertices reordered per triangle by y, ties by x (top vertex first)."""
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
    return np.stack([xa, ya, xm, ym, xb, yb], axis=1).reshape(-1, 3, 2)


def edge_slope(xa, ya, xb, yb):
    """dx/dy of the edge from upper end (xa, ya) to lower end (xb, yb)."""
    return (xb - xa) / (yb - ya)


def edge_x(xa, ya, xb, yb, yc):
    """x where the edge from upper end (xa, ya) to lower end (xb, yb) crosses row y = yc."""
    return xa + (yc - ya) * edge_slope(xa, ya, xb, yb)


def row_range(xy, height):
    """Per triangle the first row and one past the last with ``y_top <= j + 0.5 < y_bottom``, in [0, height]."""
    y = [xy[:, k, 1] for k in range(3)]
    top = np.minimum(np.minimum(y[0], y[1]), y[2])
    bottom = np.maximum(np.maximum(y[0], y[1]), y[2])
    return first_centre(top, height), first_centre(bottom, height)


def row_groups(count, merge=0):
    """Triangles grouped by their number of rows ``count`` (T,): [(indices, rows), ...].

    Triangles are sorted into sizes 1, 2, 3, 4, 6, 8, 12, ... (the least size at least their
    rows); a group is one or more consecutive sizes, and ``rows`` the most rows of its
    triangles. Triangles with no row are left out. A group takes in the next size's
    triangles while that costs at most ``merge`` extra rows (fewer, larger groups).
    """
    per_count = np.bincount(count).tolist()                # triangles with each number of rows
    sizes = [0, 1, 2]
    while sizes[-1] < len(per_count) - 1:
        sizes += [sizes[-1] * 3 // 2, sizes[-1] * 2]
    members, most = [0] * len(sizes), [0] * len(sizes)      # per size: its triangles, their most rows
    for g in range(1, len(sizes)):
        for rows in range(sizes[g - 1] + 1, min(sizes[g], len(per_count) - 1) + 1):
            if per_count[rows]:
                members[g], most[g] = members[g] + per_count[rows], rows
    final, pending, rows_of = [0] * len(sizes), [], {}
    for g in range(1, len(sizes)):
        pending.append(g)
        high = max(most[p] for p in pending)
        if g + 1 < len(sizes) and sum(members[p] for p in pending) * max(most[g + 1] - high, 0) <= merge:
            continue
        for p in pending:
            final[p] = g
        rows_of[g], pending = high, []
    group_of_count = np.take(np.array(final, dtype=np.uint8), np.searchsorted(sizes, np.arange(len(per_count))))
    group = group_of_count.take(count)
    order = group.argsort(kind="stable")
    ends = np.cumsum(np.bincount(group, minlength=len(sizes)))
    return [(order[ends[g - 1]:ends[g]], rows_of[g]) for g in range(1, len(sizes)) if ends[g] > ends[g - 1]]


def row_spans(xy, rows, width, height):
    """The spans of each triangle on ``rows`` consecutive rows from its first row.

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates (pixels, y down).
    rows : number of rows to cover (a triangle's further rows are left out).
    width, height : image size; rows and columns outside it are dropped.

    Returns
    -------
    first : (T,) int64 the triangle's first row (see :func:`row_range`).
    x0, x1 : (rows, T) int64 first and one-past-the-last covered column on row
        ``first + k``; x1 = x0 where the row is empty or not the triangle's (x0 is then
        meaningless).

    The long edge (top to bottom vertex) is one side, the upper or lower short edge
    (above or below the middle vertex's y) the other. Each slope is computed once and
    each crossing is then ``edge_x``'s expression bit for bit.
    """
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
    first, last = first_centre(ya.copy(), height), first_centre(yb.copy(), height)
    yc = (first + 0.5) + np.arange(rows, dtype=np.float64)[:, None]     # row centres, exact
    inside = yc < last + 0.5
    upper = yc < ym
    with np.errstate(divide="ignore", invalid="ignore"):   # flat edges and rows past the end
        dy = yc - ya
        x_long = dy * edge_slope(xa, ya, xb, yb)
        x_long += xa
        dy *= edge_slope(xa, ya, xm, ym)
        dy += xa                                            # the upper short edge
        yc -= ym
        yc *= edge_slope(xm, ym, xb, yb)
        yc += xm                                            # the lower short edge
        short, lower = dy.view(np.int64), yc.view(np.int64)
        short ^= lower
        short &= _all_ones(upper)
        short ^= lower                                      # upper ? upper edge : lower edge
        sides = np.empty((2,) + dy.shape)
        np.minimum(x_long, dy, out=sides[0])
        np.maximum(x_long, dy, out=sides[1])
        x0, x1 = first_centre(sides, width)
    x1 -= x0                                                # >= 0 on the triangle's rows
    x1 *= inside
    x1 += x0
    return first, x0, x1


def triangle_rows(xy, first, rows, width):
    """The span of every row of each triangle, the triangles one after another (no padding).

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates (pixels, y down).
    first, rows : (T,) int64 each triangle's first row and its number of rows (see
        :func:`row_range`, at least one each).
    width : image width; columns outside it are dropped.

    Returns
    -------
    triangle, row, x0, x1 : (R,) int64, R = ``rows.sum()``, by triangle then row: the
        triangle (index into ``xy``), the row, the first and one-past-the-last covered
        column (x1 = x0 where no pixel centre of the row is covered).

    The crossings of :func:`row_spans`, bit for bit, without its rows past a triangle's end.
    """
    xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
    n = len(xa)
    triangle = np.arange(n).repeat(rows)
    row = (first - (rows.cumsum() - rows)).repeat(rows)
    row += np.arange(len(triangle))
    yc = row + 0.5                                          # row centres, exact
    with np.errstate(divide="ignore", invalid="ignore"):   # flat edges
        # The short edge: the upper one above the middle vertex, the lower one below.
        origin_y, origin_x = np.concatenate([ya, ym]), np.concatenate([xa, xm])
        slope = np.concatenate([edge_slope(xa, ya, xm, ym), edge_slope(xm, ym, xb, yb)])
        short = (yc >= ym.take(triangle, mode="clip")) * n   # rows at or below the middle vertex: lower
        short += triangle
        x_long = yc - ya.take(triangle, mode="clip")
        x_long *= edge_slope(xa, ya, xb, yb).take(triangle, mode="clip")
        x_long += xa.take(triangle, mode="clip")
        yc -= origin_y.take(short, mode="clip")
        yc *= slope.take(short, mode="clip")
        yc += origin_x.take(short, mode="clip")
        sides = np.empty((2, len(yc)))
        np.minimum(x_long, yc, out=sides[0])
        np.maximum(x_long, yc, out=sides[1])
        x0, x1 = first_centre(sides, width)
    return triangle, row, x0, x1


def spans(xy, width, height):
    """Cover each triangle's pixel centres row by row.

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates (pixels, y down).
    width, height : image size; rows and columns outside it are dropped.

    Returns
    -------
    tri, row, x0, x1 : int arrays (R,)
        For every non-empty span, by triangle then row: its triangle, its row j, and the
        first and one-past-the-last covered columns (x0 < x1).
    """
    first, last = row_range(xy, height)
    pieces = []
    for tri, rows in row_groups(last - first, merge=1 << 12):
        start, x0, x1 = row_spans(xy.take(tri, axis=0), rows, width, height)
        local, k = np.nonzero((x1 > x0).T)
        pieces.append((tri[local], start[local] + k, x0[k, local], x1[k, local]))
    if not pieces:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty, empty
    tri, row, x0, x1 = (np.concatenate(p) for p in zip(*pieces))
    if len(pieces) > 1:
        by_triangle = tri.argsort(kind="stable")
        tri, row, x0, x1 = tri[by_triangle], row[by_triangle], x0[by_triangle], x1[by_triangle]
    return tri, row, x0, x1


def first_centre(x, size):
    """First column (or row) whose centre is at or after ``x`` (overwritten), clipped to [0, size]."""
    x -= 0.5
    np.ceil(x, out=x)
    return np.clip(x, 0, size, out=np.empty(x.shape, dtype=np.int64), casting="unsafe")


def fragments(tri, row, x0, x1, width):
    """Expand spans into fragments: (triangle, pixel index = row * width + column, column)."""
    span, offset = expand(x1 - x0)
    column = x0[span] + offset
    pixel = (row * width)[span] + column
    return tri[span], pixel, column
