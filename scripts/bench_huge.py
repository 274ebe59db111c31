"""Huge meshes: a 1,000,000-triangle scan-like part, and what the visit cap costs on 100k.

    python scripts/bench_huge.py              # 1M plan (time, peak memory) + the 100k comparison
    python scripts/bench_huge.py --skip-100k

The scan-like part is a cube grid of 289 x 289 squares a face (1,002,252 triangles) whose
vertices are displaced by seeded noise of 10 % of an edge, written to a binary STL.
1. Loaded as a user would (default remeshing decimates it to the 5,000-40,000 range) and
   planned with default options.
2. Loaded with remesh="never" and planned whole with point contacts (pin_radius=0: the
   sampling and the search, without the pin tests and the decomposition they need): the
   refined mode's fps order visits every one of the 1M triangles (no visit cap), then
   refines and kicks over all of them.
On the 100k case (92 x 92 a face, 101,568 triangles, remesh="never") the exact farthest
order under its default visit cap is compared with visiting every triangle, and with fps.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from fixverify import load_part, plan  # noqa: E402
from fixverify.shapes import cube, stl_bytes  # noqa: E402


def scan_like(n: int, seed: int = 0):
    v, f = cube(n)
    rng = np.random.default_rng(seed)
    return v + rng.normal(scale=0.1 / n, size=v.shape), f  # noise: 10 % of an edge


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--skip-100k", action="store_true")
    ap.add_argument("--skip-1m", action="store_true")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    rows = []
    plan(load_part(os.path.join(os.path.dirname(__file__), "..", "fixverify", "scenes", "cube.stl")), max_visits=20)
    with tempfile.TemporaryDirectory() as tmp:
        if not a.skip_1m:
            path = os.path.join(tmp, "scan1m.stl")
            with open(path, "wb") as fh:
                fh.write(stl_bytes(*scan_like(289)))
            t = time.perf_counter()
            part = load_part(path)
            t_load = time.perf_counter() - t
            p = plan(part)
            total = time.perf_counter() - t
            print(f"1M scan-like, default intake: {part.triangle_count} triangles after "
                  f"preprocessing; load+check+remesh {t_load:.1f} s, plan {p.search.seconds:.1f} s, "
                  f"total {total:.1f} s; Q = {p.quality:.4f}")
            rows.append(["1M scan-like, default intake", part.triangle_count, round(t_load, 1),
                         round(p.search.seconds, 1), round(total, 1), "", round(p.quality, 4)])
            t = time.perf_counter()
            part = load_part(path, remesh="never")
            t_load = time.perf_counter() - t
            p = plan(part, pin_radius=0)
            total = time.perf_counter() - t
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
            print(f"1M scan-like, remesh never: {part.triangle_count} triangles; load+check "
                  f"{t_load:.1f} s, plan {p.search.seconds:.1f} s, total {total:.1f} s; peak RSS "
                  f"{peak:.2f} GiB; visits {p.search.visits}, refine passes {p.search.refine_passes}, "
                  f"kicks {p.search.kicks}; Q = {p.quality:.4f} (after the sweep "
                  f"{p.search.quality_after_sweep:.4f}); stop: {p.search.stop.message}")
            rows.append(["1M scan-like, remesh never, point contacts", part.triangle_count,
                         round(t_load, 1), round(p.search.seconds, 1), round(total, 1),
                         f"{p.search.visits} visits; peak RSS {peak:.2f} GiB", round(p.quality, 4)])
        if not a.skip_100k:
            path = os.path.join(tmp, "scan100k.stl")
            with open(path, "wb") as fh:
                fh.write(stl_bytes(*scan_like(92)))
            part = load_part(path, remesh="never")
            runs = (("farthest, default cap", {"sampling": "farthest", "pin_radius": 0}),
                    ("farthest, all visited", {"sampling": "farthest", "pin_radius": 0,
                                               "max_visits": part.triangle_count}),
                    ("fps, all visited", {"sampling": "fps", "pin_radius": 0}))
            for label, kw in runs:
                qs, ts = [], []
                for seed in range(3):
                    t = time.perf_counter()
                    p = plan(part, seed=seed, **kw)
                    ts.append(time.perf_counter() - t)
                    qs.append(p.quality)
                print(f"100k ({part.triangle_count} triangles), {label:22s}: visits {p.search.visits}, "
                      f"Q seeds 0-2 = {', '.join(f'{q:.4f}' for q in qs)} (mean {np.mean(qs):.4f}), "
                      f"{np.mean(ts):.1f} s a run")
                rows.append([f"100k, {label}", part.triangle_count, "", round(float(np.mean(ts)), 1),
                             "", f"{p.search.visits} visits; Q seeds 0-2 "
                             f"{', '.join(f'{q:.4f}' for q in qs)}", round(float(np.mean(qs)), 4)])
    if not a.no_json and rows:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        flags = (" --skip-100k" if a.skip_100k else "") + (" --skip-1m" if a.skip_1m else "")
        path = write_record("huge", "python scripts/bench_huge.py" + flags,
                            ["run", "triangles", "load s", "plan s", "total s", "detail", "Q"],
                            rows, "Scan-like cube grids with 10 % edge noise (seeded).")
        print(f"wrote {os.path.relpath(path, os.path.join(os.path.dirname(__file__), '..'))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
