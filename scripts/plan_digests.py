"""Exact digests of plans over many option sets: the net under a refactor of the planner.

    python scripts/plan_digests.py before.json     # on the old code
    python scripts/plan_digests.py after.json      # on the new code
    python scripts/plan_digests.py --diff before.json after.json

A digest hashes every field of the plan bit for bit (contacts, Q, Q_capped, the search's
statistics, the trace, the pins and objective records, the mesh record), so two equal
digests are the same plan (the mesh paths, relative to the repository, are part of it).
``--ignore-pins KEY...`` leaves new keys of the pins record out of the digest.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import warnings

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

S, C = "fixverify/scenes/", "tests/data/corpus/"
CASES = [
    (S + "cube.stl", {}), (S + "cube.stl", {"seed": 3}), (S + "cube.stl", {"mode": "paper"}),
    (S + "cube.stl", {"mode": "paper", "accept": "strict", "sampling": "literal",
                      "max_visits": 3000}),
    (S + "cube.stl", {"sequence": "random", "seed": 2}),
    (S + "cube.stl", {"pin_radius": 0, "kicks": 5}), (S + "cube.stl", {"patience": 500, "kicks": 3}),
    (S + "cube.stl", {"target_q": 0.1}), (S + "cube.stl", {"lam": 100.0, "kicks": 10}),
    (S + "cube.stl", {"contacts": 9, "kicks": 5}),
    (S + "cube.stl", {"objective": "accuracy", "kicks": 5}),
    (S + "cube.stl", {"objective": "bounded", "max_displacement": 5, "kicks": 5}),
    (S + "block.stl", {}), (S + "bracket.stl", {}), (S + "sausage.stl", {}),
    (S + "cube.stl", {"forbid": [{"normal": [0, 0, 1], "angle": 10}], "kicks": 5}),
    (C + "plate_holes.step", {}), (C + "plate_holes.step", {"contacts": 9}),
    (C + "shaft.step", {}), (C + "shaft.stl", {}), (C + "block_inch.step", {}), (C + "tray.stl", {}),
    (C + "engraved.step", {"objective": "bounded", "max_displacement": 5}),
]


def digest(p, ignore=()) -> str:
    h = hashlib.sha256()
    for c in p.contacts:  # a face contact as before contacts could be a pin in a hole's
        h.update(repr(c).replace(", hole=None", "").encode())
    h.update(repr((p.quality, p.quality_capped, p.form_closure, p.lam, p.rho)).encode())
    s = p.search
    h.update(repr((s.mode, s.seed, s.visits, s.changes, s.visits_to_90pct, s.quality_at_10pct,
                   s.stop, s.accept, s.sequence, s.sampling, s.refine_passes, s.refine_changes,
                   s.quality_after_sweep, s.kicks, s.kicks_kept)).encode())
    h.update(p.trace_visit.tobytes())
    h.update(p.trace_quality.tobytes())
    h.update(repr(sorted(((k, v) for k, v in p.pins.items() if k not in ignore), key=str)).encode())
    h.update(repr(sorted(p.objective.items(), key=str)).encode())
    h.update(repr(sorted(p.mesh.items(), key=str)).encode())
    return h.hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("out", nargs="?")
    ap.add_argument("--diff", nargs=2, metavar=("A", "B"))
    ap.add_argument("--ignore-pins", nargs="*", default=[])
    a = ap.parse_args(argv)
    if a.diff:
        x, y = (json.load(open(p)) for p in a.diff)
        changed = [k for k in x if x[k] != y.get(k)]
        for k in changed:
            print(f"differs: {k}: {x[k]} -> {y.get(k)}")
        print(f"{len(x) - len(changed)} of {len(x)} identical")
        return 1 if changed else 0
    warnings.simplefilter("ignore")
    os.chdir(ROOT)  # the mesh paths, relative, are part of the digest
    from fixverify import plan

    out = {}
    for path, kw in CASES:
        key = path + " " + json.dumps(kw, sort_keys=True)
        try:
            p = plan(path, **kw)
            out[key] = [digest(p, a.ignore_pins), p.quality]
        except Exception as exc:  # noqa: BLE001 - an error is a result too
            out[key] = ["error", f"{type(exc).__name__}: {exc}"]
        print(key, out[key], flush=True)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
