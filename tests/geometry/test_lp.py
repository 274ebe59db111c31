"""fixverify.geometry.lp against scipy's linprog, the same solver behind its validation."""

from __future__ import annotations

import numpy as np
import scipy.optimize

from fixverify.geometry.lp import linprog


def test_linprog_agrees_with_scipys_on_random_programs():
    rng = np.random.default_rng(7)
    statuses = set()
    for _ in range(300):
        n, m = int(rng.integers(2, 15)), int(rng.integers(1, 8))
        c = rng.normal(size=n)
        a, b = rng.normal(size=(m, n)), rng.normal(size=m)
        a_eq, b_eq = rng.normal(size=(2, n)), rng.normal(size=2)
        bounds = [(0.0, None if rng.random() < 0.3 else 1.0)] + \
            [(rng.choice([0.0, -1.0, None]), rng.choice([1.0, None])) for _ in range(n - 1)]
        ref = scipy.optimize.linprog(c, A_ub=a, b_ub=b, A_eq=a_eq, b_eq=b_eq, bounds=bounds,
                                     method="highs")
        got = linprog(c, A_ub=a, b_ub=b, A_eq=a_eq, b_eq=b_eq, bounds=bounds)
        assert got.status == ref.status
        statuses.add(got.status)
        if ref.status == 0:
            assert abs(got.fun - ref.fun) <= 1e-9 * (1 + abs(ref.fun))
            assert np.all(a @ got.x <= b + 1e-7) and np.allclose(a_eq @ got.x, b_eq, atol=1e-7)
    assert {0, 2, 3} <= statuses  # optimal, infeasible and unbounded programs all met


def test_a_program_without_constraints_is_its_bounds():
    got = linprog([1.0, -2.0], bounds=[(-1.0, 3.0), (0.0, 5.0)])
    assert got.status == 0 and np.allclose(got.x, [-1.0, 5.0]) and got.fun == -11.0
    assert linprog([-1.0], bounds=(0.0, None)).status == 3
