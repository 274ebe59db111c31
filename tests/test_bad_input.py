"""A corpus of hostile input: each gives exit 2 and one line saying what is wrong, or (where
the input can be repaired) a plan and a warning. No traceback, no output file."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from fixverify.cli import main
from fixverify.shapes import cube, stl_bytes

from .conftest import write_stl


def _ascii_stl(v, f, nan=False):
    lines = ["solid bad"]
    for t in f:
        lines.append(" facet normal 0 0 0\n  outer loop")
        for k in t:
            x, y, z = v[k]
            lines.append(f"   vertex {'nan' if nan else x} {y} {z}")
        lines.append("  endloop\n endfacet")
    lines.append("endsolid bad")
    return "\n".join(lines)


def _corpus(d):
    v, f = cube(6)
    two_v = np.vstack([v, v + 3])
    two_f = np.vstack([f, f + len(v)])
    files = {
        "empty.stl": b"",
        "random.stl": np.random.default_rng(0).bytes(5000),
        "truncated.stl": stl_bytes(v, f)[: 84 + 50 * 100 + 17],
        "nan.stl": _ascii_stl(v, f, nan=True).encode(),
        "one_triangle.stl": stl_bytes(v, f[:1]),
        "open_box.stl": stl_bytes(v, f[f[:, 0] >= 0][:-72]),
        "two_cubes.stl": stl_bytes(two_v, two_f),
        "flat.stl": stl_bytes(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float),
                              np.array([[0, 1, 2], [0, 2, 3]])),
        "picture.obj": b"\x89PNG\r\n\x1a\n" + np.random.default_rng(1).bytes(400),
    }
    for name, data in files.items():
        (d / name).write_bytes(data)
    return files


EXPECTED = {
    "empty.stl": "empty",
    "random.stl": "truncated or corrupt",
    "truncated.stl": "truncated",
    "nan.stl": "NaN",
    "one_triangle.stl": "cannot enclose",
    "open_box.stl": "not closed",
    "two_cubes.stl": "separate bodies",
    "flat.stl": "cannot enclose|not closed|no volume",
    "picture.obj": "cannot read|no triangles",
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_mesh(tmp_path, capsys, name):
    _corpus(tmp_path)
    out = tmp_path / "plan.json"
    assert main(["plan", str(tmp_path / name), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert re.search(EXPECTED[name], err[0]), err[0]
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".fixverify-")]


def test_inside_out_is_fixed_with_a_warning(tmp_path, capsys):
    v, f = cube(8)
    path = write_stl(tmp_path / "inv.stl", v, f[:, ::-1])
    assert main(["plan", path, "-q", "--max-visits", "50", "--remesh", "never"]) == 0
    cap = capsys.readouterr()
    assert "inside-out" in cap.err and "inverted" in cap.out


def test_duplicate_and_zero_area_triangles_are_repaired(tmp_path, capsys):
    v, f = cube(8)
    f2 = np.vstack([f, f[:5], [[f[0, 0], f[0, 1], f[0, 0]]]])
    path = write_stl(tmp_path / "dup.stl", v, f2)
    assert main(["plan", path, "-q", "--max-visits", "50", "--remesh", "never"]) == 0
    assert "duplicate" in capsys.readouterr().out


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_extreme_scales_plan_and_keep_quality(tmp_path, capsys, scale):
    from fixverify import load_part, quality

    v, f = cube(8)
    ref = tmp_path / "ref.json"
    main(["plan", write_stl(tmp_path / "u.stl", v, f), "-o", str(ref), "-q", "--remesh", "never"])
    out = tmp_path / "x.json"
    path = write_stl(tmp_path / "x.stl", v * scale, f)
    assert main(["plan", path, "-o", str(out), "-q", "--remesh", "never"]) == 0
    a, b = json.loads(ref.read_text()), json.loads(out.read_text())
    assert b["form_closure"] and b["quality"] > 0
    # the same contacts have the same Q at any scale (lam = 1/rho); the search itself may
    # break exact ties differently once float32 rounds the coordinates differently
    part = load_part(path, remesh="never")
    points = np.array([c["point"] for c in a["contacts"]]) * scale
    normals = np.array([c["normal"] for c in a["contacts"]])
    q = quality(points, normals, 1 / part.rho, part.center_mass)
    np.testing.assert_allclose(q, a["quality"], rtol=1e-5)


def test_far_offset_beyond_float32_is_refused(tmp_path, capsys):
    v, f = cube(8)  # at 1e9 float32 resolves 64 m: the unit cube collapses
    path = write_stl(tmp_path / "far.stl", v + 1e9, f)
    assert main(["plan", path, "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search("zero area|no volume|not closed|non-manifold|enclose", err[0])


def _good_plan(tmp_path, small_cube_stl):
    out = tmp_path / "good.json"
    assert main(["plan", small_cube_stl, "-o", str(out), "-q", "--max-visits", "200"]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("edit, message", [
    (lambda d: "{" + json.dumps(d)[:300], "not valid JSON"),
    (lambda d: json.dumps({k: v for k, v in d.items() if k != "contacts"}), "missing field 'contacts'"),
    (lambda d: json.dumps(dict(d, format="fixverify.plan/9")), "format"),
    (lambda d: json.dumps(dict(d, contacts=[dict(c, triangle=10**7) for c in d["contacts"]])),
     "not in the mesh"),
    (lambda d: json.dumps(dict(d, contacts=d["contacts"][:5])), "7 contacts"),
    (lambda d: json.dumps(dict(d, lam="big")), "'lam' must be a finite number"),
])
def test_bad_plan_file(tmp_path, capsys, small_cube_stl, edit, message):
    d = _good_plan(tmp_path, small_cube_stl)
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text(edit(d))
    out = tmp_path / "report.json"
    assert main(["verify", str(bad), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()
