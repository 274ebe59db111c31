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
from dataclasses import dataclass, field
from typing import Callable

import numba
import numpy as np

from ..errors import OptionError
from ..geometry.mesh import Part, load_part
from ..geometry.sampling import ORDERS, SurfaceSampler
from ..geometry.wrench import (
    _gram_rows,
    _interior_quality,
    _objective7_s,
    _quality7,
    _simplex_state,
    _swap_qualities,
    assess,
    contact_wrenches,
)
from ..tolerances import EQUAL_Q_RTOL, FREE_MOTION_RTOL, THIN_PLATE_Q, THIN_PLATE_RATIO
from .pins import (
    PIN_RADIUS_FLOOR,
    PIN_RADIUS_FRACTION,
    allowed_mask,
    contactable,
    on_collision_surface,
    spaced,
)

__all__ = ["MODES", "Contact", "Plan", "SearchStats", "StopReason", "plan", "resolve_lam"]

MODES = ("refined", "paper")
ACCEPT = ("equal", "strict")
SEQUENCES = ("surface", "random")

#: Visits handed to the compiled sweep at a time: ~10-30 ms of work, the granularity of
#: the progress bar, the time budget and Ctrl-C.
CHUNK = 512

#: Refinement accepts a swap only when it raises Q by more than this fraction, so that
#: rounding-level "gains" cannot cycle.
REFINE_MIN_GAIN = 1e-12
REFINE_MAX_PASSES = 200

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
#: Measured at lam = 100, 10 seeds, fps sampling (scripts: see DEFAULT_SAMPLING): cube
#: 0.3296 (30 kicks, 0.9 s), 0.3304 (60, 2.2 s), 0.3308 (100, 2.8 s); sausage 0.3068,
#: 0.3086, 0.3105. 60 matches the literal order with 30 kicks (cube 0.3304 in 3.4 s,
#: sausage 0.2992 in 2.8 s) in less time. Each kick costs a few passes over all
#: triangles, hence fewer on huge meshes.
DEFAULT_KICKS = 60
DEFAULT_KICKS_LARGE = 5

#: Sampling order by mode. The paper mode takes the order that reproduces the paper's
#: published results (cube, lam = 100, 30 seeds: 0.286 +/- 0.011 farthest against the
#: paper's 0.282 +/- 0.020; literal 0.242). The refined mode's 1-swap passes and kicks make
#: the order matter little (30 kicks, 10 seeds: cube 0.3301 farthest, 0.3296 fps, 0.3304
#: literal; sausage 0.3063, 0.3068, 0.2992), so it takes fps, whose pruned search costs
#: milliseconds where the exact orders cost a full BFS a visit, and spends the time saved
#: on kicks (DEFAULT_KICKS).
DEFAULT_SAMPLING = {"paper": "farthest", "refined": "fps"}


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
    def wrenches(self) -> np.ndarray:
        """(k, 6) float contact wrenches in the plan's lam metric."""
        return contact_wrenches(self.points, self.normals, self.lam, self.reference_point)


# --------------------------------------------------------------------------------------
# Compiled sweep
# --------------------------------------------------------------------------------------

# integer state slots
_FC, _CHANGES, _LAST_GAIN, _VISIT = 0, 1, 2, 3


@numba.njit(cache=True)
def _refactor(w, ainv, gram, big):
    """Factor the current set; returns (status, objective) (objective = Q under form
    closure; see ``_objective7_s`` otherwise)."""
    status = _simplex_state(w, ainv)
    if status == 1:
        _gram_rows(ainv, gram)
        return status, _interior_quality(ainv)
    return status, _objective7_s(w, np.empty((7, 7)), np.empty((7, 7)), big)


@numba.njit(cache=True, nogil=True)
def _sweep(wall, wall_norm, cand, best_of_all, accept_equal, min_gain, cur, w, wn, ainv,
           gram, qstate, istate, trace, target, patience, big, allowed, cpts, sep2):
    """Visit the triangles ``cand`` in order, updating the current set in place.

    Only triangles with ``allowed[j]`` may become contacts, and a contact may not come
    closer than sqrt(``sep2``) to another (``cpts`` (f, 3): contact points; pins of radius
    r keep 2 r apart): a candidate within that distance of one contact may only replace
    that one, of two or more none.

    ``qstate[0]`` is the current objective (Q under form closure; below -``big`` for a set
    whose hull has no interior, see ``_objective7_s``); ``istate`` holds (form-closure flag, changes, visit of
    the last gain, visit count). ``trace[t]`` receives Q after visit t. Stops early when
    Q >= target or the visits since the last gain reach ``patience`` (> 0). Returns the
    number of candidates processed.
    """
    out = np.empty(7)
    trial = np.empty((7, 6))
    s_inv = np.empty((7, 7))
    s_a = np.empty((7, 7))
    for t in range(cand.shape[0]):
        j = cand[t]
        istate[_VISIT] += 1
        member = False
        for k in range(7):
            if cur[k] == j:
                member = True
        qcur = qstate[0]
        clash = -1
        nclash = 0
        if not member and allowed[j] and sep2 > 0.0:
            for k in range(7):
                d2 = 0.0
                for r in range(3):
                    e = cpts[j, r] - cpts[cur[k], r]
                    d2 += e * e
                if d2 < sep2:
                    nclash += 1
                    clash = k
        if not member and allowed[j] and nclash <= 1:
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
                    if out[i] > out[bi]:
                        bi = i
            else:
                # eq. (1): the contact whose wrench direction is closest to the new one
                bi = 0
                bc = -np.inf
                for i in range(7):
                    s = 0.0
                    for r in range(6):
                        s += w[i, r] * wj[r]
                    s /= wn[i]
                    if s > bc:
                        bc = s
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
            if qn > qcur + min_gain or (
                accept_equal and qn >= qcur - EQUAL_Q_RTOL * abs(qcur)
            ):
                cur[bi] = j
                for r in range(6):
                    w[bi, r] = wj[r]
                wn[bi] = nj
                status, q = _refactor(w, ainv, gram, big)
                istate[_FC] = 1 if status == 1 else 0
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
# Driver
# --------------------------------------------------------------------------------------


def _refine(wall, wall_norm, cur, w, wn, ainv, gram, qstate, istate, target, big, where, geo):
    """1-swap local search over the triangles ``where`` until a full pass changes nothing.

    Returns (passes, changes). Strict gains only (REFINE_MIN_GAIN), so it terminates.
    """
    everything = where
    scratch = np.empty(len(where))
    passes = changes = 0
    for _ in range(REFINE_MAX_PASSES):
        before = int(istate[_CHANGES])
        gain = REFINE_MIN_GAIN * max(abs(float(qstate[0])), 1e-300)
        _sweep(wall, wall_norm, everything, True, False, gain, cur, w, wn, ainv, gram,
               qstate, istate, scratch, target, 0, big, *geo)
        passes += 1
        made = int(istate[_CHANGES]) - before
        changes += made
        if made == 0 or qstate[0] >= target:
            break
    return passes, changes


def _separated(points, cur, i, tri, sep2) -> bool:
    """Is ``tri`` at least sqrt(sep2) from every contact of ``cur`` but the i-th?"""
    if sep2 <= 0.0:
        return True
    others = np.delete(cur, i)
    d = points[others] - points[tri]
    return bool(np.all(np.einsum("ij,ij->i", d, d) >= sep2))


def _initial_set(take, allowed, points, sep2, total):
    """The first seven samples that are allowed and pairwise sqrt(sep2) apart, and how many
    samples that took; (None, taken) when the first ``total`` samples hold no seven."""
    chosen: list[int] = []
    taken = 0
    while len(chosen) < 7 and taken < total:
        batch = take(1)  # one at a time: what is not chosen here is still swept next
        if len(batch) == 0:
            break
        taken += 1
        j = int(batch[0])
        if allowed[j] and all(float(np.sum((points[j] - points[c]) ** 2)) >= sep2
                              for c in chosen):
            chosen.append(j)
    if len(chosen) < 7:
        return None, taken
    return np.array(chosen, dtype=np.int64), taken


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


def _check_positive(name, value, integer=True):
    if value is None:
        return None
    try:
        v = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name}={value!r}: give a positive number") from None
    if (integer and v != value) or not (v > 0) or (not integer and not math.isfinite(v)):
        raise OptionError(f"{name}={value!r}: give a positive {'integer' if integer else 'number'}")
    return v


def plan(
    mesh_or_path,
    *,
    mode: str = "refined",
    lam="auto",
    seed: int = 0,
    target_q: float | None = None,
    patience: int | None = None,
    max_visits: int | None = None,
    time_budget: float | None = None,
    accept: str = "equal",
    sequence: str = "surface",
    sampling: str | None = None,
    pin_radius: float | None = None,
    allow=None,
    forbid=None,
    allowed=None,
    coacd=None,
    use_cache: bool = True,
    units: str | None = None,
    remesh: str = "auto",
    body: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    kicks: int | None = None,
    objective: str = "quality",
    max_displacement: float | None = None,
    contacts: int = 7,
) -> Plan:
    """Plan seven (or ``contacts``) frictionless contacts that immobilise a part.

    Parameters
    ----------
    mesh_or_path : Part or path
        A part from :func:`fixverify.load_part`, or a mesh or STEP file (``units``,
        ``remesh`` and ``body`` apply to files, as in :func:`fixverify.load_part`).
    mode : {"refined", "paper"}
        "paper" is the paper's method exactly; "refined" (default) is ours, see module doc.
    lam : "auto" or float
        Torque weight; "auto" = 1 / rho makes Q unit- and pose-invariant.
    seed : int
        First sample and tie-breaks of the sampling.
    target_q, patience, max_visits, time_budget :
        Finishing conditions, any combination; by default every triangle is visited.
    accept : {"equal", "strict"}
        Replace when Q does not drop (the paper's counts), or only when it rises.
    sequence : {"surface", "random"}
        The paper's uniform surface sequence, or a random order (the paper's baseline).
    sampling : {"farthest", "literal", "fps"}, optional
        Order of the surface sequence (:mod:`fixverify.geometry.sampling`): ``farthest``
        (U first, ties by V; reproduces the paper's results), ``literal`` (V first, as the
        paper's Steps 3-4 read) or ``fps`` (U only, ties at random; a pruned search that is
        hundreds of times faster). Default: DEFAULT_SAMPLING of the mode.
    pin_radius : float, optional
        Radius of the locator pins, in the part's own unit (the file's numbers); every
        contact is then a pin that fits (:mod:`fixverify.planning.pins`), pins keep 2 r
        apart. Default PIN_RADIUS_FRACTION of the part's size, halved down to 1/8 of that
        when no form closure exists (thin parts need thin pins). 0: point contacts, as in
        the paper.
    allow, forbid : list of dict, optional
        Regions where contacts may (only) go, and where they may not: CAD faces, boxes in
        the part's unit, normal cones (:func:`fixverify.planning.pins.region_mask`).
    allowed : (f,) bool, optional
        Triangles the user permits as contacts (default all), combined with the regions.
    coacd : CoacdOptions, optional
        The convex decomposition that verification will use (default options; cached):
        with pins, only triangles it reproduces are contactable.
    progress : callable(done, total), optional
        Called after every chunk of visits.
    kicks : int, optional
        Refined mode: iterated-local-search kicks after the 1-swap optimum (default 60,
        5 above LARGE_MESH triangles, none for a body of revolution from the B-rep, where
        no set has Q > 0 and kicks only search a plateau: 8.1 s against 0.5 s on the
        corpus shaft); 0 turns them off.
    contacts : int
        Contacts in the plan, 7 (default, the paper) to MAX_CONTACTS. Beyond seven, the
        search's seven are kept and contacts are added one at a time where they raise Q
        most, then each swapped for a better one (:func:`_add_contacts`): a thin plate
        needs eight or more (its in-plane and out-of-plane motions four each).
    objective : {"quality", "accuracy", "bounded"}
        What to optimise (:mod:`fixverify.planning.objective`): Q (default, the paper),
        the locating accuracy (worst part displacement per unit of locator error), or Q
        among sets whose worst displacement per unit error is at most ``max_displacement``.

    Returns
    -------
    Plan
    """
    t0 = time.perf_counter()
    _check_objective(objective, max_displacement)
    if mode not in MODES:
        raise OptionError(f"mode={mode!r}: choose one of {', '.join(MODES)}")
    if accept not in ACCEPT:
        raise OptionError(f"accept={accept!r}: choose one of {', '.join(ACCEPT)}")
    if sequence not in SEQUENCES:
        raise OptionError(f"sequence={sequence!r}: choose one of {', '.join(SEQUENCES)}")
    if sampling is None:
        sampling = DEFAULT_SAMPLING[mode]
    if sampling not in ORDERS:
        raise OptionError(f"sampling={sampling!r}: choose one of {', '.join(ORDERS)}")
    patience = _check_positive("patience", patience)
    max_visits = _check_positive("max_visits", max_visits)
    time_budget = _check_positive("time_budget", time_budget, integer=False)
    if target_q is not None:
        target_q = float(target_q)
        if not math.isfinite(target_q):
            raise OptionError(f"target_q={target_q!r}: give a finite number")
    try:
        seed = int(seed)
    except (TypeError, ValueError):
        raise OptionError(f"seed={seed!r}: give an integer") from None
    part = mesh_or_path if isinstance(mesh_or_path, Part) else load_part(
        mesh_or_path, units=units, remesh=remesh, body=body
    )
    if kicks is None:
        kicks = DEFAULT_KICKS if part.triangle_count <= LARGE_MESH else DEFAULT_KICKS_LARGE
        if part.revolution is not None:
            kicks = 0
    kicks = int(kicks)
    if kicks < 0:
        raise OptionError(f"kicks={kicks}: give 0 or a positive count")
    if isinstance(contacts, bool) or not isinstance(contacts, (int, np.integer)) or not (
            7 <= contacts <= MAX_CONTACTS):
        raise OptionError(f"contacts={contacts!r}: give a whole number from 7 to {MAX_CONTACTS}")
    ratio, _ = part.free_motion()
    if part.revolution is not None:
        point, axis = part.revolution
        warnings.warn(
            f"{part.source.get('path')}: every CAD face is a surface of revolution about the "
            f"axis through ({', '.join(f'{x:.6g}' for x in point)}) m along "
            f"({', '.join(f'{x:.6g}' for x in axis)}): no frictionless contact resists a spin "
            "about it, so no fixture of this kind can hold the part",
            stacklevel=2,
        )
    elif ratio < FREE_MOTION_RTOL:
        warnings.warn(
            f"{part.source.get('path')}: the surface nearly admits a free motion (ratio "
            f"{ratio:.3g} < {FREE_MOTION_RTOL:g}; a body of revolution?): frictionless "
            "contacts cannot hold the real part, and any Q comes from the mesh's facets",
            stacklevel=2,
        )
    lam_v = resolve_lam(lam, part)
    lam_option = "auto" if isinstance(lam, str) and lam == "auto" else "number"
    n = part.triangle_count
    budget = VISIT_WORK_BUDGET if n <= LARGE_MESH else VISIT_WORK_BUDGET / 10
    # only the exact orders pay a whole-mesh BFS a visit; fps and a random order do not
    full_bfs = sequence == "surface" and sampling != "fps"
    capped_by_work = full_bfs and max_visits is None and n * n > budget
    if capped_by_work:
        max_visits = max(7, int(budget // n))
    total = n if max_visits is None else min(n, max_visits)
    if total < 7:
        raise OptionError(f"max_visits={max_visits}: the search needs at least 7 visits")

    # wrenches from the input's own numbers: the same plan in any unit (Part.planning_frame)
    frame = part.planning_frame(lam_v, lam_option == "auto")
    wall = np.ascontiguousarray(contact_wrenches(*frame))
    wall_norm = np.linalg.norm(wall, axis=1)
    cpts = np.ascontiguousarray(frame[0])
    # above every wrench norm: degenerate sets rank below all full-rank ones
    big = 2.0 * float(wall_norm.max())
    target = np.inf if target_q is None else target_q
    best_of_all = mode == "refined"

    def attempt(allowed, sep2, last):
        """One search over the ``allowed`` triangles, contacts sqrt(sep2) apart; None when
        the sequence holds no seven such triangles. Unless ``last``, a search that ends the
        1-swap refinement without form closure stops there (a smaller pin is tried next)."""
        if sequence == "surface":
            take = SurfaceSampler(part.neighbors, seed, sampling).take
        else:
            order = np.random.default_rng(seed).permutation(n).astype(np.int64)
            pos = [0]

            def take(k):
                out = order[pos[0]: pos[0] + k]
                pos[0] += len(out)
                return out

        cur, done = _initial_set(take, allowed, cpts, sep2, total)
        if cur is None:
            return None
        w = wall[cur].copy()
        wn = wall_norm[cur].copy()
        ainv = np.empty((7, 7))
        gram = np.empty((7, 7))
        status, q0 = _refactor(w, ainv, gram, big)
        qstate = np.array([q0])
        istate = np.array([1 if status == 1 else 0, 0, done, done], dtype=np.int64)
        trace = np.full(total, np.nan)
        trace[done - 1] = q0
        stop = StopReason.ALL_VISITED if total == n else (
            StopReason.WORK_CAP if capped_by_work else StopReason.MAX_VISITS
        )
        geo = (allowed, cpts, sep2)
        if target_q is not None and q0 >= target:
            stop = StopReason.TARGET
        else:
            try:
                while done < total:
                    if time_budget is not None and time.perf_counter() - t0 >= time_budget:
                        stop = StopReason.TIME_BUDGET
                        break
                    cand = take(min(CHUNK, total - done))
                    k = _sweep(wall, wall_norm, cand, best_of_all, accept == "equal", 0.0, cur,
                               w, wn, ainv, gram, qstate, istate, trace[done: done + len(cand)],
                               target, 0 if patience is None else patience, big, *geo)
                    done += k
                    if progress is not None:
                        progress(done, total)
                    if k < len(cand):
                        stop = StopReason.TARGET if qstate[0] >= target else StopReason.PATIENCE
                        break
            except KeyboardInterrupt:
                stop = StopReason.INTERRUPTED
        visits = done
        q_sweep = float(qstate[0])
        refine_passes = refine_changes = kicks_kept = 0
        if best_of_all and stop not in (StopReason.INTERRUPTED, StopReason.TIME_BUDGET) and (
            target_q is None or qstate[0] < target
        ):
            where = np.nonzero(allowed)[0].astype(np.int64)
            try:
                refine_passes, refine_changes = _refine(wall, wall_norm, cur, w, wn, ainv, gram,
                                                        qstate, istate, target, big, where, geo)
                krng = np.random.default_rng([seed, 7919])
                for _ in range(kicks if last or qstate[0] > 0 else 0):
                    if time_budget is not None and time.perf_counter() - t0 >= time_budget:
                        stop = StopReason.TIME_BUDGET
                        break
                    c2, w2, wn2 = cur.copy(), w.copy(), wn.copy()
                    closed = qstate[0] > 0  # from a form-closure set, kicks keep form closure
                    for _k in range(2):
                        i = int(krng.integers(7))
                        for _attempt in range(50):
                            tri = int(where[krng.integers(len(where))])
                            if tri in c2 or not _separated(cpts, c2, i, tri, sep2):
                                continue
                            trial = w2.copy()
                            trial[i] = wall[tri]
                            if not closed or _quality7(trial) > 0:
                                c2[i], w2[i], wn2[i] = tri, wall[tri], wall_norm[tri]
                                break
                    a2, g2 = np.empty((7, 7)), np.empty((7, 7))
                    st2, q2 = _refactor(w2, a2, g2, big)
                    qs2 = np.array([q2])
                    is2 = np.array([1 if st2 == 1 else 0, 0, 0, 0], dtype=np.int64)
                    _refine(wall, wall_norm, c2, w2, wn2, a2, g2, qs2, is2, target, big, where, geo)
                    if qs2[0] > qstate[0] + REFINE_MIN_GAIN * abs(qstate[0]):
                        cur[:], w[:], wn[:], ainv[:], gram[:] = c2, w2, wn2, a2, g2
                        qstate[0] = qs2[0]
                        istate[_FC] = is2[_FC]
                        refine_changes += int(is2[_CHANGES])
                        kicks_kept += 1
            except KeyboardInterrupt:
                stop = StopReason.INTERRUPTED
        istate[_VISIT] = visits
        return (cur, trace[:visits], visits, istate, stop, refine_passes, refine_changes,
                q_sweep, kicks_kept)

    allowed_user = np.ones(n, bool) if allowed is None else np.asarray(allowed, bool)
    if allowed_user.shape != (n,):
        raise OptionError(f"allowed must have one flag per triangle ({n}), got {allowed_user.shape}")
    allowed_user = allowed_user & allowed_mask(part, allow, forbid)
    if pin_radius is None:
        verts = part.unit_vertices if part.unit_vertices is not None else part.vertices
        radius_unit = PIN_RADIUS_FRACTION * float(np.linalg.norm(np.ptp(verts, axis=0)))
        radii = [radius_unit * PIN_RADIUS_FLOOR ** (k / 3.0) for k in range(4)]
        if part.revolution is not None:
            radii = radii[:1]  # a body of revolution: no pin, however thin, holds it
    else:
        pin_radius = float(pin_radius)
        if not (math.isfinite(pin_radius) and pin_radius >= 0):
            raise OptionError(f"pin_radius={pin_radius!r}: give 0 (point contacts) or a "
                              "positive radius in the part's unit")
        radii = [pin_radius]
    tried = []
    result = cont = None
    collision = pieces = None  # where the collision model reproduces the surface: any radius
    if radii[0] > 0:
        from ..geometry.decompose import decompose_part

        pieces, _ = decompose_part(part, coacd, use_cache=use_cache)
        collision = on_collision_surface(part, pieces)
    for k, r_unit in enumerate(radii):
        cont = contactable(part, r_unit * part.scale, allowed_user, unit_radius=r_unit,
                           collision=collision, pieces=pieces if collision is not None else None)
        res = attempt(cont.mask, (2.0 * r_unit) ** 2, k == len(radii) - 1)
        tried.append(r_unit * part.scale)
        if res is not None:
            result = res
            if _quality7(wall[res[0]]) > 0:
                break
    if result is None and pin_radius is None:
        # a scan is rough at every pin's scale (facet normals scatter by more than the
        # disc allows): plan point contacts rather than nothing, and say so
        warnings.warn(
            f"{part.source.get('path')}: no pin of radius {tried[-1]:.3g} m or more fits on "
            f"seven separated places ({100 * cont.share:.3g} % of the surface takes it; a rough "
            "scan?); planned point contacts: give --pin-radius to insist on pins", stacklevel=2)
        cont = contactable(part, 0.0, allowed_user)
        result = attempt(cont.mask, 0.0, True)
        tried.append(0.0)
    if result is None:
        raise OptionError(
            f"{part.source.get('path')}: no seven contactable triangles {2 * tried[-1]:.3g} m "
            f"apart for a pin of radius {tried[-1]:.3g} m ({100 * cont.share:.3g} % of the "
            "surface takes it); give a smaller --pin-radius, or allow more of the surface"
        )
    cur, trace, visits, istate, stop, refine_passes, refine_changes, q_sweep, kicks_kept = result
    goal = {"objective": "quality"}
    if objective != "quality" and _quality7(wall[cur]) > 0:
        from .objective import improve

        cur, goal = improve(cur, objective=objective, max_displacement=max_displacement,
                            points=cpts, normals=part.normals, wall=wall, reference=frame[3],
                            vertices=part.unit_vertices if part.unit_vertices is not None
                            else part.vertices,
                            rho=part.unit_rho if part.unit_rho is not None else part.rho,
                            allowed=cont.mask, sep2=(2.0 * cont.radius / part.scale) ** 2,
                            seed=seed)
        if not goal["bound_met"]:
            warnings.warn(
                f"{part.source.get('path')}: no contact set found with a worst displacement of "
                f"at most {max_displacement:g} per unit of locator error; the best has "
                f"{goal['worst_displacement_per_unit']:.4g}", stacklevel=2)
    if contacts > 7:
        cur = _add_contacts(cur, contacts - 7, wall, cont.mask, cpts,
                            (2.0 * cont.radius / part.scale) ** 2, seed)
    else:
        _warn_thin_plate(part, _quality7(wall[cur]))
    pins = cont.summary(part.areas)
    pins["pin_radius_units"] = cont.radius / part.scale
    pins["radii_tried"] = tried
    pins["default_radius"] = pin_radius is None
    if collision is not None:  # the decomposition the contactable surface came from
        from dataclasses import asdict

        from ..geometry.decompose import CoacdOptions

        pins["coacd"] = asdict(coacd or CoacdOptions())
    pins["needs_smaller_pin"] = (not bool(_quality7(wall[cur]) > 0) and len(tried) > 1
                                 and part.revolution is None)
    return _make_plan(part, frame, lam_v, lam_option, cur, trace, visits, istate,
                      mode, seed, accept, sequence, sampling, stop, refine_passes, refine_changes,
                      q_sweep, time.perf_counter() - t0, kicks if best_of_all else 0, kicks_kept,
                      ratio, pins, goal)


#: Most contacts a plan may have (N-contact Q is tested against LPs up to 20).
MAX_CONTACTS = 20
#: Candidate triangles for the contacts added beyond seven (drawn with the plan's seed).
ADD_POOL = 300


def _add_contacts(cur, extra: int, wall, allowed, points, sep2: float, seed: int) -> np.ndarray:
    """The set ``cur`` with ``extra`` contacts more: each added where it raises Q most,
    then one pass swapping each contact for the pool's best (pin spacing kept; Q compared
    after rounding to EQUAL_Q_RTOL, ties to the lower triangle index)."""
    from ..geometry.wrench import quality_of_wrenches

    where = np.flatnonzero(allowed)
    rng = np.random.default_rng([seed, 7919])
    pool = np.sort(rng.choice(where, size=min(ADD_POOL, len(where)), replace=False))
    cur = [int(t) for t in cur]

    def best(base, cand):
        q = np.array([quality_of_wrenches(wall[base + [int(t)]]) for t in cand])
        scale = max(1e-300, float(np.max(np.abs(q))))
        k = int(np.argmax(np.round(q / (scale * EQUAL_Q_RTOL))))
        return int(cand[k]), float(q[k])

    for _ in range(extra):
        cand = spaced(pool, points, cur, sep2)
        if not len(cand):
            raise OptionError(f"contacts={len(cur) + extra}: no room for contact {len(cur) + 1} "
                              "at the pin spacing (2 pin radii); give fewer contacts or a smaller "
                              "--pin-radius")
        cur.append(best(cur, cand)[0])
    q_cur = quality_of_wrenches(wall[cur])
    for i in range(len(cur)):
        others = cur[:i] + cur[i + 1:]
        cand = spaced(pool, points, others, sep2)
        if not len(cand):
            continue
        t, q = best(others, cand)
        if q > q_cur + EQUAL_Q_RTOL * abs(q_cur):
            cur[i], q_cur = t, q
    return np.array(cur, dtype=np.int64)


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


def _check_objective(objective, max_displacement) -> None:
    from .objective import OBJECTIVES

    if objective not in OBJECTIVES:
        raise OptionError(f"objective={objective!r}: choose one of {', '.join(OBJECTIVES)}")
    if objective == "bounded":
        if max_displacement is None:
            raise OptionError("objective='bounded' needs max_displacement (worst part "
                              "displacement per unit of locator error, e.g. 5)")
        if not (math.isfinite(float(max_displacement)) and float(max_displacement) > 0):
            raise OptionError(f"max_displacement={max_displacement!r}: give a positive number")


def _make_plan(part, frame, lam_v, lam_option, cur, trace, visits, istate, mode, seed, accept,
               sequence, sampling, stop, refine_passes, refine_changes, q_sweep, seconds, kicks,
               kicks_kept, free_motion_ratio, pins, goal=None) -> Plan:
    pts = part.centroids[cur]
    nrm = part.normals[cur]
    centroids, normals, lam_frame, reference = frame
    wq = assess(centroids[cur], normals[cur], lam_frame, reference)
    final_q = wq.quality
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
    stats = SearchStats(
        mode=mode,
        seed=seed,
        visits=int(visits),
        changes=int(istate[_CHANGES]),
        visits_to_90pct=v90,
        quality_at_10pct=q10,
        seconds=float(seconds),
        stop=stop,
        accept=accept,
        sequence=sequence,
        sampling=sampling,
        refine_passes=refine_passes,
        refine_changes=refine_changes,
        quality_after_sweep=q_sweep,
        kicks=int(kicks),
        kicks_kept=int(kicks_kept),
    )
    contacts = tuple(
        Contact(int(t), tuple(map(float, p)), tuple(map(float, nv)), *part.surface_of(int(t)))
        for t, p, nv in zip(cur, pts, nrm)
    )
    mesh_info = dict(part.source)
    mesh_info["free_motion_ratio"] = free_motion_ratio
    return Plan(
        mesh=mesh_info,
        lam=float(lam_v),
        lam_option=lam_option,
        rho=float(part.rho),
        reference_point=tuple(map(float, part.center_mass)),
        quality=float(final_q),
        quality_capped=float(wq.quality_capped),
        form_closure=bool(wq.form_closure),
        contacts=contacts,
        search=stats,
        trace_visit=tvis[change].astype(np.int64),
        trace_quality=tq[change].astype(np.float64),
        pins=pins,
        objective=dict(goal or {"objective": "quality"}),
    )
