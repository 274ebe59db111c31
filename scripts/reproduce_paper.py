"""Reproduce the paper's experiment: cube and sausage, 10 trials, lam = 100, all visited.

    python scripts/reproduce_paper.py                 # both parts, both modes, out/paper/
    python scripts/reproduce_paper.py --trials 3 --parts cube

Prints the paper's table (final Q mean +/- 95 % CI, Q after 10 % of the visits; best
trial: Q, changes, visits to 90 % of Q) for paper mode and the default mode beside the
paper's own numbers, and saves the Q-evolution curves (the paper's Fig. 6 and 8) as PNG and
CSV. Trials run over the machine's cores.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

PAPER = {
    "cube": {"q": (0.282, 0.020), "q10": (0.252, 0.021), "best": (0.322, 251, 8041), "tri": 21312},
    "sausage": {"q": (0.222, 0.012), "q10": (0.195, 0.018), "best": (0.251, 69, 1923), "tri": 18880},
}
T975_DF9 = 2.262  # Student t, 95 % two-sided, 9 degrees of freedom (10 trials)


def _trial(args):
    part_name, mode, seed, lam = args
    from fixverify import load_part, plan

    part = load_part(os.path.join(ROOT, "scenes", f"{part_name}.stl"))
    p = plan(part, mode=mode, lam=lam, seed=seed)
    dense = np.full(p.search.visits, np.nan)
    for v, q in zip(p.trace_visit, p.trace_quality):
        dense[v - 1:] = q
    return {
        "part": part_name, "mode": mode, "seed": seed, "q": p.quality,
        "q10": p.search.quality_at_10pct, "changes": p.search.changes,
        "v90": p.search.visits_to_90pct, "seconds": p.search.seconds, "trace": dense,
        "triangles": part.triangle_count,
    }


def _ci(x):
    x = np.asarray(x, float)
    half = T975_DF9 * x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else float("nan")
    return x.mean(), half


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--parts", nargs="+", default=["cube", "sausage"], choices=list(PAPER))
    ap.add_argument("--modes", nargs="+", default=["paper", "refined"])
    ap.add_argument("--lam", type=float, default=100.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "paper"))
    ap.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    jobs = [(p, m, s, a.lam) for p in a.parts for m in a.modes for s in range(a.trials)]
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        results = list(ex.map(_trial, jobs))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [f"lam = {a.lam:g}, {a.trials} trials, all triangles visited; mean +/- 95 % CI",
             f"{'part':8s} {'mode':8s} {'final Q':>16s} {'min Q':>6s} {'Q at 10 %':>16s} | best trial: "
             f"{'Q':>6s} {'changes':>7s} {'v90':>6s}  {'s/trial':>7s}"]
    for part in a.parts:
        pq, pq10, pbest = PAPER[part]["q"], PAPER[part]["q10"], PAPER[part]["best"]
        lines.append(f"{part:8s} {'(paper)':8s} {pq[0]:8.3f} +/- {pq[1]:.3f} {'':6s} {pq10[0]:8.3f} +/- "
                     f"{pq10[1]:.3f} | {pbest[0]:17.3f} {pbest[1]:7d} {pbest[2]:6d}  "
                     f"({PAPER[part]['tri']} triangles)")
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for mode in a.modes:
            rs = [r for r in results if r["part"] == part and r["mode"] == mode]
            m, h = _ci([r["q"] for r in rs])
            m10, h10 = _ci([r["q10"] for r in rs])
            best = max(rs, key=lambda r: r["q"])
            secs = np.mean([r["seconds"] for r in rs])
            qmin = min(r["q"] for r in rs)
            lines.append(f"{part:8s} {mode:8s} {m:8.3f} +/- {h:.3f} {qmin:6.3f} {m10:8.3f} +/- {h10:.3f} | "
                         f"{best['q']:17.3f} {best['changes']:7d} {best['v90']:6d}  {secs:7.2f}"
                         f"  ({rs[0]['triangles']} triangles)")
            traces = np.array([r["trace"] for r in rs])
            n = traces.shape[1]
            with open(os.path.join(a.out, f"{part}_{mode}.csv"), "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["visit"] + [f"seed{r['seed']}" for r in rs])
                for v in range(6, n):
                    w.writerow([v + 1] + [f"{q:.6g}" for q in traces[:, v]])
            style = "-" if mode == "paper" else "--"
            for tr in traces:
                x = np.arange(1, n + 1)
                axes[0].plot(x, tr, style, lw=0.8, color="C0" if mode == "paper" else "C3")
                k = max(7, n // 10)
                axes[1].plot(x[:k], tr[:k], style, lw=0.8, color="C0" if mode == "paper" else "C3")
        for ax, title in zip(axes, ("all visits", "first 10 % of visits")):
            ax.set_xlabel("visited triangles")
            ax.set_ylabel("Q")
            ax.set_title(f"{part}: {title} (blue paper mode, red dashed refined)")
            ax.set_ylim(0, 1.15 * max(r["q"] for r in results if r["part"] == part))
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, f"{part}_q_evolution.png"), dpi=110)
        plt.close(fig)
    text = "\n".join(lines)
    print(text)
    with open(os.path.join(a.out, "table.txt"), "w") as fh:
        fh.write(text + "\n")
    print(f"curves and CSV in {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
