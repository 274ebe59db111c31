"""How much of each face plan's Q holds on the smooth surface the mesh stands for.

    python scripts/smooth_share.py

For every STL of the corpus and the bundled parts: the default plan on the faces only
(layout="faces", 3 kicks), its Q, the Q of the same contacts with the normals of
fixverify.geometry.surfaces.smooth_normals, their ratio (the closure check fails a plan
below SMOOTH_Q_SHARE = 0.5 as holding the facets only) and the largest angle between a
facet normal and its smooth normal. Prints one line a part.
"""

from __future__ import annotations

import glob
import os
import sys
import warnings

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)


def main() -> int:
    warnings.simplefilter("ignore")
    import numpy as np

    import fixverify
    from fixverify.geometry.surfaces import smooth_normals

    files = sorted(glob.glob(os.path.join(ROOT, "tests", "data", "corpus", "*.stl")))
    files += [fixverify.bundled(n) for n in ("cube.stl", "bracket.stl", "sausage.stl", "block.stl")]
    for path in files:
        name = os.path.basename(path)
        if "assembly" in name:
            continue
        p = fixverify.plan(path, kicks=3, layout="faces")
        part = fixverify.load_part(path)
        n = smooth_normals(part, p.points, [c.triangle for c in p.contacts])
        qs = fixverify.quality(p.points, n, p.lam, p.reference_point)
        dev = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n, p.normals), -1, 1))).max()
        ratio = qs / p.quality if p.quality > 0 else float("nan")
        print(f"{name:28s} Q {p.quality:.4g}  Q smooth {qs:.4g}  share {ratio:.3g}  "
              f"largest normal change {dev:.2f} deg", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
