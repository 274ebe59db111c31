"""How much does a STEP part's Q hang on its tessellation? Plans at several angular tolerances.

    python scripts/tessellation_q.py                           # the cam, 0.2 / 0.05 / 0.02 rad
    python scripts/tessellation_q.py --part tests/data/corpus/cam_spline.step --seeds 4

A face with no analytic surface (a B-spline: the cam's profile) keeps the normals of its
facets, which OpenCASCADE makes within the angular tolerance (geometry.cad.TOL_ANGULAR,
0.2 rad by default) of the surface; planes, cylinders, cones, spheres and tori get exact
normals whatever the tessellation. With ``--stl``, the STL twin's best plan over the seeds
is also judged on the STEP's surface (each contact moved to the nearest STEP triangle, its
normal): where the STL's Q is its facets', that Q falls. Each tolerance here tessellates the file again and plans
it with seeds 0..N-1 (default options). Where Q moves with the tolerance by more than it
moves with the seed, the seed spread is below the discretisation's own error. Prints only.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--part", default=os.path.join(ROOT, "tests", "data", "corpus", "cam_spline.step"))
    ap.add_argument("--angular", type=float, nargs="+", default=[0.2, 0.05, 0.02],
                    help="angular tolerances, radians")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--stl", nargs="?", metavar="PATH", help="the part's STL twin, in mm",
                    const=os.path.join(ROOT, "tests", "data", "corpus", "cam_spline.stl"))
    a = ap.parse_args(argv)
    from scipy.spatial import cKDTree

    import fixverify.geometry.cad as cad
    from fixverify import load_part, plan, quality

    for tol in a.angular:
        cad.TOL_ANGULAR = tol  # read by load_part at each call
        part = load_part(a.part)
        exact = int(np.count_nonzero([part.cad_faces[k].get("type") in
                                      ("plane", "cylinder", "cone", "sphere", "torus")
                                      for k in part.face_ids]))
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            qs = np.array([plan(part, seed=s).quality for s in range(a.seeds)])
        print(f"angular {tol:g} rad: {part.triangle_count} triangles ({exact} with exact "
              f"normals), Q over seeds 0-{a.seeds - 1}: {qs.min():.4f}..{qs.max():.4f} "
              f"(spread {100 * (1 - qs.min() / qs.max()):.1f} %), "
              f"{(time.perf_counter() - t0) / a.seeds:.1f} s a plan", flush=True)
    if a.stl:
        cad.TOL_ANGULAR = a.angular[0]
        step, stl = load_part(a.part), load_part(a.stl, units="mm")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            best = max((plan(stl, seed=s) for s in range(a.seeds)), key=lambda p: p.quality)
        near = cKDTree(step.centroids).query(best.points)[1]
        on_step = quality(step.centroids[near], step.normals[near], best.lam, step.center_mass)
        turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", best.normals,
                                                      step.normals[near]), -1, 1)))
        print(f"STL twin's best plan: Q {best.quality:.4f} on its facets, {on_step:.4f} on the "
              f"STEP's surface at angular {a.angular[0]:g} (its normals {turn.max():.1f} deg "
              "from the STEP's at most)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
