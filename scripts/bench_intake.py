"""Intake on the real-part corpus: triangles in and out, area ratio, time, and Q per unit.

    python scripts/bench_intake.py            # every corpus file, preprocessing time and counts
    python scripts/bench_intake.py --plans    # also plan each part in m, cm, mm and in
    python scripts/bench_intake.py --rough    # also the pin's disc share on noisier scans

Each file of tests/data/corpus is loaded as a user would (STL in mm, or in inches for the
_inch part; STEP in its own unit); the time is the whole load_part (read, merge, checks,
remeshing). --plans plans every part with default options in each unit and prints whether
contacts and Q agree. Then the over-fine meshes, with their exact Hausdorff distance to
the input (every vertex, edge midpoint and centroid of both): the scan-like mesh (the block
bisected to ~318k triangles, noise of 2e-5 of its size along the normals; also its distance
to the part scanned) and fine CAD exports (OpenCASCADE at a fine chord, as a CAD system
writes a fine STL).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from fixverify import load_part, plan  # noqa: E402
from fixverify.geometry.mesh import UNITS  # noqa: E402
from fixverify.geometry.remesh import (  # noqa: E402
    areas_of,
    bisect_to_area,
    hausdorff,
    prepare_surface,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--plans", action="store_true")
    ap.add_argument("--rough", action="store_true")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    load_part(os.path.join(ROOT, "tests", "data", "corpus", "tray.step"))  # warm imports
    files = sorted(glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*")))
    rows = []
    print(f"{'file':20s} {'in':>6s} {'out':>6s} {'max/med':>7s} {'load s':>6s}  units  same plan in m/cm/mm/in")
    for path in files:
        name = os.path.basename(path)
        if name.startswith(("two_blocks", "assembly")):  # refused, by design: not one part
            continue
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        t = time.perf_counter()
        part = load_part(path, units=unit)
        dt = time.perf_counter() - t
        raw = next((s for s in part.source["preprocess"] if "rule: " in s), "")
        n_in = raw.split("rule: ")[1].split(" ")[0] if "rule: " in raw else str(part.triangle_count)
        same = ""
        if a.plans:
            ps = [plan(load_part(path, units=u)) for u in UNITS]
            ok = all([c.triangle for c in p.contacts] == [c.triangle for c in ps[0].contacts]
                     and abs(p.quality - ps[0].quality) <= 1e-9 * abs(ps[0].quality) for p in ps)
            same = f"{'yes' if ok else 'NO'} (Q {ps[0].quality:.4f})"
        ratio = part.areas.max() / np.median(part.areas)
        print(f"{name:20s} {n_in:>6s} {part.triangle_count:6d} {ratio:7.2f} {dt:6.2f}  "
              f"{part.source['units']:5s}  {same}")
        rows.append([name, n_in, part.triangle_count, round(float(ratio), 2), round(dt, 2),
                     part.source["units"], same or "not planned (--plans)"])
    import io

    import cascadio
    import trimesh

    corpus = os.path.join(ROOT, "tests", "data", "corpus")
    m = trimesh.load(os.path.join(corpus, "block_bores.stl"), force="mesh")
    v, f, _ = bisect_to_area(m.vertices, m.faces, m.area / 200_000)
    size = np.linalg.norm(np.ptp(v, axis=0))
    vn = trimesh.Trimesh(v, f, process=False).vertex_normals
    v = v + vn * np.random.default_rng(0).normal(scale=2e-5 * size, size=(len(v), 1))
    dense = [("scan-like block", v, f, (m.vertices, m.faces))]
    for name, chord, angle in (("bracket_boss", 2e-3, 0.01), ("block_bores", 1e-3, 0.004),
                               ("block_bores", 3e-4, 0.003)):
        with open(os.path.join(corpus, name + ".step"), "rb") as fh:
            glb = cascadio.to_glb_bytes(fh.read(), cascadio.FileType.STEP, tol_linear=chord,
                                        tol_angular=angle, use_parallel=False)
        e = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh")
        e.merge_vertices()
        dense.append((f"{name} fine export", np.asarray(e.vertices), np.asarray(e.faces), None))
    print(f"\n{'over-fine mesh':24s} {'in':>7s} {'out':>6s} {'max/med':>7s} {'s':>5s}  "
          "Hausdorff/size (to the part scanned)")
    for name, v, f, clean in dense:
        size = np.linalg.norm(np.ptp(v, axis=0))
        t = time.perf_counter()
        r = prepare_surface(v, f)
        dt = time.perf_counter() - t
        h = hausdorff(r.vertices, r.faces, v, f, max_points=None) / size
        ar = areas_of(r.vertices, r.faces)
        extra = ""
        if clean is not None:
            extra = f" ({hausdorff(r.vertices, r.faces, *clean, max_points=None) / size:.2e})"
        print(f"{name:24s} {len(f):7d} {len(r.faces):6d} {ar.max() / np.median(ar):7.2f} {dt:5.2f}  "
              f"{h:.2e}{extra}")
        rows.append([name, len(f), len(r.faces), round(float(ar.max() / np.median(ar)), 2),
                     round(dt, 2), "", f"Hausdorff/size {h:.2e}{extra}"])
    if a.rough:
        _rough(corpus)
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record("intake", "python scripts/bench_intake.py" + (
            " --plans" if a.plans else ""), ["mesh", "triangles in", "out", "max/median area",
                                            "load s", "unit", "plans / distance"], rows,
            "Corpus files as a user loads them, then over-fine meshes through prepare_surface; "
            "the distance is the exact Hausdorff distance over the size (in brackets: to the "
            "part scanned).")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


def _rough(corpus: str) -> None:
    """The share of the surface where the default pin's disc fits (normals within 2 deg),
    on the scan-like block at growing noise (seeded, along the normals, / L)."""
    import tempfile

    import trimesh

    from fixverify.planning.pins import contactable, default_pin_radius
    from fixverify.shapes import stl_bytes

    m = trimesh.load(os.path.join(corpus, "block_bores.stl"), force="mesh")
    v0, f0, _ = bisect_to_area(m.vertices, m.faces, m.area / 200_000)
    size = np.linalg.norm(np.ptp(v0, axis=0))
    vn = trimesh.Trimesh(v0, f0, process=False).vertex_normals
    print(f"\n{'scan noise / L':>14s} {'disc share':>10s}")
    with tempfile.TemporaryDirectory() as tmp:
        for sigma in (0.0, 2e-5, 5e-5, 1e-4, 2e-4):
            v = v0 + vn * np.random.default_rng(0).normal(scale=sigma * size, size=(len(v0), 1))
            path = os.path.join(tmp, "scan.stl")
            with open(path, "wb") as fh:
                fh.write(stl_bytes(v, f0))
            part = load_part(path, units="mm")
            c = contactable(part, default_pin_radius(part))
            share = part.areas[c.disc].sum() / part.areas.sum()
            print(f"{sigma:14.0e} {share:10.2f}", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
