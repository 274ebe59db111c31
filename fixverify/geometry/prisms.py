"""Exact convex pieces of a prismatic or layered part, without CoACD.

A part is *prismatic* along an axis ``a`` when every triangle of its surface is a cap
(normal along ``a``: its three corners at one height ``v . a``) or a wall (normal across
``a``: its projection along ``a`` is a segment). Plates, flanges, brackets cut from plate,
keys, blocks with bores and housings with pockets are: most of what a CAD system makes by
extruding sketches.

Such a part is, exactly, a stack of *slabs*, one between each two neighbouring heights of
its caps, and each slab is its cross-section (a polygon with holes, made of the walls that
cross the slab's cut, a height no vertex has) extruded over the slab. A polygon with holes
splits into convex polygons: a triangulation (the Delaunay triangles inside it when every
edge of the section is a Delaunay edge, else earcut's, ``mapbox_earcut``), then Hertel and
Mehlhorn's merge, which removes a diagonal whenever both its ends stay convex (at most four
times the fewest convex pieces). Each convex polygon extruded over its slab is a convex
piece, and the pieces tile the part: no overlap, no gap, no approximation.

CoACD, by contrast, searches: 47 pieces of the corpus flange took it 47 to 57 s and
reproduce 0.77 of its surface. This takes milliseconds and reproduces all of it, so the
verification's pins touch the part's own walls, not an approximation of them.

:func:`prism_pieces` returns ``None`` for a part that is not prismatic, or when its own
checks fail: each slab's convex polygons must hold its section's area (to rounding), and
the pieces' volume must be the surface's within what the surface's own departure from a
prism (its walls' widths across the axis, its caps' spread along it) can move it. The
caller then decomposes with CoACD.

Each section is the surface's own: every wall triangle crossing the slab's cut gives a
segment, so a wall tessellated in staggered strips (a fine STL's fillet) is followed as
closely as one cut in upright quads. Corners on a straight run (within PRISM_STRAIGHT_RTOL
of the line through their neighbours) are dropped.

**Lofted slabs** (:func:`loft_pieces`) take the same cut to every *layered* part: one whose
walls may also slope (a casting's draft, a chamfer, a fillet along the axis, a hole across
it). Then every corner of a sloped triangle is a level too, so that between two levels each
triangle crossing the slab is one flat strip of it, and each corner of the section moves on
a straight line: along its edge where a sloped triangle has that edge, upright elsewhere.
Each convex polygon of the cut is followed so to the two levels and joined corner by
corner, a *loft*; its walls on the surface are the triangles' own strips. A loft is convex
when its polygon is convex at every height between (the turn at each corner is a quadratic
in height: ``_turn_low``), which the merge of the cut's triangles keeps; where a polygon
still turns in further up (a fillet's tessellation runs diagonally, so that its section's
corners slide round it), the slab is halved (LOFT_MAX_SPLITS). The lofts hold the surface's
volume exactly (a section's area is a quadratic in height: Simpson's rule), and lofts one
above another that run on the same lines are one (``_stacked``: a bore's pieces then stand
through every ring of a fillet elsewhere on the part).

A loft's wall inside the part, between two of its pieces, need not be flat: its four
corners are the two diagonals' ends at two heights. MuJoCo and the pin tests take each
piece's convex hull, which bulges by so much into the piece beside it, inside the part. On
the corpus (20,000 random points each) no point outside a part is in any piece, the hulls
overlap by 0 to 7 % of the volume (a tessellation whose walls run diagonally twists its
lofts most), and every triangle of an STL's planner surface is on the pieces.

The corpus's castings, brackets, gears, the cam, a moulded cover and the turned shaft
decompose so in 0.03 to 3 s into 17 to 2,220 pieces, where CoACD took 3 to 40 s to
approximate them.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LOFT_MAX_CUTS", "LOFT_MAX_LEVELS", "LOFT_MAX_WORK", "PRISM_AREA_RTOL", "PRISM_LEVEL_RTOL", "PRISM_MAX_PIECES",
           "PRISM_STRAIGHT_RTOL", "loft_pieces", "prism_axis", "prism_pieces",
           "prisms_and_axis"]

#: A triangle is a cap when its corners' heights spread by at most this fraction of the
#: part's size, a wall when its projection across the axis is at most this wide, and
#: heights this close are one level. Rounding of a float32 STL moves a corner by ~6e-8 of
#: its coordinate; a fine CAD export's walls stand up to 1.2e-6 off (bracket_boss at a
#: 2 um chord); a millimetre step on a metre-long part is 1e-3 and a 0.5 deg draft over a
#: tenth of the part 9e-4. At 1e-5 the pieces depart from the surface by at most a fifth of
#: COLLISION_TOL (5e-5: where a surface point counts as on the collision model).
PRISM_LEVEL_RTOL = 1e-5
#: A section's corner within this fraction of the size of the line through its neighbours
#: is dropped, and a merge of two convex polygons may leave a corner this far reflex.
PRISM_STRAIGHT_RTOL = 1e-7
#: The slabs' convex polygons must hold their sections' area to this fraction.
PRISM_AREA_RTOL = 1e-9
#: More prisms than this and CoACD decomposes instead: MuJoCo compiles and collides every
#: piece in each of a verification's dozen scenes. A fine STL export of bracket_boss
#: (2 um chord: its holes' 110-gons) cut into 2,731 prisms and verified in 9.5 s, against
#: 1.3 s on CoACD's 17 pieces; the corpus flange's 487 in 2.6 s, plate_holes' 705 in 7 s.
PRISM_MAX_PIECES = 1000
#: A surface with more levels than this along every candidate axis is not layered (a
#: turned or free-form part, an STL whose corners all stand at their own heights): CoACD.
LOFT_MAX_LEVELS = 256
#: ... or more levels times triangles than this (each slab's cut visits every triangle, in
#: Python: 6,536 triangles on 64 levels, the cast housing's, take 2 to 3 s).
LOFT_MAX_WORK = 2_000_000
#: A lofted slab whose polygons do not stay convex over its height is halved, at most this
#: many times over (a forged rod's drafted walls need 6; at 4 the spline cam's STEP was
#: lofted along another axis, 738 pieces against 459 along its own)...
LOFT_MAX_SPLITS = 6
#: ... and the slabs' cuts, over every axis tried, are at most this many: the keyed shaft's
#: STEP, whose facets' corners slide past each other in every slab, made 1,844 cuts in
#: 10.9 s to find no lofts at 6 halvings; the corpus's lofts take at most 78 (the rod's).
LOFT_MAX_CUTS = 600
#: Candidate axes tried: the normal directions of this many of the largest shares of the
#: surface's area (distinct up to sign), and the cross product of the first two.
_AXIS_CANDIDATES = 8


def prism_axis(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """The unit axis along which the surface is prismatic (module doc), or None.

    The candidates: the directions of the surface's normals that hold the most area (a
    cap's normal is the axis) and the cross products of the two largest (two walls' normals
    span the plane across it: a long bar whose caps are small)."""
    v = np.asarray(vertices, dtype=np.float64)
    found = _axis(v[np.asarray(faces, dtype=np.int64)], _size(v))
    return None if found is None else found[0]


def _size(v: np.ndarray) -> float:
    """The bounding box's diagonal, the length the tolerances are fractions of."""
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def _axis(tri: np.ndarray, size: float) -> tuple[np.ndarray, float] | None:
    """(the axis, the surface's departure from a prism along it) for the first candidate
    along which ``tri`` (t, 3, 3) is prismatic, or None."""
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    if size <= 0.0 or not np.any(double_area > 0.0):
        return None
    tol = PRISM_LEVEL_RTOL * size
    for axis in _candidates(cross, double_area):
        departure = _departure(tri, axis, tol)
        if departure is not None:
            return axis, departure
    return None


def _candidates(cross: np.ndarray, double_area: np.ndarray) -> list[np.ndarray]:
    """Distinct unit directions (up to sign) to try as the axis, most likely first."""
    keep = double_area > 0.0
    n = cross[keep] / double_area[keep, None]
    # one sign for a direction and its opposite: the first component not ~0 positive
    lead = np.argmax(np.abs(n) > 1e-9, axis=1)
    n = n * np.where(n[np.arange(len(n)), lead] < 0, -1.0, 1.0)[:, None]
    keys, inverse = np.unique(np.round(n, 6), axis=0, return_inverse=True)
    area = np.bincount(inverse.reshape(-1), weights=double_area[keep], minlength=len(keys))
    order = np.argsort(-area, kind="stable")[:_AXIS_CANDIDATES]
    # each group's own mean direction (rounding only named it)
    dirs = [n[inverse.reshape(-1) == g].mean(axis=0) for g in order]
    if len(dirs) >= 2:
        dirs.append(np.cross(dirs[0], dirs[1]))
    out: list[np.ndarray] = []
    for d in dirs:
        norm = float(np.linalg.norm(d))
        if norm <= 1e-12:
            continue
        d = d / norm
        if all(abs(float(d @ o)) < 1.0 - 1e-9 for o in out):
            out.append(d)
    return out


def _departure(tri: np.ndarray, axis: np.ndarray, tol: float) -> float | None:
    """How far the surface departs from a prism along ``axis`` (the largest cap's spread
    in height, or wall's width across the axis), or None when a triangle is neither a cap
    nor a wall within ``tol``."""
    _, spread, width = _heights_and_widths(tri, axis)
    cap = spread <= tol
    width = width[~cap]
    if len(width) and float(width.max()) > tol:
        return None
    return max(float(spread[cap].max(initial=0.0)), float(width.max(initial=0.0)))


def _levels(heights: np.ndarray, tol: float) -> np.ndarray:
    """The distinct heights, those closer than ``tol`` to the previous one merged."""
    s = np.sort(heights)
    start = np.concatenate([[True], np.diff(s) > tol])
    groups = np.cumsum(start) - 1
    return np.array([s[groups == g].mean() for g in range(int(groups[-1]) + 1)])


def _cut(h: np.ndarray, z0: float, z1: float) -> float:
    """A height of the slab (z0, z1) that no corner has: the middle of the widest gap
    between the corners' heights inside it."""
    inner = np.unique(h[(h > z0) & (h < z1)])
    stops = np.concatenate([[z0], inner, [z1]])
    k = int(np.argmax(np.diff(stops)))
    return 0.5 * (stops[k] + stops[k + 1])


def _loops(v: np.ndarray, faces: np.ndarray, h: np.ndarray, z: float, basis: np.ndarray,
           tol: float, lift=None):
    """The cross-section at height ``z`` (no vertex on it) as closed loops of 2-D points,
    counter-clockwise around the material (outer boundaries positive, holes negative).

    A wall triangle crossing the plane crosses it on two of its edges; going round the
    triangle, the segment runs from the edge that goes down to the edge that goes up, which
    leaves the material on its left. Each crossing edge is in two triangles, once going
    down and once going up, so the segments chain into loops by edge.

    ``lift``: (z0, z1, sloped), the slab's levels and the set of edges (low, high vertex)
    of its sloped walls; then each loop comes with its corners at z0 and z1, (k, 2, 2): a
    corner on a sloped edge where that edge meets the level, any other where it stands
    (an upright wall's)."""
    above = h[faces] > z
    crossing = above.any(axis=1) & ~above.all(axis=1)
    tri = faces[crossing]
    up = above[crossing]
    start_of, ends = {}, set()
    for (a, b, c), (ua, ub, uc) in zip(tri.tolist(), up.tolist()):
        edges = ((a, b, ua, ub), (b, c, ub, uc), (c, a, uc, ua))
        down = next((i, j) for i, j, ui, uj in edges if ui and not uj)
        rise = next((i, j) for i, j, ui, uj in edges if uj and not ui)
        start = (min(down), max(down))
        end = (min(rise), max(rise))
        if start in start_of:  # a non-manifold crossing: no loops to trust
            return None
        start_of[start] = end
        ends.add(end)
    if set(start_of) != ends:
        return None

    def point(edge, at):
        i, j = edge
        t = (at - h[i]) / (h[j] - h[i])
        p = v[i] + t * (v[j] - v[i])
        return basis @ p

    loops, seen = [], set()
    for first in sorted(start_of):
        if first in seen:
            continue
        edge, loop, on = first, [], []
        while edge not in seen:
            seen.add(edge)
            loop.append(point(edge, z))
            on.append(edge)
            edge = start_of[edge]
        loop = np.array(loop)
        keep = _without_straight(loop, tol)
        if len(keep) < 3:
            continue
        if lift is None:
            loops.append(loop[keep])
            continue
        z0, z1, sloped = lift
        ends_at = np.array([[point(on[k], z0), point(on[k], z1)] if on[k] in sloped
                            else [loop[k], loop[k]] for k in keep])
        loops.append((loop[keep], ends_at))
    return loops


def _without_straight(loop: np.ndarray, tol: float) -> np.ndarray:
    """The indices of the loop's corners but those within ``tol`` of the line through their
    neighbours (a wall split in strips, rounding) or of the previous corner."""
    keep = np.ones(len(loop), dtype=bool)
    while True:
        idx = np.flatnonzero(keep)
        if len(idx) <= 3:
            return idx
        p = loop[idx]
        a, c = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
        chord = np.linalg.norm(c - a, axis=1)
        off = np.abs(_cross2(p - a, c - a)) / np.maximum(chord, 1e-300)
        straight = ((off <= tol) & (np.einsum("ij,ij->i", p - a, c - p) >= 0)) | (
            np.linalg.norm(p - a, axis=1) <= tol)
        if not straight.any():
            return idx
        if straight.all():  # every corner straight: a degenerate loop
            return idx[:0]
        # every other corner of each straight run, so that each dropped one was judged
        # against neighbours that stay: a run of k goes in log2(k) passes
        n = len(p)
        start = int(np.argmin(straight))  # a corner that stays
        run = np.roll(straight, -start)
        last_kept = np.maximum.accumulate(np.where(run, 0, np.arange(n)))
        drop = run & ((np.arange(n) - last_kept) % 2 == 1)
        keep[idx[np.roll(drop, start)]] = False


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _regions(loops):
    """Each outer loop with the holes it holds directly: [(outer, [holes])], as indices
    into ``loops``."""
    outers = [k for k, lp in enumerate(loops) if _signed_area(lp) > 0]
    holes = [k for k, lp in enumerate(loops) if _signed_area(lp) < 0]
    regions = [(o, []) for o in outers]
    for hole in holes:
        probe = loops[hole][0]
        owners = [k for k, o in enumerate(outers) if _inside_many(probe[None], loops[o])[0]]
        if not owners:
            return None
        smallest = min(owners, key=lambda k: _signed_area(loops[outers[k]]))
        regions[smallest][1].append(hole)
    return regions


def _convex_polygons(outer: np.ndarray, holes: list, tol: float, ends=None) -> list[list[int]]:
    """Convex polygons that tile ``outer`` minus ``holes``, counter-clockwise, as indices
    into the rings' corners (the outer ring's, then each hole's). ``ends`` (n, 2, 2): the
    corners at the slab's two levels (a loft); a merge must then leave each polygon convex
    at every height of the slab (_turn_low)."""
    import mapbox_earcut

    rings = [outer] + list(holes)
    pts = np.concatenate(rings).astype(np.float64)
    ring_ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    tris = _delaunay_inside(pts, rings)
    if tris is None:
        tris = mapbox_earcut.triangulate_float64(pts, ring_ends).reshape(-1, 3).astype(np.int64)
    corner = pts[tris]
    clockwise = _cross2(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0]) < 0
    tris[clockwise] = tris[clockwise][:, [0, 2, 1]]  # every one counter-clockwise
    return _merge(pts, tris.tolist(), tol, ends)


def _delaunay_inside(pts: np.ndarray, rings: list) -> np.ndarray | None:
    """The Delaunay triangles of the rings' corners that lie inside the region, when every
    ring edge is a Delaunay edge (the region's own triangulation, of fat triangles that
    merge into fat pieces: earcut's fans of slivers merge into slivers); else None."""
    from scipy.spatial import Delaunay, QhullError

    try:
        tri = Delaunay(pts).simplices.astype(np.int64)
    except QhullError:
        return None
    offsets = np.concatenate([[0], np.cumsum([len(r) for r in rings])])
    edges = set()
    for a, b in zip(offsets[:-1], offsets[1:]):
        idx = np.arange(a, b)
        edges.update(zip(idx.tolist(), np.roll(idx, -1).tolist()))
    have = {(int(t[i]), int(t[(i + 1) % 3])) for t in tri for i in range(3)}
    if any((i, j) not in have and (j, i) not in have for i, j in edges):
        return None
    centroids = pts[tri].mean(axis=1)
    inside = np.zeros(len(tri), dtype=bool)
    for ring in rings:  # even-odd over the outer ring and its holes
        inside ^= _inside_many(centroids, ring)
    return tri[inside]


def _inside_many(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """(m,) bool: each point inside the closed ``loop`` (even-odd rule)."""
    x, y = loop[:, 0], loop[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    py = points[:, 1][:, None]
    crosses = (y[None] > py) != (yn[None] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x[None] + (py - y[None]) * (xn - x)[None] / (yn - y)[None]
    return (np.count_nonzero(crosses & (xi > points[:, 0][:, None]), axis=1) % 2).astype(bool)


def _merge(pts: np.ndarray, polys: list[list[int]], tol: float, ends=None) -> list[list[int]]:
    """Hertel-Mehlhorn: remove each diagonal (longest first) whose two ends stay convex
    (and, given the corners' ``ends`` (n, 2, 2) of a loft, convex at every height)."""
    owner: dict[tuple[int, int], int] = {}
    for k, poly in enumerate(polys):
        for i in range(len(poly)):
            owner[(poly[i], poly[(i + 1) % len(poly)])] = k
    diagonals = sorted({(min(a, b), max(a, b)) for (a, b) in owner if (b, a) in owner},
                       key=lambda e: (-float(np.sum((pts[e[0]] - pts[e[1]]) ** 2)), e))
    alive = [True] * len(polys)
    for a, b in diagonals:
        p, q = owner.get((a, b)), owner.get((b, a))
        if p is None or q is None or p == q or not (alive[p] and alive[q]):
            continue
        P, Q = polys[p], polys[q]
        i = P.index(a)  # P runs a -> b, Q runs b -> a
        j = Q.index(b)
        merged = P[i + 1:] + P[:i + 1]  # starts at b, ends at a
        merged = merged + (Q[j + 1:] + Q[:j + 1])[1:-1]  # a ... b without its ends
        at = (merged.index(a), merged.index(b))
        if not all(_convex_at(pts, merged, i, tol) for i in at):
            continue
        if ends is not None and not all(_loft_convex_at(ends, merged, i, tol) for i in at):
            continue
        polys.append(merged)
        alive[p] = alive[q] = False
        alive.append(True)
        k = len(polys) - 1
        for t in range(len(merged)):
            owner[(merged[t], merged[(t + 1) % len(merged)])] = k
        owner.pop((a, b), None)
        owner.pop((b, a), None)
    return [poly for poly, live in zip(polys, alive) if live]


def _convex_at(pts: np.ndarray, poly: list[int], i: int, tol: float) -> bool:
    """The corner i of ``poly`` turns left, or lies within ``tol`` of its neighbours' line."""
    a, b, c = pts[poly[i - 1]], pts[poly[i]], pts[poly[(i + 1) % len(poly)]]
    turn = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    return bool(turn >= -tol * float(np.linalg.norm(c - a)))


def _loft_convex_at(ends: np.ndarray, poly: list[int], i: int, tol: float) -> bool:
    """The corner i of ``poly`` turns left at every height of the slab (within ``tol``):
    its corners move linearly from ``ends[:, 0]`` to ``ends[:, 1]``. _turn_low's quadratic
    for one corner, in plain floats: the merge asks it once a diagonal, where numpy's
    overhead on (1, 2, 2) arrays took half the cast housing's lofting time."""
    (a0x, a0y), (a1x, a1y) = ends[poly[i - 1]].tolist()  # plain floats: one corner at a
    (b0x, b0y), (b1x, b1y) = ends[poly[i]].tolist()      # time, from the merge's loop
    (c0x, c0y), (c1x, c1y) = ends[poly[(i + 1) % len(poly)]].tolist()
    u0x, u0y, w0x, w0y = b0x - a0x, b0y - a0y, c0x - a0x, c0y - a0y
    dux, duy = (b1x - a1x) - u0x, (b1y - a1y) - u0y
    dwx, dwy = (c1x - a1x) - w0x, (c1y - a1y) - w0y
    k0 = u0x * w0y - u0y * w0x
    k1 = (u0x * dwy - u0y * dwx) + (dux * w0y - duy * w0x)
    k2 = dux * dwy - duy * dwx
    low = min(k0, k0 + k1 + k2)
    if k2 > 0 and 0 < -k1 < 2.0 * k2:
        t = -k1 / (2.0 * k2)
        low = min(low, k0 + k1 * t + k2 * t * t)
    reach = max(math.hypot(w0x, w0y), math.hypot(c1x - a1x, c1y - a1y))
    return low >= -tol * reach


def _turn_low(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(m,) the least over t in [0, 1] of cross(b - a, c - a) where each of the (m, 2, 2)
    corners moves linearly from [:, 0] to [:, 1]: a quadratic in t."""
    u0, w0 = b[:, 0] - a[:, 0], c[:, 0] - a[:, 0]
    du, dw = (b[:, 1] - a[:, 1]) - u0, (c[:, 1] - a[:, 1]) - w0
    k0 = _cross2(u0, w0)
    k1 = _cross2(u0, dw) + _cross2(du, w0)
    k2 = _cross2(du, dw)
    low = np.minimum(k0, k0 + k1 + k2)
    inner = (k2 > 0) & (-k1 > 0) & (-k1 < 2.0 * k2)  # the vertex of the parabola in (0, 1)
    t = np.where(inner, -k1 / np.where(inner, 2.0 * k2, 1.0), 0.0)
    return np.where(inner, np.minimum(low, k0 + k1 * t + k2 * t * t), low)


def _prism(poly: np.ndarray, z0: float, z1: float, basis: np.ndarray,
           axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex polygon ``poly`` (k, 2) extruded from height z0 to z1: (2k, 3), faces."""
    return _loft(poly, poly, z0, z1, basis, axis)


def _loft(low: np.ndarray, high: np.ndarray, z0: float, z1: float, basis: np.ndarray,
          axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The polygon ``low`` (k, 2) at height z0 joined corner by corner to ``high`` (k, 2)
    at z1: (2k, 3), faces (bottom and top fans, each side two triangles)."""
    k = len(low)
    v = np.concatenate([low @ basis + z0 * axis, high @ basis + z1 * axis])
    i = np.arange(k)
    j = (i + 1) % k
    fan = np.arange(1, k - 1)
    faces = np.concatenate([
        np.stack([np.zeros_like(fan), fan + 1, fan], axis=1),          # bottom, facing -axis
        np.stack([np.full_like(fan, k), fan + k, fan + 1 + k], axis=1),  # top, facing +axis
        np.stack([i, j, j + k], axis=1),
        np.stack([i, j + k, i + k], axis=1),
    ])
    return v, faces.astype(np.int64)


def _basis(axis: np.ndarray) -> np.ndarray:
    """(2, 3): two unit directions across ``axis``, the sections' 2-D frame."""
    e1 = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(axis, e1)])


def _snapped(h: np.ndarray, levels: np.ndarray, tol: float) -> np.ndarray:
    """Heights within ``tol`` of a level moved onto it."""
    near = np.clip(np.searchsorted((levels[1:] + levels[:-1]) / 2.0, h), 0, len(levels) - 1)
    return np.where(np.abs(h - levels[near]) <= tol, levels[near], h)


def _volume_matches(v, f, volume: float, departure: float, straight: float) -> bool:
    """Do pieces of ``volume`` hold the surface's, to what its departure from them (and
    the corners dropped on straight runs) can move it?"""
    from .mesh import mass_properties
    from .remesh import areas_of

    mesh_volume = mass_properties(v, f)[0]
    allowed = (departure + 2.0 * straight) * float(areas_of(v, f).sum()) + 1e-9 * abs(mesh_volume)
    return abs(volume - mesh_volume) <= allowed


def prism_pieces(vertices, faces):
    """Exact convex pieces of a prismatic surface (module doc), or None.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
        A closed, consistently wound (outward) surface.

    Returns
    -------
    list of ((n, 3) float, (m, 3) int) or None
        Convex prisms, in the frame of ``vertices``.
    """
    return prisms_and_axis(vertices, faces)[0]


def prisms_and_axis(vertices, faces):
    """(:func:`prism_pieces`' pieces or None, the prism axis or None): whether a surface
    whose prisms failed their checks is prismatic at all, from the one axis search."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    size = _size(v)
    found = _axis(v[f], size)
    if found is None:
        return None, None
    return _prisms_along(v, f, *found, size), found[0]


def _prisms_along(v, f, axis, departure: float, size: float):
    """The prisms along ``axis`` (prism_pieces), or None when a slab fails its checks."""
    tol, straight = PRISM_LEVEL_RTOL * size, PRISM_STRAIGHT_RTOL * size
    basis = _basis(axis)
    h = v @ axis
    tri_h = h[f]
    cap = (tri_h.max(axis=1) - tri_h.min(axis=1)) <= tol
    # the caps' heights are the levels; a wall may have corners between them (a bisected
    # wall's midpoints), which only the slab's cut must miss
    levels = _levels(tri_h[cap].reshape(-1), tol)
    h = _snapped(h, levels, tol)
    pieces, volume = [], 0.0
    for z0, z1 in zip(levels[:-1], levels[1:]):
        slab = _slab(v, f, h, _cut(h, z0, z1), basis, straight)
        if slab is None:
            return None
        polys, area, _ = slab
        volume += area * (z1 - z0)
        pieces.extend(_prism(poly, z0, z1, basis, axis) for poly in polys)
    # the surface stands within `departure` of the prisms' walls and caps, and within two
    # straight-run tolerances where corners were dropped: so much volume, and no more
    if not pieces or not _volume_matches(v, f, volume, departure, straight):
        return None
    return pieces


def loft_pieces(vertices, faces, max_levels: int = LOFT_MAX_LEVELS):
    """Exact convex pieces of a layered surface (module doc: lofted slabs), or None.

    Along the candidate axis with the fewest levels (at most ``max_levels``) that gives
    them: every slab between two neighbouring levels is cut into convex polygons at its
    middle, and each polygon's corners are followed along their edges to the slab's two
    levels. A prismatic surface gives :func:`prism_pieces`' prisms here too, from more
    levels where a wall is bisected; call that first.

    Parameters and return as :func:`prism_pieces`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    size = _size(v)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    if size <= 0.0 or not np.any(double_area > 0.0):
        return None
    tol, straight = PRISM_LEVEL_RTOL * size, PRISM_STRAIGHT_RTOL * size
    tried = []
    for axis in _candidates(cross, double_area):
        tri_h, spread, width = _heights_and_widths(tri, axis)
        cap = spread <= tol
        sloped = ~cap & (width > tol)
        levels = _levels(np.concatenate([tri_h[cap].ravel(), tri_h[sloped].ravel()]), tol)
        departure = max(float(spread[cap].max(initial=0.0)),
                        float(width[~cap & ~sloped].max(initial=0.0)))
        tried.append((len(levels), len(tried), axis, levels, sloped, departure))
    cuts = [LOFT_MAX_CUTS]  # what is left of it, spent by each axis tried
    for count, _, axis, levels, sloped, departure in sorted(tried, key=lambda t: t[:2]):
        if count > max_levels or count * len(f) > LOFT_MAX_WORK:
            break
        pieces = _lofts_along(v, f, axis, levels, sloped, departure, tol, straight, cuts)
        if pieces is not None or cuts[0] <= 0:
            return pieces
    return None


def _heights_and_widths(tri: np.ndarray, axis: np.ndarray):
    """Each triangle's corner heights along ``axis`` (t, 3), their spread (t,), and the
    width of its projection across the axis (t,): twice its projected area over its
    longest projected edge."""
    h = tri @ axis
    flat = tri - h[:, :, None] * axis
    e1 = flat[:, 1] - flat[:, 0]
    e2 = flat[:, 2] - flat[:, 0]
    longest = np.maximum(np.maximum(np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)),
                         np.linalg.norm(flat[:, 2] - flat[:, 1], axis=1))
    width = np.linalg.norm(np.cross(e1, e2), axis=1) / np.maximum(longest, 1e-300)
    return h, h.max(axis=1) - h.min(axis=1), width


def _lofts_along(v, f, axis, levels, sloped, departure: float, tol: float, straight: float,
                 cuts: list):
    """The lofted slabs along ``axis`` between ``levels`` (every sloped triangle's corners
    among them), or None when a slab fails its checks or the cuts left (``cuts[0]``, each
    slab's cut spends one) run out."""
    basis = _basis(axis)
    h = _snapped(v @ axis, levels, tol)
    sloped_edges = {(min(a, b), max(a, b)) for t in f[sloped].tolist()
                    for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    pieces, volume, lofts = [], 0.0, []
    todo = [(z0, z1, 0) for z0, z1 in zip(levels[:-1], levels[1:])][::-1]
    while todo:
        z0, z1, depth = todo.pop()
        cuts[0] -= 1
        if cuts[0] < 0:
            return None
        slab = _slab(v, f, h, _cut(h, z0, z1), basis, straight, (z0, z1, sloped_edges))
        if slab is None:
            return None
        if not all(_loft_convex(low, high, straight) for low, high in slab[2]):
            # a polygon convex at the cut turns in further up or down (a fillet's ring
            # closing in): two slabs, each cut at its own middle
            if depth >= LOFT_MAX_SPLITS:
                return None
            mid = 0.5 * (z0 + z1)
            todo += [(mid, z1, depth + 1), (z0, mid, depth + 1)]
            continue
        lofts.extend((low, high, z0, z1) for low, high in slab[2])
    for low, high, z0, z1 in _stacked(lofts, tol):
        # the section's area is a quadratic in height: Simpson's rule is exact
        mid = 0.5 * (low + high)
        volume += (z1 - z0) / 6.0 * (_signed_area(low) + 4.0 * _signed_area(mid)
                                     + _signed_area(high))
        pieces.append(_loft(low, high, z0, z1, basis, axis))
    # joined lofts stand within `tol` of their corners' lines at the levels between
    if not pieces or not _volume_matches(v, f, volume, max(departure, tol), straight):
        return None
    return pieces


def _stacked(lofts: list, tol: float) -> list:
    """``lofts`` [(low, high, z0, z1)], bottom up, with each joined to the one below it
    where that one's top is its bottom corner for corner and every corner runs on one line
    (within ``tol``) through both: the same solid in one convex piece (the corners move
    linearly over the whole height, so every section between is one of the two lofts'
    own). A slab's levels are set by every sloped corner of the part, so that a bore's
    pieces would otherwise stop at each ring of a fillet across the part."""
    out: list = []
    open_at: dict = {}  # (level, the polygon's corners rounded) -> its loft in `out`
    for low, high, z0, z1 in lofts:
        k = open_at.pop((z0, _corners_key(low, tol)), None)
        if k is not None:
            first, top, base, _ = out[k]
            turned = _aligned(low, top, tol)
            if turned is not None:
                low, high = low[turned], high[turned]
                t = (z0 - base) / (z1 - base)
                if np.all(np.linalg.norm(first + t * (high - first) - top, axis=1) <= tol):
                    out[k] = (first, high, base, z1)
                    open_at[(z1, _corners_key(high, tol))] = k
                    continue
        out.append((low, high, z0, z1))
        open_at[(z1, _corners_key(high, tol))] = len(out) - 1
    return out


def _corners_key(poly: np.ndarray, tol: float) -> tuple:
    """The polygon's corners rounded to ``tol``, as a sorted tuple (its order aside)."""
    return tuple(sorted(map(tuple, np.round(poly / tol).astype(np.int64).tolist())))


def _aligned(poly: np.ndarray, to: np.ndarray, tol: float) -> np.ndarray | None:
    """The indices that turn ``poly``'s corners to start where ``to``'s start (the same
    polygon, the same way round, within ``tol``), or None."""
    if len(poly) != len(to):
        return None
    k = len(poly)
    for r in np.flatnonzero(np.linalg.norm(poly - to[0], axis=1) <= tol):
        order = (np.arange(k) + r) % k
        if np.all(np.linalg.norm(poly[order] - to, axis=1) <= tol):
            return order
    return None


def _loft_convex(low: np.ndarray, high: np.ndarray, tol: float) -> bool:
    """Does the polygon whose corners move linearly from ``low`` to ``high`` (k, 2) stay
    convex (within ``tol``) at every height between?"""
    k = len(low)
    before, after = np.arange(-1, k - 1) % k, np.arange(1, k + 1) % k
    corners = np.stack([low, high], axis=1)  # (k, 2, 2)
    turn = _turn_low(corners[before], corners, corners[after])
    reach = np.maximum(np.linalg.norm(low[after] - low[before], axis=1),
                       np.linalg.norm(high[after] - high[before], axis=1))
    return bool(np.all(turn >= -tol * reach))


def _slab(v, f, h, z: float, basis, straight: float, lift=None):
    """(the convex polygons (counter-clockwise (k, 2)) that tile the section at height
    ``z``, their area, and for a loft (``lift``: see _loops) each polygon's corners at
    the slab's two levels [(low, high)]), or None when the section or its tiling fails its
    check (the polygons hold the section's area)."""
    got = _loops(v, f, h, z, basis, straight, lift)
    if got is None:
        return None
    loops = got if lift is None else [lp for lp, _ in got]
    regions = _regions(loops)
    if regions is None:
        return None
    polys, ends = [], []
    for outer, holes in regions:
        rings = [outer] + holes
        pts = np.concatenate([loops[k] for k in rings])
        lifted = None if lift is None else np.concatenate([got[k][1] for k in rings])
        for q in _convex_polygons(loops[outer], [loops[k] for k in holes], straight, lifted):
            q = np.asarray(q, dtype=np.int64)
            if _signed_area(pts[q]) <= 0.0:
                continue
            polys.append(pts[q])
            if lifted is not None:
                ends.append((lifted[q, 0], lifted[q, 1]))
    area = sum(_signed_area(q) for q in polys)
    section = sum(_signed_area(lp) for lp in loops)
    if abs(area - section) > PRISM_AREA_RTOL * abs(section):
        return None
    return polys, area, ends
