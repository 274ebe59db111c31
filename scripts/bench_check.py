"""The gate serial against a Dask LocalCluster of 2 workers, on 22 parts.

    python scripts/bench_check.py            # warm decomposition cache (the usual CI case)
    python scripts/bench_check.py --cold     # a fresh FIXVERIFY_CACHE for every run
    python scripts/bench_check.py --small    # 8 parts: the bundled three, five corpus STEP

Each run is the command line a CI job would run, timed as a whole process (imports, the
cluster's start-up and shutdown included): `fixverify check B -j 1` against
`fixverify check B --scheduler local -j 2`. The parts: the three bundled ones and every
corpus file but the assembly (STEP and STL; the plate and the shaft FAIL verification, as
they must), all verified (verify = true), a baseline written to a temporary folder. Both
runs must print the same table (and exit alike).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
CORPUS = ("block_bores", "bracket_boss", "calib_cube", "engraved", "housing", "plate_holes",
          "ring_bracket", "shaft", "tray", "block_inch")
PARTS = ["fixverify/scenes/cube.stl", "fixverify/scenes/sausage.stl", "fixverify/scenes/bracket.stl"] + [
    f"tests/data/corpus/{n}.{ext}" for n in CORPUS for ext in ("step", "stl")]
SMALL = PARTS[:3] + [f"tests/data/corpus/{n}.step"
                     for n in ("block_bores", "housing", "tray", "engraved", "calib_cube")]


def _baseline(folder: str, parts) -> str:
    sys.path.insert(0, ROOT)
    from fixverify.gate.check import BaselinePart, check_part  # noqa: F401 - warms imports

    lines = ["[defaults]", "tolerance = 1.0", "verify = true"]
    for p in parts:
        name = os.path.basename(p)
        lines += ["", "[[part]]", f'name = "{name}"', f'mesh = "{os.path.join(ROOT, p)}"',
                  "quality = 0.0"]
        if "corpus" in p and p.endswith(".stl"):  # CAD STL: mm, the inch block in inches
            lines += ["[part.plan]", f'units = "{"in" if "inch" in p else "mm"}"']
    path = os.path.join(folder, "baseline.toml")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path


def _run(args, env) -> tuple[float, str]:
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "fixverify.cli", "check", *args, "-q"], env=env,
                       capture_output=True, text=True, cwd=ROOT)
    if r.returncode not in (0, 1):  # 1: a part FAILs verification, as some must
        raise SystemExit(f"fixverify check failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return time.perf_counter() - t, r.stdout + f"exit {r.returncode}\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cold", action="store_true")
    ap.add_argument("--small", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each, alternating; medians")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    parts = SMALL if a.small else PARTS
    folder = tempfile.mkdtemp(prefix="fixverify-bench-check-")
    baseline = _baseline(folder, parts)
    env = dict(os.environ)
    modes = (("serial -j 1", [baseline, "-j", "1"]),
             ("--scheduler local -j 2", [baseline, "--scheduler", "local", "-j", "2"]))
    if not a.cold:
        _run([baseline, "-j", "2"], env)  # warm the cache (and numba's) first
    times = {label: [] for label, _ in modes}
    outs = {}
    for _ in range(a.repeat):  # alternate, so a noisy neighbour hits both alike
        for label, args in modes:
            if a.cold:
                env["FIXVERIFY_CACHE"] = tempfile.mkdtemp(prefix="fixverify-cold-")
            t, out = _run(args, env)
            times[label].append(t)
            outs.setdefault(label, out)
            if out != outs[label]:
                raise SystemExit(f"{label}: the table changed between runs")
    med = {k: statistics.median(v) for k, v in times.items()}
    for label, v in times.items():
        print(f"{label:24s} median {med[label]:6.1f} s  ({', '.join(f'{x:.1f}' for x in v)})")
    ts, tc = med.values()
    same = len(set(outs.values())) == 1
    cache = "cold" if a.cold else "warm"
    print(f"speed-up {ts / tc:.2f}x on {len(parts)} parts ({cache} cache); "
          f"tables {'identical' if same else 'DIFFER'}")
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        flags = (" --cold" if a.cold else "") + (" --small" if a.small else "") + \
            (f" --repeat {a.repeat}" if a.repeat != 3 else "")
        rows = [[f"fixverify check {label}", round(med[label], 1),
                 ", ".join(f"{x:.1f}" for x in v)] for label, v in times.items()]
        rows.append(["speed-up", f"{ts / tc:.2f}x", f"tables {'identical' if same else 'DIFFER'}"])
        path = write_record("gate" + flags.replace(" --", "_").replace(" ", "_"),
                            "python scripts/bench_check.py" + flags,
                            ["run", "median s", "runs"], rows,
                            f"{len(parts)} parts, every one verified, {cache} decomposition cache; "
                            "whole processes (imports, cluster start-up and shutdown included).")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
