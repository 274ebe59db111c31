"""Draw a part's convex pieces, the collision model MuJoCo verifies on: its exact prisms
(a prismatic part) or lofted slabs (a layered one) beside CoACD's pieces of the same part.

    python scripts/draw_pieces.py tests/data/corpus/flange.stl docs/flange_pieces.png
    python scripts/draw_pieces.py tests/data/corpus/cast_housing.stl docs/housing_lofts.png

Each piece is drawn in its own colour from one view along the part's longest diagonal;
CoACD's are taken from the decomposition cache (or made, which can take a minute).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)


def _draw(ax, pieces, title: str, view) -> None:
    from matplotlib import colormaps
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from scipy.spatial import ConvexHull

    light = np.array([0.3, -0.5, 0.8])
    light /= np.linalg.norm(light)
    cmap = colormaps["tab20"]
    polys, colours = [], []
    for k, (pv, _) in enumerate(pieces):
        hull = ConvexHull(pv)
        base = np.array(cmap(k % 20)[:3])
        for simplex, eq in zip(hull.simplices, hull.equations):
            polys.append(pv[simplex])
            shade = 0.45 + 0.55 * max(0.0, float(eq[:3] @ light))
            colours.append(np.clip(base * shade, 0, 1))
    ax.add_collection3d(Poly3DCollection(polys, facecolors=colours, edgecolors="none"))
    pts = np.vstack([pv for pv, _ in pieces])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    for set_lim, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        set_lim(m - half, m + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(*view)
    ax.set_axis_off()
    ax.set_title(title, fontsize=11)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part")
    ap.add_argument("out", help="PNG to write")
    ap.add_argument("--view", type=float, nargs=2, default=(35.0, -60.0),
                    metavar=("ELEV", "AZIM"))
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fixverify import load_part
    from fixverify.atomic import write_atomic
    from fixverify.geometry.decompose import CoacdOptions, decompose_part, pieces_said

    part = load_part(a.part)
    exact, info = decompose_part(part)
    coacd, cinfo = decompose_part(part, CoacdOptions(prisms=False))
    fig = plt.figure(figsize=(11, 5.2), dpi=110)
    name = os.path.basename(a.part)
    for i, (pieces, what) in enumerate(((exact, pieces_said(info)),
                                        (coacd, f"{len(coacd)} CoACD pieces"))):
        _draw(fig.add_subplot(1, 2, i + 1, projection="3d"), pieces, f"{name}: {what}",
              a.view)
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_atomic(a.out, buf.getvalue())
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
