"""Plan and verify every part of the real-part corpus; Q with and without pins.

    python scripts/corpus_run.py            # cold: FIXVERIFY_CACHE in a fresh temporary folder
    python scripts/corpus_run.py --warm     # with the user's decomposition cache

For each corpus file (not the assembly): the default plan (locator pins), its Q, pin radius
and the contactable share of the surface; the point-contact Q (pin radius 0) for
comparison; the verdict of `verify`; the cold (or warm) wall time of plan + verify.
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--warm", action="store_true")
    a = ap.parse_args(argv)
    if not a.warm:
        os.environ["FIXVERIFY_CACHE"] = tempfile.mkdtemp(prefix="fixverify-cold-")
    warnings.simplefilter("ignore")
    from fixverify import load_part, plan, verify

    files = sorted(p for p in glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*"))
                   if "two_blocks" not in p)
    print(f"{'part':20s} {'Q pins':>7s} {'r':>6s} {'share':>5s} {'Q point':>7s} {'verdict':8s} "
          f"{'reason':18s} {'pieces':>6s} {'plan+verify s':>13s}")
    for path in files:
        name = os.path.basename(path)
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        t = time.perf_counter()
        part = load_part(path, units=unit)
        p = plan(part)
        r = verify(p, part=part)
        dt = time.perf_counter() - t
        q0 = plan(part, pin_radius=0).quality
        print(f"{name:20s} {p.quality:7.4f} {p.pins['pin_radius_units']:6.3g} "
              f"{p.pins['contactable_share']:5.2f} {q0:7.4f} {r.verdict.name:8s} "
              f"{r.reason.name.lower():18s} {r.part['pieces']:6d} {dt:13.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
