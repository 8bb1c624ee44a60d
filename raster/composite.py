"""Composite: fragments to pixels.

Opaque methods hand on one fragment per covered pixel, which is the pixel (the
background elsewhere). Methods with several fragments per pixel (the A-buffer) hand on
lists with coverage; :func:`coverage_weights` gives each fragment its weight in its
pixel's colour, and the background the rest, by the A-buffer's rule below. A pixel's
colour is then ``sum_f weight_f I_f + left I_background`` for any per-fragment quantity
``I`` (the radiance, or one light's share of it).

Resolution, front to back through a pixel's list, one layer at a time. A layer is a
run of consecutive fragments of one surface (the notes' surface identifier) whose masks
are disjoint: the triangles of a mesh that meet in the pixel; a fragment of another
surface, or whose mask meets the layer's (a surface folding over itself), begins the
next. Per subsample ``k`` a transmittance ``t_k`` (1 at the start) is kept for hiding,
and for the pixel the weight ``U`` not yet given (1 at the start).

* A fragment's estimate of its visible area is its exact area times the mean of ``t``
  over its subsamples (its area times the fraction of it the nearer coverage leaves
  visible, by the mask), ``t`` as it was before its layer. A fragment with no subsample
  (a sliver between them, which the mask cannot place) takes the mean of ``t`` over
  the whole pixel: it may lie anywhere behind the nearer layers, and its own layer,
  whose triangles hold the subsamples around it, does not hide it. It hides nothing.
* A layer whose areas sum to 1 (a fragment of area 1, or a mesh's triangles tiling the
  pixel) covers the whole pixel and receives all that is left, ``U``, shared among its
  fragments in proportion to their estimates. Any other layer receives its estimates,
  scaled down to ``U`` if they exceed it.
* A fragment of opacity ``1 - k_t`` receiving the visible area ``c`` adds
  ``(1 - k_t) c I_refl`` and passes ``T = k_t e^{-a d}`` of what lies behind it (the
  notes' ``T = t e^{-a d}``; ``e^{-a d}`` is the fragment's ``transmittance``, 1 unless
  its object absorbs); then ``U -= (1 - T) c`` and ``t_k *= T`` at its subsamples (the
  notes' ``I = (1 - k_t) I_refl + T I_trans``, per subsample). The background receives
  the ``U`` left, so a pixel's weights are >= 0 and sum to at most 1 (less what is
  absorbed).

So a pixel crossed by a single edge gets the exact areas: the near side its area, the
surface behind (whole, or a mesh tiling the pixel) the rest; so do the triangles on
either side of a mesh edge, slivers among them; and where coverage is full the rule is
the per-subsample transmittance one exactly (every weight is ``U``, the pixel's
transmittance). Where layers that do not cover the pixel overlap (two edges of
different surfaces in one pixel) the split is the mask's estimate.

Weights are computed for blocks of about ``CHUNK`` list fragments at a time.
"""

from __future__ import annotations

import numpy as np

from .arrays import radix_sort
from .fragments import Fragments

#: Subsamples of a coverage mask (bit k of a uint32).
SUBSAMPLES = 32
#: List fragments resolved per step.
CHUNK = 1 << 18
#: A layer whose areas sum to at least 1 - WHOLE covers the whole pixel (rounding of the areas).
WHOLE = 1e-9


def coverage_weights(fragments: Fragments, opacity, surface) -> tuple[np.ndarray, np.ndarray]:
    """Each fragment's weight (F,) and each pixel's background weight (H * W,).

    ``opacity`` (F,) is ``1 - k_t`` of each fragment's surface, ``surface`` (F,) its
    object id (the notes' surface identifier); ``fragments.transmittance`` (or 1) the
    ``e^{-a d}`` of each. A pixel whose list is one opaque
    fragment covering it wholly gives that fragment weight 1; the other lists are
    resolved by the rule of the module docstring, a block of lists at a time.
    """
    n_pixels = fragments.width * fragments.height
    count = np.bincount(fragments.pixel, minlength=n_pixels)
    weight = np.zeros(len(fragments))
    left = np.where(count == 0, 1.0, 0.0)
    whole = (count[fragments.pixel] == 1) & (fragments.coverage == 1.0) & (opacity == 1.0)
    weight[whole] = 1.0
    absorbed = None if fragments.transmittance is None else 1.0 - fragments.transmittance
    rows = np.flatnonzero(~whole)                       # the lists' fragments, by pixel then depth
    if len(rows) == 0:
        return weight, left
    pixel = fragments.pixel[rows]
    first = np.flatnonzero(np.r_[True, pixel[1:] != pixel[:-1]])
    rank = np.arange(len(rows)) - np.repeat(first, np.diff(np.r_[first, len(rows)]))
    at_list = np.searchsorted(first, np.arange(CHUNK, len(rows), CHUNK))      # blocks end where a list begins
    for block in np.split(np.arange(len(rows)), np.unique(first[at_list[at_list < len(first)]])):
        at = rows[block]
        pixels, local = np.unique(pixel[block], return_inverse=True)
        # the share of what lies behind that each fragment takes: 1 - k_t e^{-a d}
        blocks = None if absorbed is None else opacity[at] + (1.0 - opacity[at]) * absorbed[at]
        weight[at], left[pixels] = _resolve_lists(local, len(pixels), rank[block], fragments.mask[at],
                                                  fragments.coverage[at], opacity[at], surface[at], blocks)
    return weight, left


def blend(fragments: Fragments, weight, left, values, background) -> np.ndarray:
    """``sum_f weight_f values_f + left background`` per pixel: (H * W, C) from ``values`` (F, C)."""
    n_pixels = fragments.width * fragments.height
    out = left[:, None] * np.asarray(background, dtype=np.float64)
    for c in range(values.shape[1]):
        out[:, c] += np.bincount(fragments.pixel, weight * values[:, c], minlength=n_pixels)
    return out


def _resolve_lists(local, n_pixels, rank, mask, area, opacity, surface, blocks=None):
    """Weights (n,) of a block of list fragments and the background weight of their pixels.

    ``local`` (n,) is each fragment's pixel among the block's ``n_pixels``, ``rank`` its
    place in its list, ``blocks`` (n,) the share ``1 - T`` of what lies behind it that it
    takes (None: ``opacity``, nothing is absorbed). Two passes by the rule of the module
    docstring: the fragments' layers, then front to back the k-th layer of every list at a
    time, with per pixel the weight ``left`` not yet given and per subsample the
    transmittance.
    """
    layer = layers(rank, mask, surface)
    transmittance = np.ones((n_pixels, SUBSAMPLES))
    left = np.ones(n_pixels)
    weights = np.zeros(len(local))
    order = radix_sort(np.arange(len(layer)), layer)          # rows are by pixel, then rank
    for k, step in enumerate(np.split(order, np.cumsum(np.bincount(layer))[:-1])):
        p, m, a, alpha = local[step], mask[step], area[step], opacity[step]
        beta = alpha if blocks is None else blocks[step]
        starts = np.flatnonzero(np.r_[True, p[1:] != p[:-1]])
        group = np.cumsum(np.r_[False, p[1:] != p[:-1]])
        pix = p[starts]
        u = left[pix]
        if k == 0:                                   # nothing in front: t = 1
            t, estimate = 1.0, a
        else:
            t = transmittance[pix]
            seen = t.mean(axis=1)[group]             # slivers: anywhere in the pixel
            some = np.flatnonzero(m != 0)
            seen[some] = np.einsum("nk,nk->n", t[group[some]], unpack(m[some])) / np.bitwise_count(m[some])
            estimate = a * seen
        total, layer_area = np.add.reduceat(estimate, starts), np.add.reduceat(a, starts)
        share = np.where((total > 0)[group], estimate / np.where(total > 0, total, 1.0)[group],
                         a / np.where(layer_area > 0, layer_area, 1.0)[group])
        scale = np.minimum(1.0, u / np.where(total > 0, total, 1.0))
        cover = np.where((layer_area >= 1.0 - WHOLE)[group], u[group] * share, estimate * scale[group])
        weights[step] = weight = alpha * cover
        left[pix] = np.maximum(u - np.bincount(group, weight if blocks is None else beta * cover), 0.0)
        # A layer is one surface with disjoint masks: each subsample behind one fragment at most,
        # which takes its share there; where the shares differ across a layer (an absorbing
        # object's triangles, each its own e^{-a d}), fragment by fragment.
        blocked = beta[starts, None] * unpack(np.bitwise_or.reduceat(m, starts))
        mixed = False if blocks is None else np.maximum.reduceat(beta, starts) != np.minimum.reduceat(beta, starts)
        if np.any(mixed):
            rows = np.flatnonzero(mixed[group])
            blocked[mixed] = np.add.reduceat(beta[rows, None] * unpack(m[rows]), np.searchsorted(rows, starts[mixed]))
        transmittance[pix] = t * (1.0 - blocked)
    return weights, left


def layers(rank, mask, surface) -> np.ndarray:
    """Layer index (F,) of each fragment in its list (rows by pixel, then rank): a new layer
    where the surface changes or the mask meets the layer's masks so far.

    Runs of one surface are found at once; only the runs whose masks overlap (a surface
    folding over itself in the pixel) are walked, fragment by fragment, to split them.
    """
    start = (rank == 0) | (surface != np.roll(surface, 1))
    runs = np.flatnonzero(start)
    run = np.cumsum(start) - 1
    clash = np.bitwise_count(np.bitwise_or.reduceat(mask, runs)) != np.add.reduceat(np.bitwise_count(mask), runs)
    rows = np.flatnonzero(clash[run])
    held = np.zeros(len(runs), dtype=np.uint32)
    position = rows - runs[run[rows]]
    for k in range(int(position.max(initial=-1)) + 1):
        at = rows[position == k]
        r, m = run[at], mask[at]
        split = (m & held[r]) != 0
        start[at[split]] = True
        held[r] = np.where(split, m, held[r] | m)
    count = np.cumsum(start)
    return count - count[np.flatnonzero(rank == 0)][np.cumsum(rank == 0) - 1]


def unpack(mask) -> np.ndarray:
    """Coverage masks (n,) uint32 to (n, 32) float64 bits, column k = subsample k."""
    as_bytes = np.ascontiguousarray(mask, dtype="<u4").view(np.uint8).reshape(-1, 4)
    return np.unpackbits(as_bytes, axis=1, bitorder="little").astype(np.float64)
