"""fixverify: plan seven frictionless fixtures that immobilise a part, and prove them in MuJoCo.

Exit codes: 0 passed, 1 verification failed or quality regressed, 2 bad input or usage,
3 the simulator cannot judge the fixture (verdict INCONCLUSIVE).
"""
# Every subcommand is a Command in COMMANDS (at the end): its name, help, the function that
# declares its arguments and the function that runs it.

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from dataclasses import dataclass
from typing import Callable

from .errors import FixverifyError, OptionError


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit 2) instead of usage + error."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _progress(enabled: bool, desc: str, unit: str = "visit"):
    """A tqdm bar on stderr, or None when quiet or stderr is not a terminal."""
    if not enabled or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=None, desc=desc, unit=unit, file=sys.stderr, leave=False)

    def update(done, total):
        if bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    return update, bar.close


def _decomposing(a):
    """What ``fixverify run``, ``verify`` and ``plan --scene-check`` say on stderr when
    CoACD is about to run (None under --quiet): they wait for it, up to a minute on a part
    with many holes."""
    if a.quiet:
        return None

    def say():
        from tqdm import tqdm  # above a progress bar, when one is drawn

        tqdm.write("collision convex decomposition of the part for MuJoCo (CoACD; kept in "
                   "the cache for the next run) ...", file=sys.stderr)

    return say


def _with_progress(a, desc: str, unit: str, fn, *args, **kwargs):
    """``fn(*args, progress=..., **kwargs)`` behind a progress bar (unless --quiet)."""
    update, close = _progress(not a.quiet, desc, unit)
    try:
        return fn(*args, progress=update, **kwargs)
    finally:
        close()


def _lam_arg(text: str):
    if text == "auto":
        return "auto"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"lam must be 'auto' or a number, got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"lam must be positive, got {text!r}")
    return v


def _add_plan_options(p: argparse.ArgumentParser) -> None:
    from .geometry.mesh import REMESH_CHOICES, UNITS
    from .geometry.sampling import ORDERS
    from .planning.options import ACCEPT, BUILDABLE_FROM, LAYOUTS, MAX_CONTACTS, MODES, SEQUENCES
    from .planning.pins import PIN_RADIUS_FLOOR, PIN_RADIUS_FRACTION, REGION_NORMAL_DEG
    from .planning.search import DEFAULT_KICKS

    g = p.add_argument_group("planning")
    g.add_argument("--mode", choices=MODES, default="refined",
                   help="refined (default, ours) or paper (the paper's method exactly)")
    g.add_argument("--lam", type=_lam_arg, default="auto",
                   help="torque weight: auto (1/rho, default) or a number in 1/length units")
    g.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    g.add_argument("--target-q", type=float, default=None, help="stop once Q reaches this")
    g.add_argument("--patience", type=int, default=None, help="stop after N visits without gain")
    g.add_argument("--max-visits", type=int, default=None, help="stop after N visits")
    g.add_argument("--time-budget", type=float, default=None, help="stop after S seconds")
    g.add_argument("--accept", choices=ACCEPT, default="equal",
                   help="replace when Q does not drop (equal, default) or only when it rises")
    g.add_argument("--sequence", choices=SEQUENCES, default="surface",
                   help="surface (the paper's uniform sequence, default) or random")
    g.add_argument("--sampling", choices=ORDERS, default=None,
                   help="order of the surface sequence: farthest (U first, ties by V; the "
                        "paper's results; paper mode's default), literal (V first, as the "
                        "paper's steps read) or fps (U only, ties at random; hundreds of "
                        "times faster; refined mode's default)")
    g.add_argument("--pin-radius", type=float, default=None,
                   help=f"locator pin radius in the part's unit (default "
                        f"{100 * PIN_RADIUS_FRACTION:g} %% of its size, down to "
                        f"{PIN_RADIUS_FLOOR:g} of that for thin parts; 0 = point contacts, "
                        "as in the paper)")
    for verb in ("allow", "forbid"):
        g.add_argument(f"--{verb}-face", action="append", default=None, metavar="K[,K...]",
                       help=f"{verb} contacts on these CAD faces (STEP parts; repeatable)")
        g.add_argument(f"--{verb}-box", action="append", default=None, metavar="X0,Y0,Z0,X1,Y1,Z1",
                       help=f"{verb} contacts in this box, in the part's unit (repeatable; write "
                            f"--{verb}-box=-1,... when it starts with a minus)")
        g.add_argument(f"--{verb}-normal", action="append", default=None, metavar="X,Y,Z[,DEG]",
                       help=f"{verb} contacts whose outward normal is within DEG (default "
                            f"{REGION_NORMAL_DEG:g}) of "
                            "this direction (repeatable)")
    g.add_argument("--objective", choices=["quality", "accuracy", "bounded"], default="quality",
                   help="what to optimise: quality (Q, default), accuracy (worst part "
                        "displacement per unit of locator error) or bounded (Q with that "
                        "displacement at most --max-displacement)")
    g.add_argument("--max-displacement", type=float, default=None, metavar="D",
                   help="--objective bounded: the largest worst-case displacement of the part "
                        "per unit of locator error (e.g. 5)")
    g.add_argument("--kicks", type=int, default=None,
                   help=f"refined mode: iterated-local-search kicks (default {DEFAULT_KICKS}; "
                        "0 = none)")
    g.add_argument("--no-slide", dest="slide", action="store_false",
                   help="refined mode: keep the contacts at the search's barycentres (by "
                        "default they slide together on their flat faces to the optimum of Q)")
    g.add_argument("--layout", choices=LAYOUTS, default="auto",
                   help="faces: pins on the faces only (the paper); holes: the face-and-two-holes "
                        "fixture, a round and a diamond pin in two of the part's holes and face "
                        "contacts (one hole: a round pin in it and stops on the profile); auto "
                        "(default): faces, and the holes when no face fixture holds the part")
    g.add_argument("--buildable-from", choices=BUILDABLE_FROM, default=None,
                   help="base: a fixture a base plate builds and the part loads into, the 3-2-1 "
                        "(three rests, two side and one end locator) and clamps retracting "
                        "(up to 9 contacts where 7 cannot close), its hardware built and "
                        "checked while planning (default: the contacts Q likes)")
    g.add_argument("--catalogue", default=None, metavar="TOML",
                   help="your kit's sizes (fixverify.catalogue/1), which --buildable-from and a "
                        "layout on holes build from and check clearances with, as fixverify "
                        "build --catalogue builds (default: the bundled "
                        "fixverify/scenes/catalogue.toml)")
    g.add_argument("--contacts", type=int, default=7, metavar="N",
                   help=f"contacts in the plan, 7 (default, the paper) to {MAX_CONTACTS}: a thin plate "
                        "needs 8 or more")
    g.add_argument("--units", choices=list(UNITS), default=None,
                   help="length unit of the file's numbers (default: m for meshes, the file's "
                        "own unit for STEP and 3MF; given, it overrides the file's)")
    g.add_argument("--body", type=int, default=None,
                   help="which body of a file that holds several (0 = largest)")
    g.add_argument("--remesh", choices=REMESH_CHOICES, default="auto",
                   help="refine to near-equal triangle areas: auto (default), always, never")


def _numbers(text: str, counts: tuple[int, ...], flag: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise OptionError(f"{flag} {text!r}: give comma-separated numbers") from None
    if len(vals) not in counts:
        raise OptionError(f"{flag} {text!r}: give {' or '.join(map(str, counts))} numbers")
    return vals


def _regions(a, verb: str):
    from .planning.pins import REGION_NORMAL_DEG

    out = []
    for text in getattr(a, f"{verb}_face") or []:
        try:
            out.append({"face": [int(x) for x in text.split(",")]})
        except ValueError:
            raise OptionError(f"--{verb}-face {text!r}: give comma-separated face indices") from None
    for text in getattr(a, f"{verb}_box") or []:
        v = _numbers(text, (6,), f"--{verb}-box")
        out.append({"box": [v[:3], v[3:]]})
    for text in getattr(a, f"{verb}_normal") or []:
        v = _numbers(text, (3, 4), f"--{verb}-normal")
        out.append({"normal": v[:3], "angle": v[3] if len(v) == 4 else REGION_NORMAL_DEG})
    return out or None


def _plan_kwargs(a) -> dict:
    return dict(mode=a.mode, lam=a.lam, seed=a.seed, target_q=a.target_q, patience=a.patience,
                max_visits=a.max_visits, time_budget=a.time_budget, accept=a.accept,
                sequence=a.sequence,
                sampling=a.sampling, units=a.units, remesh=a.remesh, kicks=a.kicks, slide=a.slide,
                body=a.body, pin_radius=a.pin_radius, allow=_regions(a, "allow"),
                forbid=_regions(a, "forbid"), objective=a.objective,
                max_displacement=a.max_displacement, contacts=a.contacts, layout=a.layout,
                buildable_from=a.buildable_from, catalogue=a.catalogue)


def _print_scene_objection(said: dict | None, out) -> None:
    """The plan's ``scene`` line: what MuJoCo's model said against it (plan's layout_check)."""
    if not said:
        return
    if said["passed_over"]:
        print(f"scene     the search's best set (Q {said['quality']:.6g}) passed over for the "
              f"next best MuJoCo's model takes as planned; of it (its names): {said['reason']}",
              file=out)
    else:
        print(f"scene     {said['reason']}, and no other plan avoids it: verification will be "
              "INCONCLUSIVE (lower --coacd-threshold, or forbid the region)", file=out)


def _print_plan(plan, out) -> None:
    s = plan.search
    print(f"part      {plan.mesh.get('path')}  ({plan.mesh.get('triangles')} triangles)", file=out)
    for step in plan.mesh.get("preprocess", []):
        print(f"          {step}", file=out)
    fc = "form closure" if plan.form_closure else "NOT form closure"
    print(f"quality   Q = {plan.quality:.6g}  Q_capped = {plan.quality_capped:.6g}  ({fc})", file=out)
    print(f"lam       {plan.lam:.6g} ({plan.lam_option}; rho = {plan.rho:.6g} m)", file=out)
    pins = plan.pins
    if pins:
        unit = plan.mesh.get("units") or "m"
        scale = plan.mesh.get("scale") or 1.0
        how = "default" if pins.get("default_radius") else "given"
        smaller = ""
        if len(pins.get("radii_tried", [])) > 1:
            tried = ", ".join(f"{r / scale:.4g}" for r in pins["radii_tried"])
            smaller = f"; tried {tried} {unit}"
        need = "; NO form closure even at the smallest: the part needs a smaller pin (--pin-radius)" \
            if pins.get("needs_smaller_pin") else ""
        if pins.get("free_motion"):
            need = "; NO form closure: the surface pins can touch admits a free motion (below)"
        if pins.get("layout"):
            need = " on the faces; " + _layout_text(pins, scale, unit)
        if pins.get("mixed"):
            radii = plan.pin_radii / scale
            print(f"pins      mixed radii {radii.min():.4g} to {radii.max():.4g} "
                  f"{unit} ({how}{smaller}, then each contact the largest pin that fits there); "
                  f"a pin fits on {100 * pins['contactable_share']:.1f} % of the surface{need}",
                  file=out)
            own = ", ".join(f"c{k + 1} {r:.3g}" for k, r in enumerate(radii))
            print(f"          {own} {unit}", file=out)
        else:
            print(f"pins      radius {pins['pin_radius_units']:.4g} {unit} ({how}{smaller}); a pin "
                  f"fits on {100 * pins['contactable_share']:.1f} % of the surface{need}", file=out)
        trials = pins.get("radius_trials") or []
        if len(trials) > 1:
            print("          " + "; ".join(
                f"{_radius_text(t['radius'], scale, unit)}: "
                f"{'kept, ' if t.get('kept') else ''}{t['why']}" for t in trials), file=out)
        _print_scene_objection(pins.get("scene_objection"), out)
    goal = plan.objective
    if goal.get("objective", "quality") != "quality":
        bound = goal.get("max_displacement")
        print(f"objective {goal['objective']}"
              + (f" (worst displacement <= {bound:g} per unit error"
                 + ("" if goal.get("bound_met") else ": NOT met") + ")" if bound else "")
              + f": worst displacement {goal['worst_displacement_per_unit_before']:.4g} -> "
              f"{goal['worst_displacement_per_unit']:.4g} per unit of locator error, Q "
              f"{goal['quality_before']:.4g} -> {goal['quality']:.4g}", file=out)
    order = f"{s.sampling} sampling" if s.sequence == "surface" else "random order"
    print(f"search    {s.mode}, {order}, seed {s.seed}: {s.visits} visits, {s.changes} changes, "
          f"{s.seconds:.2f} s; {s.stop.message}", file=out)
    if s.refine_passes:
        stalled = "; stopped: no progress toward form closure" if s.stalled else ""
        joint = f", {s.joint_steps} joint steps on curved faces" if s.joint_steps else ""
        print(f"          refinement: {s.refine_passes} passes, {s.kicks} kicks ({s.kicks_kept} kept), "
              f"{s.refine_changes} changes{joint} (Q after the sweep {s.quality_after_sweep:.6g})"
              f"{stalled}", file=out)
    if s.slide_steps:
        print(f"          slide: {s.slid} contacts on flat faces, {s.slide_steps} steps, Q "
              f"{s.quality_before_slide:.6g} -> {plan.quality:.6g}", file=out)
        if s.slide_held:
            one = len(s.slide_held) == 1
            print(f"          {', '.join(plan.contact_names[k] for k in s.slide_held)} held where "
                  f"the search put {'it' if one else 'them'}: slid, {'its pin' if one else 'their pins'}"
                  " touched MuJoCo's convex pieces of the part", file=out)
    cad = any(c.face is not None for c in plan.contacts)
    print("contacts  name  triangle  point (m)                          inward normal"
          + ("            CAD face" if cad else ""), file=out)
    for name, c in zip(plan.contact_names, plan.contacts):  # as in the picture, a fixture file
        p = " ".join(f"{v + 0.0:+.4f}" for v in c.point)
        n = " ".join(f"{v + 0.0:+.3f}" for v in c.normal)
        face = f"  {c.face:4d} {c.surface}" if c.face is not None else ""
        print(f"          {name:<5s} {c.triangle:8d}  {p:33s}  {n:20s}{face}", file=out)


def _layout_text(pins: dict, scale: float, unit: str) -> str:
    """The layout in words: a 3-2-1's pose, roles and whether it builds; the
    face-and-two-holes layout's pins, their holes and radii."""
    if pins.get("up") is not None and pins.get("roles"):
        from .planning.hardware import axis_name as axis

        roles = pins["roles"]
        clamps = ", ".join(f"c{k + 1}" for k, r in enumerate(roles) if r == "clamp")
        built = "its hardware builds and loads" if pins.get("builds") else \
            "NO layout tried builds (fixverify build says why)"
        return (f"{pins['layout']}: base plate up {axis(pins['up'])}, rests c1-c3, sides c4-c5 "
                f"facing {axis(pins['side'])}, end c6 facing {axis(pins['end'])}, clamps {clamps}; "
                f"{built}")
    parts = []
    for h in pins.get("hole_pins") or []:
        e = ", ".join(f"{x / scale:.4g}" for x in h["entry"])
        parts.append(f"{h['name']} a {h['pin']} pin r {h['pin_radius'] / scale:.4g} {unit} in the "
                     f"D {2 * h['hole_radius'] / scale:.4g} {unit} hole at ({e})")
    if len(pins.get("hole_pins") or []) == 1:  # one hole: rests, a clamp, stops
        from .planning.layout import STOPS

        parts.append(f"rests c1-c3, clamp c4, profile stops c5-c{4 + STOPS}")
    instead = pins.get("instead_of")
    if instead:
        from .planning.hardware import axis_name as axis

        parts.append(f"in place of the {instead['layout']} (Q {instead['quality']:.4g}, base "
                     f"plate up {axis(instead['up'])}): {instead['why']}")
    return f"{pins['layout']}: " + ", ".join(parts)


def _radius_text(radius, scale: float, unit: str) -> str:
    """A tried radius as the plan records it: metres, or "mixed"."""
    return radius if isinstance(radius, str) else f"{radius / scale:.4g} {unit}"


def _add_verify_options(p, seed_flags=("--verify-seed",)) -> None:
    from .sim.defaults import DEFAULT_DENSITY, DEFAULT_TRIALS

    g = p.add_argument_group("verification")
    g.add_argument("--force", type=float, default=None,
                   help="fixture force budget F in newtons (default: the part's weight m g)")
    g.add_argument("--mass", type=float, default=None, help="part mass in kg")
    g.add_argument("--density", type=float, default=DEFAULT_DENSITY,
                   help="part density in kg/m^3 when --mass is not given "
                        f"(default {DEFAULT_DENSITY:g})")
    g.add_argument("--trials", type=int, default=DEFAULT_TRIALS,
                   help=f"random trials per mode (default {DEFAULT_TRIALS})")
    g.add_argument(*seed_flags, dest="verify_seed", type=int, default=0,
                   help="seed of the trial directions (default 0)")
    g.add_argument("--scale", type=float, default=1.0,
                   help="multiply every perturbation magnitude (probe the margin)")
    g.add_argument("--gravity", action="store_true", help="gravity on (off by default)")
    _coacd_args(g)
    g.add_argument("--no-cache", action="store_true", help="do not use the decomposition cache")
    g.add_argument("--locator-tolerance", type=float, default=None, metavar="T",
                   help="locator position tolerance in the part's unit: also report the part "
                        "displacement it causes")
    g.add_argument("--prove-accuracy", action="store_true",
                   help="displace each locator in MuJoCo and compare the part's motion with the "
                        "locating-accuracy prediction (about 16 settles)")
    g.add_argument("--simulate-always", action="store_true",
                   help="run the rigid and capped trials even when the analytic checks say "
                        "the set cannot hold (research; the verdict still counts those checks)")


def _coacd(a):
    """CoacdOptions from --coacd-threshold / --coacd-seed / --no-prisms, or None when none is
    given (a plan then verifies on the decomposition it was planned on; otherwise the
    defaults)."""
    if a.coacd_threshold is None and a.coacd_seed is None and not a.no_prisms:
        return None
    from .geometry.decompose import CoacdOptions

    default = CoacdOptions()
    return CoacdOptions(
        threshold=default.threshold if a.coacd_threshold is None else a.coacd_threshold,
        seed=default.seed if a.coacd_seed is None else a.coacd_seed,
        prisms=not a.no_prisms).check()


def _coacd_args(g) -> None:
    from .geometry.decompose import CoacdOptions

    default = CoacdOptions()
    g.add_argument("--coacd-threshold", type=float, default=None,
                   help=f"CoACD concavity threshold (default: the plan's, else "
                        f"{default.threshold:g}; lower follows the mesh closer)")
    g.add_argument("--coacd-seed", type=int, default=None,
                   help=f"CoACD seed (default: the plan's, else {default.seed})")
    g.add_argument("--no-prisms", action="store_true",
                   help="decompose a prismatic part (plate, flange, key: every face across "
                        "or along one axis) or a layered one (drafts, chamfers, fillets) with "
                        "CoACD too, not into its exact prisms or lofted slabs")


def _verify_kwargs(a) -> dict:
    return dict(force=a.force, mass=a.mass, density=a.density, trials=a.trials,
                seed=a.verify_seed, scale=a.scale, gravity=a.gravity,
                coacd=_coacd(a),
                use_cache=not a.no_cache, locator_tolerance=a.locator_tolerance,
                prove_accuracy=a.prove_accuracy, simulate_always=a.simulate_always,
                announce=_decomposing(a))


def print_report(r, out=None) -> None:
    """The report as a table: one line per check, then the notes and the verdict; to
    ``out``, by default the ``sys.stdout`` of the time of the call (a redirected one too)."""
    out = sys.stdout if out is None else out
    for c in r.checks:
        mark = {"pass": "", "fail": "  << FAIL", "skip": ""}[c.status]
        print(f"{c.name:10s}{c.line}{mark}", file=out)
    for note in r.notes:
        print(f"note      {note}", file=out)
    print(f"verdict   {r.verdict.name}  ({r.reason.message})   {r.seconds.get('total', 0):.1f} s",
          file=out)


def _verify_target(a):
    """What verify was given: a plan file, a fixture file (.toml) in its place, or --fixture
    (with an optional mesh override)."""
    if a.fixture:
        from .planning.fixture import read_fixture

        return read_fixture(a.fixture, a.plan)  # the positional is then the part's mesh
    if not a.plan:
        raise OptionError("give a plan file, or --fixture FILE for a fixture you designed")
    if a.plan.lower().endswith(".toml"):  # a fixture file given where a plan goes: read it
        from .planning.fixture import read_fixture

        return read_fixture(a.plan)
    from .planning.files import read_plan

    return read_plan(a.plan)


def _report_out(a, report, doc) -> None:
    from .planning.files import write_json_atomic

    if a.output:
        write_json_atomic(a.output, doc)
    if a.json:
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")


def cmd_plan(a) -> int:
    from .planning.files import plan_to_dict, write_plan
    from .planning.search import plan

    kw = _plan_kwargs(a)
    mesh = a.mesh
    if a.holes:  # the holes need the part: load it once, for both
        from .geometry.mesh import load_part

        mesh = load_part(a.mesh, units=kw.pop("units"), remesh=kw.pop("remesh"), body=kw.pop("body"))
    check = None
    if a.scene_check:
        from .sim.verify import scene_check

        check = scene_check(announce=_decomposing(a))
    result = _with_progress(a, "planning", "visit", plan, mesh, coacd=_coacd(a),
                            layout_check=check, **kw)
    if a.output:
        write_plan(result, a.output)
    if a.fixture_out:
        _write_plan_fixture(result, a.fixture_out)
    holes = _holes(mesh) if a.holes else None
    if a.json:
        doc = plan_to_dict(result)
        if holes is not None:
            doc["holes"] = holes
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        _print_plan(result, sys.stdout)
        if holes is not None:
            _print_holes(holes, result.mesh.get("units") or "m")
        for path in (a.output, a.fixture_out):
            if path:
                print(f"wrote     {path}", file=sys.stdout)
    return 0


def _holes(part) -> list[dict]:
    """The part's holes (fixverify.geometry.holes), in its own unit."""
    from .geometry.holes import find_holes

    return [h.as_dict(part.scale) for h in find_holes(part)]


def _print_holes(holes: list[dict], unit: str) -> None:
    if not holes:
        print("holes     none (no concave cylindrical wall runs all the way round an axis)")
        return
    print(f"holes     {len(holes)}: kind, diameter and depth ({unit}), entry point, axis into "
          "the part, from")
    for k, h in enumerate(holes):
        print(f"          h{k + 1:<3d} {h['kind']:7s} D {h['diameter']:<9.5g} depth {h['depth']:<9.5g} "
              f"at {' '.join(f'{v:+.4g}' for v in h['entry'])}  axis "
              f"{' '.join(f'{v + 0.0:+.3f}' for v in h['direction'])}  "
              + (f"CAD faces {', '.join(map(str, h['cad_faces']))}" if h["cad_faces"]
                 else f"fitted to {h['triangles']} triangles"))


def _write_plan_fixture(result, path) -> None:
    from .planning.files import part_for_plan
    from .planning.fixture import fixture_from_plan, write_fixture

    write_fixture(fixture_from_plan(result, part_for_plan(result)), path)


#: Exit code of a verification the simulator cannot judge (INCONCLUSIVE): not a pass, and
#: not the fixture's failure either.
EXIT_INCONCLUSIVE = 3


def _verdict_exit(report) -> int:
    """0 PASS, 1 FAIL, 3 INCONCLUSIVE."""
    if report.passed:
        return 0
    return EXIT_INCONCLUSIVE if report.verdict.name == "INCONCLUSIVE" else 1


def cmd_verify(a) -> int:
    from .sim.verify import verify

    target = _verify_target(a)
    report = _with_progress(a, "trials", "trial", verify, target, **_verify_kwargs(a))
    _report_out(a, report, report.as_dict())
    if a.html:
        from .planning.fixture import Fixture
        from .report.page import FixtureView, write_html

        write_html(a.html, FixtureView(target) if isinstance(target, Fixture) else target, report)
    if not a.json:
        print_report(report)
    return _verdict_exit(report)


def cmd_run(a) -> int:
    from .geometry.mesh import load_part
    from .planning.files import plan_to_dict, write_plan
    from .planning.search import plan
    from .sim.verify import scene_check, verify

    kw = _plan_kwargs(a)
    from .bundled import bundled

    part = load_part(a.mesh or bundled(), units=kw.pop("units"), remesh=kw.pop("remesh"),
                     body=kw.pop("body"))
    # planned clear of what the verifier's collision model objects to, so that run never
    # withholds its verdict over a pin the planner could have placed elsewhere
    result = _with_progress(a, "planning", "visit", plan, part, coacd=_coacd(a),
                            layout_check=scene_check(use_cache=not a.no_cache,
                                                     announce=_decomposing(a)), **kw)
    if a.plan_output:
        write_plan(result, a.plan_output)
    if a.fixture_out:
        _write_plan_fixture(result, a.fixture_out)
    report = _with_progress(a, "trials", "trial", verify, result, part=part, **_verify_kwargs(a))
    _report_out(a, report, {"plan": plan_to_dict(result), "report": report.as_dict()})
    if a.html:
        from .report.page import write_html

        write_html(a.html, result, report, part)
    if not a.json:
        _print_plan(result, sys.stdout)
        print_report(report)
    return _verdict_exit(report)


def cmd_scene(a) -> int:
    from .planning.files import read_plan
    from .sim.scene import build_scene, write_scene

    scene = build_scene(read_plan(a.plan), mass=a.mass, density=a.density, force=a.force,
                        capped=a.capped, coacd=_coacd(a))
    path = write_scene(scene, a.output)
    print(f"wrote {path}  (open: python -m mujoco.viewer --mjcf {path})")
    return 0


def cmd_build(a) -> int:
    from .planning.hardware import Catalogue, build_fixture
    from .report.build import write_build

    kit = Catalogue.read(a.catalogue)
    fixture, planned = _build_target(a, kit)
    build = build_fixture(fixture, kit)
    fixture = build.fixture_of(fixture)  # a plan's contacts get the roles its loading needs
    files = write_build(a.output, fixture, build)
    if planned is not None:
        from .planning.files import write_plan

        files["plan.json"] = os.path.join(a.output, "plan.json")
        write_plan(planned, files["plan.json"])
    report = None
    if not a.no_verify:  # the fixture verified with its hardware in the scene
        from .planning.files import write_json_atomic
        from .sim.scene import fixture_scene, write_scene
        from .sim.verify import verify

        report = _with_progress(a, "trials", "trial", verify, fixture, hardware=build,
                                trials=a.trials)
        files["report.json"] = os.path.join(a.output, "report.json")
        write_json_atomic(files["report.json"], report.as_dict())
        files["scene.xml"] = write_scene(fixture_scene(fixture, hardware=build), a.output)
    unit, scale = fixture.unit, fixture.part.scale
    print(f"pose      the base plate's normal (up) along {_direction(build.up)} of the part's "
          f"axes; {len(build.pieces)} pieces ({_kinds(build)})")
    load = ("NONE: " + "; ".join(f"{_direction(d)} {why}" for d, why in build.loading_tried)) \
        if build.loading is None else f"along {_direction(build.loading)}, clamps retracted"
    print(f"loading   {load}")
    near = min(build.clearances.items(), key=lambda kv: kv[1])
    print(f"clearance nearest the part: {near[0]} at {near[1] / scale:.3g} {unit} (kit's least "
          f"{build.catalogue.clearance / scale:.3g} {unit}; pins at their contacts excepted)")
    for line in build.interferences:
        print(f"INTERFERENCE {line}")
    if report is not None:
        print(f"verify    {report.verdict.name} with the hardware in the scene ({report.reason.message})")
    for where in files.values():
        print(f"{'wrote' if os.path.exists(where) else 'skipped':9s} {where}")
    if not build.ok:
        if fixture.up is None and build.loading is None and fixture.source is None:  # a plan's
            print("hint      a plan made for Q alone often locks the part in: re-plan it with "
                  "fixverify plan --buildable-from base")
        return 1
    return 0 if report is None else _verdict_exit(report)


def _build_target(a, kit):
    """(fixture, plan or None): a plan or fixture file as it is; a part's file planned as
    the 3-2-1 from a base plate (``buildable_from="base"``) of the ``kit`` it is built
    from, the plan written beside the build."""
    from .sim.verify import as_fixture

    if a.target.lower().endswith(".json"):
        from .planning.files import read_plan

        made = read_plan(a.target)
        _warn_other_kit(a.target, made.pins.get("kit"), kit)
        return as_fixture(made), None
    if a.target.lower().endswith(".toml"):
        return as_fixture(a.target), None
    from .geometry.mesh import load_part
    from .planning.fixture import fixture_from_plan
    from .planning.search import plan
    from .sim.verify import scene_check

    part = load_part(a.target, units=a.units)
    planned = _with_progress(a, "planning", "visit", plan, part, buildable_from="base", catalogue=kit,
                             layout_check=None if a.no_verify else scene_check(
                                 announce=_decomposing(a)))
    laid = _layout_text(planned.pins, part.scale, part.source.get("units") or "m") \
        if planned.pins.get("layout") else "the contacts Q likes (no 3-2-1 fits the part)"
    print(f"plan      Q = {planned.quality:.6g}, {len(planned.contacts)} contacts: {laid}")
    return fixture_from_plan(planned, part), planned


def _warn_other_kit(path: str, record, kit) -> None:
    """A warning when the plan file ``path`` was planned for another kit than ``kit``: its
    clearances and builds were tried with that one."""
    if not isinstance(record, dict):
        return  # a plan that never asked the kit (or older than the record)
    differ = kit.differs_from(record)
    if differ:
        shown = "; ".join(differ[:3]) + ("; ..." if len(differ) > 3 else "")
        given = "the bundled kit" if kit.record()["source"] == "bundled" else kit.source
        warnings.warn(f"{path} was planned for the kit {record.get('source', '?')}, not "
                      f"{given} ({shown}); its clearances were tried with that kit: re-plan "
                      "the part with this --catalogue for a plan made for it", stacklevel=2)


def _direction(v) -> str:
    """A direction in the part's axes: (+0, +0, +1) along one, (+0.64, -0.32, +0.69) tilted
    (a part modelled on a tilted work plane stands on its own datum axes)."""
    digits = 0 if all(abs(x - round(x)) < 1e-9 for x in v) else 2
    return "(" + ", ".join(f"{x:+.{digits}f}" for x in v) + ")"


def _kinds(build) -> str:
    from collections import Counter

    n = Counter(p.kind for p in build.pieces)
    return ", ".join(f"{v} {k}{'s' if v > 1 else ''}" for k, v in n.items())


def cmd_render(a) -> int:
    from .atomic import write_atomic
    from .planning.files import read_plan
    from .report.pictures import draw_plan, fixture_names

    plan = read_plan(a.plan)
    pic = draw_plan(plan, backend=a.backend)
    write_atomic(a.output, pic.png)
    seen = ""
    if pic.hidden is not None:
        names = fixture_names(plan)
        seen = ("; every fixture visible" if not pic.hidden else
                f"; {', '.join(names[k] for k in pic.hidden)} hidden in every view")
    print(f"wrote {a.output} (rendered with {pic.backend}, {len(pic.views)} views{seen})")
    return 0


def cmd_plot(a) -> int:
    from .planning.files import read_plan
    from .report.pictures import plot_trace

    plot_trace(read_plan(a.plan), a.output)
    print(f"wrote {a.output}")
    return 0


def _run_gate(a, parts):
    """Results of the gate, serial, in processes or on a Dask cluster; a progress bar on
    stderr, and on a cluster one line on stderr about the decomposition cache."""
    from .gate.check import run_check

    jobs = a.jobs if a.jobs > 0 else (os.cpu_count() or 1)
    update, close = _progress(not a.quiet, "parts", "part")
    try:
        if a.scheduler is None:
            return run_check(parts, jobs=jobs, progress=update)
        from .gate.cluster import cache_sharing, connect, describe_sharing, run_on_cluster
        from .gate.cluster import close as close_client

        client = connect(a.scheduler, jobs)
        try:
            print(f"fixverify: {describe_sharing(cache_sharing(client))}", file=sys.stderr)
            retried: list[str] = []
            results = run_on_cluster(parts, a.scheduler, jobs=jobs, progress=update,
                                     client=client, retried_out=retried)
            for name in retried:
                print(f"fixverify: {name}: its worker died; ran it again on another",
                      file=sys.stderr)
            return results
        finally:
            close_client(client)
    finally:
        close()


def _gate_exit(results) -> int:
    """0 every part passed, 1 a regression or a FAIL, 2 a part that errored."""
    if any(r.error for r in results):
        return 2
    return 0 if all(r.ok for r in results) else 1


def cmd_check(a) -> int:
    from .gate.check import read_baseline, update_baseline, write_junit

    if a.init:
        return _init_baseline(a)
    if a.output:
        raise OptionError("-o/--output goes with --init (the baseline to write)")
    if not a.baseline:
        raise OptionError("give a baseline TOML, or --init DIR -o baseline.toml to write one")
    parts = read_baseline(a.baseline)
    if a.html:
        parts = _with_pages(parts, a.html)
    results = _run_gate(a, parts)
    if a.junit:
        write_junit(a.junit, results)
    if a.html:
        _write_gate_pages(a.html, results, a.baseline)
    if a.update:
        update_baseline(a.baseline, results)
    if a.json:
        json.dump([{"part": r.part.name, "baseline": r.part.quality, "quality": r.quality,
                    "delta": r.delta, "tolerance": r.part.tolerance, "verify": r.verdict,
                    "ok": r.ok, "error": r.error, "message": r.message,
                    "seconds": round(r.seconds, 3)} for r in results], sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print_gate(results)
        if a.update:
            print(f"updated {a.baseline}")
    if a.update and not any(r.error for r in results):
        return 0
    return _gate_exit(results)


def _with_pages(parts, index: str):
    """The parts, each asking for its page beside the gate's page: INDEX_parts/NAME.html."""
    import dataclasses
    import re

    folder = os.path.splitext(index)[0] + "_parts"
    return [dataclasses.replace(p, page=os.path.join(folder, re.sub(r"[^A-Za-z0-9_.-]", "_", p.name)
                                                     + ".html")) for p in parts]


def _write_gate_pages(index: str, results, baseline: str) -> None:
    """The gate's page and each part's page (atomically; a part that errored has none)."""
    from .atomic import write_atomic
    from .report.page import gate_html

    pages = {}
    for r in results:
        if r.page is not None:
            os.makedirs(os.path.dirname(r.part.page) or ".", exist_ok=True)
            write_atomic(r.part.page, r.page.encode("utf-8"))
            pages[r.part.name] = r.part.page
    write_atomic(index, gate_html(index, results, pages, os.path.basename(baseline)).encode("utf-8"))


def print_gate(results, out=None) -> None:
    """The gate's table: a row per part with its baseline, today's Q, the delta, the verdict."""
    out = out or sys.stdout
    print(f"{'part':12s} {'baseline Q':>11s} {'Q now':>11s} {'delta':>10s}  verdict", file=out)
    for r in results:
        q = "-" if r.quality is None else f"{r.quality:.6g}"
        dq = "-" if r.delta is None else f"{r.delta:+.2e}"
        v = "ERROR" if r.error else ("ok" if r.ok else "FAIL")
        extra = f" (verify {r.verdict})" if r.verdict else ""
        print(f"{r.part.name:12s} {r.part.quality:11.6g} {q:>11s} {dq:>10s}  {v}{extra}"
              + ("" if r.ok else f": {r.message}"), file=out)


def _init_baseline(a) -> int:
    from .atomic import write_atomic
    from .gate.check import baseline_text, parts_in_folder

    if not a.output:
        raise OptionError("--init DIR needs -o baseline.toml (the file to write)")
    parts = parts_in_folder(a.init, verify=not a.no_verify, units=a.units)
    results = _run_gate(a, parts)
    text, left_out = baseline_text(results, a.output, verify=not a.no_verify)
    written = len(results) - len(left_out)
    if written:
        write_atomic(a.output, text)
    for r in results:
        if r.quality is not None:
            state = "" if a.no_verify else f"  verify {r.verdict}"
            print(f"{r.part.name:24s} Q = {r.quality:.6g}{state}")
    for line in left_out:
        print(f"left out: {line}")
    print(f"wrote {a.output} ({written} of {len(results)} parts)" if written
          else "no part could be planned: nothing written")
    return 2 if left_out else 0


# --------------------------------------------------------------------------------------
# Arguments of each subcommand
# --------------------------------------------------------------------------------------


def _output_args(p, what: str) -> None:
    p.add_argument("-o", "--output", help=f"write {what}")
    p.add_argument("--json", action="store_true", help="print it as JSON on stdout instead of the table")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _fixture_out_arg(p) -> None:
    p.add_argument("--fixture-out", metavar="FILE",
                   help="also write the plan as a fixture file (fixverify.fixture/1 TOML) to edit "
                        "and verify with verify --fixture")


def plan_args(p) -> None:
    p.add_argument("mesh", help="part mesh or CAD file (STL, OBJ, PLY, OFF, STEP, ...)")
    _output_args(p, "the plan file (fixverify.plan/1 JSON)")
    _fixture_out_arg(p)
    p.add_argument("--holes", action="store_true",
                   help="also list the part's holes: through or blind, diameter, depth, axis "
                        "(from the CAD faces of a STEP file, fitted on a mesh)")
    _add_plan_options(p)
    g = p.add_argument_group("collision model (pins must land where it reproduces the surface)")
    _coacd_args(g)
    g.add_argument("--scene-check", action="store_true",
                   help="plan clear of what MuJoCo's convex pieces of the part object to, as "
                        "fixverify run plans (makes the decomposition verify uses; cached)")


def verify_args(p) -> None:
    p.add_argument("plan", nargs="?",
                   help="plan file (fixverify.plan/1); with --fixture, the part's mesh (overrides "
                        "the one the fixture file names)")
    p.add_argument("--fixture", metavar="FILE",
                   help="verify a fixture you designed (fixverify.fixture/1 TOML; README, "
                        "\"Verify your own fixture\")")
    _output_args(p, "the report (fixverify.report/1 JSON)")
    p.add_argument("--html", help="write a self-contained HTML report (docs/report.md)")
    _add_verify_options(p, seed_flags=("--seed", "--verify-seed"))


def run_args(p) -> None:
    p.add_argument("mesh", nargs="?", help="part mesh (default: the bundled cube)")
    _output_args(p, "plan and report as one JSON file")
    p.add_argument("--plan-output", help="also write the plan file")
    _fixture_out_arg(p)
    p.add_argument("--html", help="write a self-contained HTML report")
    _add_plan_options(p)
    _add_verify_options(p)


def scene_args(p) -> None:
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--capped", action="store_true", help="plungers instead of fixed fixtures")
    p.add_argument("--mass", type=float, default=None)
    p.add_argument("--density", type=float, default=1000.0)
    p.add_argument("--force", type=float, default=None)
    _coacd_args(p)


def build_args(p) -> None:
    p.add_argument("target", help="plan file (fixverify.plan/1), fixture file (.toml), or the "
                                  "part's file (STL, OBJ, PLY, STEP, ...): planned as the 3-2-1 "
                                  "from a base plate (plan --buildable-from base), DIR/plan.json")
    p.add_argument("-o", "--output", required=True, help="output folder")
    from .geometry.mesh import UNITS

    p.add_argument("--units", choices=list(UNITS), default=None,
                   help="a part's file: the length unit of its numbers (as for plan)")
    p.add_argument("--catalogue", default=None, metavar="TOML",
                   help="your kit's sizes (fixverify.catalogue/1; default: the bundled "
                        "fixverify/scenes/catalogue.toml)")
    p.add_argument("--no-verify", action="store_true",
                   help="lay out and check the hardware only (by default the fixture is also "
                        "verified in MuJoCo with the hardware in the scene: DIR/report.json, "
                        "DIR/scene.xml)")
    p.add_argument("--trials", type=int, default=12, help="random trials per mode (default 12)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def render_args(p) -> None:
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.add_argument("--backend", choices=["auto", "mujoco", "matplotlib"], default="auto",
                   help="auto: MuJoCo's renderer (headless EGL), matplotlib if no GL")


def plot_args(p) -> None:
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="PNG file")


def check_args(p) -> None:
    p.add_argument("baseline", nargs="?", help="baseline TOML (see fixverify.check)")
    p.add_argument("--junit", help="write JUnit XML")
    p.add_argument("--html", metavar="PAGE",
                   help="write one HTML page for the run (a row per part) and each part's own "
                        "report beside it, in PAGE's name + _parts/")
    p.add_argument("--update", action="store_true", help="rewrite the baseline with today's Q")
    p.add_argument("-j", "--jobs", type=int, default=0,
                   help="parallel parts, or workers of --scheduler local (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run each part as a task on a Dask cluster: tcp://host:8786, a scheduler "
                        "file, or local (a LocalCluster of -j workers); pip install "
                        "'fixverify[cluster]'")
    p.add_argument("--json", action="store_true", help="results as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g = p.add_argument_group("a baseline from a folder of parts")
    g.add_argument("--init", metavar="DIR",
                   help="plan (and verify) every mesh and STEP file in DIR and write a baseline")
    g.add_argument("-o", "--output", metavar="FILE", help="with --init: the baseline to write")
    g.add_argument("--no-verify", action="store_true", help="with --init: plan only")
    g.add_argument("--units", choices=["m", "cm", "mm", "in"], default=None,
                   help="with --init: unit of the meshes' numbers (STEP files carry their own)")


@dataclass(frozen=True)
class Command:
    """One subcommand: its name, one-line help, description, arguments and action."""

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS = (
    Command("plan", "plan seven contacts on a mesh",
            "Plan seven frictionless contacts (form closure) on a mesh.", plan_args, cmd_plan),
    Command("verify", "verify a plan or your own fixture in MuJoCo physics",
            "Does this fixture hold the part, and how precisely does it locate it? Rigid and "
            "force-capped trials, controls that must fail, locating accuracy. Exit 0 PASS, "
            "1 FAIL.", verify_args, cmd_verify),
    Command("run", "plan and verify in one go (default part: the bundled cube)",
            "Plan seven contacts and verify them in MuJoCo.", run_args, cmd_run),
    Command("scene", "write the MuJoCo scene of a plan",
            "Write DIR/scene.xml (for the MuJoCo viewer) and DIR/scene.mjb (the compiled model).", scene_args, cmd_scene),
    Command("build", "the fixture's hardware: plate, supports, clamps, loading (STEP, GLB, PNG)",
            "Build the fixture a toolmaker makes: a base plate, a support under every pin, "
            "clamps that retract, the direction the part loads in; checked for interference, "
            "and verified in MuJoCo with the hardware in the scene. Exit 0 when it fits, loads "
            "and PASSes, 1 when not, 3 when the simulator cannot judge it.", build_args, cmd_build),
    Command("render", "picture of the part and its fixtures (PNG)",
            "Render the part and its fixtures.", render_args, cmd_render),
    Command("plot", "Q against visits (PNG), like the paper's Fig. 6",
            "Plot the search trace.", plot_args, cmd_plot),
    Command("check", "CI gate: re-plan parts, fail when Q regresses",
            "Re-plan (and verify) every part of a baseline TOML; exit 1 when a Q falls below "
            "its baseline by more than its tolerance.", check_args, cmd_check),
)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="fixverify", description=__doc__,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="store_true", help="print the version and exit")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    for c in COMMANDS:
        p = sub.add_parser(c.name, help=c.help, description=c.description)
        c.arguments(p)
        p.set_defaults(func=c.run)
    return ap


def _warn_line(message, category, filename, lineno, file=None, line=None):
    print(f"fixverify: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.version:
        from . import __version__

        print(__version__)
        return 0
    if not a.command:
        ap.print_help(sys.stderr)
        return 2
    old = warnings.showwarning
    warnings.showwarning = _warn_line
    try:
        for name in ("output", "plan_output", "html", "junit", "fixture_out"):
            path = getattr(a, name, None)
            if path:
                folder = os.path.dirname(os.path.abspath(path))
                if not os.path.isdir(folder):
                    raise OptionError(f"{path}: folder {folder} does not exist; create it first")
        return int(a.func(a))
    except FixverifyError as exc:
        print(f"fixverify: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fixverify: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = old


if __name__ == "__main__":
    raise SystemExit(main())
