"""Perturbation trials in MuJoCo: does this fixture hold the part?

Modes (DESIGN.md, "Verification in MuJoCo"):

* rigid: fixed fixtures; random wrench directions, magnitudes up to Q; the part must stay
  within the drift bound ``10 (1 - d_min) tau^2 a``, MuJoCo's steady-state soft-contact
  penetration ``(1 - d) tau^2 (f / m)`` with a safety factor of 10, where ``a = F K / m``
  (a wrench within Q needs a total contact force of at most F, times the ``scale`` K);
* capped: plungers whose force is capped at F; every wrench up to Q F must hold (the
  sum-limited polytope lies inside the capped one), and along the weakest direction of
  Q_capped the part must hold at 0.95 and slip at 1.05 of Q_capped F. The drift bound is
  five plunger deflections at the cap over Q_capped: ``5 (F / kp) / Q_capped``;
* controls on every run: each fixture removed in turn, and (for form-closure plans) one
  contact moved so the set is not form closure, each pushed along its escape wrench: all
  must move. A control that holds makes the verdict FAIL: the verifier is not to be
  trusted on this part. Controls always run without gravity: the weight could press the
  part into the remaining fixtures and hide the very motion they must show.

A wrench ``omega`` in the lam metric is applied as force ``F omega[:3]`` and torque
``F omega[3:] / lam`` at the centre of mass, ramped over T/4 and held for 2T (3T for the
threshold trials), T being the scene's time scale. Motion is measured as the translation
of the centre of mass and as ``rho * angle`` (the displacement of the farthest vertex).
"""

from __future__ import annotations

import enum
import platform
import time
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from ..errors import OptionError
from ..geometry.decompose import CoacdOptions, decompose_part
from ..geometry.mesh import Part
from ..geometry.wrench import _quality7_batch, contact_wrenches, escape_wrench, quality
from ..planning.files import part_for_plan
from ..planning.search import Plan
from ..tolerances import FREE_MOTION_RTOL, QUALITY_ATOL, QUALITY_RTOL
from .scene import Scene, assemble_scene, quality_sim

__all__ = ["ModeResult", "Reason", "Report", "TrialResult", "Verdict", "verify"]

#: Safety factor on the rigid steady-state penetration.
RIGID_SAFETY = 10.0
#: Plunger deflections at the cap allowed (over Q_capped) in capped mode.
CAPPED_SAFETY = 5.0
#: Q from MuJoCo's contacts may differ from the plan's by this fraction before the report
#: notes that the collision surface departs from the mesh at the fixtures.
QUALITY_SIM_RTOL = 0.05
#: A control push is stopped once the part has moved this fraction of its size.
MOVED_STOP = 0.02
#: Ramp and hold durations in time scales T.
RAMP_T, HOLD_T, THRESHOLD_HOLD_T = 0.25, 2.0, 3.0
#: A drift bound above this fraction of the part's size cannot tell held from moved: the
#: verdict says the settings cannot judge the part instead of counting such trials as held.
BOUND_LIMIT = 0.01
#: Threshold factors on Q_capped F.
HOLD_FACTOR, SLIP_FACTOR = 0.95, 1.05


class Verdict(enum.Enum):
    PASS = "the fixture holds the part"
    FAIL = "the fixture does not hold the part, or the evidence is not trustworthy"

    @property
    def message(self) -> str:
        return self.value


class Reason(enum.Enum):
    """Why the verdict is what it is; each value is its message."""

    OK = "every trial held and every control moved"
    NOT_FORM_CLOSURE = "the plan is not form closure: pushed along its escape wrench the part moves"
    QUALITY_MISMATCH = "the plan's claimed quality does not match the quality of its contacts"
    PLACEMENT = "a fixture could not be placed against the collision surface within the gap bound"
    QUALITY_SIM = "MuJoCo's contacts on the collision surface are not form closure (lower --coacd-threshold)"
    RIGID_DRIFT = "under rigid fixtures a wrench within Q moved the part beyond the drift bound"
    CAPPED_SLIP = "under force-capped plungers a wrench that must hold (within Q*F, or 0.95 Q_capped*F along the weakest direction) moved the part beyond the drift bound"
    THRESHOLD = "along the weakest capped direction the part did not slip at 1.05 Q_capped*F: the simulation does not show the force limit, so its evidence is not trustworthy"
    CONTROL_NOT_CAUGHT = "a control that must move did not: the verifier cannot be trusted on this part"
    BOUND_TOO_LOOSE = "a drift bound exceeds 1 % of the part's size (Q_capped from MuJoCo's contacts is tiny): these settings cannot judge whether the part stays put"
    FREE_MOTION = "the surface admits a motion no frictionless contact resists (a body of revolution): no fixture of this kind holds the real part"
    SIM_WARNING = "MuJoCo raised a warning during a trial"

    @property
    def message(self) -> str:
        return self.value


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

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "direction": list(self.direction),
            "magnitude": self.magnitude,
            "held": self.held,
            "max_translation": self.max_translation,
            "max_rotation": self.max_rotation,
            "max_fixture_force": self.max_fixture_force,
            "warnings": self.warnings,
        }


@dataclass(frozen=True)
class ModeResult:
    mode: str
    drift_bound: float  # m, on translation and on rho * rotation
    trials: tuple[TrialResult, ...]

    @property
    def held(self) -> int:
        return sum(t.held for t in self.trials)

    def summary(self, size: float) -> dict:
        tr = self.trials
        return {
            "mode": self.mode,
            "trials": len(tr),
            "held": self.held,
            "drift_bound": self.drift_bound,
            "drift_bound_fraction": self.drift_bound / size,
            "max_translation": max((t.max_translation for t in tr), default=0.0),
            "max_translation_fraction": max((t.max_translation for t in tr), default=0.0) / size,
            "max_rotation": max((t.max_rotation for t in tr), default=0.0),
            "max_fixture_force": max((t.max_fixture_force for t in tr), default=0.0),
            "details": [t.as_dict() for t in tr],
        }


@dataclass(frozen=True)
class Report:
    """Verdict of one verification, and all the evidence behind it."""

    verdict: Verdict
    reason: Reason
    notes: tuple[str, ...]
    quality: float
    quality_recomputed: float
    quality_sim: float | None
    quality_capped_sim: float | None
    gap_max: float
    gap_bound: float
    normal_deviation_deg: float
    rigid: ModeResult | None
    capped: ModeResult | None
    threshold: tuple[TrialResult, ...]
    controls: tuple[TrialResult, ...]
    settings: dict
    part: dict
    seconds: dict
    seed: int
    scale: float
    mujoco_version: str = field(default_factory=mujoco.mj_versionString)

    @property
    def passed(self) -> bool:
        return self.verdict is Verdict.PASS

    def as_dict(self) -> dict:
        size = self.settings.get("size", 1.0)
        return {
            "format": "fixverify.report/1",
            "verdict": self.verdict.name,
            "reason": self.reason.name.lower(),
            "reason_message": self.reason.message,
            "notes": list(self.notes),
            "quality": self.quality,
            "quality_recomputed": self.quality_recomputed,
            "quality_sim": self.quality_sim,
            "quality_capped_sim": self.quality_capped_sim,
            "gap_max": self.gap_max,
            "gap_bound": self.gap_bound,
            "normal_deviation_deg": self.normal_deviation_deg,
            "rigid": None if self.rigid is None else self.rigid.summary(size),
            "capped": None if self.capped is None else self.capped.summary(size),
            "threshold": [t.as_dict() for t in self.threshold],
            "controls": [t.as_dict() for t in self.controls],
            "settings": self.settings,
            "part": self.part,
            "mujoco_version": self.mujoco_version,
            "python": platform.python_version(),
            "seed": self.seed,
            "scale": self.scale,
            "seconds": self.seconds,
        }


def _run_trial(scene: Scene, kind: str, direction: np.ndarray, magnitude: float, lam: float,
               bound: float, rho: float, hold_t: float = HOLD_T, stop_when_moved: bool = False
               ) -> TrialResult:
    """Push the part with ``magnitude * F`` along the unit wrench ``direction``."""
    m, d, s = scene.model, scene.data, scene.settings
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    u = np.asarray(direction, dtype=np.float64)
    wrench = np.concatenate([s.force * magnitude * u[:3], s.force * magnitude * u[3:] / lam])
    n_ramp = max(1, int(round(RAMP_T * s.time_scale / s.timestep)))
    n_total = n_ramp + int(round(hold_t * s.time_scale / s.timestep))
    x0 = d.qpos[:3].copy()
    q0 = d.qpos[3:7].copy()
    max_t = max_r = max_f = 0.0
    qrel = np.empty(4)
    q0inv = np.empty(4)
    mujoco.mju_negQuat(q0inv, q0)
    force6 = np.empty(6)
    stop_at = MOVED_STOP * s.size
    for i in range(n_total):
        d.xfrc_applied[scene.part_body] = wrench * min(1.0, (i + 1) / n_ramp)
        mujoco.mj_step(m, d)
        max_t = max(max_t, float(np.linalg.norm(d.qpos[:3] - x0)))
        mujoco.mju_mulQuat(qrel, q0inv, d.qpos[3:7])
        max_r = max(max_r, 2.0 * float(np.arccos(min(1.0, abs(qrel[0])))))
        if scene.capped:
            if m.nu:
                max_f = max(max_f, float(np.max(d.actuator_force)))
        else:
            for c in range(d.ncon):
                if d.contact[c].efc_address >= 0:
                    mujoco.mj_contactForce(m, d, c, force6)
                    max_f = max(max_f, float(force6[0]))
        if stop_when_moved and max(max_t, rho * max_r) > stop_at:
            break
    held = max_t <= bound and rho * max_r <= bound
    return TrialResult(kind, tuple(float(x) for x in u), float(magnitude), bool(held), max_t,
                       max_r, max_f, int(np.sum(d.warning.number)))


def _capped_holds(scene: Scene, lam: float, reference, weight: float) -> bool:
    """Can force-capped fixtures (each push in [0, 1] F) balance the weight (``weight`` F
    along -z) alone? An LP on MuJoCo's own contacts."""
    from scipy.optimize import linprog

    w = contact_wrenches(scene.sim_points, scene.sim_normals, lam, reference)
    need = np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0])  # the contacts must push +z
    res = linprog(np.zeros(len(w)), A_eq=w.T, b_eq=need, bounds=[(0.0, 1.0)] * len(w),
                  method="highs")
    return bool(res.status == 0)


def _random_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 6))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _moved_contact_set(plan: Plan, part: Part, rng: np.random.Generator):
    """(index, triangle) of a swap that makes the set clearly not form closure."""
    cand = rng.choice(part.triangle_count, size=min(2000, part.triangle_count), replace=False)
    wall = contact_wrenches(part.centroids[cand], part.normals[cand], plan.lam, plan.reference_point)
    base = plan.wrenches
    sets = np.repeat(base[None, None], len(cand), axis=0).repeat(7, axis=1)  # (c, 7, 7, 6)
    for i in range(7):
        sets[:, i, i] = wall
    flat = np.ascontiguousarray(sets.reshape(-1, 7, 6))
    q = np.empty(len(flat))
    _quality7_batch(flat, q)
    k = int(np.argmin(q))
    return k % 7, int(cand[k // 7]), float(q[k])


def verify(
    plan: Plan,
    *,
    part: Part | None = None,
    force: float | None = None,
    mass: float | None = None,
    density: float = 1000.0,
    trials: int = 12,
    seed: int = 0,
    scale: float = 1.0,
    gravity: bool = False,
    coacd: CoacdOptions | None = None,
    use_cache: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Report:
    """Verify a plan in MuJoCo physics (see module doc).

    Parameters
    ----------
    plan : Plan
    part : Part, optional
        The planned part; loaded from ``plan.mesh.path`` when omitted.
    force : float, optional
        Fixture force budget F in newtons; default the part's weight m g.
    mass, density : float
        Part mass in kg, or density in kg/m^3 (default 1000) when mass is not given.
    trials : int
        Random-direction trials per mode.
    scale : float
        Multiplies every perturbation magnitude (probe the margin).
    gravity : bool
        Gravity on (off by default: Q says nothing of the part's weight).
    """
    if trials < 1:
        raise OptionError(f"trials={trials}: give at least 1")
    if not (scale > 0 and np.isfinite(scale)):
        raise OptionError(f"scale={scale}: give a positive number")
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    notes: list[str] = []
    q_re = quality(plan.points, plan.normals, plan.lam, plan.reference_point)
    mismatch = abs(q_re - plan.quality) > QUALITY_ATOL + QUALITY_RTOL * abs(q_re)
    if mismatch:
        notes.append(f"claimed Q {plan.quality:.6g}, recomputed from the contacts {q_re:.6g}")
    part = part_for_plan(plan, part)
    ratio = plan.mesh.get("free_motion_ratio")
    if not isinstance(ratio, (int, float)):  # plans written before the ratio was recorded
        ratio, _ = part.free_motion()
    if ratio < FREE_MOTION_RTOL:
        notes.append(
            f"the surface nearly admits a free motion (ratio {ratio:.3g}; a body of "
            "revolution?): no frictionless fixture holds the real part"
        )
    if mass is None:
        if not (density > 0 and np.isfinite(density)):
            raise OptionError(f"density={density}: give a positive number of kg/m^3")
        mass = density * part.volume
    if force is None:
        force = mass * 9.81
    seconds["load"] = time.perf_counter() - t0

    t = time.perf_counter()
    pieces, dinfo = decompose_part(part, coacd, use_cache=use_cache)
    seconds["decompose"] = time.perf_counter() - t

    t = time.perf_counter()
    rigid_scene = assemble_scene(part, pieces, plan.points, plan.normals, mass=mass, force=force,
                              gravity=gravity)
    s = rigid_scene.settings
    gap_bound = 1e-5 * s.size
    gap_max = float(np.max(np.abs(rigid_scene.gaps))) if len(rigid_scene.gaps) else 0.0
    wq_sim = quality_sim(rigid_scene, plan.lam, plan.reference_point)
    q_sim = None if wq_sim is None else wq_sim.quality
    qc_sim = None if wq_sim is None else wq_sim.quality_capped
    seconds["scene"] = time.perf_counter() - t
    if gravity and qc_sim is not None and 9.81 * mass / force > qc_sim:
        holds = _capped_holds(rigid_scene, plan.lam, plan.reference_point, 9.81 * mass / force)
        notes.append(
            f"with gravity the weight alone ({9.81 * mass:.4g} N) is {9.81 * mass / force:.3g} F, "
            f"more than force-capped fixtures resist in their weakest direction (Q_capped = "
            f"{qc_sim:.3g}); " + ("they can hold the weight itself, but perturbations on top of "
                                  "it may slip" if holds else "they cannot hold even the weight: "
                                  "expect capped slips") + "; raise --force"
        )
    if q_sim is not None and plan.quality > 0 and abs(q_sim - plan.quality) > QUALITY_SIM_RTOL * plan.quality:
        notes.append(
            f"Q from MuJoCo's contacts is {q_sim:.4g} against {plan.quality:.4g} planned: the convex "
            f"pieces tilt the contact normals by up to {rigid_scene.normal_deviation_deg:.2g} deg; "
            "a lower --coacd-threshold follows the mesh more closely"
        )
    rng = np.random.default_rng(seed)
    rho = part.rho
    total_steps = (2 * trials + 2 + 8) if plan.form_closure else 8
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(done[0], total_steps)

    rigid = capped = None
    threshold: list[TrialResult] = []
    controls: list[TrialResult] = []
    base = q_sim if (q_sim is not None and q_sim > 0) else max(plan.quality, 0.0)
    push = max(base, 0.05) * scale  # control pushes: at least 5 % of F

    if plan.form_closure and q_sim is not None and q_sim > 0:
        t = time.perf_counter()
        # a wrench within Q needs a total contact force <= F * scale (sum-limited polytope);
        # with gravity the fixtures carry the weight on top of it
        a_max = (force * scale + (9.81 * mass if gravity else 0.0)) / mass
        rigid_bound = RIGID_SAFETY * (1.0 - s.solimp[0]) * s.solref[0] ** 2 * a_max
        def random_trials(scene: Scene, mode: str, bound: float) -> ModeResult:
            """Random directions; magnitudes Q*scale (first) and U(0.5, 1] Q*scale."""
            dirs = _random_directions(rng, trials)
            mags = plan.quality * scale * np.concatenate([[1.0], rng.uniform(0.5, 1.0, trials - 1)])
            res = []
            for u, mg in zip(dirs, mags):
                res.append(_run_trial(scene, mode, u, mg, plan.lam, bound, rho))
                tick()
            return ModeResult(mode, bound, tuple(res))

        rigid = random_trials(rigid_scene, "rigid", rigid_bound)
        seconds["rigid"] = time.perf_counter() - t

        t = time.perf_counter()
        cap_scene = assemble_scene(part, pieces, plan.points, plan.normals, mass=mass, force=force,
                                capped=True, gravity=gravity, centres=rigid_scene.fixture_centres)
        cs = cap_scene.settings
        capped_bound = CAPPED_SAFETY * (cs.force / cs.plunger_kp) / qc_sim
        capped = random_trials(cap_scene, "capped", capped_bound)
        for kind, factor in (("hold_0.95", HOLD_FACTOR), ("slip_1.05", SLIP_FACTOR)):
            threshold.append(_run_trial(cap_scene, kind, wq_sim.weakest_capped,
                                        factor * qc_sim * scale, plan.lam, capped_bound, rho,
                                        hold_t=THRESHOLD_HOLD_T))
            tick()
        seconds["capped"] = time.perf_counter() - t

    t = time.perf_counter()
    pts, nrm = plan.points, plan.normals
    if plan.form_closure:
        for k in range(7):
            keep = [i for i in range(7) if i != k]
            sc = assemble_scene(part, pieces, pts[keep], nrm[keep], mass=mass, force=force,
                                centres=rigid_scene.fixture_centres[keep])
            e = escape_wrench(contact_wrenches(sc.sim_points, sc.sim_normals, plan.lam,
                                               plan.reference_point)) if len(sc.sim_points) else None
            if e is None:
                e = escape_wrench(contact_wrenches(pts[keep], nrm[keep], plan.lam, plan.reference_point))
            controls.append(_run_trial(sc, f"removed_{k}", e, push, plan.lam,
                                       rigid.drift_bound if rigid else gap_bound, rho,
                                       stop_when_moved=True))
            tick()
        i, tri, qbad = _moved_contact_set(plan, part, rng)
        pts2, nrm2 = pts.copy(), nrm.copy()
        pts2[i], nrm2[i] = part.centroids[tri], part.normals[tri]
        sc = assemble_scene(part, pieces, pts2, nrm2, mass=mass, force=force)
        w2 = contact_wrenches(sc.sim_points, sc.sim_normals, plan.lam, plan.reference_point) \
            if len(sc.sim_points) >= 7 else contact_wrenches(pts2, nrm2, plan.lam, plan.reference_point)
        e = escape_wrench(w2)
        if e is None:
            e = escape_wrench(contact_wrenches(pts2, nrm2, plan.lam, plan.reference_point))
        controls.append(_run_trial(sc, f"moved_{i}_to_{tri}", e, push, plan.lam,
                                   rigid.drift_bound if rigid else gap_bound, rho,
                                   stop_when_moved=True))
        tick()
    else:
        e = escape_wrench(plan.wrenches)
        a_max = force * push / mass
        bound = RIGID_SAFETY * (1.0 - s.solimp[0]) * s.solref[0] ** 2 * a_max
        free = rigid_scene if not gravity else assemble_scene(
            part, pieces, plan.points, plan.normals, mass=mass, force=force,
            centres=rigid_scene.fixture_centres)
        controls.append(_run_trial(free, "escape", e, push, plan.lam, bound, rho,
                                   stop_when_moved=True))
        tick()
    seconds["controls"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0

    # verdict, in order of what undermines the evidence most
    all_trials = list(rigid.trials if rigid else ()) + list(capped.trials if capped else ()) \
        + threshold + controls
    warned = sum(tr.warnings for tr in all_trials)
    reason = Reason.OK
    if mismatch:
        reason = Reason.QUALITY_MISMATCH
    elif not plan.form_closure:
        reason = Reason.FREE_MOTION if ratio < FREE_MOTION_RTOL else Reason.NOT_FORM_CLOSURE
    elif any(tr.held for tr in controls):
        reason = Reason.CONTROL_NOT_CAUGHT
    elif warned:
        reason = Reason.SIM_WARNING
    elif gap_max > gap_bound:
        reason = Reason.PLACEMENT
    elif q_sim is None or q_sim <= 0:
        reason = Reason.FREE_MOTION if ratio < FREE_MOTION_RTOL else Reason.QUALITY_SIM
    elif max(rigid.drift_bound if rigid else 0.0, capped.drift_bound if capped else 0.0) \
            > BOUND_LIMIT * s.size:
        reason = Reason.BOUND_TOO_LOOSE
    elif rigid is not None and rigid.held < len(rigid.trials):
        reason = Reason.RIGID_DRIFT
    elif (capped is not None and capped.held < len(capped.trials)) or (
        threshold and not threshold[0].held
    ):
        reason = Reason.CAPPED_SLIP
    elif threshold and threshold[1].held:
        reason = Reason.THRESHOLD
    if any(tr.held for tr in controls) and reason is not Reason.CONTROL_NOT_CAUGHT:
        notes.append("a control did not move: " + ", ".join(tr.kind for tr in controls if tr.held))
    settings = s.as_dict()
    settings.update({"density": mass / part.volume, "gravity": bool(gravity),
                     "coacd": dinfo, "ramp_T": RAMP_T, "hold_T": HOLD_T,
                     "threshold_hold_T": THRESHOLD_HOLD_T})
    return Report(
        verdict=Verdict.PASS if reason is Reason.OK else Verdict.FAIL,
        reason=reason,
        notes=tuple(notes),
        quality=float(plan.quality),
        quality_recomputed=float(q_re),
        quality_sim=q_sim,
        quality_capped_sim=qc_sim,
        gap_max=gap_max,
        gap_bound=gap_bound,
        normal_deviation_deg=rigid_scene.normal_deviation_deg,
        rigid=rigid,
        capped=capped,
        threshold=tuple(threshold),
        controls=tuple(controls),
        settings=settings,
        part={"path": plan.mesh.get("path"), "triangles": part.triangle_count,
              "size": s.size, "mass": mass, "rho": rho, "pieces": dinfo["pieces"]},
        seconds={k: round(v, 3) for k, v in seconds.items()},
        seed=int(seed),
        scale=float(scale),
    )
