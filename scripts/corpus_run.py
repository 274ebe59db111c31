"""Plan and verify every part of the real-part corpus; Q with and without pins.

    python scripts/corpus_run.py            # cold: FIXVERIFY_CACHE in a fresh temporary folder
    python scripts/corpus_run.py --warm     # with the user's decomposition cache
    python scripts/corpus_run.py --fine     # also fine CAD STL exports of three parts

Writes docs/perf/corpus.json (--no-json: none), which
`python scripts/perf.py` shows in docs/performance.md.

For each corpus file (not the assembly): the plan `fixverify run` makes (locator pins; on
the faces, or on two holes when no face fixture holds the part; clear of what MuJoCo's
convex pieces object to), its Q, pin radius and the contactable
share of the surface; the point-contact Q of the faces (pin radius 0) for comparison; the verdict of `verify`, the number of convex pieces and how they were made (hull, prisms or coacd), the fixture's
amplification (how far the part moves per unit of contact give) and how much stiffer than
the default the scenes were made to judge it; the cold (or warm) wall time of plan + verify.
--fine adds STL exports of block_bores, bracket_boss and housing at a fine chord (what a CAD
system writes when asked for a smooth STL: 10^4 to 10^5 triangles, float32, mm), made with
cascadio in a temporary folder; the wall time then includes the intake's decimation.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import tempfile
import time
import warnings

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # perf.py

#: (part, chord mm, angle rad) of the fine exports
FINE = (("block_bores", 3e-4, 0.003), ("bracket_boss", 2e-3, 0.01), ("housing", 2e-3, 0.01))


def _fine_exports(folder: str) -> list[str]:
    import io

    import cascadio
    import numpy as np
    import trimesh

    from fixverify.shapes import stl_bytes

    out = []
    for name, chord, angle in FINE:
        with open(os.path.join(ROOT, "tests", "data", "corpus", name + ".step"), "rb") as fh:
            glb = cascadio.to_glb_bytes(fh.read(), cascadio.FileType.STEP, tol_linear=chord,
                                        tol_angular=angle, use_parallel=False)
        m = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh")
        m.merge_vertices()
        path = os.path.join(folder, f"{name}_fine_{len(m.faces)}.stl")
        with open(path, "wb") as fh:
            fh.write(stl_bytes(np.asarray(m.vertices) * 1000.0, np.asarray(m.faces)))
        out.append(path)
    return out



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--warm", action="store_true")
    ap.add_argument("--fine", action="store_true")
    ap.add_argument("--no-json", action="store_true", help="write no docs/perf record")
    a = ap.parse_args(argv)
    if not a.warm:
        os.environ["FIXVERIFY_CACHE"] = tempfile.mkdtemp(prefix="fixverify-cold-")
    warnings.simplefilter("ignore")
    from fixverify import load_part, plan, verify
    from fixverify.sim.verify import scene_check

    files = sorted(p for p in glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*"))
                   if "two_blocks" not in p and "assembly" not in p)
    if a.fine:
        files += _fine_exports(tempfile.mkdtemp(prefix="fixverify-fine-"))
    print(f"{'part':26s} {'Q pins':>7s} {'r':>6s} {'share':>5s} {'Q point':>7s} {'verdict':8s} "
          f"{'reason':18s} {'pieces':>12s} {'amplif':>6s} {'stiff':>5s} {'plan+verify s':>13s}")
    rows = []
    for path in files:
        name = os.path.basename(path)
        unit = None if path.endswith(".step") else ("in" if "_inch" in name else "mm")
        t = time.perf_counter()
        part = load_part(path, units=unit)
        p = plan(part, layout_check=scene_check())  # as fixverify run plans
        r = verify(p, part=part)
        dt = time.perf_counter() - t
        q0 = plan(part, pin_radius=0, layout="faces").quality  # the face search's, with points
        layout = "holes" if p.pins.get("layout") else "faces"
        pieces = f"{r.part['pieces']} {r.settings['coacd'].get('method') or ''}".strip()
        print(f"{name:26s} {p.quality:7.4f} {p.pins['pin_radius_units']:6.3g} "
              f"{p.pins['contactable_share']:5.2f} {q0:7.4f} {r.verdict.name:8s} "
              f"{r.reason.name.lower():18s} {pieces:>12s} "
              f"{r.check('rigid').data.get('amplification', float('nan')):6.3g} "
              f"{r.settings['stiffening']:5.3g} {dt:13.1f}", flush=True)
        radii = p.pin_radii / part.scale
        pin = (f"{radii.min():.3g}-{radii.max():.3g}" if p.pins.get("mixed")
               else f"{p.pins['pin_radius_units']:.3g}")
        rows.append([name, layout, round(p.quality, 4), pin, round(p.pins["contactable_share"], 2),
                     round(q0, 4), r.verdict.name, r.reason.name.lower(), pieces,
                     round(dt, 1)])
    if not a.no_json:
        from perf import write_record

        cmd = "python scripts/corpus_run.py" + (" --warm" if a.warm else "") + (
            " --fine" if a.fine else "")
        path = write_record(
            "corpus", cmd, ["part", "layout", "Q (pins)", "pin r (part unit)", "pin share",
                            "Q (points, faces)",
                            "verdict", "reason", "convex pieces",
                            "plan + verify s" + (" (warm)" if a.warm else " (cold)")], rows,
            "Every corpus file but the assembly: the default plan, verified in MuJoCo.")
        print(f"wrote {os.path.relpath(path, ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
