"""Depth keys: one 64-bit integer per fragment that orders fragments nearest first.

A key holds a fragment's camera depth ``z`` (its float64 bits, which order like the
numbers for z > 0) above its triangle index: the smallest key per pixel is the
nearest fragment, and equal depths go to the lowest triangle index. Every method that
must choose exactly the Z-buffer's triangle (the Z-buffer itself, the scan line's deep
spans, Warnock's single pixels, the A-buffer's pixel-centre choice) builds its keys
here, from reciprocal depths ``1/z = a x + b y + c`` evaluated with the same arithmetic
(:func:`span_base`), so the methods agree bit for bit.

The layout: ``index_bits`` low bits for the index field, the triangle index plus one
(:func:`index`), so that the field 0 is no triangle's, in place of the depth's lowest
float bits, so z is kept to 53 - ``index_bits`` significant bits and a key's depth is
the key with its field cleared. The key of a pixel where nothing was drawn
(:func:`empty`) is the depth inf with the field 0: larger than every fragment's key of
finite depth, and decoded by the same arithmetic as the others, to the index -1 and
the depth inf, with no test.
"""

from __future__ import annotations

import numpy as np

_INF_BITS = np.uint64(0x7FF0000000000000)


def layout(n_triangles: int) -> tuple[int, int]:
    """(index_bits, dropped): bits for the index field (triangle indices 0 to ``n_triangles - 1``
    plus one), and the low bits of the depth's float that the field takes (the same number:
    z is kept to 53 - ``dropped`` significant bits, rounded down by less than
    ``2**(dropped - 52)`` relative)."""
    index_bits = max(1, int(n_triangles).bit_length())
    if index_bits > 40:
        raise ValueError(f"too many triangles for the depth key: {n_triangles}")
    return index_bits, index_bits


def empty(key_layout) -> np.uint64:
    """The key of a pixel where nothing was drawn: depth inf, the index field 0."""
    return _INF_BITS


def index(tri) -> np.ndarray:
    """The keys' index field of triangles ``tri`` (int): the index plus one, as uint64."""
    return np.add(tri, 1, dtype=np.uint64, casting="unsafe")


def encode(inv_z, field, key_layout) -> np.ndarray:
    """Keys of fragments from their 1/z (float64, overwritten) and index field (:func:`index`,
    broadcast)."""
    with np.errstate(divide="ignore"):       # 1/z rounded to 0 (a plane extrapolated far away): z = inf
        key = np.divide(1.0, inv_z, out=inv_z).view(np.uint64)
    key &= _depth_mask(key_layout)
    key |= field
    return key


def encode_depth(z, field, key_layout) -> np.ndarray:
    """Keys of fragments from their camera z (float64) and index field (:func:`index`)."""
    key = np.asarray(z, dtype=np.float64).view(np.uint64) & _depth_mask(key_layout)
    return key | field


def triangle(key, key_layout, out=None) -> np.ndarray:
    """The triangle indices (int64) of keys, -1 for the :func:`empty` key: the index field minus one."""
    index = np.bitwise_and(key, np.uint64((1 << key_layout[0]) - 1), out=out).view(np.int64)
    index -= 1
    return index


def depth_in_place(key, key_layout) -> np.ndarray:
    """Decode keys (uint64, overwritten) to camera z (float64 view); the :func:`empty` key
    gives inf."""
    return depth(key, key_layout, out=key.view(np.float64))


def depth(key, key_layout, out) -> np.ndarray:
    """Decode keys (uint64) to camera z into ``out`` (float64, the keys' shape; may be the keys
    themselves viewed as float64), as :func:`depth_in_place`."""
    np.bitwise_and(key, _depth_mask(key_layout), out=out.view(np.uint64))
    return out


def _depth_mask(key_layout) -> np.uint64:
    """The depth part of a key: all bits but the index field's."""
    return np.uint64(~((1 << key_layout[0]) - 1) & 0xFFFFFFFFFFFFFFFF)


def span_base(planes, row, x0, column=None):
    """``1/z`` at the span's first pixel centre minus ``a x0``: 1/z at column x is base + a x.

    The expression ``(a (x0 + 1/2) + b (row + 1/2) + c) - a x0``, evaluated in this order;
    ``column``: x0 as float64, where the caller has it.
    """
    a, b, c = planes
    column = x0.astype(np.float64) if column is None else column
    base = column + 0.5
    base *= a
    term = row + 0.5
    term *= b
    base += term
    base += c
    np.multiply(a, column, out=term)
    base -= term
    return base
