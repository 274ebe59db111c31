"""Which triangles a locator pin can touch.

A contact is a pin of radius r with a flat tip, approaching along the outward normal. A
triangle is *contactable* when

* **disc**: the flat tip of radius r around its barycentre touches the part at the contact
  alone. The surface patch within r of the barycentre (grown over the dual graph, so the
  far side of a thin wall does not count) is *flat*: every normal in it within
  PIN_NORMAL_DEG of the contact's; or *convex*: every normal within CONVEX_NORMAL_DEG and
  no corner above the contact's own triangle's plane (which a curved face's chords sag
  below: the mesh is convex there), so the surface falls away from the tip around the
  contact, as on a shaft, a cam's profile or the outside of a fillet. The plane is the
  triangle's own, not the one across the contact's normal: a STEP part's normal is its CAD
  surface's, off the facet by up to half the facet angle, and across it the facet's own
  far side rose above the plane. A sharp
  edge (> 20 deg) within r fails it, and so does a concave curve tighter than about 29 r
  (a bore's wall, an inside fillet: there the tip would rest on its rim);
* **approach**: the pin's body, a cylinder of radius r from just above the surface to
  PIN_LENGTH r along the outward normal, holds no point of the part (vertices, edge
  midpoints and barycentres: the mesh is finer than r after remeshing), so the pin can
  reach the contact: not inside a bore, a pocket or an engraved letter narrower than it;
  and the ray along the outward normal leaves the part, so a straight pin and its support
  come from outside: not on the wall of a hole wider than the pin, nor on the inner face
  of a channel (a hole takes a hole locator along its axis, not a pin across it);
* **allowed**: the user has not forbidden it (a mask; regions come from the caller).

Contacts of one plan also keep >= 2 r apart (the search enforces it).

The collision model is no part of it: MuJoCo's tips collide with the part's own surface
under each contact (:mod:`fixverify.sim.patches`), not with CoACD's pieces. The tests of a
convex shape against the surface live here, beside the disc test they share tolerances
with: :func:`tip_clear` (a pin's ball tip resting on the point enters no shape), with which
the scene judges each contact's patch, and :func:`on_collision_surface` (a point lies on a
convex shape's boundary within COLLISION_TOL of the size, facing along the surface, inside
no other shape), which says where CoACD's pieces depart from the surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..geometry.mesh import Part

__all__ = ["PIN_LENGTH", "PIN_NORMAL_DEG", "ApproachTest", "Contactable", "contactable", "default_pin_radius",
           "flat_discs",
           "hole_pin_fault", "on_collision_surface", "pin_faults", "spaced", "tip_clear", "BUILD", "MODEL"]

#: Normals within the pin's disc may differ from the contact's by at most this (degrees).
PIN_NORMAL_DEG = 2.0
#: On a convex face the tip touches at the contact alone: normals within the disc may turn
#: by up to this much where no corner of the patch rises above the tip's plane. 20 deg is
#: the sharp-edge angle of the joint steps' smooth regions (planning.joint): a fillet of
#: radius 2.9 r or more takes a pin on its outside. Only the 2 deg rule held on curved
#: faces before: cam_spline.step's pins fitted on 69 % of its surface (77 % now) and the
#: bundled sausage's on none, which planned with pins of 1/8 of it.
CONVEX_NORMAL_DEG = 20.0
#: A patch's corner may rise above the tip's plane by this fraction of the contact's own
#: triangle's size (its farthest corner from the barycentre): rounding and a CAD
#: tessellation's uneven chords, 1e-3 of a triangle, far below what a concave curve
#: within the 2 deg rule's reach already rises.
CONVEX_RISE = 1e-3
#: Length of the pin's body that must clear the part, in pin radii.
PIN_LENGTH = 4.0
#: The approach cylinder starts this many pin radii above the surface (the disc's own
#: patch, and rounding, sit below it).
APPROACH_START = 0.05
#: The planner keeps a pin's body off every wall of the part by this fraction of the size
#: times (1 + D / rho), D the farthest any pin's body reaches from the centre of mass
#: (:func:`body_margin`), not merely clear of it. A pin grazing a pocket's wall rubs it as
#: built, and where CoACD's pieces bridge the pocket it cannot be simulated: the verifier
#: leaves such a body out of MuJoCo's collisions only where the part's own surface clears it
#: by this much (``fixverify.sim.scene.BOUND_LIMIT``, halved down to this: 1 % / 16).
#: On a 127 mm shaft it keeps its keyway's pins 0.17 mm off the keyway's walls.
BODY_MARGIN = 0.01 / 16
#: A barycentre within this fraction of the part's size of a convex piece's boundary lies on
#: the collision surface. CoACD's hulls come from its own remeshing of the part: within
#: ~1e-6 on most flat faces, but a whole face of block_inch stood 1.5e-5 L off (5.6e-5 in
#: on a 3.7 in part), which at 1e-5 left that face without a contactable triangle and
#: pushed the pins down to 1/8 of the default radius. 5e-5 L (5 um on a 100 mm part) is
#: far below a locator's own tolerance and far above that offset.
COLLISION_TOL = 5e-5
#: Default pin radius as a fraction of the part's bounding-box diagonal (along its datum
#: axes: :attr:`fixverify.geometry.mesh.Part.size`).
PIN_RADIUS_FRACTION = 0.015
#: When no form closure exists at a radius, the planner halves it, down to this fraction
#: of the default (then it says the part needs a smaller pin).
PIN_RADIUS_FLOOR = 1.0 / 8.0
#: A normal region takes outward normals within this many degrees of its direction unless
#: it says otherwise: a face of a CAD part is within rounding of one direction, and 10 deg
#: still takes a slightly drafted face.
REGION_NORMAL_DEG = 10.0
#: A normal exactly on a region's cone counts as inside (cosines rounded by ~1e-16).
REGION_COS_TOL = 1e-12


def default_pin_radius(part: Part) -> float:
    """The default pin radius (metres): PIN_RADIUS_FRACTION of the part's size."""
    return PIN_RADIUS_FRACTION * part.size


def body_margin(part: Part, radius: float) -> float:
    """How far (metres) the planner keeps a pin body of up to ``radius`` (metres) off the
    part's walls: BODY_MARGIN of the size times (1 + D / rho), D the farthest such a body
    reaches from the centre of mass: at most rho (the farthest vertex) and the body's
    PIN_LENGTH + 1 radii."""
    return BODY_MARGIN * part.size * (2.0 + (PIN_LENGTH + 1.0) * radius / part.rho)


def drawn(allowed: np.ndarray, size: int, seed, within: np.ndarray | None = None) -> np.ndarray:
    """(k,) sorted: ``size`` of the triangles ``allowed`` (f,) bool (those of ``within``
    (m,) int among them, when given) drawn at random with ``seed``, each triangle's draw its
    own: every triangle of the part gets one key from ``seed``, and the ``size`` allowed
    with the least keys are taken. A draw from the list of allowed triangles
    (``rng.choice``) takes others entirely when one triangle more or less is allowed; this
    one takes the same but that one (a pin's body margin, a rounding of one normal, that
    moved a 3-2-1's pool and its Q by half)."""
    keys = np.random.default_rng(seed).random(len(allowed))
    where = np.flatnonzero(allowed) if within is None else within[allowed[within]]
    if len(where) <= size:
        return np.sort(where).astype(np.int64)
    take = np.argpartition(keys[where], size - 1)[:size]
    return np.sort(where[take]).astype(np.int64)


def spread(candidates: np.ndarray, points: np.ndarray, size: int) -> np.ndarray:
    """(k,) sorted: ``size`` of the triangles ``candidates`` (m,) int spread farthest apart
    over their ``points`` (f, 3): the one farthest from their mean, then each next the
    farthest from those taken (farthest-point sampling). Ties within 1e-9 of the
    candidates' extent go to the first in ``candidates``' order, so rounding does not
    choose, and no seed does. They cover the face, its extremes too (where a locator
    stands farthest from the others), where a random draw of 40 of a face's triangles
    left gaps that moved a 3-2-1's Q by half (sheet_bracket_inch.step, 0.051 to 0.102 over
    seeds 0-4, with the kicks of buildable._kicked: 0.111 to 0.113)."""
    candidates = np.asarray(candidates, dtype=np.int64)
    if len(candidates) <= size:
        return np.sort(candidates)
    p = points[candidates]
    tol = 1e-9 * max(float(np.linalg.norm(np.ptp(p, axis=0))), 1e-300)
    far = np.linalg.norm(p - p.mean(axis=0), axis=1)
    taken = [int(np.flatnonzero(far >= far.max() - tol)[0])]
    nearest = np.linalg.norm(p - p[taken[0]], axis=1)
    for _ in range(size - 1):
        j = int(np.flatnonzero(nearest >= nearest.max() - tol)[0])
        taken.append(j)
        nearest = np.minimum(nearest, np.linalg.norm(p - p[j], axis=1))
    return np.sort(candidates[taken])


def spaced(pool: np.ndarray, points: np.ndarray, others, radii: np.ndarray,
           exclude=None) -> np.ndarray:
    """The triangles of ``pool`` whose pin keeps apart from the pin of every contact of
    ``others`` (at least ``radii[a] + radii[b]``; ``points``: (f, 3) contact points,
    ``radii``: (f,) pin radii), and not in ``exclude`` (default ``others``)."""
    others = np.asarray(others, dtype=np.int64)
    exclude = others if exclude is None else np.asarray(exclude, dtype=np.int64)
    if not len(others):
        return pool[~np.isin(pool, exclude)]
    d2 = np.sum((points[pool][:, None] - points[others][None]) ** 2, axis=2)
    need = (radii[pool][:, None] + radii[others][None]) ** 2
    return pool[np.all(d2 >= need, axis=1) & ~np.isin(pool, exclude)]


@dataclass(frozen=True)
class Contactable:
    """Which triangles a pin of ``radius`` can touch, and why the others cannot."""

    radius: float
    mask: np.ndarray  # (f,) bool
    disc: np.ndarray  # (f,) bool: the disc lies on one smooth region
    approach: np.ndarray  # (f,) bool: the approach cylinder clears the part (tested where
    #                       the disc fits and the user allows)
    allowed: np.ndarray  # (f,) bool: not forbidden by the user
    share: float  # contactable fraction of the surface area

    def summary(self, areas: np.ndarray) -> dict:
        total = float(areas.sum())

        def frac(m):
            return float(areas[m].sum() / total)

        return {"pin_radius": self.radius, "contactable_share": self.share,
                "disc_share": frac(self.disc),
                "allowed_share": frac(self.allowed)}


@numba.njit(cache=True)
def _point_triangle_distance(p, a, b, c):
    """Distance from point p to triangle (a, b, c) (Ericson, Real-Time Collision Detection)."""
    return _point_triangle_distance_xyz(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2],
                                        c[0], c[1], c[2])


@numba.njit(cache=True, nogil=True)
def _point_triangle_distance_xyz(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """:func:`_point_triangle_distance` on coordinates: no 3-vector is made, which in a
    compiled loop costs a heap allocation each (the disc test took 3-7 times as long)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return math.sqrt(apx * apx + apy * apy + apz * apz)
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return math.sqrt(bpx * bpx + bpy * bpy + bpz * bpz)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return _norm3(px - (ax + v * abx), py - (ay + v * aby), pz - (az + v * abz))
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return math.sqrt(cpx * cpx + cpy * cpy + cpz * cpz)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return _norm3(px - (ax + w * acx), py - (ay + w * acy), pz - (az + w * acz))
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return _norm3(px - (bx + w * (cx - bx)), py - (by + w * (cy - by)),
                      pz - (bz + w * (cz - bz)))
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return _norm3(px - (ax + abx * v + acx * w), py - (ay + aby * v + acy * w),
                  pz - (az + abz * v + acz * w))


@numba.njit(cache=True, nogil=True)
def _norm3(x, y, z):
    return math.sqrt(x * x + y * y + z * z)


@numba.njit(cache=True, nogil=True)
def _facet_normal(tri, t, n0, n1, n2):
    """Triangle ``t``'s unit facet normal, on the side of (n0, n1, n2); that normal itself
    when the triangle has no area to speak of."""
    ax, ay, az = tri[t, 1, 0] - tri[t, 0, 0], tri[t, 1, 1] - tri[t, 0, 1], tri[t, 1, 2] - tri[t, 0, 2]
    bx, by, bz = tri[t, 2, 0] - tri[t, 0, 0], tri[t, 2, 1] - tri[t, 0, 1], tri[t, 2, 2] - tri[t, 0, 2]
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    length = _norm3(cx, cy, cz)
    if not length > 1e-12 * (ax * ax + ay * ay + az * az + bx * bx + by * by + bz * bz):
        return n0, n1, n2
    if cx * n0 + cy * n1 + cz * n2 < 0:
        length = -length
    return cx / length, cy / length, cz / length


@numba.njit(cache=True, nogil=True)
def _disc_ok(tri, centres, centre_normals, start, normals, neighbors, radius, cos_tol, cos_convex):
    """(q,) bool: the patch within ``radius`` of each centre (on triangle ``start``, with
    normal ``centre_normals``) is smooth (module doc).

    Each triangle's bounding sphere (its centroid, the farthest vertex from it) settles
    most triangles at once: wholly within ``radius`` of the centre, or wholly beyond it.
    Only those the sphere straddles pay the exact point-triangle distance; the bounds keep
    a margin far above their rounding, so the answer is the exact test's."""
    n = neighbors.shape[0]
    q = centres.shape[0]
    ok = np.ones(q, np.bool_)
    mark = np.full(n, -1, np.int64)
    queue = np.empty(n, np.int64)
    mid = np.empty((n, 3))
    bound = np.empty(n)
    for s in range(n):
        for a in range(3):
            mid[s, a] = (tri[s, 0, a] + tri[s, 1, a] + tri[s, 2, a]) / 3.0
        far = 0.0
        for v in range(3):
            dx = tri[s, v, 0] - mid[s, 0]
            dy = tri[s, v, 1] - mid[s, 1]
            dz = tri[s, v, 2] - mid[s, 2]
            far = max(far, dx * dx + dy * dy + dz * dz)
        bound[s] = math.sqrt(far)
    for j in range(q):
        t = start[j]
        p0, p1, p2 = centres[j, 0], centres[j, 1], centres[j, 2]
        n0, n1, n2 = centre_normals[j, 0], centre_normals[j, 1], centre_normals[j, 2]
        # rounding of |p - mid| is ~1e-16 of the coordinates: the margin is far above it
        slack = 1e-9 * radius + 1e-12 * (abs(p0) + abs(p1) + abs(p2))
        mark[t] = j
        queue[0] = t
        head, tail = 0, 1
        own = normals[t, 0] * n0 + normals[t, 1] * n1 + normals[t, 2] * n2
        flat = own >= cos_tol
        convex = own >= cos_convex
        # the tip's plane: through the contact's own triangle's highest corner (a curved
        # face's chord sags below it), heights outward (the normals point inward), across
        # that triangle's own facet normal: what is tested is the mesh's convexity there.
        # Across the contact's normal, where it is the real surface's (a STEP part's
        # cylinder), the facet's own far side rose above the plane by its tilt and the
        # shaft refused every pin on its round (keyed_shaft.step: 34 % of the surface
        # took the disc test, 83 % on its facets' normals)
        h0, h1, h2 = _facet_normal(tri, t, n0, n1, n2)
        top = -1e300
        for v in range(3):
            top = max(top, -((tri[t, v, 0] - p0) * h0 + (tri[t, v, 1] - p1) * h1
                             + (tri[t, v, 2] - p2) * h2))
        top += CONVEX_RISE * bound[t]
        while head < tail and (flat or convex):
            u = queue[head]
            head += 1
            for k in range(3):
                s = neighbors[u, k]
                if mark[s] == j:
                    continue
                mark[s] = j
                dx = p0 - mid[s, 0]
                dy = p1 - mid[s, 1]
                dz = p2 - mid[s, 2]
                dc = math.sqrt(dx * dx + dy * dy + dz * dz)
                if dc - bound[s] > radius + slack:
                    continue
                if dc + bound[s] > radius - slack and _point_triangle_distance_xyz(
                        p0, p1, p2, tri[s, 0, 0], tri[s, 0, 1], tri[s, 0, 2], tri[s, 1, 0],
                        tri[s, 1, 1], tri[s, 1, 2], tri[s, 2, 0], tri[s, 2, 1],
                        tri[s, 2, 2]) > radius:
                    continue
                d = normals[s, 0] * n0 + normals[s, 1] * n1 + normals[s, 2] * n2
                if d < cos_tol:
                    flat = False
                if convex:
                    if d < cos_convex:
                        convex = False
                    else:
                        for v in range(3):
                            if -((tri[s, v, 0] - p0) * h0 + (tri[s, v, 1] - p1) * h1
                                 + (tri[s, v, 2] - p2) * h2) > top:
                                convex = False
                                break
                if not (flat or convex):
                    break
                queue[tail] = s
                tail += 1
        ok[j] = flat or convex
    return ok


def _frame(part: Part):
    """(vertices, centroids, scale): the input's own numbers, in which the plan is the same
    for every unit (Part.planning_frame), or metres."""
    if part.unit_vertices is not None:
        return part.unit_vertices, part.unit_centroids, part.scale
    return part.vertices, part.centroids, 1.0


def _approach_ok(part: Part, radius: float, candidates: np.ndarray,
                 approach: ApproachTest | None = None) -> np.ndarray:
    """(f,) bool: the approach cylinder of each candidate triangle holds no surface point
    (``radius`` in the input's own numbers)."""
    _, centroids, _ = _frame(part)
    ok = np.zeros(part.triangle_count, bool)
    idx = np.nonzero(candidates)[0]
    ok[idx] = (approach or ApproachTest(part)).clear(radius, centroids[idx], -part.normals[idx])
    return ok


class ApproachTest:
    """The approach tests of a pin at any points of one part, with the part's point cloud
    and ray grid built once (a plan asks at up to nine radii, the slide at every step).
    Points and radii in the input's own numbers (:func:`_frame`)."""

    def __init__(self, part: Part, body_margin: float = 0.0):
        self.part = part
        #: the body test's cylinder is this much wider than the pin (metres; the planner's
        #: :func:`body_margin`, 0 for the verifier's test of a pin as given)
        self.body_margin = float(body_margin)
        self._points = self._grid = self._rays = None

    def clear(self, radius: float, centres, outward) -> np.ndarray:
        """(q,) bool: the pin's body is clear (:meth:`body_clear`) and a straight pin
        reaches the contact from outside (:meth:`reachable`)."""
        body = self.body_clear(radius, centres, outward)
        reach = np.zeros_like(body)
        reach[body] = self.reachable(radius, np.asarray(centres)[body],
                                     np.asarray(outward)[body])
        return body & reach

    def reachable(self, radius: float, centres, outward) -> np.ndarray:
        """(q,) bool: the ray from each centre along ``outward``, from APPROACH_START radii
        above the surface, crosses no triangle: a straight pin and its support come to the
        contact from outside the part. The wall of a bore, or a channel's inner face, has
        the opposite wall along its normal: a pin there would stand inside the part's hole
        with nothing to hold it (a hole takes a hole locator, along its axis)."""
        if not len(centres):
            return np.zeros(0, bool)
        if self._rays is None:
            from ..geometry.mesh import RayCaster

            self._rays = RayCaster(self.part)
        _, _, scale = _frame(self.part)
        outward = np.asarray(outward, dtype=np.float64)
        start = (np.asarray(centres, dtype=np.float64) + outward * (APPROACH_START * radius)) * scale
        return np.isinf(self._rays.first_hits(start, outward))

    def body_clear(self, radius: float, centres, outward, margin: float | None = None) -> np.ndarray:
        """(q,) bool: the pin's body above each centre along ``outward``, widened by
        ``margin`` (metres; default ``body_margin``), holds no surface point (vertices, edge
        midpoints and barycentres)."""
        if self._points is None:
            verts, _, _ = _frame(self.part)
            tri = verts[self.part.faces]
            self._points = np.ascontiguousarray(np.vstack([
                verts, tri.mean(axis=1), 0.5 * (tri[:, 0] + tri[:, 1]),
                0.5 * (tri[:, 1] + tri[:, 2]), 0.5 * (tri[:, 2] + tri[:, 0])]))
            self._grid = _PointGrid(self._points)
        centres = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
        outward = np.ascontiguousarray(outward, dtype=np.float64).reshape(-1, 3)
        g = self._grid
        wide = radius + (self.body_margin if margin is None else margin) / _frame(self.part)[2]
        return _cylinders_empty_grid(self._points, g.starts, g.items, g.lo, g.cell, g.dims,
                                     centres, outward, APPROACH_START * radius,
                                     PIN_LENGTH * radius, wide)


#: A point grid has at most this many cells along its longest axis.
POINT_GRID_MAX = 256


class _PointGrid:
    """Points sorted into a uniform grid of about one cell per two points (CSR: the
    points of cell c are ``items[starts[c]:starts[c + 1]]``), for the pins' body test: a
    cylinder reads only the cells its bounding box meets, and stops at the first point
    inside it. The ray caster's grid, each point a triangle of no size."""

    def __init__(self, points: np.ndarray):
        from ..geometry.mesh import _grid_cells, uniform_grid

        span = float(np.max(points.max(axis=0) - points.min(axis=0)))
        self.lo, self.cell, self.dims = uniform_grid(points, 1e-9 * span, len(points), 2.0,
                                                     POINT_GRID_MAX)
        self.starts, self.items = _grid_cells(np.repeat(points[:, None], 3, axis=1), self.lo,
                                              self.cell, self.dims)


@numba.njit(cache=True, nogil=True)
def _cylinders_empty_grid(points, starts, items, lo, cell, dims, centres, outward, h_lo, h_hi,
                          radius):
    """:func:`_cylinders_empty` over the points of a :class:`_PointGrid`: each cylinder
    reads the cells its bounding box meets (its axis's ends, widened by the radius across
    each axis)."""
    ok = np.ones(centres.shape[0], np.bool_)
    box = np.empty(6, np.int64)
    for j in range(centres.shape[0]):
        for a in range(3):
            e0 = centres[j, a] + h_lo * outward[j, a]
            e1 = centres[j, a] + h_hi * outward[j, a]
            wide = radius * math.sqrt(max(0.0, 1.0 - outward[j, a] * outward[j, a])) \
                + 1e-9 * (radius + abs(h_hi))
            box[a] = min(max(int(math.floor((min(e0, e1) - wide - lo[a]) / cell[a])), 0),
                         dims[a] - 1)
            box[3 + a] = min(max(int(math.floor((max(e0, e1) + wide - lo[a]) / cell[a])), 0),
                             dims[a] - 1)
        found = False
        for i in range(box[0], box[3] + 1):
            for k in range(box[1], box[4] + 1):
                for m in range(box[2], box[5] + 1):
                    c = (i * dims[1] + k) * dims[2] + m
                    for e in range(starts[c], starts[c + 1]):
                        if _in_cylinder(points, items[e], centres, outward, j, h_lo, h_hi,
                                        radius):
                            found = True
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                break
        ok[j] = not found
    return ok


@numba.njit(cache=True, nogil=True)
def _cylinders_empty(points, flat, ends, centres, outward, lo, hi, radius):
    """(q,) bool: no point ``points[flat[ends[j-1]:ends[j]]]`` lies in the open cylinder of
    centre ``j``: axial offset along ``outward[j]`` in (lo, hi), radial distance < radius."""
    ok = np.ones(centres.shape[0], np.bool_)
    start = 0
    for j in range(centres.shape[0]):
        for k in range(start, ends[j]):
            if _in_cylinder(points, flat[k], centres, outward, j, lo, hi, radius):
                ok[j] = False
                break
        start = ends[j]
    return ok


@numba.njit(cache=True, nogil=True, inline="always")
def _in_cylinder(points, p, centres, outward, j, lo, hi, radius):
    """Is point ``p`` in the open cylinder of centre ``j``: axial offset along
    ``outward[j]`` in (lo, hi), radial distance below ``radius``?"""
    ox, oy, oz = outward[j, 0], outward[j, 1], outward[j, 2]
    dx = points[p, 0] - centres[j, 0]
    dy = points[p, 1] - centres[j, 1]
    dz = points[p, 2] - centres[j, 2]
    h = dx * ox + dy * oy + dz * oz
    ex, ey, ez = dx - h * ox, dy - h * oy, dz - h * oz
    return lo < h < hi and math.sqrt(ex * ex + ey * ey + ez * ez) < radius


def _piece_hulls(pieces, scale: float):
    """The convex hull of each piece (vertices / ``scale``); pieces qhull refuses (flat,
    degenerate) are skipped. ``equations`` (m, 4): n . x + d <= 0 inside."""
    from scipy.spatial import ConvexHull, QhullError

    for pv, _ in pieces:
        try:
            yield ConvexHull(pv / scale)
        except QhullError:
            continue


@numba.njit(cache=True, nogil=True)
def _largest_plane(x, y, z, eq, stop):
    """(largest signed distance of (x, y, z) over the facet planes ``eq``, its facet); the
    scan ends at the first facet beyond ``stop`` (the largest can only be larger)."""
    best = -np.inf
    jb = 0
    for k in range(eq.shape[0]):
        s = x * eq[k, 0] + y * eq[k, 1] + z * eq[k, 2] + eq[k, 3]
        if s > best:
            best = s
            jb = k
            if s > stop:
                break
    return best, jb


def on_collision_surface(part: Part, pieces, points=None, normals=None) -> np.ndarray:
    """(f,) bool: the convex pieces reproduce the surface at each barycentre (module doc);
    or at ``points`` (q, 3) metres with inward ``normals``, when given."""
    _, p, scale = _frame(part)
    outward = -part.normals
    if points is not None:
        p, outward = np.asarray(points) / scale, -np.asarray(normals)
    tol = COLLISION_TOL * part.size / scale
    cos_tol = math.cos(math.radians(PIN_NORMAL_DEG))
    on = np.zeros(len(p), bool)
    buried = np.zeros(len(p), bool)
    p = np.ascontiguousarray(p, dtype=np.float64)
    outward = np.ascontiguousarray(outward, dtype=np.float64)
    for hull in _piece_hulls(pieces, scale):
        _mark_piece(p, outward, np.ascontiguousarray(hull.equations), tol, cos_tol, on, buried)
    return on & ~buried


@numba.njit(cache=True, nogil=True)
def _mark_piece(p, outward, eq, tol, cos_tol, on, buried):
    """One convex piece (facet planes ``eq``): ``on`` where a point's signed distance
    (the largest over the facets) is within ``tol`` and a facet within ``tol`` of it faces
    along ``outward``; ``buried`` where it is below ``-tol``. A point is left as soon as one
    facet puts it more than ``tol`` outside (the largest can only be larger), which is
    most points for most pieces: no (points x facets) matrix is ever formed."""
    for i in range(p.shape[0]):
        best, _ = _largest_plane(p[i, 0], p[i, 1], p[i, 2], eq, tol)
        if best > tol:
            continue
        if best < -tol:
            buried[i] = True
            continue
        # on the boundary: on a facet through the point that faces along the surface (at
        # an edge of the piece, a wall's point on a slab's rim, the largest is a tie)
        for k in range(eq.shape[0]):
            s = p[i, 0] * eq[k, 0] + p[i, 1] * eq[k, 1] + p[i, 2] * eq[k, 2] + eq[k, 3]
            if s >= -tol and (eq[k, 0] * outward[i, 0] + eq[k, 1] * outward[i, 1]
                              + eq[k, 2] * outward[i, 2]) >= cos_tol:
                on[i] = True
                break


def tip_clear(part: Part, pieces, points, outward, radii) -> np.ndarray:
    """(q,) bool: a ball-nosed pin of radius ``radii[i]`` (metres) resting on ``points[i]``
    (q, 3) metres, its centre ``radii[i]`` along the unit ``outward`` (q, 3) normal, enters
    no convex piece deeper than COLLISION_TOL L: MuJoCo's tip then touches the pieces
    only at the contact. A point on the boundary of one piece can still have another piece
    rise beside it (two pieces meeting at a shallow crease): the tip lands there instead,
    off the contact and with its normal tilted (12 deg, 1.7e-3 L away, on block_inch.step)."""
    _, _, scale = _frame(part)
    p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3) / scale)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(radii, dtype=np.float64) / scale,
                                             (len(p),)))
    centres = np.ascontiguousarray(p + np.asarray(outward, dtype=np.float64).reshape(-1, 3) * r[:, None])
    clear = np.ones(len(p), bool)
    tol = COLLISION_TOL * part.size / scale
    for hull in _piece_hulls(pieces, scale):
        tri = np.ascontiguousarray(hull.points[hull.simplices])
        _tip_clear_piece(centres, r, np.ascontiguousarray(hull.equations), tri, tol, clear)
    return clear


@numba.njit(cache=True, nogil=True)
def _tip_clear_piece(centres, r, eq, tri, tol, clear):
    """One convex piece: clear[i] = False where the ball (centres[i], r[i]) enters it
    deeper than tol. The largest facet-plane distance bounds the true distance from
    below, so a centre that one facet puts r - tol outside is clear at once; only the
    others pay the exact distance to the hull's triangles."""
    for i in range(centres.shape[0]):
        if not clear[i]:
            continue
        need = r[i] - tol
        best, _ = _largest_plane(centres[i, 0], centres[i, 1], centres[i, 2], eq, need)
        if best >= need:
            continue
        if best <= 0.0:  # the centre is inside the piece
            clear[i] = False
            continue
        d = np.inf
        for t in range(tri.shape[0]):
            d = min(d, _point_triangle_distance(centres[i], tri[t, 0], tri[t, 1], tri[t, 2]))
            if d < need:
                break
        if d < need:
            clear[i] = False


def contactable(part: Part, radius: float, allowed: np.ndarray | None = None,
                unit_radius: float | None = None,
                approach: ApproachTest | None = None,
                disc_known: tuple | None = None) -> Contactable:
    """The triangles a pin of ``radius`` (metres) can touch (module doc).

    Parameters
    ----------
    part : Part
    radius : float
        Pin radius in metres; 0 gives point contacts, where every allowed triangle is
        contactable.
    allowed : (f,) bool, optional
        Triangles the user permits (default all).
    unit_radius : float, optional
        The radius in the input's own numbers, when the caller has it exactly (the planner:
        then the answer is the same in every unit, bit for bit).
    disc_known : ((f,) bool, (f,) bool), optional
        Triangles whose disc test is known to pass (a larger pin's disc fits there) and to
        fail (a smaller one's does not): the disc test is monotone in the radius (a smaller
        disc's patch is part of a larger one's, its bounds' margins shrink with it), so
        only the others are tested, and the answer is the full test's.
    """
    n = part.triangle_count
    allow = np.ones(n, bool) if allowed is None else np.asarray(allowed, bool)
    if radius <= 0:
        every = np.ones(n, bool)
        share = float(part.areas[allow].sum() / part.areas.sum())
        return Contactable(0.0, allow.copy(), every, every, allow, share)
    verts, centroids, scale = _frame(part)
    r = float(radius) / scale if unit_radius is None else float(unit_radius)
    tri = np.ascontiguousarray(verts[part.faces])
    nrm = np.ascontiguousarray(part.normals)
    passes, fails = (np.zeros(n, bool), np.zeros(n, bool)) if disc_known is None else disc_known
    todo = np.flatnonzero(~passes & ~fails)
    disc = passes.copy()
    disc[todo] = _disc_ok(tri, np.ascontiguousarray(centroids[todo]), np.ascontiguousarray(nrm[todo]),
                          todo.astype(np.int64), nrm, part.neighbors.astype(np.int64), r,
                          math.cos(math.radians(PIN_NORMAL_DEG)), math.cos(math.radians(CONVEX_NORMAL_DEG)))
    approach = _approach_ok(part, r, disc & allow, approach)
    mask = disc & approach & allow
    share = float(part.areas[mask].sum() / part.areas.sum())
    return Contactable(float(radius), mask, disc, approach, allow, share)


def flat_discs(part: Part, triangles: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(k,) bool: does the disc of ``radii[i]`` (the input's own numbers, as the planner's
    per-triangle radii) around each of ``triangles``' barycentres lie flat to
    PIN_NORMAL_DEG, the disc test without its convex rule? A 3-2-1's locators stand on
    datum planes, not on a round: :mod:`fixverify.planning.buildable` asks only these."""
    triangles = np.asarray(triangles, dtype=np.int64)
    radii = np.asarray(radii, dtype=np.float64)
    verts, centroids, _ = _frame(part)
    tri = np.ascontiguousarray(verts[part.faces])
    nrm = np.ascontiguousarray(part.normals)
    nb = part.neighbors.astype(np.int64)
    cos_tol = math.cos(math.radians(PIN_NORMAL_DEG))
    out = np.zeros(len(triangles), bool)
    for r in np.unique(radii):
        k = np.flatnonzero(radii == r)
        t = triangles[k]
        # the convex rule at the flat rule's angle passes only where the flat rule does
        out[k] = _disc_ok(tri, np.ascontiguousarray(centroids[t]), np.ascontiguousarray(nrm[t]),
                          t, nrm, nb, float(r), cos_tol, cos_tol)
    return out


#: Kinds of a pin fault (:func:`pin_faults`): the pin cannot be built there, or it can but
#: the collision model MuJoCo simulates departs from the surface there.
BUILD, MODEL = "build", "model"


def pin_faults(part: Part, points, normals, triangles, radii,
               kinds: list | None = None, hole_of=()) -> list[str | None]:
    """Why a pin of radius ``radii[k]`` (metres) at each contact (points, inward normals,
    the triangles they lie on) cannot be built; None where it can. The disc and approach
    checks of :func:`contactable` on the part's own surface, at the given points instead
    of barycentres; for a wall contact of a pin in a hole (``hole_of[k]``, a
    :class:`~fixverify.geometry.holes.HolePin`, its hole's wall known), that pin's
    :func:`hole_pin_fault`. ``kinds``, when given, receives each fault's kind: BUILD (the
    pin does not fit: its disc, its body). The simulation's own limits (MODEL) are for the
    caller to add: a tip collides with the part's exact surface
    (:mod:`fixverify.sim.patches`), so no convex piece can misplace it."""
    if hole_of and any(h is not None for h in hole_of):
        faces = [k for k, h in enumerate(hole_of) if h is None]
        face_kinds: list = []
        found = pin_faults(part, np.asarray(points)[faces], np.asarray(normals)[faces],
                           np.asarray(triangles)[faces], np.asarray(radii)[faces], face_kinds)
        faults: list[str | None] = [None] * len(hole_of)
        kind: list[str | None] = [None] * len(hole_of)
        for k, why, what in zip(faces, found, face_kinds):
            faults[k], kind[k] = why, what
        from ..geometry.holes import distinct_pins

        for hp in distinct_pins(hole_of):
            why = hole_pin_fault(part, hp)
            for k, h in enumerate(hole_of):
                if h is hp and why is not None:
                    faults[k], kind[k] = why, BUILD
        if kinds is not None:
            kinds[:] = kind
        return faults
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    verts, _, scale = _frame(part)
    faults: list[str | None] = [None] * len(points)
    kind: list[str | None] = [None] * len(points)
    cos_tol = math.cos(math.radians(PIN_NORMAL_DEG))
    tri = np.ascontiguousarray(verts[part.faces])
    approach = ApproachTest(part)
    for r in sorted(set(float(x) for x in radii if x > 0)):
        ks = np.array([k for k in range(len(points)) if radii[k] == r])
        c = np.ascontiguousarray(points[ks] / scale)
        disc = _disc_ok(tri, c, np.ascontiguousarray(normals[ks]),
                        np.asarray(triangles, dtype=np.int64)[ks],
                        np.ascontiguousarray(part.normals), part.neighbors.astype(np.int64),
                        r / scale, cos_tol, math.cos(math.radians(CONVEX_NORMAL_DEG)))
        clear = approach.body_clear(r / scale, c, -normals[ks])
        reach = approach.reachable(r / scale, c, -normals[ks])
        for k, d_ok, a_ok, r_ok in zip(ks, disc, clear, reach):
            if not d_ok:
                faults[k] = (f"the pin's disc (radius {r / part.scale:.4g} {part.source.get('units') or 'm'}) "
                             f"crosses an edge or a concave curve: the surface within it is neither flat to "
                             f"{PIN_NORMAL_DEG:g} deg nor convex within {CONVEX_NORMAL_DEG:g} deg")
                kind[k] = BUILD
            elif not a_ok:
                faults[k] = (f"the pin's body ({PIN_LENGTH:g} radii along the normal) runs into "
                             "the part: the contact is inside a bore, pocket or recess narrower than the pin")
                kind[k] = BUILD
            elif not r_ok:
                faults[k] = ("no straight pin reaches it from outside: along its normal the part "
                             "stands in the way (the wall of a bore or hole, a channel's inner face)")
                kind[k] = BUILD
    if kinds is not None:
        kinds[:] = kind
    return faults


def hole_pin_fault(part: Part, pin) -> str | None:
    """Why the pin in a hole ``pin`` (:class:`fixverify.geometry.holes.HolePin`) cannot be
    built, or None. Its wall contacts must stand on the hole's wall (a keyway cut into a bore
    leaves none there: :func:`fixverify.geometry.holes.wall_margins`). Its body, a cylinder of its radius from its end in the hole to
    PIN_LENGTH radii out of the entry, must hold no point of the part (the vertices and
    barycentres of every triangle but the hole's wall) nearer its axis than the pin's
    radius less the wall's own chord sag (a faceted bore's chords stand inside its circle
    by R (1 - cos(gap / 2)) for the largest angular gap between the input's own corners on
    it, not counting the chord midpoints remeshing adds; the CAD's bore is round, so that
    much is the tessellation, not the part)."""
    h = pin.hole
    from ..geometry.holes import tessellation_vertex_ids, wall_margins

    margins = wall_margins(part, pin)
    if margins.min() < 0:
        k = int(np.argmin(margins))
        return (f"its wall contact {k + 1} of {len(margins)} falls in a gap of the hole's wall "
                f"(a keyway or slot cut into it, {math.degrees(-margins[k]):.3g} deg from its "
                "edge): the pin does not touch the wall there; turn its contacts about the axis "
                "(across) or locate on another hole")
    verts, _, scale = _frame(part)
    a = np.asarray(h.direction, dtype=np.float64)
    wall = np.zeros(part.triangle_count, bool)
    wall[list(h.triangles)] = True
    sag = 0.0  # no wall known (a pin read without its part): every point counts
    if wall.any():
        # the input's own corners: remeshing's chord midpoints would shrink the gaps to a
        # fraction of the facets' (forged_rod.stl's 21 mm bore: 1.7 deg, its facets 13.9)
        radial = verts[tessellation_vertex_ids(part, wall)] - np.asarray(h.entry) / scale
        radial -= np.outer(radial @ a, a)
        u = radial[int(np.argmax(np.linalg.norm(radial, axis=1)))]
        u /= np.linalg.norm(u)
        ang = np.sort(np.arctan2(radial @ np.cross(a, u), radial @ u))
        gap = float(np.max(np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))))
        sag = h.radius / scale * (1.0 - math.cos(0.5 * gap))
    tri = verts[part.faces[~wall]]
    points = np.ascontiguousarray(np.vstack([tri.reshape(-1, 3), tri.mean(axis=1)]))
    r = pin.pin_radius / scale
    end = np.ascontiguousarray(pin.tip[None] / scale)
    inside = ~_cylinders_empty(points, np.arange(len(points)), np.array([len(points)]), end,
                               np.ascontiguousarray(-a[None]), 0.0,
                               pin.engaged / scale + PIN_LENGTH * r, r - sag)[0]
    if inside:
        unit = part.source.get("units") or "m"
        return (f"the pin's body (radius {pin.pin_radius / part.scale:.4g} {unit}, from its end "
                f"{pin.engaged / part.scale:.4g} {unit} in to {PIN_LENGTH:g} radii out of the hole) "
                "runs into the part beside the hole's wall")
    return None


def region_mask(part: Part, regions, where: str = "region") -> np.ndarray:
    """(f,) bool: the triangles inside any of ``regions``.

    Each region is a dict, one of
      ``{"face": [k, ...]}``: CAD faces (STEP input) by index;
      ``{"box": [[x0, y0, z0], [x1, y1, z1]]}``: barycentres in an axis-aligned box, in the
      part's own unit (the file's numbers);
      ``{"normal": [x, y, z], "angle": deg}``: outward normals within ``deg`` of the
      direction (``"not on faces within 10 deg of +z"``: a machined top).
    """
    from ..errors import OptionError

    n = part.triangle_count
    inside = np.zeros(n, bool)
    for i, reg in enumerate(regions or ()):
        what = f"{where} {i}"
        if not isinstance(reg, dict) or len(set(reg) & {"face", "box", "normal"}) != 1:
            raise OptionError(f"{what}: give exactly one of face, box or normal, got {reg!r}")
        if "face" in reg:
            if part.face_ids is None:
                raise OptionError(f"{what}: CAD faces need a STEP part; use box or normal")
            faces = np.atleast_1d(np.asarray(reg["face"]))
            if faces.dtype.kind not in "iu" or faces.min() < 0 or faces.max() >= len(part.cad_faces):
                raise OptionError(f"{what}: face indices must be in 0..{len(part.cad_faces) - 1}")
            inside |= np.isin(part.face_ids, faces)
        elif "box" in reg:
            box = np.asarray(reg["box"], dtype=np.float64)
            if box.shape != (2, 3) or not np.all(np.isfinite(box)):
                raise OptionError(f"{what}: box must be [[x0, y0, z0], [x1, y1, z1]]")
            lo, hi = box.min(axis=0), box.max(axis=0)
            c = part.unit_centroids if part.unit_centroids is not None else part.centroids
            inside |= np.all((c >= lo) & (c <= hi), axis=1)
        else:
            d = np.asarray(reg["normal"], dtype=np.float64)
            angle = reg.get("angle", REGION_NORMAL_DEG)
            if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
                raise OptionError(f"{what}: normal must be a non-zero [x, y, z]")
            if isinstance(angle, bool) or not isinstance(angle, (int, float)) or not 0 <= angle <= 180:
                raise OptionError(f"{what}: angle must be a number of degrees in [0, 180]")
            d = d / np.linalg.norm(d)
            inside |= (-part.normals) @ d >= math.cos(math.radians(angle)) - REGION_COS_TOL
    return inside


def allowed_mask(part: Part, allow=None, forbid=None) -> np.ndarray:
    """(f,) bool: inside ``allow`` (everywhere when None) and outside ``forbid``."""
    ok = np.ones(part.triangle_count, bool) if not allow else region_mask(part, allow, "allow")
    return ok & ~region_mask(part, forbid, "forbid")
