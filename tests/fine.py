"""Fine CAD tessellations for the tests, apart from conftest (whose import seeds the
session's cache), so that scripts/make_fine_exports.py can write them without side effects."""

from __future__ import annotations

import functools
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Real CAD exports (scripts/make_corpus.py)
CORPUS = os.path.join(ROOT, "tests", "data", "corpus")
#: Fine tessellations made once (scripts/make_fine_exports.py): OpenCASCADE takes 13 s for
#: block_bores's at 1e-3 mm, which the tests would otherwise pay on every run
FINE = os.path.join(ROOT, "tests", "data", "fine")


def fine_file(name: str, tol_linear: float, tol_angular: float) -> str:
    return os.path.join(FINE, f"{name}_{tol_linear:g}_{tol_angular:g}.npz")


def tessellate_finely(name: str, tol_linear: float, tol_angular: float):
    """(vertices, faces) of the corpus STEP ``name`` tessellated by OpenCASCADE at the given
    chord and angle, as a CAD system writes a fine STL (vertices merged)."""
    import io

    import cascadio
    import trimesh

    with open(os.path.join(CORPUS, name + ".step"), "rb") as fh:
        glb = cascadio.to_glb_bytes(fh.read(), cascadio.FileType.STEP, tol_linear=tol_linear,
                                    tol_angular=tol_angular, use_parallel=False)
    m = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh")
    m.merge_vertices()
    return np.asarray(m.vertices), np.asarray(m.faces)


@functools.lru_cache(maxsize=None)
def fine_arrays(name: str, tol_linear: float, tol_angular: float):
    """(vertices, faces) of :func:`tessellate_finely`, read from tests/data/fine where it was
    written (float32 in the GLB, so float32 on disk is exact), else made; once a process.
    Shared: callers copy (conftest.fine_tessellation)."""
    path = fine_file(name, tol_linear, tol_angular)
    if os.path.exists(path):
        with np.load(path) as z:
            return z["vertices"].astype(np.float64), z["faces"].astype(np.int64)
    return tessellate_finely(name, tol_linear, tol_angular)
