"""Locating accuracy: how far a locator error moves the part (Asada and By 1985).

Six locators touch the part at ``p_i`` with unit inward normals ``n_i``. A small rigid
motion of the part, the twist ``dq = (dx, dtheta)`` about the centre of mass ``c``, moves
contact i along its normal by ``n_i . dx + ((p_i - c) x n_i) . dtheta``: the rows of the
*locator matrix* ``G`` (6 x 6) are ``(n_i, (p_i - c) x n_i)``. A locator that stands
``dh_i`` proud of nominal (along its inward normal) therefore moves the part by
``dq = G^-1 dh``, and a point ``v`` of the part by ``dx + dtheta x (v - c)``. The locators
determine the pose uniquely exactly when G is invertible; the other contacts (clamps) only
hold the part against them.

Reported per unit of locator error:

* **worst displacement**: the largest displacement of any point of the part when every
  locator is off by at most 1 (``|dh_i| <= 1``). The displacement is convex in ``v`` and in
  ``dh``, so the maximum is at a vertex of the part's convex hull and at a corner of the box
  of errors (64 sign patterns, 32 up to symmetry): exact;
* **RMS displacement**: the root mean square, over the part's vertices, of the expected
  displacement when the locator errors are independent with unit variance:
  ``sqrt(mean_v ||J_v G^-1||_F^2)``;
* **D-optimality**: ``det(G~^T G~)`` with the torque columns of ``G`` divided by ``rho``
  (unit-free; larger is better), the criterion of M. Y. Wang (2000).

Lengths are in whatever unit the points are given; the per-unit figures are ratios.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

__all__ = ["Accuracy", "accuracy", "amplification", "choose_locators", "locator_matrix"]

#: A locator matrix whose unit-free condition number exceeds this does not determine the
#: pose (the six locators leave a motion free, up to rounding).
SINGULAR_COND = 1e10

_SIGNS = np.array([(1,) + s for s in itertools.product((-1.0, 1.0), repeat=5)], float)  # (32, 6)


def locator_matrix(points, normals, reference) -> np.ndarray:
    """(k, 6) rows ``(n_i, (p_i - c) x n_i)``: how a twist about ``reference`` moves each
    contact along its inward normal."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    return np.hstack([n, np.cross(p - np.asarray(reference, dtype=np.float64), n)])


def amplification(points, normals, reference, rho: float) -> float:
    """How far the part moves per unit of contact displacement along the normals, when all
    ``k >= 6`` contacts stay active: ``|| W N^+ ||_2`` with N the (k, 6) locator matrix
    and W = diag(1, 1, 1, rho, rho, rho), so that it bounds the translation and rho times
    the rotation. At least 1; 1 also when the contacts leave a motion free (no elastic
    equilibrium to bound). Measured: 1.3 on a cube, 1.75 on bracket_boss, 2.2 on
    block_bores; 392 for seven pins on a 3 mm plate. A soft contact that sinks in by p
    (or a plunger that gives by p) lets the part settle by up to this times p."""
    n = locator_matrix(points, normals, reference)
    if len(n) < 6:
        return 1.0
    u, sv, vt = np.linalg.svd(n, full_matrices=False)
    if not sv[5] > 1e-9 * sv[0]:
        return 1.0
    w = np.array([1.0, 1.0, 1.0, rho, rho, rho])
    pinv = (vt.T / sv) @ u.T  # N^+ from the one decomposition
    return max(1.0, float(np.linalg.norm(w[:, None] * pinv, 2)))


def _unit_free(g: np.ndarray, rho: float) -> np.ndarray:
    return np.concatenate([g[..., :3], g[..., 3:] / rho], axis=-1)


def _condition(g: np.ndarray, rho: float) -> np.ndarray:
    """Unit-free condition numbers of (..., 6, 6) locator matrices (inf when singular)."""
    s = np.linalg.svd(_unit_free(g, rho), compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(s[..., -1] > 0, s[..., 0] / s[..., -1], np.inf)


def choose_locators(points, normals, reference, rho: float, fixed_locators=(),
                    clamps=()) -> tuple[int, ...]:
    """The six contacts whose locator matrix is best conditioned (unit-free), among those
    not named as clamps, always including ``fixed_locators``."""
    k = len(points)
    g = locator_matrix(points, normals, reference)
    free = [i for i in range(k) if i not in clamps and i not in fixed_locators]
    need = 6 - len(fixed_locators)
    if need < 0 or len(free) < need:
        raise ValueError(f"cannot choose six locators from {k} contacts "
                         f"({len(fixed_locators)} fixed, {len(clamps)} clamps)")
    combos = [tuple(sorted(tuple(fixed_locators) + c)) for c in itertools.combinations(free, need)]
    cond = _condition(g[np.array(combos)], rho)
    return combos[int(np.argmin(cond))]  # first of equals: deterministic


def _hull_vertices(vertices: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return vertices[ConvexHull(vertices).vertices]
    except QhullError:  # flat point sets: every vertex
        return vertices


def worst_displacement(ginv: np.ndarray, arms: np.ndarray) -> np.ndarray:
    """Worst displacement per unit locator error over ``arms`` (h, 3), the hull vertices
    minus c, and the corners of the error box, for ``ginv`` (..., 6, 6)."""
    dq = ginv @ _SIGNS.T  # (..., 6, 32): twists of the box corners
    dx, dt = dq[..., :3, :], dq[..., 3:, :]
    # displacement of arm a under twist j: dx_j + dt_j x a  -> (..., h, 3, 32)
    disp = dx[..., None, :, :] + np.cross(dt[..., None, :, :], arms[:, :, None], axis=-2)
    return np.sqrt(np.max(np.einsum("...hij,...hij->...hj", disp, disp), axis=(-1, -2)))


def rms_displacement(ginv: np.ndarray, all_arms: np.ndarray) -> np.ndarray:
    """RMS displacement over ``all_arms`` (v, 3), the vertices minus c, for independent
    locator errors of unit variance, for ``ginv`` (..., 6, 6)."""
    # ||J_v G^-1||_F^2 over the error columns j, with d_j = gx_j + gt_j x a:
    # |gx_j|^2 + |gt_j|^2 |a|^2 - (gt_j . a)^2 + 2 a . (gx_j x gt_j)
    gx, gt = ginv[..., :3, :], ginv[..., 3:, :]  # (..., 3, 6)
    fx = np.sum(gx * gx, axis=(-1, -2))[..., None]
    gtt = gt @ np.swapaxes(gt, -1, -2)  # (..., 3, 3)
    a2 = np.sum(all_arms ** 2, axis=1)
    quad = np.einsum("hi,...ij,hj->...h", all_arms, gtt, all_arms)
    mixed = 2.0 * np.einsum("hi,...i->...h", all_arms, np.cross(gx, gt, axis=-2).sum(axis=-1))
    return np.sqrt(np.mean(fx + np.trace(gtt, axis1=-2, axis2=-1)[..., None] * a2 - quad + mixed,
                           axis=-1))


@dataclass(frozen=True)
class Accuracy:
    """How precisely six locators place the part (module doc)."""

    locators: tuple[int, ...]
    clamps: tuple[int, ...]
    worst_displacement_per_unit: float  # inf when the locators leave a motion free
    rms_displacement_per_unit: float
    d_optimality: float
    condition: float  # unit-free condition number of G
    matrix: np.ndarray  # (6, 6) G, rows in the order of ``locators``

    def as_dict(self, names=None, tolerance: float | None = None) -> dict:
        def label(i):
            return names[i] if names is not None else i

        d = {"locators": [label(i) for i in self.locators],
             "clamps": [label(i) for i in self.clamps],
             "worst_displacement_per_unit": _finite(self.worst_displacement_per_unit),
             "rms_displacement_per_unit": _finite(self.rms_displacement_per_unit),
             "d_optimality": self.d_optimality,
             "condition": _finite(self.condition)}
        if tolerance is not None:
            d["locator_tolerance"] = tolerance
            d["worst_displacement"] = _finite(tolerance * self.worst_displacement_per_unit)
            d["rms_displacement"] = _finite(tolerance * self.rms_displacement_per_unit)
        return d


def _finite(x: float):
    return float(x) if np.isfinite(x) else None


def accuracy(points, normals, reference, vertices, rho: float, locators=None,
             clamps=()) -> Accuracy:
    """Locating accuracy of a fixture (module doc).

    Parameters
    ----------
    points, normals : (k, 3) float
        Contacts and unit inward normals, k >= 6.
    reference : (3,) float
        The centre of mass (the twist's origin; the figures do not depend on it).
    vertices : (v, 3) float
        The part's vertices, in the unit of the points.
    rho : float
        Largest distance from the reference to a vertex (scales D-optimality).
    locators : sequence of 6 int, optional
        The locators; default the six best-conditioned contacts not in ``clamps``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    k = len(points)
    if locators is None:
        locators = choose_locators(points, normals, reference, rho, clamps=tuple(clamps))
    locators = tuple(int(i) for i in locators)
    if len(locators) != 6 or len(set(locators)) != 6:
        raise ValueError(f"accuracy needs exactly six distinct locators, got {locators}")
    clamps = tuple(i for i in range(k) if i not in locators)
    g = locator_matrix(points[list(locators)], np.asarray(normals)[list(locators)], reference)
    gu = _unit_free(g, rho)
    d_opt = float(np.linalg.det(gu.T @ gu))
    cond = float(_condition(g, rho))
    if not cond < SINGULAR_COND:
        return Accuracy(locators, clamps, np.inf, np.inf, d_opt, np.inf, g)
    c = np.asarray(reference, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    ginv = np.linalg.inv(g)
    worst, rms = worst_displacement(ginv, _hull_vertices(v) - c), rms_displacement(ginv, v - c)
    return Accuracy(locators, clamps, float(worst), float(rms), d_opt, cond, g)
