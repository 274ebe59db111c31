"""Intake on the real-part corpus: triangles in and out, area ratio, time, and Q per unit.

    python scripts/bench_intake.py            # every corpus file, preprocessing time and counts
    python scripts/bench_intake.py --plans    # also plan each part in m, cm, mm and in

Each file of tests/data/corpus is loaded as a user would (STL in mm, or in inches for the
_inch part; STEP in its own unit); the time is the whole load_part (read, merge, checks,
remeshing). --plans plans every part with default options in each unit and prints whether
contacts and Q agree. Plus the dense scan-like mesh (the block bisected to ~318k triangles
with noise of 2e-5 of its size along the normals), with its measured Hausdorff distance.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from fixverify import load_part, plan  # noqa: E402
from fixverify.geometry.mesh import UNITS  # noqa: E402
from fixverify.geometry.remesh import (  # noqa: E402
    bisect_to_area,
    hausdorff,
    prepare_surface,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--plans", action="store_true")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    load_part(os.path.join(ROOT, "tests", "data", "corpus", "tray.step"))  # warm imports
    files = sorted(glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*")))
    print(f"{'file':20s} {'in':>6s} {'out':>6s} {'max/med':>7s} {'load s':>6s}  units  same plan in m/cm/mm/in")
    for path in files:
        name = os.path.basename(path)
        if name.startswith("two_blocks"):
            continue
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        t = time.perf_counter()
        part = load_part(path, units=unit)
        dt = time.perf_counter() - t
        raw = next((s for s in part.source["preprocess"] if "rule: " in s), "")
        n_in = raw.split("rule: ")[1].split(" ")[0] if "rule: " in raw else str(part.triangle_count)
        same = ""
        if a.plans:
            ps = [plan(load_part(path, units=u)) for u in UNITS]
            ok = all([c.triangle for c in p.contacts] == [c.triangle for c in ps[0].contacts]
                     and abs(p.quality - ps[0].quality) <= 1e-9 * abs(ps[0].quality) for p in ps)
            same = f"{'yes' if ok else 'NO'} (Q {ps[0].quality:.4f})"
        ratio = part.areas.max() / np.median(part.areas)
        print(f"{name:20s} {n_in:>6s} {part.triangle_count:6d} {ratio:7.2f} {dt:6.2f}  "
              f"{part.source['units']:5s}  {same}")
    import trimesh

    m = trimesh.load(os.path.join(ROOT, "tests", "data", "corpus", "block_bores.stl"), force="mesh")
    v, f, _ = bisect_to_area(m.vertices, m.faces, m.area / 200_000)
    size = np.linalg.norm(np.ptp(v, axis=0))
    vn = trimesh.Trimesh(v, f, process=False).vertex_normals
    v = v + vn * np.random.default_rng(0).normal(scale=2e-5 * size, size=(len(v), 1))
    t = time.perf_counter()
    r = prepare_surface(v, f)
    dt = time.perf_counter() - t
    h = hausdorff(r.vertices, r.faces, v, f)
    print(f"scan-like block: {len(f)} -> {len(r.faces)} triangles in {dt:.2f} s; Hausdorff "
          f"{h / size:.2e} of the size (sampled)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
