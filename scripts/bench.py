"""Benchmarks: planner speed, Q-evaluation throughput against per-set qhull, growth with size.

    python scripts/bench.py                       # everything, ~2 minutes
    python scripts/bench.py --skip-sizes          # without the 5k/20k/80k growth runs

1. A whole paper-mode run on fixverify/scenes/cube.stl (21,168 visits), median of --repeat runs after
   one warm-up (the warm-up includes loading numba's compiled cache), and time per visit.
2. Q evaluations per second on the same random 7-sets: our compiled exact evaluator (fresh
   factorisation per set), our rank-one swap evaluator (seven swaps of a sample at once, as
   the search uses it), and scipy's ConvexHull per set (how GraspIt and Dex-Net do it).
3. The whole paper-mode run on cube meshes of 4,800, 20,172 and 80,688 triangles, for each
   sampling order: the exact orders pay one BFS a visit (the run grows as F^2), fps does not.
4. Process wall of `fixverify plan fixverify/scenes/cube.stl` as a user runs it: the default
   (refined, fps) and the whole paper-mode run (`--mode paper`, every triangle visited) for
   each sampling order, against the plain one-BFS-a-visit sampler
   (scripts/plain_sampler.py: the paper's process written the plain way) timed as a process
   in the same run. Targets (issue 19): the default at most 0.5 of it, paper mode at most 1.0.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from fixverify import load_part, plan  # noqa: E402
from fixverify.geometry import wrench as wr  # noqa: E402
from fixverify.geometry.mesh import part_from_arrays  # noqa: E402
from fixverify.geometry.sampling import ORDERS  # noqa: E402
from fixverify.shapes import cube  # noqa: E402


def bench_run(part, mode: str, repeat: int, sampling=None):
    plan(part, mode=mode, max_visits=50, sampling=sampling)  # warm-up: compiled kernels loaded
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        p = plan(part, mode=mode, sampling=sampling)
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), max(times), p


CUBE = os.path.join(ROOT, "fixverify", "scenes", "cube.stl")


def bench_process(args: list[str], repeat: int) -> float:
    """Median wall time of `fixverify plan fixverify/scenes/cube.stl ARGS` in a new process
    (``args`` None: the plain sampler, scripts/plain_sampler.py, on the same cube)."""
    if args is None:
        cmd = [sys.executable, os.path.join(ROOT, "scripts", "plain_sampler.py"), CUBE]
    else:
        cmd = [sys.executable, "-m", "fixverify.cli", "plan", CUBE, *args, "-q"]
    subprocess.run(cmd, check=True, capture_output=True)  # warm numba's cache
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def fc_sets(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, 7, 6))
    f = rng.uniform(0.05, 1.0, (n, 7))
    f /= f.sum(axis=1, keepdims=True)
    return np.ascontiguousarray(w - np.einsum("ni,nij->nj", f, w)[:, None, :])


def bench_quality(n_ours: int, n_qhull: int):
    from scipy.spatial import ConvexHull

    sets = fc_sets(n_ours)
    out = np.empty(n_ours)
    wr._quality7_batch(sets[:10], out[:10])
    t = time.perf_counter()
    wr._quality7_batch(sets, out)
    ours = n_ours / (time.perf_counter() - t)
    t = time.perf_counter()
    ref = np.array([np.min(-ConvexHull(s).equations[:, -1]) for s in sets[:n_qhull]])
    qhull = n_qhull / (time.perf_counter() - t)
    agree = float(np.max(np.abs(ref - out[:n_qhull])))
    # rank-one swaps: one factorisation, then 7 candidate sets per sample
    base = sets[0]
    ainv = np.empty((7, 7))
    gram = np.empty((7, 7))
    wr._simplex_state(base, ainv)
    wr._gram_rows(ainv, gram)
    wn = np.linalg.norm(base, axis=1)
    cands = np.random.default_rng(1).normal(size=(n_ours, 6))
    cn = np.linalg.norm(cands, axis=1)
    o7 = np.empty(7)
    _swap_kernel(ainv, gram, wn, cands[:10], cn[:10], o7)  # warm-up: load compiled code
    t = time.perf_counter()
    _swap_kernel(ainv, gram, wn, cands, cn, o7)
    swaps = 7 * n_ours / (time.perf_counter() - t)
    return ours, swaps, qhull, agree


import numba  # noqa: E402


@numba.njit(cache=True)
def _swap_kernel(ainv, gram, wn, cands, cn, o7):
    s = 0.0
    for k in range(cands.shape[0]):
        wr._swap_qualities(ainv, gram, wn, cands[k], cn[k], o7)
        s += o7[0]
    return s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-sizes", action="store_true")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 41, 82],
                    help="cube grid n (12 n^2 triangles): 20 -> 4,800; 41 -> 20,172; 82 -> 80,688")
    a = ap.parse_args(argv)
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(sorted({i.get("internal_api", "?") for i in threadpool_info()}))
    except ImportError:
        blas = "n/a"
    print(f"machine: {os.cpu_count()} cores; numpy {np.__version__}; BLAS {blas}")
    part = load_part(CUBE)
    rows = []
    for mode in ("paper", "refined"):
        for sampling in ORDERS:
            med, lo, hi, p = bench_run(part, mode, a.repeat, sampling)
            rows.append([f"whole {mode} run, cube, {sampling}", round(med, 3),
                         f"min {lo:.3f}, max {hi:.3f}, {a.repeat} runs; Q {p.quality:.4f}"])
            print(f"cube {part.triangle_count} triangles, {mode:7s} {sampling:8s}: whole run median "
                  f"{med:.3f} s (min {lo:.3f}, max {hi:.3f}, {a.repeat} runs) = "
                  f"{1e3 * med / p.search.visits:.4f} ms/visit; Q = {p.quality:.4f}")
    plain = bench_process(None, a.repeat)
    rows.append(["process wall, plain one-BFS-a-visit sampler, cube", round(plain, 2),
                 "scripts/plain_sampler.py (the baseline)"])
    print(f"process wall, plain one-BFS-a-visit sampler (scripts/plain_sampler.py): {plain:.2f} s")
    runs = [("default (refined, fps)", [], 0.5)] + [
        (f"paper mode, {sampling}", ["--mode", "paper", "--sampling", sampling], 1.0)
        for sampling in ORDERS]
    for what, args, target in runs:
        wall = bench_process(args, a.repeat)
        rows.append([f"process wall, {what}, cube", round(wall, 2),
                     f"{wall / plain:.2f} of the plain sampler (target at most {target})"])
        print(f"process wall, {what:26s}: {wall:.2f} s = {wall / plain:.2f} of the plain sampler "
              f"(target at most {target})")
    ours, swaps, qhull, agree = bench_quality(200_000, 2_000)
    rows.append(["Q evaluations a second: fresh exact / rank-one swaps / scipy ConvexHull",
                 f"{ours:,.0f} / {swaps:,.0f} / {qhull:,.0f}", f"max dQ vs qhull {agree:.1e}"])
    print(f"Q evaluations/s: ours (fresh, exact) {ours:,.0f}; ours (rank-one swaps) {swaps:,.0f}; "
          f"scipy ConvexHull per set {qhull:,.0f} -> {ours / qhull:,.0f}x and {swaps / qhull:,.0f}x "
          f"(max |dQ| vs qhull {agree:.1e})")
    if not a.skip_sizes:
        for n in a.sizes:
            v, f = cube(n)
            pp = part_from_arrays(v, f, remesh="never")
            for sampling in ("farthest", "fps"):
                plan(pp, mode="paper", max_visits=20, sampling=sampling)
                t = time.perf_counter()
                r = plan(pp, mode="paper", sampling=sampling, max_visits=pp.triangle_count)
                dt = time.perf_counter() - t
                rows.append([f"paper-mode run, {pp.triangle_count} triangles, {sampling}",
                             round(dt, 2), f"{1e3 * dt / r.search.visits:.3f} ms a visit"])
                print(f"size {pp.triangle_count:7d} triangles, {sampling:8s}: paper-mode run "
                      f"{dt:7.2f} s ({1e3 * dt / r.search.visits:.3f} ms/visit)")
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record("bench", "python scripts/bench.py" + (
            " --skip-sizes" if a.skip_sizes else ""), ["what", "seconds (or rate)", "detail"],
            rows, f"BLAS {blas}.")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
