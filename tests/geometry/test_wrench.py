"""Wrench space: Q, Q_capped and escape wrenches against independent formulations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from fixverify.geometry import wrench as wr
from fixverify.geometry.lp import linprog
from fixverify.geometry.wrench import (
    assess,
    contact_wrenches,
    escape_wrench,
    quality,
    quality_capped,
    quality_of_wrenches,
)

#: the subsets of seven rows by size: (m, k) index arrays, every face candidate at once
SUBSETS_BY_SIZE = [np.array(list(itertools.combinations(range(7), r))) for r in range(1, 8)]


def reference_distance(w: np.ndarray) -> float:
    """Distance from the origin to conv(w) by enumerating every face (exact, slow).

    For each subset, the nearest point of its affine hull is found by least squares (the
    pseudo-inverse of its KKT system: the minimum-norm solution, as lstsq gives, so
    dependent subsets are covered); it is a candidate when its affine weights are
    non-negative. The true nearest point lies in the relative interior of some face, so the
    minimum over candidates is exact. All subsets of one size are solved as one stack.
    """
    best = np.inf
    for idx in SUBSETS_BY_SIZE:
        p = w[idx]  # (m, k, 6)
        m, k = idx.shape
        kkt = np.zeros((m, k + 1, k + 1))
        kkt[:, :k, :k] = p @ p.transpose(0, 2, 1)
        kkt[:, :k, k] = kkt[:, k, :k] = 1.0
        rhs = np.zeros(k + 1)
        rhs[k] = 1.0
        lam = (np.linalg.pinv(kkt) @ rhs)[:, :k]
        ok = (np.abs(lam.sum(axis=1) - 1.0) <= 1e-9) & np.all(lam >= -1e-12, axis=1)
        if ok.any():
            best = min(best, float(np.linalg.norm(np.einsum("mk,mkd->md", lam[ok], p[ok]),
                                                  axis=1).min()))
    return best


def origin_in_hull_lp(w: np.ndarray) -> bool:
    """Independent membership test: is 0 a convex combination of the rows of w?"""
    k = len(w)
    res = linprog(np.zeros(k), A_eq=np.vstack([w.T, np.ones(k)]), b_eq=np.r_[np.zeros(6), 1.0],
                  bounds=[(0, None)] * k)
    return res.status == 0


def random_sets(seed: int, count: int):
    """Seeded 7-sets: containing the origin, shifted out of it, and degenerate ones."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        kind = i % 6
        w = rng.normal(size=(7, 6)) * rng.uniform(0.1, 10.0)
        if kind in (0, 1, 2):
            # origin made a strictly positive combination, then shifted by a random amount
            f = rng.uniform(0.05, 1.0, 7)
            w = w - (f / f.sum()) @ w
            w = w + rng.normal(size=6) * rng.uniform(0.0, 1.0) * np.abs(w).max() * (kind != 0)
        elif kind == 3:
            w[:, 5] = 0.0  # spans only 5-D
            w = w @ np.linalg.qr(rng.normal(size=(6, 6)))[0]
            if rng.random() < 0.5:
                f = rng.uniform(0.05, 1.0, 7)
                w = w - (f / f.sum()) @ w
        elif kind == 4:
            w[3:] = w[rng.integers(0, 3, 4)]  # repeated points
        else:
            w = w[:1].repeat(7, axis=0) if rng.random() < 0.5 else w * 0.0
        yield w


@pytest.mark.slow
def test_quality_agrees_with_independent_formulations():
    n_pos = n_neg = n_zero = 0
    for w in random_sets(seed=1, count=3000):
        q = quality_of_wrenches(w)
        full_dim = np.linalg.matrix_rank(np.vstack([w.T, np.ones(7)]), tol=1e-9) == 7
        if full_dim and origin_in_hull_lp(w) and q > 0:
            hull = ConvexHull(w)
            q_ref = float(np.min(-hull.equations[:, -1]))
            assert abs(q - q_ref) <= 1e-12 + 1e-9 * abs(q_ref), w
            n_pos += 1
        else:
            d_ref = reference_distance(w)
            assert abs(-q - d_ref) <= 1e-9 * max(1.0, np.abs(w).max()) + 1e-9 * abs(d_ref), w
            assert q <= 0.0
            n_neg += q < 0
            n_zero += q == 0 or abs(q) < 1e-9
    # the generator must have exercised every branch
    assert n_pos > 300 and n_neg > 300 and n_zero > 100


def test_sign_matches_lp_membership():
    for w in random_sets(seed=2, count=600):
        q = quality_of_wrenches(w)
        if q > 0:
            assert origin_in_hull_lp(w)
        elif q < -1e-9:
            assert not origin_in_hull_lp(w)


def test_degenerate_sets_never_raise_and_are_not_positive():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(7, 3))
    cases = {
        "coplanar contacts, same normal": (p * [1, 1, 0], np.tile([0, 0, 1.0], (7, 1))),
        "all at one point": (np.zeros((7, 3)), rng.normal(size=(7, 3))),
        "repeated contact": (np.repeat(p[:1], 7, 0), np.tile([1.0, 0, 0], (7, 1))),
        "antipodal pairs only": (np.array([[0, 0, 1], [0, 0, -1]] * 3 + [[0, 0, 1]], float),
                                 np.array([[0, 0, -1], [0, 0, 1]] * 3 + [[0, 0, -1]], float)),
    }
    for name, (pts, nrm) in cases.items():
        nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
        q = quality(pts, nrm, 1.0, np.zeros(3))
        assert q <= 0.0, name
        a = assess(pts, nrm, 1.0, np.zeros(3))
        assert not a.form_closure and a.quality_capped == 0.0 and a.escape is not None, name


def test_qualities_of_sets_are_one_call_a_sets_numbers():
    # a batch of form-closure, open, on-hull and rank-deficient sets for each size: the
    # numbers of quality_of_wrenches, set by set, to the bit
    rng = np.random.default_rng(11)
    for k in (1, 6, 7, 8, 9, 12):
        sets = rng.normal(size=(40, k, 6))
        sets[:10, :, 0] = np.abs(sets[:10, :, 0]) + 0.1  # origin outside the hull
        sets[10:15, :, 5] = 0.0  # rank 5: no interior
        sets[15:20] = np.concatenate([sets[15:20, :1], -sets[15:20, :1]] * k, axis=1)[:, :k]
        got = wr.qualities_of_sets(sets)
        assert got.shape == (40,)
        np.testing.assert_array_equal(got, [wr.quality_of_wrenches(w) for w in sets])
        if k >= 8:
            assert np.any(got > 0) and np.all(got[:20] <= 0)
    with pytest.raises(ValueError, match=r"\(m, k, 6\)"):
        wr.qualities_of_sets(np.zeros((3, 7, 5)))
    with pytest.raises(ValueError, match="NaN"):
        wr.qualities_of_sets(np.full((1, 7, 6), np.nan))


def _cube_layout():
    """A hand-made form-closure layout on the unit cube (c at the centre).

    One contact on each face and a second on +y, on a 0.3 grid: found by enumerating
    such layouts once and kept as fixed data (Q = 0.0560 with lam = 1/rho).
    """
    pts = np.array([
        [-0.3, 0.3, -0.5], [0.3, 0.3, 0.5], [0.5, 0.0, 0.0], [-0.5, -0.3, -0.3],
        [0.3, 0.5, 0.3], [0.0, -0.5, 0.0], [0.3, 0.5, -0.3],
    ])
    outward = np.array([[0, 0, -1], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
                        [0, -1, 0], [0, 1, 0]], float)
    return pts, -outward


def test_hand_made_cube_layout_checked_with_qhull():
    pts, nrm = _cube_layout()
    lam = 1.0 / np.sqrt(0.75)
    w = contact_wrenches(pts, nrm, lam, np.zeros(3))
    q = quality(pts, nrm, lam, np.zeros(3))
    hull = ConvexHull(w)
    np.testing.assert_allclose(q, np.min(-hull.equations[:, -1]), rtol=1e-12)
    np.testing.assert_allclose(q, 0.05601852652299534, rtol=1e-12)


def test_not_form_closure_gives_negative_quality():
    rng = np.random.default_rng(4)
    pts = np.column_stack([rng.uniform(-0.5, 0.5, (7, 2)), np.full(7, -0.5)])
    nrm = np.tile([0.0, 0.0, 1.0], (7, 1))  # all push up from the bottom face
    assert quality(pts, nrm, 1.0, np.zeros(3)) < 0
    e = escape_wrench(contact_wrenches(pts, nrm, 1.0, np.zeros(3)))
    assert e[2] > 0.9  # escapes upward


def _rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_quality_invariant_under_rigid_motion():
    rng = np.random.default_rng(5)
    pts, nrm = _cube_layout()
    for _ in range(20):
        rot = _rotation(rng)
        t = rng.normal(size=3) * 10
        q0 = quality(pts, nrm, 2.0, np.zeros(3))
        q1 = quality(pts @ rot.T + t, nrm @ rot.T, 2.0, t)
        np.testing.assert_allclose(q1, q0, rtol=1e-12)


def test_quality_invariant_under_scaling_with_lam_one_over_rho():
    pts, nrm = _cube_layout()
    rho = np.sqrt(0.75)
    for s in (1e-3, 0.025, 1.0, 40.0):
        np.testing.assert_allclose(quality(pts * s, nrm, 1 / (rho * s), np.zeros(3)),
                                   quality(pts, nrm, 1 / rho, np.zeros(3)), rtol=1e-12)


def test_quality_non_decreasing_in_lam_for_form_closure():
    pts, nrm = _cube_layout()
    lams = np.geomspace(0.1, 1000, 40)
    q = np.array([quality(pts, nrm, lam, np.zeros(3)) for lam in lams])
    assert np.all(q > 0)
    assert np.all(np.diff(q) >= -1e-12)


def test_negative_quality_non_increasing_in_lam():
    # stretching the torque axes moves every hull point away from the origin
    pts, nrm = _cube_layout()
    pts, nrm = pts[:6].copy(), nrm[:6].copy()
    pts = np.vstack([pts, pts[:1]])
    nrm = np.vstack([nrm, nrm[:1]])
    q = np.array([quality(pts, nrm, lam, np.zeros(3)) for lam in np.geomspace(0.1, 100, 30)])
    assert np.all(q <= 0) and np.all(np.diff(q) <= 1e-12)


def test_rank_one_swaps_equal_fresh_evaluation():
    rng = np.random.default_rng(6)
    checked = 0
    for w in random_sets(seed=7, count=400):
        ainv = np.empty((7, 7))
        if wr._simplex_state(np.ascontiguousarray(w), ainv) != 1:
            continue
        gram = np.empty((7, 7))
        wr._gram_rows(ainv, gram)
        wn = np.linalg.norm(w, axis=1)
        for _ in range(5):
            wj = rng.normal(size=6) * np.abs(w).max()
            out = np.empty(7)
            wr._swap_qualities(ainv, gram, wn, wj, float(np.linalg.norm(wj)), out)
            for i in range(7):
                trial = w.copy()
                trial[i] = wj
                q = quality_of_wrenches(trial)
                if q > 0:
                    np.testing.assert_allclose(out[i], q, rtol=1e-8)
                    checked += 1
                else:
                    assert out[i] == -np.inf
    assert checked > 100


def test_capped_quality_against_lp_and_random_directions():
    rng = np.random.default_rng(8)
    pts, nrm = _cube_layout()
    for lam in (0.5, 1.0, 3.0):
        a = assess(pts, nrm, lam, np.zeros(3))
        w = contact_wrenches(pts, nrm, lam, np.zeros(3))
        assert a.quality <= a.quality_capped
        # every direction's support is at least Q_capped
        u = rng.normal(size=(20000, 6))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        h = np.maximum(u @ w.T, 0).sum(axis=1)
        assert h.min() >= a.quality_capped - 1e-12
        # the contacts produce Q_capped along -weakest but not 1 % more (LP over f in [0,1])
        target = -a.weakest_capped

        def feasible(s, w=w, target=target):
            res = linprog(np.zeros(7), A_eq=w.T, b_eq=s * target, bounds=[(0, 1)] * 7)
            return res.status == 0

        assert feasible(a.quality_capped * (1 - 1e-6))
        assert not feasible(a.quality_capped * 1.01)


def test_public_quality_capped_and_input_checks():
    pts, nrm = _cube_layout()
    assert quality_capped(pts, nrm, 1.0, np.zeros(3)) > quality(pts, nrm, 1.0, np.zeros(3))
    with pytest.raises(ValueError, match=r"\(k, 3\)"):
        quality(pts[:, :2], nrm, 1.0, np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        quality(pts * np.nan, nrm, 1.0, np.zeros(3))
    from fixverify.errors import OptionError

    with pytest.raises(OptionError):
        quality(pts, nrm, "auto", np.zeros(3))


def test_more_than_seven_contacts():
    pts, nrm = _cube_layout()
    pts2 = np.vstack([pts, [[0.1, -0.1, -0.5]]])
    nrm2 = np.vstack([nrm, [[0, 0, 1.0]]])
    w = contact_wrenches(pts2, nrm2, 1.0, np.zeros(3))
    q = quality_of_wrenches(w)
    np.testing.assert_allclose(q, np.min(-ConvexHull(w).equations[:, -1]), rtol=1e-12)
    assert q >= quality(pts, nrm, 1.0, np.zeros(3)) - 1e-12


def _moves_no_contact_into_its_pin(points, normals, motion, lam, reference):
    """Every contact point's velocity under the free motion has n . v >= 0 (it separates
    or slides): the motion is free of every contact, checked from its description."""
    points, normals = np.asarray(points, float), np.asarray(normals, float)
    d = np.asarray(motion.direction)
    if motion.kind == "translation":
        vel = np.broadcast_to(d, points.shape)
    else:
        vel = np.cross(d, points - np.asarray(motion.point)) + motion.pitch * d
    return np.einsum("ij,ij->i", vel, normals)


def test_free_motion_names_the_rotation_the_translation_or_nothing():
    from fixverify.geometry.wrench import free_motion

    rng = np.random.default_rng(5)
    # a turn about a vertical axis through (0.3, -0.2): four radial wall contacts of a pin
    # there and a plate's three rests and clamp, all rotated and moved rigidly
    pts = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0], [0, 0, 0.1], [0.4, -0.2, 0.05],
                    [0.3, -0.1, 0.05], [0.2, -0.2, 0.05], [0.3, -0.3, 0.05]], float)
    nrm = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0],
                    [-1, 0, 0], [0, -1, 0]], float)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    shift = rng.normal(size=3)
    m = free_motion(pts @ q.T + shift, nrm @ q.T, 1.3, shift)
    assert m.kind == "rotation" and m.both_ways
    axis = np.array([0.0, 0.0, 1.0]) @ q.T
    np.testing.assert_allclose(abs(np.dot(m.direction, axis)), 1.0, atol=1e-9)
    off = (np.asarray(m.point) - (np.array([0.3, -0.2, 0.0]) @ q.T + shift))
    np.testing.assert_allclose(off - (off @ axis) * axis, 0.0, atol=1e-9)  # on the pin's axis
    for sign in (1, -1):  # free both ways: no contact resists either sense
        v = _moves_no_contact_into_its_pin(pts @ q.T + shift, nrm @ q.T, m, 1.3, shift) * sign
        np.testing.assert_allclose(v, 0.0, atol=1e-9)
    # a cube pushed on every face but one: it lifts off that way (the contacts span 6-D,
    # so the motion is one way only), and the motion named moves no contact into its pin
    box_p = [[0, 0, -1], [0.5, 0.5, -1], [-0.5, 0.5, -1], [0, 0, 1], [-1, 0, 0], [1, 0, 0],
             [0, -1, 0], [0.5, -1, 0.5]]
    box_n = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
             [0, 1, 0]]
    m = free_motion(box_p, box_n, 1.0, [0, 0, 0])
    assert not m.both_ways
    v = _moves_no_contact_into_its_pin(box_p, box_n, m, 1.0, [0, 0, 0])
    assert np.all(v >= -1e-9) and v.max() > 1e-3  # every contact separates or slides
    # with nothing but translations free, it says translation
    slide_p = [[0, 0, -1], [0.5, 0.5, -1], [-0.5, 0.5, -1], [0, 0, 1], [0.5, -0.5, 1],
               [-1, 0.5, 0], [-1, -0.5, 0.5], [1, 0, 0]]
    slide_n = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, -1], [1, 0, 0], [1, 0, 0],
               [-1, 0, 0]]
    m = free_motion(slide_p, slide_n, 1.0, [0, 0, 0])
    assert m.kind == "translation" and m.both_ways
    np.testing.assert_allclose(m.direction, [0.0, 1.0, 0.0], atol=1e-9)
    # form closure leaves nothing free
    closed_p = [[0.5, 0.75, 0], [0.25, 0.25, 1], [0, 0.75, 0.75], [1, 0.25, 0.5],
                [0.75, 0, 0.25], [0.25, 1, 0.25], [0.25, 0, 0.75]]  # assess's example
    closed_n = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 1, 0]]
    assert wr.quality(closed_p, closed_n, 1.0, [0.5, 0.5, 0.5]) > 0
    assert free_motion(closed_p, closed_n, 1.0, [0.5, 0.5, 0.5]) is None


def test_enumerated_facets_give_qhulls_q_for_eight_to_ten_wrenches():
    """Up to ENUMERATED_HULL_MAX wrenches Q comes from the facets found by enumeration
    (wrench._facet_quality), not qhull: the same Q on random sets, on sets with a repeated
    wrench and on sets with four wrenches on one facet's hyperplane (a facet of more than
    six vertices)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(11)
    kinds = {0: 0, 1: 0, 2: 0}
    for trial in range(1500):
        k = int(rng.integers(8, wr.ENUMERATED_HULL_MAX + 1))
        kind = trial % 3
        w = rng.normal(size=(k, 6)) * rng.uniform(0.01, 100)
        if kind == 1:
            w[-1] = w[0]
        if kind == 2:
            u = rng.normal(size=6)
            u /= np.linalg.norm(u)
            w[:4] += np.outer(np.abs(w).max() - w[:4] @ u, u)
        w -= w.mean(axis=0) * rng.uniform(0.8, 1.0)  # the origin inside, or near a facet
        ref = max(0.0, float(np.min(-ConvexHull(w).equations[:, -1])))
        if ref <= 0.0:
            continue
        scale = float(np.max(np.linalg.norm(w, axis=1)))
        q = wr._facet_quality(np.ascontiguousarray(w), 1e-12 * scale)
        assert q >= 0.0 and abs(q - ref) <= 1e-12 * scale, (kind, q, ref)
        assert abs(quality_of_wrenches(w) - ref) <= 1e-12 * scale
        kinds[kind] += 1
    assert min(kinds.values()) > 300
