"""Array helpers shared by the stages: runs, ranges, a radix sort, unit vectors, bounding spheres."""

from __future__ import annotations

import numpy as np


def expand(counts):
    """For runs of ``counts`` (R,) items: each item's run and its offset in the run (0, 1, ...)."""
    run = np.repeat(np.arange(len(counts)), counts)
    offset = np.arange(len(run)) - (np.cumsum(counts) - counts)[run]
    return run, offset


def ranges(starts, lengths):
    """Concatenation of ``arange(s, s + l)`` for every (s, l): ``starts[run] + offset`` of :func:`expand`."""
    offsets = np.cumsum(lengths) - lengths
    return np.repeat(starts - offsets, lengths) + np.arange(lengths.sum())


def radix_sort(order, values) -> np.ndarray:
    """The permutation ``order`` stably re-sorted by ``values[order]`` (ints >= 0), 16 bits
    at a time (NumPy's stable sort of 16-bit integers is a radix sort)."""
    top, shift = int(values.max(initial=0)), 0
    while True:
        digit = ((values[order] >> shift) & 0xFFFF).astype(np.uint16)
        order = order[np.argsort(digit, kind="stable")]
        shift += 16
        if top >> shift == 0:
            return order


def relative(position, frame) -> np.ndarray:
    """A world ``position`` (float64) in the frame of points given relative to ``frame`` (None: the world's)."""
    return position if frame is None else position - frame


def clipped_extent(c, size):
    """Per triangle the length of its extent along one image axis within [0, size]: ``c`` (T, 3)
    its vertices' coordinates on that axis."""
    return np.minimum(np.maximum(c.max(axis=1), 0), size) - np.minimum(np.maximum(c.min(axis=1), 0), size)


def take_columns(table, index) -> np.ndarray:
    """``table[:, index]`` for a table (k, N) whose rows are contiguous: one 1-D take per row
    (much faster than a gather of rows or of a strided axis). ``index`` must be in range and
    not negative: takes here use ``mode="clip"``, which spares NumPy's buffered bounds check
    (twice as fast with ``out=``)."""
    out = np.empty((len(table), len(index)), dtype=table.dtype)
    for k in range(len(table)):
        np.take(table[k], index, out=out[k], mode="clip")
    return out


def dot(a, b) -> np.ndarray:
    """Dot products (...) of vectors (..., 3), component by component (fast when each
    component is contiguous, as in :func:`planar` arrays)."""
    out = a[..., 0] * b[..., 0]
    out += a[..., 1] * b[..., 1]
    out += a[..., 2] * b[..., 2]
    return out


def planar(shape, dtype) -> np.ndarray:
    """An empty array of vectors (*shape, 3) whose components are stored apart."""
    return np.moveaxis(np.empty((3,) + tuple(shape), dtype=dtype), 0, -1)


def bounding_sphere(points) -> tuple[np.ndarray, float]:
    """A sphere around points (..., 3): the middle of their bounding box, and the distance
    from it to the farthest point."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


def unit_and_length(v):
    """Vectors (..., 3) scaled to unit length (zero vectors stay zero), and their lengths (...).

    Lengths whose squares overflow or underflow the float type (beyond about 1e19 or below
    1e-19 in float32) are taken again with each vector scaled by its largest component."""
    with np.errstate(over="ignore", under="ignore"):   # such lengths are taken again below
        length = np.sqrt(dot(v, v))
    if length.size and not (length.min() >= _SHORTEST[v.dtype.char] and length.max() < np.inf):
        _robust_lengths(v, length)
    out = planar(v.shape[:-1], v.dtype)
    inverse = 1 / np.maximum(length, np.finfo(v.dtype).tiny)
    for k in range(3):
        np.multiply(v[..., k], inverse, out=out[..., k])
    return out, length


def apply(matrix, vectors) -> np.ndarray:
    """``vectors @ matrix.T`` for a (3, 3) matrix and vectors (..., 3), component by
    component: NumPy's ``@`` calls BLAS, whose threads cost far more than this work (and
    fight each other when the process is pinned to one processor)."""
    out = planar(vectors.shape[:-1], np.result_type(vectors.dtype, matrix.dtype))
    for k in range(3):
        np.multiply(vectors[..., 0], matrix[k, 0], out=out[..., k])
        out[..., k] += vectors[..., 1] * matrix[k, 1]
        out[..., k] += vectors[..., 2] * matrix[k, 2]
    return out


def difference(a, b) -> np.ndarray:
    """``a - b`` for vectors (3,) and (n, 3), with the components stored apart."""
    out = planar(b.shape[:-1], b.dtype)
    for k in range(3):
        np.subtract(a[k], b[..., k], out=out[..., k])
    return out


#: The shortest length whose square is a normal number, per float type.
_SHORTEST = {np.dtype(t).char: np.sqrt(np.finfo(t).tiny) for t in (np.float16, np.float32, np.float64)}


def _robust_lengths(v, length):
    """Recompute ``length`` in place where it is below ``_SHORTEST`` or inf, as m |v / m|,
    m the largest component (0 for zero vectors)."""
    bad = ~((length >= _SHORTEST[v.dtype.char]) & (length < np.inf))
    w = v[bad]
    largest = np.abs(w).max(axis=-1)
    scaled = w / np.where(largest == 0, 1, largest)[..., None]
    with np.errstate(over="ignore"):
        length[bad] = largest * np.sqrt(dot(scaled, scaled))


def unit(v):
    """Vectors (..., 3) scaled to unit length; zero vectors stay zero."""
    return unit_and_length(v)[0]
