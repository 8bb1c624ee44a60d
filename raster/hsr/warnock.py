"""Warnock's area subdivision (``hsr="warnock"``): divide and conquer over image areas.

An *area* is a rectangle of pixels ``[x0, x1) x [y0, y1)``, i.e. the set of its pixel
centres. Every polygon (image-space triangle) stands in one of the notes' four relations
to an area: *surrounding* (covers every centre of the area), *overlapping* (partly in,
partly out), *inside* (contained: it can cover no centre outside the area) or *outside*
(disjoint: covers no centre of the area). An area is finished when

- every polygon is outside: background (ending ``"empty"``);
- one polygon is inside or overlapping and nothing else: it is scan-converted inside the
  area with the project's fill rule (``"single"``);
- one surrounding polygon is alone: it fills the area (``"surrounding"``);
- a surrounding polygon is nearer than every other polygon's plane at the four corner
  pixel centres, hence (depths ``1/z`` being linear on the image) everywhere in the area:
  it fills the area (``"front"``);

otherwise the area is split in four and each child inherits the polygons that were not
outside, with what is known of them: a polygon surrounding the area surrounds the child,
one whose box lies in the child is inside it, and neither is tested again. Areas are
processed breadth first, one subdivision level at a time, the (area, candidate polygon)
pairs of a level classified in vectorized passes over runs of consecutive areas sized to
stay in cache. The areas of a level form a grid (the halvings of the image's columns
times those of its rows), so the filled ones are painted on that grid and the image is
the finest grid scaled up to pixels. Single pixels end the recursion (``"pixel"``):
there the nearest polygon covering the centre wins, decided with the Z-buffer's own
spans, fragment depth and tie rule (lowest triangle index on an exact depth tie), so the
result is the Z-buffer's at every pixel centre.

Exactness needs the classification to be conservative: a polygon called outside covers
no centre and one called surrounding covers all of them under the fill rule, with a
floating-point margin that sends doubtful cases down a level instead of guessing; the
test is the separating-axis test of the triangle against the rectangle spanned by the
area's pixel centres, so a triangle whose bounding box meets the area but which misses
it is outside. The front test likewise keeps a margin wider than the rounding of both
depth computations and the Z-buffer's depth-key quantization.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from . import depthkey
from .rasterize import edge_slope, fragments, inverse_depth_planes, row_range, sorted_vertices
from .registry import Method, opaque
from .depthkey import span_base

OUTSIDE, OVERLAPPING, INSIDE, SURROUNDING = 0, 1, 2, 3
RELATIONS = ("outside", "overlapping", "inside", "surrounding")
ENDINGS = ("empty", "single", "surrounding", "front", "pixel")

EPS = np.finfo(np.float64).eps
#: Rounding allowance, in units of eps times the size of the operands.
SLACK = 64.0
#: A level's areas are settled in parts of consecutive areas with about this many
#: candidate pairs (keeps the temporaries in cache).
PART_PAIRS = 1 << 15
#: Candidate pairs resolved together at single pixels (keeps the temporaries in cache).
PIXEL_PAIRS = 1 << 13


def select(condition, value, out) -> np.ndarray:
    """``out`` (float64, overwritten and returned) takes ``value`` where ``condition``.

    A bitwise select, branch-free: masked copies on unpredictable conditions are slow.
    """
    mask = condition.view(np.int8).astype(np.int64)
    np.negative(mask, out=mask)                             # all bits set where the condition holds
    bits = out.view(np.int64)
    change = value.view(np.int64) ^ bits
    change &= mask
    bits ^= change
    return out


def pack(re, im) -> np.ndarray:
    """Two float arrays as one complex array ``re + i im``, exactly.

    Pairs of values always used together are packed so that one gather fetches both.
    """
    out = np.empty(np.shape(re), dtype=np.complex128)
    out.real, out.imag = re, im
    return out


@dataclass
class Polygons:
    """What the classification needs of every image-space triangle (column ``t``), packed (:func:`pack`).

    xs, ys : (T,) complex ``xmin - margin + i (xmax + margin)`` and ``ymin + i ymax``, the
        bounding box in pixels, widened in x by the rounding margin (rows are exact under
        the fill rule).
    ab, c : (3, T) complex ``a + i b`` and float ``c`` of the edge function ``a x + b y + c``
        of edge k = 0, 1, 2 (vertex k to k + 1), positive inside and scaled so that
        ``|a| + |b|`` is the edge's length in the L1 norm. Degenerate triangles have
        all-zero edges, so their edges never make them outside or surrounding.
    margin : distance in pixels (the same for all) within which a pixel centre counts as
        on an edge: it bounds the rounding of the edge functions and of the fill rule's
        edge crossings, so doubtful pairs are neither outside nor surrounding.
    """

    xs: np.ndarray
    ys: np.ndarray
    ab: np.ndarray
    c: np.ndarray
    margin: float


@dataclass
class Pairs:
    """Candidate (area, polygon) pairs of one level, sorted by area.

    area, tri : (N,) int64 indices of the area (in its level) and of the triangle;
    known : (N,) int8 what is known of the relation before any test: ``INSIDE`` when the
        polygon's box lies in the area (:func:`box_within`), ``SURROUNDING`` when the
        polygon surrounds the area's parent (hence the area), ``OVERLAPPING`` otherwise.
    """

    area: np.ndarray
    tri: np.ndarray
    known: np.ndarray


def polygon_table(xy, extent) -> Polygons:
    """Bounding boxes and edge functions of image-space triangles ``xy`` (T, 3, 2).

    ``extent`` is the largest pixel coordinate of any area (the image's larger side); with
    the vertices' own size it scales the rounding margin.
    """
    x, y = np.ascontiguousarray(xy[..., 0].T), np.ascontiguousarray(xy[..., 1].T)      # (3, T)
    size = max(float(np.abs(xy).max(initial=0.0)), extent) + 1.0
    ex, ey = np.roll(x, -1, axis=0) - x, np.roll(y, -1, axis=0) - y         # edge k: vertex k -> k + 1
    twice_area = ex[0] * ey[1] - ey[0] * ex[1]
    sign = np.where(np.abs(twice_area) > SLACK * EPS * size ** 2, np.sign(twice_area), 0.0)
    margin = SLACK * EPS * size
    return Polygons(xs=pack(x.min(axis=0) - margin, x.max(axis=0) + margin), ys=pack(y.min(axis=0), y.max(axis=0)),
                    ab=pack(-sign * ey, sign * ex), c=sign * (ey * x - ex * y), margin=margin)


@dataclass
class Frames:
    """Areas ``[x0, x1) x [y0, y1)`` and the rectangle spanned by their pixel centres.

    x0, y0, x1, y1 : (N,) float; centre : (N,) complex ``cx + i cy``, the centre of
    ``[x0 + 0.5, x1 - 0.5] x [y0 + 0.5, y1 - 0.5]``; half : complex half width + i half
    height; reach : ``half`` grown by the margin in both parts.
    """

    x0: np.ndarray
    y0: np.ndarray
    x1: np.ndarray
    y1: np.ndarray
    centre: np.ndarray
    half: np.ndarray
    reach: np.ndarray


def area_frames(x0, y0, x1, y1, margin) -> Frames:
    """The :class:`Frames` of areas ``[x0, x1) x [y0, y1)`` (integer pixel bounds)."""
    x0, y0, x1, y1 = (np.asarray(v, dtype=np.float64) for v in (x0, y0, x1, y1))
    hw, hh = (x1 - x0 - 1) * 0.5, (y1 - y0 - 1) * 0.5
    return Frames(x0, y0, x1, y1, centre=pack((x0 + x1) * 0.5, (y0 + y1) * 0.5), half=pack(hw, hh),
                  reach=pack(hw + margin, hh + margin))


def box_meets(xs, ys, frames) -> np.ndarray:
    """Whether boxes (``Polygons.xs``, ``Polygons.ys`` entries) may cover a pixel centre of their areas ``frames``.

    A centre ``(xc, yc)`` is covered only when ``ymin <= yc < ymax``.
    """
    return ((ys.imag > frames.y0 + 0.5) & (ys.real <= frames.y1 - 0.5)
            & (xs.imag > frames.x0 + 0.5) & (xs.real <= frames.x1 - 0.5))


def box_within(xs, ys, frames) -> np.ndarray:
    """Whether boxes (``Polygons.xs``, ``Polygons.ys`` entries), margin included, lie in their areas ``frames``."""
    return (xs.real >= frames.x0) & (xs.imag <= frames.x1) & (ys.real >= frames.y0) & (ys.imag <= frames.y1)


def candidates(polygons: Polygons, frames: Frames) -> Pairs:
    """The candidates of one area ``frames``: the polygons whose boxes meet it (inside when the box lies in it)."""
    tri = box_meets(polygons.xs, polygons.ys, frames).nonzero()[0]
    inside = box_within(polygons.xs[tri], polygons.ys[tri], frames)
    return Pairs(np.zeros(len(tri), dtype=np.int64), tri, np.where(inside, np.int8(INSIDE), np.int8(OVERLAPPING)))


def relate(polygons: Polygons, pairs: Pairs, frames: Frames) -> np.ndarray:
    """Relation (``OUTSIDE`` .. ``SURROUNDING``, int8) of each pair's polygon to its area.

    ``frames`` : the areas, which the polygons' boxes must meet (:func:`box_meets`). The
    relations already known (``pairs.known``) stand. Otherwise an edge separates when the
    whole rectangle of the area's pixel centres lies beyond it (given the boxes meet, the
    separating-axis test of a triangle against a rectangle), and the polygon surrounds
    when that rectangle lies inside all three edges.
    """
    relation = pairs.known.copy()
    cut = (relation == OVERLAPPING).nonzero()[0]       # polygons crossing the area's border
    tri, area = pairs.tri[cut], pairs.area[cut]
    centre, reach = frames.centre[area], frames.reach[area]
    surrounds = np.ones(len(cut), dtype=bool)
    separated = np.zeros(len(cut), dtype=bool)
    for k in range(3):
        ab = polygons.ab[k][tri]
        value = ab.real * centre.real
        value += ab.imag * centre.imag
        value += polygons.c[k][tri]                         # the edge function at the centre
        extent = np.abs(ab.real) * reach.real
        extent += np.abs(ab.imag) * reach.imag              # its range over the rectangle, with the margin
        surrounds &= value > extent
        separated |= value < -extent
    relation[cut[surrounds.nonzero()[0]]] = SURROUNDING
    relation[cut[separated.nonzero()[0]]] = OUTSIDE
    return relation


def classify(xy, area) -> np.ndarray:
    """Relation of each triangle ``xy`` (T, 3, 2) to one pixel area ``(x0, y0, x1, y1)``.

    Returns (T,) int8: ``OUTSIDE``, ``OVERLAPPING``, ``INSIDE`` or ``SURROUNDING``
    (names in ``RELATIONS``). Conservative: outside means no pixel centre of the area is
    covered under the fill rule, surrounding means every one is.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 3 or xy.shape[1:] != (3, 2) or not np.isfinite(xy).all():
        raise SceneError(f"warnock classify xy: expected finite (T, 3, 2) triangles, got shape {xy.shape}")
    if (len(area) != 4 or not all(isinstance(v, (int, np.integer)) for v in area)
            or area[2] <= area[0] or area[3] <= area[1]):
        raise SceneError(f"warnock classify area: expected integers (x0, y0, x1, y1) with x0 < x1, y0 < y1, "
                         f"got {area!r}")
    polygons = polygon_table(xy, max(abs(int(v)) for v in area))
    frames = area_frames(*(np.array([v]) for v in area), polygons.margin)
    pairs = candidates(polygons, frames)
    relation = np.full(len(xy), OUTSIDE, dtype=np.int8)
    relation[pairs.tri] = relate(polygons, pairs, frames)
    return relation


def front_polygon(area, tri, relation, frames, planes, delta, n_areas) -> np.ndarray:
    """Per area, the surrounding polygon nearer than every other candidate, or -1.

    ``area``, ``tri``, ``relation`` : candidate pairs, sorted by area, every area among them
    having a surrounding polygon; ``frames`` the areas; ``planes`` complex ``a + i b`` and
    float ``c`` of ``1/z = a x + b y + c``. A polygon S wins when
    ``1/z_S (1 - delta) - m_S > 1/z_Q (1 + delta) + m_Q`` at the four corner pixel centres
    for every other candidate Q, ``m`` bounding the rounding of a plane evaluation and
    ``delta`` the depth key's quantization; the inequality is linear, so it then holds at
    every centre of the area. The corners are tested in turn, each for the areas S has not
    yet lost.
    """
    winner = np.full(n_areas, -1, dtype=np.int64)
    if len(area) == 0:
        return winner
    cx, cy, hw, hh = frames.centre.real, frames.centre.imag, frames.half.real, frames.half.imag
    xs, ys = (cx - hw, cx + hw), (cy - hh, cy + hh)           # the areas' corner pixel centres
    corners = [pack(xs[i], ys[j]) for i, j in ((0, 0), (1, 0), (0, 1), (1, 1))]
    ab, c = planes[0][tri], planes[1][tri]
    a, b = ab.real, ab.imag
    scale = pack(2 * xs[1] + 2, ys[1] + 1)[area]
    margin = 2 * SLACK * EPS * (np.abs(a) * scale.real + np.abs(b) * scale.imag + np.abs(c))

    def inverse_z(corner, pairs):
        """1/z of the planes of ``pairs`` at a corner (``corners`` entry) of their areas."""
        at = corner[area[pairs]]
        return a[pairs] * at.real + b[pairs] * at.imag + c[pairs]

    # Only the surrounding polygon with the largest lower bound at the first corner can win
    # (on a tie, whichever is picked is beaten by the other).
    alive = slice(None)                                     # the pairs still tested: all at first
    inv = inverse_z(corners[0], alive)
    surrounding = (relation == SURROUNDING).nonzero()[0]
    low = inv[surrounding] * (1 - delta) - margin[surrounding]
    best = np.full(n_areas, -np.inf)
    np.maximum.at(best, area[surrounding], low)
    top = surrounding[low == best[area[surrounding]]]
    pick = np.full(n_areas, -1, dtype=np.int64)
    pick[area[top]] = top
    chosen = pick[pick >= 0]                                # S, one per area
    is_chosen = np.zeros(len(area), dtype=bool)
    is_chosen[chosen] = True
    lower, lost = np.empty(n_areas), np.zeros(n_areas, dtype=bool)
    for k, corner in enumerate(corners):
        if k:
            inv = inverse_z(corner, alive)
        lower[area[chosen]] = inverse_z(corner, chosen) * (1 - delta) - margin[chosen]
        inv *= 1 + delta
        inv += margin[alive]
        at = area[alive]
        lost[at[((inv >= lower[at]) & ~is_chosen[alive]).nonzero()[0]]] = True
        alive = (~lost[area]).nonzero()[0] if k == 0 else alive[(~lost[at]).nonzero()[0]]
        chosen = chosen[(~lost[area[chosen]]).nonzero()[0]]
    won = ((pick >= 0) & ~lost).nonzero()[0]
    winner[won] = tri[pick[won]]
    return winner


@dataclass
class Axis:
    """One image axis at one subdivision level: its intervals ``[start, stop)`` of pixels.

    ``mid`` : where each interval is halved, ``start + ceil(width / 2)``; ``halves`` : 1 or
    2, its halves at the next level (a one-pixel interval is its own half); ``first`` : the
    index there of its first half, the second following it.
    """

    start: np.ndarray
    stop: np.ndarray
    mid: np.ndarray
    halves: np.ndarray
    first: np.ndarray


@functools.lru_cache(maxsize=16)
def axis_levels(size, levels) -> tuple[Axis, ...]:
    """One image axis of ``size`` pixels at subdivision levels 0 .. ``levels`` - 1.

    Level 0 is ``[0, size)``; an interval is halved into ``[start, mid)`` and ``[mid, stop)``,
    the second half dropped when empty. An area of a level is an interval of the x axis
    times one of the y axis at that level. The result is shared (cached): not to be modified.
    """
    start, stop = np.zeros(1, dtype=np.int64), np.array([size], dtype=np.int64)
    axes = []
    for _ in range(levels):
        mid = start + (stop - start + 1) // 2
        split = (mid < stop).nonzero()[0]
        halves = np.ones(len(start), dtype=np.int64)
        halves[split] = 2
        first = np.cumsum(halves) - halves
        axes.append(Axis(start, stop, mid, halves, first))
        start, stop = np.empty((2, len(start) + len(split)), dtype=np.int64)
        start[first], stop[first] = axes[-1].start, mid
        start[first[split] + 1], stop[first[split] + 1] = mid[split], axes[-1].stop[split]
    return tuple(axes)


def children(polygons, pairs, x_axis, y_axis, ix, iy):
    """Split areas ``(ix, iy)`` of a level in four; hand each child the candidates whose box meets it.

    ``pairs`` : the candidates of the areas being split (``pairs.area`` indexes ``ix``,
    ``iy``), ``pairs.known`` their relation to it; ``x_axis``, ``y_axis`` : the level's
    axes. Returns the children's ``(ix, iy)`` at the next level (quadrant-major, empty
    ones dropped) and their candidate :class:`Pairs`, sorted by child.
    """
    n = len(ix)
    right, bottom = x_axis.halves[ix] > 1, y_axis.halves[iy] > 1
    xm, ym = x_axis.mid[ix].astype(np.float64), y_axis.mid[iy].astype(np.float64)
    # Centre lines: left/top children's last centres, right/bottom children's first (none
    # when a child is empty, the area being one pixel wide or high).
    area = pairs.area
    lines_x = pack(xm - 0.5, np.where(right, xm + 0.5, np.inf))[area]
    lines_y = pack(ym - 0.5, np.where(bottom, ym + 0.5, np.inf))[area]
    xs, ys = polygons.xs[pairs.tri], polygons.ys[pairs.tri]
    to_left, to_right = xs.real <= lines_x.real, xs.imag > lines_x.imag
    to_top, to_bottom = ys.real <= lines_y.real, ys.imag > lines_y.imag
    picked = [(x & y).nonzero()[0] for y in (to_top, to_bottom) for x in (to_left, to_right)]
    nonempty = np.concatenate([np.ones(n, dtype=bool), right, bottom, right & bottom])
    renumber = (np.cumsum(nonempty) - 1).reshape(4, n)
    child = np.concatenate([renumber[i][area[k]] for i, k in enumerate(picked)])
    taken = np.concatenate(picked)
    # Surrounding the parent: surrounding the children (OVERLAPPING + 2 = SURROUNDING).
    known = (pairs.known == SURROUNDING).view(np.int8) * np.int8(2) + np.int8(OVERLAPPING)
    inside = pairs.known == INSIDE
    if inside.any():
        # A box in the parent lies in a child when it stays on one side of each line, the
        # child's side for every child it meets (OVERLAPPING + 1 = INSIDE).
        pxm, pym = lines_x.real + 0.5, lines_y.real + 0.5
        inside &= (xs.imag <= pxm) | (xs.real >= pxm)
        inside &= (ys.imag <= pym) | (ys.real >= pym)
        known += inside.view(np.int8)
    known = known[taken]
    left, top = x_axis.first[ix], y_axis.first[iy]
    made = nonempty.nonzero()[0]
    cells = np.concatenate([left, left + 1, left, left + 1])[made], np.concatenate([top, top, top + 1, top + 1])[made]
    return cells, Pairs(child, pairs.tri[taken], known)


@dataclass
class Subdivision:
    """What the subdivision leaves to draw, and its endings, filled in part by part (:meth:`settle`).

    axes : per level, its (x, y) :class:`Axis`.
    solid : per level, lists of ``(tri, ix, iy)``: the areas one surrounding polygon fills
        ("surrounding" and "front" endings).
    single : list of ``(tri, x0, y0, x1, y1)``: the areas left to one inside or overlapping
        polygon.
    pixel_pairs : list of ``(area, tri)``: the candidates of the areas whose children are
        single pixels, sorted by area; ``pixel_rects`` : list of those areas' ``(x0, y0, x1, y1)``;
        ``n_last`` : how many such areas so far (``area`` numbers them all).
    endings : how many areas ended each way (``ENDINGS``).

    The lists of arrays start with an empty entry, so they always concatenate.
    """

    axes: list
    solid: list = field(default_factory=list)
    single: list = field(default_factory=lambda: [(np.zeros(0, dtype=np.int64),) * 5])
    pixel_pairs: list = field(default_factory=lambda: [(np.zeros(0, dtype=np.int64),) * 2])
    pixel_rects: list = field(default_factory=lambda: [(np.zeros(0, dtype=np.int64),) * 4])
    endings: dict = field(default_factory=lambda: dict.fromkeys(ENDINGS, 0))
    n_last: int = 0

    def settle(self, polygons, planes, delta, level, ix, iy, pairs):
        """Classify areas ``(ix, iy)`` of ``level`` with their candidates, record those that end.

        Returns the single pixels now found below them (in areas of one pixel they are the
        area itself), and the children of the areas left open: their cells at the next
        level (quadrant-major) and candidate :class:`Pairs` (sorted by child).
        """
        x_axis, y_axis = self.axes[level]
        rect = (x_axis.start[ix], y_axis.start[iy], x_axis.stop[ix], y_axis.stop[iy])
        n_areas = len(ix)
        frames = area_frames(*rect, polygons.margin)
        relation = relate(polygons, pairs, frames)
        area, tri = pairs.area, pairs.tri
        kept = relation != OUTSIDE
        keep = kept.nonzero()[0]
        count = np.bincount(area[keep], minlength=n_areas)
        self.endings["empty"] += n_areas - int(np.count_nonzero(count))
        open_ = count > 1
        filled, fill = [], []

        lone = (count == 1).nonzero()[0]
        if len(lone):
            lone_pair = keep[(np.cumsum(count) - count)[lone]]
            surrounds = relation[lone_pair] == SURROUNDING
            alone, full = (~surrounds).nonzero()[0], surrounds.nonzero()[0]
            self.single.append((tri[lone_pair[alone]], *(r[lone[alone]] for r in rect)))
            self.endings["single"] += len(alone)
            self.endings["surrounding"] += len(full)
            filled.append(lone[full])
            fill.append(tri[lone_pair[full]])

        surrounding = (relation == SURROUNDING).nonzero()[0]
        if len(surrounding):
            surrounded = np.zeros(n_areas, dtype=bool)
            surrounded[area[surrounding]] = True
            contested = (kept & (open_ & surrounded)[area]).nonzero()[0]
            winner = front_polygon(area[contested], tri[contested], relation[contested], frames, planes, delta,
                                   n_areas)
            front = (winner >= 0).nonzero()[0]
            self.endings["front"] += len(front)
            open_[front] = False
            filled.append(front)
            fill.append(winner[front])
        if filled:
            filled = np.concatenate(filled)
            self.solid[level].append((np.concatenate(fill), ix[filled], iy[filled]))

        w, h = rect[2] - rect[0], rect[3] - rect[1]
        last = open_ & (w <= 2) & (h <= 2)              # its children are single pixels
        pixels_below = 0
        if last.any():
            fate = (last.view(np.int8) + 2 * open_.view(np.int8))[area]      # 3: last, 2: split
            fate *= kept
            on_last = (fate == 3).nonzero()[0]
            self.pixel_pairs.append(((np.cumsum(last) - 1)[area[on_last]] + self.n_last, tri[on_last]))
            last = last.nonzero()[0]
            self.pixel_rects.append(tuple(r[last] for r in rect))
            self.n_last += len(last)
            size = w[last] * h[last]
            self.endings["pixel"] += int(size.sum())
            pixels_below = int(size.sum()) - int(np.count_nonzero(size == 1))
            open_[last] = False
            on = (fate == 2).nonzero()[0]
        else:
            on = (kept & open_[area]).nonzero()[0]
        going = open_.nonzero()[0]
        if not len(going):
            return pixels_below, ((going, going), Pairs(going, going, going.astype(np.int8)))
        on = Pairs((np.cumsum(open_) - 1)[area[on]], tri[on], relation[on])
        return pixels_below, children(polygons, on, x_axis, y_axis, ix[going], iy[going])


def parts(area, n_areas, size):
    """Split areas ``0 .. n_areas - 1`` into runs of consecutive areas with about ``size`` pairs.

    ``area`` : the pairs' areas, sorted. Returns ``(lo, hi, first, end)``: areas [lo, hi)
    and their pairs [first, end) (a run may hold more pairs when one area does).
    """
    if len(area) <= size:
        return [(0, n_areas, 0, len(area))]
    bounds = np.unique(np.concatenate([[0], area[size::size], [n_areas]]))
    starts = np.searchsorted(area, bounds)
    return [(int(bounds[i]), int(bounds[i + 1]), int(starts[i]), int(starts[i + 1])) for i in range(len(bounds) - 1)]


def subdivide(polygons, planes, delta, width, height) -> tuple[Subdivision, dict]:
    """Breadth-first subdivision of the image, one level at a time; returns it and its statistics.

    A level's areas are settled in parts (:func:`parts`) of ``PART_PAIRS`` candidates or
    so; each part's children are numbered after the previous part's.
    """
    width, height = int(width), int(height)
    levels = max(1, (max(width, height) - 1).bit_length())          # until areas are 2 x 2 at most
    done = Subdivision(axes=list(zip(axis_levels(width, levels), axis_levels(height, levels))))
    pairs = candidates(polygons, area_frames(0, 0, width, height, polygons.margin))
    ix = iy = np.zeros(1, dtype=np.int64)
    visited, classified = [], []
    pixels_below = 0                     # single pixels of the areas settled last level
    for level in range(levels):
        visited.append(len(ix) + pixels_below)
        classified.append(len(pairs.tri))
        done.solid.append([])
        pixels_below, cells, below = 0, [], []
        for lo, hi, first, end in parts(pairs.area, len(ix), PART_PAIRS):
            part = Pairs(pairs.area[first:end] - lo if lo else pairs.area[first:end], pairs.tri[first:end],
                         pairs.known[first:end])
            pixels, (child_cells, child_pairs) = done.settle(polygons, planes, delta, level, ix[lo:hi], iy[lo:hi],
                                                             part)
            pixels_below += pixels
            if cells:
                child_pairs.area += sum(len(c[0]) for c in cells)
            cells.append(child_cells)
            below.append(child_pairs)
        if len(cells) == 1:
            (ix, iy), pairs = cells[0], below[0]
        else:
            ix, iy = (np.concatenate(c) for c in zip(*cells))
            pairs = Pairs(*(np.concatenate(p) for p in zip(*((b.area, b.tri, b.known) for b in below))))
        if not len(ix):
            break
    if pixels_below:
        visited.append(pixels_below)
    stats = {"areas_visited": int(sum(visited)), "areas_per_level": visited, "pairs_per_level": classified,
             "max_depth": len(visited) - 1, "endings": done.endings}
    return done, stats


def paint(axes, solid) -> np.ndarray:
    """(H W,) int64 image of the solid areas: their polygon, -1 elsewhere.

    ``solid`` : per level, lists of ``(tri, ix, iy)``. Each level's areas are cells of a grid
    (x intervals times y intervals); a level's grid is the previous one with every cell
    repeated over its halves, its filled cells then set, and the last grid is scaled up to
    pixels.
    """
    depth = max((level for level, fills in enumerate(solid) if any(len(f[0]) for f in fills)), default=0)
    grid = np.full((1, 1), -1, dtype=np.int64)
    for level in range(depth + 1):
        if level:
            x_axis, y_axis = axes[level - 1]
            grid = np.repeat(np.repeat(grid, x_axis.halves, axis=1), y_axis.halves, axis=0)
        for tri, ix, iy in solid[level]:
            grid[iy, ix] = tri
    x_axis, y_axis = axes[depth]
    return np.repeat(np.repeat(grid, x_axis.stop - x_axis.start, axis=1), y_axis.stop - y_axis.start,
                     axis=0).ravel()                        # columns first: rows then copy whole


def area_rows(x0, y0, x1, y1):
    """Every row of every area: (area index, row) arrays, areas in order, rows ascending."""
    heights = y1 - y0
    index = np.repeat(np.arange(len(y0)), heights)
    starts = np.cumsum(heights) - heights
    return index, y0[index] + (np.arange(len(index)) - starts[index])


class RowSpans:
    """The fill rule's span of any triangle on any row, computed on demand.

    Per triangle: its vertices ordered by y (:func:`raster.rasterize.sorted_vertices`), the
    slopes of its long edge (top to bottom vertex) and of its two short edges
    (:func:`raster.rasterize.edge_slope`) and its rows (:func:`raster.rasterize.row_range`).
    A span's ends are the crossings of the long edge and of the short edge above or below
    the middle vertex, each ``edge_x``'s expression from the edge's upper end, rounded up
    to the first pixel centre at or after it: bit for bit the spans of
    :func:`raster.rasterize.row_spans`, which the Z-buffer draws.
    """

    def __init__(self, xy, height):
        xa, ya, xm, ym, xb, yb = sorted_vertices(xy)
        with np.errstate(divide="ignore", invalid="ignore"):         # flat edges: never crossed
            slopes = edge_slope(xa, ya, xb, yb), edge_slope(xa, ya, xm, ym), edge_slope(xm, ym, xb, yb)
        self.per_triangle = (xa, ya, xm, ym, *slopes, *row_range(xy, height))

    def __call__(self, tri, *rows):
        """Per array of rows, the spans of triangles ``tri`` there: float ``(x0, x1)``.

        x0 is the first covered column clipped at 0 (the Z-buffer's span start within the
        image), x1 one past the last, not clipped; ``x1 <= x0`` where the row is not the
        triangle's (both may then be NaN for a triangle without rows).
        """
        xa, ya, xm, ym, long_slope, upper_slope, lower_slope, first, last = (v[tri] for v in self.per_triangle)
        spans = []
        for row in rows:
            yc = row + 0.5
            dy = yc - ya
            with np.errstate(invalid="ignore"):                 # flat edges, on rows they do not cross
                long = dy * long_slope + xa                     # edge_x from the top vertex
                short = dy * upper_slope + xa                   # above the middle vertex, else below
                select(yc >= ym, (yc - ym) * lower_slope + xm, out=short)
            x0 = np.minimum(long, short)
            x1 = np.maximum(long, short, out=long)
            for x in (x0, x1):
                x -= 0.5
                np.ceil(x, out=x)
            np.maximum(x0, 0.0, out=x0)
            np.putmask(x1, (row < first) | (row >= last), -1.0)
            spans.append((x0, x1))
        return spans


def fill_single(spans, tri, x0, y0, x1, y1, width):
    """Fragments (triangle, pixel index) of each lone polygon ``tri[i]`` inside its area i."""
    index, row = area_rows(x0, y0, x1, y1)
    t = tri[index]
    [(sx0, sx1)] = spans(t, row)
    cx0, cx1 = np.maximum(sx0, x0[index]), np.minimum(sx1, x1[index])
    keep = (cx1 > cx0).nonzero()[0]
    ft, pixel, _ = fragments(t[keep], row[keep], cx0[keep].astype(np.int64), cx1[keep].astype(np.int64), width)
    return ft, pixel


def resolve_pixels(spans, planes, layout, area, tri, rects, width):
    """The Z-buffer's choice at the pixels of areas of at most 2 x 2 pixels.

    ``spans`` : the :class:`RowSpans` of the triangles; ``area``, ``tri`` : candidate
    pairs; ``rects`` : the areas' ``(x0, y0, x1, y1)``;
    ``planes`` : complex ``a + i b`` and float ``c`` of ``1/z = a x + b y + c``;
    ``layout`` : the depth key's layout (:func:`raster.hsr.depthkey.layout`). Each candidate's fragment at each of
    the area's pixel centres it covers gets the Z-buffer's depth (1/z stepped along the
    span from the span's first column) and key (depth bits above the triangle index); the
    smallest key of a pixel wins. Pairs are taken ``PIXEL_PAIRS`` at a time. Returns the covered
    pixels' indices (row * width + column), their triangles, and the number of fragments
    compared.
    """
    nothing = depthkey.empty(layout)
    best = np.full(4 * len(rects[0]), nothing, dtype=np.uint64)      # slot 4 area + 2 (row - y0) + (column - x0)
    compared = 0
    for start in range(0, len(tri), PIXEL_PAIRS):
        some_area, some_tri = area[start:start + PIXEL_PAIRS], tri[start:start + PIXEL_PAIRS]
        x0, y0, x1, y1 = (r[some_area] for r in rects)
        ab, c = planes[0][some_tri], planes[1][some_tri]
        a, b = ab.real, ab.imag
        slot0 = 4 * some_area - x0
        for k, (sx0, sx1) in enumerate(spans(some_tri, y0, y0 + 1)):
            row = y0 + k
            lo, hi = np.maximum(sx0, x0), np.minimum(sx1, x1)   # the span inside the area
            if k:
                hi[(row >= y1).nonzero()[0]] = -1.0     # a one-row area
            base = span_base((a, b, c), row, sx0)
            for j in range(2):
                on = (hi - lo > j).nonzero()[0]
                column = lo[on] + j
                inv_z = a[on] * column
                inv_z += base[on]
                key = depthkey.encode(inv_z, depthkey.index(some_tri[on]), layout)
                np.minimum.at(best, slot0[on] + (column.astype(np.int64) + 2 * k), key)
                compared += len(key)
    seen = (best != nothing).nonzero()[0]
    where = seen >> 2
    pixel = (rects[1][where] + (seen >> 1 & 1)) * width + rects[0][where] + (seen & 1)
    return pixel, depthkey.triangle(best[seen], layout), compared


def visible_triangles(scene, geometry):
    """Warnock's subdivision as a hidden-surface method: (H, W) triangle per pixel and statistics."""
    width, height = scene.camera.size
    return resolve(geometry.xy, geometry.depth, width, height)


def resolve(xy, depth, width, height):
    """Warnock visibility of image-space triangles.

    Parameters
    ----------
    xy : (T, 3, 2) image coordinates; depth : (T, 3) camera z (> 0) of the vertices.

    Returns
    -------
    triangle : (H, W) int64 index of the triangle seen at each pixel centre, -1 where none.
    stats : ``areas_visited`` (total), ``areas_per_level`` and ``pairs_per_level`` (areas
        and area-polygon pairs classified at each subdivision depth, the root at 0),
        ``max_depth``, ``endings`` (how many areas ended each way, see ``ENDINGS``;
        ``"pixel"`` counts the single pixels resolved by depth) and ``pixel_fragments``
        (the fragments compared there).
    """
    n = len(xy)
    if np.shape(xy) != (n, 3, 2) or np.shape(depth) != (n, 3):
        raise SceneError(f"warnock resolve: expected xy (T, 3, 2) and depth (T, 3), got shapes {np.shape(xy)} "
                         f"and {np.shape(depth)}")
    if not all(isinstance(v, (int, np.integer)) and v > 0 for v in (width, height)):
        raise SceneError(f"warnock resolve: expected a positive integer image size, got {width!r} x {height!r}")
    if n == 0:
        stats = {"areas_visited": 1, "areas_per_level": [1], "pairs_per_level": [0], "max_depth": 0,
                 "endings": {**dict.fromkeys(ENDINGS, 0), "empty": 1}, "pixel_fragments": 0}
        return np.full((height, width), -1, dtype=np.int64), stats
    a, b, c = inverse_depth_planes(xy, depth)
    planes = (pack(a, b), c)                               # 1/z = a x + b y + c
    layout = depthkey.layout(n)
    done, stats = subdivide(polygon_table(xy, max(width, height)), planes, 2.0 ** (int(layout[1]) - 49), width,
                            height)
    single = tuple(np.concatenate(s) for s in zip(*done.single))
    pixel_area, pixel_tri = (np.concatenate(p) for p in zip(*done.pixel_pairs))
    pixel_rects = tuple(np.concatenate(r) for r in zip(*done.pixel_rects))

    # Solid fills: the areas a surrounding polygon covers entirely.
    result = paint(done.axes, done.solid)
    spans = RowSpans(xy, height)
    # A lone inside or overlapping polygon: its own spans, clipped to the area.
    ft, pixel = fill_single(spans, *single, width)
    result[pixel] = ft
    # Single pixels: the Z-buffer's fragment depth and key.
    pixel, ft, stats["pixel_fragments"] = resolve_pixels(spans, planes, layout, pixel_area, pixel_tri, pixel_rects,
                                                         width)
    result[pixel] = ft
    return result.reshape(height, width), stats


METHOD = Method("warnock", opaque(visible_triangles), "area subdivision: surrounding, intersecting, contained and "
                "disjoint polygons, areas divided down to single pixels", cost=1.15)
