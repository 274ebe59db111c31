"""Rebuild tests/data/coacd_cache: the convex decompositions the test suite asks for.

    python scripts/seed_test_cache.py

CoACD was most of a cold suite's time (20 decompositions, about 145 s of the tests' time
on 2 cores, before the prisms and lofted slabs; 9 now, the suite 341.7 s without them and
310.7 s with them), and a clean clone starts with no cache. The suite
therefore starts from these entries (tests/conftest.py copies them into its session cache,
unless FIXVERIFY_TEST_SEED=0). The keys hash the part's arrays, the CoACD options and
CoACD's version, so an entry can never stand for another part: after a change to intake or
to the options, the stale entries are only unused (the suite is slower, not wrong), and
this script makes the set again: it runs the whole suite on an empty cache, with no seeds,
and keeps what it decomposed. tests/test_robustness.py
(test_seeded_decomposition_is_what_coacd_makes_today) checks that a seeded entry is what
CoACD makes today.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SEEDS = os.path.join(ROOT, "tests", "data", "coacd_cache")


def main(argv=None) -> int:
    cache = tempfile.mkdtemp(prefix="fixverify-seed-")
    env = dict(os.environ, FIXVERIFY_CACHE=cache, FIXVERIFY_TEST_SEED="0")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                       cwd=ROOT, env=env)
    if r.returncode != 0:
        print("the suite failed: the seeds were not replaced", file=sys.stderr)
        return 1
    made = os.path.join(cache, "coacd")
    entries = sorted(os.path.relpath(os.path.join(d, f), made)
                     for d, _, fs in os.walk(made) for f in fs if f.endswith(".npz"))
    tmp = SEEDS + ".new"
    shutil.rmtree(tmp, ignore_errors=True)
    for e in entries:
        os.makedirs(os.path.dirname(os.path.join(tmp, e)), exist_ok=True)
        shutil.copy2(os.path.join(made, e), os.path.join(tmp, e))
    shutil.rmtree(SEEDS, ignore_errors=True)
    os.replace(tmp, SEEDS)
    size = sum(os.path.getsize(os.path.join(SEEDS, e)) for e in entries)
    print(f"{len(entries)} decompositions, {size / 2**20:.2f} MiB in "
          f"{os.path.relpath(SEEDS, ROOT)}")
    shutil.rmtree(cache, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
