"""Build the bundled parts in fixverify/scenes/ byte for byte.

    python scripts/make_scenes.py            # writes fixverify/scenes/cube.stl, sausage.stl, bracket.stl, block.stl
    python scripts/make_scenes.py --check    # rebuilds in memory, exit 1 if a file differs

* cube.stl: side 1 centred at the origin, each face a 42 x 42 grid of squares split in two
  (21,168 triangles; the paper's had 21,312).
* sausage.stl: a tube of radius 0.5 around a circular arc of radius 2 through 90 degrees in
  the xy plane, closed by hemispherical ends, ~19,000 triangles of nearly equal area, centre
  of mass at the origin. The tube's rings use an equal-area angular spacing
  (s(theta) = R theta + r sin theta is split evenly), so every tube triangle has the same
  area; the caps use latitude rings with vertex counts proportional to their circumference.
* bracket.stl: an L-shaped bracket (80 x 60 x 40 mm legs 12 mm thick), deliberately coarse
  (a few dozen triangles) so that it exercises remeshing; non-convex, for verification.
* block.stl: a 100 x 60 x 30 mm block (numbers in mm) with one corner chamfered, for the
  3-2-1-plus-clamp fixture files block_fixture.toml and block_fixture_misplaced.toml.
* plate.step: the test corpus's plate_holes.step (scripts/make_corpus.py), copied, for the
  face-and-two-holes fixture file plate_fixture.toml; --check compares the two.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from fixverify.shapes import bracket, chamfered_block, cube, sausage, stl_bytes  # noqa: E402

SCENES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixverify", "scenes")

PARTS = {"cube.stl": cube, "sausage.stl": sausage, "bracket.stl": bracket,
         "block.stl": chamfered_block}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the files on disk")
    ap.add_argument("--out", default=SCENES, help="folder (default: fixverify/scenes/)")
    args = ap.parse_args(argv)
    bad = 0
    for name, make in PARTS.items():
        v, f = make()
        data = stl_bytes(v, f)
        path = os.path.join(args.out, name)
        if args.check:
            same = os.path.exists(path) and open(path, "rb").read() == data
            print(f"{name}: {'identical' if same else 'DIFFERS'} ({len(f)} triangles)", file=sys.stderr)
            bad += not same
        else:
            os.makedirs(args.out, exist_ok=True)
            tmp = path + ".tmp"
            with open(tmp, "wb") as fh:
                fh.write(data)
            os.replace(tmp, path)
            print(f"wrote {path} ({len(f)} triangles)", file=sys.stderr)
    plate = os.path.join(os.path.dirname(SCENES), "..", "tests", "data", "corpus", "plate_holes.step")
    if args.check and os.path.exists(plate):
        same = open(plate, "rb").read() == open(os.path.join(args.out, "plate.step"), "rb").read()
        print(f"plate.step: {'identical to' if same else 'DIFFERS from'} the corpus's plate_holes.step",
              file=sys.stderr)
        bad += not same
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
