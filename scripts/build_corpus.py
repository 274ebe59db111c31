"""Build the hardware of every corpus part's plan and verify it with the hardware in the scene.

    python scripts/build_corpus.py            # writes docs/perf/build.json
    python scripts/build_corpus.py --buildable-from base   # docs/perf/build_base.json

For each corpus file (not the assemblies): the default plan, its fixture built
(fixverify.planning.hardware.build_fixture: pose, supports, interferences, a loading
direction; a plan's clamps are chosen for loading), the STEP written and read back when
build123d is installed (solids against pieces), and verify with the hardware in the scene
(4 trials a mode; the user's decomposition cache). One line a part, then the record.
With --buildable-from base the plans are the 3-2-1 from a base plate
(fixverify.planning.buildable), each layout checked in MuJoCo's scene at rest as
fixverify build PART does (fixverify.sim.verify.scene_objection); the plan's seconds are a
column.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import tempfile
import time
import warnings

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # perf.py


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these corpus files only")
    ap.add_argument("--buildable-from", choices=["base"], default=None,
                    help="plan with buildable_from (default: the plans Q likes)")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from fixverify import load_part, plan, verify
    from fixverify.planning.fixture import fixture_from_plan
    from fixverify.planning.hardware import axis_name, build_fixture
    from fixverify.report.build import _step, cad_available
    from fixverify.sim.verify import scene_check

    files = sorted(p for p in glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*"))
                   if "two_blocks" not in p and "assembly" not in p)
    if a.only:
        files = [p for p in files if os.path.basename(p) in a.only]
    rows = []
    print(f"{'part':26s} {'layout':6s} {'Q':>7s} {'n':>2s} {'loading':10s} {'interf':>6s} "
          f"{'pieces':>6s} {'step':>9s} {'verify':12s} {'plan s':>7s} {'build s':>7s}")
    for path in files:
        name = os.path.basename(path)
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        part = load_part(path, units=unit)
        t = time.perf_counter()
        p = plan(part, buildable_from=a.buildable_from,  # as fixverify build PART plans it
                 layout_check=scene_check() if a.buildable_from else None)
        dt_plan = time.perf_counter() - t
        fixture = fixture_from_plan(p, part)
        t = time.perf_counter()
        b = build_fixture(fixture)
        dt = time.perf_counter() - t
        fixture = b.fixture_of(fixture)
        step = "-"
        if cad_available():
            out = os.path.join(tempfile.mkdtemp(), "fixture.step")
            from build123d import import_step

            _step(part, b, out)
            step = f"{len(import_step(out).solids())}/{len(b.pieces) + int(path.endswith('.step'))}"
        verdict = "-"
        if b.ok:
            r = verify(fixture, part=part, hardware=b, trials=4)
            verdict = r.verdict.name + ("" if r.verdict.name == "PASS" else f" {r.reason.name.lower()}")
        load = "none" if b.loading is None else axis_name(b.loading)
        layout = {"face and two holes": "holes", "face, a hole and profile stops": "bore",
                  "3-2-1 from the base": "3-2-1"}.get(p.pins.get("layout"), "faces")
        print(f"{name:26s} {layout:6s} {p.quality:7.4f} {len(p.contacts):2d} {load:10s} "
              f"{len(b.interferences):6d} {len(b.pieces):6d} {step:>9s} {verdict:12s} "
              f"{dt_plan:7.1f} {dt:7.1f}", flush=True)
        rows.append([name, layout, round(p.quality, 4), len(p.contacts), load, len(b.interferences),
                     len(b.pieces), step, verdict, round(dt_plan, 1), round(dt, 1)])
    if not a.no_json:
        from perf import write_record

        base = a.buildable_from == "base"
        path = write_record(
            "build_base" if base else "build",
            "python scripts/build_corpus.py" + (" --buildable-from base" if base else ""),
            ["part", "layout", "Q", "contacts", "loading direction", "interferences", "pieces",
             "STEP solids / pieces (+ part)", "verify with hardware", "plan s", "build s"], rows,
            "Every corpus file's " + ("3-2-1 plan from a base plate (plan --buildable-from base)"
                                      if base else "default plan")
            + ", built (fixverify build) and verified with its hardware in the scene.")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
