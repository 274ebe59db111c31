"""Locating accuracy: G, worst and RMS displacement, D-optimality, locator choice."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fixverify.geometry.locating import accuracy, amplification, choose_locators, locator_matrix


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


@pytest.mark.parametrize("seed", range(5))
def test_worst_and_rms_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(7, 3))
    nrm = rng.normal(size=(7, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    c = rng.normal(size=3) * 0.1
    verts = rng.normal(size=(60, 3))
    acc = accuracy(pts, nrm, c, verts, 3.0)
    ginv = np.linalg.inv(acc.matrix)
    worst, sq = 0.0, []
    for v in verts:  # every vertex (not only the hull's) and every corner of the error box
        m = np.hstack([np.eye(3), -_skew(v - c)]) @ ginv
        sq.append(np.sum(m * m))
        for s in itertools.product((-1.0, 1.0), repeat=6):
            worst = max(worst, np.linalg.norm(m @ np.array(s)))
    assert acc.worst_displacement_per_unit == pytest.approx(worst, rel=1e-12)
    assert acc.rms_displacement_per_unit == pytest.approx(np.sqrt(np.mean(sq)), rel=1e-12)


def test_locator_error_moves_the_part_by_g_inverse_dh():
    """G is the first-order map from part twist to contact motion along the normals."""
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(6, 3))
    nrm = rng.normal(size=(6, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    c = np.zeros(3)
    g = locator_matrix(pts, nrm, c)
    dq = 1e-7 * rng.normal(size=6)
    angle = np.linalg.norm(dq[3:])
    axis = dq[3:] / angle
    k = _skew(axis)
    rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    moved = (pts - c) @ rot.T + c + dq[:3]
    dh = np.einsum("ij,ij->i", moved - pts, nrm)
    assert np.allclose(g @ dq, dh, rtol=1e-6, atol=1e-20)


def test_d_optimality_is_unit_free_and_displacements_scale():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(7, 3))
    nrm = rng.normal(size=(7, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    verts = rng.normal(size=(30, 3))
    a = accuracy(pts, nrm, np.zeros(3), verts, 2.5)
    b = accuracy(1000 * pts, nrm, np.zeros(3), 1000 * verts, 2500.0)  # same part in mm
    assert b.d_optimality == pytest.approx(a.d_optimality, rel=1e-9)
    assert b.worst_displacement_per_unit == pytest.approx(a.worst_displacement_per_unit, rel=1e-9)
    assert b.locators == a.locators


def test_choose_locators_respects_roles_and_conditioning():
    # 3-2-1 on a box plus a clamp whose removal is the only well-conditioned choice
    pts = np.array([[0.1, 0.1, 0], [0.9, 0.1, 0], [0.5, 0.5, 0], [0.2, 0, 0.5], [0.8, 0, 0.5],
                    [0, 0.3, 0.5], [0.5, 0.5, 0.001]])
    nrm = np.array([[0, 0, 1]] * 3 + [[0, 1, 0]] * 2 + [[1, 0, 0], [0, 0, 1]], float)
    loc = choose_locators(pts, nrm, np.full(3, 0.4), 1.0)
    assert len(loc) == 6 and not (2 in loc and 6 in loc)  # 2 and 6 nearly coincide
    assert choose_locators(pts, nrm, np.full(3, 0.4), 1.0, fixed_locators=(6,), clamps=(2,)) == (0, 1, 3, 4, 5, 6)
    # six locators on one face leave motions free: infinite displacement, flagged singular
    bottom = np.array([[0.1, 0.1, 0], [0.9, 0.1, 0], [0.5, 0.9, 0], [0.3, 0.4, 0], [0.7, 0.6, 0],
                       [0.2, 0.8, 0]])
    flat = accuracy(bottom, np.tile([0, 0, 1.0], (6, 1)), np.zeros(3), pts, 1.0, locators=range(6))
    assert flat.worst_displacement_per_unit == np.inf and flat.as_dict()["worst_displacement_per_unit"] is None


#: The seven pins planned on the corpus plate (150 x 100 x 3 mm, centred; m): four on the
#: edges within 0.1 mm of the mid-plane, and three on the faces nearly in a line
PLATE = (np.array([[0.0750, 0.0083, -0.0001], [0.0664, -0.0500, -0.0001], [-0.0750, 0.0240, 0.0001],
                   [0.0022, 0.0407, 0.0015], [-0.0074, -0.0405, 0.0015], [-0.0664, 0.0500, 0.0001],
                   [-0.0030, -0.0052, -0.0015]]),
         np.array([[-1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 0, -1], [0, 0, -1], [0, -1, 0], [0, 0, 1]],
                  float))
#: Seven contacts on a 1 x 0.8 x 0.6 block: three under it, one on top, three on its sides
BLOCK = (np.array([[0.3, 0.24, -0.3], [-0.3, 0.16, -0.3], [0.0, -0.24, -0.3], [0.0, 0.0, 0.3],
                   [0.5, 0.08, 0.15], [-0.5, -0.16, -0.15], [0.1, 0.4, 0.15]]),
         np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [-1, 0, 0], [1, 0, 0], [0, -1, 0]],
                  float))


def test_amplification_bounds_the_motion_per_unit_of_contact_give():
    # a twist moves the contacts by d = N x; for any d the part's translation and rho times
    # its rotation are at most A |d|, and some d reaches it
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(7, 3))
    nrm = rng.normal(size=(7, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    rho = 2.0
    a = amplification(pts, nrm, np.zeros(3), rho)
    n = locator_matrix(pts, nrm, np.zeros(3))
    x = np.linalg.pinv(n) @ rng.normal(size=(7, 20000))
    d = np.linalg.norm(n @ x, axis=0)
    moved = np.hypot(np.linalg.norm(x[:3], axis=0), rho * np.linalg.norm(x[3:], axis=0))
    assert np.all(moved <= a * d * (1 + 1e-12)) and np.max(moved / d) > 0.5 * a


def test_a_thin_plate_amplifies_contact_give_and_a_block_does_not():
    # the plate's face pins nearly in a line leave its tilt to the edge pins' offsets from
    # the mid-plane: the part moves hundreds of times as far as its contacts give
    block = amplification(*BLOCK, np.zeros(3), 0.7)
    plate = amplification(*PLATE, np.zeros(3), 0.0901)
    assert 1.0 <= block < 10.0 and 300.0 < plate < 500.0
    assert amplification(BLOCK[0][:5], BLOCK[1][:5], np.zeros(3), 0.7) == 1.0  # motions free
    flat = BLOCK[1].copy()
    flat[4:] = [0, 0, 1]  # every normal along z: rank 3
    assert amplification(BLOCK[0], flat, np.zeros(3), 0.7) == 1.0
