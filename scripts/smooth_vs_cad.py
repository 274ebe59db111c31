"""How close are an STL's smooth normals to the real surface's? Measured on STEP twins.

    python scripts/smooth_vs_cad.py             # writes docs/perf/smooth_normals.json
    python scripts/smooth_vs_cad.py --no-record

Every corpus part made both as STEP and as STL is the same solid. At each triangle of the
STL (after intake, remeshed), the real surface's normal is the STEP's CAD face's own
(:func:`fixverify.geometry.cad.exact_normals`, on analytic faces: planes, cylinders,
cones, spheres, tori) at that point, the CAD face being the one of the nearest STEP
triangle (within 0.2 % of the part's size; farther, or on a B-spline face, the triangle is
not counted). Against it: the STL's facet normal and its smooth normal
(:func:`fixverify.geometry.surfaces.smooth_normals`, what the closure checks of the planner
and the verifier judge the real part with). One row per part and kind of CAD face (flat,
curved): the 99th percentile and the largest angle of each, and how many triangles the
smooth normal puts more than 0.5 deg farther from the real one than the facet does.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
CORPUS = os.path.join(ROOT, "tests", "data", "corpus")
#: a triangle of the STL is compared where the STEP's nearest triangle is this close (of rho)
NEAR = 0.002


def _degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def compare(stem: str) -> list[list]:
    """The rows of one part (module doc)."""
    from scipy.spatial import cKDTree

    import fixverify
    from fixverify.geometry.cad import exact_normals
    from fixverify.geometry.surfaces import smooth_normals

    step = fixverify.load_part(os.path.join(CORPUS, stem + ".step"))
    stl = fixverify.load_part(os.path.join(CORPUS, stem + ".stl"),
                              units="in" if "inch" in stem else "mm")
    smooth = smooth_normals(stl, stl.centroids, np.arange(stl.triangle_count))
    dist, near = cKDTree(step.centroids).query(stl.centroids)
    outward, exact = exact_normals(stl.centroids, -step.normals[near], step.face_ids[near],
                                   step.cad_faces)
    real = -outward / np.linalg.norm(outward, axis=1, keepdims=True)
    kind = np.array([step.cad_faces[k]["type"] for k in step.face_ids[near]])
    counted = exact & (dist < NEAR * stl.rho)
    rows = []
    for name, m in (("flat", counted & (kind == "plane")), ("curved", counted & (kind != "plane"))):
        if not m.any():
            continue
        facet, shaded = _degrees(stl.normals[m], real[m]), _degrees(smooth[m], real[m])
        rows.append([stem, name, int(m.sum()), round(float(np.quantile(facet, 0.99)), 2),
                     round(float(facet.max()), 2), round(float(np.quantile(shaded, 0.99)), 2),
                     round(float(shaded.max()), 2), int(np.sum(shaded > facet + 0.5))])
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-record", action="store_true", help="print only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from fixverify.errors import FixverifyError

    names = os.listdir(CORPUS)
    stems = sorted({n[:-4] for n in names if n.endswith(".stl")}
                   & {n[:-5] for n in names if n.endswith(".step")})
    columns = ["part", "CAD faces", "triangles", "facet p99 deg", "facet max", "smooth p99 deg",
               "smooth max", "smooth worse by > 0.5 deg"]
    rows = []
    print(" ".join(f"{c:>14s}" for c in columns))
    for stem in stems:
        try:
            got = compare(stem)
        except FixverifyError as e:  # an assembly: no single solid to compare
            print(f"{stem}: {str(e).splitlines()[0][:90]}")
            continue
        for r in got:
            print(" ".join(f"{str(v):>14s}" for v in r))
        rows += got
    if not a.no_record:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record(
            "smooth_normals", "python scripts/smooth_vs_cad.py", columns, rows,
            notes="Each STL triangle's facet and smooth normal against the real surface's "
                  "(its STEP twin's CAD face, analytic faces only), in degrees.")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
