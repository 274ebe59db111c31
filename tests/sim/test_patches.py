"""Each fixture's tip collides with the part's exact surface under it (its patch), not with
CoACD's approximation: where the convex pieces depart from the surface, MuJoCo's contact is
still the planned one."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixverify.geometry.decompose import CoacdOptions, decompose_part
from fixverify.geometry.mesh import load_part
from fixverify.planning.pins import COLLISION_TOL, on_collision_surface
from fixverify.sim.patches import PATCH_SIZE, contact_patches, nearest_triangles
from fixverify.sim.scene import assemble_scene

from ..conftest import SCENES


@pytest.fixture(scope="module")
def bracket():
    # CoACD's pieces, which depart from the bracket's inner wall (by default this prismatic
    # part takes exact pieces, which do not)
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    return part, decompose_part(part, CoacdOptions(prisms=False))[0]


def _wall_points(part, yz_mm):
    """Points on the bracket's inner wall (x = 12 mm, outward +x), inward normals -x."""
    lo = part.vertices.min(axis=0)
    pts = np.array([lo + np.array([12.0, y, z]) / 1000 for y, z in yz_mm])
    return pts, np.tile([-1.0, 0.0, 0.0], (len(pts), 1))


def test_where_the_pieces_depart_the_tip_still_touches_the_part(bracket):
    part, pieces = bracket
    pts, nrm = _wall_points(part, [(20.0, 30.0), (10.0, 45.0), (30.0, 20.0)])
    # the premise: CoACD's two pieces do not reproduce this wall
    assert not on_collision_surface(part, pieces, pts, nrm).any()
    sc = assemble_scene(part, pieces, pts, nrm, mass=1.0, force=9.81)
    assert [p.model for p in sc.patches] == ["surface"] * 3
    assert sorted(sc.sim_fixture.tolist()) == [0, 1, 2]  # one contact each, on its patch
    for k in range(3):
        at = sc.sim_fixture == k
        np.testing.assert_allclose(sc.sim_points[at][0], pts[k], atol=COLLISION_TOL * part.size)
    assert sc.normal_deviation_deg < 1e-3
    assert np.all(np.abs(sc.gaps) < 1e-5 * part.size)


def test_an_inside_corner_gets_the_tangent_plane(bracket):
    # near the L's inside corner the region's hull would bridge the corner: the patch is
    # the contact's own plane, exact at the contact
    part, pieces = bracket
    pts, nrm = _wall_points(part, [(39.2, 12.5)])
    [patch] = contact_patches(part, pts, nrm, [0.01 * part.size])
    assert patch.model == "tangent" and patch.reach >= 0.9 * PATCH_SIZE * part.size
    np.testing.assert_allclose(patch.vertices[:, 0].max(), pts[0, 0], atol=1e-12)
    sc = assemble_scene(part, pieces, pts, nrm, mass=1.0, force=9.81)
    np.testing.assert_allclose(sc.sim_points[0], pts[0], atol=COLLISION_TOL * part.size)
    assert sc.normal_deviation_deg < 1e-3


def test_a_convex_region_is_reproduced_exactly(bracket):
    # on an outer face the patch is the part's own triangles: its outer face holds the
    # contact and the region around it, its normal the face's
    part, _ = bracket
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    p = np.array([[hi[0], lo[1] + 0.02, lo[2] + 0.006]])  # the leg's end face, outward +x
    [patch] = contact_patches(part, p, [[-1.0, 0.0, 0.0]], [0.004])
    assert patch.model == "surface" and patch.triangles > 1
    assert np.isclose(patch.vertices[:, 0].max(), hi[0], atol=1e-12)
    assert nearest_triangles(part, p)[0] in set(np.flatnonzero(
        np.isclose(part.centroids[:, 0], hi[0]) & (part.normals[:, 0] < -0.99)))
