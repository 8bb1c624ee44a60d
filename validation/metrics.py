"""The measurements behind a comparison: visibility, shadow regions, radiance, falloff.

Conventions
-----------
* Relative error of a pixel: ``|a - b| / |b|`` with RGB vectors and the Mitsuba value
  ``b`` as the reference (0 when both are 0, inf when only ``a`` is not).
* An *edge tie* is a pixel whose centre lies within :data:`EDGE_TIE_PIXELS` of an edge of
  the triangle seen there in either image: float32 rounding of Mitsuba's vertices and
  rays moves edges by ~1e-5 pixel, so such a centre may fall on either side. A *depth
  tie* is a pixel where the two surfaces seen are at the same distance to within
  :data:`DEPTH_TIE` (relative): coplanar surfaces, where the visible one is a tie-break
  convention (the raster's lowest triangle index, Mitsuba's traversal order). *The eye
  inside a closed object* is a convention difference too: closed meshes are one-sided,
  so the raster culls the faces it sees from behind, where Mitsuba's rays hit them; a
  pixel is of that class when Mitsuba sees a face of a closed object that contains the
  eye (:func:`enclosing`) from behind and the raster shows nothing there or a surface
  farther away. Any other disagreement is an error. The *determinate agreement* leaves
  ties and conventions out: the fraction of the pixels that geometry decides on which
  both images agree.
* Nothing to measure: a ratio, mean or percentile over an empty set of pixels is None
  ("not available"), never a number that would pass.
* A light *lights* a pixel when the reference's shadow ray reaches it unblocked, the
  shading normal faces it by more than :data:`LIT_COSINE` (``N.L > 1e-4``) and the light
  sends light there (its reference contribution is not zero: outside a spotlight's cone
  or flaps it is): the band around the terminator, where the specular term jumps from
  zero, is not compared.
* *Near an id edge*: some pixel of the 3 x 3 neighbourhood shows another object in
  either image.
* Shadow regions are compared per light on the visible points that face it by their
  geometric normal (turned to the eye on two-sided surfaces) and that it sends light to
  (its reference contribution is not zero: not outside a spotlight's cone or flaps, where
  a shadow cannot be seen and a spotlight's shadow map has no view) where both images see
  the same object. Blocked fractions within :data:`SHADOW_TOLERANCE` agree; a point is *in
  shadow* when its fraction exceeds it. A disagreement is a *false shadow* (the raster
  blocks more) or a *missed shadow* (less), and a *boundary tie* when it lies within a
  pixel of the reference's shadow edge (some covered pixel of its 3 x 3 neighbourhood has
  another reference fraction: the edge runs between them, where the raster's polygon
  edges and Mitsuba's float32 rays may fall on either side), else an *error*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raster.arrays import dot

from .translate import twin_emitters

EDGE_TIE_PIXELS = 1e-3
LIT_COSINE = 1e-4
DEPTH_TIE = 1e-5          # relative depth difference below which two surfaces are a tie
SHADOW_TOLERANCE = 1e-5   # blocked fractions closer than this agree
MAX_PATCHES = 2           # planar patches profiled per light
MIN_PROFILE = 5           # fewest samples on a profile line


# ----------------------------------------------------------------------------- helpers


def relative_error(a, b) -> np.ndarray:
    """Per-pixel ``|a - b| / |b|`` over the last axis (see the module docstring)."""
    num = np.linalg.norm(np.asarray(a, dtype=np.float64) - b, axis=-1)
    den = np.linalg.norm(b, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))


def summarize(errors: np.ndarray, candidates: int | None = None) -> dict:
    """Mean, 99th percentile and maximum of a set of relative errors (None when it is empty),
    their count ``pixels``, and ``candidates``: how many there were before the exclusions
    (edges, shadow edges), by default ``pixels``."""
    count = int(errors.size)
    candidates = count if candidates is None else int(candidates)
    if count == 0:
        return {"pixels": 0, "candidates": candidates, "mean": None, "p99": None, "max": None}
    return {"pixels": count, "candidates": candidates, "mean": float(np.mean(errors)),
            "p99": float(np.percentile(errors, 99)), "max": float(np.max(errors))}


def neighbours(image):
    """The 3 x 3 neighbourhood of every pixel of ``image`` (H, W): nine (H, W) views, the
    image's border repeated outside it."""
    padded = np.pad(image, 1, mode="edge")
    h, w = image.shape
    return [padded[dy:dy + h, dx:dx + w] for dy in (0, 1, 2) for dx in (0, 1, 2)]


def near_edges(*id_images) -> np.ndarray:
    """(H, W) True where the 3 x 3 neighbourhood holds more than one id in any image."""
    result = np.zeros(id_images[0].shape, dtype=bool)
    for ids in id_images:
        for other in neighbours(ids):
            result |= other != ids
    return result


def source_index(scene, object_id, face) -> np.ndarray:
    """Scene-wide source-triangle index of (object, face) pairs, -1 where object is -1."""
    offsets = np.concatenate([[0], np.cumsum([len(o.mesh.faces) for o in scene.objects])])
    ok = object_id >= 0
    return np.where(ok, offsets[np.where(ok, object_id, 0)] + face, -1)


def light_cosines(scene, position, normal) -> np.ndarray:
    """(..., L) N.L of every light at the given points and normals."""
    out = np.zeros(position.shape[:-1] + (len(scene.lights),))
    points, normals = position.reshape(-1, 3), normal.reshape(-1, 3)
    for i, light in enumerate(scene.lights):
        # the mean direction of the light's samples (its only one for point-like lights)
        to_light = light.samples(points).direction.mean(axis=0)
        length = np.linalg.norm(to_light, axis=-1, keepdims=True)
        out[..., i] = np.sum(normals * to_light / np.where(length == 0, 1.0, length), axis=-1).reshape(out.shape[:-1])
    return out


def _segment_distance(p, a, b):
    """Distance from points p (n, 2) to segments a-b (n, 2)."""
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.where(length2 == 0, 1.0, length2), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=-1)


def _triangle_edge_distance(xy, tri, points):
    """Distance from points (n, 2) to the nearest edge of image-space triangles ``tri`` (n,)."""
    corners = xy[tri]
    return np.min([_segment_distance(points, corners[:, k], corners[:, (k + 1) % 3]) for k in range(3)], axis=0)


# ----------------------------------------------------------------------------- visibility

#: Classes of the visibility ``kind`` map, by code.
VISIBILITY_KINDS = ("same object", "edge tie", "depth tie", "error", "eye inside a closed object")


def winding_numbers(scene, point) -> np.ndarray:
    """(objects,) the generalized winding number of each object's mesh about ``point`` (3,):
    the solid angle its triangles subtend, signed by their winding (Van Oosterom and
    Strackee), over 4 pi. 1 inside a closed mesh wound counter-clockwise seen from
    outside, 0 outside, 1/2 on its surface."""
    tri = scene.triangles
    a, b, c = (tri.world[:, k] - np.asarray(point, dtype=np.float64) for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    solid = 2 * np.arctan2(dot(a, np.cross(b, c)), la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la)
    return np.bincount(tri.object, weights=solid, minlength=len(scene.objects)) / (4 * np.pi)


def enclosing(scene) -> list[int]:
    """Indices of the closed (one-sided) objects whose mesh contains the eye (winding number
    above 1/2)."""
    winding = winding_numbers(scene, scene.camera.eye)
    return [k for k, obj in enumerate(scene.objects) if not obj.two_sided and winding[k] > 0.5]


def visibility(scene, geometry, ref_geometry, image, ref) -> dict:
    """Object-id agreement, each disagreement classified (edge tie, depth tie, the eye inside
    a closed object, error).

    ``image`` is the raster's :class:`raster.Image` and ``geometry`` the
    :func:`raster.geometry.prepare` output it was drawn from; ``ref_geometry`` is the same
    for the camera Mitsuba rendered with (the edges of Mitsuba's triangles). ``kind`` is
    an (H, W) int8 map indexing :data:`VISIBILITY_KINDS`; ``inside_objects`` names the
    closed objects around the eye, each with its pixels of that class and their bounding
    box (``columns``, ``rows``: first and last, or None).
    """
    same = image.object_id == ref.object_id
    ys, xs = np.nonzero(~same)
    centres = np.stack([xs + 0.5, ys + 0.5], axis=1)
    distance = np.full(len(ys), np.inf)
    raster_tri = image.record.triangle[ys, xs]
    has = raster_tri >= 0
    distance[has] = _triangle_edge_distance(geometry.xy, raster_tri[has], centres[has])
    # Mitsuba's triangle: every image-space piece of its source triangle (two after clipping).
    g = source_index(scene, ref.object_id[ys, xs], ref.face[ys, xs])
    order = np.argsort(ref_geometry.source, kind="stable")
    first = np.searchsorted(ref_geometry.source[order], g, side="left")
    last = np.searchsorted(ref_geometry.source[order], g, side="right")
    for piece in range(2):
        sel = (g >= 0) & (first + piece < last)
        if np.any(sel):
            t = order[first[sel] + piece]
            distance[sel] = np.minimum(distance[sel], _triangle_edge_distance(ref_geometry.xy, t, centres[sel]))
    both = (image.object_id[ys, xs] >= 0) & (ref.object_id[ys, xs] >= 0)
    d_raster, d_ref = image.record.depth[ys, xs], ref.depth[ys, xs]
    with np.errstate(invalid="ignore"):
        depth_tie = both & (np.abs(d_raster - d_ref) <= DEPTH_TIE * np.maximum(d_raster, d_ref))
    # The eye inside a closed object: Mitsuba meets one of its faces from behind (which the
    # raster culls) and the raster sees nothing there or something farther.
    inside = enclosing(scene)
    around = np.isin(ref.object_id[ys, xs], inside) & (g >= 0)
    around[around] = ref_geometry.backfacing[g[around]]
    with np.errstate(invalid="ignore"):
        around &= ~(d_raster <= d_ref)
    edge_tie = ~around & (distance <= EDGE_TIE_PIXELS)
    depth_tie &= ~around & ~edge_tie
    kind = np.zeros(image.object_id.shape, dtype=np.int8)      # codes of VISIBILITY_KINDS
    kind[ys, xs] = np.where(around, 4, np.where(edge_tie, 1, np.where(depth_tie, 2, 3)))
    both_seen = same & (ref.object_id >= 0)
    same_face = both_seen & (image.face == ref.face)
    depth_error = np.abs(image.record.depth[same_face] - ref.depth[same_face]) / ref.depth[same_face]
    decided = same.size - np.count_nonzero(edge_tie | depth_tie | around)
    return {
        "pixels": int(same.size),
        "agreement": float(np.mean(same)),
        # Where geometry decides: ties and conventions left out (None: it decides nowhere).
        "determinate_agreement": float(np.count_nonzero(same) / decided) if decided else None,
        "disagreements": int(len(ys)),
        "edge_ties": int(np.count_nonzero(edge_tie)),
        "depth_ties": int(np.count_nonzero(depth_tie)),
        "inside": int(np.count_nonzero(around)),
        "inside_objects": {scene.objects[k].name: _extent(kind == 4, ref.object_id == k) for k in inside},
        "errors": int(np.count_nonzero(~edge_tie & ~depth_tie & ~around)),
        "face_agreement": float(np.mean(image.face[both_seen] == ref.face[both_seen])) if both_seen.any() else None,
        # On the same triangle; grazing hits (|N.d| ~ 1e-3) amplify Mitsuba's float32 rounding.
        "depth_p99_relative": float(np.percentile(depth_error, 99)) if depth_error.size else None,
        "depth_max_relative": float(depth_error.max()) if depth_error.size else None,
        "kind": kind,
    }


def _extent(kind, where) -> dict:
    """The pixels of ``kind & where`` (H, W): their count and the first and last column and row."""
    ys, xs = np.nonzero(kind & where)
    if not len(ys):
        return {"pixels": 0, "columns": None, "rows": None}
    return {"pixels": int(len(ys)), "columns": [int(xs.min()), int(xs.max())], "rows": [int(ys.min()), int(ys.max())]}


# ----------------------------------------------------------------------------- shadows


def geometric_cosines(scene, ref) -> np.ndarray:
    """(H, W, L) N.L of every light at the reference's visible points with the geometric
    normal of the triangle seen, turned to the eye on two-sided surfaces (0 on background)."""
    g = source_index(scene, ref.object_id, ref.face)
    tri = scene.triangles
    normal = tri.face_normal[np.maximum(g, 0)]
    behind = tri.two_sided[np.maximum(g, 0)] & (np.sum(normal * (scene.camera.eye - ref.position), axis=-1) < 0)
    normal = np.where(behind[..., None], -normal, normal) * (g >= 0)[..., None]
    return light_cosines(scene, ref.position, normal)


def shadow_edge(fraction, covered) -> np.ndarray:
    """(H, W) True within a pixel of the edge of the reference's blocked ``fraction`` (H, W):
    some covered pixel of the 3 x 3 neighbourhood has a fraction that differs."""
    values = np.where(covered, fraction, np.nan)
    edge = np.zeros(fraction.shape, dtype=bool)
    for other in neighbours(values):
        edge |= np.abs(other - values) > SHADOW_TOLERANCE       # NaN (background) compares False
    return edge


#: Shadow classes of the ``kind`` map: not compared, agreement (lit, in shadow), false and
#: missed shadows that are boundary ties, false and missed shadows that are errors.
SHADOW_KINDS = ("not compared", "lit in both", "in shadow in both", "false shadow, boundary tie",
                "missed shadow, boundary tie", "false shadow, error", "missed shadow, error")


def shadow_regions(scene, image, ref, raster_shadows: str) -> list[dict]:
    """Per light, the raster's shadow against Mitsuba's shadow rays (see the module docstring).

    Each entry: ``light``; ``mitsuba_fraction``, the share of covered pixels Mitsuba finds in
    shadow; ``available`` (False with ``shadows="none"``, with a ``reason``). When available:
    ``pixels`` compared, ``agreement`` and ``determinate_agreement`` (boundary ties left out),
    ``iou`` of the in-shadow sets, ``disagreements``, ``boundary_ties``, ``errors``,
    ``false_shadow`` and ``missed_shadow`` ({"ties": n, "errors": n}), ``max_difference``
    (largest |raster - Mitsuba| fraction compared) and ``kind``, an (H, W) int8 map indexing
    :data:`SHADOW_KINDS`. Over an empty set (no covered pixel, no compared one, no tie-free
    one, no point in shadow in either) the fraction, agreements, IoU or difference is None.
    """
    covered = ref.object_id >= 0
    same = covered & (image.object_id == ref.object_id)
    cos = geometric_cosines(scene, ref)
    result = []
    for i in range(len(scene.lights)):
        theirs = ref.shadow[..., i]
        entry = {"light": i, "mitsuba_fraction":
                 float(np.mean(theirs[covered] > SHADOW_TOLERANCE)) if covered.any() else None}
        if raster_shadows == "none":
            entry.update(available=False, reason="the raster draws no shadows (shadows='none')")
            result.append(entry)
            continue
        ours = image.shadow[..., i].astype(np.float64)
        compared = same & (cos[..., i] > 0) & np.any(ref.lights[..., i, :] > 0, axis=-1)
        differ = compared & (np.abs(ours - theirs) > SHADOW_TOLERANCE)
        false, tie = differ & (ours > theirs), differ & shadow_edge(theirs, covered)
        a, b = compared & (ours > SHADOW_TOLERANCE), compared & (theirs > SHADOW_TOLERANCE)
        kind = np.where(compared, np.where(b, 2, 1), 0).astype(np.int8)
        kind[differ] = np.where(tie, np.where(false, 3, 4), np.where(false, 5, 6))[differ]
        missed = differ & ~false
        n = {key: int(np.count_nonzero(m)) for key, m in (
            ("pixels", compared), ("union", a | b), ("both", a & b), ("differ", differ), ("ties", tie),
            ("errors", differ & ~tie), ("false ties", false & tie), ("false errors", false & ~tie),
            ("missed ties", missed & tie), ("missed errors", missed & ~tie))}
        pixels, ties = n["pixels"], n["ties"]
        entry.update(available=True, pixels=pixels,
                     agreement=1.0 - n["differ"] / pixels if pixels else None,
                     determinate_agreement=1.0 - n["errors"] / (pixels - ties) if pixels > ties else None,
                     iou=n["both"] / n["union"] if n["union"] else None, disagreements=n["differ"],
                     boundary_ties=ties, errors=n["errors"],
                     false_shadow={"ties": n["false ties"], "errors": n["false errors"]},
                     missed_shadow={"ties": n["missed ties"], "errors": n["missed errors"]},
                     max_difference=float(np.max(np.abs(ours - theirs)[compared])) if pixels else None, kind=kind)
        result.append(entry)
    return result


# ----------------------------------------------------------------------------- radiance


def exact_shading(scene, geometry, ref, shading: str) -> np.ndarray:
    """(H, W, L) where the raster's ``shading`` mode gives light i's term of the per-pixel
    model at the reference's visible points. Flat and Gouraud shading evaluate the model
    once per polygon or per vertex: they equal it where it is one constant over the
    polygon, on planar patches (:func:`planar_patches` of ``geometry``) of materials
    without a specular term (k_s = 0) lit by a light at infinity (one direction, one
    intensity). Every other mode (Phong) is per pixel: exact everywhere."""
    exact = np.ones(ref.object_id.shape + (len(scene.lights),), dtype=bool)
    if shading not in ("flat", "gouraud"):
        return exact
    g = source_index(scene, ref.object_id, ref.face)
    polygon = np.where(g >= 0, geometry.polygon[np.maximum(g, 0)], -1)
    diffuse = np.array([not np.any(o.material.ks > 0) for o in scene.objects])
    constant = np.isin(polygon, list(planar_patches(geometry))) & diffuse[np.maximum(ref.object_id, 0)] & (g >= 0)
    for i, light in enumerate(scene.lights):
        exact[..., i] = constant & light.at_infinity
    return exact


def one_surface(image) -> np.ndarray:
    """(H, W) pixels whose colour is one surface's, sampled at the pixel centre: all of them
    for the methods that sample centres; for a method of coverages (the A-buffer), those
    one fragment covers wholly (elsewhere the colour is an area average, whose reference
    is a supersampled one)."""
    f = image.fragments
    w, h = f.width, f.height
    if f.coverage is None:
        return np.ones((h, w), dtype=bool)
    count = np.bincount(f.pixel, minlength=w * h)
    whole = np.bincount(f.pixel, weights=f.coverage >= 1 - 1e-9, minlength=w * h)
    return ((count == 1) & (whole == 1)).reshape(h, w)


def comparable(scene, image, ref, shadowed: bool = False, shading: str = "phong") -> dict:
    """Masks (H, W) for the radiance comparisons.

    same : both see the same object and the same triangle.
    away : ``same`` and not near an id edge, nor, when the raster draws shadows
        (``shadowed``), within a pixel of any light's reference shadow edge, and of one
        surface (:func:`one_surface`).
    lit : every light lights the pixel (reference shadow rays, normals and contributions).
    terminator : some light grazes the surface (|N.L| <= LIT_COSINE).
    exact : (H, W, L) where the raster's ``shading`` gives each light's per-pixel term
        (:func:`exact_shading`); ``exact_all`` (H, W) where it does for every light.
    """
    same = (image.object_id == ref.object_id) & (image.face == ref.face) & (ref.object_id >= 0)
    away = same & ~near_edges(image.object_id, ref.object_id) & one_surface(image)
    if shadowed:
        for i in range(len(scene.lights)):
            away &= ~shadow_edge(ref.shadow[..., i], ref.object_id >= 0)
    cos = light_cosines(scene, ref.position, ref.normal)
    lit = np.all((cos > LIT_COSINE) & (ref.shadow <= SHADOW_TOLERANCE) & np.any(ref.lights > 0, axis=-1), axis=-1)
    terminator = np.any(np.abs(cos) <= LIT_COSINE, axis=-1)
    exact = exact_shading(scene, image.geometry, ref, shading)
    return {"same": same, "away": away, "lit": lit, "terminator": terminator, "exact": exact,
            "exact_all": np.all(exact, axis=-1)}


def physical_errors(scene, singles, physical, masks, diffuse, lights, shadowed: bool = False) -> dict:
    """Relative errors of each light's radiance alone, raster (``singles[i]``) against the
    physical reference's channel, on diffuse objects away from id edges where that light
    lights the pixel and the raster's shading gives its term (``masks["exact"]``;
    ``shadowed``: where it faces the pixel, the channel times the reference's unblocked
    fraction); summarized over all (light, pixel) pairs."""
    cos = light_cosines(scene, physical.position, physical.normal)
    on_diffuse = (physical.object_id >= 0) & diffuse[np.maximum(physical.object_id, 0)]
    errors, candidates = [], 0
    for i in lights:
        blocked = physical.shadow[..., i]
        mask = on_diffuse & (cos[..., i] > LIT_COSINE) & masks["exact"][..., i]
        expected = physical.lights[..., i, :]
        if shadowed:
            expected = expected * (1 - blocked[..., None])
        else:
            mask &= blocked <= SHADOW_TOLERANCE
        candidates += int(np.count_nonzero(mask & masks["same"]))
        errors.append(relative_error(singles[i], expected)[mask & masks["away"]])
    return summarize(np.concatenate(errors), candidates)


# ----------------------------------------------------------------------------- falloff


@dataclass
class Profile:
    """Radiance of one light along one image line across a lit planar patch.

    light : light index; object : object name; axis : "row" or "column"; line : its index.
    pixels : (n, 2) (x, y) of the samples; distance, angle : (n,) distance from the light
    (inf for directional) and angle of incidence in degrees. raster, mitsuba, closed_form :
    (n, 3) that light's radiance alone; errors : max relative errors of the pairs.
    """

    light: int
    object: str
    axis: str
    line: int
    pixels: np.ndarray
    distance: np.ndarray
    angle: np.ndarray
    raster: np.ndarray
    mitsuba: np.ndarray
    closed_form: np.ndarray

    @property
    def errors(self) -> dict:
        return {
            "raster_vs_mitsuba": float(np.max(relative_error(self.raster, self.mitsuba))),
            "raster_vs_closed_form": float(np.max(relative_error(self.raster, self.closed_form))),
            "mitsuba_vs_closed_form": float(np.max(relative_error(self.mitsuba, self.closed_form))),
        }


def pixel_rays(camera, xs, ys) -> np.ndarray:
    """Unit world directions (n, 3) through image points, from Mitsuba's camera convention
    (local +x is left = normalize(up x d)), independently of ``raster.Camera``."""
    d = camera.target - camera.eye
    d = d / np.linalg.norm(d)
    left = np.cross(camera.up, d)
    left /= np.linalg.norm(left)
    up = np.cross(d, left)
    scale = np.tan(np.radians(camera.fov) / 2) / (camera.width / 2)
    rays = (d + ((camera.width / 2 - np.asarray(xs))[:, None] * scale) * left
            + ((camera.height / 2 - np.asarray(ys))[:, None] * scale) * up)
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def closed_form(scene, light, material, plane_point, plane_normal, two_sided, xs, ys):
    """The textbook radiance of ``light`` alone on a plane, at pixel centres (n, 3).

    Each pixel ray meets the plane at ``p``; with ``N`` the plane's normal (turned to
    the eye if the surface is two-sided), ``V`` towards the eye, and for each emitter of
    the light's textbook twin ``L`` towards it and ``s`` its arriving intensity
    (:func:`emitter_scale`; Warn's factor for a spotlight): the sum of ``s [k_d N.L + k_s spec]`` over the emitters
    where ``N.L > 0``, ``spec`` Blinn ``(N.H)^ns`` or Phong ``(V.R)^ns``. Also returns
    the distance to the light's centre (the mean of its emitters' positions; inf at
    infinity) and the angle of incidence from it (degrees).
    """
    cam = scene.camera
    rays = pixel_rays(cam, xs + 0.5, ys + 0.5)
    t = np.dot(plane_point - cam.eye, plane_normal) / (rays @ plane_normal)
    p = cam.eye + t[:, None] * rays
    n = np.tile(plane_normal, (len(p), 1))
    if two_sided:
        n[np.sum(n * (cam.eye - p), axis=1) < 0] *= -1
    v = -rays
    value = np.zeros((len(p), 3))
    for emitter in twin_emitters(light, "textbook"):
        to_light, scale = emitter_scale(emitter, p)
        n_dot_l = np.sum(n * to_light, axis=1)
        if material.specular == "phong":
            cos_spec = np.sum(v * (2 * n_dot_l[:, None] * n - to_light), axis=1)
        else:
            half = to_light + v
            cos_spec = np.sum(n * half, axis=1) / np.linalg.norm(half, axis=1)
        spec = np.where(cos_spec > 0, np.maximum(cos_spec, 0.0) ** material.ns, 0.0)
        term = scale * (material.kd * n_dot_l[:, None] + material.ks * spec[:, None])
        value += np.where((n_dot_l > 0)[:, None], term, 0.0)
    centre = light_centre(light)
    if centre is None:
        to_centre, dist = emitter_scale(twin_emitters(light, "textbook")[0], p)[0], np.full(len(p), np.inf)
    else:
        to_centre = centre - p
        dist = np.linalg.norm(to_centre, axis=1)
        to_centre = to_centre / dist[:, None]
    angle = np.degrees(np.arccos(np.clip(np.sum(n * to_centre, axis=1), -1, 1)))
    return value, dist, angle


def light_centre(light):
    """(3,) the mean position of the light's textbook emitters, or None for a light at infinity."""
    if light.at_infinity:
        return None
    return np.mean([emitter["position"] for emitter in twin_emitters(light, "textbook")], axis=0)


def emitter_scale(emitter, p) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (n, 3) from points ``p`` (n, 3) towards a textbook emitter and the RGB
    intensity (n, 3) arriving from it, written out here from the plugins' definitions:
    ``directional`` irradiance ``E`` along ``direction``: ``E``; ``textbook_point`` at
    ``position``: ``I f(d)``; ``textbook_spot``: ``I f(d)`` times :func:`warn`; ``textbook_patch`` at ``position`` with ``normal``:
    ``I max(0, cos theta) / d^2``."""
    kind = emitter["type"]
    if kind == "directional":
        to_light = np.tile(-np.asarray(emitter["direction"], dtype=np.float64), (len(p), 1))
        return to_light, np.tile(emitter["irradiance"]["value"], (len(p), 1))
    to_light = np.asarray(emitter["position"], dtype=np.float64) - p
    dist = np.linalg.norm(to_light, axis=1)
    to_light = to_light / dist[:, None]
    intensity = np.asarray(emitter["intensity"], dtype=np.float64)
    if kind in ("textbook_point", "textbook_spot"):
        mode = emitter["attenuation"]
        spec = (emitter["a0"], emitter["a1"], emitter["a2"]) if mode == "quadratic" else mode
        return to_light, (attenuation(spec, dist) * warn(emitter, p))[:, None] * intensity
    if kind == "textbook_patch":
        cosine = np.maximum(-to_light @ np.asarray(emitter["normal"], dtype=np.float64), 0.0)
        return to_light, (cosine / (dist * dist))[:, None] * intensity
    raise ValueError(f"emitter_scale: no closed form for the emitter type {kind!r}")


def attenuation(spec, d) -> np.ndarray:
    """The textbook's f(d) written out here, not the raster's: ``1/d^2``, ``1`` or
    ``min(1, 1/(a0 + a1 d + a2 d^2))`` for ``spec`` "inverse-square", "none" or (a0, a1, a2)."""
    if spec == "inverse-square":
        return 1.0 / (d * d)
    if spec == "none":
        return np.ones_like(d)
    a0, a1, a2 = spec
    return np.minimum(1.0, 1.0 / (a0 + a1 * d + a2 * d * d))


def warn(twin, p) -> np.ndarray:
    """Warn's spotlight factor (n,) at points ``p`` (n, 3), written out here from the numbers
    of the light's textbook twin (a ``textbook_spot`` dictionary): ``cos^p(gamma)`` where
    ``gamma <= cutoff`` and every flap bound holds, 0 elsewhere. The light frame is
    ``look_at(position, target, up)``: +z along the axis, +x = normalize(up x z), +y = z x x;
    flap bounds ``x0 <= x <= x1`` (likewise y, z) are light-frame coordinates of ``p``.
    1 for a twin without an axis (no ``target``): an isotropic source."""
    if "target" not in twin:
        return np.ones(len(p))
    position, target, up = (np.asarray(twin[k], dtype=np.float64) for k in ("position", "target", "up"))
    z = (target - position) / np.linalg.norm(target - position)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    offset = p - position
    local = offset @ np.stack([x, np.cross(z, x), z]).T
    cos = local[:, 2] / np.linalg.norm(offset, axis=1)
    inside = cos >= np.cos(np.radians(twin["cutoff"]))
    for k, axis in enumerate("xyz"):
        inside &= (local[:, k] >= twin.get(f"{axis}0", -np.inf)) & (local[:, k] <= twin.get(f"{axis}1", np.inf))
    return np.where(inside, np.maximum(cos, 0.0) ** twin["exponent"], 0.0)


def planar_patches(geometry):
    """Polygons shaded with one normal: {polygon id: (object, point on plane, unit normal)}.

    A polygon qualifies when all its triangles have the same face normal and all their
    vertex normals equal it (flat in every shading mode), to 1e-9.
    """
    fn = geometry.face_normal
    flat_vertices = geometry.triangles.flat
    result = {}
    order = np.argsort(geometry.polygon, kind="stable")
    bounds = np.flatnonzero(np.diff(geometry.polygon[order])) + 1
    for group in np.split(order, bounds):
        n0 = fn[group[0]]
        if np.linalg.norm(n0) == 0 or not np.all(flat_vertices[group]):
            continue
        if np.all(np.abs(fn[group] - n0) <= 1e-9):
            offsets = geometry.world[group].reshape(-1, 3) @ n0
            if np.ptp(offsets) <= 1e-9 * max(1.0, np.abs(offsets).max()):
                g = group[0]
                result[int(geometry.polygon[g])] = (int(geometry.object[g]), geometry.world[g, 0], n0)
    return result


def falloff(scene, geometry, image, ref, single_light_images, masks, shadowed: bool = False) -> list[Profile]:
    """Profiles of each light's radiance along a row and a column across the most visible
    lit planar patches (:data:`MAX_PATCHES` per light, ranked by the pixels the light
    reaches), through the patch's middle for a light at infinity, else through its
    brightest pixel in the reference (a point light's foot on a diffuse patch, a
    spotlight's hot spot), so that a spotlight's lines cross its cone and flaps.

    ``single_light_images`` are the raster's renders of the scene with only light i and no
    ambient term; the Mitsuba side is the reference's per-light channel. When they carry
    shadows (``shadowed``), a profile takes the points the light reaches unblocked. Only
    points where the raster's shading gives the light's per-pixel term (``masks["exact"]``)
    are profiled.
    """
    patches = planar_patches(geometry)
    if not patches:
        return []
    g_raster = source_index(scene, image.object_id, image.face)
    g_ref = source_index(scene, ref.object_id, ref.face)
    poly_raster = np.where(g_raster >= 0, geometry.polygon[np.maximum(g_raster, 0)], -1)
    poly_ref = np.where(g_ref >= 0, geometry.polygon[np.maximum(g_ref, 0)], -1)
    cos = light_cosines(scene, ref.position, ref.normal)
    profiles = []
    for i, light in enumerate(scene.lights):
        contribution = ref.lights[..., i, :].max(axis=-1)
        usable = masks["away"] & masks["exact"][..., i] & (poly_raster == poly_ref) & (cos[..., i] > LIT_COSINE)
        if shadowed:
            usable &= ref.shadow[..., i] <= SHADOW_TOLERANCE
        reached = usable & (contribution > 0)
        counts = {p: int(np.count_nonzero(reached & (poly_ref == p))) for p in patches}
        ranked = sorted((p for p in counts if counts[p] >= MIN_PROFILE), key=lambda p: -counts[p])[:MAX_PATCHES]
        for p in ranked:
            obj_index, point, normal = patches[p]
            obj = scene.objects[obj_index]
            region = usable & (poly_ref == p)
            ys, xs = np.nonzero(region)
            centre = light_centre(light)
            if centre is None:
                anchor = len(ys) // 2
            else:
                anchor = int(np.argmax(contribution[ys, xs]))
            for axis, line in (("row", ys[anchor]), ("column", xs[anchor])):
                on = region[line, :] if axis == "row" else region[:, line]
                idx = np.flatnonzero(on)
                if len(idx) < MIN_PROFILE:
                    continue
                px, py = (idx, np.full(len(idx), line)) if axis == "row" else (np.full(len(idx), line), idx)
                closed, dist, angle = closed_form(scene, light, obj.material, point, normal, obj.two_sided, px, py)
                profiles.append(Profile(light=i, object=obj.name, axis=axis, line=int(line),
                                        pixels=np.stack([px, py], axis=1), distance=dist, angle=angle,
                                        raster=np.asarray(single_light_images[i][py, px], dtype=np.float64),
                                        mitsuba=ref.lights[py, px, i], closed_form=closed))
    return profiles
