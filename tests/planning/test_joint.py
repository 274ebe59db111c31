"""Joint steps: the contacts on curved faces moved together, snapped and refined."""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh

from fixverify import plan
from fixverify.geometry.mesh import load_part, part_from_arrays
from fixverify.geometry.wrench import _quality7, contact_wrenches
from fixverify.planning.joint import JointSteps
from fixverify.planning.pins import contactable, pin_faults
from fixverify.planning.slide import facet_distances
from fixverify.shapes import cube

from ..conftest import ROOT

SAUSAGE = os.path.join(ROOT, "fixverify", "scenes", "sausage.stl")


def _steps(part, mask=None):
    pts, nrm = part.centroids, part.normals
    mask = np.ones(part.triangle_count, bool) if mask is None else mask
    return JointSteps(pts, nrm, part.neighbors, mask, 1.0 / part.rho, part.center_mass,
                      2.0 * part.rho)


@pytest.fixture(scope="module")
def sausage_part():
    return load_part(SAUSAGE)


def test_curvature_of_a_cylinder_is_one_over_its_radius_across_and_none_along():
    radius = 0.3
    m = trimesh.creation.cylinder(radius=radius, height=2.0, sections=256)
    part = part_from_arrays(m.vertices, m.faces, remesh="never")
    steps = _steps(part)
    side = np.flatnonzero(np.abs(part.normals[:, 2]) < 1e-9)
    for t in side[::97]:
        basis, curv = steps.frame_of(int(t))
        sym = 0.5 * (curv + curv.T)
        k = np.sort(np.linalg.eigvalsh(sym))
        # inward normals turn toward the axis: a step across turns the normal by -x / R
        assert k[0] == pytest.approx(-1.0 / radius, rel=0.02)
        assert abs(k[1]) < 1e-4 / radius
        along = basis.T @ np.array([0.0, 0.0, 1.0])  # the axis in the tangent coordinates
        np.testing.assert_allclose(curv @ along, 0.0, atol=0.01 / radius)
    assert steps.curved(side[:7])


def test_a_cube_is_flat_even_beside_its_edges():
    # the two-ring of a triangle at an edge reaches the next face; across a sharp edge
    # that face is another surface (SMOOTH_DEG), so the cube has no curved contact
    part = part_from_arrays(*cube(10), remesh="never")
    steps = _steps(part)
    assert all(np.abs(steps.frame_of(t)[1]).max() == 0.0 for t in range(part.triangle_count))
    assert not steps.curved(np.arange(7))


def test_gradients_match_finite_differences_on_the_curved_surface(sausage_part):
    # the linear model of a joint step: contacts moved in their tangent planes with their
    # normals turned by the fitted curvature, against the facet distances of those moves
    p = plan(sausage_part, seed=0, kicks=2)
    cur = np.array([c.triangle for c in p.contacts])
    part = sausage_part
    steps = _steps(part)
    d, g, bases = steps.gradients(cur)
    pts, nrm = part.centroids[cur], part.normals[cur]
    lam, ref = 1.0 / part.rho, part.center_mass
    np.testing.assert_allclose(d, facet_distances(contact_wrenches(pts, nrm, lam, ref))[0])
    h = 1e-7
    for k in range(7):
        curv = steps.frame_of(int(cur[k]))[1]
        for a in range(2):
            e = np.zeros(2)
            e[a] = h * steps.size
            moved = []
            for sign in (1.0, -1.0):
                pp, nn = pts.copy(), nrm.copy()
                pp[k] = pts[k] + sign * bases[k] @ e
                turned = nrm[k] + sign * bases[k] @ (curv @ e)
                nn[k] = turned / np.linalg.norm(turned)
                moved.append(facet_distances(contact_wrenches(pp, nn, lam, ref))[0])
            np.testing.assert_allclose(g[:, 2 * k + a], (moved[0] - moved[1]) / (2 * h),
                                       rtol=1e-4, atol=1e-7)


def test_a_proposal_lands_on_contactable_triangles_within_its_box(sausage_part):
    part = sausage_part
    p = plan(part, seed=4, kicks=2)
    cont = contactable(part, float(p.pin_radii.max()))  # the radius the plan took
    assert 0 < cont.mask.sum() < part.triangle_count
    steps = _steps(part, cont.mask)
    cur = np.array([c.triangle for c in p.contacts])
    grads = steps.gradients(cur)
    for delta in (0.08, 0.02, 0.005):
        new = steps.proposal(cur, delta, grads)
        if new is None:
            continue
        assert np.all(cont.mask[new]) and len(set(new.tolist())) == 7
        moved = np.linalg.norm(part.centroids[new] - part.centroids[cur], axis=1)
        # each point moves at most the box's half-diagonal, plus the snap to a centroid
        assert np.all(moved <= (np.sqrt(2) * delta + 0.02) * steps.size)
    ring = steps.rings(cur)
    assert np.all(np.isin(cur[cont.mask[cur]], ring)) and np.all(cont.mask[ring])


def test_joint_steps_lift_the_sausages_worst_seed(sausage_part):
    # seed 4 ended its search at 0.0844 (plan 0.0853) with every contact at a tie of its
    # 1-swap optimum; the joint steps climb on to the other seeds' level (0.096-0.097)
    p = plan(sausage_part, seed=4)
    assert p.search.joint_steps > 0
    assert p.quality > 0.095
    tris = [c.triangle for c in p.contacts]
    assert pin_faults(sausage_part, p.points, p.normals, tris, p.pin_radii) == [None] * 7
    r = p.pin_radii
    dist = np.linalg.norm(p.points[:, None] - p.points[None], axis=2) + np.eye(7) * 1e9
    assert np.all(dist >= (r[:, None] + r[None]) * (1 - 1e-12))
    assert p.quality == pytest.approx(float(_quality7(p.wrenches)), rel=1e-12)
