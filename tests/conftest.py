"""Shared fixtures: small deterministic parts built in memory."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixverify.geometry.mesh import part_from_arrays
from fixverify.shapes import cube, sausage, stl_bytes

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "fixverify", "scenes")

# A cache of our own per test session: CI starts cold, and tests never touch ~/.cache.
os.environ.setdefault("FIXVERIFY_CACHE", os.path.join(ROOT, ".pytest_cache", "fixverify"))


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
