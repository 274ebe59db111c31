"""Re-exported twins and seeds: does the planner reach the same Q? (issue 20 item 8)

    python scripts/twins.py              # seeds 0-9; writes docs/perf/twins.json
    python scripts/twins.py --seeds 3 --no-record

Each part is planned from every file of the same solid: the original, and re-exports of it
in other units written in float32 the way an STL exporter writes them. The numbers then
differ by about one ulp, which is enough to change the path of a search that compares
near-equal Q. Every file is planned with seeds 0..N-1 and the default options. One row
per file:
- Q's range over the seeds, and before the slide;
- the worst shortfall from the best Q found for the part over every file and seed. The
  target is within 1 %;
- the largest spread of one seed's Q over a file and its re-exports (the same mesh but for
  rounding): what a CI baseline made on one machine meets on another.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
CORPUS = os.path.join(ROOT, "tests", "data", "corpus")
SCENES = os.path.join(ROOT, "fixverify", "scenes")

#: (part, [(label, path, units, re-export to units or None)]): a re-export writes the
#: original's numbers times the unit ratio, in float32, as a binary STL.
PARTS = [
    ("cube", [("cube.stl (m)", os.path.join(SCENES, "cube.stl"), "m", None),
              ("re-export, mm", os.path.join(SCENES, "cube.stl"), "m", "mm")]),
    ("bracket", [("bracket.stl (m)", os.path.join(SCENES, "bracket.stl"), "m", None),
                 ("re-export, mm", os.path.join(SCENES, "bracket.stl"), "m", "mm")]),
    ("angle plate", [("angle_plate_inch.step", os.path.join(CORPUS, "angle_plate_inch.step"), None, None),
                     ("angle_plate_inch.stl", os.path.join(CORPUS, "angle_plate_inch.stl"), "in", None),
                     ("re-export, mm", os.path.join(CORPUS, "angle_plate_inch.stl"), "in", "mm"),
                     ("re-export, m", os.path.join(CORPUS, "angle_plate_inch.stl"), "in", "m")]),
    # curved: contacts on smooth surfaces, which the slide does not move (planning.joint)
    ("sausage", [("sausage.stl (m)", os.path.join(SCENES, "sausage.stl"), "m", None),
                 ("re-export, mm", os.path.join(SCENES, "sausage.stl"), "m", "mm")]),
    ("cam", [("cam_spline.step", os.path.join(CORPUS, "cam_spline.step"), None, None),
             ("cam_spline.stl", os.path.join(CORPUS, "cam_spline.stl"), "mm", None)]),
]


def reexport(path: str, units: str, to: str, folder: str) -> str:
    """``path`` (an STL in ``units``) written again in ``to``, float32, binary."""
    import trimesh

    from fixverify.geometry.mesh import UNITS

    m = trimesh.load(path, process=False)
    v = np.asarray(np.asarray(m.vertices) * (UNITS[units] / UNITS[to]), np.float32)
    out = os.path.join(folder, f"{os.path.basename(path)}.{to}.stl")
    trimesh.Trimesh(v.astype(np.float64), np.asarray(m.faces), process=False).export(out)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--no-record", action="store_true", help="print only")
    a = ap.parse_args(argv)
    import fixverify

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, files in PARTS:
            found = []
            for label, path, units, to in files:
                source = path  # re-exports of one file are the same mesh
                if to is not None:
                    path, units = reexport(path, units, to, tmp), to
                t0 = time.perf_counter()
                qs, before = [], []
                for seed in range(a.seeds):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        p = fixverify.plan(path, units=units, seed=seed)
                    qs.append(p.quality)
                    before.append(p.search.quality_before_slide or p.quality)
                found.append((label, qs, before, (time.perf_counter() - t0) / a.seeds, source))
                print(f"{name:12s} {label:24s} Q {min(qs):.5f}..{max(qs):.5f}  before the slide "
                      f"{min(before):.5f}..{max(before):.5f}", flush=True)
            best = max(max(q) for _, q, _, _, _ in found)
            best_before = max(max(b) for _, _, b, _, _ in found)
            for label, qs, before, sec, source in found:
                twins = np.array([q for _, q, _, _, src in found if src == source])
                same = 100 * float(np.max((twins.max(0) - twins.min(0)) / twins.max(0)))
                rows.append([name, label, a.seeds, min(qs), max(qs),
                             round(100 * (1 - min(qs) / best), 2), min(before), max(before),
                             round(100 * (1 - min(before) / best_before), 2),
                             round(same, 4) if len(twins) > 1 else None, round(sec, 2)])
    worst = max(r[5] for r in rows)
    worst_before = max(r[8] for r in rows)
    worst_same = max(r[9] for r in rows if r[9] is not None)
    print(f"worst shortfall from the part's best: {worst:.2f} % (before the slide {worst_before:.2f} %)")
    print(f"worst spread of one seed over a file and its re-exports: {worst_same:.4f} %")
    if not a.no_record:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record(
            "twins", f"python scripts/twins.py --seeds {a.seeds}",
            ["part", "file", "seeds", "Q min", "Q max", "short of best %", "before slide: min",
             "max", "short of best %", "same seed, re-exports: spread %", "s a plan"], rows,
            notes="Every file of a part is the same solid; 'short of best' is the worst seed's "
                  "Q below the best Q of the part over every file and seed (target: 1 %). "
                  f"Worst: {worst:.2f} % with the slide, {worst_before:.2f} % without. "
                  "'Same seed, re-exports': the largest spread of one seed's Q over a file "
                  "and its re-exports in other units (the same mesh but for float32 "
                  f"rounding): {worst_same:.4f} %.")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
