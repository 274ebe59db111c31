"""Wrench space: contact wrenches, the quality Q, the capped quality Q_capped, escape wrenches.

Conventions (docs/conventions.md):

* contact i pushes the part at ``p_i`` along the unit *inward* normal ``n_i``; its wrench is
  ``w_i = (n_i, lam * (p_i - c) x n_i)``;
* Q: forces with a sum of magnitudes <= 1, so the polytope is ``conv(w_1..w_k)``. If the
  origin is interior, Q is its distance to the nearest facet; otherwise Q is minus its
  distance to the hull (exact min-norm point, Wolfe's algorithm). Sets whose hull has no
  interior in 6-D get ``Q <= 0``, never an exception;
* Q_capped: each force in [0, 1], so the polytope is the zonotope ``{sum f_i w_i}``; its
  facets are normal to 5-subsets of the wrenches. ``Q <= Q_capped``.

The kernels here are compiled with numba: the planner evaluates hundreds of thousands of
7-sets per run, and a 7x7 elimination in Python would cost ~50 us against ~1 us compiled.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numba
import numpy as np

from ..errors import OptionError
from ..tolerances import (
    AFFINE_RTOL,
    MIN_NORM_RTOL,
    MIN_NORM_WEIGHT_TOL,
    MOTION_KIND_RTOL,
    QUALITY_ZERO_RTOL,
    ZONOTOPE_RANK_RTOL,
)

__all__ = [
    "FreeMotion",
    "WrenchQuality",
    "assess",
    "contact_wrenches",
    "escape_wrench",
    "free_motion",
    "quality",
    "quality_capped",
    "qualities_of_sets",
    "quality_of_wrenches",
]


# --------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _invert7(m, out):
    """Invert the 7x7 matrix ``m`` into ``out`` by Gauss-Jordan with partial pivoting.

    ``m`` is destroyed (callers pass scratch: no allocation on the hot path). The size is a
    compile-time constant so the loops unroll: 1.5x faster than the same code with runtime
    bounds (3.3 against 2.1 million inverses a second here). Returns False (``out``
    undefined) when a pivot is exactly zero.
    """
    for i in range(7):
        for j in range(7):
            out[i, j] = 1.0 if i == j else 0.0
    for col in range(7):
        piv = col
        best = abs(m[col, col])
        for r in range(col + 1, 7):
            v = abs(m[r, col])
            if v > best:
                best = v
                piv = r
        if best == 0.0:
            return False
        if piv != col:
            for j in range(7):
                t = m[col, j]
                m[col, j] = m[piv, j]
                m[piv, j] = t
                t = out[col, j]
                out[col, j] = out[piv, j]
                out[piv, j] = t
        inv_p = 1.0 / m[col, col]
        for j in range(7):
            m[col, j] *= inv_p
            out[col, j] *= inv_p
        for r in range(7):
            if r != col:
                f = m[r, col]
                for j in range(7):
                    m[r, j] -= f * m[col, j]
                    out[r, j] -= f * out[col, j]
    return True


@numba.njit(cache=True)
def _solve(a, b, x):
    """Solve the (n, n) system ``a x = b`` by Gaussian elimination; False if singular."""
    n = a.shape[0]
    m = a.copy()
    r = b.copy()
    for col in range(n):
        piv = col
        best = abs(m[col, col])
        for k in range(col + 1, n):
            v = abs(m[k, col])
            if v > best:
                best = v
                piv = k
        if best == 0.0:
            return False
        if piv != col:
            for j in range(n):
                t = m[col, j]
                m[col, j] = m[piv, j]
                m[piv, j] = t
            t = r[col]
            r[col] = r[piv]
            r[piv] = t
        for k in range(col + 1, n):
            f = m[k, col] / m[col, col]
            if f != 0.0:
                for j in range(col, n):
                    m[k, j] -= f * m[col, j]
                r[k] -= f * r[col]
    for i in range(n - 1, -1, -1):
        s = r[i]
        for j in range(i + 1, n):
            s -= m[i, j] * x[j]
        x[i] = s / m[i, i]
    return True


@numba.njit(cache=True)
def _min_norm_point(p, x):
    """Exact nearest point ``x`` (d,) of conv(p) (n, d) to the origin; returns its norm.

    Wolfe's algorithm (1976): finite, and each minor cycle solves the affine projection
    onto the active face exactly, so the result is exact to rounding.
    """
    n, d = p.shape
    norms2 = np.empty(n)
    maxn2 = 0.0
    i0 = 0
    for i in range(n):
        s = 0.0
        for k in range(d):
            s += p[i, k] * p[i, k]
        norms2[i] = s
        if s > maxn2:
            maxn2 = s
        if s < norms2[i0]:
            i0 = i
    if maxn2 == 0.0:
        for k in range(d):
            x[k] = 0.0
        return 0.0
    cap = min(n, d + 1) + 1
    act = np.empty(cap, np.int64)
    lam = np.empty(cap)
    mu = np.empty(cap)
    act[0] = i0
    lam[0] = 1.0
    na = 1
    for k in range(d):
        x[k] = p[i0, k]
    tol = MIN_NORM_RTOL * maxn2
    for _major in range(100 * n + 100):
        xx = 0.0
        for k in range(d):
            xx += x[k] * x[k]
        jbest = -1
        best = np.inf
        for j in range(n):
            s = 0.0
            for k in range(d):
                s += x[k] * p[j, k]
            if s < best:
                best = s
                jbest = j
        if best >= xx - tol:
            break
        present = False
        for a in range(na):
            if act[a] == jbest:
                present = True
        if present or na >= cap:
            break
        act[na] = jbest
        lam[na] = 0.0
        na += 1
        for _minor in range(cap + 2):
            # Affine min-norm point of the active points: [P P^T 1; 1^T 0][mu; s] = [0; 1].
            m = np.empty((na + 1, na + 1))
            rhs = np.zeros(na + 1)
            for a in range(na):
                for b in range(na):
                    s = 0.0
                    for k in range(d):
                        s += p[act[a], k] * p[act[b], k]
                    m[a, b] = s
                m[a, na] = 1.0
                m[na, a] = 1.0
            m[na, na] = 0.0
            rhs[na] = 1.0
            sol = np.empty(na + 1)
            if not _solve(m, rhs, sol):
                # Active points affinely dependent: cannot happen in exact arithmetic.
                # Drop the newest point and stop improving.
                na -= 1
                break
            allpos = True
            for a in range(na):
                mu[a] = sol[a]
                if mu[a] <= MIN_NORM_WEIGHT_TOL:
                    allpos = False
            if allpos:
                for a in range(na):
                    lam[a] = mu[a]
                break
            theta = 1.0
            for a in range(na):
                if mu[a] <= MIN_NORM_WEIGHT_TOL:
                    den = lam[a] - mu[a]
                    if den > 0.0:
                        t = lam[a] / den
                        if t < theta:
                            theta = t
            keep = 0
            for a in range(na):
                v = lam[a] + theta * (mu[a] - lam[a])
                if v > MIN_NORM_WEIGHT_TOL:
                    act[keep] = act[a]
                    lam[keep] = v
                    keep += 1
            if keep == 0:
                keep = 1
                lam[0] = 1.0
            na = keep
            s = 0.0
            for a in range(na):
                s += lam[a]
            for a in range(na):
                lam[a] /= s
        for k in range(d):
            x[k] = 0.0
        for a in range(na):
            for k in range(d):
                x[k] += lam[a] * p[act[a], k]
    xx = 0.0
    for k in range(d):
        xx += x[k] * x[k]
    return np.sqrt(xx)


@numba.njit(cache=True)
def _simplex_state(w, ainv):
    """Factor the 7-set ``w`` (7, 6): fill ``ainv`` (7, 7) = inverse of [w^T; 1^T].

    Row k of ``ainv`` holds the gradient (first 6 entries) and the value at the origin
    (last entry) of the k-th barycentric coordinate. Returns 1 when the set spans 6-D and
    the origin is strictly inside (form closure), 0 when it spans 6-D but the origin is not
    inside, -1 when it does not span 6-D (or the matrix is singular).
    """
    return _simplex_state_s(w, ainv, np.empty((7, 7)))


@numba.njit(cache=True)
def _simplex_state_s(w, ainv, a):
    """:func:`_simplex_state` with caller-provided (7, 7) scratch ``a``.

    On return ``a[0, 0]`` holds the interior quality min_k beta_k / |g_k| when the status
    is 1 (form closure); the rest of ``a`` is scratch.
    """
    scale = 0.0
    for k in range(7):
        s = 0.0
        for r in range(6):
            a[r, k] = w[k, r]
            s += w[k, r] * w[k, r]
        a[6, k] = 1.0
        if s > scale:
            scale = s
    scale = np.sqrt(scale)
    if not _invert7(a, ainv):
        return -1
    inside = True
    q = np.inf
    for k in range(7):
        g2 = 0.0
        for r in range(6):
            g2 += ainv[k, r] * ainv[k, r]
        if g2 == 0.0:
            return -1
        g = np.sqrt(g2)
        # height of vertex k over its opposite facet is 1/|g_k|
        if 1.0 / g < AFFINE_RTOL * scale:
            return -1
        if ainv[k, 6] <= 0.0:
            inside = False
        elif ainv[k, 6] / g < q:
            q = ainv[k, 6] / g
    a[0, 0] = q  # the interior quality, for callers that want it without recomputing
    return 1 if inside else 0


@numba.njit(cache=True)
def _nearest_facet(ainv):
    """The vertex k of a form-closure 7-set whose opposite facet is nearest the origin
    (Q = beta_k / |g_k|, rows of ``ainv`` as in ``_simplex_state``).

    Replacing any member by a wrench x leaves Q at most max(Q, n . x) with n that facet's
    outward unit normal (the new set's support in direction n), and n . x = Q -
    lambda_k(x) / |g_k|, lambda_k(x) = g_k . x + beta_k. So a swap gains more than ``g``
    only when lambda_k(x) < -g |g_k|: a candidate on the inner side of the nearest facet's
    plane gains nothing, whichever member it replaces. The planner's sweep
    (``fixverify.planning.search._sweep_kernel``) skips those when only gains above
    ``min_gain`` |Q| count (refinement), testing at half of it so that rounding
    of lambda cannot skip a swap the full evaluation would take: the plans are the same as
    without the test, and the default cube plan's refinement takes 0.55 of the time.
    """
    best = np.inf
    kb = 0
    for k in range(7):
        g2 = 0.0
        for r in range(6):
            g2 += ainv[k, r] * ainv[k, r]
        v = ainv[k, 6] / np.sqrt(g2)
        if v < best:
            best = v
            kb = k
    return kb


@numba.njit(cache=True)
def _interior_quality(ainv):
    """Q of a form-closure 7-set from its factor: min over facets of beta_k / |g_k|."""
    k = _nearest_facet(ainv)
    g2 = 0.0
    for r in range(6):
        g2 += ainv[k, r] * ainv[k, r]
    return ainv[k, 6] / np.sqrt(g2)


@numba.njit(cache=True)
def _quality7(w):
    """Exact signed Q of the 7-set ``w`` (7, 6)."""
    return _quality7_s(w, np.empty((7, 7)), np.empty((7, 7)))


@numba.njit(cache=True)
def _quality7_s(w, ainv, a):
    """:func:`_quality7` with caller-provided (7, 7) scratch ``ainv`` and ``a``."""
    status = _simplex_state_s(w, ainv, a)
    if status == 1:
        return a[0, 0]  # min over facets of beta_k / |g_k|, left there by _simplex_state_s
    x = np.empty(6)
    d = _min_norm_point(w, x)
    return -d if d > 0.0 else 0.0


@numba.njit(cache=True)
def _objective7_s(w, ainv, a, big):
    """The search's objective for the 7-set ``w`` (7, 6): Q, except that sets whose hull has
    no interior in 6-D (Q <= 0 by definition, a plateau the search cannot leave) rank below
    every full-rank set, by how far they are from full rank.

    Full rank: Q itself, in [-big, Q_max] (``big`` >= every wrench norm of the part, so
    -Q_max <= ... and any distance to the hull is <= big). Affine rank r < 7 of
    [w^T; 1^T]: ``-big (8 - r) - d``, d the distance from the origin to the hull, so a swap
    that raises the rank is a strict gain and, at equal rank, one that brings the hull
    closer to the origin is too. ``ainv`` and ``a`` are (7, 7) scratch.
    """
    status = _simplex_state_s(w, ainv, a)
    if status == 1:
        return a[0, 0]
    x = np.empty(6)
    d = _min_norm_point(w, x)
    if status == 0:
        return -d
    for k in range(7):
        for r in range(6):
            a[r, k] = w[k, r]
        a[6, k] = 1.0
    s = np.linalg.svd(a)[1]
    rank = 0
    for k in range(7):
        if s[k] > AFFINE_RTOL * s[0]:
            rank += 1
    return -big * (8 - rank) - d


@numba.njit(cache=True)
def _quality7_batch(sets, out):
    """Q of many 7-sets: ``sets`` (m, 7, 6) -> ``out`` (m,)."""
    ainv = np.empty((7, 7))
    a = np.empty((7, 7))
    for i in range(sets.shape[0]):
        out[i] = _quality7_s(sets[i], ainv, a)


@numba.njit(cache=True)
def _gram_rows(ainv, gram):
    """Gram matrix (7, 7) of the barycentric gradients (first 6 columns of ``ainv``)."""
    for a in range(7):
        for b in range(a, 7):
            s = 0.0
            for r in range(6):
                s += ainv[a, r] * ainv[b, r]
            gram[a, b] = s
            gram[b, a] = s


@numba.njit(cache=True)
def _swap_qualities(ainv, gram, wnorm, wj, wj_norm, out):
    """Q after replacing each member of a form-closure 7-set by the wrench ``wj`` (6,).

    Replacing vertex i changes one column of A = [W^T; 1^T], a rank-one update
    (Sherman-Morrison): with y = A^-1 [wj; 1], the new barycentric rows are
    R_k - (y_k / y_i) R_i (k != i) and R_i / y_i. Their values at the origin and their
    gradient norms follow from the current rows and their Gram matrix in O(7) each, so
    all seven swaps cost ~250 flops against ~7 x 700 for seven fresh factorisations.

    ``out[i]`` is the exact Q of the swapped set when it is form closure, and -inf when it
    is not (its negative Q is then not computed: callers with a positive current Q only
    need to know it is worse).
    """
    y = np.empty(7)
    for k in range(7):
        s = ainv[k, 6]
        for r in range(6):
            s += ainv[k, r] * wj[r]
        y[k] = s
    for i in range(7):
        yi = y[i]
        out[i] = -np.inf
        if yi <= 0.0:
            # new barycentric value of vertex i at the origin, beta_i / y_i, is not > 0
            continue
        scale = wj_norm
        for k in range(7):
            if k != i and wnorm[k] > scale:
                scale = wnorm[k]
        q = np.inf
        ok = True
        for k in range(7):
            if k == i:
                b = ainv[i, 6] / yi
                g2 = gram[i, i] / (yi * yi)
            else:
                t = y[k] / yi
                b = ainv[k, 6] - t * ainv[i, 6]
                g2 = gram[k, k] - 2.0 * t * gram[k, i] + t * t * gram[i, i]
            if b <= 0.0 or g2 <= 0.0:
                ok = False
                break
            g = np.sqrt(g2)
            if 1.0 / g < AFFINE_RTOL * scale:
                ok = False
                break
            v = b / g
            if v < q:
                q = v
        if ok:
            out[i] = q


# --------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------


def _as_array(x, shape_tail, name):
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != len(shape_tail) + 1 or a.shape[1:] != shape_tail:
        want = "(k, " + ", ".join(str(s) for s in shape_tail) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def _lam_value(lam) -> float:
    if isinstance(lam, str):
        raise OptionError(
            f"lam={lam!r}: this function needs a number; 'auto' is resolved from the mesh "
            "by fixverify.plan (Plan.lam holds the value it used)"
        )
    v = float(lam)
    if not np.isfinite(v) or v <= 0.0:
        raise OptionError(f"lam must be a positive number, got {lam!r}")
    return v


def contact_wrenches(points, normals, lam: float, reference) -> np.ndarray:
    """Wrenches of unit pushes at the contacts.

    Parameters
    ----------
    points : (k, 3) float
        Contact points.
    normals : (k, 3) float
        Unit inward normals (the direction each contact pushes the part).
    lam : float
        Torque weight, in 1/length units of the points.
    reference : (3,) float
        Point about which torques are taken (the centre of mass).

    Returns
    -------
    wrenches : (k, 6) float
        ``(n_i, lam * (p_i - reference) x n_i)``.

    Examples
    --------
    >>> from fixverify import contact_wrenches
    >>> contact_wrenches([[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]], 2.0, [0.0, 0.0, 0.0])
    array([[0., 1., 0., 0., 0., 2.]])
    """
    p = _as_array(points, (3,), "points")
    n = _as_array(normals, (3,), "normals")
    if p.shape != n.shape:
        raise ValueError(f"points {p.shape} and normals {n.shape} differ in shape")
    c = np.asarray(reference, dtype=np.float64)
    if c.shape != (3,):
        raise ValueError(f"reference must have shape (3,), got {c.shape}")
    lam_v = _lam_value(lam)
    return np.hstack([n, lam_v * np.cross(p - c, n)])


def _zonotope_facets(w: np.ndarray):
    """Unit facet normals (m, 6) of the zonotope generated by ``w`` (k, 6)."""
    k = w.shape[0]
    if k < 5:
        return np.zeros((0, 6))
    subsets = np.array(list(itertools.combinations(range(k), 5)))
    _, s, vt = np.linalg.svd(w[subsets], full_matrices=True)
    spans = s[:, 4] >= ZONOTOPE_RANK_RTOL * s[:, 0]
    return vt[spans, 5, :]


def _rank6(w: np.ndarray) -> bool:
    if w.shape[0] < 6:
        return False
    s = np.linalg.svd(w, compute_uv=False)
    return bool(s[5] >= ZONOTOPE_RANK_RTOL * s[0])


def _capped(w: np.ndarray):
    """(Q_capped, weakest perturbation direction or None)."""
    if not _rank6(w):
        return 0.0, None
    normals = _zonotope_facets(w)
    proj = w @ normals.T  # (k, m)
    h_plus = np.maximum(proj, 0.0).sum(axis=0)
    h_minus = np.maximum(-proj, 0.0).sum(axis=0)
    both = np.concatenate([h_plus, h_minus])
    dirs = np.concatenate([normals, -normals])
    i = int(np.argmin(both))
    # The contacts produce at most h along the outward facet normal u, so the
    # perturbation they fail to cancel first is -u.
    return float(both[i]), -dirs[i]


#: Up to this many wrenches, Q of a hull that holds the origin comes from its facets found
#: by enumeration (:func:`_facet_quality`, C(k, 6) hyperplanes: 84 for nine) rather than
#: from qhull, whose setup costs ~0.1 ms a set: the hole and base layouts ask it of some
#: 20,000 sets of eight and nine wrenches a plan.
ENUMERATED_HULL_MAX = 10


@numba.njit(cache=True, nogil=True)
def _hyperplane(d, n) -> bool:
    """The unit normal ``n`` (6,) of the hyperplane spanned by the five edges ``d`` (5, 6)
    (overwritten): Gaussian elimination with complete pivoting, the free unknown set to 1.
    False when a pivot falls below AFFINE_RTOL of the largest entry (the edges span no
    hyperplane)."""
    perm = np.arange(6)
    big = 0.0
    for i in range(5):
        for j in range(6):
            big = max(big, abs(d[i, j]))
    for c in range(5):
        pr, pc, piv = c, c, 0.0
        for r in range(c, 5):
            for j in range(c, 6):
                if abs(d[r, j]) > piv:
                    pr, pc, piv = r, j, abs(d[r, j])
        if not piv > AFFINE_RTOL * big:
            return False
        for j in range(6):
            d[c, j], d[pr, j] = d[pr, j], d[c, j]
        for r in range(5):
            d[r, c], d[r, pc] = d[r, pc], d[r, c]
        perm[c], perm[pc] = perm[pc], perm[c]
        for r in range(c + 1, 5):
            f = d[r, c] / d[c, c]
            for j in range(c, 6):
                d[r, j] -= f * d[c, j]
    x = np.empty(6)
    x[5] = 1.0
    for i in range(4, -1, -1):
        acc = d[i, 5]
        for j in range(i + 1, 5):
            acc += d[i, j] * x[j]
        x[i] = -acc / d[i, i]
    norm = 0.0
    for j in range(6):
        norm += x[j] * x[j]
    norm = math.sqrt(norm)
    for j in range(6):
        n[perm[j]] = x[j] / norm
    return True


@numba.njit(cache=True, nogil=True)
def _facet_quality(w, side_tol):
    """Q of the hull of ``w`` (k, 6), k > 7, that holds the origin: the least distance from
    it to a facet, each facet found as the hyperplane through six of the wrenches that has
    every wrench on one side (within ``side_tol``); six that span no hyperplane
    (:func:`_hyperplane`) are passed over. Returns -1.0 when fewer than seven facets were
    found (too thin a hull to trust this: the caller asks qhull)."""
    k = w.shape[0]
    idx = np.arange(6)
    d = np.empty((5, 6))
    n = np.empty(6)
    best = np.inf
    facets = 0
    while True:
        for i in range(5):
            for j in range(6):
                d[i, j] = w[idx[i + 1], j] - w[idx[0], j]
        if _hyperplane(d, n):
            off = 0.0
            for j in range(6):
                off += n[j] * w[idx[0], j]
            above = False
            below = False
            for r in range(k):
                h = -off
                for j in range(6):
                    h += n[j] * w[r, j]
                if h > side_tol:
                    above = True
                elif h < -side_tol:
                    below = True
                if above and below:
                    break
            if not (above and below):
                facets += 1
                dist = -off if above else off  # the origin's distance inside this facet
                if dist < best:
                    best = dist
        i = 5  # the next 6-subset in lexicographic order
        while i >= 0 and idx[i] == k - 6 + i:
            i -= 1
        if i < 0:
            break
        idx[i] += 1
        for j in range(i + 1, 6):
            idx[j] = idx[j - 1] + 1
    if facets < 7:
        return -1.0
    return max(0.0, best)


def _positive_hull_quality(w: np.ndarray, scale: float) -> float:
    """Q for more than seven wrenches whose hull contains the origin (``scale``: the
    largest wrench norm): from the enumerated facets up to ENUMERATED_HULL_MAX wrenches,
    else (or when that finds too few) qhull's."""
    from scipy.spatial import ConvexHull, QhullError

    if w.shape[0] <= ENUMERATED_HULL_MAX:
        q = _facet_quality(np.ascontiguousarray(w, dtype=np.float64), QUALITY_ZERO_RTOL * scale)
        if q >= 0.0:
            return float(q)
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    return float(max(0.0, np.min(-hull.equations[:, -1])))


def quality_of_wrenches(wrenches) -> float:
    """Exact signed quality Q of a set of wrenches.

    Parameters
    ----------
    wrenches : (k, 6) float
        Contact wrenches, k >= 1.

    Returns
    -------
    float
        Distance from the origin to the boundary of conv(wrenches) when the origin is
        interior (form closure); otherwise minus the distance from the origin to the hull
        (0 when the origin lies on it or the hull has no interior).
    """
    w = _as_array(wrenches, (6,), "wrenches")
    if w.shape[0] == 0:
        raise ValueError("wrenches must contain at least one wrench, got shape (0, 6)")
    return float(qualities_of_sets(w[None])[0])


@numba.njit(cache=True, nogil=True)
def _min_norm_batch(sets, out):
    """Distance from the origin to the hull of each set: ``sets`` (m, k, 6) -> ``out``."""
    x = np.empty(6)
    for i in range(sets.shape[0]):
        out[i] = _min_norm_point(sets[i], x)


def qualities_of_sets(sets) -> np.ndarray:
    """:func:`quality_of_wrenches` of each of many sets of as many wrenches, in one call.

    The same numbers as one call a set, without its per-call cost (a layout asks Q of
    some 20,000 sets of eight or nine wrenches a plan).

    Parameters
    ----------
    sets : (m, k, 6) float
        m sets of k >= 1 wrenches.

    Returns
    -------
    (m,) float
        Q of each set.

    Examples
    --------
    >>> import numpy as np
    >>> from fixverify.geometry.wrench import qualities_of_sets, quality_of_wrenches
    >>> rng = np.random.default_rng(0)
    >>> sets = rng.normal(size=(5, 8, 6))
    >>> bool(np.all(qualities_of_sets(sets) == [quality_of_wrenches(w) for w in sets]))
    True
    """
    w = np.asarray(sets, dtype=np.float64)
    if w.ndim != 3 or w.shape[2] != 6 or w.shape[1] == 0:
        raise ValueError(f"sets must have shape (m, k, 6) with k >= 1, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("sets contain NaN or infinite values")
    w = np.ascontiguousarray(w)
    m, k = w.shape[:2]
    scale = np.max(np.linalg.norm(w, axis=2), axis=1)
    q = np.empty(m)
    if k == 7:
        _quality7_batch(w, q)
    else:
        d = np.empty(m)
        _min_norm_batch(w, d)
        q = np.where(d > 0.0, -d, 0.0)
        on = np.nonzero(d <= AFFINE_RTOL * scale)[0]  # the origin on or in the hull
        if k > 7 and len(on):
            s = np.linalg.svd(w[on], compute_uv=False)
            for i in on[s[:, 5] >= ZONOTOPE_RANK_RTOL * s[:, 0]]:
                q[i] = _positive_hull_quality(w[i], float(scale[i]))
    return np.where(np.abs(q) <= QUALITY_ZERO_RTOL * scale, 0.0, q)


def escape_wrench(wrenches) -> np.ndarray | None:
    """A unit perturbation wrench the contacts cannot resist, or None under form closure.

    Parameters
    ----------
    wrenches : (k, 6) float

    Returns
    -------
    (6,) float or None
        ``u`` with ``u . w_i >= 0`` for every contact: contact wrenches only reach the
        half-space ``u . w >= 0``, so a push of the part along ``+u`` is never cancelled
        (the part escapes along it). From the min-norm point when the origin is outside
        the hull; from the null space or a supporting facet when it is on it.

    Examples
    --------
    Two pushes along +x and +y leave the part free to move along -x, -y (and more):

    >>> import numpy as np
    >>> from fixverify import contact_wrenches, escape_wrench
    >>> w = contact_wrenches([[0, 0, 0], [0, 0, 0]], [[1, 0, 0], [0, 1, 0]], 1.0, [0, 0, 0])
    >>> u = escape_wrench(w)
    >>> bool(np.all(w @ u >= -1e-12)), round(float(np.linalg.norm(u)), 6)
    (True, 1.0)
    """
    w = np.ascontiguousarray(_as_array(wrenches, (6,), "wrenches"))
    if quality_of_wrenches(w) > 0:
        return None
    x = np.empty(6)
    d = float(_min_norm_point(w, x))
    scale = float(np.max(np.linalg.norm(w, axis=1)))
    if d > AFFINE_RTOL * scale:
        return x / d
    _, s, vt = np.linalg.svd(w, full_matrices=True)
    rank = int(np.sum(s >= ZONOTOPE_RANK_RTOL * s[0])) if s.size else 0
    if rank < 6:
        u = vt[-1]
        return u if np.sum(w @ u) >= 0 else -u
    from scipy.spatial import ConvexHull

    hull = ConvexHull(w)
    f = int(np.argmax(hull.equations[:, -1]))  # facet with offset ~ 0 (origin on it)
    return -hull.equations[f, :6]


@dataclass(frozen=True)
class FreeMotion:
    """A motion of the part that no contact of a set resists (a twist, in the contacts'
    frame): ``kind`` "translation" along ``direction``, "rotation" about the axis through
    ``point`` along ``direction``, or "screw" (that axis, ``pitch`` length per radian).
    ``both_ways``: the contacts let the reverse motion free too (the wrenches do not span
    6-D, so the twist is in their null space); else only this way (each contact separates
    or slides, the part lifts off)."""

    kind: str
    direction: tuple[float, float, float]
    point: tuple[float, float, float] | None
    pitch: float
    both_ways: bool

    def describe(self, unit: str = "m", scale: float = 1.0) -> str:
        """One phrase, lengths in ``unit`` (``scale`` metres per unit)."""
        d = ", ".join(f"{x:.3g}" for x in self.direction)
        way = ", both ways" if self.both_ways else ", one way (the part lifts off)"
        if self.kind == "translation":
            return f"translation along ({d}){way}"
        p = ", ".join(f"{x / scale:.4g}" for x in self.point)
        what = f"rotation about the axis through ({p}) {unit} along ({d})"
        if self.kind == "screw":
            what = what.replace("rotation", "screw motion", 1) + f", pitch {self.pitch / scale:.3g} {unit}/rad"
        return what + way

    def as_dict(self, scale: float = 1.0) -> dict:
        return {"kind": self.kind, "direction": list(self.direction),
                "point": None if self.point is None else [x / scale for x in self.point],
                "pitch": self.pitch / scale, "both_ways": self.both_ways}


def free_motion(points, normals, lam: float, reference) -> FreeMotion | None:
    """The motion a contact set leaves free, or None under form closure.

    Parameters
    ----------
    points, normals : (k, 3) float
        Contact points and unit inward normals.
    lam : float
    reference : (3,) float

    Returns
    -------
    FreeMotion or None
        From the wrenches' null space when they do not span 6-D (a motion free both ways),
        else from the escape wrench ``u`` (:func:`escape_wrench`): the twist ``(v, omega) =
        (u[:3], lam u[3:])`` at ``reference`` moves every contact point along its normal or
        across it, never into its pin (``n_i . (v + omega x (p_i - c)) = u . w_i >= 0``).

    Examples
    --------
    Three rests under a plate, a clamp on top and a round pin's four wall contacts in a
    hole at (1, 0): nothing stops the plate turning about the pin.

    >>> from fixverify import free_motion
    >>> pts = [[-1, -1, 0], [1, -1, 0], [0, 1, 0], [0, 0, 0.1], [1.1, 0, 0.05],
    ...        [1, 0.1, 0.05], [0.9, 0, 0.05], [1, -0.1, 0.05]]
    >>> nrm = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0],
    ...        [-1, 0, 0], [0, -1, 0]]
    >>> free_motion(pts, nrm, 1.0, [0, 0, 0.05]).describe()
    'rotation about the axis through (1, 0, 0.05) m along (0, 0, 1), both ways'
    """
    w = contact_wrenches(points, normals, lam, reference)
    if quality_of_wrenches(w) > 0:
        return None
    lam_v = _lam_value(lam)
    _, s, vt = np.linalg.svd(w, full_matrices=True)
    rank = int(np.sum(s >= ZONOTOPE_RANK_RTOL * s[0])) if s.size else 0
    both = rank < 6
    u = vt[-1] if both else escape_wrench(w)
    if both and u[int(np.argmax(np.abs(u)))] < 0:
        u = -u  # a canonical sign for a motion free both ways
    v, omega = u[:3], lam_v * u[3:]
    c = np.asarray(reference, dtype=np.float64)
    if np.linalg.norm(omega) / lam_v <= MOTION_KIND_RTOL * np.linalg.norm(v):
        return FreeMotion("translation", _clean(v / np.linalg.norm(v)), None, 0.0, both)
    w2 = float(omega @ omega)
    axis = omega / np.sqrt(w2)
    if both and axis[int(np.argmax(np.abs(axis)))] < 0:
        axis = -axis
    pitch = float(omega @ v) / w2
    point = c + np.cross(omega, v) / w2
    kind = "rotation" if abs(pitch) * lam_v <= MOTION_KIND_RTOL else "screw"
    return FreeMotion(kind, _clean(axis), _clean(point, 1e-12 / lam_v), pitch if kind == "screw" else 0.0,
                      both)


def _clean(x: np.ndarray, atol: float = 1e-12) -> tuple[float, float, float]:
    """``x`` as a tuple with rounding-level components zeroed (no -0.0, no 3e-17)."""
    return tuple(float(a) + 0.0 if abs(a) > atol else 0.0 for a in x)


@dataclass(frozen=True)
class WrenchQuality:
    """Everything wrench space says about one contact set."""

    quality: float
    quality_capped: float
    form_closure: bool
    escape: np.ndarray | None  # (6,) unit, present when not form closure
    weakest_capped: np.ndarray | None  # (6,) unit perturbation resisted least (capped)


def assess(points, normals, lam: float, reference) -> WrenchQuality:
    """Q, Q_capped, form closure and the escape / weakest directions of a contact set.

    Parameters
    ----------
    points : (k, 3) float
    normals : (k, 3) float, unit inward
    lam : float
    reference : (3,) float

    Returns
    -------
    WrenchQuality

    Examples
    --------
    >>> from fixverify import assess
    >>> points = [[0.5, 0.75, 0], [0.25, 0.25, 1], [0, 0.75, 0.75], [1, 0.25, 0.5],
    ...           [0.75, 0, 0.25], [0.25, 1, 0.25], [0.25, 0, 0.75]]
    >>> normals = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0],
    ...            [0, 1, 0]]
    >>> wq = assess(points, normals, 1.0, [0.5, 0.5, 0.5])
    >>> wq.form_closure, wq.quality <= wq.quality_capped, wq.escape is None
    (True, True, True)
    """
    w = contact_wrenches(points, normals, lam, reference)
    q = quality_of_wrenches(w)
    qc, weakest = _capped(w)
    closure = q > 0.0
    return WrenchQuality(
        quality=q,
        quality_capped=qc if closure else 0.0,
        form_closure=closure,
        escape=None if closure else escape_wrench(w),
        weakest_capped=weakest if closure else None,
    )


def quality(points, normals, lam: float, reference) -> float:
    """Signed quality Q of frictionless contacts (docs/conventions.md, paper eq. 2-4).

    Parameters
    ----------
    points : (k, 3) float
        Contact points.
    normals : (k, 3) float
        Unit inward normals.
    lam : float
        Torque weight in 1/length units (a plan's ``lam``).
    reference : (3,) float
        Centre of mass.

    Returns
    -------
    float
        Q > 0 for form closure (largest perturbation wrench resisted in every direction),
        Q <= 0 otherwise. Never raises on degenerate sets.

    Examples
    --------
    Seven contacts on the faces of a unit cube, torques about its centre:

    >>> import numpy as np
    >>> from fixverify import quality
    >>> points = [[0.5, 0.75, 0], [0.25, 0.25, 1], [0, 0.75, 0.75], [1, 0.25, 0.5],
    ...           [0.75, 0, 0.25], [0.25, 1, 0.25], [0.25, 0, 0.75]]
    >>> normals = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0],
    ...            [0, 1, 0]]
    >>> round(quality(points, normals, 1.0, [0.5, 0.5, 0.5]), 4)
    0.0481
    >>> quality(points[:6], normals[:6], 1.0, [0.5, 0.5, 0.5]) <= 0   # six cannot hold
    True
    """
    return quality_of_wrenches(contact_wrenches(points, normals, lam, reference))


def capped_capacity(wrenches, direction, groups=None, load=None) -> float | None:
    """How hard the part can be pushed along ``direction`` before force-capped contacts
    give: the largest ``m`` with ``sum f_i w_i = -(m u + load)``, each ``0 <= f_i <= 1``
    and, for contacts sharing a fixture (``groups``: one label per contact), their sum
    at most 1. Along the weakest capped direction of the contacts' own set it is Q_capped.

    Parameters
    ----------
    wrenches : (k, 6) float
        Unit-push contact wrenches (lam metric, units of F).
    direction : (6,) float
        The perturbation ``u``.
    groups : (k,) int, optional
    load : (6,) float, optional
        A wrench acting with the push (the weight), in the same units.

    Returns
    -------
    float or None
        ``m`` (inf when unbounded), or None when the contacts cannot balance the load.
    """
    from scipy.optimize import linprog

    w = _as_array(wrenches, (6,), "wrenches")
    u = np.asarray(direction, dtype=np.float64).reshape(6)
    k = len(w)
    rhs = -(np.zeros(6) if load is None else np.asarray(load, dtype=np.float64).reshape(6))
    a_ub = b_ub = None
    if groups is not None:
        labels = np.asarray(groups).reshape(-1)
        shared = [g for g in np.unique(labels) if np.sum(labels == g) > 1]
        if shared:
            a_ub = np.array([np.append(labels == g, False) for g in shared], dtype=np.float64)
            b_ub = np.ones(len(shared))
    res = linprog(np.append(np.zeros(k), -1.0), A_ub=a_ub, b_ub=b_ub,
                  A_eq=np.hstack([w.T, u[:, None]]), b_eq=rhs,
                  bounds=[(0.0, 1.0)] * k + [(0.0, None)], method="highs")
    if res.status == 3:
        return float("inf")
    return float(res.x[-1]) if res.status == 0 else None


def quality_capped(points, normals, lam: float, reference) -> float:
    """Q_capped: the inscribed-ball radius of the zonotope ``{sum f_i w_i : 0 <= f_i <= 1}``.

    Same parameters as :func:`quality`. Zero when the set is not form closure.
    """
    return assess(points, normals, lam, reference).quality_capped
