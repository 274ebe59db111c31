"""Write the fine tessellations the tests read (tests/data/fine), made once by OpenCASCADE:

    python scripts/make_fine_exports.py

block_bores at a 1e-3 mm chord (113,032 triangles) takes 13 s to tessellate and bracket_boss
at 2e-3 mm 3 s, which every test run would otherwise pay. The GLB OpenCASCADE writes holds
float32 positions, so the float32 vertices stored here are its numbers exactly.
"""

from __future__ import annotations

import io
import os
import sys

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from tests.fine import FINE, fine_file, tessellate_finely  # noqa: E402

#: (corpus STEP, chord, angle) of each fine export the tests use
EXPORTS = [("block_bores", 1e-3, 0.004), ("bracket_boss", 2e-3, 0.01)]


def main() -> None:
    os.makedirs(FINE, exist_ok=True)
    for name, tol_linear, tol_angular in EXPORTS:
        v, f = tessellate_finely(name, tol_linear, tol_angular)
        assert np.array_equal(v.astype(np.float32).astype(np.float64), v)
        buf = io.BytesIO()
        np.savez_compressed(buf, vertices=v.astype(np.float32), faces=f.astype(np.int32))
        path = fine_file(name, tol_linear, tol_angular)
        with open(path + ".tmp", "wb") as fh:
            fh.write(buf.getvalue())
        os.replace(path + ".tmp", path)
        print(f"{os.path.relpath(path, ROOT)}: {len(f):,} triangles, {len(buf.getvalue()):,} bytes")


if __name__ == "__main__":
    main()
