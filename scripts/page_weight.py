"""How much the HTML report weighs: the bundled parts and a 40k-triangle part.

    python scripts/page_weight.py            # writes docs/perf/page_weight.json
    python scripts/page_weight.py --no-json  # prints only

Each part is planned with default options and verified with 2 trials a mode (the page's
size hardly depends on the trials: the 3-D view keeps the forces of at most 5 a mode); the
page is what ``fixverify run PART --html`` writes. Columns: the part's triangles as the
page draws them, the whole page, the embedded viewer script (three.js, the same on every
page), the scene's GLB before base64, the two pictures (PNG, before base64).
"""

from __future__ import annotations

import argparse
import base64
import os
import re
import sys
import tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

from fixverify import load_part, plan  # noqa: E402
from fixverify.geometry.mesh import part_from_arrays  # noqa: E402
from fixverify.report.page import _viewer_script, write_html  # noqa: E402
from fixverify.shapes import sausage  # noqa: E402
from fixverify.sim.verify import verify  # noqa: E402


def parts():
    for name, units in (("cube", None), ("sausage", None), ("bracket", None), ("block", "mm")):
        path = os.path.join(ROOT, "fixverify", "scenes", name + ".stl")
        yield name + ".stl", load_part(path, units=units)
    # 40,536 triangles, kept as they are (no remeshing)
    yield "sausage 124 x 124", part_from_arrays(*sausage(n_theta=124, n_phi=124), remesh="never")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-json", action="store_true", help="print only; write no record")
    a = ap.parse_args(argv)
    rows = []
    script = len(_viewer_script().encode())
    with tempfile.TemporaryDirectory() as tmp:
        for name, part in parts():
            p = plan(part)
            r = verify(p, part=part, trials=2)
            path = os.path.join(tmp, "page.html")
            write_html(path, p, r, part)
            text = open(path, encoding="utf-8").read()
            glb = re.search(r'FV\.start\(document\.getElementById\("fv-view"\), "([^"]+)"', text)
            pngs = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", text)
            row = [name, part.triangle_count, round(len(text.encode()) / 1e6, 3),
                   round(script / 1e6, 3), round(len(base64.b64decode(glb.group(1))) / 1e6, 3),
                   round(sum(len(base64.b64decode(x)) for x in pngs) / 1e6, 3)]
            print(*row, sep="\t", flush=True)
            rows.append(row)
    if not a.no_json:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from perf import write_record

        path = write_record(
            "page_weight", "python scripts/page_weight.py",
            ["part", "triangles", "page MB", "viewer script MB", "GLB MB", "pictures MB"], rows,
            notes="MB = 10^6 bytes. The GLB and pictures are embedded as base64 (4/3 of their size).")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
