"""How often the simulation agrees with theory: random point-contact fixtures, labelled by an
exact LP, verified in MuJoCo with the analytic gate off and on.

    python scripts/validate_verifier.py                    # 2,000 fixtures on 12 parts (~1 h on 2 cores)
    python scripts/validate_verifier.py --fixtures 240     # a quicker sample
    python scripts/validate_verifier.py --no-page          # print only

For each part (bundled, corpus, thin plates, curved parts) fixtures of 7 to 9 point contacts
are drawn (seeded): triangles by area among those whose contact point lies at least 2 % of
the size from every sharp edge (dihedral above 20 deg), a uniform point on each. Each is
labelled by an LP written here, apart from the planner's Q code: the contact wrenches
w_i = (n_i, (p_i - c) x n_i / rho) are form closure when they span R^6 and some strictly
positive combination of them is zero (max t: sum l_i w_i = 0, l_i >= t, sum l_i = 1; closure
when t > 0, scipy's HiGHS). Draws are kept until about half of each part's fixtures are
closures. Each fixture is verified once with ``simulate_always``: the rigid trials run
whatever the analytic checks say (the simulation's own answer: every trial held, or not),
and the verdict still counts every check (the full verdict a user gets).

Writes docs/validation.md (tables, the disagreements with their causes) and its plots in
docs/validation/, and docs/validation/fixtures.csv (one row a fixture). The test suite runs a
small sample of it (tests/sim/test_validation.py).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, ROOT)

#: (path, units, kind): kind for the tables (convex / non-convex / thin plate / curved)
PARTS = [
    ("fixverify/scenes/cube.stl", None, "convex"),
    ("fixverify/scenes/sausage.stl", None, "curved"),
    ("fixverify/scenes/bracket.stl", None, "non-convex"),
    ("tests/data/corpus/block_bores.step", None, "non-convex"),
    ("tests/data/corpus/housing.step", None, "non-convex"),
    ("tests/data/corpus/tray.step", None, "non-convex"),
    ("tests/data/corpus/calib_cube.step", None, "non-convex"),
    ("tests/data/corpus/ring_bracket.step", None, "curved"),
    ("tests/data/corpus/hat_bracket.step", None, "non-convex"),
    ("tests/data/corpus/thin_key_inch.step", None, "thin plate"),
    ("tests/data/corpus/plate_holes.step", None, "thin plate"),
    ("tests/data/corpus/engraved.step", None, "non-convex"),
]
EDGE_DEG = 20.0  # a sharp edge: adjacent normals differ by more than this
EDGE_CLEAR = 0.02  # contacts at least this fraction of the size from a sharp edge
Q_BINS = ((-np.inf, 1e-3, "Q < 1e-3"), (1e-3, 1e-2, "1e-3 <= Q < 1e-2"), (1e-2, np.inf, "Q >= 1e-2"))


def lp_form_closure(points, normals, center, rho) -> tuple[bool, float]:
    """(closure, t*): the exact LP label of the module doc, independent of fixverify's Q."""
    from scipy.optimize import linprog

    p, n = np.asarray(points, float), np.asarray(normals, float)
    w = np.hstack([n, np.cross(p - center, n) / rho])  # (k, 6)
    k = len(w)
    if np.linalg.matrix_rank(w, tol=1e-9 * np.abs(w).max()) < 6:
        return False, 0.0
    # variables (l_1..l_k, t); maximise t
    c = np.zeros(k + 1)
    c[-1] = -1.0
    a_eq = np.zeros((7, k + 1))
    a_eq[:6, :k] = w.T
    a_eq[6, :k] = 1.0
    b_eq = np.zeros(7)
    b_eq[6] = 1.0
    a_ub = np.hstack([-np.eye(k), np.ones((k, 1))])  # t - l_i <= 0
    r = linprog(c, A_ub=a_ub, b_ub=np.zeros(k), A_eq=a_eq, b_eq=b_eq,
                bounds=[(0, None)] * k + [(None, None)], method="highs")
    t = float(-r.fun) if r.status == 0 else 0.0
    return t > 1e-9, t


def eligible(part) -> np.ndarray:
    """(f,) bool: triangles whose barycentre lies EDGE_CLEAR L from every sharp edge."""
    import trimesh
    from scipy.spatial import cKDTree

    m = trimesh.Trimesh(part.vertices, part.faces, process=False)
    sharp = m.face_adjacency_angles > np.radians(EDGE_DEG)
    seg = m.vertices[m.face_adjacency_edges[sharp]]  # (e, 2, 3)
    if len(seg) == 0:
        return np.ones(len(part.faces), bool)
    step = 0.25 * EDGE_CLEAR * part.size
    pts = []
    for a, b in seg:
        m = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, m)[:, None] * (b - a))
    d, _ = cKDTree(np.concatenate(pts)).query(part.centroids)
    return d >= EDGE_CLEAR * part.size


def draw_fixtures(part, count: int, seed: int):
    """``count`` (points, normals, triangles, label, t) draws, about half of them closures."""
    rng = np.random.default_rng(seed)
    ok = np.flatnonzero(eligible(part))
    w = part.areas[ok] / part.areas[ok].sum()
    want = {True: count // 2, False: count - count // 2}
    out = []
    for _ in range(200 * count):
        if not any(want.values()):
            break
        k = int(rng.integers(7, 10))
        tri = rng.choice(ok, size=k, replace=False, p=w)
        r1, r2 = rng.random(k), rng.random(k)
        s = np.sqrt(r1)
        bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
        pts = np.einsum("ki,kij->kj", bary, part.vertices[part.faces[tri]])
        nrm = part.normals[tri]
        label, t = lp_form_closure(pts, nrm, part.center_mass, part.rho)
        if want[label] > 0:
            want[label] -= 1
            out.append((pts, nrm, tri, label, t))
    return out


def _fixture(part, pts, nrm, tri):
    from fixverify.planning.fixture import Fixture

    k = len(tri)
    mesh = dict(part.source)
    return Fixture(mesh=mesh, names=tuple(f"c{i + 1}" for i in range(k)), roles=(None,) * k,
                   points=pts, normals=nrm, triangles=np.asarray(tri), pin_radii=np.zeros(k),
                   offsets=np.zeros(k), normal_errors_deg=(None,) * k, lam=1.0 / part.rho,
                   lam_option="auto", reference_point=tuple(map(float, part.center_mass)),
                   part=part)


class _Late(Exception):
    """A verification ran past --timeout."""


def _verify_within(limit: float, *args, **kw):
    """verify(), or _Late after ``limit`` seconds (a timer signal: MuJoCo steps return to
    Python between steps, so the alarm lands there)."""
    import signal

    from fixverify import verify

    def late(signum, frame):
        raise _Late()

    old = signal.signal(signal.SIGALRM, late)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        return verify(*args, **kw)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_part(job) -> list[dict]:
    """Draw and verify one part's fixtures (a worker process). A verification that runs
    past the timeout is a row of its own (verdict TIMEOUT): the verifier has no time
    budget, and some low-Q fixtures take minutes (tiny Q: stiffened contacts, small steps)."""
    path, units, kind, count, seed, trials, limit, *rest = job
    coacd = rest[0] if rest else None  # CoacdOptions: the default decomposition when None
    warnings.simplefilter("ignore")
    from fixverify import load_part

    part = load_part(os.path.join(ROOT, path), units=units)
    rows = []
    for i, (pts, nrm, tri, label, t) in enumerate(draw_fixtures(part, count, seed)):
        t0 = time.perf_counter()
        row = {"part": os.path.basename(path), "kind": kind, "index": i, "contacts": len(tri),
               "lp_closure": label, "lp_t": t, "quality": float("nan"),
               "quality_capped": float("nan"), "sim_held": False, "sim_ran": False,
               "verdict": "TIMEOUT", "reason": f"over {limit:g} s", "threshold_hold": None,
               "threshold_slip": None, "failed": "", "placement": ""}
        try:
            r = _verify_within(limit, _fixture(part, pts, nrm, tri), part=part, trials=trials,
                               seed=i, simulate_always=True, coacd=coacd)
        except _Late:
            rows.append({**row, "seconds": time.perf_counter() - t0})
            continue
        rigid, thr, closure = r.check("rigid"), r.check("threshold"), r.check("closure")
        row.update(
            quality=closure.data["quality"], quality_capped=closure.data["quality_capped"],
            sim_ran=rigid.status != "skip",
            sim_held=rigid.status != "skip" and rigid.data["held"] == rigid.data["trials"],
            verdict=r.verdict.name, reason=r.reason.name,
            failed=" ".join(c.name for c in r.checks if c.status == "fail"),
            placement=r.check("placement").line)
        if thr.status != "skip":
            row.update(threshold_hold=thr.trials[0].held, threshold_slip=not thr.trials[1].held)
        rows.append({**row, "seconds": time.perf_counter() - t0})
    return rows


def _bin(q: float) -> str:
    return next(name for lo, hi, name in Q_BINS if lo <= q < hi)


def tables(rows: list[dict]) -> str:
    """The page's tables as markdown (verifications past the timeout counted apart)."""
    late = [r for r in rows if r["verdict"] == "TIMEOUT"]
    rows = [r for r in rows if r["verdict"] != "TIMEOUT"]
    out = []
    out.append("| Q bin | theory closure, sim held | closure, sim moved | non-closure, sim "
               "held (false PASS risk) | non-closure, sim moved |")
    out.append("|---|---|---|---|---|")
    for _, _, name in Q_BINS:
        rs = [r for r in rows if _bin(r["quality"] if r["lp_closure"] else -1.0) == name]
        cc = sum(r["lp_closure"] and r["sim_held"] for r in rs)
        cm = sum(r["lp_closure"] and not r["sim_held"] for r in rs)
        nh = sum((not r["lp_closure"]) and r["sim_held"] for r in rs)
        nm = sum((not r["lp_closure"]) and not r["sim_held"] for r in rs)
        out.append(f"| {name} | {cc} | {cm} | {nh} | {nm} |")
    out.append("")
    out.append("Non-closures are counted in the first bin (their Q is 0).")
    out.append("")
    out.append("| part | kind | fixtures | LP closures | full verdict PASS (closures, Q >= 0.01) "
               "| verdict PASS on a non-closure | inconclusive | s a verification |")
    out.append("|---|---|---|---|---|---|---|---|")
    for name in sorted({r["part"] for r in rows}):
        rs = [r for r in rows if r["part"] == name]
        good = [r for r in rs if r["lp_closure"] and r["quality"] >= 1e-2]
        out.append(
            f"| {name} | {rs[0]['kind']} | {len(rs)} | {sum(r['lp_closure'] for r in rs)} | "
            f"{sum(r['verdict'] == 'PASS' for r in good)}/{len(good)} | "
            f"{sum(r['verdict'] == 'PASS' and not r['lp_closure'] for r in rs)} | "
            f"{sum(r['verdict'] == 'INCONCLUSIVE' for r in rs)} | "
            f"{np.median([r['seconds'] for r in rs]):.2f} |")
    good = [r for r in rows if r["lp_closure"] and r["quality"] >= 1e-2]
    thr = [r for r in rows if r["threshold_hold"] is not None]
    out.append("")
    out.append(f"Full verdict PASS on {sum(r['verdict'] == 'PASS' for r in good)} of {len(good)} "
               f"closures with Q >= 0.01; false PASS (a non-closure the verdict passes): "
               f"{sum(r['verdict'] == 'PASS' and not r['lp_closure'] for r in rows)}; "
               f"non-closures the trials held with the gate off: "
               f"{sum(r['sim_held'] and not r['lp_closure'] for r in rows)}.")
    out.append(f"Verifications past the timeout (not in the tables above): {len(late)} "
               f"({sum(r['lp_closure'] for r in late)} of them LP closures"
               + (", on " + ", ".join(sorted({r['part'] for r in late})) if late else "") + ").")
    out.append(f"Threshold (capped pins, along the weakest capped direction): held at 0.95 "
               f"Q_capped F and slipped at 1.05 in {sum(r['threshold_hold'] and r['threshold_slip'] for r in thr)} "
               f"of {len(thr)} fixtures whose threshold ran: the slip force lies in (0.95, 1.05] "
               "Q_capped F for those.")
    return "\n".join(out)


def disagreements(rows: list[dict]) -> str:
    bad = [r for r in rows if r["verdict"] == "TIMEOUT" or r["lp_closure"] != r["sim_held"] or (
        r["lp_closure"] and r["quality"] >= 1e-2 and r["verdict"] != "PASS")]
    if not bad:
        return "None."
    lines = ["| part | fixture | LP | Q | trials (gate off) | verdict | reason | checks failed "
             "| cause | MuJoCo's contacts |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in bad:
        lines.append(f"| {r['part']} | {r['index']} | {'closure' if r['lp_closure'] else 'not'} | "
                     f"{r['quality']:.3g} | {'held' if r['sim_held'] else 'moved'} | "
                     f"{r['verdict']} | {r['reason']} | {r['failed']} | {cause(r)} | "
                     f"{r['placement']} |")
    return "\n".join(lines)


def cause(r: dict) -> str:
    """What the row's own numbers say of a disagreement (no more)."""
    if r["verdict"] == "TIMEOUT":
        return "past the time limit: no verdict to compare"
    if not r["lp_closure"]:
        return "soft contacts held a set the LP calls open (the analytic gate catches it)"
    if r["verdict"] == "INCONCLUSIVE":
        return "the collision model departs where a pin stands"
    if "placement" in r["failed"]:
        return "MuJoCo's contacts are not form closure (Q_sim), though the LP's are"
    if r["quality"] < 1e-2:
        return f"Q below 0.01 ({r['failed']} failed): not investigated"
    return f"{r['failed']} failed at Q >= 0.01"


def plots(rows: list[dict], folder: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    secs = [r["seconds"] for r in rows]
    rows = [r for r in rows if r["verdict"] != "TIMEOUT"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    q = np.array([r["quality"] for r in rows if r["lp_closure"]])
    held = np.array([r["sim_held"] for r in rows if r["lp_closure"]])
    bins = np.logspace(-5, 0, 26)
    ax[0].hist([np.clip(q[held], 1e-5, 1), np.clip(q[~held], 1e-5, 1)], bins=bins, stacked=True,
               label=["trials held", "trials moved"])
    ax[0].set_xscale("log")
    ax[0].set_xlabel("Q of the closure (exact)")
    ax[0].set_ylabel("fixtures")
    ax[0].set_title("LP closures: what the simulation did")
    ax[0].legend()
    ax[1].hist(secs, bins=30)
    ax[1].set_yscale("log")
    ax[1].set_xlabel("seconds a verification")
    ax[1].set_title(f"time per verification (median {np.median(secs):.2f} s)")
    fig.tight_layout()
    path = os.path.join(folder, "validation.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]


def page(rows: list[dict], command: str, seconds: float, images) -> str:
    from perf import machine

    m = machine()
    n_parts = len({r["part"] for r in rows})
    text = [
        "# Validation: the verifier against theory", "",
        f"Written by `{command}` ({len(rows)} fixtures on {n_parts} parts, {seconds / 60:.1f} "
        f"min on {m['cores']} cores, fixverify {m.get('commit') or '?'}). The method is in the "
        "script's docstring: random point-contact fixtures of 7-9 contacts at least 2 % of the "
        "size from sharp edges, labelled by an exact LP written apart from fixverify's Q code, "
        "verified once with `simulate_always` (the rigid trials run whatever the analytic "
        "checks say; the verdict counts every check).", "",
        "## Theory against simulation", "", tables(rows), "",
        "## Disagreements", "",
        "Every fixture where the trials (gate off) disagree with the LP, or a closure with "
        "Q >= 0.01 whose full verdict is not PASS:", "", disagreements(rows), "",
        "## Plots", ""]
    for p in images:
        text.append(f"![{os.path.basename(p)}](validation/{os.path.basename(p)})")
    return "\n".join(text) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--fixtures", type=int, default=2000, help="in all, split over the parts")
    ap.add_argument("--trials", type=int, default=12, help="random trials per mode (verify's default)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--parts", type=int, default=len(PARTS), help="the first N parts only")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="seconds a verification may take before it counts as TIMEOUT")
    ap.add_argument("--no-page", action="store_true", help="write nothing under docs/")
    a = ap.parse_args(argv)
    parts = PARTS[:a.parts]
    per = max(2, a.fixtures // len(parts))
    jobs = [(p, u, kind, per, a.seed + 1000 * i, a.trials, a.timeout)
            for i, (p, u, kind) in enumerate(parts)]
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for got in ex.map(run_part, jobs):
            rows += got
            print(f"{got[0]['part'] if got else '?'}: {len(got)} fixtures, "
                  f"{sum(r['lp_closure'] for r in got)} closures", flush=True)
    seconds = time.perf_counter() - t0
    print(tables(rows))
    print(disagreements(rows))
    if not a.no_page:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from fixverify.atomic import write_atomic

        folder = os.path.join(ROOT, "docs", "validation")
        os.makedirs(folder, exist_ok=True)
        images = plots(rows, folder)
        with open(os.path.join(folder, "fixtures.csv.tmp"), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        os.replace(os.path.join(folder, "fixtures.csv.tmp"), os.path.join(folder, "fixtures.csv"))
        command = "python scripts/validate_verifier.py" + (
            f" --fixtures {a.fixtures}" if a.fixtures != 2000 else "") + (
            f" --trials {a.trials}" if a.trials != 12 else "") + (
            f" --timeout {a.timeout:g}" if a.timeout != 600.0 else "")
        write_atomic(os.path.join(ROOT, "docs", "validation.md"), page(rows, command, seconds, images))
        print("wrote docs/validation.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
