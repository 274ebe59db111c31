"""Interruptions, the decomposition cache, determinism across processes and threads."""

from __future__ import annotations

import glob
import os
import subprocess
import sys

import numpy as np
import pytest

from fixverify import plan
from fixverify.geometry.decompose import cache_dir, decompose
from fixverify.planning.search import StopReason


def test_ctrl_c_during_planning_returns_best_so_far(small_cube):
    calls = []

    def progress(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    p = plan(small_cube, mode="refined", progress=progress)
    assert p.search.stop is StopReason.INTERRUPTED and not p.search.complete
    assert p.search.visits == calls[-1] < small_cube.triangle_count
    assert p.form_closure  # the best set found so far, evaluated exactly
    from fixverify import quality

    np.testing.assert_allclose(p.quality, quality(p.points, p.normals, p.lam, p.reference_point))


def test_time_budget_is_marked_in_the_plan_file(small_cube, tmp_path):
    from fixverify.planning.files import plan_to_dict

    d = plan_to_dict(plan(small_cube, time_budget=1e-6))
    assert d["search"]["stop"] == "time_budget" and d["search"]["complete"] is False


def test_corrupt_cache_entry_is_recomputed(small_cube, tmp_path, monkeypatch):
    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    pieces, info = decompose(small_cube.vertices, small_cube.faces)
    assert not info["cached"]
    (entry,) = glob.glob(os.path.join(cache_dir(), "coacd", "*", "*.npz"))
    assert not glob.glob(os.path.join(cache_dir(), "coacd", "*", ".*tmp"))
    _, info = decompose(small_cube.vertices, small_cube.faces)
    assert info["cached"]
    with open(entry, "r+b") as fh:  # a half-written entry, as a killed writer without
        fh.truncate(100)             # atomic rename would leave it
    again, info = decompose(small_cube.vertices, small_cube.faces)
    assert not info["cached"] and len(again) == len(pieces)
    np.testing.assert_array_equal(again[0][0], pieces[0][0])


def test_seeded_decomposition_is_what_coacd_makes_today(tmp_path, monkeypatch):
    """tests/data/coacd_cache (scripts/seed_test_cache.py) stands in for CoACD in the
    suite: the bundled bracket's entry must be there (else the seeds are stale: intake or
    the options changed, and the suite decomposes everything again) and equal, bit for
    bit, a fresh decomposition."""
    from fixverify import load_part
    from fixverify.geometry.decompose import CoacdOptions, _key, _load, decompose_part

    from .conftest import SCENES, SEEDS

    part = load_part(os.path.join(SCENES, "bracket.stl"))
    own = part.unit_original_vertices is not None  # decompose_part's frame
    key = _key(part.unit_original_vertices if own else part.vertices,
               part.original_faces if own else part.faces, CoacdOptions())
    seeded = os.path.join(SEEDS, key[:2], key + ".npz")
    assert os.path.exists(seeded), "stale seeds: run python scripts/seed_test_cache.py"
    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    fresh, info = decompose_part(part, CoacdOptions(prisms=False))  # prismatic: exact by default
    assert not info["cached"] and info["key"] == key
    old = _load(seeded)
    assert len(old) == len(fresh)
    scale = part.scale if own else 1.0
    for (ov, of), (nv, nf) in zip(old, fresh):
        np.testing.assert_array_equal(ov * scale, nv)
        np.testing.assert_array_equal(of, nf)


@pytest.mark.slow
def test_plan_file_byte_identical_across_processes_and_threads(small_cube_stl, tmp_path):
    texts = []
    for threads in ("1", "2"):
        for k in range(2):
            out = tmp_path / f"p{threads}{k}.json"
            env = dict(os.environ, NUMBA_NUM_THREADS=threads, OMP_NUM_THREADS=threads,
                       OPENBLAS_NUM_THREADS=threads, PYTHONHASHSEED=str(k * 7 + 1))
            r = subprocess.run([sys.executable, "-m", "fixverify.cli", "plan", small_cube_stl,
                                "-o", str(out), "-q", "--seed", "3"], env=env,
                               capture_output=True, timeout=300)
            assert r.returncode == 0, r.stderr
            lines = [ln for ln in out.read_text().splitlines() if '"seconds":' not in ln]
            texts.append("\n".join(lines))
    assert all(t == texts[0] for t in texts)
