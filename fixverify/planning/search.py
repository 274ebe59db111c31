"""The search for seven contacts (paper Steps 1-6) and the Plan it produces.

Two modes:

* ``"paper"``: exactly the paper. The surface sequence is the ``farthest`` order (U first,
  ties by V: the order that reproduces the paper's results). The first seven samples form
  the initial set; each next sample replaces the contact whose wrench direction is closest to
  its own (eq. 1) when the quality does not drop (configurable: ``accept="strict"``).
* ``"refined"`` (the default, ours): the same budget over the ``fps`` order (farthest-point
  sampling, a pruned search hundreds of times cheaper), but each sample is tried
  in place of *every* contact and the best swap is kept if the quality does not drop; once
  the sweep ends, a 1-swap local search over all triangles (every contact against every
  triangle, accepting strict improvements, repeated until a full pass changes nothing)
  takes the set to a local optimum. Each pass costs about F x 250 flops, a few ms. Then an
  iterated local search: ``kicks`` times, two random contacts are moved to random triangles
  (keeping form closure, seeded) and the set is refined again; the result is kept when Q
  rises. Deterministic for a seed.

The evaluation of a candidate uses the factorisation of the current set: replacing one
wrench is a rank-one change of the 7 x 7 barycentric system, so all seven swaps of a sample
cost ~250 flops (:func:`fixverify.wrench._swap_qualities`). The factorisation is redone
from scratch after every accepted change, so no rounding accumulates.
"""

from __future__ import annotations

import enum
import math
import time
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Callable

import numba
import numpy as np

from ..errors import OptionError
from ..geometry.mesh import Part, load_part, smooth_components
from ..geometry.sampling import SharedSequence
from ..geometry.wrench import (
    _gram_rows,
    _interior_quality,
    _nearest_facet,
    _objective7_s,
    _quality7,
    _simplex_state,
    _swap_qualities,
    assess,
    contact_wrenches,
    quality,
    quality_of_wrenches,
)
from ..tolerances import (
    FREE_MOTION_RTOL,
    SMOOTH_Q_SHARE,
    THIN_PLATE_Q,
    THIN_PLATE_RATIO,
    TIE_Q_FLOOR,
    TIE_Q_RTOL,
)
from .joint import JOINT_STEPS, JointSteps
from .options import MODES, ContactOptions, PlanOptions
from .pins import (
    PIN_RADIUS_FLOOR,
    PIN_RADIUS_FRACTION,
    ApproachTest,
    Contactable,
    allowed_mask,
    body_margin,
    contactable,
    default_pin_radius,
    flat_discs,
)

if TYPE_CHECKING:
    from .hardware import Catalogue

__all__ = ["MODES", "Contact", "Plan", "PlanOptions", "SearchOutcome", "SearchProblem",
           "SearchState", "SearchStats", "StopReason", "plan", "resolve_lam"]

#: Visits handed to the compiled sweep at a time: ~10-30 ms of work, the granularity of
#: the progress bar, the time budget and Ctrl-C.
CHUNK = 512

#: Refinement accepts a swap only when it raises Q by more than this fraction of the
#: current Q, measured at each swap, so that rounding-level "gains" cannot cycle or steer
#: the search (a fraction of the Q a pass began with let a pass that starts from a kicked
#: set at Q ~ 1e-18 take 1-ulp "gains" at Q = 0.08; then a re-export that rounds
#: differently walked another way).
REFINE_MIN_GAIN = TIE_Q_RTOL
REFINE_MAX_PASSES = 200
#: A refinement pass that leaves the set without form closure and gains less than this
#: fraction of the wrench scale (``big``: distances to the hull are at most it) ends the
#: refinement: no progress is being made (see _refine).
STALL_GAIN = 1e-3
#: Kicks from a set without form closure end after this many in a row gain nothing: on
#: the flange of the corpus (its normals nearly all meet the axis) 60 such kicks took 180 s
#: and none gained; from a form-closure set every kick is made (they are how Q climbs).
OPEN_KICK_PATIENCE = 3
#: The slide starts from the search's set and from the best sets of other assignments of
#: contacts to planes met by the kicks, this many in all. With three, seeds 0-9 of
#: angle_plate_inch.step ended up to 2.40 % below the best and the cube's 0.17 %; with five,
#: 0.35 % and 0.00 % (scripts/twins.py), and the default cube plan still takes 0.44 of the
#: plain sampler's time (scripts/bench.py). Eight did no better than five.
SLIDE_STARTS = 5

#: Default bound on the sampling work, in BFS node visits (visits x triangles): one BFS a
#: visit costs ~4 ns a triangle while the mesh's arrays fit in cache, so 2.5e9 is ~15 s.
#: Every mesh up to 50,000 triangles is still visited whole. Beyond LARGE_MESH triangles a
#: BFS misses the cache at every step (~10x the cost, measured on 1-2M triangles), so the
#: budget is ten times smaller there: a 1,000,000-triangle scan gets 250 visits, then (in
#: the refined mode) 1-swap passes over all of its triangles. A count, not a time, so the
#: plan stays deterministic. ``max_visits`` overrides it. It applies to the exact orders
#: (farthest, literal) only: the fps order's pruned search visits a 1M-triangle mesh whole
#: in seconds.
VISIT_WORK_BUDGET = 2.5e9
LARGE_MESH = 200_000

#: Refined mode, after the 1-swap optimum: this many kicks (two contacts moved to random
#: triangles that keep form closure, then 1-swap refinement; kept only when Q rises).
#: Measured at lam = 100, 10 seeds, fps sampling (scripts: see options.DEFAULT_SAMPLING): cube
#: 0.3296 (30 kicks, 0.9 s), 0.3304 (60, 2.2 s), 0.3308 (100, 2.8 s); sausage 0.3068,
#: 0.3086, 0.3105. 60 matches the literal order with 30 kicks (cube 0.3304 in 3.4 s,
#: sausage 0.2992 in 2.8 s) in less time. Each kick costs a few passes over all
#: triangles, hence fewer on huge meshes.
DEFAULT_KICKS = 60
DEFAULT_KICKS_LARGE = 5
#: A joint ascent (_joint_ascent) takes at most this many steps; on the sausage's seeds
#: 0-9 it took at most 7.
JOINT_MAX_STEPS = 50
#: A kick whose refined set has a contact on a curved face and comes within this fraction
#: of the current Q takes joint steps too: a curved part's kicks end at ties as the search
#: does, and are compared after their joint steps. On the sausage's seeds 0-9 (with the
#: joint steps after the kicks): none, 0.0961-0.0974 (1.41 %) in 1.7 s a plan; 0.95,
#: 0.0964-0.0980; 0.9, 0.0972-0.0981 (0.92 %) in 2.0 s; every kick, 0.0974-0.0981 in 6.8 s.
JOINT_KICK_SCREEN = 0.9

class StopReason(enum.Enum):
    """Why the search ended; each value carries its message."""

    ALL_VISITED = "every triangle was visited"
    MAX_VISITS = "the maximum number of visits was reached"
    WORK_CAP = "the default visit cap for large meshes was reached (see VISIT_WORK_BUDGET); pass max_visits to visit more"
    PATIENCE = "no improvement within the patience window"
    TARGET = "the target quality was reached"
    TIME_BUDGET = "the time budget ran out; this is the best plan so far"
    INTERRUPTED = "interrupted (Ctrl-C); this is the best plan so far"

    @property
    def message(self) -> str:
        return self.value


@dataclass(frozen=True)
class Contact:
    """One frictionless contact: a triangle's barycentre and its unit inward normal (the
    CAD surface's exact normal on an analytic face of a STEP part)."""

    triangle: int
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    face: int | None = None  # CAD face index (STEP input)
    surface: str | None = None  # its type: plane, cylinder, cone, sphere, torus, other
    hole: str | None = None  # the pin in a hole it is a wall contact of (pins["hole_pins"])


@dataclass(frozen=True)
class SearchStats:
    mode: str
    seed: int
    visits: int
    changes: int
    visits_to_90pct: int | None
    quality_at_10pct: float | None
    seconds: float
    stop: StopReason
    accept: str = "equal"
    sequence: str = "surface"
    sampling: str = "farthest"
    refine_passes: int = 0
    refine_changes: int = 0
    quality_after_sweep: float | None = None
    kicks: int = 0
    kicks_kept: int = 0
    stalled: bool = False  # refinement or kicks ended: no progress toward form closure
    joint_steps: int = 0  # joint steps taken on curved faces (planning.joint)
    slide_steps: int = 0  # steps the slide took (0: the contacts are barycentres)
    slid: int = 0  # contacts on flat faces, free to slide
    quality_before_slide: float | None = None
    #: contacts (indices) the slide held where they started: slid, the verifier's
    #: collision model objected to their pins (plan(..., layout_check=...))
    slide_held: tuple[int, ...] = ()

    @property
    def complete(self) -> bool:
        """False when the search was cut short by time or Ctrl-C (best plan so far)."""
        return self.stop not in (StopReason.TIME_BUDGET, StopReason.INTERRUPTED)


@dataclass(frozen=True)
class Plan:
    """Seven (or more) contacts, their quality, and how the search went."""

    mesh: dict
    lam: float
    lam_option: str
    rho: float
    reference_point: tuple[float, float, float]
    quality: float
    quality_capped: float
    form_closure: bool
    contacts: tuple[Contact, ...]
    search: SearchStats
    trace_visit: np.ndarray = field(repr=False)  # (m,) int, visits where Q changed
    trace_quality: np.ndarray = field(repr=False)  # (m,) float, Q from that visit on
    #: the locator pins: pin_radius (m), contactable_share of the surface, radii_tried ...
    pins: dict = field(default_factory=dict)
    #: what was optimised (fixverify.planning.objective) and the accuracy before and after
    objective: dict = field(default_factory=lambda: {"objective": "quality"})

    @property
    def points(self) -> np.ndarray:
        """(k, 3) float contact points (k = 7 unless planned with more)."""
        return np.array([c.point for c in self.contacts], dtype=np.float64)

    @property
    def normals(self) -> np.ndarray:
        """(k, 3) float unit inward normals."""
        return np.array([c.normal for c in self.contacts], dtype=np.float64)

    @property
    def pin_radii(self) -> np.ndarray:
        """(k,) float pin radius of each contact, metres (0: point contacts): the plan's one
        radius, or each contact's own where the plan mixes them (``pins["contact_radii"]``)."""
        own = (self.pins or {}).get("contact_radii")
        if own is not None and len(own) == len(self.contacts):
            return np.asarray(own, dtype=np.float64)
        return np.full(len(self.contacts), float((self.pins or {}).get("pin_radius", 0.0) or 0.0))

    @property
    def contact_names(self) -> list[str]:
        """c1, c2, ... for contacts on faces, P1.1 .. P1.4 for a pin P1's wall contacts: the
        names a fixture file written from the plan, the pictures and the report use."""
        names, faces, seen = [], 0, {}
        for c in self.contacts:
            if c.hole is None:
                faces += 1
                names.append(f"c{faces}")
            else:
                seen[c.hole] = seen.get(c.hole, 0) + 1
                names.append(f"{c.hole}.{seen[c.hole]}")
        return names

    @cached_property
    def hole_of(self) -> tuple:
        """Per contact, the pin in a hole it is a wall contact of (a
        :class:`~fixverify.geometry.holes.HolePin`, from ``pins["hole_pins"]``), or None;
        empty when the plan has no pin in a hole."""
        from ..geometry.holes import HolePin

        rows = (self.pins or {}).get("hole_pins") or []
        if not rows:
            return ()
        by_name = {r["name"]: HolePin.from_dict(r) for r in rows}
        return tuple(by_name.get(c.hole) if c.hole else None for c in self.contacts)

    @property
    def wrenches(self) -> np.ndarray:
        """(k, 6) float contact wrenches in the plan's lam metric."""
        return contact_wrenches(self.points, self.normals, self.lam, self.reference_point)


# --------------------------------------------------------------------------------------
# Compiled sweep
# --------------------------------------------------------------------------------------
# The Python side hands the sweep three named tuples rather than twenty arrays; _sweep
# unpacks them for the compiled loop (_sweep_kernel), which takes them flat:
#   surface = (wall, wall_norm, allowed, points, radii, spaced, big): the candidates' (f, 6)
#             wrenches, their norms, the (f,) contactable mask, the (f, 3) contact points,
#             the (f,) pin radius each triangle takes (two pins keep r_i + r_j apart),
#             whether any radius is > 0, and the rank of a degenerate set (SearchProblem)
#   rule    = (best_of_all, accept_equal, min_gain, target, patience): how a swap is chosen
#             (min_gain: the least gain that counts, relative to the current |Q|)
#             and accepted and when to stop (SearchRule)
#   state   = (cur, w, wn, ainv, gram, qstate, istate): the current set (SearchState)

# integer state slots
_FC, _CHANGES, _LAST_GAIN, _VISIT = 0, 1, 2, 3


@numba.njit(cache=True)
def _refactor(w, ainv, gram, big):
    """Factor the current set; returns (status, objective) (objective = Q under form
    closure; see ``_objective7_s`` otherwise). A set whose Q is within a tie of 0
    (TIE_Q_RTOL of TIE_Q_FLOOR ``big``: the origin on a facet of its hull, inside or
    outside by rounding) is not counted as form closure: its next swaps are then judged
    the same way whichever side rounding put it."""
    status = _simplex_state(w, ainv)
    if status == 1:
        _gram_rows(ainv, gram)
        q = _interior_quality(ainv)
        if q > TIE_Q_RTOL * _tie_scale(0.0, big):
            return status, q
        status = 0
    return status, _objective7_s(w, np.empty((7, 7)), np.empty((7, 7)), big)


def _sweep(surface, rule, state, cand, trace):
    """Visit the triangles ``cand`` (m,) int64 in order, updating ``state`` in place.

    Only triangles with ``allowed[j]`` may become contacts, and two contacts keep their
    pins' radii apart (``radii[i] + radii[j]``; pins of one radius r keep 2 r apart): a
    candidate within that distance of one contact may only replace that one, of two or
    more none.

    ``qstate[0]`` is the current objective (Q under form closure; below -``big`` for a set
    whose hull has no interior, see ``_objective7_s``); ``istate`` holds (form-closure flag,
    changes, visit of the last gain, visit count). ``trace[t]`` (m,) float receives Q after
    visit t. Stops early when Q >= target or the visits since the last gain reach
    ``patience`` (> 0). Returns the number of candidates processed. (The named tuples are
    unpacked here for :func:`_sweep_kernel`, which takes them flat.)
    """
    return _sweep_kernel(*surface, *rule, *state, cand, trace)


@numba.njit(cache=True, nogil=True)
def _tie_scale(q: float, big: float) -> float:
    """What a tie near ``q`` is a fraction of: the larger of |q| and TIE_Q_FLOOR ``big``
    (a tie is TIE_Q_RTOL of it; a gain must pass ``min_gain`` of it)."""
    return max(abs(q), TIE_Q_FLOOR * big)


@numba.njit(cache=True, nogil=True)
def _beats(a: float, b: float, big: float) -> bool:
    """Is ``a`` more than a tie above ``b``? -inf is beaten by any number."""
    return a - b > TIE_Q_RTOL * _tie_scale(b, big) if b > -np.inf else a > b


@numba.njit(cache=True, nogil=True)
def _sweep_kernel(wall, wall_norm, allowed, points, radii, spaced, big, best_of_all,
                  accept_equal, min_gain, target, patience, cur, w, wn, ainv, gram, qstate,
                  istate, cand, trace):
    """:func:`_sweep`'s loop, one compiled function with flat arguments: split into small
    functions taking the tuples, numba passed their array descriptors by value at every
    visit and the whole refined cube plan took 1.4 times as long (2.3 s against 1.35 s in
    the sweeps)."""
    out = np.empty(7)
    trial = np.empty((7, 6))
    s_inv = np.empty((7, 7))
    s_a = np.empty((7, 7))
    # Strict gains of a form-closure set can skip, exactly, every candidate that lies on the
    # inner side of the nearest facet's plane (_nearest_facet)
    prune = best_of_all and not accept_equal and min_gain > 0.0
    near = _nearest_facet(ainv) if prune and istate[_FC] == 1 else -1
    for t in range(cand.shape[0]):
        j = cand[t]
        istate[_VISIT] += 1
        member = False
        for k in range(7):
            if cur[k] == j:
                member = True
        if near >= 0 and not member:
            side = ainv[near, 6]  # lambda_near(wall[j])
            for r in range(6):
                side += ainv[near, r] * wall[j, r]
            futile = side >= -0.5 * min_gain * abs(qstate[0]) * np.sqrt(gram[near, near])
        else:
            futile = False
        qcur = qstate[0]
        clash = -1
        nclash = 0
        if not member and not futile and allowed[j] and spaced:
            for k in range(7):
                d2 = 0.0
                for r in range(3):
                    e = points[j, r] - points[cur[k], r]
                    d2 += e * e
                gap = radii[j] + radii[cur[k]]
                if d2 < gap * gap:
                    nclash += 1
                    clash = k
        if not member and not futile and allowed[j] and nclash <= 1:
            wj = wall[j]
            nj = wall_norm[j]
            if best_of_all:
                if istate[_FC] == 1:
                    _swap_qualities(ainv, gram, wn, wj, nj, out)
                else:
                    for i in range(7):
                        for k in range(7):
                            for r in range(6):
                                trial[k, r] = w[k, r]
                        for r in range(6):
                            trial[i, r] = wj[r]
                        out[i] = _objective7_s(trial, s_inv, s_a, big)
                if nclash == 1:
                    for i in range(7):
                        if i != clash:
                            out[i] = -np.inf
                bi = 0
                for i in range(1, 7):
                    if _beats(out[i], out[bi], big):
                        bi = i
            else:
                # eq. (1): the contact whose wrench direction is closest to the new one
                bi = 0
                bc = -np.inf
                for i in range(7):
                    sc = 0.0
                    for r in range(6):
                        sc += w[i, r] * wj[r]
                    sc /= wn[i]
                    if _beats(sc, bc, big):
                        bc = sc
                        bi = i
                if nclash == 1 and bi != clash:
                    out[bi] = -np.inf  # the closest wrench's contact is not the clashing one
                elif istate[_FC] == 1:
                    _swap_qualities(ainv, gram, wn, wj, nj, out)
                else:
                    for k in range(7):
                        for r in range(6):
                            trial[k, r] = w[k, r]
                    for r in range(6):
                        trial[bi, r] = wj[r]
                    out[bi] = _objective7_s(trial, s_inv, s_a, big)
            qn = out[bi]
            if qn > qcur + min_gain * _tie_scale(qcur, big) or (
                accept_equal and qn >= qcur - TIE_Q_RTOL * _tie_scale(qcur, big)
            ):
                cur[bi] = j
                for r in range(6):
                    w[bi, r] = wj[r]
                wn[bi] = nj
                status, q = _refactor(w, ainv, gram, big)
                istate[_FC] = 1 if status == 1 else 0
                near = _nearest_facet(ainv) if prune and status == 1 else -1
                istate[_CHANGES] += 1
                if q > qcur:
                    istate[_LAST_GAIN] = istate[_VISIT]
                qstate[0] = q
        trace[t] = qstate[0]
        if qstate[0] >= target:
            return t + 1
        if patience > 0 and istate[_VISIT] - istate[_LAST_GAIN] >= patience:
            return t + 1
    return cand.shape[0]


# --------------------------------------------------------------------------------------
# The search problem, its state, its outcome
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SearchProblem:
    """What every search over one part shares: the part, the options, the wrench of every
    triangle in the planning frame (the input's own numbers: the same plan in any unit,
    :meth:`Part.planning_frame`), and the budget.

    Attributes
    ----------
    frame : tuple
        (centroids (f, 3), normals (f, 3), lam, reference (3,)) in the input's unit.
    wall : (f, 6) float
        Every triangle's contact wrench; ``wall_norm`` (f,) float their norms.
    points : (f, 3) float
        Contact points in the input's unit (pin spacing is measured there).
    big : float
        Above every wrench norm: degenerate sets rank below all full-rank ones.
    total : int
        Visits the sweep may make.
    kicks : int
        Kicks after the 1-swap optimum (refined mode; the part's default resolved).
    catalogue : Catalogue or None
        The kit a buildable plan or a hole layout is built from (``options.contacts.
        catalogue``, read when the problem is made); None: the bundled one, read when
        :meth:`kit` is first asked. Such a plan records it (``pins["kit"]``,
        :meth:`~fixverify.planning.hardware.Catalogue.record`).
    """

    part: Part
    options: PlanOptions
    lam: float
    frame: tuple
    wall: np.ndarray
    wall_norm: np.ndarray
    points: np.ndarray
    big: float
    total: int
    capped_by_work: bool
    kicks: int
    t0: float
    progress: Callable[[int, int], None] | None = None
    catalogue: Catalogue | None = None
    _approach: ApproachTest | None = field(default=None, repr=False)
    #: The surface sequence every search of the plan reads (made once, :meth:`sampler`).
    _sequence: SharedSequence | None = field(default=None, repr=False)

    @classmethod
    def build(cls, part: Part, options: PlanOptions, t0: float, progress=None) -> SearchProblem:
        lam = resolve_lam(options.objective.lam, part)
        total, capped = _visit_budget(part, options)
        frame = part.planning_frame(lam, options.objective.lam_option == "auto")
        wall = np.ascontiguousarray(contact_wrenches(*frame))
        wall_norm = np.linalg.norm(wall, axis=1)
        kicks = options.search.kicks
        return cls(part, options, lam, frame, wall, wall_norm, np.ascontiguousarray(frame[0]),
                   2.0 * float(wall_norm.max()), total, capped,
                   default_kicks(part) if kicks is None else kicks, t0, progress,
                   None if options.contacts.catalogue is None else
                   _read_kit(options.contacts.catalogue))

    def kit(self) -> Catalogue:
        """The kit's sizes: the user's catalogue, else the bundled one (read once)."""
        if self.catalogue is None:  # a cache: set once on the frozen problem
            object.__setattr__(self, "catalogue", _read_kit(None))
        return self.catalogue

    def approach(self) -> ApproachTest:
        """The part's pin approach test, built once for every radius and the slide."""
        if self._approach is None:  # a cache, not state: set once on the frozen problem
            given = self.options.contacts.pin_radius  # the part's unit
            largest = max(default_pin_radius(self.part), (given or 0.0) * self.part.scale)
            object.__setattr__(self, "_approach", ApproachTest(
                self.part, body_margin(self.part, largest)))
        return self._approach

    def out_of_time(self) -> bool:
        """Has the time budget run out?"""
        budget = self.options.stopping.time_budget
        return budget is not None and time.perf_counter() - self.t0 >= budget

    def surface(self, allowed: np.ndarray, radii: np.ndarray) -> tuple:
        """The kernels' ``surface`` tuple for contacts on ``allowed`` (f,) bool with pins of
        ``radii`` (f,) float (the input's unit)."""
        return (self.wall, self.wall_norm, allowed, self.points, radii,
                bool(np.max(radii) > 0.0), self.big)

    def sampler(self) -> Callable[[int], np.ndarray]:
        """``take(k)``: the next k triangles of the sequence (the paper's surface sequence,
        or a seeded random order)."""
        s = self.options.search
        if s.sequence == "surface":
            if self._sequence is None:  # a cache, not state: set once on the frozen problem
                object.__setattr__(self, "_sequence", SharedSequence(
                    self.part.neighbors, s.seed, s.sampling))
            return self._sequence.reader()
        order = np.random.default_rng(s.seed).permutation(self.part.triangle_count)
        order = order.astype(np.int64)
        pos = [0]

        def take(k):
            out = order[pos[0]: pos[0] + k]
            pos[0] += len(out)
            return out

        return take


def default_kicks(part: Part) -> int:
    """DEFAULT_KICKS, DEFAULT_KICKS_LARGE above LARGE_MESH triangles, none for a body of
    revolution from the B-rep (no set has Q > 0 and kicks only search a plateau: 8.1 s
    against 0.5 s on the corpus shaft)."""
    if part.revolution is not None:
        return 0
    return DEFAULT_KICKS if part.triangle_count <= LARGE_MESH else DEFAULT_KICKS_LARGE


def _visit_budget(part: Part, options: PlanOptions) -> tuple[int, bool]:
    """(visits the sweep may make, whether VISIT_WORK_BUDGET capped them)."""
    n = part.triangle_count
    s, max_visits = options.search, options.stopping.max_visits
    budget = VISIT_WORK_BUDGET if n <= LARGE_MESH else VISIT_WORK_BUDGET / 10
    # only the exact orders pay a whole-mesh BFS a visit; fps and a random order do not
    full_bfs = s.sequence == "surface" and s.sampling != "fps"
    capped = full_bfs and max_visits is None and n * n > budget
    if capped:
        max_visits = max(7, int(budget // n))
    total = n if max_visits is None else min(n, max_visits)
    if total < 7:
        raise OptionError(f"max_visits={max_visits}: the search needs at least 7 visits")
    return total, capped


@dataclass
class SearchState:
    """The current seven contacts and their factorisation, changed in place by the kernels.

    Attributes
    ----------
    cur : (7,) int64
        The contacts' triangles.
    w, wn : (7, 6) float, (7,) float
        Their wrenches and wrench norms.
    ainv, gram : (7, 7) float
        The barycentric system's inverse and its Gram rows (under form closure).
    qstate : (1,) float
        The objective: Q under form closure (see ``_objective7_s`` otherwise).
    istate : (4,) int64
        Form-closure flag, changes, visit of the last gain, visits.
    """

    cur: np.ndarray
    w: np.ndarray
    wn: np.ndarray
    ainv: np.ndarray
    gram: np.ndarray
    qstate: np.ndarray
    istate: np.ndarray

    @classmethod
    def start(cls, problem: SearchProblem, cur: np.ndarray, visits: int = 0) -> SearchState:
        """The set ``cur`` factored, after ``visits`` visits."""
        w = problem.wall[cur].copy()
        ainv, gram = np.empty((7, 7)), np.empty((7, 7))
        status, q = _refactor(w, ainv, gram, problem.big)
        return cls(np.array(cur, dtype=np.int64), w, problem.wall_norm[cur].copy(), ainv, gram,
                   np.array([q]),
                   np.array([1 if status == 1 else 0, 0, visits, visits], dtype=np.int64))

    @property
    def q(self) -> float:
        return float(self.qstate[0])

    @property
    def changes(self) -> int:
        return int(self.istate[_CHANGES])

    def kernel(self) -> tuple:
        """The kernels' ``state`` tuple (views: the kernels change this object)."""
        return (self.cur, self.w, self.wn, self.ainv, self.gram, self.qstate, self.istate)

    def adopt(self, other: SearchState) -> None:
        """Take ``other``'s set (a kept kick); this state's counts stay."""
        self.cur[:], self.w[:], self.wn[:] = other.cur, other.w, other.wn
        self.ainv[:], self.gram[:] = other.ainv, other.gram
        self.qstate[0] = other.qstate[0]
        self.istate[_FC] = other.istate[_FC]


@dataclass
class SearchOutcome:
    """One search's result: the final state and how it got there."""

    state: SearchState
    trace: np.ndarray  # (visits,) float: Q after each visit (NaN before the first set)
    visits: int
    stop: StopReason
    quality_after_sweep: float
    refine_passes: int = 0
    refine_changes: int = 0
    kicks_kept: int = 0
    stalled: bool = False  # refinement stopped: no progress toward form closure
    kicks_made: int = 0
    joint_steps: int = 0  # joint steps taken (_joint_finish)
    free_motion: str | None = None  # why no set on the contactable surface can close
    #: the best 1-swap optima met, (Q, contacts (7,) int64), one for each assignment of
    #: contacts to face planes, best first (at most SLIDE_STARTS): the slide's starts
    optima: list = field(default_factory=list)

    def remember(self, problem: SearchProblem, state: SearchState) -> None:
        """Keep ``state``'s set among :attr:`optima` if it is form closure and the best of
        its assignment of contacts to planes (each contact's rounded inward normal and
        plane offset): sets on the same planes slide to one optimum, sets on others may
        slide higher than the best set on barycentres (module doc of planning.slide)."""
        q = float(state.qstate[0])
        if not state.istate[_FC] or not q > 0:
            return
        pts, nrm = problem.frame[0][state.cur], problem.frame[1][state.cur]
        size = problem.part.frame_diameter
        key = tuple(sorted(zip(map(tuple, np.round(nrm, 3)),
                               np.round(np.einsum("ij,ij->i", nrm, pts) / size, 3))))
        kept = [o for o in self.optima if o[2] != key or o[0] >= q]
        if any(o[2] == key for o in kept):
            self.optima = kept
            return
        kept.append((q, state.cur.copy(), key))
        kept.sort(key=lambda o: -o[0])
        self.optima = kept[:SLIDE_STARTS]

    @property
    def closed(self) -> bool:
        """Is the final set form closure (Q > 0, evaluated afresh)?"""
        return bool(_quality7(self.state.w) > 0)


# --------------------------------------------------------------------------------------
# The steps of a search: initial set, sweep, refinement, kicks
# --------------------------------------------------------------------------------------


def _initial_set(take, allowed, points, radii, total):
    """The first seven samples that are allowed and whose pins (``radii`` (f,)) keep apart,
    and how many samples that took; (None, taken) when the first ``total`` samples hold no
    seven."""
    chosen: list[int] = []
    taken = 0
    while len(chosen) < 7 and taken < total:
        batch = take(1)  # one at a time: what is not chosen here is still swept next
        if len(batch) == 0:
            break
        taken += 1
        j = int(batch[0])
        if allowed[j] and all(float(np.sum((points[j] - points[c]) ** 2))
                              >= float(radii[j] + radii[c]) ** 2 for c in chosen):
            chosen.append(j)
    if len(chosen) < 7:
        return None, taken
    return np.array(chosen, dtype=np.int64), taken


def _sweep_sequence(problem: SearchProblem, state: SearchState, take, surface, trace,
                    done: int) -> tuple[int, StopReason]:
    """Paper Steps 2-6 over the rest of the sequence, a chunk at a time (progress, time
    budget, Ctrl-C between chunks); returns (visits, why it stopped)."""
    s, stop_opts = problem.options.search, problem.options.stopping
    total, target = problem.total, stop_opts.target
    rule = (s.best_of_all, s.accept == "equal", TIE_Q_RTOL, target,
            0 if stop_opts.patience is None else stop_opts.patience)
    stop = StopReason.ALL_VISITED if total == problem.part.triangle_count else (
        StopReason.WORK_CAP if problem.capped_by_work else StopReason.MAX_VISITS)
    if stop_opts.target_q is not None and state.q >= target:
        return done, StopReason.TARGET
    try:
        while done < total:
            if problem.out_of_time():
                return done, StopReason.TIME_BUDGET
            cand = take(min(CHUNK, total - done))
            k = _sweep(surface, rule, state.kernel(), cand, trace[done: done + len(cand)])
            done += k
            if problem.progress is not None:
                problem.progress(done, total)
            if k < len(cand):
                return done, StopReason.TARGET if state.q >= target else StopReason.PATIENCE
    except KeyboardInterrupt:
        return done, StopReason.INTERRUPTED
    return done, stop


def _refine(state: SearchState, surface, where: np.ndarray, target: float) -> tuple[int, int, bool]:
    """1-swap local search over the triangles ``where`` (m,) int64 until a full pass
    changes nothing. Returns (passes, changes, stalled). Strict gains only
    (REFINE_MIN_GAIN), so it terminates; and a pass that leaves the set without form
    closure and brings it less than STALL_GAIN of the wrench scale closer ends it
    (``stalled``): on a plateau of sets that cannot close (a flange whose normals nearly
    all meet its axis) a pass of 26,000 triangles costs seconds and gains ~1e-6."""
    scratch = np.empty(len(where))
    big = surface[6]
    passes = changes = 0
    for _ in range(REFINE_MAX_PASSES):
        before, q_before = state.changes, state.q
        _sweep(surface, (True, False, REFINE_MIN_GAIN, target, 0), state.kernel(), where, scratch)
        passes += 1
        made = state.changes - before
        changes += made
        if made == 0 or state.qstate[0] >= target:
            break
        if state.istate[_FC] == 0 and state.q - q_before < STALL_GAIN * big:
            return passes, changes, True
    return passes, changes, False


def _separated(points, cur, i, tri, radii) -> bool:
    """Does a pin on ``tri`` keep apart from every contact of ``cur`` but the i-th?"""
    others = np.delete(cur, i)
    d = points[others] - points[tri]
    return bool(np.all(np.einsum("ij,ij->i", d, d) >= (radii[others] + radii[tri]) ** 2))


def _kick(problem: SearchProblem, state: SearchState, where, radii, rng) -> SearchState:
    """Two random contacts moved to random triangles of ``where`` (keeping form closure
    when the set has it), factored afresh."""
    cur, w = state.cur.copy(), state.w.copy()
    # from a form-closure set, kicks keep form closure: Q above a tie of 0, so that a set
    # whose hull has the origin on a facet (Q = 0 but for rounding) is not closure
    floor = TIE_Q_RTOL * _tie_scale(0.0, problem.big)
    closed = state.qstate[0] > floor
    for _k in range(2):
        i = int(rng.integers(7))
        for _attempt in range(50):
            tri = int(where[rng.integers(len(where))])
            if tri in cur or not _separated(problem.points, cur, i, tri, radii):
                continue
            trial = w.copy()
            trial[i] = problem.wall[tri]
            if not closed or _quality7(trial) > floor:
                cur[i], w[i] = tri, problem.wall[tri]
                break
    return SearchState.start(problem, cur)


def _refine_and_kick(problem: SearchProblem, state: SearchState, surface, where, kicks: int,
                     out: SearchOutcome) -> None:
    """Refined mode after the sweep: the 1-swap optimum, then ``kicks`` iterated-local-
    search kicks, each kept when Q rises (counts into ``out``); a kick on a curved face
    within JOINT_KICK_SCREEN of Q takes joint steps before it is judged, and the search
    ends with _joint_finish. Kicks from a set without form closure stop after
    OPEN_KICK_PATIENCE in a row gain nothing (``out.stalled``)."""
    target = problem.options.stopping.target
    out.refine_passes, out.refine_changes, out.stalled = _refine(state, surface, where, target)
    out.remember(problem, state)
    rng = np.random.default_rng([problem.options.search.seed, 7919])
    idle = 0
    joint = None
    for _ in range(kicks):
        if problem.out_of_time():
            out.stop = StopReason.TIME_BUDGET
            return
        if state.istate[_FC] == 0 and idle >= OPEN_KICK_PATIENCE:
            out.stalled = True
            return
        trial = _kick(problem, state, where, surface[4], rng)
        out.kicks_made += 1
        _refine(trial, surface, where, target)
        if (trial.istate[_FC] and trial.q >= JOINT_KICK_SCREEN * state.q > 0
                and problem.part.triangle_count <= LARGE_MESH):
            if joint is None:
                joint = _joint_steps(problem, surface)
            if joint.curved(trial.cur):
                trial = _joint_ascent(problem, trial, surface, where, joint)
                out.joint_steps += trial.changes
        out.remember(problem, trial)
        if _beats(float(trial.qstate[0]), float(state.qstate[0]), problem.big):
            state.adopt(trial)
            out.refine_changes += trial.changes
            out.kicks_kept += 1
            idle = 0
        else:
            idle += 1
    _joint_finish(problem, state, surface, where, out, joint)


def _joint_finish(problem: SearchProblem, state: SearchState, surface, where,
                  out: SearchOutcome, joint: JointSteps | None = None) -> None:
    """Refined mode's last search step: joint steps (:mod:`fixverify.planning.joint`) from
    the search's set and from each other optimum the kicks met, when one of its contacts
    stands on a curved face; the best is adopted, and each is remembered for the slide.
    ``joint``: the kicks' own, with the curvatures they fitted (else made here)."""
    if problem.out_of_time() or not state.istate[_FC] or problem.part.triangle_count > LARGE_MESH:
        return
    if joint is None:
        joint = _joint_steps(problem, surface)
    starts = [state.cur.copy()] + [c for _, c, _ in out.optima
                                   if not np.array_equal(np.sort(c), np.sort(state.cur))]
    for cur in starts[:SLIDE_STARTS]:
        if not joint.curved(cur):
            continue
        trial = _joint_ascent(problem, SearchState.start(problem, cur), surface, where, joint)
        out.joint_steps += trial.changes
        out.remember(problem, trial)
        if _beats(trial.q, state.q, problem.big):
            state.adopt(trial)


def _joint_steps(problem: SearchProblem, surface) -> JointSteps:
    return JointSteps(problem.points, problem.frame[1], problem.part.neighbors, surface[2],
                      problem.frame[2], problem.frame[3], problem.part.frame_diameter)


def _joint_ascent(problem: SearchProblem, state: SearchState, surface, where,
                  joint: JointSteps) -> SearchState:
    """Joint steps from ``state`` (a form-closure set) until none of JOINT_STEPS gains,
    then the 1-swap refinement over ``where``; ``changes`` counts the steps taken. After a
    step of one size, the next tries from one size larger down (a trust region: the
    sausage's seeds 0-9 planned the same Q, ten plans in 17.3 s against 20.4 s)."""
    target, radii = problem.options.stopping.target, surface[4]
    steps = 0
    first = 0
    for _ in range(JOINT_MAX_STEPS):
        grads = joint.gradients(state.cur)
        for i, delta in enumerate(JOINT_STEPS):
            if i < first:
                continue
            new = joint.proposal(state.cur, delta, grads)
            if new is None or not _spaced(problem.points, new, radii):
                continue
            trial = SearchState.start(problem, new)
            _refine(trial, surface, joint.rings(new), target)
            if trial.istate[_FC] and _beats(trial.q, state.q, problem.big):
                state, steps = trial, steps + 1
                first = max(i - 1, 0)
                break
        else:
            break
    _refine(state, surface, where, target)
    state.istate[_CHANGES] = steps
    return state


def _spaced(points, cur, radii) -> bool:
    """Do the pins of the set ``cur`` keep their radii apart?"""
    d = points[cur][:, None] - points[cur][None]
    gap = radii[cur][:, None] + radii[cur][None]
    np.fill_diagonal(gap, 0.0)
    return bool(np.all(np.einsum("ijk,ijk->ij", d, d) >= gap ** 2))


def _search(problem: SearchProblem, allowed: np.ndarray, radii: np.ndarray
            ) -> SearchOutcome | None:
    """One search over the ``allowed`` (f,) bool triangles, pins of ``radii`` (f,): the
    initial set, the sweep, and (refined mode) refinement and kicks. None when the sequence
    holds no seven such triangles. A search whose refinement ends without form closure
    takes its kicks too, at every pin radius of the fallback (they stop after
    OPEN_KICK_PATIENCE in a row that gain nothing): a larger pin's search used to stop
    there, and keyed_shaft.step, whose seed-0 refinement ends open at its default pin,
    fell through every radius to mixed pins of 0.24-1.91 mm (Q 0.0135) where a kick or
    two close it with 0.95 mm pins (Q 0.0190)."""
    take = problem.sampler()
    cur, done = _initial_set(take, allowed, problem.points, radii, problem.total)
    if cur is None:
        return None
    state = SearchState.start(problem, cur, done)
    trace = np.full(problem.total, np.nan)
    trace[done - 1] = state.q
    surface = problem.surface(allowed, radii)
    visits, stop = _sweep_sequence(problem, state, take, surface, trace, done)
    out = SearchOutcome(state, trace[:visits], visits, stop, state.q)
    target_q = problem.options.stopping.target_q
    if problem.options.search.best_of_all and stop not in (
            StopReason.INTERRUPTED, StopReason.TIME_BUDGET) and (
            target_q is None or state.q < target_q):
        where = np.nonzero(allowed)[0].astype(np.int64)
        try:
            _refine_and_kick(problem, state, surface, where, problem.kicks, out)
        except KeyboardInterrupt:
            out.stop = StopReason.INTERRUPTED
    state.istate[_VISIT] = visits
    return out


# --------------------------------------------------------------------------------------
# The steps of a plan: pins, the radius fallback, the objective, the finish
# --------------------------------------------------------------------------------------


def resolve_lam(lam, part: Part) -> float:
    """The numeric lam: ``"auto"`` is 1 / rho (GraspIt's torque normalisation)."""
    if isinstance(lam, str):
        if lam == "auto":
            return 1.0 / part.rho
        try:
            lam = float(lam)
        except ValueError:
            raise OptionError(f"lam={lam!r}: give 'auto' or a positive number") from None
    lam = float(lam)
    if not math.isfinite(lam) or lam <= 0:
        raise OptionError(f"lam={lam!r}: give 'auto' or a positive number")
    return lam


def _warn_free_motion(part: Part) -> float:
    """Warn when no frictionless fixture can hold the part; returns the free-motion ratio."""
    ratio, _ = part.free_motion()
    if part.revolution is not None:
        point, axis = part.revolution
        warnings.warn(
            f"{part.source.get('path')}: every CAD face is a surface of revolution about the "
            f"axis through ({', '.join(f'{x:.6g}' for x in point)}) m along "
            f"({', '.join(f'{x:.6g}' for x in axis)}): no frictionless contact resists a spin "
            "about it, so no fixture of this kind can hold the part",
            stacklevel=3,
        )
    elif ratio < FREE_MOTION_RTOL:
        warnings.warn(
            f"{part.source.get('path')}: the surface nearly admits a free motion (ratio "
            f"{ratio:.3g} < {FREE_MOTION_RTOL:g}; a body of revolution?): frictionless "
            "contacts cannot hold the real part, and any Q comes from the mesh's facets",
            stacklevel=3,
        )
    return ratio


def _user_mask(part: Part, contacts: ContactOptions) -> np.ndarray:
    """(f,) bool: the triangles the user allows (mask and regions)."""
    n = part.triangle_count
    mask = np.ones(n, bool) if contacts.allowed is None else np.asarray(contacts.allowed, bool)
    if mask.shape != (n,):
        raise OptionError(f"allowed must have one flag per triangle ({n}), got {mask.shape}")
    return mask & allowed_mask(part, contacts.allow, contacts.forbid)


def _pin_radii(part: Part, pin_radius: float | None) -> list[float]:
    """The radii to try, in the part's unit: the given one, or the default halved down to
    PIN_RADIUS_FLOOR of it (only the default for a body of revolution: no pin, however
    thin, holds it)."""
    if pin_radius is not None:
        return [pin_radius]
    verts = part.unit_vertices if part.unit_vertices is not None else part.vertices
    radius_unit = PIN_RADIUS_FRACTION * part.box_diagonal(verts)
    radii = [radius_unit * PIN_RADIUS_FLOOR ** (k / 3.0) for k in range(4)]
    return radii[:1] if part.revolution is not None else radii


@dataclass
class _PinSearch:
    """The pin-radius fallback's result: the search kept, the contactable surface and the
    pin radius of every triangle (``radii`` (f,), the input's unit) it ran on, the radii
    tried (metres) and, for each, its Q and what was decided (``trials``)."""

    outcome: SearchOutcome
    contactable: Contactable
    radii: np.ndarray
    tried: list[float]
    trials: list[dict] = field(default_factory=list)
    point_quality: float | None = None
    mixed: bool = False
    #: searched on the smooth surface's normals: the facets held what the real part did not
    #: (:func:`_on_smooth_surface`)
    smooth: bool = False


class _QualityFloor:
    """Is a pin radius's Q a real fixture, or a closure at rounding level?

    Q at or above PIN_Q_SURE of the largest contact wrench is real (every part of the
    corpus but the thin plate plans far above it, and pays nothing more). Below it, Q must
    reach PIN_Q_FLOOR of the point-contact Q (the best seven points of the same surface,
    searched once, with FLOOR_KICKS kicks): a hat-section STL export planned Q = 7e-7 with
    the default pin where its points give 0.166, and failed in MuJoCo; the 3 mm plate's
    seven pins give 7 % of its points' Q and do hold it.
    """

    def __init__(self, problem: SearchProblem, user: np.ndarray):
        self.problem, self.user = problem, user
        self.sure = PIN_Q_SURE * float(problem.wall_norm.max())
        self.point_quality: float | None = None

    def _point(self) -> float:
        if self.point_quality is None:
            quick = replace(self.problem, kicks=min(self.problem.kicks, FLOOR_KICKS),
                            progress=None)
            out = _search(quick, self.user, np.zeros(len(self.user)))
            self.point_quality = 0.0 if out is None else max(out.state.q, 0.0)
        return self.point_quality

    def judge(self, q: float) -> tuple[bool, str]:
        """(real, why) for a form-closure Q."""
        if q >= self.sure:
            return True, f"Q {q:.3g} >= {PIN_Q_SURE:g} of the largest contact wrench"
        qp = self._point()
        if q >= PIN_Q_FLOOR * qp:
            return True, (f"Q {q:.3g} is {100 * q / qp:.3g} % of the point-contact Q {qp:.3g} "
                          f"(at least {100 * PIN_Q_FLOOR:g} %)")
        return False, (f"Q {q:.3g} is below {100 * PIN_Q_FLOOR:g} % of the point-contact Q "
                       f"{qp:.3g}: a closure at rounding level, not a fixture")


class _Ladder:
    """What the pin-radius fallback has found so far: a line in ``trials`` per surface
    tried; the last search with a set (``result``) and the best closure below the quality
    floor (``below``), each (outcome, contactable, radii); the first radius whose surface
    admits a free motion (``free``: (why, contactable, radii))."""

    def __init__(self, problem: SearchProblem, floor: _QualityFloor | None):
        self.problem, self.floor = problem, floor
        self.trials: list[dict] = []
        self.result = self.below = self.free = None
        self.open_seen = False  # a search ended without form closure: test one-way motions
        self.last_free: str | None = None  # the last surface tried admits this free motion

    def attempt(self, cont: Contactable, radii: np.ndarray, label, last: bool,
                remember_free: bool = True):
        """Search the surface ``cont`` with pins ``radii`` (f,), unless it admits a free
        motion; (outcome, contactable, radii) when its closure is a real fixture, else
        None. ``label``: the radius (m) or "mixed", as the plan records it."""
        entry = {"radius": label}
        self.trials.append(entry)
        why = self.last_free = _free_motion(self.problem, cont.mask, one_way=self.open_seen)
        if why is not None:  # no set on this surface can close: no search (fails fast)
            entry.update(quality=None, why=why)
            if remember_free and self.free is None:
                self.free = (why, cont, radii)
            return None
        res = _search(self.problem, cont.mask, radii)
        if res is None:
            entry.update(quality=None, why="no seven separated places take the pin")
            return None
        if not res.closed:
            entry.update(quality=float(_quality7(res.state.w)), why="no form closure")
            self.result = (res, cont, radii)
            if last and not self.open_seen:  # the only search ended open: name the motion
                self.last_free = _free_motion(self.problem, cont.mask, one_way=True)
            self.open_seen = True
            return None
        q = res.state.q
        real, why = (True, "the radius given") if self.floor is None else self.floor.judge(q)
        entry.update(quality=q, why=why, kept=real)
        if real:
            self.below = None
            return res, cont, radii
        if self.below is None or q > self.below[0].state.q:
            self.below = (res, cont, radii)
        return None


def _search_pins(problem: SearchProblem, user: np.ndarray) -> _PinSearch:
    """Search at each pin radius in turn until one gives a form closure that is a real
    fixture (:class:`_QualityFloor`); then, for a part no single default radius holds,
    mixed pins (:func:`_mixed_pins`); the best closure below the floor is kept when nothing
    passes it, else the last result with a set; point contacts, with a warning, when no
    default radius fits seven separated places; OptionError when nothing does."""
    part, pin_radius = problem.part, problem.options.contacts.pin_radius
    n = part.triangle_count
    ladder = _pin_radii(part, pin_radius)
    floor = _QualityFloor(problem, user) if len(ladder) > 1 else None
    mixed_next = floor is not None and part.revolution is None
    found = _Ladder(problem, floor)
    tried: list[float] = []
    surfaces = _Surfaces(problem, user)
    conts = []
    for k, r_unit in enumerate(ladder):
        cont = surfaces.geometric(r_unit)
        conts.append(cont)
        tried.append(r_unit * part.scale)
        kept = found.attempt(cont, np.full(n, r_unit), tried[-1],
                             k == len(ladder) - 1 and not mixed_next)
        if kept is not None:
            return _PinSearch(*kept, tried, found.trials, _floor_q(floor))
    mixed = _mixed_pins(problem, ladder, surfaces) if mixed_next else None
    if mixed is not None:
        kept = found.attempt(*mixed, "mixed", True, remember_free=False)
        if kept is not None:
            return _PinSearch(*kept, tried, found.trials, _floor_q(floor), mixed=True)
    result, below = found.result, found.below
    if result is None and below is None and found.free is not None:
        return _held_by_nothing(problem, found.free, tried, found.trials, floor)
    if below is None and result is not None and found.last_free is not None:
        # the largest surface tried (the smallest pin's, or every pin's) leaves a motion
        # free: so does every smaller one, and no pin on the faces can hold the part
        result[0].free_motion = found.last_free
        _warn_held_by_nothing(problem, found.last_free, tried, stacklevel=4)
    if below is not None:  # closures at rounding level only: keep the best, and say so
        warnings.warn(
            f"{part.source.get('path')}: every pin radius down to {tried[-1]:.3g} m gives a "
            f"form closure at rounding level only (best Q {below[0].state.q:.3g}, point "
            f"contacts {floor.point_quality:.3g}); give a smaller --pin-radius, more contacts "
            "(--contacts 9), or a fixture of your own", stacklevel=3)
        return _PinSearch(*below, tried, found.trials, _floor_q(floor),
                          mixed=mixed is not None and below[2] is mixed[1])
    if result is None and pin_radius is None:
        # a scan is rough at every pin's scale (facet normals scatter by more than the
        # disc allows): plan point contacts rather than nothing, and say so
        warnings.warn(
            f"{part.source.get('path')}: no pin of radius {tried[-1]:.3g} m or more fits on "
            f"seven separated places ({100 * cont.share:.3g} % of the surface takes it; a rough "
            "scan?); planned point contacts: give --pin-radius to insist on pins", stacklevel=3)
        cont = contactable(part, 0.0, user)
        radii = np.zeros(n)
        res = _search(problem, cont.mask, radii)
        result = None if res is None else (res, cont, radii)
        tried.append(0.0)
    if result is None:
        raise OptionError(
            f"{part.source.get('path')}: no seven contactable triangles {2 * tried[-1]:.3g} m "
            f"apart for a pin of radius {tried[-1]:.3g} m ({100 * cont.share:.3g} % of the "
            "surface takes it); give a smaller --pin-radius, or allow more of the surface"
        )
    return _PinSearch(*result, tried, found.trials, _floor_q(floor),
                      mixed=mixed is not None and result[2] is mixed[1])


#: A contactable surface whose every contact wrench lies within this fraction of the
#: largest wrench norm of one hyperplane through the origin admits a free motion (the
#: hyperplane's normal): every contact set on it has Q at most that (its hull lies in the
#: slab), so no search is made. 1e-4: the corpus plate's seven pins hold at 1.1e-3 and a
#: real fixture is far above; a flange whose holes take no pin is at 1e-15 (its faces are
#: surfaces of revolution, their normals exact).
FREE_SLAB_RTOL = 1e-4


def _free_motion(problem: SearchProblem, mask: np.ndarray, one_way: bool = False) -> str | None:
    """Why no contact set on the triangles ``mask`` can hold the part, naming the motion:
    their contact wrenches all lie within FREE_SLAB_RTOL of one hyperplane (the smallest
    right singular vector of their matrix), so every set on them has Q at most that (a
    B-rep's surfaces of revolution, whose normals are exact; a part whose other faces take
    no pin); with ``one_way``, also a motion that no contact pushes against
    (:func:`_one_way_motion`). Else None. Sound, not complete: an area-weighted test
    (:meth:`Part.free_motion` on these triangles) would also catch a faceted flange STL,
    but it skips the 3 mm plate, whose thin edges hold it for real."""
    w = problem.wall[mask]
    if len(w) < 7:
        return None
    u = np.linalg.svd(w, full_matrices=False)[2][-1]
    slab = float(np.max(np.abs(w @ u)))
    wmax = float(problem.wall_norm[mask].max())
    if slab <= FREE_SLAB_RTOL * wmax:
        return (f"the surface a pin can touch admits a free motion, {_describe_twist(u)} (every "
                f"contact wrench within {slab / wmax:.2g} of one hyperplane: Q at most that)")
    return _one_way_motion(w, wmax) if one_way else None


#: A motion no contact pushes against (_one_way_motion) is one that some contact moves
#: away from by at least this fraction of the largest wrench: the half of block_bores.step
#: that the user allows pins on moves off them along +x by the whole of its -x face's.
ONE_WAY_PUSH_RTOL = 1e-3


def _one_way_motion(w: np.ndarray, wmax: float) -> str | None:
    """A motion (a unit twist u) that no contact of the wrenches ``w`` (m, 6) resists,
    ``w @ u >= 0`` for all of them but FREE_SLAB_RTOL, when one exists: the part leaves
    every pin when it moves along it, so every set has Q at most FREE_SLAB_RTOL of the
    largest wrench (Gordan's alternative: the wrenches do not span the whole space
    positively). A linear program over every wrench, max sum(w @ u) with |u| <= 1; made
    only once a search has ended without form closure (0.03-0.11 s on the corpus, at
    15,000-20,000 contactable triangles). A translation or a spin about an axis of the
    frame is named where one does it; else the program's."""
    from ..geometry.lp import linprog

    res = linprog(-w.sum(axis=0), A_ub=-w, b_ub=np.zeros(len(w)), bounds=(-1.0, 1.0))
    if res.status != 0:
        return None

    def free(u) -> bool:
        v = w @ u
        return float(v.min()) >= -FREE_SLAB_RTOL * wmax and float(v.max()) > ONE_WAY_PUSH_RTOL * wmax

    if not free(res.x):
        return None
    axes = [s * e for e in np.eye(6) for s in (1.0, -1.0)]
    u = next((e for e in axes if free(e)), res.x)
    return (f"the surface a pin can touch leaves a motion free, {_describe_twist(u)} (no contact "
            "pushes against it: Q at most rounding)")


def _describe_twist(u: np.ndarray) -> str:
    """A twist (force part, torque part) in words: a translation or a spin, with its axis."""
    f, t = u[:3], u[3:]
    spin = np.linalg.norm(t) >= np.linalg.norm(f)
    d = (t if spin else f) / np.linalg.norm(t if spin else f)
    kind = "a spin about an axis along" if spin else "a translation along"
    return f"{kind} ({', '.join(f'{x:+.3f}' for x in d)})"


#: Visits of the one search on a surface that admits a free motion (no set on it can
#: close): enough for a plan with seven separated contacts to show, not a search for Q.
#: Visiting all 26,000 triangles of the flange's plane faces took 48 s, 2,000 took 7.4 s (a visit
#: evaluates seven sets without form closure, each a min-norm-point problem).
FREE_PLAN_VISITS = 500


def _held_by_nothing(problem, free_first, tried, trials, floor) -> _PinSearch:
    """Every contactable surface admits a free motion: one short search (no kicks, at
    most FREE_PLAN_VISITS visits) at the first, for a plan that says it is not form
    closure, and a warning naming the motion and the remedies."""

    why, cont, radii = free_first
    res = _search(replace(problem, kicks=0, total=min(problem.total, FREE_PLAN_VISITS)),
                  cont.mask, radii)
    if res is None and problem.total > FREE_PLAN_VISITS:  # seven places take more visits
        res = _search(replace(problem, kicks=0), cont.mask, radii)
    if res is None:
        raise OptionError(
            f"{problem.part.source.get('path')}: no fixture of pins on its faces can hold this "
            f"part ({why}), and {problem.total} visits found no seven separated places for "
            f"a pin of radius {tried[0]:.3g} m; allow more visits (--max-visits), locate it "
            "in its holes, or design a fixture of your own")
    res.free_motion = why
    _warn_held_by_nothing(problem, why, tried)
    return _PinSearch(res, cont, radii, tried, trials, _floor_q(floor))


def _warn_held_by_nothing(problem: SearchProblem, why: str, tried, stacklevel: int = 5) -> None:
    at = (f"with pins of radius {tried[0]:.3g} m" if len(tried) == 1 else
          f"at every pin radius down to {tried[-1]:.3g} m")
    warnings.warn(
        f"{problem.part.source.get('path')}: no fixture of pins on its faces can hold this "
        f"part: {at}, {why}. Remedies: locate it in "
        "its holes (--layout holes: a round and a diamond pin; needs two parallel holes), "
        "give a smaller --pin-radius, allow more of the surface, or design a fixture of your "
        "own (fixverify verify --fixture FILE)", stacklevel=stacklevel)


def _floor_q(floor) -> float | None:
    """The point-contact Q the floor asked for, if it did."""
    return None if floor is None else floor.point_quality


#: Mixed pins go down to the default radius times this: 1/32 of 1.5 % of the size is 0.23
#: mm on a 485 mm sheet-metal bracket, whose 1.52 mm edges take pins of 0.47 mm.
MIXED_RADIUS_FLOOR = 1.0 / 32.0


def _mixed_pins(problem: SearchProblem, ladder, surfaces: _Surfaces):
    """Each triangle its largest pin, down to MIXED_RADIUS_FLOOR of the default radius: a
    sheet's broad faces keep the default pin and its edges, too thin for it, get thin ones
    (a toolmaker's choice too). Returns (Contactable of the union, radii (f,) in the input's
    unit, 0 where no pin fits) or None when no triangle takes any pin."""
    steps = int(round(math.log2(1.0 / MIXED_RADIUS_FLOOR)))
    radii_ladder = list(ladder) + [ladder[0] * 0.5 ** k for k in range(4, steps + 1)]
    return _union(problem.part, radii_ladder, [surfaces.geometric(r) for r in radii_ladder])


#: Without CAD faces, the mixed pins' faces are the smooth regions of the mesh: neighbours
#: whose normals differ by less than this (a sheet's edge strip, at 90 degrees to its
#: broad faces, is a face of its own; a bend's facets, a few degrees apart, join the
#: flanges they bend between).
MIXED_FACE_DEG = 20.0


def _union(part: Part, radii_ladder, conts):
    """(Contactable, radii (f,)): each face (CAD face, or smooth region of a mesh) the
    largest radius of ``radii_ladder`` that fits anywhere on it, on the triangles of the
    face that take it: a broad face keeps its large pin away from its edges, and only a
    face too narrow for it gets a thin one. None when no triangle takes any pin."""
    radii = np.zeros(part.triangle_count)
    for r, c in zip(radii_ladder[::-1], conts[::-1]):  # the largest that fits, last written
        radii[c.mask] = r
    if part.face_ids is not None:
        labels, count = part.face_ids, len(part.cad_faces)
    else:
        count, labels = smooth_components(part, MIXED_FACE_DEG)
    largest = np.zeros(count)
    np.maximum.at(largest, labels, radii)
    radii[radii < largest[labels]] = 0.0
    mask = radii > 0
    if not mask.any():
        return None
    keep = [c for r, c in zip(radii_ladder, conts) if np.any(mask & (radii == r))]
    union = Contactable(float(radii.max() * part.scale), mask,
                        np.logical_or.reduce([c.disc for c in keep]),
                        np.logical_or.reduce([c.approach for c in keep]), conts[0].allowed,
                        float(part.areas[mask].sum() / part.areas.sum()))
    return union, radii


class _Surfaces:
    """The contactable surface at each pin radius (the input's unit), made once. The part's
    own surface decides it: MuJoCo's tips collide with that surface under each contact
    (:mod:`fixverify.sim.patches`), so no convex decomposition is needed to plan."""

    def __init__(self, problem: SearchProblem, user):
        self.problem, self.user = problem, user
        self._geometric: dict[float, Contactable] = {}

    def geometric(self, r_unit: float) -> Contactable:
        if r_unit not in self._geometric:
            part = self.problem.part
            self._geometric[r_unit] = contactable(part, r_unit * part.scale, self.user,
                                                  unit_radius=r_unit,
                                                  approach=self.problem.approach(),
                                                  disc_known=self._disc_known(r_unit))
        return self._geometric[r_unit]

    def _disc_known(self, r_unit: float):
        """(passes, fails) of the disc test at ``r_unit`` from the radii already tested:
        a disc fits where the next larger one fitted, and not where the next smaller one
        did not (:func:`~fixverify.planning.pins.contactable`); None before any."""
        if not self._geometric or not r_unit > 0:
            return None
        n = self.problem.part.triangle_count
        larger = [r for r in self._geometric if r > r_unit]
        smaller = [r for r in self._geometric if 0 < r < r_unit]
        passes = self._geometric[min(larger)].disc if larger else np.zeros(n, bool)
        fails = ~self._geometric[max(smaller)].disc if smaller else np.zeros(n, bool)
        return passes, fails


def _apply_objective(problem: SearchProblem, cur: np.ndarray,
                     found: _PinSearch) -> tuple[np.ndarray, dict]:
    """The accuracy or bounded objective's local search from the Q-optimal ``cur``
    (:mod:`fixverify.planning.objective`); the quality objective keeps ``cur``."""
    part, opts = problem.part, problem.options.objective
    if opts.objective == "quality" or not _quality7(problem.wall[cur]) > 0:
        return cur, {"objective": "quality"}
    from .objective import improve

    cur, goal = improve(cur, objective=opts.objective, max_displacement=opts.max_displacement,
                        points=problem.points, normals=part.normals, wall=problem.wall,
                        reference=problem.frame[3],
                        vertices=part.unit_vertices if part.unit_vertices is not None
                        else part.vertices,
                        rho=part.unit_rho if part.unit_rho is not None else part.rho,
                        allowed=found.contactable.mask, radii=found.radii,
                        seed=problem.options.search.seed)
    if not goal["bound_met"]:
        warnings.warn(
            f"{part.source.get('path')}: no contact set found with a worst displacement of "
            f"at most {opts.max_displacement:g} per unit of locator error; the best has "
            f"{goal['worst_displacement_per_unit']:.4g}", stacklevel=3)
    return cur, goal


def _pins_summary(problem: SearchProblem, found: _PinSearch, cur: np.ndarray, coacd) -> dict:
    """The plan's ``pins`` record: radius, shares of the surface, radii tried, the CoACD
    options the caller asked verification to use, whether a smaller pin is needed; the
    kit a buildable plan was tried with."""
    part, cont = problem.part, found.contactable
    pins = cont.summary(part.areas)
    pins["pin_radius_units"] = cont.radius / part.scale
    pins["radii_tried"] = found.tried
    pins["default_radius"] = problem.options.contacts.pin_radius is None
    if coacd is not None:  # the decomposition verification is to use
        from dataclasses import asdict

        pins["coacd"] = asdict(coacd)
    pins["needs_smaller_pin"] = (len(found.tried) > 1 and part.revolution is None
                                 and found.outcome.free_motion is None and (
        not bool(_quality7(problem.wall[cur]) > 0) or not any(
            t.get("kept") for t in found.trials)))
    if found.outcome.free_motion is not None:
        pins["free_motion"] = found.outcome.free_motion
    pins["radius_trials"] = found.trials
    if found.point_quality is not None:
        pins["point_quality"] = found.point_quality
    if found.mixed:  # each contact its own pin: the largest that fits there
        pins["mixed"] = True
        pins["contact_radii"] = [float(found.radii[t]) * part.scale for t in cur]
    if found.smooth:
        pins["searched_on"] = ("the smooth surface's normals: on the mesh's facets the search's "
                               "set held the facets only")
    if problem.options.contacts.buildable_from is not None:  # its builds were the kit's
        pins["kit"] = problem.kit().record()
    return pins


def plan(
    mesh_or_path,
    options: PlanOptions | None = None,
    *,
    coacd=None,
    units: str | None = None,
    remesh: str = "auto",
    body: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    layout_check: Callable | None = None,
    **flat,
) -> Plan:
    """Plan seven (or more) frictionless contacts that immobilise a part.

    Parameters
    ----------
    mesh_or_path : Part or path
        A part from :func:`fixverify.load_part`, or a mesh or STEP file (``units``,
        ``remesh`` and ``body`` apply to files, as in :func:`fixverify.load_part`).
    options : PlanOptions, optional
        Every planning option (:mod:`fixverify.planning.options`); default the defaults.
    coacd : CoacdOptions, optional
        The convex decomposition verification is to use, recorded in the plan (default:
        verification's default). Planning makes none: the contactable surface is the
        part's own (MuJoCo's tips collide with it, :mod:`fixverify.sim.patches`).
    progress : callable(done, total), optional
        Called after every chunk of visits.
    layout_check : callable(fixture, build) -> Objection or None, optional
        What the verifier will say against a fixture before any push
        (:class:`~fixverify.planning.fixture.Objection`: the reason and the contacts it
        names). ``fixverify run``, ``build`` and the gate give
        :func:`fixverify.sim.verify.scene_objection`: no pin touches MuJoCo's convex pieces
        of the part away from its contact, no support touches the part at rest. The slide
        holds a named contact where the search put it and slides the others; a plan the
        slide cannot clear gives way to the best other optimum the search met; with none
        it is kept, with the objection in ``pins["scene_objection"]`` and a warning.
        ``buildable_from``: a layout it objects to is passed over like one that does not
        build. Default: no check (the plan is made on the part's own surface alone).
    **flat
        Any option by its flat name, set on top of ``options``
        (:meth:`PlanOptions.from_flat`): ``mode`` ("refined" or "paper"), ``lam``,
        ``seed``, the finishing conditions ``target_q``, ``patience``, ``max_visits``,
        ``time_budget`` (any combination; by default every triangle is visited),
        ``accept``, ``sequence``, ``sampling``, ``kicks``; ``pin_radius`` (the part's unit;
        default PIN_RADIUS_FRACTION of its size, halved down to 1/8 of that when no form
        closure exists; 0: point contacts, as in the paper), ``allow``, ``forbid``,
        ``allowed``, ``contacts`` (7 to MAX_CONTACTS: beyond seven, the search's seven are
        kept and contacts added where they raise Q most, :func:`_add_contacts`; a thin
        plate needs eight or more); ``objective`` ("quality", "accuracy" or "bounded") and
        ``max_displacement``; ``catalogue``, the kit (a ``fixverify.catalogue/1`` TOML or a
        :class:`~fixverify.planning.hardware.Catalogue`) that ``buildable_from`` and a hole
        layout build from and check clearances with, as ``fixverify build --catalogue``
        builds the plan (default the bundled kit; such a plan records it in
        ``pins["kit"]``).

    Returns
    -------
    Plan
        The contacts, Q and Q_capped, and how the search went.

    Examples
    --------
    >>> import fixverify
    >>> from fixverify.geometry.mesh import part_from_arrays
    >>> from fixverify.shapes import cube
    >>> part = part_from_arrays(*cube(10), remesh="never")   # 1,200 triangles
    >>> p = fixverify.plan(part, pin_radius=0, kicks=5)
    >>> len(p.contacts), p.form_closure, round(p.quality, 2)
    (7, True, 0.15)
    """
    t0 = time.perf_counter()
    options = PlanOptions.from_flat(options, **flat)
    part = mesh_or_path if isinstance(mesh_or_path, Part) else load_part(
        mesh_or_path, units=units, remesh=remesh, body=body)
    ratio = _warn_free_motion(part)
    problem = SearchProblem.build(part, options, t0, progress)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        user = _user_mask(part, options.contacts)
        found = _search_pins(problem, user)
        found = _on_smooth_surface(problem, found, user) or found
    layout = _hole_layout(problem, found)
    if layout is not None:
        made = _make_hole_plan(problem, found, layout, ratio, coacd, time.perf_counter() - t0)
        return made if layout_check is None else _agreed(problem, found, made, None, layout_check)
    for w in said:  # the face search's warnings stand when no hole layout replaces it
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if options.contacts.buildable_from == "base":
        based = _base_plan(problem, found, ratio, coacd, t0, layout_check)
        if based is not None:
            return based
    cur, goal = _apply_objective(problem, found.outcome.state.cur, found)
    if options.contacts.count > 7:
        cur = _add_contacts(cur, options.contacts.count - 7, problem.wall,
                            found.contactable.mask, problem.points, found.radii,
                            options.search.seed)
    else:
        _warn_thin_plate(part, _quality7(problem.wall[cur]))

    def plan_of(tri, slid=None) -> Plan:
        # mixed pins: each contact keeps the radius of the triangle its slide started
        # from, which is another set than the search's when another start slid higher
        pins = _pins_summary(problem, found, tri if slid is None else slid.start, coacd)
        return _make_plan(problem, found.outcome, tri, ratio, pins, goal,
                          time.perf_counter() - t0, slid)

    if layout_check is not None:  # the slide's last set is asked again by _agreed
        layout_check = _asked_once(layout_check)
    objects = None if layout_check is None else _scene_objects(part, plan_of, layout_check)
    slid = _slide(problem, found, cur, goal, objects)
    made = plan_of(cur, slid)
    if slid is not None and slid.objected is not None:  # the search's set, passed over
        made.pins["scene_objection"] = _objection_record(slid.objected, slid.quality_before, True)
    return made if layout_check is None else _agreed(problem, found, made, plan_of, layout_check)


def _read_kit(given) -> Catalogue:
    """A kit as given (a Catalogue), read from a path (PlanFileError on a defect, before
    any search), or the bundled one (None)."""
    from .hardware import Catalogue

    return given if isinstance(given, Catalogue) else Catalogue.read(given)


def _asked_once(check):
    """``check`` answering a fixture without hardware it was already asked of (the same
    points, normals and radii) from what it said then: each answer compiles a MuJoCo
    scene."""
    said: dict = {}

    def asked(fixture, build):
        if build is not None:
            return check(fixture, build)
        key = (np.asarray(fixture.points).tobytes(), np.asarray(fixture.normals).tobytes(),
               np.asarray(fixture.pin_radii).tobytes())
        if key not in said:
            said[key] = check(fixture, build)
        return said[key]

    return asked


def _objection_record(reason, quality: float, passed_over: bool) -> dict:
    """``pins["scene_objection"]``: what the layout check said (``reason``), of a set of
    Q ``quality``, and whether another set was planned instead."""
    return {"reason": str(reason), "quality": float(quality), "passed_over": passed_over}


def _scene_objects(part: Part, plan_of, check):
    """The slide's ``objects`` (:func:`fixverify.planning.slide.slide`): what ``check``
    says against a slid set, the set made a plan and its fixture."""
    from .fixture import fixture_from_plan
    from .slide import Slid

    def objects(points, normals, triangles, start):
        slid = Slid(points, normals, triangles, 0.0, 0.0, 0, 0, start)
        return check(fixture_from_plan(plan_of(start, slid), part), None)

    return objects


def _agreed(problem: SearchProblem, found: _PinSearch, made: Plan, plan_of, check) -> Plan:
    """``made``, or when ``check`` objects to its fixture the best other 1-swap optimum of
    the search (at its barycentres, made a plan by ``plan_of``; None: a layout's plan,
    which has no others) that it does not object to, the objection kept in
    ``pins["scene_objection"]``; with none, ``made`` with the objection and a warning (the
    verifier will withhold its verdict: INCONCLUSIVE)."""
    from .fixture import fixture_from_plan

    part = problem.part
    why = check(fixture_from_plan(made, part), None)
    if why is None:
        return made
    cur = np.sort([c.triangle for c in made.contacts])
    if plan_of is not None and len(made.contacts) == 7 and made.objective.get("objective") == "quality":
        for q, tri, _ in found.outcome.optima:
            if np.array_equal(np.sort(tri), cur) or not q > 0:
                continue
            alt = plan_of(np.asarray(tri, dtype=np.int64))
            if check(fixture_from_plan(alt, part), None) is None:
                alt.pins["scene_objection"] = _objection_record(why, made.quality, True)
                return alt
    made.pins["scene_objection"] = _objection_record(why, made.quality, False)
    warnings.warn(f"{part.source.get('path')}: {why}, and no other plan the search met avoids "
                  "it: verification will be INCONCLUSIVE (give a lower --coacd-threshold, or "
                  "forbid the region)", stacklevel=3)
    return made


def _hole_layout(problem: SearchProblem, found: _PinSearch):
    """The face-and-two-holes layout (:mod:`fixverify.planning.layout`) when the options
    ask for it, or (``layout="auto"``) when the face search found no real fixture (no form
    closure, a free motion, or a hold on the mesh's facets only) and a layout holds the
    part; else None. A hole takes a pin only where the user allows contacts on all of its
    wall."""
    layout = problem.options.contacts.layout
    out = found.outcome
    real = out.closed and out.free_motion is None
    facets_only = real and not _real_part_holds(problem, out.state.cur)
    if layout == "faces" or (layout == "auto" and real and not facets_only):
        if facets_only:
            _warn_facets_only(problem)
        return None
    from .layout import plan_hole_layout

    part = problem.part
    holes = _user_holes(problem, found)
    result = plan_hole_layout(part, holes, problem.frame, problem.wall, found.contactable.mask,
                              found.radii, problem.options.search.seed, _kit_pins_fit(problem, found),
                              _kit_clearance(problem))
    if layout == "holes" and result is None:
        raise OptionError(
            f"{part.source.get('path')}: layout='holes' needs two holes with parallel axes "
            "that pins enter from one side, or one hole and faces for stops on its profile "
            f"({len(holes)} holes found where contacts are allowed: fixverify plan --holes "
            "lists them); plan on its faces (layout='faces') or design a fixture of your own")
    if result is None or (layout == "auto" and not result.quality > 0):
        if facets_only:
            _warn_facets_only(problem)
        return None
    if problem.options.objective.objective != "quality":
        warnings.warn(f"{part.source.get('path')}: the face-and-two-holes layout optimises Q; "
                      f"objective={problem.options.objective.objective!r} applies to face plans",
                      stacklevel=4)
    return result


def _user_holes(problem: SearchProblem, found: _PinSearch) -> list:
    """The part's holes (:func:`fixverify.geometry.holes.find_holes`) whose whole wall the
    user allows contacts on."""
    from ..geometry.holes import find_holes

    user = found.contactable.allowed
    return [h for h in find_holes(problem.part) if user[list(h.triangles)].all()]


def _built_hole_plan(problem: SearchProblem, found: _PinSearch, ratio: float, coacd, t0: float,
                     check=None) -> Plan | None:
    """For a part with no pose for a 3-2-1: the plan of its face-and-holes layout (two
    holes, or one and profile stops: :mod:`fixverify.planning.layout`) when its hardware
    builds and loads (and ``check`` does not object); else None."""
    from .layout import plan_hole_layout

    part = problem.part
    layout = plan_hole_layout(part, _user_holes(problem, found), problem.frame, problem.wall,
                              found.contactable.mask, found.radii, problem.options.search.seed,
                              _kit_pins_fit(problem, found), _kit_clearance(problem))
    if layout is None or not layout.quality > 0:
        return None
    p = _make_hole_plan(problem, found, layout, ratio, coacd, time.perf_counter() - t0)
    return p if _builds(p, part, problem.kit(), check)[0] else None


def _hole_plan_instead(problem: SearchProblem, found: _PinSearch, ratio: float, coacd,
                       t0: float, check, base) -> Plan | None:
    """The face-and-holes layout in place of the 3-2-1 ``base`` when the 3-2-1 does not
    build, or does not stand on the part's largest rest face and the hole layout builds
    standing on a larger one (a casting: its drafted walls take no side locator a part
    lowered onto its machined base could pass, so its 3-2-1 stood on its side or upside
    down, where a toolmaker stands it on the base and two bolt holes, as a 3-2-1 on a
    smaller rest face gives way to one on a larger); None where the 3-2-1 stays. The plan records
    the 3-2-1 it was made instead of (``pins["instead_of"]``)."""
    from .buildable import larger_rest, rest_area

    part = problem.part
    rest = (problem.frame[0], problem.frame[1], part.areas)
    largest = max(part.datum_directions, key=lambda d: rest_area(*rest, d))
    if base.built and not larger_rest(*rest, largest, base.up):
        return None
    held = _built_hole_plan(problem, found, ratio, coacd, t0, check)
    if held is None:
        return None
    up = held.pins["hole_pins"][0]["direction"]  # its plate is square to the pins' way in
    if base.built and not larger_rest(*rest, up, base.up):
        return None
    if base.built:
        why = "the 3-2-1 does not stand on the part's largest rest face, the hole layout does"
    else:
        why = f"no 3-2-1 layout tried builds ({base.build_said})"
        warnings.warn(f"{part.source.get('path')}: {why}; the plan is the {held.pins['layout']} "
                      "layout, which builds", stacklevel=4)
    held.pins["instead_of"] = {"layout": "3-2-1 from the base", "quality": float(base.quality),
                               "up": list(map(float, base.up)), "builds": bool(base.built),
                               "why": why}
    return held


def _builds(p: Plan, part, kit, check=None) -> tuple[bool, str, tuple[int, ...]]:
    """(whether the plan's fixture builds from ``kit`` and loads, and ``check``
    does not object to it; what the build or the check said; the contacts whose hardware
    the build's interferences name)."""
    from .fixture import fixture_from_plan
    from .hardware import build_fixture

    f = fixture_from_plan(p, part)
    b = build_fixture(f, kit)
    why = check(b.fixture_of(f), b) if b.ok and check is not None else None
    named = tuple(k for k, name in enumerate(f.names) if name in b.culprits)
    return b.ok and why is None, why or _build_said(b), named


def _base_plan(problem: SearchProblem, found: _PinSearch, ratio: float, coacd, t0: float,
               check=None) -> Plan | None:
    """The plan of the best 3-2-1 layout whose hardware builds from a base plate
    (:mod:`fixverify.planning.buildable`); its roles and the plate's up in ``pins``, the
    layouts tried beside them. A part with none that builds gets the reason as a warning;
    one with no pose that has the faces for a 3-2-1, or whose faces no pins can hold (the
    pin search found a free motion: a 3-2-1 is pins on the same surface, so none is tried),
    gets None (and the warning), and plan() makes the plan Q likes as without the option."""
    from .buildable import plan_base_layout

    part, opts = problem.part, problem.options
    where = part.source.get("path")
    search7 = found.outcome.state.cur
    if found.outcome.free_motion is not None:  # a 3-2-1 is pins on the same surface
        warnings.warn(f"{where}: buildable_from='base' tried no 3-2-1: no pins on its faces can "
                      f"hold this part ({found.outcome.free_motion}); the plan is the one Q likes",
                      stacklevel=3)
        return None

    def pins_of(tri, roles, up) -> dict:
        pins = _pins_summary(problem, found, search7, coacd)
        pins.update(layout="3-2-1 from the base", roles=list(roles), up=list(map(float, up)))
        if found.mixed:
            pins["contact_radii"] = [float(found.radii[t]) * part.scale for t in tri]
        return pins

    def build(tri, roles, up):
        if not _real_part_holds(problem, tri):  # as verification would fail it: passed over
            return False, ("its contacts hold the mesh's facets only (a round face's facets stop "
                           "a turn the real face lets free)"), ()
        return _builds(_make_plan(problem, found.outcome, tri, ratio, pins_of(tri, roles, up),
                                  {"objective": "quality"}, 0.0), part, problem.kit(), check)

    if opts.objective.objective != "quality":
        warnings.warn(f"{where}: buildable_from='base' optimises Q of the 3-2-1; "
                      f"objective={opts.objective.objective!r} applies to other plans", stacklevel=3)
    reach = _kit_pins_fit(problem, found)

    datum = found.contactable.mask.copy()  # a 3-2-1 locates on planes: flat discs only,
    on = np.flatnonzero(datum)  # and on a STEP part its plane faces (a B-spline profile is
    datum[on] = flat_discs(part, on, found.radii[on])  # flat to 2 deg in places, no datum)
    if part.face_ids is not None and part.cad_faces is not None:
        plane = np.array([f.get("type") == "plane" for f in part.cad_faces], dtype=bool)
        ids = part.face_ids
        datum &= np.where(ids >= 0, plane[np.clip(ids, 0, None)], True)  # no face: its disc
    state = found.outcome.state
    pins_q = state.q if state.istate[_FC] else 0.0  # the pins' plan Q likes
    least = PIN_Q_FLOOR * pins_q  # below it a 3-2-1's Q is rounding (a facet of a round end)
    base = plan_base_layout(problem.frame, problem.wall, datum, found.radii,
                            opts.search.seed, opts.contacts.count, build, reach, part.areas,
                            part.datum_axes, least, clamps_on=found.contactable.mask)
    if base is None or not base.quality > least:  # a layout on its holes, else the plan Q likes
        missing = ("found no pose with faces for a 3-2-1 (three rests, two side and one end "
                   "locator along the part's datum axes)" if base is None else
                   f"found no 3-2-1 that holds (its best Q {base.quality:.3g} is below "
                   f"{100 * PIN_Q_FLOOR:g} % of the pins' Q {pins_q:.3g})")
        held = _built_hole_plan(problem, found, ratio, coacd, t0, check)
        if held is not None:
            warnings.warn(f"{where}: buildable_from='base' {missing}; the plan is the "
                          f"{held.pins['layout']} layout, which builds", stacklevel=3)
            return held
        warnings.warn(f"{where}: buildable_from='base' {missing}, and no layout on its holes "
                      "builds; the plan is the one Q likes, whose hardware fixverify build "
                      "lays out and checks (where it does not build, design a fixture of your own)",
                      stacklevel=3)
        return None
    held = _hole_plan_instead(problem, found, ratio, coacd, t0, check, base)
    if held is not None:
        return held
    if not base.built:
        warnings.warn(f"{where}: no 3-2-1 layout tried builds from a base plate ({base.build_said}); "
                      "the plan is the best by Q: see fixverify build's report", stacklevel=3)
    if base.quality > 0 and not _real_part_holds(problem, base.triangles):
        _warn_facets_only(problem)
    pins = pins_of(base.triangles, base.roles, base.up)
    pins.update(side=list(base.side), end=list(base.end), builds=base.built,
                layouts_tried=list(base.tried))
    return _make_plan(problem, found.outcome, base.triangles, ratio, pins, {"objective": "quality"},
                      time.perf_counter() - t0)


def _kit_pins_fit(problem: SearchProblem, found: _PinSearch):
    """``reach(triangles, up=None) -> bool array``: the kit's pin keeps its
    clearance from the part at each triangle (:func:`fixverify.planning.hardware.pins_clear`);
    with a pose ``up``, its support from that pose's plate does
    (:func:`fixverify.planning.hardware.supports_clear`)."""
    from .hardware import pins_clear, supports_clear

    part, kit = problem.part, problem.kit()
    scale = part.scale if part.unit_vertices is not None else 1.0

    def reach(tri, up=None):
        args = (part, problem.frame[0][tri] * scale, problem.frame[1][tri], found.radii[tri] * part.scale)
        return pins_clear(*args, catalogue=kit) if up is None else supports_clear(*args, up, kit)

    return reach


def _kit_clearance(problem: SearchProblem) -> float:
    """The kit's clearance in the planning frame's numbers: a hole layout's rests keep their
    posts that far from the hole pins' (:func:`layout._clear_of_pins`)."""
    part = problem.part
    scale = part.scale if part.unit_vertices is not None else 1.0
    return problem.kit().clearance / scale


def _build_said(b) -> str:
    """A build's result in a line: "builds", its first interference, or why it cannot load."""
    if b.interferences:
        return b.interferences[0]
    if b.loading is None:
        return "no loading direction: " + "; ".join(why for _, why in b.loading_tried[:2])
    return "builds"


def _warn_facets_only(problem: SearchProblem) -> None:
    warnings.warn(
        f"{problem.part.source.get('path')}: the plan holds the mesh's facets only: with the "
        "normals of the smooth surface they stand for, its contacts leave the part (nearly) "
        "free (pins on neighbouring facets of a round face stop a turn the real face lets "
        f"free; Q there is below {SMOOTH_Q_SHARE:g} of Q on the facets). Verification will "
        "fail it; plan on its holes (--layout holes), export it as STEP, or design a fixture "
        "of your own", stacklevel=4)


def _on_smooth_surface(problem: SearchProblem, found: _PinSearch, user: np.ndarray):
    """When the search's set holds the mesh's facets only (an STL's round faces, whose
    facets stop a turn the real faces let free), the search made again on the normals of
    the smooth surface the mesh stands for (:func:`fixverify.geometry.surfaces.
    smooth_normals`): of its set and the other optima it met (``optima``), the one that
    closes on the facets and holds the real part too, with the highest Q on both (the
    smaller of the two); made and judged on the facets, as every mesh plan is. None when
    no such set. A keyed shaft's STL: the facets of its round faces held it at Q 0.021 and
    the real shaft at 6e-5; on the smooth normals the search finds its keyway (its best
    set there, Q 0.0128, does not close on the facets; its fourth, 0.0127, does at 0.0105)."""
    out = found.outcome
    if not (out.closed and out.free_motion is None) or _real_part_holds(problem, out.state.cur):
        return None
    from ..geometry.surfaces import smooth_normals

    part = problem.part
    centroids, _, lam, reference = problem.frame
    normals = smooth_normals(part, part.centroids, np.arange(part.triangle_count))
    wall = np.ascontiguousarray(contact_wrenches(centroids, normals, lam, reference))
    norm = np.linalg.norm(wall, axis=1)
    smooth = replace(problem, frame=(centroids, normals, lam, reference), wall=wall,
                     wall_norm=norm, big=2.0 * float(norm.max()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the facets' search has said what it found
        again = _search_pins(smooth, user)
    kept = again.outcome
    if not (kept.closed and kept.free_motion is None):
        return None
    best, best_q = None, 0.0
    for cur in [kept.state.cur] + [c for _, c, _ in kept.optima]:
        state = SearchState.start(problem, cur)  # on the facets, as the plan is made
        if not (state.istate[_FC] and state.q > 0) or not _real_part_holds(problem, cur):
            continue
        q = min(state.q, float(_quality7(smooth.wall[cur])))
        if q > best_q:
            best, best_q = state, q
    if best is None:
        return None
    best.istate[1:] = kept.state.istate[1:]  # the search's counts
    kept.state = best
    return replace(again, smooth=True)


def _real_part_holds(problem: SearchProblem, cur: np.ndarray) -> bool:
    """The contacts ``cur`` (the search's seven, a layout's more) hold on the smooth
    surface the mesh stands for too (their Q with
    :func:`fixverify.geometry.surfaces.smooth_normals` at least SMOOTH_Q_SHARE of their Q
    on the facets), not on a round rim's facets only."""
    from ..geometry.surfaces import smooth_normals

    part = problem.part
    centroids, _, lam_frame, reference = problem.frame
    q = _quality7(problem.wall[cur]) if len(cur) == 7 else quality_of_wrenches(problem.wall[cur])
    smooth = smooth_normals(part, part.centroids[cur], cur)
    return quality(centroids[cur], smooth, lam_frame, reference) >= SMOOTH_Q_SHARE * q


def _make_hole_plan(problem: SearchProblem, found: _PinSearch, layout, ratio: float, coacd,
                    seconds: float) -> Plan:
    """The Plan of a face-and-two-holes layout: its face contacts at their barycentres with
    the plan's pins, then each pin's wall contacts (named after it), Q of them all; the
    face search's statistics, and the layout in ``pins``."""
    from ..geometry.remesh import closest_points

    part = problem.part
    centroids, normals, lam_frame, reference = problem.frame
    scale = part.scale if part.unit_vertices is not None else 1.0
    faces = layout.faces
    walls_of = [p.contacts() for p in layout.pins]
    hole_pts = np.vstack([pts for pts, _ in walls_of])
    hole_nrm = np.vstack([nrm for _, nrm in walls_of])
    _, walls, _ = closest_points(hole_pts, part.vertices, part.faces)
    owner = [p for p, (pts, _) in zip(layout.pins, walls_of) for _ in pts]
    wq = assess(np.vstack([centroids[faces], hole_pts / scale]),
                np.vstack([normals[faces], hole_nrm]), lam_frame, reference)
    contacts = tuple(
        Contact(int(t), tuple(map(float, centroids[t] * scale)), tuple(map(float, normals[t])),
                *part.surface_of(int(t))) for t in faces
    ) + tuple(
        Contact(int(t), tuple(map(float, p)), tuple(float(x) + 0.0 for x in n),
                *part.surface_of(int(t)), hole=name)
        for t, p, n, name in zip(walls, hole_pts, hole_nrm, (o.name for o in owner))
    )
    pins = _pins_summary(problem, found, found.outcome.state.cur, coacd)
    pins["layout"] = "face and two holes" if len(layout.pins) == 2 else "face, a hole and profile stops"
    pins["hole_pins"] = [p.as_dict() for p in layout.pins]
    pins["hole_pairs_tried"] = list(layout.tried)
    pins["kit"] = problem.kit().record()  # the layout's clearances were the kit's
    pins["contact_radii"] = ([float(found.radii[t]) * part.scale for t in faces]
                             + [p.pin_radius for p in owner])
    pins.pop("needs_smaller_pin", None)
    stats, trace_visit, trace_quality = _search_stats(problem, found.outcome, wq.quality, seconds)
    mesh_info = dict(part.source)
    mesh_info["free_motion_ratio"] = ratio
    return Plan(mesh=mesh_info, lam=float(problem.lam), lam_option=problem.options.objective.lam_option,
                rho=float(part.rho), reference_point=tuple(map(float, part.center_mass)),
                quality=float(wq.quality), quality_capped=float(wq.quality_capped),
                form_closure=bool(wq.form_closure), contacts=contacts, search=stats,
                trace_visit=trace_visit, trace_quality=trace_quality, pins=pins,
                objective={"objective": "quality"})


def _slide(problem: SearchProblem, found: _PinSearch, cur: np.ndarray, goal: dict,
           objects=None):
    """Refined mode's last step on a seven-contact form-closure set optimised for Q: the
    contacts slid together on their flat faces (:mod:`fixverify.planning.slide`), clear of
    what ``objects`` names."""
    opts = problem.options
    if (not opts.search.slide or not opts.search.best_of_all or len(cur) != 7
            or goal.get("objective") != "quality" or problem.out_of_time()
            or not found.outcome.state.istate[_FC] or not _quality7(problem.wall[cur]) > 0):
        return None
    from .slide import slide

    starts = [cur] + [c for _, c, _ in found.outcome.optima
                      if not np.array_equal(np.sort(c), np.sort(cur))]
    return slide(problem.part, problem.frame, starts[:SLIDE_STARTS], found.radii,
                 found.contactable.allowed, problem.approach(), problem.frame[2], objects)


#: A pin radius's form closure with Q at or above this fraction of the largest contact
#: wrench (lam = auto: of order 1) is a real fixture without more ado (_QualityFloor).
PIN_Q_SURE = 0.01
#: Below PIN_Q_SURE, a pin radius's Q must reach this fraction of the point-contact Q of
#: the same surface, or the next smaller radius is tried (_QualityFloor): pins give 68-96 %
#: of the point Q on the corpus, 7 % on the 3 mm plate; 7e-7 of 0.166 is rounding.
PIN_Q_FLOOR = 0.01
#: Kicks of the point-contact search that sets the floor (a reference, not the plan).
FLOOR_KICKS = 5

#: Candidate triangles for the contacts added beyond seven (drawn with the plan's seed).
ADD_POOL = 300


def _add_contacts(cur, extra: int, wall, allowed, points, radii, seed: int) -> np.ndarray:
    """The set ``cur`` with ``extra`` contacts more: each added where it raises Q most,
    then one pass swapping each contact for the pool's best (pin spacing kept; Q compared
    after rounding to EQUAL_Q_RTOL, ties to the lower triangle index)."""
    from .layout import add_and_swap

    where = np.flatnonzero(allowed)
    rng = np.random.default_rng([seed, 7919])
    pool = np.sort(rng.choice(where, size=min(ADD_POOL, len(where)), replace=False))
    out, q = add_and_swap(wall, pool, points, radii, cur, extra, 1)
    if out is None:
        raise OptionError(f"contacts={len(cur) + extra}: no room for contact {q + 1} at the pin "
                          "spacing (2 pin radii); give fewer contacts or a smaller --pin-radius")
    return np.array(out, dtype=np.int64)


def principal_extents(part: Part) -> np.ndarray:
    """(3,) extents of the part along its principal axes of inertia, largest first,
    metres."""
    _, axes = np.linalg.eigh(np.asarray(part.inertia, dtype=np.float64))
    x = (part.vertices - part.center_mass) @ axes
    return np.sort(x.max(axis=0) - x.min(axis=0))[::-1]


def _warn_thin_plate(part: Part, q: float) -> None:
    """A plate held weakly by seven contacts: say why, and what holds it (THIN_PLATE_RATIO)."""
    ext = principal_extents(part)
    if not (0 < q < THIN_PLATE_Q and ext[2] < THIN_PLATE_RATIO * ext[0]):
        return
    unit = part.source.get("units") or "m"
    warnings.warn(
        f"{part.source.get('path')}: a thin plate ({ext[2] / part.scale:.3g} of "
        f"{ext[0] / part.scale:.4g} {unit}): seven frictionless contacts hold it only through "
        f"the edge pins' offset from its mid-plane (Q = {q:.2g}); its in-plane and out-of-plane "
        "motions need four contacts each: plan nine (--contacts 9), or design a 3-2-1 with "
        "clamps in a fixture file and verify that (fixverify verify --fixture FILE)", stacklevel=3)


def _trace_summary(trace: np.ndarray, visits: int, final_q: float):
    """(visits where Q changed, Q from then on, visits to 90 % of the final Q, Q after
    10 % of the visits) from the per-visit trace (visits,) float."""
    tv = np.arange(1, visits + 1)
    valid = ~np.isnan(trace)  # before the first seven contactable samples: no set yet
    tq = trace[valid]
    tvis = tv[valid]
    change = np.ones(len(tq), bool)
    change[1:] = tq[1:] != tq[:-1]
    change[-1] = True
    v90 = None
    if final_q > 0:
        hit = np.nonzero(trace[6:] >= 0.9 * final_q)[0]
        v90 = int(hit[0] + 7) if hit.size else int(visits)
    q10 = None
    k10 = max(7, int(math.ceil(0.1 * visits)))
    if k10 <= visits and not np.isnan(trace[k10 - 1]):
        q10 = float(trace[k10 - 1])
    return tvis[change].astype(np.int64), tq[change].astype(np.float64), v90, q10


def _search_stats(problem: SearchProblem, out: SearchOutcome, quality_final: float,
                  seconds: float, slid=None):
    """(SearchStats, trace visits, trace Q) of the search ``out`` whose plan ends at
    ``quality_final`` (after the slide ``slid``, when one was made)."""
    trace_visit, trace_quality, v90, q10 = _trace_summary(out.trace, out.visits, quality_final)
    s = problem.options.search
    stats = SearchStats(
        mode=s.mode, seed=s.seed, visits=int(out.visits), changes=out.state.changes,
        visits_to_90pct=v90, quality_at_10pct=q10, seconds=float(seconds), stop=out.stop,
        accept=s.accept, sequence=s.sequence, sampling=s.sampling,
        refine_passes=out.refine_passes, refine_changes=out.refine_changes,
        quality_after_sweep=out.quality_after_sweep,
        kicks=int(out.kicks_made), kicks_kept=int(out.kicks_kept), stalled=bool(out.stalled),
        joint_steps=int(out.joint_steps), slide_steps=0 if slid is None else slid.steps,
        slid=0 if slid is None else slid.moved,
        quality_before_slide=None if slid is None else float(slid.quality_before),
        slide_held=() if slid is None else tuple(slid.held),
    )
    return stats, trace_visit, trace_quality


def _make_plan(problem: SearchProblem, out: SearchOutcome, cur: np.ndarray,
               free_motion_ratio: float, pins: dict, goal: dict, seconds: float,
               slid=None) -> Plan:
    """The Plan of the contacts ``cur`` (k,) int64 at their barycentres, or where the
    slide took them (``slid``), evaluated exactly in the planning frame, with the search's
    statistics and trace."""
    part, opts = problem.part, problem.options
    centroids, normals, lam_frame, reference = problem.frame
    if slid is None:
        at, normal_at = centroids[cur], normals[cur]
    else:
        cur, at, normal_at = slid.triangles, slid.points, slid.normals
    wq = assess(at, normal_at, lam_frame, reference)
    stats, trace_visit, trace_quality = _search_stats(problem, out, wq.quality, seconds, slid)
    metres = at * part.scale if part.unit_vertices is not None else at
    contacts = tuple(
        Contact(int(t), tuple(map(float, p)), tuple(map(float, nv)), *part.surface_of(int(t)))
        for t, p, nv in zip(cur, metres, normal_at)
    )
    mesh_info = dict(part.source)
    mesh_info["free_motion_ratio"] = free_motion_ratio
    return Plan(
        mesh=mesh_info,
        lam=float(problem.lam),
        lam_option=opts.objective.lam_option,
        rho=float(part.rho),
        reference_point=tuple(map(float, part.center_mass)),
        quality=float(wq.quality),
        quality_capped=float(wq.quality_capped),
        form_closure=bool(wq.form_closure),
        contacts=contacts,
        search=stats,
        trace_visit=trace_visit,
        trace_quality=trace_quality,
        pins=pins,
        objective=dict(goal),
    )
