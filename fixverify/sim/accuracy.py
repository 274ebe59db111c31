"""Locating accuracy proven in MuJoCo: displace the locators, watch the part settle.

The locators are rigid pins (fixed sphere fixtures), the clamps plungers on a slide along
their normal pushed by a constant preload F. The part settles against the locators; then
each locator in turn stands ``+d`` and ``-d`` proud along its inward normal (and a few
random combinations of all six), the part settles again, and its pose change (the twist of
its centre of mass and its rotation vector) is compared with the prediction ``G^-1 dh``
(:mod:`fixverify.geometry.locating`). The disagreement is measured where it matters: the
largest displacement error of a hull vertex over the largest predicted displacement.

Soft contacts penetrate by ``(1 - d) tau^2 f / m``; in static equilibrium the contact
forces are set by the preload and the geometry, so a small displacement leaves them (and the
penetrations) unchanged to first order and the difference of two settled poses is the rigid
prediction. The control is the prediction with a wrong matrix, two locators' rows swapped:
for the cases that displace those locators it must disagree by more than the tolerance.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..geometry.locating import _hull_vertices

#: Locator displacement, as a fraction of the part's size.
DISPLACEMENT = 1e-3
#: Largest disagreement between the simulated and predicted motion (fraction).
TOLERANCE = 0.05
#: Settling time in time scales T.
SETTLE_T = 4.0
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


def _settle(scene, clamp_dofs, preload: float, locator_geoms, nominal_pos, shifts) -> np.ndarray:
    """Settled twist (6,) of the part (COM translation, rotation vector) from its start."""
    m, d, s = scene.model, scene.data, scene.settings
    for g, base, shift in zip(locator_geoms, nominal_pos, shifts):
        m.geom_pos[g] = base + shift
    mujoco.mj_resetData(m, d)
    d.qfrc_applied[clamp_dofs] = preload
    n = int(round(SETTLE_T * s.time_scale / s.timestep))
    x0 = d.qpos[:3].copy()
    q0 = d.qpos[3:7].copy()
    for _ in range(n):
        mujoco.mj_step(m, d)
    q0inv = np.empty(4)
    mujoco.mju_negQuat(q0inv, q0)
    qrel = np.empty(4)
    mujoco.mju_mulQuat(qrel, d.qpos[3:7], q0inv)  # world-frame rotation since the start
    return np.concatenate([d.qpos[:3] - x0, _rotvec(qrel)])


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
                           centres=ctx.scene.fixture_centres, clamps=clamps)
    m = scene.model
    clamp_dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"slide{k}")]
                  for k in clamps]
    geoms = [scene.fixture_geoms[k] for k in locators]
    base = [m.geom_pos[gid].copy() for gid in geoms]
    d = DISPLACEMENT * part.size
    normals = f.normals[list(locators)]
    preload = ctx.force

    def settled(dh):
        return _settle(scene, clamp_dofs, preload, geoms, base, dh[:, None] * normals)

    nominal = settled(np.zeros(6))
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
    arms = _hull_vertices(part.vertices) - part.center_mass
    pred = np.linalg.solve(g, dh.T).T
    scale = _displacements(pred, arms).max(axis=1)
    err = _displacements(sim - pred, arms).max(axis=1) / scale
    # control: two locators swapped in G (the pair whose rows differ most)
    i, j = max(((a, b) for a in range(6) for b in range(a + 1, 6)),
               key=lambda ab: np.linalg.norm(g[ab[0]] - g[ab[1]]))
    gw = g.copy()
    gw[[i, j]] = gw[[j, i]]
    wrong = np.linalg.solve(gw, dh.T).T
    werr = _displacements(sim - wrong, arms).max(axis=1) / scale
    touched = [k for k, c in enumerate(dh) if c[i] != 0 or c[j] != 0]
    return {
        "displacement": d / part.scale,
        "tolerance": TOLERANCE,
        "cases": len(dh),
        "worst_error": float(err.max()),
        "errors": err.tolist(),
        "control_swapped": [f.names[locators[i]], f.names[locators[j]]],
        "control_errors": werr[touched].tolist(),
        "control_caught": bool(np.min(werr[touched]) > TOLERANCE),
    }
