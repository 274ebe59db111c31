"""Build the hardware of every corpus part's plan and verify it with the hardware in the scene.

    python scripts/build_corpus.py            # writes docs/perf/build.json

For each corpus file (not the assemblies): the default plan, its fixture built
(fixverify.planning.hardware.build_fixture: pose, supports, interferences, a loading
direction; a plan's clamps are chosen for loading), the STEP written and read back when
build123d is installed (solids against pieces), and verify with the hardware in the scene
(4 trials a mode; the user's decomposition cache). One line a part, then the record.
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
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from fixverify import load_part, plan, verify
    from fixverify.planning.fixture import fixture_from_plan
    from fixverify.planning.hardware import build_fixture
    from fixverify.report.build import _step, cad_available

    files = sorted(p for p in glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*"))
                   if "two_blocks" not in p and "assembly" not in p)
    if a.only:
        files = [p for p in files if os.path.basename(p) in a.only]
    rows = []
    print(f"{'part':26s} {'layout':6s} {'loading':10s} {'interf':>6s} {'pieces':>6s} "
          f"{'step':>9s} {'verify':12s} {'build s':>7s}")
    for path in files:
        name = os.path.basename(path)
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        part = load_part(path, units=unit)
        p = plan(part)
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
        load = "none" if b.loading is None else ",".join(f"{x:+.0f}" for x in b.loading)
        layout = "holes" if p.pins.get("layout") else "faces"
        print(f"{name:26s} {layout:6s} {load:10s} {len(b.interferences):6d} {len(b.pieces):6d} "
              f"{step:>9s} {verdict:12s} {dt:7.1f}", flush=True)
        rows.append([name, layout, load, len(b.interferences), len(b.pieces), step, verdict,
                     round(dt, 1)])
    if not a.no_json:
        from perf import write_record

        path = write_record(
            "build", "python scripts/build_corpus.py",
            ["part", "layout", "loading direction", "interferences", "pieces",
             "STEP solids / pieces (+ part)", "verify with hardware", "build s"], rows,
            "Every corpus file's default plan, built (fixverify build) and verified with its "
            "hardware in the scene.")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
