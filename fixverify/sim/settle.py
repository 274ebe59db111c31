"""Where a part held by force-capped plungers settles under a push: the quasi-static
elastic-plastic equilibrium, the prediction the threshold check holds MuJoCo to.

Each plunger and its contact are a spring in series (the plunger's ``F / kp`` deflection at
the cap, and the soft contact's penetration ``(1 - d_min) tau^2 f / m``), pushing along the
contact's inward normal, with its force capped at F and never pulling. For a small
displacement twist x = (d, theta) of the part about its centre of mass, contact k is
compressed by ``delta_k = -n_k . (d + theta x r_k)``. The equilibrium under a wrench W
minimises the potential

    Phi(x) = sum_k psi(delta_k(x)) - W . x,

psi(delta) = 0 below 0, k delta^2 / 2 up to the cap's deflection F / k, and F delta beyond
(elastic, then perfectly plastic): a convex function, bounded below exactly when the capped
fixture resists W, so the minimum is the part's rest pose and, past the capacity, none
exists. Near the capacity the capped plungers stop resisting and the few left carry the
push: the part settles farther than the elastic estimate ``give / Q_capped`` (a 9-contact
fixture on the cube: 6.2e-4 L predicted at 0.95 Q_capped F, where that estimate's bound was
5.0e-4 L; MuJoCo's part was on its way there when the trial stopped it).
"""

from __future__ import annotations

import numpy as np

__all__ = ["settle_displacement"]

#: The minimiser's gradient tolerance, as a fraction of F: far below any force a check reads.
GRADIENT_RTOL = 1e-10
#: A rest pose balances the push to this fraction of F (force, and torque over rho).
BALANCE_RTOL = 1e-6
#: A pose this far (/ L) is no equilibrium the plungers' model covers (they are linearised).
FAR = 0.05


def settle_displacement(points, normals, centre, rho: float, size: float, wrench,
                        force: float, stiffness: float) -> float | None:
    """The rest pose's displacement, ``max(|d|, rho |theta|)`` in metres, under ``wrench``
    (force (3,) N, torque (3,) N m about ``centre``) of plungers at ``points`` (k, 3) pushing
    along inward ``normals`` (k, 3), each capped at ``force`` N with ``stiffness`` N/m (the
    plunger and its contact in series); None where no rest pose exists (the push exceeds
    what capped plungers resist)."""
    from scipy.optimize import minimize

    r = np.asarray(points, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    jac = np.hstack([-n, -np.cross(r, n)])  # delta = jac @ x
    w = np.asarray(wrench, dtype=np.float64)
    k, cap = float(stiffness), float(force)
    yield_at = cap / k
    scale = np.concatenate([np.full(3, yield_at), np.full(3, yield_at / rho)])

    def potential(y):
        x = y * scale
        delta = jac @ x
        energy = np.where(delta <= 0.0, 0.0, np.where(
            delta <= yield_at, 0.5 * k * delta ** 2, cap * delta - 0.5 * cap * yield_at))
        push = np.where(delta <= 0.0, 0.0, np.minimum(k * delta, cap))
        return energy.sum() - w @ x, (jac.T @ push - w) * scale

    with np.errstate(all="ignore"):  # past the capacity the potential falls without end
        res = minimize(potential, np.zeros(6), jac=True, method="BFGS",
                       options={"gtol": GRADIENT_RTOL * cap * yield_at, "maxiter": 5000})
        x = res.x * scale
        moved = max(float(np.linalg.norm(x[:3])), rho * float(np.linalg.norm(x[3:])))
        g = potential(res.x)[1] / scale  # the unbalanced force (N) and torque (N m)
    residual = max(float(np.linalg.norm(g[:3])), float(np.linalg.norm(g[3:])) / rho)
    if not np.isfinite(moved) or moved > FAR * size or not residual <= BALANCE_RTOL * cap:
        return None  # it ran past the model's reach, or nothing balances the push
    return moved
