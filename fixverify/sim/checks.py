"""The named checks of a verification, one function each, run in the order of CHECKS.

Each check takes the shared :class:`Context` (the fixture, the part, its convex pieces, the
rigid scene, the settings) and returns a :class:`CheckResult`: pass, fail or skip, the
reasons for a failure, one line for the table, and its evidence. ``verify`` runs them in
order and the verdict's reason is the first failure in REASON_ORDER. Adding a check is one
function here and one line in CHECKS.

Conventions of the trials (module doc of :mod:`fixverify.sim.verify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import mujoco
import numpy as np

from ..geometry.decompose import pieces_said
from ..geometry.locating import amplification
from ..geometry.mesh import Part
from ..geometry.wrench import (
    WrenchQuality,
    _quality7_batch,
    capped_capacity,
    contact_wrenches,
    escape_wrench,
    free_motion,
    quality,
)
from ..planning.fixture import NORMAL_WARN_DEG, Fixture
from ..planning.pins import BUILD, MODEL, pin_faults
from ..tolerances import FREE_MOTION_RTOL, QUALITY_ATOL, QUALITY_RTOL, SMOOTH_Q_SHARE
from .patches import contact_patches
from .reasons import Reason
from .scene import (
    BOUND_LIMIT,
    GAP_BOUND,
    GRAVITY,
    MAX_STIFFENING,
    Scene,
    SimSettings,
    assemble_scene,
    hardware_touched,
    sim_contacts,
    sim_settings,
)
from .settle import settle_displacement

__all__ = ["CHECKS", "CheckResult", "Context", "TrialResult"]

#: Safety factor on the rigid steady-state penetration (times the amplification).
RIGID_SAFETY = 10.0
#: What a plunger and its contact give at the cap, over Q_capped, times this is the capped
#: drift bound. Near the weakest direction's threshold the capped plungers stop resisting
#: (a capped plunger has no stiffness), so the part settles farther per unit of give than
#: 1 / Q_capped: seven pins on a 3 mm plate settled by 5.2 / Q_capped at 0.95 Q_capped F
#: (ring_bracket.stl and the blocks by less); 5 was not a safety factor there, 10 is.
CAPPED_SAFETY = 10.0
#: At the threshold's 0.95 Q_capped F the part may settle farther than the elastic
#: estimate above allows (the capped plungers stop resisting, the rest carry the push):
#: its bound is also this many times where the static elastic-plastic model rests it
#: (:mod:`fixverify.sim.settle`), the trial's dynamic overshoot and the model's
#: linearisation inside it.
SETTLE_SAFETY = 3.0
#: Drift bounds are kept within this fraction of L by stiffening the scene
#: (``stiffness_for``). At the default stiffness ordinary fixtures are inside it (rigid
#: ~4e-5 L, capped ~4e-4 L: stiffening 1); seven pins on a 3 mm plate (Q = 0.0011,
#: amplification 392) would have 7e-3 L and 0.05 L, too loose to tell a part that settles
#: from one that rocks on its pins: past 1.05 Q_capped F that plate slips by only 1.5e-3 L
#: before its pins re-seat it (second order: the edge faces tilt on the ball-nosed pins).
BOUND_TARGET = 5e-4
#: A trial lasts long enough that a free part, pushed by the trial's unbalanced wrench
#: (the push itself; at the threshold, the 5 % beyond Q_capped), would move this many
#: times the drift bound: otherwise a part that slips too slowly to pass the bound in the
#: trial would count as held (``hold_time``).
RESOLUTION = 10.0
#: Q from MuJoCo's contacts may differ from the plan's by this fraction before the report
#: notes that the collision surface departs from the mesh at the fixtures.
QUALITY_SIM_RTOL = 0.05
#: A control push is stopped once the part has moved this fraction of its size.
MOVED_STOP = 0.02
#: Ramp and hold durations in time scales T.
RAMP_T, HOLD_T, THRESHOLD_HOLD_T = 0.25, 2.0, 3.0
#: Threshold factors on Q_capped F.
HOLD_FACTOR, SLIP_FACTOR = 0.95, 1.05
#: A part that held at 1.05 Q_capped F re-seated when its pins, where it settled, resist
#: the push to within this fraction (the plungers sit at their cap F there, exactly; the
#: soft contacts and the last step's motion leave ~1e-6).
RESEAT_RTOL = 1e-3
#: A control pushes with Q F, and never less than this fraction of F: a barely-closed
#: fixture's Q would push so gently that a part free to move could not cover MOVED_STOP
#: within the hold time.
CONTROL_PUSH_MIN = 0.05
#: The unbalanced push that sets a hold time is taken as at least this fraction of F, so
#: that a push which exactly balances the fixture still gets a finite hold.
MIN_EXCESS = 1e-12
#: The first random trial pushes with the full Q F; the others with U(this, 1] Q F, so
#: that the trials also see loads below the limit.
TRIAL_MAGNITUDE_MIN = 0.5


@dataclass(frozen=True)
class TrialResult:
    kind: str
    direction: tuple[float, ...]  # (6,) unit wrench, lam metric
    magnitude: float  # in units of F (lam metric)
    held: bool
    max_translation: float  # m
    max_rotation: float  # rad
    max_fixture_force: float  # N
    warnings: int
    hold_T: float = HOLD_T  # how long the full push was held, in T
    #: (k,) normal force on each fixture at the trial's last step, N (the report's arrows)
    fixture_forces: tuple[float, ...] = ()
    #: the built fixture's pieces the part touched during the trial (fixverify build)
    touched: tuple[str, ...] = ()
    #: the bound is within what the scene's freed pin bodies allow (``Scene.freed_bound``):
    #: a trial the part fails is judged only then
    judged: bool = True

    def as_dict(self) -> dict:
        d = {"kind": self.kind, "direction": list(self.direction),
             "magnitude": self.magnitude, "held": self.held,
             "max_translation": self.max_translation, "max_rotation": self.max_rotation,
             "max_fixture_force": self.max_fixture_force, "warnings": self.warnings,
             "hold_T": self.hold_T, "fixture_forces": list(self.fixture_forces)}
        if self.touched:
            d["touched_hardware"] = list(self.touched)
        if not self.judged:
            d["judged"] = False
        return d


@dataclass(frozen=True)
class CheckResult:
    """What one check found."""

    name: str
    status: str  # "pass", "fail" or "skip"
    line: str  # one line for the CLI table
    reasons: tuple[Reason, ...] = ()
    data: dict = field(default_factory=dict)
    trials: tuple[TrialResult, ...] = ()
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "line": self.line,
                "reasons": [r.name.lower() for r in self.reasons], **self.data}


@dataclass
class Context:
    """What every check may read: built once by ``verify``."""

    fixture: Fixture
    part: Part
    pieces: list
    mass: float
    force: float
    gravity: bool
    scale: float
    trials: int
    rng: np.random.Generator
    scene: Scene  # rigid fixtures, placed on the collision surface
    wq_sim: WrenchQuality | None  # from MuJoCo's contacts
    free_ratio: float
    locator_tolerance: float | None = None
    prove_accuracy: bool = False
    progress: Callable[[], None] = lambda: None
    coacd_info: dict = field(default_factory=dict)  # what decompose_part said
    results: dict = field(default_factory=dict)  # name -> CheckResult, of earlier checks
    capped_scene: Scene | None = None  # built by the first capped check that needs it
    simulate_always: bool = False  # run the trials whatever the analytic checks say
    hardware: tuple = ()  # a built fixture's pieces, in every scene (fixverify build)

    @property
    def settings(self) -> SimSettings:
        return self.scene.settings

    @property
    def q_sim(self) -> float | None:
        return None if self.wq_sim is None else self.wq_sim.quality

    @property
    def quality(self) -> float:
        return self.fixture.wrench_quality.quality

    @property
    def simulable(self) -> bool:
        """Form closure on the mesh and on MuJoCo's contacts: the trials can run."""
        return self.quality > 0 and self.q_sim is not None and self.q_sim > 0

    @property
    def runs_trials(self) -> bool:
        """The rigid and capped trials run: the set is simulable, or the caller asked for
        them whatever the analytic checks say (``simulate_always``)."""
        return self.simulable or self.simulate_always

    @property
    def trial_push(self) -> float:
        """The largest trial magnitude (units of F): Q times the scale when the trials can
        run; for a set that is not form closure (``simulate_always``), the controls' push."""
        return self.quality * self.scale if self.simulable else self.push

    @property
    def push(self) -> float:
        """Magnitude of the control pushes: Q (at least CONTROL_PUSH_MIN F)."""
        base = self.q_sim if (self.q_sim is not None and self.q_sim > 0) else max(self.quality, 0.0)
        return max(base, CONTROL_PUSH_MIN) * self.scale

    @cached_property
    def amplification(self) -> float:
        """``fixverify.geometry.locating.amplification`` of MuJoCo's contacts (of the
        fixture's when MuJoCo has none): the part settles by up to this times the contacts'
        penetration."""
        sc = self.scene
        pts, nrm = ((sc.sim_points, sc.sim_normals) if len(sc.sim_points)
                    else (self.fixture.points, self.fixture.normals))
        return amplification(pts, nrm, self.part.center_mass, self.part.rho)

    def rigid_bound(self, magnitude: float) -> float:
        """RIGID_SAFETY times the steady-state penetration under the whole push, times the
        amplification."""
        return rigid_bound(self.settings, a_max(self.force, self.mass, magnitude, self.gravity),
                           self.amplification)

    def hold_time(self, base: float, bound: float, excess: float) -> float:
        """Hold duration in T: at least ``base``, and long enough that a free part pushed
        by ``excess`` F moves RESOLUTION bounds (``x = excess (F / m) t^2 / 2``; a free
        rotation moves rho * angle at least as far, the radius of gyration being <= rho)."""
        s = self.settings
        a = max(excess, MIN_EXCESS) * s.force / s.mass
        return max(base, float(np.sqrt(2.0 * RESOLUTION * bound / a)) / s.time_scale)

    def wrenches(self, points, normals) -> np.ndarray:
        f = self.fixture
        return contact_wrenches(points, normals, f.lam, f.reference_point)

    def subscene(self, keep) -> Scene:
        """Rigid scene with only the contacts ``keep``, at their placed centres."""
        f = self.fixture
        return assemble_scene(self.part, self.pieces, f.points[keep], f.normals[keep],
                              mass=self.mass, force=self.force,
                              centres=self.scene.fixture_centres[keep], pin_radii=f.pin_radii[keep],
                              stiffening=self.settings.stiffening,
                              patches=[self.scene.patches[k] for k in keep],
                              hole_pins=[f.hole_pin(k) for k in keep], hardware=self.hardware)


def a_max(force: float, mass: float, magnitude: float, gravity: bool) -> float:
    """Largest acceleration the fixtures must stop: a push of ``magnitude`` F (needing a
    total contact force of at most that), plus the weight under gravity."""
    return (force * magnitude + (GRAVITY * mass if gravity else 0.0)) / mass


def penetration(s: SimSettings, acceleration: float) -> float:
    """MuJoCo's steady-state soft-contact penetration ``(1 - d_min) tau^2 a`` under a
    contact force of mass times ``acceleration``."""
    return (1.0 - s.solimp[0]) * s.solref[0] ** 2 * acceleration


def rigid_bound(s: SimSettings, acceleration: float, amplification: float) -> float:
    """Rigid drift bound: RIGID_SAFETY times the penetration under ``acceleration`` (the
    whole push), times the amplification."""
    return RIGID_SAFETY * penetration(s, acceleration) * amplification


def capped_bound(s: SimSettings, quality_capped: float) -> float:
    """Capped drift bound: CAPPED_SAFETY times what a plunger and its contact give at the
    cap F (the plunger's deflection ``F / kp`` and the contact's penetration), over
    Q_capped (the part moves farther per unit of give the weaker the fixture)."""
    give = s.force / s.plunger_kp + penetration(s, s.force / s.mass)
    return CAPPED_SAFETY * give / quality_capped


def stiffness_for(fixture: Fixture, part: Part, mass: float, force: float, scale: float,
                  gravity: bool) -> float:
    """How much stiffer than the default the scenes must be for the rigid and capped drift
    bounds to stay within BOUND_TARGET L, estimated from the fixture's own contacts (1 for
    ordinary fixtures; at most MAX_STIFFENING)."""
    s0 = sim_settings(part, mass, force)
    amp = amplification(fixture.points, fixture.normals, part.center_mass, part.rho)
    bound = rigid_bound(s0, a_max(force, mass, scale, gravity), amp)
    qc = fixture.wrench_quality.quality_capped
    if qc > 0:
        bound = max(bound, capped_bound(s0, qc))
    return float(min(max(1.0, bound / (BOUND_TARGET * s0.size)), MAX_STIFFENING))


def run_trial(ctx: Context, scene: Scene, kind: str, direction, magnitude: float, bound: float,
              hold_t: float = HOLD_T, stop_when_moved: bool = False) -> TrialResult:
    """Push the part with ``magnitude * F`` along the unit wrench ``direction``."""
    m, d, s = scene.model, scene.data, scene.settings
    lam, rho = ctx.fixture.lam, ctx.part.rho
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    u = np.asarray(direction, dtype=np.float64)
    wrench = np.concatenate([s.force * magnitude * u[:3], s.force * magnitude * u[3:] / lam])
    n_ramp = max(1, int(round(RAMP_T * s.time_scale / s.timestep)))
    n_total = n_ramp + int(round(hold_t * s.time_scale / s.timestep))
    x0 = d.qpos[:3].copy()
    q0inv = np.empty(4)
    mujoco.mju_negQuat(q0inv, d.qpos[3:7].copy())
    max_t = max_r = max_f = 0.0
    qrel = np.empty(4)
    force6 = np.empty(6)
    stop_at = max(MOVED_STOP * s.size, 2.0 * bound)  # past it the trial cannot hold
    touched: set[str] = set()
    for i in range(n_total):
        if i < n_ramp:  # then it stays as it is (mj_step leaves xfrc_applied)
            d.xfrc_applied[scene.part_body] = wrench * min(1.0, (i + 1) / n_ramp)
        mujoco.mj_step(m, d)
        if scene.hardware:
            touched.update(scene.hardware[int(g)] for g in hardware_touched(scene))
        dx = d.qpos[:3] - x0
        max_t = max(max_t, math.sqrt(float(dx @ dx)))  # np.linalg.norm's own sum, without its checks
        mujoco.mju_mulQuat(qrel, q0inv, d.qpos[3:7])
        max_r = max(max_r, 2.0 * float(np.arccos(min(1.0, abs(qrel[0])))))
        if scene.capped:
            if m.nu:
                max_f = max(max_f, float(np.max(d.actuator_force)))
        elif d.ncon:
            max_f = max(max_f, _largest_normal_force(m, d, force6))
        if stop_when_moved and max(max_t, rho * max_r) > stop_at:
            break
    held = max_t <= bound and rho * max_r <= bound
    return TrialResult(kind, tuple(float(x) for x in u), float(magnitude), bool(held), max_t,
                       max_r, max_f, int(np.sum(d.warning.number)), float(hold_t),
                       fixture_forces(scene), tuple(sorted(touched)), bound <= scene.freed_bound)


def _largest_normal_force(m, d, force6) -> float:
    """The largest normal force of the contacts now (0 with none in the constraints): a
    frictionless contact's is its one constraint's force (what mj_contactForce returns), read
    for all at once; mj_contactForce for each where some contact has friction."""
    adr = d.contact.efc_address
    on = adr >= 0
    if not on.any():
        return 0.0
    if np.all(d.contact.dim[on] == 1):
        return float(np.max(d.efc_force[adr[on]]))
    out = 0.0
    for c in np.flatnonzero(on):
        mujoco.mj_contactForce(m, d, int(c), force6)
        out = max(out, float(force6[0]))
    return out


def fixture_forces(scene: Scene) -> tuple[float, ...]:
    """(k,) the normal force each fixture's geom carries now, N (summed over its contacts)."""
    m, d = scene.model, scene.data
    index = {g: k for k, g in enumerate(scene.fixture_geoms)}
    out = np.zeros(len(scene.fixture_geoms))
    force6 = np.empty(6)
    for c in range(d.ncon):
        con = d.contact[c]
        k = index.get(int(con.geom1), index.get(int(con.geom2)))
        if k is not None and con.efc_address >= 0:
            mujoco.mj_contactForce(m, d, c, force6)
            out[k] += float(force6[0])
    return tuple(float(x) for x in out)


# --------------------------------------------------------------------------------------
# The checks, in order
# --------------------------------------------------------------------------------------


def claimed(ctx: Context) -> CheckResult:
    """A plan's claimed Q equals the Q of its contacts."""
    q_claim = ctx.fixture.claimed_quality
    q = ctx.quality
    data = {"quality": q, "quality_claimed": q_claim}
    if q_claim is None:
        return CheckResult("claimed", "skip", "fixture file: no claimed Q", data=data)
    if abs(q - q_claim) > QUALITY_ATOL + QUALITY_RTOL * abs(q):
        return CheckResult("claimed", "fail", f"claimed Q {q_claim:.6g}, the contacts give {q:.6g}",
                           (Reason.QUALITY_MISMATCH,), data,
                           notes=(f"claimed Q {q_claim:.6g}, recomputed from the contacts {q:.6g}",))
    return CheckResult("claimed", "pass", f"Q = {q:.6g} as claimed", data=data)


def fixture_smooth_normals(f) -> np.ndarray:
    """(k, 3) the fixture's contact normals on the smooth surface: a pin in a hole's are
    its hole's cylinder's already; the others from
    :func:`fixverify.geometry.surfaces.smooth_normals`."""
    from ..geometry.surfaces import smooth_normals

    out = f.normals.copy()
    faces = [k for k in range(f.count) if f.hole_pin(k) is None]
    if faces:
        out[faces] = smooth_normals(f.part, f.points[faces], f.triangles[faces])
    return out


def closure(ctx: Context) -> CheckResult:
    """The contacts are form closure on the part's surface, the surface is not one that
    nearly admits a free motion (a faceted body of revolution: its facets hold the mesh,
    and the trials would show them holding, but not the real part), and the closure holds
    on the smooth surface the facets stand for too (SMOOTH_Q_SHARE)."""
    wq = ctx.fixture.wrench_quality
    data = {"quality": wq.quality, "quality_capped": wq.quality_capped,
            "free_motion_ratio": ctx.free_ratio, "contacts": ctx.fixture.count}
    notes = ()
    if ctx.free_ratio < FREE_MOTION_RTOL:
        notes = (f"the surface nearly admits a free motion (ratio {ctx.free_ratio:.3g}; a body of "
                 "revolution?): no frictionless fixture holds the real part",)
    line = f"{ctx.fixture.count} contacts: Q = {wq.quality:.4g}, Q_capped = {wq.quality_capped:.4g}"
    if wq.form_closure and ctx.free_ratio < FREE_MOTION_RTOL:
        # the mesh's facets hold the mesh (the trials would show it), not the real part
        return CheckResult("closure", "fail", line + " (from the facets only)",
                           (Reason.FREE_MOTION,), data, notes=notes)
    if wq.form_closure:
        f = ctx.fixture
        smooth = fixture_smooth_normals(f)
        q_smooth = quality(f.points, smooth, f.lam, f.reference_point)
        data["quality_smooth"] = q_smooth
        if q_smooth < SMOOTH_Q_SHARE * wq.quality:
            free = free_motion(f.points, smooth, f.lam, f.reference_point)
            if free is not None:
                data["free_motion"] = free.as_dict(ctx.part.scale)
            what = (f"free {free.describe(f.unit, ctx.part.scale)}" if free is not None else
                    f"Q {q_smooth:.3g}, below {SMOOTH_Q_SHARE:g} of the facets'")
            return CheckResult("closure", "fail", line + f" from the mesh's facets; on the smooth "
                               f"surface they stand for, {what}", (Reason.FACETS_ONLY,), data,
                               notes=notes)
        return CheckResult("closure", "pass", line, data=data, notes=notes)
    reason = Reason.FREE_MOTION if ctx.free_ratio < FREE_MOTION_RTOL else Reason.NOT_FORM_CLOSURE
    f = ctx.fixture
    free = free_motion(f.points, f.normals, f.lam, f.reference_point)
    if free is not None:
        data["free_motion"] = free.as_dict(ctx.part.scale)
        notes = notes + (f"the contacts leave the part free: {free.describe(f.unit, ctx.part.scale)}",)
        line += f" (NOT form closure: free {free.describe(f.unit, ctx.part.scale)})"
    else:
        line += " (NOT form closure)"
    return CheckResult("closure", "fail", line, (reason,), data, notes=notes)


def buildable(ctx: Context) -> CheckResult:
    """Every locator pin fits where it is (the planner's pin checks on the part's own
    surface, at the given points; a pin in a hole, its body beside the hole's wall), its given axis agrees with the surface normal, it is no
    farther off the surface than its radius (the fixture reader already refused worse),
    and in MuJoCo, where each pin is a ball-nosed pin with its body, no pin touches the
    part away from its contact. A pin whose body touches a convex piece where the part's
    own surface leaves it room is the collision model's fault (a piece bridging a pocket
    or rising beside the contact), not the fixture's: the verdict is then INCONCLUSIVE."""
    f = ctx.fixture
    kinds: list = []
    faults = pin_faults(ctx.part, f.points, f.normals, f.triangles, f.pin_radii, kinds=kinds,
                        hole_of=f.hole_of)
    unit, scale = f.unit, ctx.part.scale
    for k, err in enumerate(f.normal_errors_deg):
        if err is not None and err > NORMAL_WARN_DEG and faults[k] is None:
            faults[k] = (f"its axis is {err:.1f} deg from the surface normal: a frictionless "
                         "pin pushes along the normal, not its axis")
            kinds[k] = BUILD
    stray = {}  # MuJoCo's own word: the pin, placed, touches the part away from its contact
    for k, what, pos, _ in ctx.scene.stray:
        stray.setdefault(k, (what, pos))
    for k, (what, pos) in stray.items():
        where = ", ".join(f"{x / scale:.4g}" for x in pos)
        msg = (f"in MuJoCo its {'body' if what == 'body' else 'tip'} touches the part at "
               f"({where}) {unit}, away from its contact")
        if faults[k] is None:  # the part's surface leaves the pin room: the pieces do not
            msg += (" (the convex pieces MuJoCo collides with rise there; the part's own "
                    "surface leaves the pin room)")
        faults[k] = msg if faults[k] is None else f"{faults[k]}; {msg}"
        kinds[k] = kinds[k] or MODEL
    freed = {k: clear for k, _, clear in ctx.scene.freed}
    rows = [{"name": f.names[k], "offset": float(f.offsets[k] / scale),
             "pin_radius": float(f.pin_radii[k] / scale), "fault": faults[k],
             "fault_kind": kinds[k], "touches_elsewhere_in_mujoco": k in stray,
             "body_collides": k not in freed, "body_clearance_shown":
                 float(freed[k] / scale) if k in freed else None,
             "patch": ctx.scene.patches[k].model if ctx.scene.patches else None}
            for k in range(f.count)]
    bad = [(f.names[k], faults[k]) for k in range(f.count) if faults[k]]
    data = {"locators": rows, "unit": unit}
    if ctx.scene.hardware_touching:  # at rest, before any push
        names = sorted({n for n, _, _ in ctx.scene.hardware_touching})
        data["hardware_touching"] = names
        pts = np.vstack([ctx.part.vertices, ctx.part.centroids])
        real = [p.name for p in ctx.hardware if p.name in names and p.contains(pts).any()]
        if real:  # the part's own surface runs into it: the hardware does not fit
            return CheckResult("buildable", "fail", f"{', '.join(real)} of the built fixture "
                               "runs into the part", (Reason.NOT_BUILDABLE,), data)
        return CheckResult("buildable", "fail", f"in MuJoCo the part's convex pieces touch "
                           f"{', '.join(names)} at rest, where the part itself leaves it room "
                           "(the simulator's limit)", (Reason.NOT_SIMULABLE,), data,
                           notes=tuple(f"{n}: the convex pieces reach it, the part does not"
                                       for n in names))
    if bad and all(kinds[k] == MODEL for k in range(f.count) if faults[k]):
        notes = tuple(f"locator {n!r} cannot be simulated faithfully: {why}" for n, why in bad)
        return CheckResult("buildable", "fail", f"{len(bad)} of {f.count} contacts lie where the "
                           "collision model departs from the surface: "
                           f"{', '.join(n for n, _ in bad)} (the simulator's limit)",
                           (Reason.NOT_SIMULABLE,), data, notes=notes)
    if bad:
        notes = tuple(f"locator {n!r} cannot be built as simulated: {why}" for n, why in bad)
        return CheckResult("buildable", "fail", f"{len(bad)} of {f.count} locators cannot be "
                           f"built: {', '.join(n for n, _ in bad)}", (Reason.NOT_BUILDABLE,),
                           data, notes=notes)
    worst = float(np.max(f.offsets)) / scale
    line = f"every pin fits; largest snap offset {worst:.3g} {unit}"
    if freed:
        line += f"; {len(freed)} pin bod{'ies' if len(freed) > 1 else 'y'} left out of MuJoCo's collisions"
    return CheckResult("buildable", "pass", line, data=data, notes=tuple(
        f"locator {f.names[k]!r}: its body collides with nothing in MuJoCo. At rest it touched "
        "only the convex pieces (they bridge the pocket or recess it stands in), and the "
        f"part's own surface clears it by more than {c / scale:.3g} {unit}, farther than any "
        "trial moves the part there before it counts as moved" for k, c in freed.items()))


def placement(ctx: Context) -> CheckResult:
    """The fixtures touch the collision surface, and MuJoCo's contacts are form closure."""
    sc = ctx.scene
    bound = GAP_BOUND * ctx.settings.size
    gap = float(np.max(np.abs(sc.gaps))) if len(sc.gaps) else 0.0
    q_sim = ctx.q_sim
    qc_sim = None if ctx.wq_sim is None else ctx.wq_sim.quality_capped
    data = {"gap_max": gap, "gap_bound": bound, "quality_sim": q_sim, "quality_capped_sim": qc_sim,
            "normal_deviation_deg": sc.normal_deviation_deg, "pieces": len(ctx.pieces)}
    notes = []
    q = ctx.quality
    if q_sim is not None and q > 0 and abs(q_sim - q) > QUALITY_SIM_RTOL * q:
        notes.append(f"Q from MuJoCo's contacts is {q_sim:.4g} against {q:.4g} planned: the convex "
                     f"pieces tilt the contact normals by up to {sc.normal_deviation_deg:.2g} deg"
                     + ("; a lower --coacd-threshold follows the mesh more closely"
                        if ctx.coacd_info.get("method") == "coacd" else ""))
    if ctx.gravity and qc_sim is not None and GRAVITY * ctx.mass / ctx.force > qc_sim:
        w = GRAVITY * ctx.mass / ctx.force
        holds = _capped_holds(ctx, w)
        notes.append(
            f"with gravity the weight alone ({GRAVITY * ctx.mass:.4g} N) is {w:.3g} F, more than "
            f"force-capped fixtures resist in their weakest direction (Q_capped = {qc_sim:.3g}); "
            + ("they can hold the weight itself, but perturbations on top of it may slip" if holds
               else "they cannot hold even the weight: expect capped slips") + "; raise --force")
    line = (f"Q_sim {'-' if q_sim is None else format(q_sim, '.4g')}  Q_capped_sim "
            f"{'-' if qc_sim is None else format(qc_sim, '.4g')}  gap {gap:.2g} m (bound {bound:.2g})"
            f"  normal deviation {sc.normal_deviation_deg:.2g} deg  ({pieces_said(ctx.coacd_info)})")
    reasons = []
    if gap > bound:
        reasons.append(Reason.PLACEMENT)
    if q > 0 and (q_sim is None or q_sim <= 0):
        reasons.append(Reason.FREE_MOTION if ctx.free_ratio < FREE_MOTION_RTOL else Reason.QUALITY_SIM)
    return CheckResult("placement", "fail" if reasons else "pass", line, tuple(reasons), data,
                       notes=tuple(notes))


def _capped_holds(ctx: Context, weight: float) -> bool:
    """Can force-capped fixtures (each push in [0, 1] F) balance the weight (``weight`` F
    along -z) alone? Their capacity along -z on MuJoCo's own contacts reaches it."""
    w = ctx.wrenches(ctx.scene.sim_points, ctx.scene.sim_normals)
    cap = capped_capacity(w, np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]))
    return cap is not None and cap >= weight


def _random_trials(ctx: Context, scene: Scene, mode: str, bound: float):
    """Random directions; magnitudes Q*scale (first) and U(0.5, 1] Q*scale."""
    dirs = ctx.rng.normal(size=(ctx.trials, 6))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    mags = ctx.trial_push * np.concatenate(
        [[1.0], ctx.rng.uniform(TRIAL_MAGNITUDE_MIN, 1.0, ctx.trials - 1)])
    out = []
    for u, mg in zip(dirs, mags):
        out.append(run_trial(ctx, scene, mode, u, mg, bound, ctx.hold_time(HOLD_T, bound, mg),
                             stop_when_moved=True))
        ctx.progress()
    return tuple(out)


def _mode_result(ctx: Context, name: str, trials, bound: float, fail_reason: Reason,
                 extra_fail: bool = False, extra: dict | None = None, notes=()) -> CheckResult:
    size = ctx.settings.size
    held = sum(t.held for t in trials)
    max_t = max((t.max_translation for t in trials), default=0.0)
    data = {"mode": name, "trials": len(trials), "held": held, "drift_bound": bound,
            "drift_bound_fraction": bound / size, "max_translation": max_t,
            "max_translation_fraction": max_t / size,
            "max_rotation": max((t.max_rotation for t in trials), default=0.0),
            "max_fixture_force": max((t.max_fixture_force for t in trials), default=0.0),
            **(extra or {})}
    line = (f"{held}/{len(trials)} held   max drift {max_t / size:.2g} L, rotation "
            f"{data['max_rotation']:.2g} rad   (bound {bound / size:.2g} L)   max fixture force "
            f"{data['max_fixture_force']:.3g} N")
    longest = max((t.hold_T for t in trials), default=HOLD_T)
    if longest > HOLD_T:
        line += f"   pushes held up to {longest:.3g} T"
    reasons = []
    if bound > BOUND_LIMIT * size:
        reasons.append(Reason.BOUND_TOO_LOOSE)
    if held < len(trials) or extra_fail:
        reasons.append(fail_reason)
    touched = sorted(set().union(*(t.touched for t in trials)))
    if touched:  # held by the hardware, not by its pins
        reasons.append(Reason.HARDWARE_CONTACT)
        line += f"   the part touched {', '.join(touched)}"
        data["touched_hardware"] = touched
    return CheckResult(name, "fail" if reasons else "pass", line, tuple(reasons), data, tuple(trials),
                       tuple(notes))


def _skipped(name: str, why: str = "needs form closure on the mesh and on MuJoCo's contacts"):
    return CheckResult(name, "skip", f"skipped: {why}")


def rigid(ctx: Context) -> CheckResult:
    """Random wrenches within Q against fixed fixtures: the part stays within the bound."""
    if not ctx.runs_trials:
        return _skipped("rigid")
    bound = ctx.rigid_bound(ctx.scale)
    trials = _random_trials(ctx, ctx.scene, "rigid", bound)
    stiff = ctx.settings.stiffening
    notes = ()
    if stiff > 1.0:
        notes = (f"this fixture moves the part {ctx.amplification:.3g} times as far as its "
                 f"contacts give (Q = {ctx.quality:.3g}): MuJoCo's contacts and plungers were "
                 f"made {stiff:.3g} times stiffer to keep the drift bounds near {BOUND_TARGET:g} L",)
    if not ctx.simulable:
        held = sum(t.held for t in trials)
        notes += (f"simulate_always: the set is not form closure (Q = {ctx.quality:.3g} on the "
                  f"mesh, {ctx.q_sim if ctx.q_sim is not None else float('nan'):.3g} on MuJoCo's "
                  f"contacts), pushed up to {ctx.trial_push:.3g} F: {held} of {len(trials)} "
                  "trials held" + (" (theory and simulation disagree)" if held == len(trials)
                                   else ""),)
    return _mode_result(ctx, "rigid", trials, bound, Reason.RIGID_DRIFT,
                        extra={"amplification": ctx.amplification,
                               "analytic_gate": "off" if not ctx.simulable else "passed"},
                        notes=notes)


def _capped_scene(ctx: Context) -> Scene:
    if ctx.capped_scene is None:
        f = ctx.fixture
        ctx.capped_scene = assemble_scene(
            ctx.part, ctx.pieces, f.points, f.normals, mass=ctx.mass, force=ctx.force,
            capped=True, gravity=ctx.gravity, centres=ctx.scene.fixture_centres,
            pin_radii=f.pin_radii, stiffening=ctx.settings.stiffening,
            patches=ctx.scene.patches, hole_pins=f.hole_of, hardware=ctx.hardware)
    return ctx.capped_scene


def _capped_bound(ctx: Context) -> float:
    return capped_bound(_capped_scene(ctx).settings, ctx.wq_sim.quality_capped)


def capped(ctx: Context) -> CheckResult:
    """Random wrenches within Q against plungers capped at F: the part stays put."""
    if not ctx.runs_trials:
        return _skipped("capped")
    if ctx.wq_sim is None or not ctx.wq_sim.quality_capped > 0:  # simulate_always
        return _skipped("capped", "MuJoCo's contacts have no Q_capped: no capped drift bound")
    bound = _capped_bound(ctx)
    trials = _random_trials(ctx, _capped_scene(ctx), "capped", bound)
    return _mode_result(ctx, "capped", trials, bound, Reason.CAPPED_SLIP)


def _capacity_where_it_settled(ctx: Context, scene: Scene, direction) -> float | None:
    """After a trial: how hard (units of F) the fixture's pins, capped at F each, can push
    back along ``direction`` with the part where it came to rest (MuJoCo's contacts there,
    about the moved centre of mass), and with its weight under gravity."""
    m, d = scene.model, scene.data
    mujoco.mj_forward(m, d)
    pts, nrm, who = sim_contacts(scene)
    if not len(pts):
        return None
    centre = np.array(d.xipos[scene.part_body])
    w = contact_wrenches(pts, nrm, ctx.fixture.lam, centre)
    load = None
    if ctx.gravity:
        load = np.array([0.0, 0.0, -GRAVITY * ctx.mass / ctx.force, 0.0, 0.0, 0.0])
    return capped_capacity(w, direction, groups=who, load=load)


def _settles(ctx: Context, scene: Scene, direction, magnitude: float) -> float | None:
    """Where the capped fixture's static model (:mod:`fixverify.sim.settle`) rests the part
    under ``magnitude`` F along the unit wrench ``direction``: metres, or None."""
    s, f = scene.settings, ctx.fixture
    u = np.asarray(direction, dtype=np.float64)
    wrench = np.concatenate([s.force * magnitude * u[:3], s.force * magnitude * u[3:] / f.lam])
    give = 1.0 / s.plunger_kp + penetration(s, 1.0 / s.mass)  # m per N
    return settle_displacement(f.points, f.normals, f.reference_point, ctx.part.rho, s.size,
                               wrench, s.force, 1.0 / give)


def threshold(ctx: Context) -> CheckResult:
    """Along the weakest capped direction: holds at 0.95 Q_capped F, slips at 1.05.

    A part that does not slip at 1.05 may have re-seated: moving by less than the bound, its
    contacts rolled to a pose where the pins resist more along the push (second order: seven
    pins on a thin plate, whose Q_capped comes from the edge pins' 0.1 mm offsets from the
    mid-plane, gain 5 % within 1e-4 L). That is the fixture's physics, not an error of the
    simulation, when the pins' own contacts where it settled, capped at F, resist the push
    (``capped_capacity``); the check then passes and says so. Otherwise it fails."""
    if not ctx.simulable:
        return _skipped("threshold")
    elastic = _capped_bound(ctx)
    qc = ctx.wq_sim.quality_capped
    u = ctx.wq_sim.weakest_capped
    scene = _capped_scene(ctx)
    settles = _settles(ctx, scene, u, HOLD_FACTOR * qc * ctx.scale)
    bound = elastic if settles is None else max(elastic, SETTLE_SAFETY * settles)
    trials = []
    hold_t = ctx.hold_time(THRESHOLD_HOLD_T, bound, (SLIP_FACTOR - 1.0) * qc * ctx.scale)
    for kind, factor in (("hold_0.95", HOLD_FACTOR), ("slip_1.05", SLIP_FACTOR)):
        trials.append(run_trial(ctx, scene, kind, u, factor * qc * ctx.scale, bound,
                                hold_t=hold_t, stop_when_moved=True))
        ctx.progress()
    hold, slip = trials
    size = ctx.settings.size
    data = {"quality_capped_sim": qc, "capacity_where_it_settled": None,
            "settles_at": None if settles is None else settles / size, "bound": bound / size,
            "elastic_bound": elastic / size}
    line = (f"holds at 0.95 Q_capped F: {'yes' if hold.held else 'NO'}   slips at 1.05: "
            f"{'yes' if not slip.held else 'NO'}")
    if bound > elastic:
        line += (f"   (at 0.95 the static model settles it {settles / size:.2g} L away: "
                 f"bound {bound / size:.2g} L)")
    if hold_t > THRESHOLD_HOLD_T:
        line += f"   (each push lasted {hold_t:.3g} T)"
    reseated = False
    if slip.held:  # the scene's data is still at the end of the slip trial
        cap = _capacity_where_it_settled(ctx, scene, u)
        data["capacity_where_it_settled"] = cap
        reseated = cap is not None and cap >= slip.magnitude * (1.0 - RESEAT_RTOL)
        if reseated:
            moved = max(slip.max_translation, ctx.part.rho * slip.max_rotation) / ctx.settings.size
            line += (f", it re-seated: where it settled ({moved:.2g} L away) its pins resist "
                     f"{cap / (qc * ctx.scale):.3g} Q_capped F (second order)")
        else:
            got = "no contact" if cap is None else f"{cap / (qc * ctx.scale):.3g} Q_capped F"
            line += f" (where it settled its pins resist {got}: something else holds it)"
    reasons = (((Reason.CAPPED_SLIP,) if not hold.held else ())
               + ((Reason.THRESHOLD,) if slip.held and not reseated else ())
               + ((Reason.HARDWARE_CONTACT,) if hold.touched else ()))
    if hold.touched:
        line += f"   at 0.95 the part touched {', '.join(hold.touched)}"
    notes = ()
    if reseated:
        notes = ("under 1.05 Q_capped F the part re-seated on its pins instead of slipping: the "
                 "force limit is soft for this fixture (a small motion raises it), so treat "
                 "Q_capped as its first-order value",)
    return CheckResult("threshold", "fail" if reasons else "pass", line, reasons, data,
                       tuple(trials), notes=notes)


def _moved_contact_set(ctx: Context):
    """(index, triangle) of a swap that makes a 7-set clearly not form closure."""
    part, f = ctx.part, ctx.fixture
    cand = ctx.rng.choice(part.triangle_count, size=min(2000, part.triangle_count), replace=False)
    wall = ctx.wrenches(part.centroids[cand], part.normals[cand])
    base = ctx.wrenches(f.points, f.normals)
    sets = np.repeat(base[None, None], len(cand), axis=0).repeat(7, axis=1)  # (c, 7, 7, 6)
    for i in range(7):
        sets[:, i, i] = wall
    flat = np.ascontiguousarray(sets.reshape(-1, 7, 6))
    q = np.empty(len(flat))
    _quality7_batch(flat, q)
    k = int(np.argmin(q))
    return k % 7, int(cand[k // 7])


def _control(ctx: Context, scene: Scene, kind: str, points, normals) -> TrialResult:
    """Push a set that is not form closure along its escape wrench (from MuJoCo's contacts
    when it has them): the part must move."""
    e = escape_wrench(ctx.wrenches(scene.sim_points, scene.sim_normals)) if len(scene.sim_points) else None
    if e is None:
        e = escape_wrench(ctx.wrenches(points, normals))
    res = ctx.results.get("rigid")
    bound = res.data["drift_bound"] if res is not None and res.status != "skip" else ctx.rigid_bound(ctx.push)
    tr = run_trial(ctx, scene, kind, e, ctx.push, bound, ctx.hold_time(HOLD_T, bound, ctx.push),
                   stop_when_moved=True)
    ctx.progress()
    return tr


def controls(ctx: Context) -> CheckResult:
    """Sets that are not form closure must move: each contact removed in turn (those whose
    removal leaves form closure are redundant and skipped), one contact moved (seven-contact
    sets), or, for a set that is not form closure, the set itself. Without gravity: the
    weight could press the part into the remaining fixtures and hide the motion."""
    f = ctx.fixture
    trials, redundant = [], []
    if ctx.quality > 0:
        for k in range(f.count):
            keep = [i for i in range(f.count) if i != k]
            if quality(f.points[keep], f.normals[keep], f.lam, f.reference_point) > 0:
                redundant.append(f.names[k])
                continue
            trials.append(_control(ctx, ctx.subscene(keep), f"removed_{f.names[k]}",
                                   f.points[keep], f.normals[keep]))
        if f.count == 7:
            i, tri = _moved_contact_set(ctx)
            pts, nrm = f.points.copy(), f.normals.copy()
            pts[i], nrm[i] = ctx.part.centroids[tri], ctx.part.normals[tri]
            patches = list(ctx.scene.patches)
            tip = float(ctx.scene.model.geom_size[ctx.scene.fixture_geoms[i]][0])
            patches[i] = contact_patches(ctx.part, pts[[i]], nrm[[i]], [tip], [tri])[0]
            sc = assemble_scene(ctx.part, ctx.pieces, pts, nrm, mass=ctx.mass, force=ctx.force,
                                pin_radii=f.pin_radii, stiffening=ctx.settings.stiffening,
                                patches=patches, hole_pins=f.hole_of, hardware=ctx.hardware)
            trials.append(_control(ctx, sc, f"moved_{f.names[i]}_to_{tri}", pts, nrm))
    else:
        trials.append(_control(ctx, ctx.subscene(list(range(f.count))), "escape", f.points, f.normals))
    held = [t.kind for t in trials if t.held]
    line = f"{len(trials) - len(held)}/{len(trials)} moved ({', '.join(t.kind for t in trials)})"
    stopped = [f"{t.kind} by {', '.join(t.touched)}" for t in trials if t.held and t.touched]
    if stopped:  # a support stood where the broken fixture let the part go
        line += f"; held by the hardware: {'; '.join(stopped)}"
    if redundant:
        line += f"; redundant contacts (removing one leaves form closure): {', '.join(redundant)}"
    data = {"redundant": redundant}
    if held:
        return CheckResult("controls", "fail", line, (Reason.CONTROL_NOT_CAUGHT,), data,
                           tuple(trials), notes=("a control did not move: " + ", ".join(held),))
    return CheckResult("controls", "pass", line, data=data, trials=tuple(trials))


def accuracy(ctx: Context) -> CheckResult:
    """Locating accuracy of the six locators (fixverify.geometry.locating) and, asked for,
    its proof in MuJoCo (fixverify.sim.accuracy)."""
    from ..geometry.locating import accuracy as locating_accuracy

    f = ctx.fixture
    loc, clamps = f.locators_and_clamps()
    acc = locating_accuracy(f.points, f.normals, f.reference_point, ctx.part.vertices,
                            ctx.part.rho, locators=loc)
    tol = ctx.locator_tolerance
    data = {"accuracy": acc.as_dict(f.names, None if tol is None else tol * ctx.part.scale)}
    if tol is not None and data["accuracy"].get("worst_displacement") is not None:
        for key in ("locator_tolerance", "worst_displacement", "rms_displacement"):
            data["accuracy"][key] /= ctx.part.scale  # in the part's unit
    if not np.isfinite(acc.worst_displacement_per_unit):
        line = (f"locators {', '.join(f.names[i] for i in loc)} leave a motion free: they do "
                "not determine the part's pose")
        return CheckResult("accuracy", "fail", line, (Reason.NOT_LOCATED,), data)
    line = (f"locators {', '.join(f.names[i] for i in loc)}; clamps "
            f"{', '.join(f.names[i] for i in clamps) or '-'}: worst {acc.worst_displacement_per_unit:.3g}, "
            f"RMS {acc.rms_displacement_per_unit:.3g} per unit of locator error; D-opt "
            f"{acc.d_optimality:.3g}")
    if tol is not None:
        line += f"; at +/-{tol:g} {f.unit}: worst {data['accuracy']['worst_displacement']:.3g} {f.unit}"
    if not ctx.prove_accuracy:
        return CheckResult("accuracy", "pass", line, data=data)
    if not ctx.simulable or not clamps:
        return CheckResult("accuracy", "pass", line + " (no MuJoCo proof: " + (
            "needs a clamp)" if not clamps else "needs form closure)"), data=data)
    from .accuracy import prove_accuracy

    proof = prove_accuracy(ctx, loc, clamps, acc.matrix)
    data["accuracy"]["simulation"] = proof
    line += (f"\n          MuJoCo: worst disagreement {100 * proof['worst_error']:.2g} % over "
             f"{proof['cases']} displaced-locator cases; swapped-G control "
             f"{'caught' if proof['control_caught'] else 'NOT caught'}")
    ok = proof["worst_error"] <= proof["tolerance"] and proof["control_caught"]
    return CheckResult("accuracy", "pass" if ok else "fail", line,
                       () if ok else (Reason.ACCURACY_MISMATCH,), data)


#: The checks, in the order they run; each a function of the Context.
CHECKS: tuple[Callable[[Context], CheckResult], ...] = (
    claimed, closure, buildable, placement, rigid, capped, threshold, controls, accuracy,
)
