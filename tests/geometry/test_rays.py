"""The ray caster's grid walk finds what testing every triangle finds."""

from __future__ import annotations

import os

import numpy as np

from fixverify.geometry.mesh import RayCaster, load_part

from ..conftest import SCENES, first_hit_every_triangle


def test_grid_rays_match_every_triangle():
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    rays = RayCaster(part)
    rng = np.random.default_rng(5)
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    # from random points in and around the box, and from barycentres along their normals
    o = np.vstack([lo + rng.uniform(-0.2, 1.2, (150, 3)) * (hi - lo),
                   part.centroids[rng.integers(0, part.triangle_count, 150)]])
    d = rng.normal(size=(300, 3))
    d[150:] = -part.normals[rng.integers(0, part.triangle_count, 150)]
    d[:20] = [0.0, 0.0, 1.0]  # axis-aligned rays walk a single column of cells
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = rays.first_hits(o, d)
    want = np.array([first_hit_every_triangle(part, o[i], d[i], rays.eps) for i in range(len(o))])
    assert np.isfinite(want).sum() > 100 and np.isinf(want).sum() > 50  # both kinds
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-9, atol=1e-15)
    assert rays.first_hit(o[0], d[0]) == got[0]
