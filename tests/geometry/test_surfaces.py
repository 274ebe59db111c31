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


def _stadium(half_length=0.02, radius=0.01, height=0.006, sections=12):
    """A slot-shaped prism (an obround): two flat walls tangent to two half-cylinder ends of
    ``sections`` facets each, the way a CAD export facets it (the walls one quad each)."""
    ring = []
    for cx, start in ((half_length, -0.5 * np.pi), (-half_length, 0.5 * np.pi)):
        for k in range(sections + 1):
            a = start + np.pi * k / sections
            ring.append((cx + radius * np.cos(a), radius * np.sin(a)))
    ring = np.array(ring)
    n = len(ring)
    verts = np.vstack([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, height)],
                       [[0, 0, 0], [0, 0, height]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i), (2 * n, j, i), (2 * n + 1, n + i, n + j)]
    return part_from_arrays(verts, np.array(faces))


def test_a_flat_face_tangent_to_a_curve_keeps_its_own_normal():
    # the slot's walls meet its round ends tangentially: a corner there takes the wall's
    # normal (the real surface's), not the mean of the wall and the end's first facet,
    # which tilted the wall's large triangles by a quarter of the facet angle
    import fixverify.geometry.surfaces as surfaces

    part = _stadium()
    walls = np.flatnonzero((np.abs(part.normals[:, 1]) > 1 - 1e-12)
                           & (np.abs(part.centroids[:, 0]) < 0.02))
    assert len(walls) > 20
    smooth = smooth_normals(part, part.centroids[walls], walls)
    assert _angles(smooth, part.normals[walls]).max() < 1e-6
    # the ends stay the cylinders', to second order in their 15 deg facets
    ends = np.flatnonzero((np.abs(part.normals[:, 2]) < 0.5) & (np.abs(part.centroids[:, 0]) > 0.0201))
    at = part.centroids[ends]
    centre = np.c_[np.sign(at[:, 0]) * 0.02, np.zeros(len(at)), at[:, 2]]
    radial = (centre - at) * [1, 1, 0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    facet = _angles(part.normals[ends], radial)
    assert facet.max() > 5.0
    assert _angles(smooth_normals(part, at, ends), radial).max() < 0.2 * facet.max()
    # weighed by angle alone (no region dominates), the walls tilted
    old = surfaces.DOMINANT_REGION
    try:
        surfaces.DOMINANT_REGION = np.inf
        tilted = smooth_normals(_stadium(), part.centroids[walls], walls)  # a fresh part: no
        # shading kept from the one above
    finally:
        surfaces.DOMINANT_REGION = old
    assert _angles(tilted, part.normals[walls]).max() > 1.0
