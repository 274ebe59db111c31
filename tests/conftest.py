"""Shared fixtures: small deterministic parts built in memory."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixverify.geometry.mesh import part_from_arrays
from fixverify.shapes import cube, sausage, stl_bytes

from .fine import CORPUS, ROOT, fine_arrays

SCENES = os.path.join(ROOT, "fixverify", "scenes")
#: The corpus files that hold several bodies: refused with the list of them (test_intake)
CORPUS_ASSEMBLIES = ("two_blocks.step", "assembly_stack_inch.step", "assembly_stack_inch.stl")


def corpus_parts(suffix: str = "") -> list[str]:
    """The corpus's single solids (file names ending in ``suffix``), sorted."""
    return sorted(f for f in os.listdir(CORPUS)
                  if f.endswith(suffix) and f not in CORPUS_ASSEMBLIES)

# A cache of our own per test session: CI starts cold, and tests never touch ~/.cache.
os.environ.setdefault("FIXVERIFY_CACHE", os.path.join(ROOT, ".pytest_cache", "fixverify"))
SEEDS = os.path.join(ROOT, "tests", "data", "coacd_cache")


def _seed_cache() -> None:
    """Copy the seeded decompositions (scripts/seed_test_cache.py) into the session's cache
    where it lacks them: CoACD is most of a cold suite's time. Each copy lands by rename,
    so the xdist workers, copying at once, never read half a file. FIXVERIFY_TEST_SEED=0
    leaves the cache as it is (a cold run)."""
    import shutil
    import tempfile

    if os.environ.get("FIXVERIFY_TEST_SEED") == "0" or not os.path.isdir(SEEDS):
        return
    target = os.path.join(os.environ["FIXVERIFY_CACHE"], "coacd")
    for folder, _, names in os.walk(SEEDS):
        for name in names:
            src = os.path.join(folder, name)
            dst = os.path.join(target, os.path.relpath(src, SEEDS))
            if name.endswith(".npz") and not os.path.exists(dst):
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=os.path.dirname(dst), suffix=".tmp")
                os.close(fd)
                shutil.copyfile(src, tmp)
                os.replace(tmp, dst)


_seed_cache()


@pytest.fixture(scope="session")
def small_cube():
    """Unit cube, 10 x 10 squares a face (1,200 triangles), not remeshed."""
    v, f = cube(10)
    return part_from_arrays(v, f, remesh="never")


@pytest.fixture(scope="session")
def small_sausage():
    """Bent sausage, 24 x 24 (1,232 triangles), not remeshed: a curved, non-convex part."""
    return part_from_arrays(*sausage(n_theta=24, n_phi=24), remesh="never")


@pytest.fixture(scope="session")
def small_cube_stl(tmp_path_factory):
    v, f = cube(12)
    path = tmp_path_factory.mktemp("parts") / "cube12.stl"
    path.write_bytes(stl_bytes(v, f))
    return str(path)


def fine_tessellation(name: str, tol_linear: float, tol_angular: float):
    """(vertices, faces) of the corpus STEP ``name`` as a CAD system writes a fine STL
    (:func:`tessellate_finely`, from tests/data/fine where it was made once), copies. Made
    once a process: the tests that share block_bores's are one xdist group (FINE_GROUP)."""
    v, f = fine_arrays(name, tol_linear, tol_angular)
    return v.copy(), f.copy()


#: The xdist group of the tests that share block_bores's fine tessellation.
FINE_GROUP = "fine_block_bores"


def write_stl(path, v, f):
    with open(path, "wb") as fh:
        fh.write(stl_bytes(np.asarray(v, float), np.asarray(f)))
    return str(path)


@pytest.fixture(scope="session")
def shipped_gate_serial():
    """The shipped baseline's gate, run serially once per session (its parts plan and
    verify in about 13 s): the results the cluster and CLI tests compare against."""
    from fixverify.gate.check import read_baseline, run_check

    return run_check(read_baseline(os.path.join(SCENES, "baseline.toml")), jobs=1)


def first_hit_every_triangle(part, origin, direction, det_tol: float) -> float:
    """Distance along the ray to the first triangle it crosses (beyond 0), inf for none:
    Moller-Trumbore against every triangle, the tests' independent check of the ray
    caster and of the pins' approach."""
    tri = part.vertices[part.faces]
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > det_tol
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - v0
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * (q @ direction)
    t = inv * np.einsum("ij,ij->i", e2, q)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > det_tol)
    return float(t[hit].min()) if hit.any() else float("inf")


def cli(capsys, *args):
    """``fixverify ARGS`` through its ``main`` in this process (argparse's exits caught):
    the exit code, stdout and stderr a shell gets, without a new interpreter's 1-2 s of
    imports. tests/test_cli.py's bad-mesh and build tests, and test_robustness, run the
    real process."""
    from types import SimpleNamespace

    from fixverify.cli import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return SimpleNamespace(returncode=code, stdout=out, stderr=err)
