"""Does a 3-2-1's Q hang on the seed? Buildable plans of corpus parts over seeds.

    python scripts/base_seeds.py                 # seeds 0-4; writes docs/perf/base_seeds.json
    python scripts/base_seeds.py --seeds 3 --only plate_holes.step --no-record

Each part is planned with ``buildable_from="base"`` (as ``fixverify build PART`` plans,
without the scene check) for every seed. The seed draws the candidate pool's 250 triangles
and the kicks; the candidates facing each datum direction are spread farthest apart
without it (planning.buildable). One row a part: Q's range over the seeds, how far the
worst seed falls short of the best, whether every seed's layout built, and the seconds a
plan.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
CORPUS = os.path.join(ROOT, "tests", "data", "corpus")

#: Parts whose 3-2-1 Q hung on the seed (sheet metal, a plate with holes), and prismatic
#: parts of other kinds.
PARTS = ["sheet_bracket_inch.step", "plate_holes.step", "angle_plate_inch.step",
         "hat_bracket.step", "bearing_block_colour.step", "housing.stl"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these corpus files only")
    ap.add_argument("--no-record", action="store_true", help="print only")
    a = ap.parse_args(argv)
    from fixverify import load_part, plan

    rows = []
    for name in a.only or PARTS:
        units = None if name.endswith(".step") else ("in" if "_inch" in name else "mm")
        part = load_part(os.path.join(CORPUS, name), units=units)
        qs, built = [], []
        t0 = time.perf_counter()
        for seed in range(a.seeds):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p = plan(part, buildable_from="base", seed=seed)
            qs.append(p.quality)
            built.append(bool(p.pins.get("builds", False)))
        sec = (time.perf_counter() - t0) / a.seeds
        q = np.array(qs)
        short = round(100 * (1 - q.min() / q.max()), 2) if q.max() > 0 else None
        rows.append([name, a.seeds, float(q.min()), float(q.max()), short, all(built), round(sec, 1)])
        print(f"{name:28s} Q {q.min():.4f}..{q.max():.4f}  short of best {short} %  "
              f"{sec:.1f} s a plan", flush=True)
    worst = max(r[4] for r in rows if r[4] is not None)
    print(f"worst shortfall from a part's best seed: {worst:.2f} %")
    if not a.no_record:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record(
            "base_seeds", f"python scripts/base_seeds.py --seeds {a.seeds}",
            ["part", "seeds", "Q min", "Q max", "short of best %", "every seed builds",
             "s a plan"], rows,
            notes="Buildable plans (buildable_from='base', no scene check) over seeds 0.."
                  f"{a.seeds - 1}; 'short of best' is the worst seed's Q below the part's "
                  f"best seed. Worst: {worst:.2f} %.")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
