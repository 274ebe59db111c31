"""What the planner optimises: Q (the paper), locating accuracy, or Q under an accuracy bound.

The search of :mod:`fixverify.planning.search` maximises Q. For the other objectives its
result is the start of a local search here, over the same contactable triangles and the
same 2 r pin spacing, that keeps form closure throughout:

* ``accuracy``: minimise the worst displacement of the part per unit of locator error
  (:mod:`fixverify.geometry.locating`; the six locators of a set are its best-conditioned
  six, the seventh the clamp, as the verification report chooses them);
* ``bounded``: maximise Q among sets whose worst displacement per unit error is at most
  ``max_displacement``: first descend the displacement until the bound holds, then take
  the swaps that raise Q and keep it; and the same climb from the accuracy optimum, the
  better of the two kept.

Each pass tries, for each of the seven contacts in turn, every triangle of a fixed pool
(POOL contactable triangles drawn with the plan's seed) and takes the best swap if it
improves the objective; passes repeat until none does (at most MAX_PASSES).
"""

from __future__ import annotations

import numpy as np

from ..geometry.locating import _hull_vertices, _unit_free, locator_matrix, worst_displacement
from ..geometry.wrench import _quality7_batch
from ..tolerances import QUALITY_ZERO_RTOL
from .options import OBJECTIVES
from .pins import drawn, spaced

__all__ = ["OBJECTIVES", "improve"]

#: Candidate triangles per pass.
POOL = 400
MAX_PASSES = 8
#: Offset below which every set outside the displacement bound scores (Q is at most ~1).
VIOLATION = 1e6
#: The 7 ways to leave out one contact of seven (the clamp).
_SIX = np.array([[j for j in range(7) if j != k] for k in range(7)])


class _Evaluator:
    """Q and the worst displacement per unit error of many 7-sets at once."""

    def __init__(self, points, normals, wall, reference, vertices, rho):
        self.points, self.normals, self.wall = points, normals, wall
        self.reference, self.rho = reference, rho
        self.arms = _hull_vertices(vertices) - reference

    def __call__(self, sets: np.ndarray):
        """sets (m, 7) int -> (Q (m,), worst (m,)); worst is inf where Q <= 0."""
        m = len(sets)
        q = np.empty(m)
        w = np.ascontiguousarray(self.wall[sets])
        _quality7_batch(w, q)
        # Q within rounding of zero is zero (as fixverify.quality reports it): not closure
        q[q <= QUALITY_ZERO_RTOL * np.max(np.linalg.norm(w, axis=2), axis=1)] = 0.0
        worst = np.full(m, np.inf)
        ok = np.nonzero(q > 0)[0]
        for lo in range(0, len(ok), 64):
            idx = ok[lo: lo + 64]
            g7 = locator_matrix(self.points[sets[idx]].reshape(-1, 3),
                                self.normals[sets[idx]].reshape(-1, 3),
                                self.reference).reshape(len(idx), 7, 6)
            g6 = g7[:, _SIX]  # (k, 7, 6, 6): each choice of clamp
            s = np.linalg.svd(_unit_free(g6, self.rho), compute_uv=False)
            best = np.argmin(s[..., 0] / s[..., -1], axis=1)  # best-conditioned six
            g = g6[np.arange(len(idx)), best]
            worst[idx] = worst_displacement(np.linalg.inv(g), self.arms)
        return q, worst


def improve(cur: np.ndarray, *, objective: str, max_displacement: float | None, points,
            normals, wall, reference, vertices, rho, allowed: np.ndarray, radii: np.ndarray,
            seed: int) -> tuple[np.ndarray, dict]:
    """Local search from the Q-optimal set ``cur`` (module doc); returns the new set and a
    summary (the objective, the displacement and Q before and after, the bound met)."""
    ev = _Evaluator(points, normals, wall, reference, vertices, rho)
    pool = drawn(allowed, POOL, [seed, 104729])
    cur = np.array(cur, dtype=np.int64)
    q0, w0 = (float(x[0]) for x in ev(cur[None]))
    start = cur.copy()
    bound = np.inf if max_displacement is None else float(max_displacement)

    def score(q, w, goal=objective):
        """Larger is better. Bounded: any set within the bound (score Q <= 1) beats any
        set outside it (score below -VIOLATION, nearer the bound higher)."""
        if goal == "accuracy":
            return -w
        return np.where(w <= bound, q, -VIOLATION - (w - bound))

    def descend(start, goal):
        """Best single swaps, pass after pass (module doc); (set, Q, worst, passes)."""
        cur = np.array(start, dtype=np.int64)
        q_cur, w_cur = (float(x[0]) for x in ev(cur[None]))
        passes = 0
        while passes < MAX_PASSES:
            passes += 1
            changed = False
            for i in range(7):
                cand = spaced(pool, points, np.delete(cur, i), radii, exclude=cur)
                if not len(cand):
                    continue
                sets = np.repeat(cur[None], len(cand), axis=0)
                sets[:, i] = cand
                q, w = ev(sets)
                s = score(q, w, goal)
                s[q <= 0] = -np.inf
                k = int(np.argmax(s))
                now = float(score(np.array([q_cur]), np.array([w_cur]), goal)[0])
                if s[k] > now + 1e-12 * max(1.0, abs(now)):
                    cur[i], q_cur, w_cur = cand[k], float(q[k]), float(w[k])
                    changed = True
            if not changed:
                break
        return cur, q_cur, w_cur, passes

    cur, q_cur, w_cur, passes = descend(cur, objective)
    if objective == "bounded":
        # the descent from the Q-optimal set can end within the bound at a poor Q (on
        # block_bores: Q 0.0031, where the accuracy optimum meets the bound at Q 0.0213):
        # climb Q from the accuracy optimum as well, and keep the better of the two
        acc, _, _, p1 = descend(start, "accuracy")
        alt, q_alt, w_alt, p2 = descend(acc, "bounded")
        passes += p1 + p2
        if score(np.array([q_alt]), np.array([w_alt]))[0] > score(np.array([q_cur]), np.array([w_cur]))[0]:
            cur, q_cur, w_cur = alt, q_alt, w_alt
    return cur, {"objective": objective, "max_displacement": max_displacement,
                 "worst_displacement_per_unit_before": w0, "quality_before": q0,
                 "worst_displacement_per_unit": w_cur, "quality": q_cur,
                 "bound_met": bool(w_cur <= bound), "passes": passes, "pool": int(len(pool))}
