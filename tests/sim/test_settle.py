"""The capped fixture's static model: elastic below the caps, plastic at them, no rest pose
beyond what the plungers resist."""

from __future__ import annotations

import numpy as np

from fixverify.sim.settle import settle_displacement

# a unit cube on three plungers under its bottom face, one each on two sides, and one
# more on each side opposing those: inward normals
POINTS = np.array([[0.2, 0.2, -0.5], [0.8 - 0.5, -0.3, -0.5], [-0.3, 0.3, -0.5],
                   [-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.5, 0.0]])
NORMALS = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
                    [0, -1, 0]], dtype=float)
CENTRE = np.zeros(3)
RHO, SIZE, F, K = np.sqrt(0.75), np.sqrt(3.0), 10.0, 1e6


def _down(newtons, points=POINTS):
    """A push straight down through the centre of the bottom plungers' support."""
    centre = points[:3].mean(axis=0)
    torque = np.cross(centre - CENTRE, [0.0, 0.0, -newtons])
    return np.concatenate([[0.0, 0.0, -newtons], torque])


def test_below_the_caps_the_push_shares_elastically():
    # three equal springs under the push's line share it: each f / 3, each compressed
    # f / (3 k), and the part does not tilt
    got = settle_displacement(POINTS, NORMALS, CENTRE, RHO, SIZE, _down(6.0), F, K)
    np.testing.assert_allclose(got, 6.0 / (3 * K), rtol=1e-6)


def test_at_the_caps_there_is_no_rest_pose():
    # three plungers capped at F hold at most 3 F straight down
    assert settle_displacement(POINTS, NORMALS, CENTRE, RHO, SIZE, _down(0.99 * 3 * F), F, K) is not None
    assert settle_displacement(POINTS, NORMALS, CENTRE, RHO, SIZE, _down(1.01 * 3 * F), F, K) is None


def test_the_rest_pose_ends_where_the_capped_lp_says_and_yields_before():
    # four plungers under the face, a push off its centre: the model has a rest pose up to
    # the capacity that the capped LP (fixverify.geometry.wrench, a separate code path)
    # gives, and none beyond; near it the plungers at their cap yield and the part
    # settles farther than the springs' elastic share says
    from fixverify.geometry.wrench import capped_capacity, contact_wrenches

    pts = np.vstack([POINTS, [[0.4, -0.4, -0.5]]])
    pts[:3] = [[0.4, 0.4, -0.5], [-0.4, 0.4, -0.5], [-0.4, -0.4, -0.5]]
    nrm = np.vstack([NORMALS, [[0.0, 0.0, 1.0]]])
    at = np.array([0.25, 0.1, 0.0])
    u = np.concatenate([[0.0, 0.0, -1.0], np.cross(at, [0.0, 0.0, -1.0])])

    def settles(newtons):
        return settle_displacement(pts, nrm, CENTRE, RHO, SIZE, newtons * u, F, K)

    lo, hi = 0.0, 8 * F
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if settles(mid) is not None else (lo, mid)
    lam = 1.0  # torques in N m, as the push's
    lp = capped_capacity(contact_wrenches(pts, nrm, lam, CENTRE), u / np.linalg.norm(u))
    np.testing.assert_allclose(lo, lp * F / np.linalg.norm(u), rtol=1e-3)
    elastic = settles(0.01 * lo) / 0.01  # per the capacity, while every plunger is a spring
    np.testing.assert_allclose(settles(0.5 * lo), 0.5 * elastic, rtol=1e-4)
    assert settles(0.99 * lo) > 1.1 * 0.99 * elastic
