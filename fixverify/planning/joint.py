"""Joint steps: the seven contacts moved together, on curved faces too, then refined.

The search moves one contact at a time. Q is the smallest of the seven facet distances of
the wrench simplex (docs/conventions.md), and at a 1-swap optimum two or more facets tie,
so that moving any one contact raises one facet and lowers another. On flat faces the
slide (:mod:`fixverify.planning.slide`) moves them together; a contact on a curved face
it leaves at its barycentre. On the bundled sausage, seeds 0-9 of the search therefore end
between 0.0844 and 0.0923: each at a different tie, not at a different optimum.

A joint step is the slide's linear program with the surface's curvature in it. A contact
moved by ``x`` in its tangent plane (basis B) moves to ``p + B x``, and its normal turns by
``B M x``, where M (2 x 2) is the curvature of the surface there: the least-squares fit of
the normals of the triangles around it against their centroids (0 on a flat face). The
wrench's derivative is then (B M, lam (B x n + (p - c) x B M)), and the facet distances'
gradients follow as in the slide. The program maximises the linearised Q within a box of
side 2 delta (a fraction of the part's size, JOINT_STEPS); contacts on flat faces are held
(they are the slide's, which moves them without leaving their face). Each moved point is
then taken to the contactable triangle whose centroid is nearest, which loses part of the
gain where the normals step between triangles; so the set is refined (1-swap) over the
triangles within NEAR_RINGS edge-rings of it, and the step is taken when the refined Q
beats the current one. The step sizes are tried from the largest (after a step, from one
size above it), the first that gains is taken, until none does (search._joint_ascent).
The search takes joint steps from a kick that comes within 10 % of its Q, and from its
set and the other optima the kicks met at the end (search._joint_finish).

Plans stay on the triangles' barycentres with the triangles' own normals: the verifier's
model of the part is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.lp import linprog
from .slide import facet_distances, facet_sensitivity, tangent_basis

__all__ = ["JOINT_STEPS", "NEAR_RINGS", "JointSteps"]

#: The box sides tried, largest first, as fractions of the part's size. On the sausage's
#: seeds 0-9 (18,992 triangles, each step refined over every triangle): (0.04, 0.02,
#: 0.01) ended between 0.0923 and 0.0964, these five between 0.0940 and 0.0964.
JOINT_STEPS = (0.08, 0.04, 0.02, 0.01, 0.005)
#: The curvature at a contact is fitted to the triangles of its one- and two-ring whose
#: normals are within this of its own: across a sharp edge (the pins' disc test calls one
#: more than 20 deg) the next face is another surface, not a curve of this one; a cube's
#: triangle beside its edge is flat.
SMOOTH_DEG = 20.0
#: A contact whose neighbours' normals fit a curvature below this (1/size) is on a flat
#: face: a set with every contact flat is the slide's to move, not the joint steps'.
FLAT_CURVATURE = 1e-6
#: The refinement after a joint step visits the contactable triangles within this many
#: edge-rings of the moved contacts. On the sausage's seeds 0-9, two rings ended between
#: 0.0961 and 0.0974 in 0.3 s a plan; every triangle within twice the step, 0.0966-0.0979 in
#: 1.1 s; four rings, 0.0953-0.0978.
NEAR_RINGS = 2


class JointSteps:
    """What joint steps need of one search: the candidates' points and normals, the
    contactable triangles' centroids in a k-d tree, and each contact's curvature (fitted
    once per triangle).

    Parameters
    ----------
    points, normals : (f, 3) float
        Contact points and unit inward normals (the planning frame, the input's unit).
    neighbors : (f, 3) int
        The triangles across each edge.
    mask : (f,) bool
        The contactable triangles.
    lam : float
        The torque weight; ``reference`` (3,) the point torques are taken about.
    size : float
        The part's size in the same unit (steps are fractions of it).
    """

    def __init__(self, points, normals, neighbors, mask, lam, reference, size):
        self.points, self.normals = points, normals
        self.neighbors = np.asarray(neighbors, dtype=np.int64)
        self.lam, self.reference, self.size = float(lam), np.asarray(reference, float), float(size)
        self.where = np.flatnonzero(mask).astype(np.int64)
        self.contactable = np.asarray(mask, dtype=bool)
        self.tree = cKDTree(points[self.where])
        self._curvature: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._cos_smooth = math.cos(math.radians(SMOOTH_DEG))
        self._jac: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def frame_of(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(B (3, 2) tangent basis, M (2, 2) curvature) at triangle ``t``: the normals of
        its one- and two-ring within SMOOTH_DEG of its own, fitted against their centroids,
        B^T (n_j - n_t) = M B^T (c_j - c_t) in least squares (0 with fewer than three)."""
        got = self._curvature.get(t)
        if got is None:
            n = self.normals[t]
            basis = tangent_basis(n)
            ring = np.unique(np.concatenate([self.neighbors[t], self.neighbors[self.neighbors[t]].ravel()]))
            ring = ring[(ring != t) & (self.normals[ring] @ n > self._cos_smooth)]
            dc = (self.points[ring] - self.points[t]) @ basis
            dn = (self.normals[ring] - n) @ basis
            curv = np.linalg.lstsq(dc, dn, rcond=None)[0].T if len(ring) >= 3 else np.zeros((2, 2))
            if not np.all(np.isfinite(curv)):
                curv = np.zeros((2, 2))
            got = self._curvature[t] = (basis, curv)
        return got

    def _on_curve(self, t: int) -> bool:
        return float(np.abs(self.frame_of(t)[1]).max()) * self.size > FLAT_CURVATURE

    def curved(self, cur) -> bool:
        """Does any contact of ``cur`` stand on a curved face (module doc)?"""
        return any(self._on_curve(int(t)) for t in cur)

    def gradients(self, cur) -> tuple[np.ndarray, np.ndarray, list]:
        """(d (7,) facet distances, g (7, 14) their gradients in each contact's tangent
        coordinates (units of the size), bases) at the set ``cur`` (7,) int."""
        p, n = self.points[cur], self.normals[cur]
        w = np.hstack([n, self.lam * np.cross(p - self.reference, n)])
        d, u, c = facet_distances(w)
        g = np.zeros((7, 14))
        bases = []
        for k in range(7):
            basis, jac = self._jacobian(int(cur[k]))
            bases.append(basis)
            s = facet_sensitivity(u, c, k)
            g[:, 2 * k: 2 * k + 2] = -(s[:, None] * (u @ jac)) * self.size
        return d, g, bases

    def _jacobian(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """(B, J): the tangent basis at triangle ``t`` and J (6, 2), the derivative of its
        wrench along B: (B M, lam (B x n + (p - c) x B M)); made once per triangle."""
        got = self._jac.get(t)
        if got is None:
            basis, curv = self.frame_of(t)
            p, n = self.points[t], self.normals[t]
            turn = basis @ curv  # (3, 2): d(normal) / dx
            jac = np.vstack([turn, self.lam * (np.cross(basis.T, n).T
                                               + np.cross(p - self.reference, turn.T).T)])
            got = self._jac[t] = (basis, jac)
        return got

    def proposal(self, cur, delta: float, grads) -> np.ndarray | None:
        """The set (7,) int64 the linearised step of box side 2 ``delta`` (a fraction of
        the size) leads to, each point on its nearest contactable triangle; None when the
        program fails or two points land on one triangle."""
        d, g, bases = grads
        cost = np.zeros(15)
        cost[-1] = -1.0
        box = []
        for t in cur:  # contacts on flat faces are held (module doc)
            box += [(-delta, delta) if self._on_curve(int(t)) else (0.0, 0.0)] * 2
        res = linprog(cost, A_ub=np.hstack([-g, np.ones((7, 1))]), b_ub=d,
                      bounds=box + [(None, None)])
        if res.status != 0:
            return None
        step = res.x[:14] * self.size
        moved = np.array([self.points[t] + bases[k] @ step[2 * k: 2 * k + 2]
                          for k, t in enumerate(cur)])
        new = self.where[self.tree.query(moved)[1]].astype(np.int64)
        if len(np.unique(new)) < 7 or np.array_equal(np.sort(new), np.sort(cur)):
            return None
        return new

    def rings(self, cur) -> np.ndarray:
        """The contactable triangles within NEAR_RINGS edge-rings of the set ``cur``,
        sorted (the refinement after a step visits these)."""
        got = np.asarray(cur, dtype=np.int64)
        for _ in range(NEAR_RINGS):
            got = np.unique(np.concatenate([got, self.neighbors[got].ravel()]))
        return got[self.contactable[got]]
