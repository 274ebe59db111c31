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
    for k, t in zip(np.flatnonzero(todo), under):
        own = normals[t] * (1.0 if normals[t] @ out[k] >= 0 else -1.0)  # inward, as the part's
        corners = np.empty((3, 3))
        for c, v in enumerate(faces[t]):
            slots = order[starts[v]:starts[v + 1]]
            around, corner = slots // 3, slots % 3
            dots = normals[around] @ own
            near = np.abs(dots) > cos_tol  # the input's own winding may differ triangle to triangle
            weight = np.sign(dots[near]) * angles[around[near], corner[near]]
            m = (normals[around[near]] * weight[:, None]).sum(axis=0)
            corners[c] = m / np.linalg.norm(m)
        n = _barycentric(points[k], *tri[t]) @ corners
        out[k] = n / np.linalg.norm(n)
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


def _barycentric(p, a, b, c) -> np.ndarray:
    """(3,) barycentric coordinates of ``p``'s projection on triangle (a, b, c), clipped
    to it."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    den = d00 * d11 - d01 * d01
    if den <= 0:
        return np.full(3, 1.0 / 3.0)
    v = (d11 * (v2 @ v0) - d01 * (v2 @ v1)) / den
    w = (d00 * (v2 @ v1) - d01 * (v2 @ v0)) / den
    bary = np.clip(np.array([1.0 - v - w, v, w]), 0.0, None)
    return bary / bary.sum()
