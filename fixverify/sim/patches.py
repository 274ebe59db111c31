"""Contact patches: the part's exact surface under each fixture, for MuJoCo to collide with.

MuJoCo collides convex shapes only, so the part body is CoACD's convex pieces. Where a
piece departs from the surface (it bridges a pocket, rounds a corner, tilts a facet), a
fixture resting there would touch the approximation, not the part: the verdict would judge
CoACD. So each fixture's tip collides with a *patch* of its own instead (an explicit
MuJoCo contact pair), and with nothing else:

* the patch is the convex hull of the part's own triangles within PATCH_REACH of the
  contact (grown over the triangle graph from the contact's triangle) and of those
  vertices moved PATCH_DEPTH inward along the contact normal. Where that region is convex
  (every flat face, every convex curve, a sheet's edge with its two faces) the hull's
  surface *is* the part's surface: exact;
* where the region is not convex (a contact near an inside corner, on a concave curve) the
  hull bridges it; if it then misses the contact point by more than PATCH_TOL of the
  size, tilts its normal there past PATCH_NORMAL_DEG, or the tip resting on it touches it
  anywhere but at the contact (:func:`fixverify.planning.pins.tip_clear`), the patch is the
  contact's *tangent plane* instead: a flat slab in the plane of the contact's triangle.
  That is exact at the contact point and normal (the Q the trials test is first order) and
  leaves out only the surface's curvature within the reach (second order): ``Patch.model``
  says which of the two a contact got, and the report shows it;
* the reach covers every motion a trial that must hold allows: at least twice the tip's
  radius and PATCH_SIZE of the part, above the 1 % of the size at which a drift bound is
  already too loose to judge (checks.MAX_BOUND).

The pins' bodies (their shafts) still collide with the convex pieces: a pin beside a wall
touches it in MuJoCo, and the buildable check tells a real wall (the part's own surface
blocks the pin too) from a piece that rises where the part does not.

>>> import numpy as np
>>> from fixverify.geometry.mesh import part_from_arrays
>>> from fixverify.shapes import cube
>>> part = part_from_arrays(*cube(4), remesh="never")
>>> top = int(np.argmax(part.centroids[:, 2]))
>>> p = contact_patches(part, part.centroids[[top]], part.normals[[top]], [0.01])[0]
>>> p.model, bool(np.allclose(p.vertices[:, 2].max(), part.vertices[:, 2].max()))
('surface', True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.mesh import Part

__all__ = ["PATCH_DEPTH", "PATCH_REACH_RADII", "PATCH_SIZE", "Patch", "contact_patches",
           "nearest_triangles"]

#: A patch reaches this many tip radii from its contact (at least; PATCH_SIZE below).
PATCH_REACH_RADII = 2.0
#: ... and at least this fraction of the part's size: twice the largest drift bound a trial
#: may have before the verdict says the settings cannot judge (1 % of the size).
PATCH_SIZE = 0.02
#: The patch's depth below the surface, in reaches: deep enough that no contact force
#: pushes a tip through it (penetrations are ~1e-5 of the size), and of no other effect
#: (only its own tip collides with a patch).
PATCH_DEPTH = 0.5
#: A surface patch holds the contact within this fraction of the size (float32 rounding of
#: an STL's vertices is ~6e-8 of a coordinate) and with its own normal within this many
#: degrees, else the contact gets its tangent plane: a hull that bridges a concave crease
#: beside the contact tilts the normal there (1.2-1.7 deg on the ring bracket and the thin
#: key), which a low-Q fixture feels.
PATCH_TOL = 1e-6
PATCH_NORMAL_DEG = 0.05
#: Sides of the polygon of a tangent-plane patch.
TANGENT_SIDES = 16


@dataclass(frozen=True)
class Patch:
    """One contact's patch, in metres, in the part's frame (as the part's vertices)."""

    vertices: np.ndarray  # (n, 3), its convex hull's corners
    faces: np.ndarray  # (m, 3) int, the hull's triangles, outward
    model: str  # "surface" (the part's own triangles) or "tangent" (the contact's plane)
    reach: float  # m, from the contact to the edge of the patch, at least
    triangles: int  # of the part's, in the region (1 for a tangent patch)


def nearest_triangles(part: Part, points) -> np.ndarray:
    """(q,) int: the triangle of ``part`` nearest to each point (q, 3) metres."""
    from scipy.spatial import cKDTree

    from ..planning.pins import _point_triangle_distance

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tree = cKDTree(part.centroids)
    k = min(32, part.triangle_count)
    _, cand = tree.query(points, k=k)
    cand = np.asarray(cand).reshape(len(points), k)
    tri = part.vertices[part.faces]
    out = np.empty(len(points), dtype=np.int64)
    for i, p in enumerate(points):
        d = [_point_triangle_distance(p, *tri[c]) for c in cand[i]]
        out[i] = cand[i][int(np.argmin(d))]
    return out


def contact_patches(part: Part, points, normals, radii, triangles=None,
                    tangent=None) -> list[Patch]:
    """A :class:`Patch` for each contact (module doc): ``points`` (k, 3) metres on the
    surface, inward unit ``normals`` (k, 3), tip ``radii`` (k,) metres, and the triangles
    they lie on (found when not given). Where ``tangent`` (k,) bool says so, the patch is
    the plane through the point across its given normal: a pin's contact on a hole's wall,
    which lies on the hole's own cylinder (the CAD's), not on its facets."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(points),))
    if triangles is None:
        triangles = nearest_triangles(part, points)
    tangent = np.zeros(len(points), bool) if tangent is None else np.asarray(tangent, bool)
    out = []
    for p, n, r, t, exact in zip(points, normals, radii, np.asarray(triangles, dtype=np.int64),
                                 tangent):
        reach = max(PATCH_REACH_RADII * float(r), PATCH_SIZE * part.size)
        patch = None if exact else _surface_patch(part, p, n, float(r), int(t), reach)
        out.append(patch if patch is not None else
                   _tangent_patch(p, n if exact else part.normals[int(t)], reach))
    return out


def _region(part: Part, p: np.ndarray, t: int, reach: float) -> np.ndarray:
    """The triangles within ``reach`` of ``p``, grown from ``t`` over the triangle graph."""
    from ..planning.pins import _point_triangle_distance

    tri = part.vertices[part.faces]
    keep, seen, todo = [t], {t}, [t]
    while todo:
        j = todo.pop()
        for nb in part.neighbors[j]:
            nb = int(nb)
            if nb < 0 or nb in seen:
                continue
            seen.add(nb)
            if _point_triangle_distance(p, *tri[nb]) <= reach:
                keep.append(nb)
                todo.append(nb)
    return np.array(sorted(keep), dtype=np.int64)


def _hull(corners: np.ndarray):
    """(vertices, outward faces, facet planes (m, 4): n . x + d <= 0 inside) of the convex
    hull of ``corners``, or None when qhull refuses (flat, degenerate)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        h = ConvexHull(corners)
    except QhullError:
        return None
    used, inverse = np.unique(h.simplices, return_inverse=True)
    faces = inverse.reshape(-1, 3)
    verts = corners[used]
    # qhull's simplices are not consistently wound: orient each along its facet's normal
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), h.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces, h.equations


def _faithful(part: Part, verts, faces, eq, p, n, r) -> bool:
    """The hull (facet planes ``eq``) holds the contact point on its boundary (within
    PATCH_TOL of the size) on a facet whose normal is the contact's (within
    PATCH_NORMAL_DEG), and a tip of radius ``r`` resting there touches it at the contact
    only (:func:`tip_clear`, the test the pins' tips were held to on CoACD's pieces)."""
    from ..planning.pins import tip_clear

    dist = eq[:, :3] @ p + eq[:, 3]
    on = np.abs(dist) <= PATCH_TOL * part.size
    if not on.any() or dist.max() > PATCH_TOL * part.size:
        return False
    if not np.any(eq[on, :3] @ -n >= math.cos(math.radians(PATCH_NORMAL_DEG))):
        return False
    return r <= 0 or bool(tip_clear(part, [(verts, faces)], p[None], -n[None], r)[0])


def _surface_patch(part: Part, p, n, r, t, reach) -> Patch | None:
    region = _region(part, p, t, reach)
    corners = part.vertices[np.unique(part.faces[region])]
    hull = _hull(np.vstack([corners, corners + PATCH_DEPTH * reach * n]))
    if hull is None or not _faithful(part, *hull, p, n, max(r, 0.0)):
        return None
    return Patch(hull[0], hull[1], "surface", reach, len(region))


def _tangent_patch(p, normal, reach) -> Patch:
    """A slab through ``p`` across the inward unit ``normal`` (the plane of the contact's
    triangle, or of a hole's wall): a TANGENT_SIDES-gon of radius ``reach`` (its edges at
    least ``reach`` cos(pi / sides) away), PATCH_DEPTH deep."""
    a = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 0.5:
        a = np.cross(normal, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    phi = 2.0 * math.pi * np.arange(TANGENT_SIDES) / TANGENT_SIDES
    ring = p + reach * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)
    # the plane of the triangle through p: p lies on it within rounding already
    verts, faces, _ = _hull(np.vstack([ring, ring + PATCH_DEPTH * reach * normal]))
    return Patch(verts, faces, "tangent", reach * math.cos(math.pi / TANGENT_SIDES), 1)
