"""Verification in MuJoCo: does this fixture hold the part, and how precisely?

A verification is the sequence of named checks in :data:`fixverify.sim.checks.CHECKS`
(claimed, closure, buildable, placement, rigid, capped, threshold, controls, accuracy);
``verify`` builds their shared context, runs them, and takes the verdict's reason from the
first failure in precedence order (:data:`fixverify.sim.reasons.REASON_ORDER`).

Modes (docs/verification.md):

* rigid: fixed fixtures; random wrench directions, magnitudes up to Q; the part must stay
  within the drift bound ``10 (1 - d_min) tau^2 a A``: MuJoCo's steady-state soft-contact
  penetration ``(1 - d) tau^2 (f / m)`` with a safety factor of 10, where ``a = F K / m``
  (a wrench within Q needs a total contact force of at most F, times the ``scale`` K),
  times the fixture's amplification A (how far the part moves per unit of contact give,
  :func:`fixverify.geometry.locating.amplification`: 1.3 to 2.7 on blocks, 392 for seven
  pins on a thin plate);
* capped: plungers whose force is capped at F; every wrench up to Q F must hold (the
  sum-limited polytope lies inside the capped one), and along the weakest direction of
  Q_capped the part must hold at 0.95 and slip at 1.05 of Q_capped F. The drift bound is
  ten times what a plunger and its contact give at the cap, over Q_capped;
* stiffness: where those bounds would pass 5e-4 L (a tiny Q, a large A) the scene's
  contacts and plungers are made stiffer by the ratio, up to 100 times, and the report
  says so; every push is held long enough that a free part would move ten bounds;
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

import os
import platform
import time
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from ..errors import OptionError
from ..geometry.decompose import CoacdOptions, decompose_part
from ..geometry.mesh import Part
from ..planning.files import part_for_plan, read_plan
from ..planning.fixture import Fixture, Objection, fixture_from_plan, read_fixture
from ..planning.search import Plan
from .checks import (
    CHECKS,
    HOLD_T,
    RAMP_T,
    THRESHOLD_HOLD_T,
    CheckResult,
    Context,
    TrialResult,
    stiffness_for,
)
from .defaults import DEFAULT_DENSITY, DEFAULT_TRIALS
from .reasons import INCONCLUSIVE_REASONS, REASON_ORDER, Reason, Verdict
from .scene import GRAVITY, assemble_scene, quality_sim

__all__ = ["ModeResult", "Reason", "Report", "TrialResult", "Verdict", "as_fixture", "scene_check", "scene_objection", "verify"]


@dataclass(frozen=True)
class ModeResult:
    mode: str
    drift_bound: float  # m, on translation and on rho * rotation
    trials: tuple[TrialResult, ...]

    @property
    def held(self) -> int:
        return sum(t.held for t in self.trials)


@dataclass(frozen=True)
class Report:
    """Verdict of one verification, and all the evidence behind it (one CheckResult a check)."""

    verdict: Verdict
    reason: Reason
    checks: tuple[CheckResult, ...]
    settings: dict
    part: dict
    contacts: dict  # names, roles, points (part unit), the fixture file
    seconds: dict
    seed: int
    scale: float
    mujoco_version: str = field(default_factory=mujoco.mj_versionString)

    @property
    def passed(self) -> bool:
        return self.verdict is Verdict.PASS

    def check(self, name: str) -> CheckResult:
        return next(c for c in self.checks if c.name == name)

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(n for c in self.checks for n in c.notes)

    def _mode(self, name: str) -> ModeResult | None:
        c = self.check(name)
        return None if c.status == "skip" else ModeResult(name, c.data["drift_bound"], c.trials)

    @property
    def rigid(self) -> ModeResult | None:
        return self._mode("rigid")

    @property
    def capped(self) -> ModeResult | None:
        return self._mode("capped")

    @property
    def threshold(self) -> tuple[TrialResult, ...]:
        return self.check("threshold").trials

    @property
    def controls(self) -> tuple[TrialResult, ...]:
        return self.check("controls").trials

    @property
    def accuracy(self) -> dict | None:
        return self.check("accuracy").data.get("accuracy")

    def as_dict(self) -> dict:
        place, closure = self.check("placement").data, self.check("closure").data

        def mode(name):
            c = self.check(name)
            return None if c.status == "skip" else {**c.data, "details": [t.as_dict() for t in c.trials]}

        return {
            "format": "fixverify.report/1",
            "verdict": self.verdict.name,
            "reason": self.reason.name.lower(),
            "reason_message": self.reason.message,
            "notes": list(self.notes),
            "checks": [c.as_dict() for c in self.checks],
            "quality": (closure["quality"] if self.check("claimed").data["quality_claimed"] is None
                        else self.check("claimed").data["quality_claimed"]),
            "quality_recomputed": closure["quality"],
            "quality_sim": place["quality_sim"],
            "quality_capped_sim": place["quality_capped_sim"],
            "gap_max": place["gap_max"],
            "gap_bound": place["gap_bound"],
            "normal_deviation_deg": place["normal_deviation_deg"],
            "rigid": mode("rigid"),
            "capped": mode("capped"),
            "threshold": [t.as_dict() for t in self.threshold],
            "controls": [t.as_dict() for t in self.controls],
            "accuracy": self.accuracy,
            "contacts": self.contacts,
            "settings": self.settings,
            "part": self.part,
            "mujoco_version": self.mujoco_version,
            "python": platform.python_version(),
            "seed": self.seed,
            "scale": self.scale,
            "seconds": self.seconds,
        }


def as_fixture(target, part: Part | None = None) -> Fixture:
    """A Plan, a Fixture, or the path of a plan (.json) or fixture (.toml) file."""
    if isinstance(target, (str, os.PathLike)):
        path = os.fspath(target)
        target = read_fixture(path, part) if path.endswith(".toml") else read_plan(path)
    if isinstance(target, Plan):
        return fixture_from_plan(target, part_for_plan(target, part))
    if isinstance(target, Fixture):
        return target
    raise OptionError(f"verify needs a Plan, a Fixture or a file path, got {type(target).__name__}")


def scene_objection(fixture: Fixture, build, *, pieces=None) -> Objection | None:
    """What MuJoCo's model says against a built fixture (``build``: its hardware, or None
    for the pins alone) before any push, or None: a pin whose body or tip touches the
    part's convex pieces away from its contact (where the pieces bridge a pocket the trials
    would judge the approximation), or a support the part touches at rest. The planner's
    ``layout_check`` (:func:`fixverify.planning.search.plan`); the decomposition is the one
    verification uses (cached), or ``pieces`` when given."""
    from .scene import fixture_scene

    scene = fixture_scene(fixture, hardware=build or (), pieces=pieces)
    if scene.stray:
        ks = tuple(sorted({k for k, *_ in scene.stray}))
        return Objection(f"in MuJoCo the pin of {', '.join(fixture.names[k] for k in ks)} touches "
                         "the part's convex pieces away from its contact", ks)
    if scene.hardware_touching:
        names = sorted({n for n, *_ in scene.hardware_touching})
        return Objection(f"in MuJoCo {', '.join(names)} touches the part at rest")
    return None


def scene_check(use_cache: bool = True, announce=None):
    """:func:`scene_objection` with each part's decomposition made once, for a plan's
    ``layout_check`` that must not write to or read from the cache (``use_cache=False``:
    ``fixverify run --no-cache``); the fixture's own CoACD options. ``announce()`` is
    called just before CoACD runs (:func:`~fixverify.geometry.decompose.decompose`)."""
    made: dict = {}

    def check(fixture: Fixture, build) -> Objection | None:
        key = (id(fixture.part), repr(fixture.coacd))
        if key not in made:
            opts = CoacdOptions.from_dict(fixture.coacd) if fixture.coacd else None
            made[key] = (fixture.part, decompose_part(fixture.part, opts, use_cache=use_cache,
                                                      announce=announce)[0])
        return scene_objection(fixture, build, pieces=made[key][1])

    return check


def _check_options(trials, scale, density, mass) -> None:
    if trials < 1:
        raise OptionError(f"trials={trials}: give at least 1")
    if not (scale > 0 and np.isfinite(scale)):
        raise OptionError(f"scale={scale}: give a positive number")
    if mass is None and not (density > 0 and np.isfinite(density)):
        raise OptionError(f"density={density}: give a positive number of kg/m^3")


def _context(fixture: Fixture, *, force, mass, density, trials, seed, scale, gravity, coacd,
             use_cache, locator_tolerance, prove_accuracy, progress,
             simulate_always: bool = False, hardware=(), announce=None) -> Context:
    part = fixture.part
    ratio = fixture.mesh.get("free_motion_ratio")
    if not isinstance(ratio, (int, float)):  # fixture files, and plans from before the ratio
        ratio, _ = part.free_motion()
    mass = density * part.volume if mass is None else mass
    force = mass * GRAVITY if force is None else force
    if coacd is None and fixture.coacd:  # a plan verifies on the pieces it was planned on
        coacd = CoacdOptions.from_dict(fixture.coacd)
    if fixture.wrench_quality.quality > 0 or simulate_always:
        pieces, dinfo = decompose_part(part, coacd, use_cache=use_cache, announce=announce)
    else:  # no trial runs on a set that is not form closure: its tips need only their
        # patches, and the escape control needs nothing else
        pieces, dinfo = [], {"pieces": 0, "cached": False, "key": None, "convex": False,
                             "method": None,
                             "skipped": "the contacts are not form closure: no trial runs"}
    scene = assemble_scene(part, pieces, fixture.points, fixture.normals, mass=mass, force=force,
                           gravity=gravity, pin_radii=fixture.pin_radii, triangles=fixture.triangles,
                           hole_pins=fixture.hole_of, hardware=hardware,
                           stiffening=stiffness_for(fixture, part, mass, force, scale, gravity))
    total = 2 * trials + 3 + fixture.count + (6 * 2 + 4 if prove_accuracy else 0)
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(min(done[0], total), total)

    ctx = Context(fixture, part, pieces, mass, force, gravity, scale, trials,
                  np.random.default_rng(seed), scene,
                  quality_sim(scene, fixture.lam, fixture.reference_point), float(ratio),
                  locator_tolerance, prove_accuracy, tick, dinfo, hardware=tuple(hardware))
    return ctx


def verify(
    target,
    *,
    part: Part | None = None,
    force: float | None = None,
    mass: float | None = None,
    density: float = DEFAULT_DENSITY,
    trials: int = DEFAULT_TRIALS,
    seed: int = 0,
    scale: float = 1.0,
    gravity: bool = False,
    coacd: CoacdOptions | None = None,
    use_cache: bool = True,
    locator_tolerance: float | None = None,
    prove_accuracy: bool = False,
    simulate_always: bool = False,
    progress: Callable[[int, int], None] | None = None,
    hardware=None,
    announce: Callable[[], None] | None = None,
) -> Report:
    """Verify a plan or a designer's fixture in MuJoCo physics (module doc).

    Parameters
    ----------
    target : Plan, Fixture or path
        A plan, a fixture, or the path of a plan (.json) or fixture (.toml) file.
    part : Part, optional
        The part when already loaded (else read from the plan or fixture).
    force, mass, density : float, optional
        The fixture force budget F in N (default the part's weight m g), the part's mass in
        kg, or its density in kg/m^3 when no mass is given (default DEFAULT_DENSITY).
    trials : int
        Random perturbation directions per mode (default DEFAULT_TRIALS).
    seed : int
        Seed of the trial directions.
    scale : float
        Multiplies every perturbation (above 1: probe the margin; a correct Q then fails).
    gravity : bool
        Add the part's weight to every trial.
    coacd : CoacdOptions, optional
        The decomposition (default: the plan's own, else the defaults; cached on disk).
    locator_tolerance : float, optional
        Locator position tolerance in the part's unit: the accuracy check also reports the
        part displacement it causes.
    prove_accuracy : bool
        Displace each locator in MuJoCo and compare the part's motion with G^-1 dh.
    simulate_always : bool
        Run the rigid and capped trials even when the set is not form closure on the mesh
        or on MuJoCo's contacts (their push is then CONTROL_PUSH_MIN F at least): what the
        simulation does where theory says the part moves, for research and for
        ``scripts/validate_verifier.py``. The verdict still counts every check.
    progress : callable(done, total), optional
        Called after every trial.
    hardware : Build or sequence of Piece, optional
        A built fixture (:func:`fixverify.planning.hardware.build_fixture`): its plate and
        supports stand in every scene, colliding with the part; a trial that must hold
        fails when the part touches one (reason ``hardware_contact``).
    announce : callable(), optional
        Called just before CoACD runs (not when the cache has the pieces): the command
        line says what it waits for.

    Returns
    -------
    Report
        The verdict and its reason, one CheckResult a check, the trials and the notes.

    Examples
    --------
    >>> import fixverify
    >>> from fixverify.geometry.mesh import part_from_arrays
    >>> from fixverify.shapes import cube
    >>> part = part_from_arrays(*cube(8), remesh="never")
    >>> report = fixverify.verify(fixverify.plan(part, seed=1, kicks=5), part=part, trials=3)
    >>> report.verdict.name, [c.name for c in report.checks][:4]
    ('PASS', ['claimed', 'closure', 'buildable', 'placement'])
    """
    _check_options(trials, scale, density, mass)
    t0 = time.perf_counter()
    fixture = as_fixture(target, part)
    ctx = _context(fixture, force=force, mass=mass, density=density, trials=trials, seed=seed,
                   scale=scale, gravity=gravity, coacd=coacd, use_cache=use_cache,
                   locator_tolerance=locator_tolerance, prove_accuracy=prove_accuracy,
                   progress=progress, simulate_always=simulate_always,
                   hardware=tuple(getattr(hardware, "pieces", hardware) or ()), announce=announce)
    ctx.simulate_always = bool(simulate_always)
    seconds = {"setup": time.perf_counter() - t0}
    results = []
    for check in CHECKS:
        t = time.perf_counter()
        results.append(check(ctx))
        ctx.results[results[-1].name] = results[-1]
        seconds[results[-1].name] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0
    found = {r for c in results for r in c.reasons}
    if any(t.warnings for c in results for t in c.trials):
        found.add(Reason.SIM_WARNING)
    if any(not t.held and not t.judged for c in results for t in c.trials):
        found.add(Reason.BODY_UNJUDGED)
    reason = next((r for r in REASON_ORDER if r in found), Reason.OK)
    return Report(
        verdict=Verdict.PASS if reason is Reason.OK else (
            Verdict.INCONCLUSIVE if reason in INCONCLUSIVE_REASONS else Verdict.FAIL),
        reason=reason,
        checks=tuple(results),
        settings=_settings(ctx),
        part=_part_info(ctx),
        contacts=_contacts_info(fixture),
        seconds={k: round(v, 3) for k, v in seconds.items()},
        seed=int(seed),
        scale=float(scale),
    )


def _settings(ctx: Context) -> dict:
    s = ctx.settings.as_dict()
    s.update({"density": ctx.mass / ctx.part.volume, "gravity": bool(ctx.gravity),
              "coacd": ctx.coacd_info, "ramp_T": RAMP_T, "hold_T": HOLD_T,
              "threshold_hold_T": THRESHOLD_HOLD_T, "lam": ctx.fixture.lam,
              "simulate_always": bool(ctx.simulate_always)})
    return s


def _part_info(ctx: Context) -> dict:
    return {"path": ctx.fixture.mesh.get("path"), "triangles": ctx.part.triangle_count,
            "size": ctx.settings.size, "mass": ctx.mass, "rho": ctx.part.rho,
            "pieces": ctx.coacd_info["pieces"], "unit": ctx.fixture.unit}


def _contacts_info(f: Fixture) -> dict:
    scale = f.part.scale
    return {"fixture_file": f.source, "names": list(f.names),
            "roles": [r for r in f.roles], "points": (f.points / scale).tolist(),
            "normals": f.normals.tolist(), "offsets": (f.offsets / scale).tolist()}
