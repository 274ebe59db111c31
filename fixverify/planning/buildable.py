"""A fixture buildable from a base plate: the 3-2-1 layout and its clamps.

A plan made for Q alone puts its seven contacts wherever the wrench space likes: often
three pairs of contacts facing each other across the part. Every way out of such a fixture
runs into a locator, so no part can be loaded into it (``fixverify build`` says which
locators stand in the way). A toolmaker's fixture is the classic 3-2-1: three *rests*
under the part on the base plate, two *side* locators on one side face, one *end* locator
on another, and clamps that push the part into that corner and retract to let it in and
out. ``plan(..., buildable_from="base")`` plans that fixture:

1. **Poses.** For each of the part's six datum directions as the plate's ``up`` and each
   choice of the side (h1) and end (h2) directions across it (the other datum axes, both
   ways: 8 a pose), the pools of candidate triangles: rests whose inward normal is within
   REST_DEG of ``up``, sides within it of ``h1``, ends of ``h2`` (each of them pushing
   the part off its way out, never into it: their normals have no share against ``up``),
   and clamps (candidates pushing against ``up``, ``h1`` or ``h2``, the corner's three
   ways: with three clamps or more, one against each, with two, one against ``up`` and
   one across it, the rest any of them; a start draws each from CLAMP_POOL of them). A pool of POOL contactable triangles drawn with the plan's seed,
   and PER_FACE_WAY facing each datum direction spread farthest apart, feeds them all (:func:`_pool`): those
   where the kit's pin keeps its clearance from the part, as the build checks it
   (:func:`fixverify.planning.hardware.pins_clear`); a locator only where its support, a
   post or a tower from the pose's plate, clears the part too
   (:func:`fixverify.planning.hardware.supports_clear`).
2. **A start** (:func:`_start`): three rests spread widest across ``up``, the two sides
   farthest apart across ``h1``, the end nearest the middle of its face; then the clamps
   added one at a time where they raise Q most (:func:`fixverify.planning.layout.add_and_swap`).
   Each pose and corner takes the fewest clamps that close it, from the plan's count up
   to MOST_CONTACTS (a box needs three, one into each side of the corner; a pose whose
   faces give a clamp a slope may close with fewer). When the first corner to close
   stopped them all at its count, a gusset bracket's base corners, which need three,
   came first unclosed and filled the layouts built: no 3-2-1 was found.
3. **Swaps and kicks.** The first BEST_STARTS layouts in the order of step 4 are improved
   by 1-swap passes (each contact for the best of its own pool, at most SWAP_PASSES), and
   the best KICKED_LAYOUTS of them by kicks (:func:`_kicked`).
4. **Poses ranked.** A pose's *rest face* is the part's largest plane facing its plate
   (:func:`rest_area`). Poses are taken largest rest face first, as the 3-2-1 rule puts
   the primary datum on the largest face: there the part sits steadiest and its rests
   stand farthest apart, where Q alone stood a pillow block on its end and a hat section on
   its 2 mm extrusion end, on towers 100 mm tall. Rest faces within REST_AREA_RTOL of the
   largest of their tier tie, and the start Q orders them (and the corners of a pose).
5. **Built.** In that order, each layout's fixture is built
   (:func:`fixverify.planning.hardware.build_fixture` with the plan's kit, standing on
   its pose's plate only, rests, sides and end as locators and the rest as clamps); the
   first that builds without interference and loads is the plan. One whose hardware
   meets the part or another piece is tried again with the contacts the build names
   moved off (:func:`_moved_off`), in turn by its Q. None of them builds:
   the next BEST_STARTS by start Q, up to MOST_LAYOUTS; then the best by Q, and the
   build's complaint is the plan's warning.

The *datum axes* (:attr:`fixverify.geometry.mesh.Part.datum_axes`) are the world's axes
for a part modelled on the CAD system's planes. A part modelled on a tilted work plane
gets its own: the normal of its largest flat face, then of the largest one square to it,
and their cross product.

Q is the same wrench-space Q as any plan's, so a buildable plan and a Q-only plan compare
directly; a 3-2-1 gives up some Q for a fixture that can be made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..geometry.mesh import datum_directions
from ..tolerances import EQUAL_Q_RTOL
from .layout import REST_DEG, SWAP_PASSES, add_and_swap, widest_three
from .pins import drawn, spaced, spread

__all__ = ["BEST_STARTS", "BaseLayout", "larger_rest", "plan_base_layout", "rest_area"]

#: Layouts (pose and corner) improved by swaps and built at a time: those of the highest
#: start Q first; at most MOST_LAYOUTS of them, until one builds. Four left a corner that
#: swaps to a better 3-2-1 out on some seeds (sheet_bracket_inch.step).
BEST_STARTS = 8
MOST_LAYOUTS = 16
#: Of those, the best KICKED_LAYOUTS after their swaps take LAYOUT_KICKS kicks (:func:`_kicked`).
KICKED_LAYOUTS = 2
LAYOUT_KICKS = 10
#: A layout whose build names contacts (its hardware meets the part or another piece) is
#: tried again with them moved this share of the part's size off (:func:`_moved_off`), at
#: most REPAIRS times a round of BEST_STARTS layouts.
REPAIR_RTOL = 0.05
REPAIRS = 4
#: Locators of the 3-2-1: rests, sides, end.
RESTS, SIDES, ENDS = 3, 2, 1
#: Where no layout of the asked contacts closes, clamps are added up to this many contacts
#: (six locators and three clamps: one into each side of the corner, as a box needs).
MOST_CONTACTS = 9
#: Candidates facing each axis direction, at least, in the pool.
PER_FACE_WAY = 40
#: Candidates of each clamp in a start, at most (:func:`_thinned`).
CLAMP_POOL = 60
#: Contactable triangles drawn for the pool (with the plan's seed), besides PER_FACE_WAY
#: for each way (the hole layout draws more, layout.POOL: its Q hangs on the rests' reach).
POOL = 250
#: A rest face (:func:`rest_area`): triangles whose inward normal is within PLANE_DEG of
#: the plate's up, at heights within PLANE_RTOL of the part's size of each other (one
#: plane: a flat face, or coplanar ones such as a hat section's two flanges).
PLANE_DEG = 1.0
PLANE_RTOL = 1e-3
#: Poses whose rest faces are within this share of the largest of their tier tie; Q
#: orders them (a cube's six faces; a share, as an STL's facets round a face's area).
REST_AREA_RTOL = 0.01


@dataclass(frozen=True)
class BaseLayout:
    """A planned 3-2-1 fixture: its triangles (rests, sides, end, then clamps), their
    roles, the plate's up, the side and end directions, Q, whether its hardware builds
    (and what the build said when not), and the layouts tried."""

    triangles: np.ndarray  # (k,) int64
    roles: tuple[str, ...]
    up: tuple[float, float, float]
    side: tuple[float, float, float]
    end: tuple[float, float, float]
    quality: float
    built: bool
    build_said: str
    tried: tuple[dict, ...]


class _Start(NamedTuple):
    """A pose and corner's start (:func:`_starts`): its up, side and end directions, each
    contact's pool, the contacts and their Q."""

    up: np.ndarray
    side: np.ndarray
    end: np.ndarray
    slots: list
    contacts: list
    quality: float


def _corners(axes: np.ndarray):
    """(up, h1, h2) for the six ups along the datum ``axes`` (columns) and the 8 sides and
    ends across each (module doc)."""
    axes = datum_directions(axes)
    for up in axes:
        across = [a for a in axes if abs(a @ up) < 0.5]
        for h1 in across:
            for h2 in across:
                if abs(h1 @ h2) < 0.5:
                    yield up, h1, h2


def _start(slots, points: np.ndarray, radii: np.ndarray, up, h1) -> list[int] | None:
    """The rests spread widest across ``up``, the sides farthest apart across ``h1``, the
    end nearest the middle of its pool (module doc); None when a pool is too small."""
    rests, sides, ends = slots[0], slots[RESTS], slots[RESTS + SIDES]
    if len(rests) < RESTS or len(sides) < SIDES or not len(ends):
        return None
    chosen = widest_three(rests, points, up)
    if chosen is None:
        return None
    room = spaced(sides, points, chosen, radii)
    if len(room) < SIDES:
        return None
    flat = points[room] - np.outer(points[room] @ h1, h1)
    i = int(np.argmax(np.linalg.norm(flat - flat.mean(axis=0), axis=1)))
    j = int(np.argmax(np.linalg.norm(flat - flat[i], axis=1)))
    if i == j:
        return None
    chosen += [int(room[i]), int(room[j])]
    room = spaced(ends, points, chosen, radii)
    if not len(room):
        return None
    return chosen + [int(room[int(np.argmin(np.linalg.norm(points[room] - points[room].mean(axis=0), axis=1)))])]


def plan_base_layout(frame: tuple, wall: np.ndarray, allowed: np.ndarray,
                     radii: np.ndarray, seed: int, count: int, build, reach,
                     areas: np.ndarray | None = None,
                     axes: np.ndarray | None = None, least: float = 0.0,
                     clamps_on: np.ndarray | None = None) -> BaseLayout | None:
    """The best 3-2-1 layout that builds (module doc), else the best by Q; None when no
    pose has the faces for one.

    Parameters
    ----------
    frame : tuple
        The planning frame (centroids (f, 3), normals (f, 3), lam, reference (3,)), in the
        input's unit; ``wall`` (f, 6) float its wrenches.
    allowed : (f,) bool
        Triangles a pin may touch; ``radii`` (f,) float its radius there.
    seed : int
        Draws the pool.
    count : int
        Contacts: six locators and ``count - 6`` clamps.
    build : callable
        ``build(triangles, roles, up) -> (ok, said, named)``: whether the layout's
        fixture builds and loads standing on ``up``, what the build said, and the
        contacts (indices into ``triangles``) whose hardware its interferences name.
    reach : callable
        ``reach(triangles, up=None) -> (p,) bool``: the kit's pin fits there (the pool
        keeps those); with ``up``, its support stands clear on that pose's plate too.
    areas : (f,) float, optional
        The triangles' areas, for the poses' rest faces (module doc, step 4); without
        them the poses are ordered by Q alone.
    axes : (3, 3) float, optional
        The part's datum axes (columns; the part's ``datum_axes``): the poses' ups, sides
        and ends are along them. The world's axes without them.
    least : float
        A layout closes when its Q is above this (the plan's floor: below it a 3-2-1's Q
        is rounding, such as a side or end locator on a facet of a round end, not a
        fixture); one that does not is not built.
    clamps_on : (f,) bool, optional
        Triangles a clamp may touch, where they are more than ``allowed`` (the locators'
        datum planes): a clamp locates nothing, and its flat tip rests on a convex curve
        as well as on a plane. POOL of them, drawn with ``seed``, widen each clamp's
        candidates in a last swap of every layout (:func:`_clamps_widened`).
    """
    centroids, normals = frame[0], frame[1]
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=np.float64)
    pool = _pool(centroids, normals, allowed, seed, axes)
    pool = pool[reach(pool)]
    extra = np.zeros(0, np.int64)  # clamp candidates off the datum planes
    off_datum = None if clamps_on is None else clamps_on & ~allowed
    if off_datum is not None and np.any(off_datum):
        extra = drawn(off_datum, POOL, [seed, 654])
        extra = extra[reach(extra)]
    stands: dict = {}

    def stands_on(up) -> np.ndarray:  # (p,) bool: the pool's supports clear on up's plate
        key = tuple(up)
        if key not in stands:
            stands[key] = reach(pool, up)
        return stands[key]

    # each corner with the fewest clamps that close it (a box needs three, one into each
    # side of the corner; a pose whose faces give a clamp more room may close with fewer)
    of_corner: dict = {}
    for k in range(count, max(count, MOST_CONTACTS) + 1):
        unclosed = None if not of_corner else {c for c, s in of_corner.items() if not s.quality > least}
        if unclosed is not None and not unclosed:
            break
        for s in _starts(pool, centroids, normals, wall, radii, k - RESTS - SIDES - ENDS,
                         stands_on, axes, unclosed):
            of_corner[_corner_key(s)] = s
    starts = [of_corner[c] for c in map(_corner_key, _corners(axes)) if c in of_corner]
    if not starts:
        return None
    tier = _pose_tiers(centroids, normals, areas, [s.up for s in starts])
    # largest rest face first; then the highest start Q (compared after rounding to
    # EQUAL_Q_RTOL), ties in corner order
    starts.sort(key=lambda s: (tier[tuple(s.up)], -round(s.quality / EQUAL_Q_RTOL)
                               if s.quality > 0 else math.inf))
    tried, best = [], None
    for at in range(0, min(len(starts), MOST_LAYOUTS), BEST_STARTS):
        done = []
        for up, h1, h2, slots, cur, q in starts[at:at + BEST_STARTS]:
            better, q2 = add_and_swap(wall, pool, centroids, radii, cur, 0, SWAP_PASSES, slots=slots)
            if better is not None and q2 > q:
                cur, q = better, q2
            done.append((q, up, h1, h2, np.array(cur, dtype=np.int64), slots))
        done.sort(key=lambda d: -d[0])  # stable: ties keep the start order
        for i in range(min(KICKED_LAYOUTS, len(done))):
            q, up, h1, h2, tri, slots = done[i]
            if q > least:
                tri, q = _kicked(wall, pool, centroids, radii, tri, q, slots, [seed, 8191, at + i])
            done[i] = (q, up, h1, h2, tri, slots)
        if len(extra):
            for i, (q, up, h1, h2, tri, slots) in enumerate(done):
                if q > least:
                    tri, q = _clamps_widened(wall, extra, normals, centroids, radii, tri, q, slots,
                                             (up, h1, h2))
                done[i] = (q, up, h1, h2, tri, slots)
        done.sort(key=lambda d: -d[0])
        repairs = 0
        while done:
            q, up, h1, h2, tri, slots = done.pop(0)
            roles = ("locator",) * (RESTS + SIDES + ENDS) + ("clamp",) * (len(tri) - RESTS - SIDES - ENDS)
            ok, said, named = build(tri, roles, up) if q > least else (
                False, "no form closure" if not q > 0 else f"Q {q:.3g} is rounding, not a fixture", ())
            tried.append({"up": list(map(float, up)), "side": list(map(float, h1)),
                          "end": list(map(float, h2)), "quality": float(q), "builds": bool(ok),
                          "build": said})
            layout = BaseLayout(tri, roles, tuple(map(float, up)), tuple(map(float, h1)),
                                tuple(map(float, h2)), float(q), bool(ok), said, ())
            if best is None or ok or (not best.built and q > best.quality):
                best = layout
            if ok:
                break
            if named and repairs < REPAIRS:
                repairs += 1
                moved = _moved_off(wall, pool, centroids, radii, tri, slots, named)
                if moved is not None and moved[1] > least:  # in turn by Q, as the rest
                    at_q = next((k for k, d in enumerate(done) if d[0] < moved[1]), len(done))
                    done.insert(at_q, (moved[1], up, h1, h2, moved[0], moved[2]))
        if best.built:
            break
    return replace(best, tried=tuple(tried))


def _moved_off(wall, pool, points, radii, tri: np.ndarray, slots, named):
    """(contacts, Q, slots): the layout ``tri`` with its ``named`` contacts (indices) moved
    off where the kit's hardware met the part or another piece: each of them redrawn from
    its own candidates farther than REPAIR_RTOL of the pool's extent (the part's size, but
    for the rims no candidate reaches) from where it stood (those are left out of its
    candidates from then on), and the layout swapped again;
    None when a candidate list runs out. The layouts are optimised for Q and then built:
    on hat_bracket.step every layout of its best pose met the hardware on some seeds (a
    post and a tower overlapping, a hanger inside the part) and the plan stood on the
    next pose."""
    size = float(np.linalg.norm(np.ptp(points[pool], axis=0)))
    slots = list(slots)
    for i in named:
        far = np.linalg.norm(points[slots[i]] - points[tri[i]], axis=1) > REPAIR_RTOL * size
        slots[i] = slots[i][far]
    keep = [k for k in range(len(tri)) if k not in named]
    order = keep + list(named)
    got, q = add_and_swap(wall, pool, points, radii, [int(tri[k]) for k in keep], len(named),
                          SWAP_PASSES, slots=[slots[k] for k in order])
    if got is None:
        return None
    out = np.empty(len(tri), dtype=np.int64)
    out[order] = got
    return out, float(q), slots


def _kicked(wall, pool, points, radii, cur: np.ndarray, q: float, slots, seed):
    """(contacts, Q): iterated local search from the swapped layout ``cur`` (Q ``q``):
    LAYOUT_KICKS times, two contacts redrawn at random from their own pools, the layout
    swapped again over the pools thinned to CLAMP_POOL (:func:`_thinned`), and kept when
    its Q rises; then one more swap over the whole pools. A layout's swaps end on a local
    optimum that hangs on its start: plate_holes.step's 3-2-1 planned between 0.074 and
    0.152 over seeds 0-4."""
    rng = np.random.default_rng(seed)
    thin = [_thinned(x) for x in slots]
    best = [int(t) for t in cur]
    for _ in range(LAYOUT_KICKS):
        trial = list(best)
        for i in rng.choice(len(trial), 2, replace=False):
            room = spaced(slots[i], points, trial[:i] + trial[i + 1:], radii)
            if len(room):
                trial[i] = int(room[rng.integers(len(room))])
        got, q2 = add_and_swap(wall, pool, points, radii, trial, 0, SWAP_PASSES, slots=thin)
        if got is not None and q2 > q + EQUAL_Q_RTOL * abs(q):
            best, q = [int(t) for t in got], q2
    got, q2 = add_and_swap(wall, pool, points, radii, best, 0, SWAP_PASSES, slots=slots)
    if got is not None and q2 > q + EQUAL_Q_RTOL * abs(q):
        best, q = [int(t) for t in got], q2
    return np.array(best, dtype=np.int64), float(q)


def rest_area(centroids: np.ndarray, normals: np.ndarray, areas: np.ndarray, up) -> float:
    """The area of the part's largest plane facing the plate of ``up``: of the triangles
    whose inward normal is within PLANE_DEG of ``up``, those at one height (runs of heights
    no more than PLANE_RTOL of the part's size apart)."""
    facing = np.flatnonzero(normals @ np.asarray(up, float) >= math.cos(math.radians(PLANE_DEG)))
    if not len(facing):
        return 0.0
    height = centroids[facing] @ np.asarray(up, float)
    order = np.argsort(height, kind="stable")
    size = float(np.linalg.norm(np.ptp(centroids, axis=0)))
    starts = np.concatenate([[0], np.flatnonzero(np.diff(height[order]) > PLANE_RTOL * size) + 1])
    return float(np.add.reduceat(areas[facing][order], starts).max())


def larger_rest(centroids: np.ndarray, normals: np.ndarray, areas: np.ndarray, up, than) -> bool:
    """Does the plate of ``up`` take a larger rest face (:func:`rest_area`) than that of
    ``than``, by more than REST_AREA_RTOL? (A 3-2-1 ranks its poses so, step 4.)"""
    return rest_area(centroids, normals, areas, up) > (
        1.0 + REST_AREA_RTOL) * rest_area(centroids, normals, areas, than)


def _pose_tiers(centroids, normals, areas, ups) -> dict:
    """{up: tier}: the poses ``ups`` ranked by their rest faces (:func:`rest_area`),
    largest first; a pose within REST_AREA_RTOL of its tier's largest joins that tier.
    Every pose is tier 0 without ``areas``."""
    keys = list(dict.fromkeys(tuple(u) for u in ups))
    if areas is None:
        return {k: 0 for k in keys}
    rest = {k: rest_area(centroids, normals, areas, k) for k in keys}
    tiers, top, t = {}, None, -1
    for k in sorted(keys, key=lambda k: -rest[k]):  # stable: ties keep the corner order
        if top is None or rest[k] < (1.0 - REST_AREA_RTOL) * top:
            top, t = rest[k], t + 1
        tiers[k] = t
    return tiers


def _pool(centroids: np.ndarray, normals: np.ndarray, allowed: np.ndarray, seed: int,
          axes: np.ndarray) -> np.ndarray:
    """(p,) sorted triangles: POOL of the allowed ones drawn with ``seed``, and
    PER_FACE_WAY of those facing each of the six directions of the datum ``axes`` (within
    REST_DEG) spread farthest apart (:func:`~fixverify.planning.pins.spread`), so that a
    small face (an extrusion's end, 0.5 % of its triangles) has candidates too, its
    extremes among them."""
    where = np.flatnonzero(allowed)
    picks = [drawn(allowed, POOL, [seed, 321])]
    cos_rest = math.cos(math.radians(REST_DEG))
    for k in range(3):
        for s in (1.0, -1.0):
            way = where[s * (normals[where] @ axes[:, k]) >= cos_rest]
            picks.append(spread(way, centroids, PER_FACE_WAY))
    return np.unique(np.concatenate(picks)).astype(np.int64)


def _thinned(cands: np.ndarray) -> np.ndarray:
    """At most CLAMP_POOL of a clamp's candidates, evenly through the (sorted) pool, for
    the starts' clamps (a set of 8 or 9 contacts costs an LP a candidate, and 48 corners
    start); the swaps take the whole pool."""
    if len(cands) <= CLAMP_POOL:
        return cands
    return cands[np.round(np.linspace(0, len(cands) - 1, CLAMP_POOL)).astype(np.int64)]


def _clamp_slots(pool, along, clamps: int) -> list:
    """Each clamp's candidates of the ``pool`` for a corner, ``along`` its ways (up, h1, h2:
    the pool's normals dotted with each): one against each of the three ways where there
    are three clamps, with two one against ``up`` and one across it, the rest against any
    of them."""
    back = [pool[a < -1e-6] for a in along]  # against up, h1, h2
    against = pool[(along[0] < -1e-6) | (along[1] < -1e-6) | (along[2] < -1e-6)]
    ways = back if clamps >= 3 else [back[0], np.union1d(back[1], back[2])] if clamps == 2 else []
    return ways + [against] * (clamps - len(ways))


def _clamps_widened(wall, extra, normals, points, radii, tri: np.ndarray, q: float, slots,
                    corner):
    """(contacts, Q): the layout ``tri`` (Q ``q``) swapped once more, each clamp's
    candidates widened by those of ``extra`` that push its way (:func:`_clamp_slots`),
    kept when Q rises. On bearing_block_colour.step the STL's layout moved onto the STEP
    had Q 0.173 where the STEP's own, whose clamps stood on planes only, had 0.126: the
    STL's clamp stood on the boss. (A pool of the wider candidates from the start raised
    7 corpus plans and lowered 12.)"""
    locators = RESTS + SIDES + ENDS
    more = _clamp_slots(extra, [normals[extra] @ d for d in corner], len(tri) - locators)
    wide = list(slots[:locators]) + [np.union1d(a, b) for a, b in zip(slots[locators:], more)]
    got, q2 = add_and_swap(wall, extra, points, radii, tri, 0, SWAP_PASSES, slots=wide)
    if got is not None and q2 > q + EQUAL_Q_RTOL * abs(q):
        return np.array(got, dtype=np.int64), float(q2)
    return tri, q


def _corner_key(corner) -> tuple:
    """A pose and corner (up, side, end: a :class:`_Start` or :func:`_corners`'s triple) as
    a dict key."""
    return tuple(tuple(float(x) for x in d) for d in corner[:3])


def _starts(pool, centroids, normals, wall, radii, clamps: int, stands_on,
            axes: np.ndarray, only=None) -> list[_Start]:
    """For every pose and corner along the datum ``axes`` with the faces for a 3-2-1
    (:func:`_corners`), in their order (``only``: those of these keys, :func:`_corner_key`):
    its start and the clamps added (module doc). A locator goes only where its support
    stands clear of the part on the pose's plate (``stands_on(up)``: a mask of the pool)."""
    cos_rest = math.cos(math.radians(REST_DEG))
    n = normals[pool]
    starts = []
    for up, h1, h2 in _corners(axes):
        if only is not None and _corner_key((up, h1, h2)) not in only:
            continue
        along = [n @ up, n @ h1, n @ h2]
        off = (along[0] >= -1e-9) & stands_on(up)  # off its way out, supported
        rest, side, end = (pool[(a >= cos_rest) & off] for a in along)
        slots = [rest] * RESTS + [side] * SIDES + [end] * ENDS + _clamp_slots(pool, along, clamps)
        if any(not len(x) for x in slots):
            continue
        six = _start(slots, centroids, radii, up, h1)
        if six is None:
            continue
        thin = slots[:RESTS + SIDES + ENDS] + [_thinned(x) for x in slots[RESTS + SIDES + ENDS:]]
        cur, q = add_and_swap(wall, pool, centroids, radii, six, clamps, 0, slots=thin)
        if cur is not None:  # (the swaps then draw each clamp from its whole pool)
            starts.append(_Start(up, h1, h2, slots, cur, q))
    return starts
