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
  sharp), each weighted by its angle at the vertex (a facet split into two triangles counts
  once), and the three are interpolated at the point's barycentric coordinates. On a flat
  face that is the face's normal; on a faceted cylinder it is the cylinder's to second
  order in the facet angle.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .mesh import Part

__all__ = ["SMOOTH_NORMAL_DEG", "smooth_normals"]

#: A vertex's normal averages the input triangles around it within this angle of the
#: contact's triangle: a CAD export facets a curve at 5 to 30 deg a facet; a sharp edge
#: (45 to 90 deg) or a chamfer keeps its faces apart.
SMOOTH_NORMAL_DEG = 35.0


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
    verts = part.original_vertices if part.original_vertices is not None else part.vertices
    faces = part.original_faces if part.original_faces is not None else part.faces
    if not todo.any():
        return out
    tri = verts[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
    angles = _corner_angles(tri)  # (t, 3): a facet split in two weighs as one
    _, under, _ = closest_points(points[todo], verts, faces)
    flat = faces.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(len(verts) + 1))
    cos_tol = np.cos(np.radians(SMOOTH_NORMAL_DEG))
    ks = np.flatnonzero(todo)
    out[ks] = _shaded(np.ascontiguousarray(points[ks]), np.ascontiguousarray(out[ks]),
                      np.asarray(under, dtype=np.int64), np.ascontiguousarray(tri),
                      np.ascontiguousarray(faces, dtype=np.int64), normals, angles,
                      order.astype(np.int64), starts.astype(np.int64), cos_tol)
    return out


@numba.njit(cache=True, nogil=True)
def _shaded(points, inward, under, tri, faces, normals, angles, order, starts, cos_tol):
    """(k, 3) the smooth normal at each point (module doc): for the input triangle
    ``under[k]`` beneath it, oriented as ``inward[k]``, each corner's angle-weighted mean of
    the triangles around its vertex within ``cos_tol`` of it (either winding), interpolated
    at the point's barycentric coordinates. Compiled: a plan asks it of every triangle of
    an STL (24,000 in 3.5 s a point at a time in numpy)."""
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
            for e in range(starts[v], starts[v + 1]):
                slot = order[e]
                a, corner = slot // 3, slot % 3
                dot = normals[a, 0] * own[0] + normals[a, 1] * own[1] + normals[a, 2] * own[2]
                if abs(dot) > cos_tol:  # the input's own winding may differ triangle to triangle
                    w = (1.0 if dot > 0 else (-1.0 if dot < 0 else 0.0)) * angles[a, corner]
                    m0 += normals[a, 0] * w
                    m1 += normals[a, 1] * w
                    m2 += normals[a, 2] * w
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
