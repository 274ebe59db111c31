"""Locating accuracy on the bundled and corpus parts: MuJoCo against G^-1 dh, and the
planner's objectives traded against each other.

    python scripts/accuracy_run.py              # proof: bundled parts + six corpus parts
    python scripts/accuracy_run.py --tradeoff   # Q and worst displacement per objective

Proof: each part's default plan (and the block's fixture file) verified with
``prove_accuracy``: each locator displaced by +-1e-3 L and 4 random combinations, the
settled pose compared with G^-1 dh (worst disagreement over the hull vertices), and the
swapped-G control. Trade-off: plans with ``objective`` quality, accuracy and bounded (bound
half-way between the first two's worst displacements), their Q and worst displacement per
unit of locator error.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

BUNDLED = [("fixverify/scenes/cube.stl", None), ("fixverify/scenes/sausage.stl", None), ("fixverify/scenes/bracket.stl", None)]
CORPUS = [(f"tests/data/corpus/{n}", None) for n in ("block_bores.step", "housing.step", "tray.step",
                                                    "engraved.step", "calib_cube.step",
                                                    "ring_bracket.step")]


def proof() -> list:
    from fixverify import load_part, plan, verify

    print(f"{'part':32s} {'contacts':>8s} {'worst':>7s} {'RMS':>6s} {'sim error':>9s} "
          f"{'control':>8s} {'verdict':8s} {'s':>5s}")
    targets = [(p, u) for p, u in BUNDLED + CORPUS] + [("fixverify/scenes/block_fixture.toml", None)]
    rows = []
    for path, units in targets:
        t = time.perf_counter()
        full = os.path.join(ROOT, path)
        if path.endswith(".toml"):
            r = verify(full, trials=2, prove_accuracy=True)
        else:
            part = load_part(full, units=units)
            r = verify(plan(part), part=part, trials=2, prove_accuracy=True)
        a = r.accuracy
        sim = a.get("simulation") or {}
        print(f"{path:32s} {len(r.contacts['names']):8d} {a['worst_displacement_per_unit']:7.3g} "
              f"{a['rms_displacement_per_unit']:6.3g} {100 * sim.get('worst_error', float('nan')):8.2g}% "
              f"{'caught' if sim.get('control_caught') else 'MISSED':>8s} {r.verdict.name:8s} "
              f"{time.perf_counter() - t:5.1f}", flush=True)
        rows.append([path, len(r.contacts["names"]), round(a["worst_displacement_per_unit"], 4),
                     round(a["rms_displacement_per_unit"], 4),
                     f"{100 * sim.get('worst_error', float('nan')):.2g} %",
                     "caught" if sim.get("control_caught") else "MISSED", r.verdict.name,
                     round(time.perf_counter() - t, 1)])
    return rows


PROOF_COLUMNS = ["part", "contacts", "worst displacement / unit error", "RMS", "MuJoCo vs G^-1 dh",
                 "swapped-G control", "verdict", "s"]
TRADEOFF_COLUMNS = ["part", "objective", "bound", "Q", "worst displacement / unit error", "s"]


def tradeoff() -> list:
    from fixverify import load_part, plan

    print(f"{'part':32s} {'objective':10s} {'bound':>6s} {'Q':>8s} {'worst':>7s} {'s':>5s}")
    rows = []
    for path, units in BUNDLED[2:] + CORPUS:
        part = load_part(os.path.join(ROOT, path), units=units)
        worst = {}
        for objective in ("quality", "accuracy", "bounded"):
            bound = None
            if objective == "bounded":
                bound = round(0.5 * (worst["quality"] + worst["accuracy"]), 2)
            t = time.perf_counter()
            p = plan(part, objective=objective, max_displacement=bound)
            if objective == "quality":
                p2 = plan(part, objective="accuracy")  # its 'before' is the Q plan's figure
                worst["quality"] = p2.objective["worst_displacement_per_unit_before"]
                w = worst["quality"]
            else:
                w = p.objective["worst_displacement_per_unit"]
                worst[objective] = w
            print(f"{path:32s} {objective:10s} {'-' if bound is None else format(bound, '6.2f'):>6s} "
                  f"{p.quality:8.4f} {w:7.3f} {time.perf_counter() - t:5.1f}", flush=True)
            rows.append([path, objective, bound, round(p.quality, 4), round(w, 3),
                         round(time.perf_counter() - t, 1)])
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--tradeoff", action="store_true")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    rows = tradeoff() if a.tradeoff else proof()
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record(
            "accuracy_tradeoff" if a.tradeoff else "accuracy",
            "python scripts/accuracy_run.py" + (" --tradeoff" if a.tradeoff else ""),
            TRADEOFF_COLUMNS if a.tradeoff else PROOF_COLUMNS, rows,
            "Worst and RMS displacement of the part per unit of locator error (G^-1 dh); the "
            "proof displaces each locator by +-1e-3 L in MuJoCo." if not a.tradeoff else
            "The bounded objective's bound is half-way between the other two's worst.")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
