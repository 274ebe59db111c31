"""The slide: the seven contacts moved together on their flat faces to the optimum of Q.

The search chooses among barycentres, one contact at a time. Q is the smallest of the seven
facet distances of the wrench simplex (docs/conventions.md), and at a 1-swap optimum two or
more facets tie: raising one lowers another unless several contacts move at once, so the
optimum reached depends on the path. On the bundled cube, seeds 0-9 end between 0.1357
and 0.1416, and the same cube exported in mm ends at 0.1302 for seed 3 where the metre file
gives 0.1385: a rounding difference took another path. After the slide those twenty plans
all end at 0.14524 (``scripts/twins.py``).

The method is sequential linear programming on the contacts' positions in their face
planes. Each step maximises t subject to the linearised facet distances being at least t,
within a square trust region of side 2 Delta. The pins' own constraints are linearised
the same way: a disc stays at least its radius from the edge of its flat face, and two
pins keep r_i + r_j apart. A step is taken only when the exact Q rises and the new
contacts pass the pin tests at their new points: disc, body, reach, the user's regions.
Otherwise Delta shrinks. The step ends below SLIDE_MIN_STEP of the part's size. Every
step is deterministic, so the same input gives the same plan.

The slide finds the optimum of one assignment of contacts to faces. Another assignment can
slide higher even when its barycentres gave a lower Q. So the planner slides five starts
(``search.SLIDE_STARTS``): the search's set, and the best 1-swap optimum of each other
assignment that the kicks met (``SearchOutcome.remember``). Each takes SLIDE_RACE steps,
then the best of them (the first within a tie) slides on to its optimum: most of a slide's Q comes in its first
steps, most of its time in the last.

What slides: a contact on a *flat face*, the connected triangles coplanar with its own
within FLAT_NORMAL_RAD and FLAT_PLANE_RTOL, on a CAD plane when the part has CAD faces.
Whether a contact slides at all is decided by the same rule applied to where it starts.
A contact on a curved face keeps its barycentre. Moving it would need the surface's
curvature in the step, and the B-rep gives that only for analytic faces. That is left for
later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..geometry.lp import linprog
from ..geometry.wrench import _quality7, contact_wrenches
from ..tolerances import TIE_Q_RTOL

__all__ = ["FLAT_NORMAL_RAD", "FLAT_PLANE_RTOL", "FaceCache", "Slid", "facet_distances",
           "facet_sensitivity", "flat_faces", "tangent_basis",
           "slide"]

#: Triangles whose normals are within this angle (radians) of a contact's belong to its
#: flat face. Facets of a flat CAD face written in float32 differ by ~1e-6 rad. The facets
#: of a curved face differ by at least its tessellation's angular step: 0.2 rad for STEP
#: here, and more than 1e-2 rad in every STL of the corpus.
FLAT_NORMAL_RAD = 1e-3
#: ... and whose vertices lie within this fraction of the part's size of its plane. A
#: contact moved in the plane stays on the surface to this, far below a locator's tolerance.
FLAT_PLANE_RTOL = 1e-6
#: A disc keeps this fraction of the part's size more than its radius from its face's
#: edge, and two pins as much more than their radii apart: the pin tests count a triangle
#: at exactly the radius as under the disc and two touching pins as clashing, and the
#: optimum puts discs on their edges and against each other. A step that ended exactly
#: touching passed or failed by rounding: the bundled bracket, re-exported in mm, failed
#: every step at -1e-17 of its size apart and slid to 0.1248 where the metre file reached
#: 0.1274.
EDGE_MARGIN_RTOL = 1e-6
#: ... and its pin's body this fraction of its radius clear of the edge: the slide drives
#: discs onto the edges of their faces, and where a wall rises from that edge a pin
#: flush against it would scrape it, and would touch the convex pieces MuJoCo collides
#: with wherever they stand proud of the wall (bracket_boss.step: a pin 1e-6 L from the
#: foot of its boss made the verdict INCONCLUSIVE). 10 % of r is 0.15 % of the size at the
#: default radius, thirty times the largest such rise measured (COLLISION_TOL).
WALL_CLEARANCE = 0.1
#: The trust region starts at this fraction of the part's size and grows to SLIDE_MAX_STEP.
SLIDE_FIRST_STEP = 0.01
SLIDE_MAX_STEP = 0.05
#: The slide ends when the trust region is below this fraction of the part's size, or when
#: the linear model promises less than SLIDE_MIN_GAIN of Q.
SLIDE_MIN_STEP = 1e-6
SLIDE_MIN_GAIN = 1e-6
#: ... or when the last SLIDE_STALL_STEPS steps together gained less than SLIDE_MIN_GAIN
#: of Q (a tail of steps each gaining ~1e-7, measured on the bundled block).
SLIDE_STALL_STEPS = 4
#: Steps each start takes before the best of them slides on alone (search.SLIDE_STARTS).
SLIDE_RACE = 15
SLIDE_MAX_STEPS = 300


@dataclass(frozen=True)
class Slid:
    """Contacts after the slide, in the planning frame (the input's own numbers)."""

    points: np.ndarray  # (7, 3)
    normals: np.ndarray  # (7, 3) unit, inward
    triangles: np.ndarray  # (7,) int64: the triangle each point lies on
    quality_before: float
    quality: float
    steps: int  # accepted steps
    moved: int  # contacts on flat faces, free to slide (at the end)
    #: (7,) int64: the start that slid, contact by contact (a pin keeps the radius of the
    #: triangle it started on; the search's set is only the first start)
    start: np.ndarray
    #: contacts held where they started: slid, the verifier objected to their pins
    held: tuple[int, ...] = ()
    #: what the verifier said against the search's own set, unslid, when this slide,
    #: though lower, was taken for it (None: it was not asked, or had nothing to say)
    objected: str | None = None


def facet_distances(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For seven wrenches ``w`` (7, 6) whose simplex holds the origin: (d, u, c).

    ``d`` (7,) is the distance from the origin to the facet opposite each wrench. ``u``
    (7, 6) and ``c`` (7,) are the affine functions f_j(x) = u_j . x + c_j, which are 1 at
    w_j and 0 on the opposite facet. They are the columns of the inverse of [w 1], and
    d_j = c_j / |u_j|, so Q = min d.
    """
    m = np.hstack([w, np.ones((7, 1))])
    inv = np.linalg.inv(m)
    u, c = inv[:6].T, inv[6]
    return c / np.linalg.norm(u, axis=1), u, c


def tangent_basis(normal) -> np.ndarray:
    """(3, 2) an orthonormal basis of the plane across the unit ``normal``."""
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)], axis=1)


def facet_sensitivity(u, c, k: int) -> np.ndarray:
    """(7,) s_j with d(d_j) = -(dw_k . u_j) s_j for the facet distances of
    :func:`facet_distances` (``u``, ``c`` its affine functions) when wrench k moves by dw_k."""
    un = np.linalg.norm(u, axis=1)
    return c[k] / un - c * (u @ u[k]) / un ** 3


def _gradients(w, normals, lam, bases, movable):
    """(7, 2 k) d(d_j) / d(x) for the k movable contacts' plane coordinates x.

    Row k of [w 1] moving by dw_k changes column j of the inverse by -inv[:, k] (dw_k . u_j),
    so d(d_j) = -(dw_k . u_j) (c_k / |u_j| - c_j (u_j . u_k) / |u_j|^3). A contact moving by
    dp in its plane changes only the torque of its wrench, lam dp x n_k, and
    dw_k . u_j = lam dp . (n_k x u_j[3:]).
    """
    _, u, c = facet_distances(w)
    g = np.zeros((7, 2 * len(movable)))
    for col, k in enumerate(movable):
        s = facet_sensitivity(u, c, k)  # (7,) over facets j
        dp = lam * np.cross(normals[k], u[:, 3:])  # (7, 3): d(w_k . u_j) / dp
        g[:, 2 * col: 2 * col + 2] = -(s[:, None] * dp) @ bases[k]
    return g


class _Face:
    """A contact's flat face: its triangles, its plane coordinates, the edges of it."""

    def __init__(self, verts, faces, tris, origin, normal):
        self.tris = tris
        self.origin = origin
        self.basis = tangent_basis(normal)  # (3, 2)
        self.tri2d = (verts[faces[tris]] - origin) @ self.basis  # (g, 3, 2)
        self.lo, self.hi = self.tri2d.min(axis=1), self.tri2d.max(axis=1)
        self.span = float(np.max(self.hi - self.lo)) if len(tris) else 0.0

    def set_edges(self, seg2d):
        self.seg = seg2d  # (b, 2, 2): the segments bounding the face, plane coordinates

    def point(self, x):
        return self.origin + self.basis @ x

    def locate(self, x) -> int:
        """The face's triangle holding plane point ``x`` (lowest index on a shared edge), or -1."""
        return int(_locate(self.tri2d, self.lo, self.hi, self.tris, float(x[0]), float(x[1]),
                           1e-9 * self.span))

    def edge_room(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(b,) distances from ``x`` to each segment of the face's edge, and (b, 2) the
        closest point of each."""
        return _edge_room(self.seg, float(x[0]), float(x[1]))


@numba.njit(cache=True, nogil=True)
def _locate(tri2d, lo, hi, tris, x0, x1, eps):
    """:meth:`_Face.locate`: of the triangles whose box holds (x0, x1) within eps, the
    lowest index of those holding it within barycentric 1e-9; -1 for none."""
    best = -1
    for i in range(tri2d.shape[0]):
        if not (lo[i, 0] <= x0 + eps and lo[i, 1] <= x1 + eps
                and hi[i, 0] >= x0 - eps and hi[i, 1] >= x1 - eps):
            continue
        ax, ay = tri2d[i, 0, 0], tri2d[i, 0, 1]
        v0x, v0y = tri2d[i, 1, 0] - ax, tri2d[i, 1, 1] - ay
        v1x, v1y = tri2d[i, 2, 0] - ax, tri2d[i, 2, 1] - ay
        v2x, v2y = x0 - ax, x1 - ay
        d00 = v0x * v0x + v0y * v0y
        d01 = v0x * v1x + v0y * v1y
        d11 = v1x * v1x + v1y * v1y
        d20 = v2x * v0x + v2y * v0y
        d21 = v2x * v1x + v2y * v1y
        den = d00 * d11 - d01 * d01
        if den == 0.0:
            continue  # a sliver of no area: its barycentric coordinates are NaN
        s = (d11 * d20 - d01 * d21) / den
        t = (d00 * d21 - d01 * d20) / den
        if s >= -1e-9 and t >= -1e-9 and s + t <= 1 + 1e-9:
            if best < 0 or tris[i] < best:
                best = tris[i]
    return best


@numba.njit(cache=True, nogil=True)
def _edge_room(seg, x0, x1):
    """:meth:`_Face.edge_room`."""
    b = seg.shape[0]
    dist = np.empty(b)
    q = np.empty((b, 2))
    for i in range(b):
        ax, ay = seg[i, 0, 0], seg[i, 0, 1]
        abx, aby = seg[i, 1, 0] - ax, seg[i, 1, 1] - ay
        t = ((x0 - ax) * abx + (x1 - ay) * aby) / max(abx * abx + aby * aby, 1e-300)
        t = min(max(t, 0.0), 1.0)
        qx, qy = ax + t * abx, ay + t * aby
        q[i, 0], q[i, 1] = qx, qy
        dx, dy = x0 - qx, x1 - qy
        dist[i] = math.sqrt(dx * dx + dy * dy)
    return dist, q


def flat_faces(part, verts, starts, normals, size) -> list[_Face | None]:
    """The flat face of each start triangle (module doc), or None where it has none."""
    finder = _FlatFaces(part, verts, size)
    return [finder.face(int(t), nrm) for t, nrm in zip(starts, normals)]


class _FlatFaces:
    """What finding a flat face needs of the part, made once for all its faces."""

    def __init__(self, part, verts, size):
        self.part, self.verts, self.tol = part, verts, FLAT_PLANE_RTOL * size
        self.faces = part.faces.astype(np.int64)
        self.nb = part.neighbors.astype(np.int64)
        self.plane_ok = np.ones(part.triangle_count, np.bool_)  # on a CAD part, its planes
        if part.face_ids is not None:
            self.plane_ok = np.array([f.get("type") == "plane"
                                      for f in part.cad_faces])[part.face_ids]

    def face(self, t: int, nrm) -> _Face | None:
        part, verts, faces, nb = self.part, self.verts, self.faces, self.nb
        if part.face_ids is not None and part.surface_of(t)[1] != "plane":
            return None
        origin = verts[faces[t]].mean(axis=0)
        tris = _flat_component(verts, faces, part.normals, nb, self.plane_ok, t,
                               np.ascontiguousarray(nrm, dtype=np.float64), origin,
                               math.cos(FLAT_NORMAL_RAD), self.tol)
        face = _Face(verts, faces, tris, origin, nrm)
        inside = np.zeros(part.triangle_count, bool)
        inside[tris] = True
        edge = ~inside[nb[tris]]  # (g, 3): edge k of the triangle borders another face
        ti, ki = np.nonzero(edge)
        a = verts[faces[tris[ti], ki]]
        b = verts[faces[tris[ti], (ki + 1) % 3]]
        face.set_edges(np.stack([(a - origin) @ face.basis, (b - origin) @ face.basis], axis=1))
        return face


@numba.njit(cache=True, nogil=True)
def _flat_component(verts, faces, normals, neighbors, plane_ok, t, nrm, origin, cos_tol, tol):
    """The triangles of ``t``'s flat face, sorted: those connected to it across edges
    through triangles on a plane (``plane_ok``) whose normal is within ``cos_tol`` of
    ``nrm`` and whose vertices lie within ``tol`` of the plane through ``origin``; none when
    ``t`` itself is not one."""
    n = neighbors.shape[0]
    seen = np.zeros(n, np.bool_)
    queue = np.empty(n, np.int64)
    tail = 0
    seen[t] = True
    if _on_plane(verts, faces, normals, plane_ok, t, nrm, origin, cos_tol, tol):
        queue[0] = t
        tail = 1
    head = 0
    while head < tail:
        u = queue[head]
        head += 1
        for k in range(3):
            s = neighbors[u, k]
            if not seen[s]:
                seen[s] = True
                if _on_plane(verts, faces, normals, plane_ok, s, nrm, origin, cos_tol, tol):
                    queue[tail] = s
                    tail += 1
    return np.sort(queue[:tail])


@numba.njit(cache=True, nogil=True)
def _on_plane(verts, faces, normals, plane_ok, s, nrm, origin, cos_tol, tol):
    if not plane_ok[s]:
        return False
    if normals[s, 0] * nrm[0] + normals[s, 1] * nrm[1] + normals[s, 2] * nrm[2] < cos_tol:
        return False
    for v in range(3):
        p = faces[s, v]
        off = ((verts[p, 0] - origin[0]) * nrm[0] + (verts[p, 1] - origin[1]) * nrm[1]
               + (verts[p, 2] - origin[2]) * nrm[2])
        if abs(off) > tol:
            return False
    return True


def slide(part, frame, starts, radii, allowed, approach, lam, objects=None) -> Slid | None:
    """The best slide of the form-closure sets ``starts`` (each (7,) int64; the first is
    the search's own) (module doc).

    Each start slides SLIDE_RACE steps; the one with the highest Q then slides to its
    optimum (the first on a tie). ``frame``: (centroids, normals, lam, reference) in the
    input's own numbers; ``radii`` (f,) the pin radius each triangle takes there;
    ``allowed`` (f,) bool the triangles the user permits; ``approach``: the part's
    :class:`~fixverify.planning.pins.ApproachTest`. ``objects``, optional:
    callable(points, normals, triangles, start) -> what the verifier's collision model
    says against the set there (an :class:`~fixverify.planning.fixture.Objection`, whose
    ``contacts`` it names), or None (:func:`_clear_of_objections`); a start whose slide
    cannot be made clear gives way to the next best. None when nothing slides, or when
    the slide does not raise Q above the first start's and that start, unslid, is clear.
    """
    centroids, normals, _, reference = frame
    faces = FaceCache(part)
    q_search = float(_quality7(contact_wrenches(centroids[starts[0]], normals[starts[0]], lam,
                                                reference)))

    def state_of(cur, held=()):
        n = normals[cur].copy()
        return _SlideState(part, [faces.of(int(t), n[k]) for k, t in enumerate(cur)], n,
                           radii[cur].astype(np.float64), centroids[cur].copy(), allowed,
                           approach, lam, reference, faces.size, held)

    racing = []
    for cur in starts:
        cur = np.asarray(cur, dtype=np.int64)
        state = state_of(cur)
        if not state.q > 0:
            continue
        if state.movable:
            state.run(state.q, SLIDE_RACE)
            racing.append((state.q, len(racing), cur, state))
    if not racing:
        return None
    best = max(r[0] for r in racing)  # the first start within a tie of the best (TIE_Q_RTOL)
    first = next(r for r in racing if r[0] >= best - TIE_Q_RTOL * abs(best))
    order = [first] + sorted((r for r in racing if r is not first), key=lambda r: (-r[0], r[1]))
    first_said = False  # what objects says of the search's own set, unslid (once asked)
    for _, _, cur, state in order if objects is not None else order[:1]:
        done = _clear_of_objections(state, cur, objects, state_of)
        if done is None:
            continue
        state, held, (pts, nrm, tri) = done
        q = float(_quality7(contact_wrenches(pts, nrm, lam, reference)))
        if not q > q_search:  # the snap to each point's own triangle must not undo the gain
            if objects is None:
                return None
            if first_said is False:  # a lower slide that is clear beats a set that is not
                s0 = np.asarray(starts[0], dtype=np.int64)
                first_said = objects(centroids[s0], normals[s0], s0, s0)
            if first_said is None:
                return None
        return Slid(pts, nrm, tri, q_search, q, state.steps, len(state.movable), np.asarray(cur),
                    held, None if first_said is False else str(first_said))
    return None


def _clear_of_objections(state, cur, objects, state_of):
    """(state, held, (points, normals, triangles)) of ``state`` slid to its optimum, with every
    contact that ``objects`` names there held where it started and the rest slid again,
    until it names none (at most seven rounds); None when it names a contact that does not
    move (a curved face's, or one already held): this start cannot be made clear. The
    verifier's pin bodies collide with the part's convex pieces, and where a piece stands
    proud of a wall the slide's own tests (on the part's surface) leave a pin that
    touches it: tray.step's pocket-floor pin, slid to 1.1 r of the pocket's wall, touched
    a piece 7 mm above its contact."""
    state.run(state.q)  # a racing start has a contact that moves
    held: set = set()
    for _ in range(8):
        found = state.final(cur)
        why = None if objects is None else objects(*found, cur)
        bad = set() if why is None else {int(k) for k in getattr(why, "contacts", ())}
        if not bad:
            return state, tuple(sorted(held)), found
        if not bad <= set(state.movable):
            return None
        held |= bad
        state = state_of(cur, tuple(sorted(held)))
        if state.movable:
            state.run(state.q)
    return None


class FaceCache:
    """The flat face of each triangle a contact stands on, found once for every slide of a
    plan."""

    def __init__(self, part):
        self.part, self.known = part, {}
        self.verts = part.unit_vertices if part.unit_vertices is not None else part.vertices
        self.size = part.frame_diameter  # a moved part slides the same way
        self._finder = _FlatFaces(part, self.verts, self.size)

    def of(self, t: int, normal) -> _Face | None:
        if t not in self.known:
            self.known[t] = self._finder.face(t, np.asarray(normal))
        return self.known[t]


def _edge_distance(face: _Face, x) -> float:
    """Distance from plane point ``x`` to the face's edge; -1 off the face."""
    if face.locate(x) < 0:
        return -1.0
    return float(face.edge_room(x)[0].min())


class _SlideState:
    """The slide's iterate: each contact's face, its plane coordinates about the centre of
    the triangle it started on, Q, the trust region."""

    def __init__(self, part, faces, normals, radii, p0, allowed, approach, lam, reference,
                 size, held=()):
        self.part, self.faces = part, list(faces)
        self.n, self.r, self.allowed, self.approach = normals, radii, allowed, approach
        self.lam, self.reference, self.size = lam, reference, size
        self.p = p0.copy()
        self.x = {k: np.zeros(2) for k in range(7)}
        self.room = np.zeros(7)
        self.movable = [k for k in range(7) if k not in held and self._free(k)]
        self.q = float(_quality7(self.wrenches(self.p)))
        self.delta, self.steps, self.history = SLIDE_FIRST_STEP, 0, [self.q]

    def _free(self, k) -> bool:
        """Can contact k slide: on a flat face that holds its disc where it stands? Its
        room (the distance it must keep from the face's edge) is then set: WALL_CLEARANCE
        beyond its radius, or where it starts if that is nearer (it may only move away)."""
        face = self.faces[k]
        if face is None:
            return False
        dist = _edge_distance(face, self.x[k])
        if not dist >= self.r[k] + 0.5 * EDGE_MARGIN_RTOL * self.size:
            return False
        self.room[k] = min(self.r[k] * (1 + WALL_CLEARANCE) + 0.5 * EDGE_MARGIN_RTOL * self.size,
                           dist)
        return True

    def wrenches(self, p):
        return contact_wrenches(p, self.n, self.lam, self.reference)

    def moved(self, step):
        """(points, plane coordinates) after ``step`` (2 k,) in units of the size."""
        p, x = self.p.copy(), {}
        for col, k in enumerate(self.movable):
            x[k] = self.x[k] + step[2 * col: 2 * col + 2] * self.size
            p[k] = self.faces[k].point(x[k])
        return p, x

    def feasible(self, p, x) -> bool:
        """The pin tests at the moved points: on the face, disc clear of its edge, allowed,
        body and reach clear, and every two pins apart."""
        for k in self.movable:
            face = self.faces[k]
            t = face.locate(x[k])
            if t < 0 or not self.allowed[t] or not face.edge_room(x[k])[0].min() >= self.room[k]:
                return False
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        need = self.r[:, None] + self.r[None]
        np.fill_diagonal(d, np.inf)
        if np.any(d < need):
            return False
        for radius in sorted({float(self.r[k]) for k in self.movable if self.r[k] > 0}):
            ks = [k for k in self.movable if self.r[k] == radius]
            if not np.all(self.approach.clear(radius, p[ks], -self.n[ks])):
                return False
        return True

    def _lp(self, q, delta):
        """The step (2 k,) maximising the linearised Q in the trust region, and its t."""
        w = self.wrenches(self.p)
        d, _, _ = facet_distances(w)
        bases = {k: self.faces[k].basis for k in self.movable}
        g = _gradients(w, self.n, self.lam, bases, self.movable) * self.size
        m = 2 * len(self.movable)
        rows, rhs = [np.hstack([-g, np.ones((7, 1))])], [d]
        reach = self.r.max() + 3.0 * delta * self.size
        for col, k in enumerate(self.movable):  # the disc keeps r_k from the face's edge
            dist, q_edge = self.faces[k].edge_room(self.x[k])
            near = np.flatnonzero(dist < self.r[k] + reach)
            for i in near:
                if dist[i] <= 0:
                    continue
                a = (self.x[k] - q_edge[i]) / dist[i]
                row = np.zeros(m + 1)
                row[2 * col: 2 * col + 2] = -a  # lengths in units of the size, as the step
                rows.append(row[None])
                rhs.append(np.array([(dist[i] - self.r[k] * (1 + WALL_CLEARANCE)) / self.size
                                     - EDGE_MARGIN_RTOL]))
        col_of = {k: c for c, k in enumerate(self.movable)}
        for i in range(7):  # two pins keep r_i + r_j apart
            for j in range(i + 1, 7):
                if i not in col_of and j not in col_of:
                    continue
                v = self.p[i] - self.p[j]
                dist = float(np.linalg.norm(v))
                if dist >= self.r[i] + self.r[j] + 2 * reach or dist == 0:
                    continue
                a = v / dist
                row = np.zeros(m + 1)
                if i in col_of:
                    row[2 * col_of[i]: 2 * col_of[i] + 2] = -(a @ self.faces[i].basis)
                if j in col_of:
                    row[2 * col_of[j]: 2 * col_of[j] + 2] = a @ self.faces[j].basis
                rows.append(row[None])
                rhs.append(np.array([(dist - self.r[i] - self.r[j]) / self.size - EDGE_MARGIN_RTOL]))
        cost = np.zeros(m + 1)
        cost[-1] = -1.0
        bounds = [(-delta, delta)] * m + [(None, None)]
        res = linprog(cost, A_ub=np.vstack(rows), b_ub=np.maximum(np.concatenate(rhs), 0.0),
                      bounds=bounds, feasibility_tol=1e-10)
        if res.status != 0:
            return None, q
        return res.x[:m], float(res.x[-1])

    def run(self, q: float, max_steps: int = SLIDE_MAX_STEPS) -> None:
        """Trust-region steps until the region or the promised gain vanishes, or
        ``max_steps`` more are taken; the state keeps its Q, region and count."""
        delta, history, taken = self.delta, self.history, 0
        for _ in range(SLIDE_MAX_STEPS):
            if taken >= max_steps:
                break
            step, t = self._lp(q, delta)
            if step is None or t - q <= SLIDE_MIN_GAIN * q:
                break
            p, x = self.moved(step)
            q_new = float(_quality7(self.wrenches(p)))
            if q_new > q * (1 + 1e-12) and self.feasible(p, x):
                ratio = (q_new - q) / (t - q)
                self.p, self.x, q = p, x, q_new
                taken += 1
                for k in self.movable:  # room gained toward the clearance is kept
                    full = self.r[k] * (1 + WALL_CLEARANCE) + 0.5 * EDGE_MARGIN_RTOL * self.size
                    self.room[k] = min(full, max(self.room[k], _edge_distance(self.faces[k], x[k])))
                history.append(q)
                if (len(history) > SLIDE_STALL_STEPS
                        and q - history[-1 - SLIDE_STALL_STEPS] < SLIDE_MIN_GAIN * q):
                    break
                if ratio > 0.75 and np.max(np.abs(step)) >= 0.99 * delta:
                    delta = min(2 * delta, SLIDE_MAX_STEP)
                elif ratio < 0.25:
                    delta *= 0.5
            else:
                delta *= 0.25
            if delta < SLIDE_MIN_STEP:
                break
        self.q, self.delta, self.steps = q, delta, self.steps + taken

    def final(self, cur):
        """(points, normals, triangles): each moved point on its own triangle's plane, with
        that triangle's normal (the CAD plane's exact one on a STEP part)."""
        verts = self.part.unit_vertices if self.part.unit_vertices is not None else self.part.vertices
        pts, nrm, tri = self.p.copy(), self.n.copy(), np.asarray(cur, dtype=np.int64).copy()
        for k in self.movable:
            t = self.faces[k].locate(self.x[k])
            tri[k] = t
            nrm[k] = self.part.normals[t]
            a = verts[self.part.faces[t, 0]]
            pts[k] = pts[k] - ((pts[k] - a) @ nrm[k]) * nrm[k]
        return pts, nrm, tri
