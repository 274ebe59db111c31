"""Where the test suite's time goes: each worker's busy time against its span, and the
tests that ran longest, from a per-test timeline of one run.

    python scripts/suite_timeline.py              # runs `python -m pytest -q` with the logger
    python scripts/suite_timeline.py -- -m slow   # extra pytest arguments after --
    python scripts/suite_timeline.py --read DIR   # the timeline of an earlier run

Each pytest process (the controller and every xdist worker) appends one JSON line per test
start and end to DIR/timeline_<pid>.jsonl (a plugin this script writes into DIR). With
`-n 2` the two workers' busy time is the suite's work: when both are busy to the end, the
wall time is the work over two and only less work shortens it (docs/testing.md). The CPU
the run got is printed too: on a shared host the hypervisor can take a quarter of it.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

PLUGIN = '''
import json, os, time

_out = None


def _write(row):
    global _out
    if _out is None:
        _out = open(os.path.join(os.path.dirname(__file__), f"timeline_{os.getpid()}.jsonl"), "a")
    _out.write(json.dumps(row) + "\\n")
    _out.flush()


def pytest_runtest_logstart(nodeid, location):
    _write({"id": nodeid, "start": time.time()})


def pytest_runtest_logfinish(nodeid, location):
    _write({"id": nodeid, "end": time.time()})
'''


def _read(folder: str) -> list[dict]:
    """One entry per process that ran tests itself: {pid, tests, span, busy, durations}."""
    out = []
    for path in sorted(glob.glob(os.path.join(folder, "timeline_*.jsonl"))):
        with open(path) as fh:
            rows = [json.loads(line) for line in fh]
        starts = {r["id"]: r["start"] for r in rows if "start" in r}
        ends = {r["id"]: r["end"] for r in rows if "end" in r}
        done = {k: ends[k] - starts[k] for k in ends if k in starts}
        if not done:
            continue
        out.append({"pid": path.rsplit("_", 1)[1].split(".")[0], "tests": len(done),
                    "span": max(ends.values()) - min(starts.values()),
                    "busy": sum(done.values()), "durations": done})
    # the controller logs every worker's tests as they report: its "busy" is their sum
    if len(out) > 1:
        most = max(out, key=lambda w: w["tests"])
        if most["tests"] == sum(w["tests"] for w in out if w is not most):
            out.remove(most)
    return out


def _report(workers: list[dict], top: int) -> None:
    if not workers:
        print("no timeline found")
        return
    for w in workers:
        print(f"worker {w['pid']}: {w['tests']} tests, busy {w['busy']:.1f} s of its "
              f"{w['span']:.1f} s ({w['busy'] / max(w['span'], 1e-9):.0%})")
    work = sum(w["busy"] for w in workers)
    print(f"work {work:.1f} s over {len(workers)} workers: {work / len(workers):.1f} s each")
    every = {k: v for w in workers for k, v in w["durations"].items()}
    print(f"the {top} longest tests (setup, call and teardown):")
    for k, v in sorted(every.items(), key=lambda kv: -kv[1])[:top]:
        print(f"  {v:6.1f} s  {k}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--read", metavar="DIR", help="report the timeline an earlier run left in DIR")
    ap.add_argument("--top", type=int, default=20, help="how many of the longest tests to list")
    ap.add_argument("pytest_args", nargs="*", help="after --: extra arguments for pytest")
    a = ap.parse_args(argv)
    if a.read:
        _report(_read(a.read), a.top)
        return 0
    folder = tempfile.mkdtemp(prefix="fixverify-timeline-")
    with open(os.path.join(folder, "fv_timeline.py"), "w") as fh:
        fh.write(PLUGIN)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [folder] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    t0 = time.time()
    rc = subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "fv_timeline",
                          *a.pytest_args], cwd=ROOT, env=env)
    wall = time.time() - t0
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = used.ru_utime + used.ru_stime
    print(f"\npytest exited {rc}; {wall:.1f} s wall, {cpu:.1f} s of CPU "
          f"({cpu / max(wall, 1e-9):.2f} cores); timeline in {folder}")
    _report(_read(folder), a.top)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
