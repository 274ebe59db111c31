"""Subcommands beyond `plan`: verify, run, scene. Registered on the CLI parser by cli.py."""

from __future__ import annotations

import json
import os
import sys


def _add_verify_options(p, seed_flags=("--verify-seed",)) -> None:
    g = p.add_argument_group("verification")
    g.add_argument("--force", type=float, default=None,
                   help="fixture force budget F in newtons (default: the part's weight m g)")
    g.add_argument("--mass", type=float, default=None, help="part mass in kg")
    g.add_argument("--density", type=float, default=1000.0,
                   help="part density in kg/m^3 when --mass is not given (default 1000)")
    g.add_argument("--trials", type=int, default=12, help="random trials per mode (default 12)")
    g.add_argument(*seed_flags, dest="verify_seed", type=int, default=0,
                   help="seed of the trial directions (default 0)")
    g.add_argument("--scale", type=float, default=1.0,
                   help="multiply every perturbation magnitude (probe the margin)")
    g.add_argument("--gravity", action="store_true", help="gravity on (off by default)")
    g.add_argument("--coacd-threshold", type=float, default=0.05,
                   help="CoACD concavity threshold (default 0.05; lower follows the mesh closer)")
    g.add_argument("--coacd-seed", type=int, default=0, help="CoACD seed")
    g.add_argument("--no-cache", action="store_true", help="do not use the decomposition cache")


def _verify_kwargs(a) -> dict:
    from .geometry.decompose import CoacdOptions

    return dict(force=a.force, mass=a.mass, density=a.density, trials=a.trials,
                seed=a.verify_seed, scale=a.scale, gravity=a.gravity,
                coacd=CoacdOptions(threshold=a.coacd_threshold, seed=a.coacd_seed),
                use_cache=not a.no_cache)


def print_report(r, out=sys.stdout) -> None:
    d = r.as_dict()
    print(f"sim       Q_sim {d['quality_sim'] if d['quality_sim'] is None else format(d['quality_sim'], '.4g')}"
          f"  Q_capped_sim {d['quality_capped_sim'] if d['quality_capped_sim'] is None else format(d['quality_capped_sim'], '.4g')}"
          f"  gap {d['gap_max']:.2g} m (bound {d['gap_bound']:.2g})"
          f"  normal deviation {d['normal_deviation_deg']:.2g} deg  ({d['part']['pieces']} convex pieces)",
          file=out)
    for mode in ("rigid", "capped"):
        m = d[mode]
        if m:
            print(f"{mode:9s} {m['held']}/{m['trials']} held   max drift "
                  f"{m['max_translation_fraction']:.2g} L, rotation {m['max_rotation']:.2g} rad"
                  f"   (bound {m['drift_bound_fraction']:.2g} L)   max fixture force "
                  f"{m['max_fixture_force']:.3g} N", file=out)
    if d["threshold"]:
        h, s = d["threshold"]
        print(f"weakest   holds at 0.95 Q_capped F: {'yes' if h['held'] else 'NO'}   "
              f"slips at 1.05: {'yes' if not s['held'] else 'NO'}", file=out)
    moved = sum(not c["held"] for c in d["controls"])
    print(f"controls  {moved}/{len(d['controls'])} moved "
          f"({', '.join(c['kind'] for c in d['controls'])})", file=out)
    for note in d["notes"]:
        print(f"note      {note}", file=out)
    print(f"verdict   {d['verdict']}  ({d['reason_message']})   {d['seconds'].get('total', 0):.1f} s",
          file=out)


def cmd_verify(a) -> int:
    from .cli import _progress
    from .planning.files import read_plan, write_json_atomic
    from .sim.verify import verify

    plan = read_plan(a.plan)
    update, close = _progress(not a.quiet, "trials", "trial")
    try:
        report = verify(plan, progress=update, **_verify_kwargs(a))
    finally:
        close()
    if a.output:
        write_json_atomic(a.output, report.as_dict())
    if a.json:
        json.dump(report.as_dict(), sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print_report(report)
    return 0 if report.passed else 1


def register(sub, add_plan_options, plan_kwargs, progress, print_plan) -> None:
    """Add verify, run and scene to ``sub`` (an argparse subparsers object)."""

    def cmd_run(a) -> int:
        from .cli import BUNDLED_CUBE
        from .geometry.mesh import load_part
        from .planning.files import plan_to_dict, write_json_atomic, write_plan
        from .planning.search import plan
        from .sim.verify import verify

        path = a.mesh or BUNDLED_CUBE
        kw = plan_kwargs(a)
        part = load_part(path, units=kw.pop("units"), remesh=kw.pop("remesh"), body=kw.pop("body"))
        update, close = progress(not a.quiet, "planning")
        try:
            result = plan(part, progress=update, **kw)
        finally:
            close()
        if a.plan_output:
            write_plan(result, a.plan_output)
        update, close = progress(not a.quiet, "trials", "trial")
        try:
            report = verify(result, part=part, progress=update, **_verify_kwargs(a))
        finally:
            close()
        doc = {"plan": plan_to_dict(result), "report": report.as_dict()}
        if a.output:
            write_json_atomic(a.output, doc)
        if getattr(a, "html", None):
            from .report.pictures import write_html

            write_html(a.html, result, report, part)
        if a.json:
            json.dump(doc, sys.stdout, indent=1)
            sys.stdout.write("\n")
        else:
            print_plan(result, sys.stdout)
            print_report(report)
        return 0 if report.passed else 1

    def cmd_scene(a) -> int:
        from .geometry.decompose import CoacdOptions
        from .planning.files import read_plan
        from .sim.scene import build_scene, write_scene

        scene = build_scene(read_plan(a.plan), mass=a.mass, density=a.density, force=a.force,
                            capped=a.capped,
                            coacd=CoacdOptions(threshold=a.coacd_threshold, seed=a.coacd_seed))
        path = write_scene(scene, a.output)
        print(f"wrote {path}  (open: python -m mujoco.viewer --mjcf {path})")
        return 0

    def cmd_render(a) -> int:
        from .planning.files import part_for_plan, read_plan
        from .report.pictures import choose_views, render_plan, visible_fixtures

        plan = read_plan(a.plan)
        part = part_for_plan(plan)  # load and choose views once, for the picture and its check
        views = choose_views(plan.normals, part=part, points=plan.points)
        _, used = render_plan(plan, a.output, part=part, backend=a.backend, views=views)
        seen = ""
        if used.startswith("mujoco"):
            hidden = sorted(set(range(len(plan.contacts)))
                            - visible_fixtures(plan, part=part, views=views))
            seen = "; all fixtures visible" if not hidden else f"; fixtures {hidden} hidden"
        print(f"wrote {a.output} (rendered with {used}{seen})")
        return 0

    def cmd_plot(a) -> int:
        from .planning.files import read_plan
        from .report.pictures import plot_trace

        plot_trace(read_plan(a.plan), a.output)
        print(f"wrote {a.output}")
        return 0

    def cmd_check(a) -> int:
        from .gate.check import read_baseline, run_check, update_baseline, write_junit

        parts = read_baseline(a.baseline)
        jobs = a.jobs if a.jobs > 0 else (os.cpu_count() or 1)
        results = run_check(parts, jobs=jobs)
        if a.junit:
            write_junit(a.junit, results)
        if a.update:
            update_baseline(a.baseline, results)
        if a.json:
            json.dump([{"part": r.part.name, "baseline": r.part.quality, "quality": r.quality,
                        "delta": r.delta, "tolerance": r.part.tolerance, "verify": r.verdict,
                        "ok": r.ok, "message": r.message, "seconds": round(r.seconds, 3)}
                       for r in results], sys.stdout, indent=1)
            sys.stdout.write("\n")
        else:
            print(f"{'part':12s} {'baseline Q':>11s} {'Q now':>11s} {'delta':>10s}  verdict")
            for r in results:
                q = "-" if r.quality is None else f"{r.quality:.6g}"
                dq = "-" if r.delta is None else f"{r.delta:+.2e}"
                v = "ok" if r.ok else "FAIL"
                extra = f" (verify {r.verdict})" if r.verdict else ""
                print(f"{r.part.name:12s} {r.part.quality:11.6g} {q:>11s} {dq:>10s}  {v}{extra}"
                      + ("" if r.ok else f": {r.message}"))
            if a.update:
                print(f"updated {a.baseline}")
        if a.update:
            return 0
        return 0 if all(r.ok for r in results) else 1

    p = sub.add_parser("render", help="picture of the part and its fixtures (PNG)")
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.add_argument("--backend", choices=["auto", "mujoco", "matplotlib"], default="auto",
                   help="auto: MuJoCo's renderer (headless EGL), matplotlib if no GL")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("plot", help="Q against visits (PNG), like the paper's Fig. 6")
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("check", help="CI gate: re-plan parts, fail when Q regresses",
                       description="Re-plan (and verify) every part of a baseline TOML; exit 1 "
                                   "when a Q falls below its baseline by more than its tolerance.")
    p.add_argument("baseline", help="baseline TOML (see fixverify.check)")
    p.add_argument("--junit", help="write JUnit XML")
    p.add_argument("--update", action="store_true", help="rewrite the baseline with today's Q")
    p.add_argument("-j", "--jobs", type=int, default=0, help="parallel parts (default: cores)")
    p.add_argument("--json", action="store_true", help="results as JSON on stdout")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("verify", help="verify a plan in MuJoCo physics",
                       description="Does this fixture hold the part? Rigid and force-capped "
                                   "trials plus controls that must fail. Exit 0 PASS, 1 FAIL.")
    p.add_argument("plan", help="plan file (fixverify.plan/1)")
    p.add_argument("-o", "--output", help="write the report (fixverify.report/1 JSON)")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_verify_options(p, seed_flags=("--seed", "--verify-seed"))
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("run", help="plan and verify in one go (default part: scenes/cube.stl)",
                       description="Plan seven contacts and verify them in MuJoCo.")
    p.add_argument("mesh", nargs="?", help="part mesh (default: the bundled cube)")
    p.add_argument("-o", "--output", help="write plan and report as one JSON file")
    p.add_argument("--plan-output", help="also write the plan file")
    p.add_argument("--html", help="write a self-contained HTML report")
    p.add_argument("--json", action="store_true", help="print plan and report as JSON on stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_plan_options(p)
    _add_verify_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scene", help="write the MuJoCo scene of a plan",
                       description="Write DIR/scene.xml and its meshes for the MuJoCo viewer.")
    p.add_argument("plan", help="plan file")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--capped", action="store_true", help="plungers instead of fixed fixtures")
    p.add_argument("--mass", type=float, default=None)
    p.add_argument("--density", type=float, default=1000.0)
    p.add_argument("--force", type=float, default=None)
    p.add_argument("--coacd-threshold", type=float, default=0.05)
    p.add_argument("--coacd-seed", type=int, default=0)
    p.set_defaults(func=cmd_scene)
