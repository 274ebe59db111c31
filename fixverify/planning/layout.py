"""The face-and-holes layouts: a round pin and a diamond pin in two of the part's holes (or
a round pin in one and stops on the profile), and face contacts where they raise Q most.

Most machined parts are located in real fixtures on a face and two holes: rests on the
face, a round pin in one hole, a diamond pin in the other, a clamp. A part that is close
to a body of revolution (a flange, a hub) has no face fixture at all: only its holes break
the symmetry. Here the planner builds that fixture:

1. **Pairs of holes** (:func:`hole_pairs`): every two holes of the part
   (:func:`fixverify.geometry.holes.find_holes`) whose axes are parallel, entered from
   the same side (both pins stand on one base; a through hole may be entered from either
   end), a round pin in one, a diamond pin in the other locating across the line between
   them (:func:`fixverify.geometry.holes.hole_pin`, the default fit and engagement).
   Farthest apart first (the diamond pin holds the turn about the round pin with that
   lever), then the round pin in the larger hole, then by the holes' order; the first
   HOLE_PAIRS are tried. A pair whose pin cannot be built (its body runs into the part
   beside its hole: the verifier's own test, :func:`fixverify.planning.pins.hole_pin_fault`)
   is passed over, and the pairs tried say why.
2. **Face contacts** (:func:`add_and_swap`): the pins' six wall contacts are kept, and
   three rests (inward normals within REST_DEG of the pins' way into their holes: they
   push the part onto the pins' base) and a clamp (pushing back) are added one at a time
   where they raise the Q of the whole set most, from a pool of POOL contactable
   triangles drawn with the plan's seed (those where the kit's pin keeps its clearance
   from the part, as ``fixverify build`` checks it) (each at its barycentre, with the
   plan's pin; two face pins keep their radii apart and a face pin keeps its radius clear
   of a pin's hole; a rest, whose post stands on the pins' base beside a pin's, keeps
   twice the larger pin's radius and the kit's ``clearance`` from that pin's axis: posts
   side by side are thinned to share the room, down to their pin's radius, as ``fixverify
   build`` makes them); then each is swapped for its pool's best while a swap raises Q,
   at most SWAP_PASSES passes. That is the classic layout: the rests hold the axis's tilt, the
   clamp holds the part down, and the part lifts off its rests and pins along the pins'
   axis once the clamp retracts (``fixverify build``). Where no pair of holes has such
   faces, four face contacts go wherever Q likes.
3. **The best pair** by Q (ties to the earlier pair) is the layout.
4. **One hole and profile stops.** A part with no two holes that pair (a cam, a lever, a
   gear blank: one bore) is held the way a toolmaker holds it: a round pin in the bore,
   the three rests and the clamp of step 2, and STOPS face contacts on its profile
   (inward normals within REST_DEG of square to the pin's axis) that stop its turn about
   the pin and stand in no way along it, so the part still lifts off its rests and pin.
   Each hole's ways in are tried, the larger hole first (HOLE_PAIRS of them); the stops
   are added where they raise Q most, then swapped as in step 2.

Q is the same wrench-space Q as any plan's (the ten contacts' positive hull), so a layout
plan and a face plan compare directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.holes import Hole, HolePin, default_across, hole_pin, seated
from ..geometry.mesh import Part
from ..geometry.wrench import contact_wrenches, qualities_of_sets, quality_of_wrenches
from ..tolerances import EQUAL_Q_RTOL
from .pins import drawn, hole_pin_fault, spaced

__all__ = ["FACE_CONTACTS", "HOLE_PAIRS", "HoleLayout", "add_and_swap", "hole_pairs",
           "plan_hole_layout", "widest_three"]

#: Pairs of holes tried (the farthest apart first).
HOLE_PAIRS = 4
#: Contacts on the faces beside the two pins: RESTS pushing the part along the pins' way
#: into their holes and CLAMPS pushing it back (the classic layout, which a base plate
#: holds and the part lifts off), or, where no pair of holes allows that, FACE_CONTACTS
#: anywhere Q likes.
RESTS, CLAMPS = 3, 1
FACE_CONTACTS = RESTS + CLAMPS
#: A rest's (a clamp's) inward normal within this angle of the pins' way in (out); a
#: profile stop's within it of square to that way.
REST_DEG = 10.0
#: Profile stops of the one-hole layout (step 4): two, so that the part's turn about its
#: pin is stopped both ways.
STOPS = 2
#: Candidate triangles for the face contacts (drawn with the plan's seed). At 250 the
#: layout's Q hung on the draw: flange.step 0.125-0.171 over seeds 0-3 and plate_holes.step
#: 0.139-0.161; at 500, 0.171-0.182 and 0.153-0.166, for about 2 s more a plan (at 1000,
#: 0.169-0.180 and 0.154-0.167 for 4 s more).
POOL = 500
#: Passes of swaps over the face contacts, at most.
SWAP_PASSES = 10
#: Two hole axes are parallel within this angle (degrees): both pins stand on one base.
PARALLEL_DEG = 1.0


@dataclass(frozen=True)
class HoleLayout:
    """A planned face-and-holes fixture: the pins (round, diamond; or the round pin alone,
    module doc step 4), the face contacts' triangles, Q of the whole set, and the pairs
    (or single holes) tried with their Q."""

    pins: tuple[HolePin, ...]
    faces: np.ndarray  # (m,) int64 triangles
    quality: float
    tried: tuple[dict, ...]
    classic: bool = True  # three rests and a clamp (else the face contacts Q chose freely)


def _ends(h: Hole) -> list[Hole]:
    """The ways a pin can enter ``h``: from its entry, and, through, from its other end."""
    if not h.through:
        return [h]
    a = np.asarray(h.direction)
    other = tuple(float(x) + 0.0 for x in np.asarray(h.entry) + a * h.depth)
    return [h, Hole(other, tuple(float(-x) + 0.0 for x in a), h.radius, h.depth, True,
                    h.triangles, h.faces, h.source, h.residual)]


def hole_pairs(holes: list[Hole]) -> list[tuple[Hole, Hole]]:
    """(round pin's hole, diamond pin's hole), entered the same way, ranked (module doc)."""
    cos_tol = math.cos(math.radians(PARALLEL_DEG))
    ranked = []
    for i, a in enumerate(holes):
        for j, b in enumerate(holes):
            if i == j:
                continue
            for ea in _ends(a):
                match = [eb for eb in _ends(b) if np.dot(ea.direction, eb.direction) >= cos_tol]
                if match:
                    eb = match[0]
                    d = np.asarray(eb.entry) - np.asarray(ea.entry)
                    d -= (d @ np.asarray(ea.direction)) * np.asarray(ea.direction)
                    ranked.append((-round(float(np.linalg.norm(d)), 9), -a.radius, i, j, ea, eb))
                    break  # one way in per pair: the first that both holes allow
    ranked.sort(key=lambda x: x[:4])
    return [(ea, eb) for *_, ea, eb in ranked]


def _pins(part: Part, round_hole: Hole, diamond_hole: Hole) -> tuple[HolePin, HolePin]:
    toward = np.asarray(diamond_hole.entry) - np.asarray(round_hole.entry)
    return (seated(part, hole_pin(round_hole, "round", "P1")),
            hole_pin(diamond_hole, "diamond", "P2",
                     across=default_across(diamond_hole.direction, toward)))


def _clear_of_pins(points: np.ndarray, radii: np.ndarray, pins, scale: float,
                   rest: np.ndarray | None = None, clearance: float = 0.0) -> np.ndarray:
    """(f,) bool: each face contact keeps its pin's radius clear of every pin's hole (its
    distance from the hole's axis at least the hole's radius plus its own pin's); a rest
    (``rest``: (f,) bool), whose post stands beside the pin's own, at least twice the
    larger pin's radius and ``clearance`` (the two posts thinned to share the gap, each no
    thinner than its pin: ``hardware._thin_posts``), where ``clearance`` is positive."""
    ok = np.ones(len(points), bool)
    for p in pins:
        a = np.asarray(p.hole.direction)
        rel = points - np.asarray(p.hole.entry) / scale
        d = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1)
        least = p.hole.radius / scale + radii
        if rest is not None and clearance > 0:
            posts = 2.0 * (np.maximum(p.pin_radius / scale, radii) + clearance)
            least = np.where(rest, np.maximum(least, posts), least)
        ok &= d >= least
    return ok


def _spread(rests: np.ndarray, clamps: np.ndarray, points: np.ndarray, radii: np.ndarray,
            axis) -> list[int] | None:
    """A start for the classic layout's swaps: three rests spread widest across the pins'
    axis (the first farthest from the rests' middle, the second farthest from it, the
    third making the largest triangle) and the clamp nearest the middle of their triangle;
    None when a pool has too few places. (A greedy start from no contacts adds the rests
    while the set has no closure yet, guided by nothing, and the swaps then keep two rests
    side by side: a quarter of the Q of a spread layout on the corpus plate.)"""
    if len(rests) < RESTS or len(clamps) < CLAMPS:
        return None
    chosen = widest_three(rests, points, axis)
    if chosen is None:
        return None
    a = np.asarray(axis, dtype=np.float64)
    centre = (points[chosen] - np.outer(points[chosen] @ a, a)).mean(axis=0)
    room = spaced(clamps, points, chosen, radii)
    if not len(room):
        return None
    cflat = points[room] - np.outer(points[room] @ a, a)
    return chosen + [int(room[int(np.argmin(np.linalg.norm(cflat - centre, axis=1)))])]


def widest_three(cands: np.ndarray, points: np.ndarray, axis) -> list[int] | None:
    """Three of ``cands`` spread widest across ``axis``: the first farthest from their
    middle, the second farthest from it, the third making the largest triangle (seen
    along ``axis``); None when fewer than three distinct places."""
    if len(cands) < 3:
        return None
    a = np.asarray(axis, dtype=np.float64)
    flat = points[cands] - np.outer(points[cands] @ a, a)  # across the axis
    mid = flat.mean(axis=0)
    i = int(np.argmax(np.linalg.norm(flat - mid, axis=1)))
    j = int(np.argmax(np.linalg.norm(flat - flat[i], axis=1)))
    k = int(np.argmax(np.linalg.norm(np.cross(flat[j] - flat[i], flat - flat[i]), axis=1)))
    chosen = [int(cands[i]), int(cands[j]), int(cands[k])]
    return chosen if len(set(chosen)) == 3 else None


def add_and_swap(wall: np.ndarray, pool: np.ndarray, points: np.ndarray, radii: np.ndarray,
                 cur, extra: int, passes: int, fixed: np.ndarray | None = None, slots=None):
    """(contacts, Q): ``extra`` contacts added to ``cur`` one at a time, each where it
    raises Q most (Q of the ``fixed`` wrenches (m, 6) and the contacts' ``wall`` rows),
    then each contact swapped for the pool's best while a swap raises Q, at most
    ``passes`` passes; every pin keeps ``radii`` apart (:func:`spaced`). Contact i comes
    from ``slots[i]`` when given (one pool for each contact of ``cur`` and each added),
    else from ``pool``. Q compared after rounding to EQUAL_Q_RTOL, ties to the pool's
    order. None for the contacts when a pool has no room for the next one (how many there
    were is ``len(cur)``)."""
    fixed = np.zeros((0, 6)) if fixed is None else fixed
    slots = [pool] * (len(cur) + extra) if slots is None else list(slots)

    def pool_of(i: int) -> np.ndarray:
        return slots[i]

    def best(base, cand):
        head = np.vstack([fixed, wall[base]])
        q = qualities_of_sets(np.concatenate(
            [np.broadcast_to(head, (len(cand),) + head.shape), wall[cand][:, None, :]], axis=1))
        scale = max(1e-300, float(np.max(np.abs(q))))
        k = int(np.argmax(np.round(q / (scale * EQUAL_Q_RTOL))))
        return int(cand[k]), float(q[k])

    cur = [int(t) for t in cur]
    for _ in range(extra):
        cand = spaced(pool_of(len(cur)), points, cur, radii)
        if not len(cand):
            return None, len(cur)
        cur.append(best(cur, cand)[0])
    q_cur = quality_of_wrenches(np.vstack([fixed, wall[cur]]))
    for _ in range(passes):
        changed = False
        for i in range(len(cur)):
            others = cur[:i] + cur[i + 1:]
            cand = spaced(pool_of(i), points, others, radii)
            if not len(cand):
                continue
            t, q = best(others, cand)
            if q > q_cur + EQUAL_Q_RTOL * abs(q_cur):
                cur[i], q_cur, changed = t, q, True
        if not changed:
            break
    return cur, q_cur


def plan_hole_layout(part, holes: list[Hole], frame: tuple, wall: np.ndarray,
                     allowed: np.ndarray, radii: np.ndarray, seed: int,
                     reach=None, clearance: float = 0.0) -> HoleLayout | None:
    """The best face-and-two-holes layout (module doc), else the best of one hole and
    profile stops (step 4); None when neither holds the part.

    Parameters
    ----------
    part : Part
    holes : list of Hole
        The part's holes (:func:`fixverify.geometry.holes.find_holes`).
    frame : tuple
        The planning frame (centroids (f, 3), normals (f, 3), lam, reference (3,)), in the
        input's unit (:meth:`Part.planning_frame`); ``wall`` (f, 6) float its wrenches.
    allowed : (f,) bool
        Triangles a face pin may touch; ``radii`` (f,) float its radius there (the
        input's unit).
    seed : int
        Draws the pool.
    reach : callable, optional
        ``reach(triangles) -> (p,) bool``: where the kit's pin keeps its clearance from
        the part (:func:`fixverify.planning.hardware.pins_clear`); the pool keeps those.
    clearance : float
        The kit's clearance (the input's unit): a rest's post and a pin's stand side by
        side on the base, and a rest keeps twice the larger pin's radius and this from
        each pin's axis (:func:`_clear_of_pins`); none without it.
    """
    centroids, _, lam, reference = frame
    scale = part.scale if part.unit_vertices is not None else 1.0
    pool_all = drawn(allowed, POOL, [seed, 22])
    if reach is not None:
        pool_all = pool_all[reach(pool_all)]
    normals = frame[1]
    cos_rest = math.cos(math.radians(REST_DEG))
    tried, best = [], None

    def face_contacts(pins, way, stops: int):
        """(face contacts or None, Q) beside ``pins`` entered along ``way``: the classic
        rests and clamp (and ``stops`` profile stops), or (way None) wherever Q likes."""
        pts = np.vstack([p.contacts()[0] for p in pins]) / scale
        nrm = np.vstack([p.contacts()[1] for p in pins])
        fixed = contact_wrenches(pts, nrm, lam, reference)
        rest = normals[pool_all] @ np.asarray(pins[0].hole.direction) >= cos_rest
        pool = pool_all[_clear_of_pins(centroids[pool_all], radii[pool_all], pins, scale, rest,
                                       clearance)]
        if way is None:
            return add_and_swap(wall, pool, centroids, radii, [], FACE_CONTACTS, SWAP_PASSES, fixed)
        along = normals[pool] @ np.asarray(way)
        slots = [pool[along >= cos_rest]] * RESTS + [pool[along <= -cos_rest]] * CLAMPS
        slots += [pool[np.abs(along) <= math.sin(math.radians(REST_DEG))]] * stops
        start = _spread(slots[0], slots[RESTS], centroids, radii, way)
        if start is None:
            return None, 0
        return add_and_swap(wall, pool, centroids, radii, start, stops, SWAP_PASSES, fixed, slots)

    faults: dict = {}

    def fault(pins) -> str | None:
        """Why one of ``pins`` cannot be built (the verifier's own test,
        :func:`fixverify.planning.pins.hole_pin_fault`), or None; once a hole and pin."""
        for p in pins:
            key = (p.hole, p.pin_radius, p.engaged)
            if key not in faults:
                faults[key] = hole_pin_fault(part, p)
            if faults[key] is not None:
                return f"{p.name}: {faults[key]}"
        return None

    def attempt(pins, way, stops: int, classic: bool):
        """The face contacts of ``pins`` (None when a pin cannot be built: a plan must pass
        its own buildable check) and their Q; each pairing tried is recorded."""
        entry = {"round": list(pins[0].hole.entry),
                 "diamond": list(pins[1].hole.entry) if len(pins) > 1 else None,
                 "classic": classic, "quality": None}
        tried.append(entry)
        why = fault(pins)
        if why is not None:
            entry["fault"] = why
            return None, 0.0
        faces, q = face_contacts(pins, way, stops)
        if faces is not None:
            entry["quality"] = float(q)
        return faces, q

    for classic in (True, False):  # three rests and a clamp; else wherever Q likes
        for round_hole, diamond_hole in hole_pairs(holes)[:HOLE_PAIRS]:
            pins = _pins(part, round_hole, diamond_hole)
            faces, q = attempt(pins, round_hole.direction if classic else None, 0, classic)
            if faces is not None and q > 0 and (best is None or q > best[2]):
                best = (pins, np.array(faces, dtype=np.int64), float(q), classic)
        if best is not None:
            break
    if best is None:  # one hole: its round pin and stops on the profile (module doc, step 4)
        for hole in [e for h in holes for e in _ends(h)][:HOLE_PAIRS]:
            pins = (seated(part, hole_pin(hole, "round", "P1")),)
            faces, q = attempt(pins, hole.direction, STOPS, True)
            if faces is not None and q > 0 and (best is None or q > best[2]):
                best = (pins, np.array(faces, dtype=np.int64), float(q), True)
    if best is None:
        return None
    return HoleLayout(best[0], best[1], best[2], tuple(tried), best[3])
