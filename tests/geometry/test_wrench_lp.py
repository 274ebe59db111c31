"""Q, Q_capped and the escape wrench for 7 to 20 contacts, against linear programs.

The references are independent of qhull and of the compiled kernels (HiGHS solves the
LPs, through fixverify.geometry.lp: linprog without its 2 ms a call):

* ray shooting, an LP: ``t(d) = max t`` with ``t d`` in the polytope (``conv(W)`` for Q,
  the zonotope ``{sum f_i w_i, 0 <= f <= 1}`` for Q_capped). The inscribed radius is
  ``min over unit d of t(d)``, attained along the normal of the nearest facet. So Q is exact
  when ``t`` along the direction Q reports equals Q (Q is a facet distance: an upper bound
  on the radius) and ``t(d) >= Q`` along random directions (no boundary is nearer);
* outside the hull, a separation certificate: with the escape direction u, every wrench has
  ``u . w_i >= d`` (the hull is at least d away) and the LP's nearest point of the hull on
  the ray along u is d away (it is at most d away), so ``Q = -d`` exactly;
* on the hull (degenerate sets): an LP says the origin is in the hull and the escape wrench
  supports it: ``Q = 0``.
"""

from __future__ import annotations

import numpy as np
import pytest

from fixverify.geometry.lp import linprog
from fixverify.geometry.wrench import (
    _capped,
    contact_wrenches,
    escape_wrench,
    quality_of_wrenches,
)

SETS = 3000
TOL = 1e-9


def _ray(w, d, capped=False):
    """max t with t d = sum f_i w_i, f in the simplex (or the unit box when capped)."""
    n = len(w)
    a = np.zeros((6 + (not capped), n + 1))
    a[:6, :n] = w.T
    a[:6, n] = -d
    b = np.zeros(len(a))
    if not capped:
        a[6, :n] = 1.0
        b[6] = 1.0
    c = np.zeros(n + 1)
    c[n] = -1.0
    bounds = [(0.0, 1.0 if capped else None)] * n + [(None, None)]
    r = linprog(c, A_eq=a, b_eq=b, bounds=bounds)
    assert r.status == 0, r.status
    return -r.fun


def _nearest_on_ray(w, u):
    """min t >= 0 with t u in conv(W) (None when the ray misses the hull)."""
    n = len(w)
    a = np.zeros((7, n + 1))
    a[:6, :n] = w.T
    a[:6, n] = -u
    a[6, :n] = 1.0
    b = np.zeros(7)
    b[6] = 1.0
    c = np.zeros(n + 1)
    c[n] = 1.0
    r = linprog(c, A_eq=a, b_eq=b, bounds=[(0.0, None)] * (n + 1))
    return r.fun if r.status == 0 else None


def _nearest_facet_normal(w):
    """Outward normal of the facet of conv(W) nearest the origin, for N == 7 from the
    simplex's own facets, else from qhull (either way only a direction to shoot along)."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(w).equations
    return eq[int(np.argmin(-eq[:, -1])), :6]


def _in_hull(w) -> bool:
    n = len(w)
    a = np.vstack([w.T, np.ones((1, n))])
    b = np.zeros(7)
    b[6] = 1.0
    return linprog(np.zeros(n), A_eq=a, b_eq=b, bounds=[(0.0, None)] * n).status == 0


def _box_contacts(rng, n):
    """n contacts on the faces of a 2 x 1.2 x 0.6 box, as 3-2-1 layouts put them."""
    half = np.array([1.0, 0.6, 0.3])
    pts, nrm = [], []
    for _ in range(n):
        ax = rng.integers(3)
        sg = rng.choice([-1.0, 1.0])
        p = rng.uniform(-1, 1, 3) * half
        p[ax] = sg * half[ax]
        nv = np.zeros(3)
        nv[ax] = -sg
        pts.append(p)
        nrm.append(nv)
    return contact_wrenches(np.array(pts), np.array(nrm), 1.0 / np.linalg.norm(half), np.zeros(3))


def _wrench_set(rng, k):
    """A seeded set: kinds cycle through box layouts, random wrenches, duplicates,
    rank-deficient sets (planar contacts) and sets with the origin on the hull."""
    n = int(rng.integers(7, 21))
    kind = k % 5
    if kind == 0:
        return "box", _box_contacts(rng, n)
    if kind == 1:
        w = rng.normal(size=(n, 6))
        return "random", w + rng.normal(size=6) * rng.uniform(0, 0.8)
    if kind == 2:
        w = _box_contacts(rng, n - 2)
        return "duplicates", np.vstack([w, w[:2]])
    if kind == 3:  # contacts in the plane z = 0 with normals in it: wrenches span 3-D
        ang = rng.uniform(0, 2 * np.pi, n)
        pts = np.c_[np.cos(ang), np.sin(ang), np.zeros(n)]
        return "planar", contact_wrenches(pts, -pts, 1.0, np.zeros(3))
    # the origin on the hull: every wrench on the side u . w >= 0, and the origin the
    # midpoint of w2 and (w0 + w1) / 2, three wrenches on the plane u . w = 0
    u = rng.normal(size=6)
    u /= np.linalg.norm(u)
    w = rng.normal(size=(n, 6))
    w += np.outer(np.abs(rng.normal(size=n)) - w @ u, u)
    w[:2] -= np.outer(w[:2] @ u, u)
    w[2] = -(w[0] + w[1]) / 2
    return "on_hull", w


def _check_quality(kind, w, rng):
    q = quality_of_wrenches(w)
    scale = np.max(np.linalg.norm(w, axis=1))
    if q > 0:
        e = escape_wrench(w)
        assert e is None, kind
        u = _nearest_facet_normal(w)
        assert abs(_ray(w, u) - q) <= TOL * scale, kind
        for d in rng.normal(size=(4, 6)):
            assert _ray(w, d / np.linalg.norm(d)) >= q - TOL * scale, kind
        return "inside"
    e = escape_wrench(w)
    assert e is not None and abs(np.linalg.norm(e) - 1.0) < 1e-12, kind
    assert np.min(w @ e) >= -TOL * scale, kind  # every contact pushes on one side
    if q < 0:
        if kind == "on_hull":
            assert -q <= TOL * scale
        lower = float(np.min(w @ e))  # the hull is at least this far along e
        upper = _nearest_on_ray(w, e)
        assert upper is not None, kind
        assert abs(lower + q) <= TOL * scale and abs(upper + q) <= TOL * scale, kind
        return "outside"
    assert _in_hull(w), kind  # Q == 0: the origin is on the hull (or the hull is flat)
    return "on_hull"


@pytest.mark.slow
def test_quality_matches_lp_on_3000_sets():
    rng = np.random.default_rng(20261216)
    seen = {}
    for k in range(SETS):
        kind, w = _wrench_set(rng, k)
        where = _check_quality(kind, w, rng)
        seen[(kind, where)] = seen.get((kind, where), 0) + 1
        seen[len(w)] = True
    # every kind of set and every size 7..20 was exercised, inside and outside
    assert all(n in seen for n in range(7, 21))
    assert seen.get(("box", "inside"), 0) > 100 and seen.get(("box", "outside"), 0) > 10
    assert seen.get(("random", "inside"), 0) > 50 and seen.get(("random", "outside"), 0) > 50
    assert seen.get(("duplicates", "inside"), 0) > 100
    assert seen.get(("planar", "on_hull"), 0) + seen.get(("planar", "outside"), 0) == SETS // 5
    # on the hull, Q is 0 up to rounding (the 7-contact kernel returns -|x| ~ 1e-16)
    assert seen.get(("on_hull", "on_hull"), 0) + seen.get(("on_hull", "outside"), 0) == SETS // 5
    assert seen.get(("on_hull", "inside"), 0) == 0


@pytest.mark.slow
@pytest.mark.parametrize("n", [7, 8, 12, 20])
def test_quality_capped_matches_lp(n):
    rng = np.random.default_rng(n)
    done = 0
    while done < 40:
        w = _box_contacts(rng, n)
        if quality_of_wrenches(w) <= 0:
            continue  # before _capped, which costs C(n, 5) SVDs
        qc, weakest = _capped(w)
        scale = np.max(np.linalg.norm(w, axis=1))
        # weakest is the perturbation resisted least: the facet is on the other side
        assert abs(_ray(w, -weakest, capped=True) - qc) <= TOL * scale
        for d in rng.normal(size=(4, 6)):
            assert _ray(w, d / np.linalg.norm(d), capped=True) >= qc - TOL * scale
        assert quality_of_wrenches(w) <= qc + TOL
        done += 1
