"""The smooth surface a mesh stands for: its normals at contacts, and the closure check
that a fixture holds the real part, not only the mesh's facets."""

from __future__ import annotations

import os
import types

import numpy as np
import pytest
import trimesh

import fixverify
from fixverify.geometry.mesh import part_from_arrays
from fixverify.geometry.surfaces import smooth_normals

from ..conftest import ROOT

FIXTURES = os.path.join(ROOT, "tests", "data", "fixtures")


def _angles(a, b) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def test_on_a_faceted_cylinder_the_smooth_normal_is_the_cylinders():
    m = trimesh.creation.cylinder(radius=0.05, height=0.012, sections=32)  # 11.25 deg facets
    part = part_from_arrays(m.vertices, m.faces)  # remeshed: facets split, flat inside
    rim = np.flatnonzero(np.abs(part.normals[:, 2]) < 0.5)
    caps = np.flatnonzero(np.abs(part.normals[:, 2]) > 0.99)
    at = part.centroids[rim]
    radial = -(at * [1, 1, 0]) / np.linalg.norm(at * [1, 1, 0], axis=1, keepdims=True)
    smooth = smooth_normals(part, at, rim)
    facet = _angles(part.normals[rim], radial)
    assert facet.max() > 3.0  # the facets are off by up to half their angle
    assert _angles(smooth, radial).max() < 0.1 * facet.max()  # the cylinder's, to 2nd order
    # a flat face is its own smooth surface
    np.testing.assert_allclose(smooth_normals(part, part.centroids[caps], caps),
                               part.normals[caps], atol=1e-12)


def test_a_step_part_gives_its_cad_normals():
    part = fixverify.load_part(os.path.join(ROOT, "tests", "data", "corpus", "flange.step"))
    t = np.arange(0, part.triangle_count, 97)
    np.testing.assert_allclose(smooth_normals(part, part.centroids[t], t), part.normals[t],
                               atol=1e-9)


def test_a_fixture_held_by_a_rims_facets_only_fails_and_names_the_turn():
    from fixverify.sim.checks import closure
    from fixverify.sim.reasons import Reason

    f = fixverify.read_fixture(os.path.join(FIXTURES, "flange_rim_facets_fixture.toml"))
    assert f.wrench_quality.quality > 0.04  # on the facets it holds
    r = closure(types.SimpleNamespace(fixture=f, free_ratio=1.0, part=f.part))
    assert r.status == "fail" and r.reasons == (Reason.FACETS_ONLY,)
    assert r.data["quality_smooth"] < 0.5 * f.wrench_quality.quality
    free = r.data["free_motion"]  # the turn about the flange's axis, which the rim lets free
    assert free["kind"] == "rotation" and "rotation about the axis through" in r.line
    np.testing.assert_allclose(np.abs(free["direction"]), [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(free["point"][:2], [0, 0], atol=1e-3)  # mm


@pytest.mark.parametrize("name", ["block_fixture.toml"])
def test_a_fixture_on_flat_faces_keeps_its_quality_on_the_smooth_surface(name):
    from fixverify.sim.checks import closure

    f = fixverify.read_fixture(fixverify.bundled(name))
    r = closure(types.SimpleNamespace(fixture=f, free_ratio=1.0, part=f.part))
    assert r.status == "pass"
    assert r.data["quality_smooth"] == pytest.approx(f.wrench_quality.quality, rel=1e-9)
