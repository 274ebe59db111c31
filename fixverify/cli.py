"""fixverify: plan seven frictionless fixtures that immobilise a part, and prove them in MuJoCo.

Exit codes: 0 passed, 1 verification failed or quality regressed, 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings

from .errors import FixverifyError, OptionError

BUNDLED_CUBE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes", "cube.stl")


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
    from .planning.search import ACCEPT, MODES, SEQUENCES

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
                   help="locator pin radius in the part's unit (default 1.5 %% of its size, "
                        "smaller for thin parts; 0 = point contacts, as in the paper)")
    for verb in ("allow", "forbid"):
        g.add_argument(f"--{verb}-face", action="append", default=None, metavar="K[,K...]",
                       help=f"{verb} contacts on these CAD faces (STEP parts; repeatable)")
        g.add_argument(f"--{verb}-box", action="append", default=None, metavar="X0,Y0,Z0,X1,Y1,Z1",
                       help=f"{verb} contacts in this box, in the part's unit (repeatable; write "
                            f"--{verb}-box=-1,... when it starts with a minus)")
        g.add_argument(f"--{verb}-normal", action="append", default=None, metavar="X,Y,Z[,DEG]",
                       help=f"{verb} contacts whose outward normal is within DEG (default 10) of "
                            "this direction (repeatable)")
    g.add_argument("--kicks", type=int, default=None,
                   help="refined mode: iterated-local-search kicks (default 60; 0 = none)")
    g.add_argument("--units", choices=list(UNITS), default=None,
                   help="length unit of the file's numbers (default: m for meshes, the file's "
                        "own unit for STEP; given, it overrides the STEP's)")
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
        out.append({"normal": v[:3], "angle": v[3] if len(v) == 4 else 10.0})
    return out or None


def _plan_kwargs(a) -> dict:
    return dict(mode=a.mode, lam=a.lam, seed=a.seed, target_q=a.target_q, patience=a.patience,
                max_visits=a.max_visits, time_budget=a.time_budget, accept=a.accept,
                sequence=a.sequence,
                sampling=a.sampling, units=a.units, remesh=a.remesh, kicks=a.kicks,
                body=a.body, pin_radius=a.pin_radius, allow=_regions(a, "allow"),
                forbid=_regions(a, "forbid"))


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
        how = "default" if pins.get("default_radius") else "given"
        smaller = ""
        if len(pins.get("radii_tried", [])) > 1:
            scale = plan.mesh.get("scale") or 1.0
            tried = ", ".join(f"{r / scale:.4g}" for r in pins["radii_tried"])
            smaller = f"; tried {tried} {unit}"
        need = "; NO form closure even at the smallest: the part needs a smaller pin (--pin-radius)" \
            if pins.get("needs_smaller_pin") else ""
        print(f"pins      radius {pins['pin_radius_units']:.4g} {unit} ({how}{smaller}); a pin fits "
              f"on {100 * pins['contactable_share']:.1f} % of the surface{need}", file=out)
    order = f"{s.sampling} sampling" if s.sequence == "surface" else "random order"
    print(f"search    {s.mode}, {order}, seed {s.seed}: {s.visits} visits, {s.changes} changes, "
          f"{s.seconds:.2f} s; {s.stop.message}", file=out)
    if s.refine_passes:
        print(f"          refinement: {s.refine_passes} passes, {s.kicks} kicks ({s.kicks_kept} kept), "
              f"{s.refine_changes} changes (Q after the sweep {s.quality_after_sweep:.6g})", file=out)
    cad = any(c.face is not None for c in plan.contacts)
    print("contacts  triangle  point (m)                          inward normal"
          + ("            CAD face" if cad else ""), file=out)
    for c in plan.contacts:
        p = " ".join(f"{v + 0.0:+.4f}" for v in c.point)
        n = " ".join(f"{v + 0.0:+.3f}" for v in c.normal)
        face = f"  {c.face:4d} {c.surface}" if c.face is not None else ""
        print(f"          {c.triangle:8d}  {p:33s}  {n:20s}{face}", file=out)


def cmd_plan(a) -> int:
    from .planning.files import plan_to_dict, write_plan
    from .planning.search import plan

    update, close = _progress(not a.quiet, "planning")
    try:
        result = plan(a.mesh, progress=update, **_plan_kwargs(a))
    finally:
        close()
    if a.output:
        write_plan(result, a.output)
    if a.json:
        json.dump(plan_to_dict(result), sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        _print_plan(result, sys.stdout)
        if a.output:
            print(f"wrote     {a.output}", file=sys.stdout)
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="fixverify", description=__doc__,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="store_true", help="print the version and exit")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)

    p = sub.add_parser("plan", help="plan seven contacts on a mesh",
                       description="Plan seven frictionless contacts (form closure) on a mesh.")
    p.add_argument("mesh", help="part mesh (STL, OBJ, PLY, OFF, ...)")
    p.add_argument("-o", "--output", help="write the plan file (fixverify.plan/1 JSON)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_plan_options(p)
    p.set_defaults(func=cmd_plan)

    from . import commands

    commands.register(sub, _add_plan_options, _plan_kwargs, _progress, _print_plan)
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
        for name in ("output", "plan_output", "html", "junit"):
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
