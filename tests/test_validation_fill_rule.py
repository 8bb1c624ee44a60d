"""The fill rule against Mitsuba's centre rays on the pixels it decides: centres exactly on
edges, where Mitsuba's float32 rays fall on either side (edge ties, which the comparison
forgives). Mitsuba cannot decide a centre on an edge, but it decides one beside it: the
rule (left and top edges in, right and bottom edges out) is the limit of sampling at
``centre + (d, e d)``, d -> 0+, and Mitsuba, given the scene moved by ``(-d, -e d)``
pixels (d = 1e-2, e = 0.1), samples exactly there, every such point 1e-3 pixel or more
from every edge: a hundred times its rounding. The raster, drawing the scene unmoved,
must then see the same object at every pixel: no disagreement at all, not even a tie.

The scene is built so that the raster's arithmetic is exact (``conftest.exact_camera``:
image points are world points moved, without rounding); the triangles' vertices sit on
pixel centres and their edges run at slopes 0, 1/2, 1, 2 and vertical, through many more
centres.
"""

import numpy as np
import pytest

import raster
import validation
from raster.geometry import prepare
from raster.hsr import METHODS

from conftest import EXACT_SIZE, exact_camera, exact_world

pytest.importorskip("mitsuba")

NUDGE = np.array([1e-2, 1e-3])                    # (d, e d) in pixels
#: The spokes of a fan around a pixel centre, in pixels (x right, y down): 12 triangles.
SPOKES = [(4, 0), (4, 2), (2, 4), (0, 4), (-2, 4), (-4, 2), (-4, 0), (-4, -2), (-2, -4), (0, -4), (2, -4), (4, -2)]
FANS = [((8, 8), 1), ((22, 8), 1), ((36, 9), 1), ((13, 27), 2), ((33, 27), 2)]   # (centre, scale)


def fans():
    """Image-space triangles (T, 3, 2): each fan's centre and consecutive spoke ends."""
    out = []
    for (cx, cy), k in FANS:
        centre = np.array([cx + 0.5, cy + 0.5])
        ends = centre + k * np.array(SPOKES, dtype=np.float64)
        out += [[centre, ends[j], ends[(j + 1) % len(ends)]] for j in range(len(ends))]
    return np.array(out)


def scene_of(triangles, shift=(0.0, 0.0)):
    """One object per image-space triangle (T, 3, 2), moved by ``shift`` pixels."""
    objects = [raster.Object(f"triangle {t}", raster.Mesh(exact_world(tri + shift), [[0, 1, 2]]))
               for t, tri in enumerate(triangles)]
    return raster.Scene(exact_camera(), objects, [], ambient=(0.2, 0.2, 0.2))


def centres_on_edges(triangles):
    """How many (pixel centre, edge) pairs have the centre exactly on the edge's segment."""
    ys, xs = np.mgrid[0:EXACT_SIZE[1], 0:EXACT_SIZE[0]] + 0.5
    count = 0
    for tri in triangles:
        for a, b in zip(tri, np.roll(tri, -1, axis=0)):
            on_line = (b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0]) == 0
            within = ((xs - a[0]) * (xs - b[0]) <= 0) & ((ys - a[1]) * (ys - b[1]) <= 0)
            count += np.count_nonzero(on_line & within)
    return count


@pytest.fixture(scope="module")
def mosaic(mitsuba_reference):
    triangles = fans()
    scene, nudged = scene_of(triangles), scene_of(triangles, -NUDGE)
    assert np.array_equal(prepare(scene).xy, triangles)            # the raster's image points are exact
    return scene, nudged, mitsuba_reference(nudged), centres_on_edges(triangles)


@pytest.mark.parametrize("hsr", [m for m in METHODS if not METHODS[m].not_exact(scene_of(fans()))])
def test_the_fill_rule_matches_mitsubas_rays_beside_every_edge(hsr, mosaic):
    scene, nudged, ref, on_edges = mosaic
    c = validation.compare(nudged, scene, reference=ref, hsr=hsr)
    v = c.visibility
    print(f"{hsr}: {on_edges} (centre, edge) pairs on edges; {v['disagreements']} disagreements "
          f"({v['edge_ties']} edge ties)")
    assert on_edges > 300
    assert (c.raster.object_id >= 0).sum() > 500
    assert v["disagreements"] == 0, np.argwhere(c.raster.object_id != ref.object_id)[:5].tolist()


def test_without_the_nudge_mitsuba_leaves_edge_pixels_to_rounding(mosaic, mitsuba_reference):
    # The same scene unmoved: Mitsuba's rays on the edges fall either way, so some pixels
    # differ from the raster's, every one of them an edge tie. The nudge is what decides them.
    scene, _, _, _ = mosaic
    c = validation.compare(scene, reference=mitsuba_reference(scene))
    v = c.visibility
    print(f"unmoved: {v['disagreements']} disagreements, {v['edge_ties']} edge ties, {v['errors']} errors")
    assert v["disagreements"] > 0 and v["edge_ties"] == v["disagreements"] and c.passed
