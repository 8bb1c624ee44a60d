"""The A-buffer (after Carpenter): per-pixel fragment lists with 4 x 8 subpixel coverage masks
and the exact area of each fragment.

Each pixel of the notes' A-buffer has a depth field and an intensity field. A pixel
covered by one surface keeps no list: when its nearest fragment is opaque and covers
the whole pixel, its depth field is that surface's (positive) depth and its intensity
field the surface's intensity, and the fragments behind are dropped unshaded. Otherwise
the depth field is negative and the intensity field points to a list of fragments,
each carrying the notes' data: RGB intensity, opacity, depth, percent of area
coverage, surface identifier (the object id).

Here the lists are NumPy arrays: the fragments of all pixels in one table sorted by
pixel, then depth (nearest first), then triangle index; a pixel's list is the run of
rows with its index. A fragment is one (pixel, image-space triangle) pair for every
pixel whose square the triangle overlaps with positive area.

* Coverage mask: each pixel holds a regular grid of 8 x 4 subsamples, subsample
  ``k = 8 j + i`` (bit ``k`` of a uint32 mask) at ``((i + 0.5) / 8, (j + 0.5) / 4)`` inside
  the pixel (x right, y down). The triangles are rasterised at that resolution with the
  same fill rule as every method (``raster.rasterize.spans`` on coordinates scaled by 8
  and 4, exact powers of two), so a mask bit is set exactly when the subsample lies in
  the triangle by the fill rule. The mask is used for hiding only.
* Area (the notes' "percent of area coverage"): the exact area of triangle ∩ pixel
  square, in pixels, by Sutherland-Hodgman clipping of the triangle against the pixel's
  four sides and the shoelace formula, all fragments at once with a fixed number of
  vertex slots (3, then 6, then 12, repeated vertices included). The top and bottom
  sides are clipped once per (triangle, pixel row), the left and right ones per
  fragment; a pixel wholly inside the triangle (its four corners inside all three
  edges) has area exactly 1 and is not clipped.
* Depth: a fragment's depth is the camera z at the pixel centre when the triangle
  covers the centre (computed with the Z-buffer's arithmetic), else at its shading
  point. The pixel-centre choice (``visible_triangles``, and the image's object id,
  depth and normal) is the nearest fragment that covers the centre, ties to the lowest
  triangle index: the Z-buffer's triangle.
* Shading: one evaluation of the shared shading per fragment, at the centroid of its
  clipped polygon, so that area times radiance is exact for a radiance linear across
  the fragment; a pixel wholly inside the triangle is shaded at its centre, exactly as
  the Z-buffer's.

The fragments, with their masks, areas, depths and shading points, are handed on
(:class:`raster.fragments.Fragments`); shading evaluates each one and
:func:`raster.composite.coverage_weights` resolves the lists front to back (coverage and
transparency). A pixel's list keeps only what can be seen: behind a whole-pixel opaque
nearest fragment (the notes' single-surface pixel) nothing is kept.

Transparency follows the notes' ``T = t e^{-a d}``: a closed transparent object is one
layer, its front surface of opacity ``1 - k_t`` (``t = k_t``), and what lies behind it is
seen through ``k_t e^{-a d}``, ``a`` its material's absorption and ``d`` the distance the
ray travels inside it. An open surface (a pane) is one layer with ``d = 0``. For closed
objects with ``a > 0`` the back faces, which object space culls for every method, are
rasterised here too (the *exit* fragments, in the same table and bound as the others):
each fragment of such an object's front faces finds, among the exit fragments of the
same object in its pixel, the exit triangle that the ray through its sample point meets
first behind it (``z_exit > z``), and ``d = (z_exit - z) |r|`` with ``r`` the ray's
camera-space direction scaled to ``r_z = 1``. So a non-convex object, or several, is
one such layer per entry of the ray. The fragments carry ``transmittance = e^{-a d}``
(:class:`raster.fragments.Fragments`); the exit fragments are dropped once used: they
add no colour and no coverage. Where the ray starts inside an object (the eye inside
it, or the near plane cutting it open) it meets an exit with no entry before it: that
stretch absorbs nothing and has no ``k_t``, as the cut-open objects of every method show
what lies behind them (``stats["absorbing_cut"]`` counts the objects the near plane
cuts or that hold the eye).

Memory grows with the fragments (depth complexity times fill): the method counts them
while it builds the table and refuses beyond ``max_fragments`` with a SceneError.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..arrays import expand, radix_sort
from ..errors import SceneError
from ..fragments import Fragments
from ..geometry import prepare
from ..scene import absorbing
from . import depthkey
from .depthkey import span_base
from .rasterize import fragments as expand_spans
from .rasterize import inverse_depth_planes, spans
from .registry import Method

SUB_X, SUB_Y = 8, 4
FULL = np.uint32(0xFFFFFFFF)
#: Default bound on the fragments of one image (about 3.7 GB at the peak).
MAX_FRAGMENTS = 20_000_000
#: Peak memory per fragment, measured (tracemalloc) rendering deep_overlap.toml at
#: 1280 x 960: 8.36 million fragments, 1.54 GB, per-pixel arrays included.
BYTES_PER_FRAGMENT = 184
#: Work per batch of triangles, in (subsample row, pixel) pieces.
BATCH_PIECES = 1 << 20
#: An exit triangle counts for a point it misses by at most this, in pixels (rounding on shared sides).
INSIDE_TOLERANCE = 1e-6
#: An exit counts as behind a point when its camera z is at least the point's less this, relative.
DEPTH_TOLERANCE = 1e-9


def visible(scene, geometry, max_fragments=None) -> Fragments:
    """The A-buffer's fragment lists and, separately, the fragments seen at the pixel centres.

    ``stats`` has ``fragments`` (all (pixel, triangle) pairs made, exit fragments included),
    ``fragments_per_pixel_mean`` (over all pixels) and ``_max``, ``slivers`` (fragments with
    area but no subsample), ``single_pixels`` (the nearest fragment opaque and whole:
    nothing kept behind it), ``list_pixels``, ``hidden_fragments`` (dropped behind a single
    surface), ``fragment_bound``; with absorbing objects also ``exit_fragments``,
    ``absorbing_fragments`` (front fragments given ``e^{-a d}``), ``absorbing_no_exit``
    (those whose point no exit triangle behind it contains: the one nearest to containing
    it is used, or ``d = 0`` when none lies behind) and ``absorbing_cut``.
    """
    exits = exit_faces(scene, geometry)
    joined = geometry if exits is None else replace(
        geometry, **{k: np.concatenate([getattr(geometry, k), getattr(exits, k)])
                     for k in ("source", "camera", "xy", "bary")})
    frags, covers_centre = fragment_table(scene, joined, max_fragments)
    front = frags.triangle < len(geometry)
    chosen = centre_choice(frags.pixel, covers_centre & front)
    width, height = frags.width, frags.height
    rows = np.flatnonzero(front)
    first = np.zeros(len(frags), dtype=bool)
    first[rows[np.diff(frags.pixel[rows], prepend=-1) != 0]] = True
    kt = scene.materials["kt"]
    opaque = front & (kt[joined.object[joined.source[frags.triangle]]] == 0)
    single = first & opaque & (frags.coverage == 1.0)
    single_pixel = np.zeros(width * height, dtype=bool)
    single_pixel[frags.pixel[single]] = True
    listed = single | ~single_pixel[frags.pixel]
    keep = np.flatnonzero(listed & front)
    stats = frags.stats
    stats.update(single_pixels=int(single.sum()), list_pixels=int(first.sum() - single.sum()),
                 hidden_fragments=int(len(rows) - len(keep)))
    out = Fragments(width, height, frags.pixel[keep], frags.triangle[keep], point=frags.point[keep],
                    coverage=frags.coverage[keep], mask=frags.mask[keep], depth=frags.depth[keep],
                    centre=Fragments(width, height, frags.pixel[chosen], frags.triangle[chosen]), stats=stats)
    if exits is not None:
        exit_rows = np.flatnonzero(listed & ~front)
        out.transmittance = interior_transmittance(scene, joined, out, frags.pixel[exit_rows],
                                                   frags.triangle[exit_rows], stats)
        stats.update(exit_fragments=int(np.count_nonzero(~front)), absorbing_cut=cut_open(scene, exits))
    return out


def exit_faces(scene, geometry):
    """The back faces of the absorbing objects as image-space triangles (a
    :class:`raster.geometry.Geometry` of them alone), or None when no object absorbs."""
    objects = absorbing(scene)
    if not objects.any():
        return None
    every = prepare(scene, geometry.view, cull_backfaces=False, objects=objects)
    back = np.flatnonzero(every.backfacing[every.source])
    return replace(every, source=every.source[back], camera=every.camera[back], xy=every.xy[back],
                   bary=every.bary[back])


def cut_open(scene, exits) -> int:
    """The absorbing objects a pixel ray can start inside: those the near plane cuts
    (their camera z spans it) or that hold the eye (their back faces are all of them)."""
    view = exits.view
    z = (scene.triangles.world - view.eye) @ view.rotation[2]
    objects = scene.triangles.object
    cut = np.zeros(len(scene.objects), dtype=bool)
    cut[objects[(z.min(axis=1) < view.near) & (z.max(axis=1) > view.near)]] = True
    every = np.bincount(objects, minlength=len(scene.objects))
    facing_away = np.bincount(objects[exits.backfacing], minlength=len(scene.objects))
    holds_eye = (every == facing_away) & (every > 0)
    return int(np.count_nonzero(absorbing(scene) & (cut | holds_eye)))


def interior_transmittance(scene, geometry, frags, exit_pixel, exit_triangle, stats) -> np.ndarray:
    """``e^{-a d}`` (F,) for the fragments ``frags`` of ``geometry`` (1 where their object
    does not absorb), from the exit fragments ``exit_pixel``, ``exit_triangle`` (see the
    module docstring).

    Each absorbing fragment is paired with every exit fragment of its object in its pixel;
    an exit counts when it lies behind the fragment's point along the ray (``z_exit >=
    z (1 - DEPTH_TOLERANCE)``) and its triangle contains the point (within
    ``INSIDE_TOLERANCE`` pixels): the nearest such one is the ray's exit. A point that no
    exit triangle contains (rounding on a silhouette) takes the exit triangle nearest to
    containing it.
    """
    n_objects = len(scene.objects)
    objects = geometry.object[geometry.source]
    absorption = scene.materials["absorption"] * absorbing(scene)
    rows = np.flatnonzero(absorption[objects[frags.triangle]] > 0)
    entry = frags.triangle[rows]
    exit_key = exit_pixel * n_objects + objects[exit_triangle]
    order = np.argsort(exit_key, kind="stable")
    exit_key = exit_key[order]
    key = frags.pixel[rows] * n_objects + objects[entry]
    lo = np.searchsorted(exit_key, key, side="left")
    run, offset = expand(np.searchsorted(exit_key, key, side="right") - lo)
    triangles, candidate = np.unique(exit_triangle, return_inverse=True)
    candidate = candidate[order[lo[run] + offset]]          # index into ``triangles``
    x, y = frags.point[rows, 0], frags.point[rows, 1]
    z = 1.0 / _plane_at(inverse_depth_planes(geometry.xy[entry], geometry.depth[entry]), slice(None), x, y)
    z_exit = 1.0 / _plane_at(inverse_depth_planes(geometry.xy[triangles], geometry.depth[triangles]), candidate,
                             x[run], y[run])
    sides = _inward_sides(geometry.xy[triangles])
    margin = np.min([_plane_at(side, candidate, x[run], y[run]) for side in sides], axis=0)
    behind = z_exit >= z[run] * (1 - DEPTH_TOLERANCE)
    inside = behind & (margin >= -INSIDE_TOLERANCE)
    # Per fragment the first of its candidates by: inside (nearest first), behind (nearest
    # to containing the point first), the others.
    rank = np.where(inside, 0, np.where(behind, 1, 2))
    pick = np.lexsort((np.where(inside, z_exit, -margin), rank, run))
    pick = pick[np.diff(run[pick], prepend=-1) != 0]
    pick = pick[rank[pick] < 2]
    at = run[pick]
    d = np.zeros(len(rows))
    ray_length = np.linalg.norm(geometry.view.pixel_directions(x[at], y[at]), axis=-1)     # per unit camera z
    d[at] = np.maximum(z_exit[pick] - z[at], 0.0) * ray_length
    out = np.ones(len(frags))
    out[rows] = np.exp(-absorption[objects[entry]] * d)
    stats.update(absorbing_fragments=len(rows), absorbing_no_exit=int(len(rows) - np.count_nonzero(rank[pick] == 0)))
    return out


def _plane_at(plane, index, x, y) -> np.ndarray:
    """``a x + b y + c`` at points ``x``, ``y`` (n,) of the linear functions ``plane`` = (a, b, c)
    (each (T,)) picked by ``index``."""
    a, b, c = plane
    return a[index] * x + b[index] * y + c[index]


def _inward_sides(xy):
    """Per triangle ``xy`` (T, 3, 2) its three sides as linear functions (a, b, c) of the image
    point: the signed distance in pixels to the side's line, positive inside (either
    winding); a degenerate triangle's are -inf everywhere (it contains nothing)."""
    edge = np.roll(xy, -1, axis=1) - xy
    winding = np.sign(edge[:, 0, 0] * edge[:, 1, 1] - edge[:, 0, 1] * edge[:, 1, 0])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = winding / np.linalg.norm(edge, axis=-1)
    a, b = -edge[..., 1] * scale, edge[..., 0] * scale
    c = np.where(winding == 0, -np.inf, -(a * xy[..., 0] + b * xy[..., 1]))
    a, b = np.where(winding == 0, 0.0, a), np.where(winding == 0, 0.0, b)
    return [(a[:, k], b[:, k], c[:, k]) for k in range(3)]


def centre_choice(pixel, covers_centre) -> np.ndarray:
    """Rows of the fragments seen at the pixel centres: per pixel the first that covers it."""
    rows = np.nonzero(covers_centre)[0]
    _, first = np.unique(pixel[rows], return_index=True)
    return rows[first]


def fragment_table(scene, geometry, max_fragments=None):
    """All fragments of ``geometry``'s triangles, sorted (statistics in ``stats``), and whether
    each covers its pixel's centre (F,) bool.

    Raises SceneError when there are more than ``max_fragments`` (default
    ``MAX_FRAGMENTS``); the table is then not kept (the rest is only counted, so the
    message gives the full count).
    """
    if max_fragments is None:
        max_fragments = MAX_FRAGMENTS
    if (not isinstance(max_fragments, (int, np.integer)) or isinstance(max_fragments, bool)
            or max_fragments < 1):
        raise SceneError(f"hsr 'abuffer' max_fragments: expected a positive integer, got {max_fragments!r}")
    width, height = scene.camera.size
    n_pixels = width * height
    xy, z = geometry.xy, geometry.depth
    planes = inverse_depth_planes(xy, z)
    key_layout = depthkey.layout(max(len(xy), 1))
    parts, total = [], 0
    per_pixel = np.zeros(n_pixels, dtype=np.int64)
    for batch in _triangle_batches(xy, width, height):
        part = _batch_fragments(xy, planes, batch, width, height)
        total += len(part[0])
        per_pixel += np.bincount(part[0], minlength=n_pixels)
        if total <= max_fragments:
            parts.append(part)
        else:
            parts = []
    stats = {"fragments": int(total), "fragments_per_pixel_mean": total / n_pixels,
             "fragments_per_pixel_max": int(per_pixel.max(initial=0)), "fragment_bound": int(max_fragments),
             "subsamples": f"{SUB_X}x{SUB_Y}"}
    if total > max_fragments:
        raise SceneError(
            f"hsr 'abuffer': {total} fragments (per pixel: mean {stats['fragments_per_pixel_mean']:.2f}, max "
            f"{stats['fragments_per_pixel_max']}) exceed the bound max_fragments={max_fragments} (about "
            f"{BYTES_PER_FRAGMENT} bytes each) for {_describe(scene)}; use a smaller image, fewer overlapping "
            f"surfaces, or hsr='zbuffer' for opaque scenes")
    if parts:
        pixel, tri, mask, centre, inv_centre, area, point = (np.concatenate(a) for a in zip(*parts))
    else:
        pixel, tri, mask, centre, inv_centre, area, point = _batch_fragments(xy, planes, np.zeros(0, np.int64),
                                                                             width, height)
    stats["slivers"] = int(np.count_nonzero(mask == 0))
    off = np.flatnonzero(~centre)
    a, b, c = (p[tri[off]] for p in planes)
    inv_centre[off] = a * point[off, 0] + b * point[off, 1] + c
    depth = 1.0 / inv_centre
    key = depthkey.encode_depth(depth, depthkey.index(tri), key_layout)
    order = radix_sort(np.argsort(key), pixel)                 # keys are unique: any sort
    frags = Fragments(width, height, pixel[order], tri[order], point=point[order], coverage=area[order],
                      mask=mask[order], depth=depth[order], stats=stats)
    return frags, centre[order]


def _batch_fragments(xy, planes, batch, width, height):
    """Fragments of the triangles ``batch``: pixel, triangle, mask, covers-centre, 1/z at the
    centre (where covered), area, shading point.

    Work is laid out per (triangle, pixel row) "band" of the rows the triangle overlaps:
    the triangle clipped to the row (its top and bottom sides), the columns it reaches,
    the inner columns it covers wholly, and the row's four subsample spans and its
    centre span, scattered from ``spans`` at subsample and at pixel resolution. Each
    band is then expanded into its fragments, whose masks are the spans' bit runs cut
    at the pixel's sides, and whose areas come from clipping the band's polygon to the
    pixel's left and right sides.
    """
    tri_xy = xy[batch]
    y = tri_xy[..., 1]
    first = np.clip(np.floor(y.min(axis=1)), 0, height).astype(np.int64)
    rows = np.maximum(np.clip(np.ceil(y.max(axis=1)), 0, height).astype(np.int64) - first, 0)
    band_start = np.cumsum(rows) - rows
    local = np.repeat(np.arange(len(batch)), rows)
    row = first[local] + np.arange(len(local)) - band_start[local]

    # The triangle on its row (y relative to the row) clipped to 0 <= y <= 1; its columns.
    band_x, band_y, on = clip_to_unit_slab([tri_xy[local, k, 0] for k in range(3)],
                                           [tri_xy[local, k, 1] - row for k in range(3)], 1)
    c0 = np.clip(np.floor(np.where(on, band_x, np.inf).min(axis=0)), 0, width).astype(np.int64)
    c1 = np.clip(np.ceil(np.where(on, band_x, -np.inf).max(axis=0)), 0, width).astype(np.int64)
    inner0, inner1 = _inner_columns(tri_xy, local, row, width)

    # Subsample spans (four per band) and centre spans, scattered to their bands.
    sub = np.zeros((2, len(row), SUB_Y), dtype=np.int64)
    s_tri, s_row, s_x0, s_x1 = spans(tri_xy * np.array([SUB_X, SUB_Y]), SUB_X * width, SUB_Y * height)
    s_band = band_start[s_tri] + s_row // SUB_Y - first[s_tri]
    sub[0, s_band, s_row % SUB_Y], sub[1, s_band, s_row % SUB_Y] = s_x0, s_x1
    centre = np.zeros((2, len(row)), dtype=np.int64)
    base = np.zeros(len(row))
    c_tri, c_row, c_x0, c_x1 = spans(tri_xy, width, height)
    c_band = band_start[c_tri] + c_row - first[c_tri]
    centre[0, c_band], centre[1, c_band] = c_x0, c_x1
    a, b, c = (p[batch] for p in planes)
    # The Z-buffer's arithmetic: 1/z at the span's first centre minus a x0, then + a x.
    base[c_band] = span_base((a[c_tri], b[c_tri], c[c_tri]), c_row, c_x0)
    # Every column holding a subsample or the centre is the band's, whatever the rounding.
    has = sub[1] > sub[0]
    c0 = np.minimum(np.minimum(c0, np.where(has, sub[0] // SUB_X, width).min(axis=1)),
                    np.where(centre[1] > centre[0], centre[0], width))
    c1 = np.maximum(np.maximum(c1, np.where(has, (sub[1] - 1) // SUB_X + 1, 0).max(axis=1)), centre[1])
    c1 = np.maximum(c1, c0)

    run, pixel, column = expand_spans(np.arange(len(row)), row, c0, c1, width)
    tri = batch[local[run]]
    covered = (column >= centre[0][run]) & (column < centre[1][run])
    inv_centre = base[run] + a[local[run]] * column
    # A pixel wholly inside: area 1, all subsamples, shaded at the centre. The others (edge):
    mask = np.full(len(run), FULL)
    area = np.ones(len(run))
    point = np.stack([column + 0.5, row[run] + 0.5], axis=1)
    edge = np.flatnonzero((column < inner0[run]) | (column >= inner1[run]))
    at, offset = run[edge], column[edge]
    # the mask: per subsample row the run of bits [lo, hi) of its span inside the pixel;
    bits = np.zeros(len(edge), dtype=np.int64)
    for r in range(SUB_Y):
        lo = np.clip(sub[0, at, r] - SUB_X * offset, 0, SUB_X)
        hi = np.clip(sub[1, at, r] - SUB_X * offset, 0, SUB_X)
        bits |= ((1 << hi) - (1 << lo)) << (SUB_X * r)
    mask[edge] = bits
    # the area and the centroid of the band's polygon clipped to the pixel's left and right sides.
    poly_x, poly_y, _ = clip_to_unit_slab([x[at] - offset for x in band_x], [y[at] for y in band_y], 0,
                                          crosswise=True)
    area[edge], centroid = polygon_area(poly_x, poly_y)
    point[edge] = np.stack([offset, row[at]], axis=1) + centroid
    keep = (mask != 0) | covered | (area > 0)
    return (pixel[keep], tri[keep], mask[keep], covered[keep], inv_centre[keep], area[keep], point[keep])


def _inner_columns(tri_xy, local, row, width):
    """Per band, the columns [i0, i1) of the pixels wholly inside its triangle.

    A pixel is inside when its four corners are: the band must lie within the
    triangle's rows, and each sloping side bounds the corners' x from the left or the
    right at both of the band's lines (a horizontal side then bounds nothing); a
    degenerate triangle holds no pixel.
    """
    x, y = tri_xy[..., 0], tri_xy[..., 1]
    ex, ey = np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y
    orient = np.sign(ex[:, 0] * ey[:, 1] - ey[:, 0] * ex[:, 1])[:, None]
    left, right = orient * ey < 0, orient * ey > 0    # the inside lies right of it / left of it
    y0, y1, k = y.min(axis=1)[local], y.max(axis=1)[local], local
    lo, hi = np.full(len(row), -np.inf), np.where((y0 <= row) & (row + 1 <= y1), np.inf, -np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):   # horizontal sides: masked out
        step = ex / ey                                # dx per row along the side
        for e in range(3):
            at_row = x[k, e] + (row - y[k, e]) * step[k, e]
            lo = np.where(left[k, e], np.maximum(lo, at_row + np.maximum(step[k, e], 0)), lo)
            hi = np.where(right[k, e], np.minimum(hi, at_row + np.minimum(step[k, e], 0)), hi)
    i0 = np.clip(np.ceil(lo), 0, width).astype(np.int64)
    return i0, np.maximum(np.clip(np.floor(hi), 0, width).astype(np.int64), i0)


def clip_to_unit_slab(x, y, axis, crosswise=False):
    """Sutherland-Hodgman against the two sides ``coordinate = 0`` and ``= 1`` at once.

    Polygons are lists of k (n,) arrays of vertex coordinates (structure of arrays), in
    order; the result has 2k vertices: per side of the polygon its part between the two
    lines (Liang-Barsky parameters), a side wholly beyond one line contributing its end
    points moved onto that line. Vertices outside thus move onto the line they crossed:
    the pieces along the lines between them enclose no area, so the result is the
    clipped polygon (with repeated vertices). Also (2k, n) bool: the vertex lies on the
    side's part between the lines (not moved onto a line).

    ``crosswise``: the polygons are this function's result on the other axis, whose odd
    sides run along that clip's lines, across these: they are clipped by clamping.
    """
    u, v = (x, y) if axis == 0 else (y, x)          # u: the clipped coordinate
    out_u, out_v, on = [], [], []
    for i in range(len(u)):
        j = (i + 1) % len(u)
        if crosswise and i % 2:
            out_u += [np.clip(u[i], 0.0, 1.0), np.clip(u[j], 0.0, 1.0)]
            out_v += [v[i], v[j]]
            on += [(u[i] >= 0) & (u[i] <= 1), (u[j] >= 0) & (u[j] <= 1)]
            continue
        du, dv = u[j] - u[i], v[j] - v[i]
        du[du == 0] = 1e-300                         # a side along the lines: t0, t1 = +-huge or 0
        step = 1.0 / du
        t0 = -u[i] * step
        t1 = t0 + step
        enter = np.maximum(np.minimum(t0, t1), 0.0)
        leave = np.minimum(np.maximum(t0, t1), 1.0)
        inside = enter <= leave
        for t in (np.where(inside, enter, 0.0), np.where(inside, leave, 1.0)):
            w = t * du
            w += u[i]
            out_u.append(np.clip(w, 0.0, 1.0, out=w))
            w = t * dv
            w += v[i]
            out_v.append(w)
            on.append(inside)
    out_x, out_y = (out_u, out_v) if axis == 0 else (out_v, out_u)
    return out_x, out_y, np.array(on)


def polygon_area(x, y):
    """Areas (n,) (at most 1) and centroids (n, 2) of polygons given as lists of k (n,)
    vertex coordinate arrays in a unit pixel, by the shoelace formula (either winding).
    A polygon of area below 1e-12 takes the mean of its vertices as its centroid."""
    twice, mx, my = (np.zeros(len(x[0])) for _ in range(3))
    for i in range(len(x)):
        j = (i + 1) % len(x)
        cross = x[i] * y[j]
        cross -= x[j] * y[i]
        twice += cross
        mx += (x[i] + x[j]) * cross
        my += (y[i] + y[j]) * cross
    area = np.minimum(0.5 * np.abs(twice), 1.0)
    thin = area < 1e-12
    scale = 1.0 / (3.0 * np.where(thin, 1.0, twice))
    centroid = np.stack([np.where(thin, np.mean(x, axis=0), mx * scale),
                         np.where(thin, np.mean(y, axis=0), my * scale)], axis=1)
    return area, centroid


def _triangle_batches(xy, width, height):
    """Consecutive triangle index ranges of about BATCH_PIECES pieces each (bounding-box estimate)."""
    x, y = xy[..., 0], xy[..., 1]
    rows = (np.clip(np.ceil(SUB_Y * y.max(axis=1) - 0.5), 0, SUB_Y * height)
            - np.clip(np.ceil(SUB_Y * y.min(axis=1) - 0.5), 0, SUB_Y * height))
    cols = np.clip(np.floor(x.max(axis=1)) + 1, 0, width) - np.clip(np.floor(x.min(axis=1)), 0, width)
    pieces = np.cumsum(rows * np.maximum(cols, 1))
    bounds = np.searchsorted(pieces, np.arange(BATCH_PIECES, pieces[-1] if len(pieces) else 0, BATCH_PIECES))
    return [b for b in np.split(np.arange(len(xy)), bounds) if len(b)]


def _describe(scene) -> str:
    width, height = scene.camera.size
    names = ", ".join(repr(o.name) for o in scene.objects[:3]) + (", ..." if len(scene.objects) > 3 else "")
    return (f"the scene of {len(scene.objects)} objects ({names}), {scene.triangle_count} triangles, "
            f"at {width}x{height} pixels")


METHOD = Method("abuffer", visible, "Carpenter's fragment lists: 8x4 coverage masks for hiding, the exact clipped "
                "area for colour; anti-aliasing and transparency (k_t front to back)",
                options={"max_fragments": f"refuse scenes with more fragments than this (default {MAX_FRAGMENTS:,})"},
                transparency=True, cost=3.5, not_exact=lambda scene: None,
                exact_because="its fragment lists resolve transparency and coverage")
