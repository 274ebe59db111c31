"""Small dense linear programs, solved by HiGHS through highspy.

``scipy.optimize.linprog(method="highs")`` runs the same solver but spends about 2 ms a
call validating and converting its input, which is most of the time of the programs
fixverify solves: the slide's trust-region steps (some 20 variables, a few hundred a plan)
and the tests' LP references (some 20,000 programs of 7 to 21 variables). Here a program is
handed to HiGHS as it is: about 0.4 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import highspy
import numpy as np

__all__ = ["LpResult", "linprog"]

INF = highspy.kHighsInf

#: HighsModelStatus -> linprog's status codes (0 optimal, 2 infeasible, 3 unbounded)
_STATUS = {
    highspy.HighsModelStatus.kOptimal: 0,
    highspy.HighsModelStatus.kInfeasible: 2,
    highspy.HighsModelStatus.kUnbounded: 3,
}


@dataclass(frozen=True)
class LpResult:
    """``status`` as linprog's (0 optimal, 2 infeasible, 3 unbounded, 4 any other end);
    ``x`` and ``fun`` only when optimal."""

    status: int
    x: np.ndarray | None
    fun: float | None


def linprog(c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, bounds=(0.0, None),  # noqa: N803
            feasibility_tol: float | None = None) -> LpResult:
    """min ``c x`` subject to ``A_ub x <= b_ub``, ``A_eq x = b_eq`` and ``bounds``.

    Parameters
    ----------
    c, A_ub, b_ub, A_eq, b_eq
        As ``scipy.optimize.linprog``'s, dense.
    bounds : (lo, hi) or list of them
        One pair for every variable, or a list of pairs; None is unbounded.
    feasibility_tol : float, optional
        HiGHS's primal and dual feasibility tolerance (its default 1e-7 otherwise).

    Examples
    --------
    >>> linprog([-1.0, -1.0], A_ub=[[1.0, 2.0]], b_ub=[4.0], bounds=(0.0, 3.0)).fun
    -3.5
    """
    c = np.asarray(c, dtype=np.float64).reshape(-1)
    n = len(c)
    pairs = [bounds] * n if isinstance(bounds, tuple) else list(bounds)
    lo = np.array([-INF if a is None else float(a) for a, _ in pairs])
    hi = np.array([INF if b is None else float(b) for _, b in pairs])
    rows, row_lo, row_hi = [], [], []
    if A_ub is not None:
        rows.append(np.asarray(A_ub, dtype=np.float64).reshape(-1, n))
        row_hi.append(np.asarray(b_ub, dtype=np.float64).reshape(-1))
        row_lo.append(np.full(len(row_hi[-1]), -INF))
    if A_eq is not None:
        rows.append(np.asarray(A_eq, dtype=np.float64).reshape(-1, n))
        row_lo.append(np.asarray(b_eq, dtype=np.float64).reshape(-1))
        row_hi.append(row_lo[-1])
    a = np.vstack(rows) if rows else np.zeros((0, n))
    m = len(a)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = n, m
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = c, lo, hi
    lp.row_lower_ = np.concatenate(row_lo) if rows else np.zeros(0)
    lp.row_upper_ = np.concatenate(row_hi) if rows else np.zeros(0)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(n + 1, dtype=np.int32) * m  # dense, column by column
    lp.a_matrix_.index_ = np.tile(np.arange(m, dtype=np.int32), n)
    lp.a_matrix_.value_ = a.ravel(order="F")
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    if feasibility_tol is not None:
        h.setOptionValue("primal_feasibility_tolerance", float(feasibility_tol))
        h.setOptionValue("dual_feasibility_tolerance", float(feasibility_tol))
    h.passModel(lp)
    h.run()
    status = _STATUS.get(h.getModelStatus(), 4)
    if status != 0:
        return LpResult(status, None, None)
    return LpResult(0, np.array(h.getSolution().col_value),
                    float(h.getInfo().objective_function_value))
