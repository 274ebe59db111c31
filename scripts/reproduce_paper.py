"""Reproduce the paper's experiment: cube and sausage, lam = 100, every triangle visited.

    python scripts/reproduce_paper.py                 # the table, curves and Fig. 2 (~5 min)
    python scripts/reproduce_paper.py --trials 3 --parts cube --no-figure

Prints the paper's table (final Q mean +/- 95 % CI, Q after 10 % of the visits; best
trial: Q, changes, visits to 90 % of Q) beside the paper's own numbers, for the paper mode
with each sampling order (``literal``: V first, as the text's Steps 3-4 read; ``farthest``:
U first, ties by V; ``fps``: U only) and for the refined mode. The cube rows use 30 trials
(``--cube-trials``), the sausage rows 10 (``--trials``), as the paper. Saves the
Q-evolution curves (the paper's Fig. 6 and 8) as PNG and CSV, and draws the paper's Fig. 2
(the covering of the cube after 4, 5, 10, 50, 150 and 500 samples) for the literal and the
farthest order as docs/sampling_cover.png. Trials run over the machine's cores.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy import stats

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

PAPER = {
    "cube": {"q": (0.282, 0.020), "q10": (0.252, 0.021), "best": (0.322, 251, 8041), "tri": 21312},
    "sausage": {"q": (0.222, 0.012), "q10": (0.195, 0.018), "best": (0.251, 69, 1923), "tri": 18880},
}
#: (mode, sampling order) rows of the table
ROWS = (("paper", "literal"), ("paper", "farthest"), ("paper", "fps"), ("refined", "farthest"),
        ("refined", "fps"))
COVER_COUNTS = (4, 5, 10, 50, 150, 500)


def _trial(args):
    part_name, mode, order, seed, lam = args
    from fixverify import load_part, plan

    part = load_part(os.path.join(ROOT, "fixverify", "scenes", f"{part_name}.stl"))
    p = plan(part, mode=mode, lam=lam, seed=seed, sampling=order)
    dense = np.full(p.search.visits, np.nan)
    for v, q in zip(p.trace_visit, p.trace_quality):
        dense[v - 1:] = q
    return {
        "part": part_name, "mode": mode, "order": order, "seed": seed, "q": p.quality,
        "q10": p.search.quality_at_10pct, "changes": p.search.changes,
        "v90": p.search.visits_to_90pct, "seconds": p.search.seconds, "trace": dense,
        "triangles": part.triangle_count,
    }


def _ci(x):
    """Mean and the half-width of its two-sided 95 % Student-t interval."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return float(x.mean()), float("nan")
    t = stats.t.ppf(0.975, len(x) - 1)
    return float(x.mean()), float(t * x.std(ddof=1) / np.sqrt(len(x)))


def draw_cover(path: str) -> None:
    """The paper's Fig. 2 for both orders: sampled triangles red, the rest grey by V."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from fixverify import load_part
    from fixverify.geometry.sampling import SurfaceSampler

    part = load_part(os.path.join(ROOT, "fixverify", "scenes", "cube.stl"))
    view = np.array([1.0, -1.3, 0.9])
    view /= np.linalg.norm(view)
    front = (-part.normals) @ view > 0  # faces towards the camera: no sorting needed
    tri = part.vertices[part.faces][front]
    orders = ("literal", "farthest")
    fig = plt.figure(figsize=(3 * len(COVER_COUNTS), 3.2 * len(orders)))
    for row, order in enumerate(orders):
        s = SurfaceSampler(part.neighbors, seed=0, order=order)
        taken = 0
        chosen = np.zeros(part.triangle_count, bool)
        for col, count in enumerate(COVER_COUNTS):
            chosen[s.take(count - taken)] = True
            taken = count
            v = s._v.astype(float)
            grey = 0.92 - 0.55 * (v - v.min()) / max(v.max() - v.min(), 1.0)
            colours = np.repeat(grey[:, None], 3, axis=1)
            colours[chosen] = (0.85, 0.1, 0.1)
            ax = fig.add_subplot(len(orders), len(COVER_COUNTS), row * len(COVER_COUNTS) + col + 1,
                                 projection="3d")
            ax.add_collection3d(Poly3DCollection(tri, facecolors=colours[front], linewidths=0))
            dots = part.centroids[chosen & front] + 0.01 * view  # a dot per visible sample
            ax.scatter(*dots.T, s=6, color=(0.85, 0.1, 0.1), depthshade=False)
            for f in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
                f(-0.55, 0.55)
            ax.view_init(elev=float(np.degrees(np.arcsin(view[2]))),
                         azim=float(np.degrees(np.arctan2(view[1], view[0]))))
            ax.set_box_aspect((1, 1, 1))
            ax.set_axis_off()
            ax.set_title(f"{order}: {count} samples", fontsize=10)
    fig.suptitle("Sampling of the cube (the paper's Fig. 2): red = sampled, darker grey = "
                 "higher V", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--trials", type=int, default=10, help="trials per sausage row (default 10)")
    ap.add_argument("--cube-trials", type=int, default=30, help="trials per cube row (default 30)")
    ap.add_argument("--parts", nargs="+", default=["cube", "sausage"], choices=list(PAPER))
    ap.add_argument("--lam", type=float, default=100.0)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "paper"))
    ap.add_argument("--figure", default=os.path.join(ROOT, "docs", "sampling_cover.png"))
    ap.add_argument("--no-figure", action="store_true", help="skip the Fig. 2 drawing")
    ap.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    rows = []
    os.makedirs(a.out, exist_ok=True)
    trials = {"cube": a.cube_trials, "sausage": a.trials}
    jobs = [(p, m, o, s, a.lam) for p in a.parts for m, o in ROWS for s in range(trials[p])]
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        results = list(ex.map(_trial, jobs))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [f"lam = {a.lam:g}, all triangles visited; mean +/- 95 % CI (Student t)",
             f"{'part':8s} {'mode':8s} {'sampling':9s} {'n':>3s} {'final Q':>16s} {'min Q':>6s} "
             f"{'Q at 10 %':>16s} | best trial: {'Q':>6s} {'changes':>7s} {'v90':>6s}  {'s/trial':>7s}"]
    for part in a.parts:
        pq, pq10, pbest = PAPER[part]["q"], PAPER[part]["q10"], PAPER[part]["best"]
        lines.append(f"{part:8s} {'(paper)':8s} {'':9s} {10:3d} {pq[0]:8.3f} +/- {pq[1]:.3f} {'':6s} "
                     f"{pq10[0]:8.3f} +/- {pq10[1]:.3f} | {pbest[0]:17.3f} {pbest[1]:7d} "
                     f"{pbest[2]:6d}  ({PAPER[part]['tri']} triangles)")
        rows.append([part, "(paper)", "", 10, f"{pq[0]:.3f} +/- {pq[1]:.3f}", "",
                     f"{pq10[0]:.3f} +/- {pq10[1]:.3f}", f"{pbest[0]:.3f}", pbest[1], pbest[2], ""])
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for i, (mode, order) in enumerate(ROWS):
            rs = [r for r in results if r["part"] == part and r["mode"] == mode and r["order"] == order]
            m, h = _ci([r["q"] for r in rs])
            m10, h10 = _ci([r["q10"] for r in rs])
            best = max(rs, key=lambda r: r["q"])
            secs = np.mean([r["seconds"] for r in rs])
            qmin = min(r["q"] for r in rs)
            lines.append(f"{part:8s} {mode:8s} {order:9s} {len(rs):3d} {m:8.3f} +/- {h:.3f} {qmin:6.3f} "
                         f"{m10:8.3f} +/- {h10:.3f} | {best['q']:17.3f} {best['changes']:7d} "
                         f"{best['v90'] or 0:6d}  {secs:7.2f}  ({rs[0]['triangles']} triangles)")
            rows.append([part, mode, order, len(rs), f"{m:.3f} +/- {h:.3f}", round(qmin, 3),
                         f"{m10:.3f} +/- {h10:.3f}", f"{best['q']:.3f}", best["changes"],
                         best["v90"] or 0, round(float(secs), 2)])
            traces = np.array([r["trace"] for r in rs])
            n = traces.shape[1]
            with open(os.path.join(a.out, f"{part}_{mode}_{order}.csv"), "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["visit"] + [f"seed{r['seed']}" for r in rs])
                for v in range(6, n):
                    w.writerow([v + 1] + [f"{q:.6g}" for q in traces[:, v]])
            if mode != "paper" or order == "fps":
                continue
            x = np.arange(1, n + 1)
            k = max(7, n // 10)
            for j, tr in enumerate(traces):
                label = f"paper mode, {order}" if j == 0 else None
                axes[0].plot(x, tr, lw=0.6, color=f"C{i}", label=label)
                axes[1].plot(x[:k], tr[:k], lw=0.6, color=f"C{i}")
        for ax, title in zip(axes, ("all visits", "first 10 % of visits")):
            ax.set_xlabel("visited triangles")
            ax.set_ylabel("Q")
            ax.set_title(f"{part}: {title}")
            ax.axhline(PAPER[part]["q"][0], color="k", ls=":", lw=1)
            ax.set_ylim(0, 1.15 * max(r["q"] for r in results if r["part"] == part))
            ax.grid(alpha=0.3)
        axes[0].legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, f"{part}_q_evolution.png"), dpi=110)
        plt.close(fig)
    text = "\n".join(lines)
    print(text)
    with open(os.path.join(a.out, "table.txt"), "w") as fh:
        fh.write(text + "\n")
    print(f"curves and CSV in {a.out}", file=sys.stderr)
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        command = "python scripts/reproduce_paper.py" + "".join(
            f" {flag} {v}" for flag, v, d in (("--trials", a.trials, 10),
                                              ("--cube-trials", a.cube_trials, 30),
                                              ("--lam", a.lam, 100.0)) if v != d)
        if a.parts != ["cube", "sausage"]:
            command += " --parts " + " ".join(a.parts)
        path = write_record("paper", command, ["part", "mode", "sampling", "trials",
                                               "final Q (95 % CI)", "min Q", "Q at 10 % of visits",
                                               "best Q", "best: changes", "best: visits to 90 %",
                                               "s a trial"], rows, lines[0] + ".")
        print(f"wrote {os.path.relpath(path, ROOT)}", file=sys.stderr)
    if not a.no_figure:
        draw_cover(a.figure)
        print(f"Fig. 2 in {a.figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
