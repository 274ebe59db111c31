"""The smooth surface a mesh approximates: its normal at a contact.

A mesh of a curved part is flat facets. A frictionless pin on a facet pushes along the
facet's normal, which differs from the real surface's by up to half the facets' angle, and
two pins on neighbouring facets of a round rim meet at that angle: on the mesh they stop
the part turning about the rim's axis, on the real part nothing does. A verdict on the
facets' normals would pass a fixture that does not hold the part (the flange STL, a disc
with a bolt-hole circle, planned Q = 0.045 on its rim's facets).

:func:`smooth_normals` gives the normal of the surface the mesh stands for:

* on a STEP part's analytic faces, the CAD surface's own at the point
  (:func:`fixverify.geometry.cad.exact_normals`);
* elsewhere the input's own tessellation (before any remeshing: its vertices lie on the
  real surface) is shaded smoothly, the way a renderer does: each corner of the input
  triangle under the point takes the mean normal of the input triangles around its vertex
  that lie within SMOOTH_NORMAL_DEG of that triangle (so a sharp edge or a chamfer stays
  sharp), and the three are interpolated at the point's barycentric coordinates. On a flat
  face that is the face's normal; on a faceted cylinder it is the cylinder's to second
  order in the facet angle.

Each triangle in a corner's mean weighs its angle at the vertex (a facet split into two
triangles counts once), but where one *flat region* around the vertex (input triangles
joined across edges within FLAT_REGION_DEG: a face's triangles, or one facet strip of a
curve) has DOMINANT_REGION times the area of every other there, the corner takes that
region's normal. That is a flat face meeting a curve tangentially (a slot's wall and its
round end, a face and its fillet's first narrow strip): its edge keeps the face's own
normal, which is the real surface's there. The mean took the face's and the strip's
halfway, and the face's large triangles tilted by a quarter of the facet angle right
across it (3 deg on the housing's and the bored block's flat faces). Strips of one curve
are of like size, so they are still averaged (a keyway that halves some strips' length
halves their area only). Measured against the STEP twins' CAD normals at every triangle of
their STL twins (``python scripts/smooth_vs_cad.py``, 26 parts): on flat CAD faces, 99 %
of triangles within 0.01 deg on 23 (by angle alone, 1.7-5.1 deg on nine), but for the
forged rod's, the gear's and the thin key's (a real sharp edge under SMOOTH_NORMAL_DEG
between two faces of similar size, which no rule on angles tells from a facet edge: both
sides are shaded). The keyed shaft's round faces lose a little (99 % within 4.3 deg
against 3.7): the strips its keyway shortens are outweighed where they meet whole ones.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..memo import KeptByIdentity
from .mesh import Part

__all__ = ["DOMINANT_REGION", "FLAT_REGION_DEG", "SMOOTH_NORMAL_DEG", "smooth_normals"]

#: A vertex's normal averages the input triangles around it within this angle of the
#: contact's triangle: a CAD export facets a curve at 5 to 30 deg a facet; a sharp edge
#: (45 to 90 deg) or a chamfer keeps its faces apart.
SMOOTH_NORMAL_DEG = 35.0
#: Two input triangles across an edge are one flat region within this: a float32 export
#: keeps a flat face's triangles within ~1e-4 deg of each other, and a CAD tessellation
#: turns a curve by 1 deg a facet or more.
FLAT_REGION_DEG = 0.05
#: A corner takes the normal of a flat region around its vertex whose area is this many
#: times every other region's there (module doc).
DOMINANT_REGION = 8.0

#: The input tessellation's shading data, made once a part (:func:`_shading`).
_SHADING = KeptByIdentity(2)


def smooth_normals(part: Part, points, triangles) -> np.ndarray:
    """(k, 3) inward unit normals of the surface the part's mesh approximates (module doc).

    Parameters
    ----------
    part : Part
    points : (k, 3) float
        Points on the part's surface, metres.
    triangles : (k,) int
        The part's triangles they lie on.
    """
    from .remesh import closest_points

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1)
    out = part.normals[triangles].copy()
    todo = np.ones(len(points), bool)
    if part.face_ids is not None and part.cad_faces is not None:
        from .cad import exact_normals

        outward, exact = exact_normals(points, -out, part.face_ids[triangles], part.cad_faces)
        out[exact] = -outward[exact] / np.linalg.norm(outward[exact], axis=1, keepdims=True)
        todo &= ~exact
    if not todo.any():
        return out
    verts, faces, tri, normals, angles, region, area, order, starts = _SHADING.get(
        part, lambda: _shading(part))
    _, under, _ = closest_points(points[todo], verts, faces)
    cos_tol = np.cos(np.radians(SMOOTH_NORMAL_DEG))
    ks = np.flatnonzero(todo)
    out[ks] = _shaded(np.ascontiguousarray(points[ks]), np.ascontiguousarray(out[ks]),
                      np.asarray(under, dtype=np.int64), tri, faces, normals, angles,
                      region, area, order, starts, cos_tol, DOMINANT_REGION)
    return out


def _shading(part: Part):
    """The input tessellation (before remeshing) as :func:`_shaded` takes it: vertices,
    faces, corners (t, 3, 3), unit facet normals, each corner's angle, each triangle's flat
    region and its area (module doc), and the triangles around each vertex (``order``
    sliced by ``starts``)."""
    verts = part.original_vertices if part.original_vertices is not None else part.vertices
    faces = np.ascontiguousarray(
        part.original_faces if part.original_faces is not None else part.faces, dtype=np.int64)
    tri = np.ascontiguousarray(verts[faces])
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double = np.linalg.norm(cross, axis=1)
    normals = cross / np.maximum(double, 1e-300)[:, None]
    region, area = _flat_regions(faces, normals, 0.5 * double)
    flat = faces.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(len(verts) + 1))
    return (verts, faces, tri, normals, _corner_angles(tri), region, area,
            order.astype(np.int64), starts.astype(np.int64))


def _flat_regions(faces: np.ndarray, normals: np.ndarray, areas: np.ndarray):
    """Each triangle's flat region (the triangles joined to it across edges whose two normals
    are within FLAT_REGION_DEG, either winding): (t,) int its label, (t,) float its area."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from .remesh import _edge_ids

    t = len(faces)
    _, eid = _edge_ids(faces)  # each edge's uses stand together once sorted
    flat_ids = eid.ravel()
    order = np.argsort(flat_ids, kind="stable")
    same = flat_ids[order][1:] == flat_ids[order][:-1]
    a, b = order[:-1][same] // 3, order[1:][same] // 3
    flat = np.abs(np.einsum("ij,ij->i", normals[a], normals[b])) >= math.cos(
        math.radians(FLAT_REGION_DEG))
    graph = coo_matrix((np.ones(int(flat.sum())), (a[flat], b[flat])), shape=(t, t))
    _, label = connected_components(graph, directed=False)
    return label.astype(np.int64), np.bincount(label, areas)[label]


@numba.njit(cache=True, nogil=True)
def _shaded(points, inward, under, tri, faces, normals, angles, region, region_area, order,
            starts, cos_tol, dominant):
    """(k, 3) the smooth normal at each point (module doc): for the input triangle
    ``under[k]`` beneath it, oriented as ``inward[k]``, each corner's angle-weighted mean of
    the triangles around its vertex within ``cos_tol`` of it (either winding), or the normal
    of a flat region among them whose area is ``dominant`` times every other's there,
    interpolated at the point's barycentric coordinates. Compiled: a plan asks it of every
    triangle of an STL (24,000 in 3.5 s a point at a time in numpy)."""
    out = np.empty_like(inward)
    corners = np.empty((3, 3))
    for k in range(points.shape[0]):
        t = under[k]
        sign = 1.0 if (normals[t, 0] * inward[k, 0] + normals[t, 1] * inward[k, 1]
                       + normals[t, 2] * inward[k, 2]) >= 0 else -1.0
        own = normals[t] * sign
        for c in range(3):
            v = faces[t, c]
            m0 = m1 = m2 = 0.0
            big, big_sign, big_area, runner_up = -1, 1.0, 0.0, 0.0
            for e in range(starts[v], starts[v + 1]):
                slot = order[e]
                a, corner = slot // 3, slot % 3
                dot = normals[a, 0] * own[0] + normals[a, 1] * own[1] + normals[a, 2] * own[2]
                if abs(dot) > cos_tol:  # the input's own winding may differ triangle to triangle
                    side = 1.0 if dot > 0 else (-1.0 if dot < 0 else 0.0)
                    w = side * angles[a, corner]
                    m0 += normals[a, 0] * w
                    m1 += normals[a, 1] * w
                    m2 += normals[a, 2] * w
                    if big < 0 or region[a] != region[big]:
                        if region_area[a] > big_area:
                            if big >= 0:
                                runner_up = max(runner_up, big_area)
                            big, big_sign, big_area = a, side, region_area[a]
                        else:
                            runner_up = max(runner_up, region_area[a])
            if big >= 0 and runner_up > 0 and big_area >= dominant * runner_up:
                m0, m1, m2 = (normals[big, 0] * big_sign, normals[big, 1] * big_sign,
                              normals[big, 2] * big_sign)
            length = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
            corners[c, 0], corners[c, 1], corners[c, 2] = m0 / length, m1 / length, m2 / length
        bary = _barycentric(points[k], tri[t, 0], tri[t, 1], tri[t, 2])
        n0 = bary[0] * corners[0, 0] + bary[1] * corners[1, 0] + bary[2] * corners[2, 0]
        n1 = bary[0] * corners[0, 1] + bary[1] * corners[1, 1] + bary[2] * corners[2, 1]
        n2 = bary[0] * corners[0, 2] + bary[1] * corners[1, 2] + bary[2] * corners[2, 2]
        length = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        out[k, 0], out[k, 1], out[k, 2] = n0 / length, n1 / length, n2 / length
    return out


def _corner_angles(tri: np.ndarray) -> np.ndarray:
    """(t, 3) each triangle's angle at each corner, radians."""
    out = np.empty(tri.shape[:2])
    for c in range(3):
        u = tri[:, (c + 1) % 3] - tri[:, c]
        w = tri[:, (c + 2) % 3] - tri[:, c]
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        out[:, c] = np.arccos(np.clip(cos, -1.0, 1.0))
    return out


@numba.njit(cache=True, nogil=True)
def _dot(x, y) -> float:
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@numba.njit(cache=True, nogil=True)
def _barycentric(p, a, b, c) -> np.ndarray:
    """(3,) barycentric coordinates of ``p``'s projection on triangle (a, b, c), clipped
    to it."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = _dot(v0, v0), _dot(v0, v1), _dot(v1, v1)
    den = d00 * d11 - d01 * d01
    if den <= 0:
        return np.full(3, 1.0 / 3.0)
    v = (d11 * _dot(v2, v0) - d01 * _dot(v2, v1)) / den
    w = (d00 * _dot(v2, v1) - d01 * _dot(v2, v0)) / den
    bary = np.array([max(1.0 - v - w, 0.0), max(v, 0.0), max(w, 0.0)])
    return bary / bary.sum()
