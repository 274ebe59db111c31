"""Locating accuracy proven in MuJoCo: displace the locators, watch the part settle.

The locators are rigid pins (fixed sphere fixtures), the clamps plungers on a slide along
their normal pushed by a constant preload F. The part settles against the locators; then
each locator in turn stands ``+d`` and ``-d`` proud along its inward normal (d such that
the predicted motion of the part is at most 1e-3 L) (and a few
random combinations of all six), the part settles again, and its pose change (the twist of
its centre of mass and its rotation vector) is compared with the prediction ``G^-1 dh``
(:mod:`fixverify.geometry.locating`). The disagreement is measured where it matters: the
largest displacement error of a hull vertex over the largest predicted displacement.

G is taken from MuJoCo's own contacts at the settled nominal pose (for each locator the
contact carrying the most force): where the convex pieces depart from the mesh, their
normals tilt and G from the planned contacts differs from the simulated geometry's; the
report gives that disagreement too (``worst_error_planned_matrix``), and it is what the
placement check's normal deviation costs the accuracy figures.

Soft contacts penetrate by ``(1 - d) tau^2 f / m``; in static equilibrium the contact
forces are set by the preload and the geometry, so a small displacement leaves them (and the
penetrations) unchanged to first order and the difference of two settled poses is the rigid
prediction. The control is the prediction with a wrong matrix, two locators' rows swapped:
for the cases that displace those locators it must disagree by more than the tolerance.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..geometry.locating import _hull_vertices, locator_matrix, worst_displacement

#: Largest predicted displacement of the part, as a fraction of its size: each locator is
#: displaced by this over the worst displacement per unit error.
DISPLACEMENT = 1e-3
#: Largest disagreement between the simulated and predicted motion (fraction).
TOLERANCE = 0.05
#: Settling: chunks of SETTLE_CHUNK_T time scales T until the distance still to go, from
#: the geometric decay of the last two chunks' motions (m2 r / (1 - r), r = m2 / m1), is
#: below SETTLE_RTOL of the locator displacement; at least SETTLE_MIN_T (the fast modes'
#: transient would fake a quick decay), at most SETTLE_MAX_T. (Stopping when one
#: chunk moves little is not enough: a fixture's soft modes creep, and measured on
#: block_bores the disagreement fell from 2.8 % to 1.2 % between 20 T and 100 T.)
SETTLE_CHUNK_T, SETTLE_MIN_T, SETTLE_MAX_T, SETTLE_RTOL = 0.5, 5.0, 200.0, 1e-3
#: Clamp plunger mass over the part's. MuJoCo's soft contact penetrates by the force over
#: the contact's effective mass: a light plunger (the capped scene's 1 %) sinks ~400 times
#: deeper than a locator under the same force, and on a curved part's faceted convex
#: pieces the deep sphere rides over facet edges (measured on the sausage: the clamp at
#: 8e-4 L deep, contact forces doubling between settles, 20 % disagreement). Statics do
#: not depend on the mass.
CLAMP_MASS = 1.0
#: Random combinations of all six locators' displacements.
RANDOM_CASES = 4


def _rotvec(q: np.ndarray) -> np.ndarray:
    w, v = q[0], q[1:]
    s = np.linalg.norm(v)
    if s == 0:
        return np.zeros(3)
    if w < 0:
        w, v = -w, -v
    return 2.0 * np.arctan2(s, w) * v / s


def _pose(d) -> np.ndarray:
    return np.concatenate([d.qpos[:3], d.qpos[3:7]])


def _settle(scene, clamp_dofs, preload: float, locator_geoms, nominal_pos, shifts,
            tol: float) -> np.ndarray:
    """Settled twist (6,) of the part (COM translation, rotation vector) from its start;
    the scene's data is left at the settled state."""
    m, d, s = scene.model, scene.data, scene.settings
    for g, base, shift in zip(locator_geoms, nominal_pos, shifts):
        m.geom_pos[g] = base + shift
    mujoco.mj_resetData(m, d)
    d.qfrc_applied[clamp_dofs] = preload
    x0 = d.qpos[:3].copy()
    q0 = d.qpos[3:7].copy()
    chunk = int(round(SETTLE_CHUNK_T * s.time_scale / s.timestep))
    last = _pose(d)
    before = None  # the first chunk has no decay ratio yet
    for k in range(int(SETTLE_MAX_T / SETTLE_CHUNK_T)):
        for _ in range(chunk):
            mujoco.mj_step(m, d)
        now = _pose(d)
        moved = max(np.linalg.norm(now[:3] - last[:3]), s.size * np.linalg.norm(now[3:] - last[3:]))
        last = now
        if moved == 0.0:
            break
        ratio, before = (None if before is None else moved / before), moved
        if (ratio is not None and (k + 1) * SETTLE_CHUNK_T >= SETTLE_MIN_T and ratio < 1.0
                and moved * ratio / (1.0 - ratio) < tol):
            break
    q0inv = np.empty(4)
    mujoco.mju_negQuat(q0inv, q0)
    qrel = np.empty(4)
    mujoco.mju_mulQuat(qrel, d.qpos[3:7], q0inv)  # world-frame rotation since the start
    return np.concatenate([d.qpos[:3] - x0, _rotvec(qrel)])


def _contact_rows(scene, locator_geoms, reference) -> np.ndarray | None:
    """(6, 6) locator matrix from MuJoCo's own contacts at the current state: for each
    locator the contact carrying the largest normal force (None if one has none)."""
    m, d = scene.model, scene.data
    force6 = np.empty(6)
    best = {g: (0.0, None) for g in locator_geoms}
    for i in range(d.ncon):
        con = d.contact[i]
        for g, sign in ((int(con.geom1), 1.0), (int(con.geom2), -1.0)):
            if g in best and con.efc_address >= 0:
                mujoco.mj_contactForce(m, d, i, force6)
                if force6[0] > best[g][0]:
                    best[g] = (float(force6[0]), (np.array(con.pos), sign * np.array(con.frame[:3])))
    if any(v[1] is None for v in best.values()):
        return None
    pts = np.array([best[g][1][0] for g in locator_geoms])
    nrm = np.array([best[g][1][1] for g in locator_geoms])
    return locator_matrix(pts, nrm, reference), nrm


def _displacements(twists: np.ndarray, arms: np.ndarray) -> np.ndarray:
    """(cases, h) displacement lengths of the hull vertices under each twist (cases, 6)."""
    disp = twists[:, None, :3] + np.cross(twists[:, None, 3:], arms[None])
    return np.linalg.norm(disp, axis=2)


def prove_accuracy(ctx, locators, clamps, g: np.ndarray) -> dict:
    """Simulated against predicted pose changes (module doc); ``g`` is the (6, 6) locator
    matrix with rows in the order of ``locators``."""
    from .scene import assemble_scene

    f, part = ctx.fixture, ctx.part
    scene = assemble_scene(part, ctx.pieces, f.points, f.normals, mass=ctx.mass, force=ctx.force,
                           centres=ctx.scene.fixture_centres, clamps=clamps, pin_radii=f.pin_radii,
                           clamp_mass=CLAMP_MASS * ctx.mass, patches=ctx.scene.patches,
                           hole_pins=f.hole_of, hardware=ctx.hardware)
    m = scene.model
    clamp_dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"slide{k}")]
                  for k in clamps]
    geoms = [scene.fixture_geoms[k] for k in locators]
    base = [m.geom_pos[gid].copy() for gid in geoms]
    # the part moves by up to worst x d: keep that at DISPLACEMENT L, so an ill-conditioned
    # fixture is probed as gently (in its motion) as a well-conditioned one
    arms = _hull_vertices(part.vertices) - part.center_mass
    d = DISPLACEMENT * part.size / max(1.0, float(worst_displacement(np.linalg.inv(g), arms)))
    normals = f.normals[list(locators)]
    preload = ctx.force

    def settled(dh):
        return _settle(scene, clamp_dofs, preload, geoms, base, dh[:, None] * normals,
                       SETTLE_RTOL * d)

    nominal = settled(np.zeros(6))
    sim_rows = _contact_rows(scene, geoms, scene.data.qpos[:3].copy())
    cases = [s * d * np.eye(6)[i] for i in range(6) for s in (1.0, -1.0)]
    cases += [d * ctx.rng.uniform(-1, 1, 6) for _ in range(RANDOM_CASES)]
    dh = np.array(cases)
    sim = []
    for c in dh:
        sim.append(settled(c) - nominal)
        ctx.progress()
    for gid, b in zip(geoms, base):
        m.geom_pos[gid] = b
    sim = np.array(sim)

    def disagreement(matrix, lift=None):
        """Worst vertex displacement error of each case over the largest predicted."""
        pred = np.linalg.solve(matrix, (dh if lift is None else dh * lift).T).T
        return _displacements(sim - pred, arms).max(axis=1) / _displacements(pred, arms).max(axis=1)

    planned = disagreement(g)
    if sim_rows is None:
        err = planned  # a locator without a contact: judge against the plan's matrix
    else:
        g_sim, n_sim = sim_rows
        # a pin moved d along its planned normal moves the simulated contact d n . n_sim
        err = disagreement(g_sim, np.einsum("ij,ij->i", normals, n_sim))
    # control: two locators swapped in G (the pair whose rows differ most), judged on the
    # cases that displace one of them alone (a random mix may hide a swap)
    i, j = max(((a, b) for a in range(6) for b in range(a + 1, 6)),
               key=lambda ab: np.linalg.norm(g[ab[0]] - g[ab[1]]))
    gw = g.copy()
    gw[[i, j]] = gw[[j, i]]
    werr = disagreement(gw)[[2 * i, 2 * i + 1, 2 * j, 2 * j + 1]]
    return {
        "displacement": d / part.scale,
        "tolerance": TOLERANCE,
        "cases": len(dh),
        "worst_error": float(err.max()),
        "errors": err.tolist(),
        "worst_error_planned_matrix": float(planned.max()),
        "matrix": "MuJoCo's contacts" if sim_rows is not None else "planned contacts",
        "control_swapped": [f.names[locators[i]], f.names[locators[j]]],
        "control_errors": werr.tolist(),
        "control_caught": bool(np.min(werr) > TOLERANCE),
    }
