"""The CI gate: shipped baseline passes, regressions fail, bad baselines exit 2, JUnit."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import pytest

import fixverify
from fixverify.cli import main
from fixverify.errors import BaselineError
from fixverify.gate.check import read_baseline

from ..conftest import SCENES


def _baseline(tmp_path, small_cube_stl, quality, extra=""):
    shutil.copy(small_cube_stl, tmp_path / "c.stl")
    text = f"""[defaults]
tolerance = 0.001

[[part]]
name = "small"
mesh = "c.stl"
quality = {quality}
{extra}
[part.plan]
seed = 1
max_visits = 600
"""
    path = tmp_path / "baseline.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.slow
@pytest.mark.xdist_group("gate")  # with the other users of the session's serial gate run
def test_shipped_baseline_passes(capsys, shipped_gate_serial):
    import io

    from fixverify.cli import print_gate

    assert main(["check", f"{SCENES}/baseline.toml", "-j", "2"]) == 0
    out = capsys.readouterr().out
    for name in ("cube", "sausage", "bracket"):
        assert name in out
    table = io.StringIO()
    print_gate(shipped_gate_serial, table)
    assert out == table.getvalue()  # two processes print what one does


def test_regression_fails_with_junit(tmp_path, small_cube_stl, capsys):
    path = _baseline(tmp_path, small_cube_stl, 0.0)
    assert main(["check", path, "--update"]) == 0
    assert read_baseline(path)[0].quality > 0.05
    assert main(["check", path]) == 0
    raised = read_baseline(path)[0].quality + 0.05
    path2 = _baseline(tmp_path, small_cube_stl, raised)
    junit = tmp_path / "j.xml"
    assert main(["check", path2, "--junit", str(junit)]) == 1
    suite = ET.parse(junit).getroot()
    assert suite.get("failures") == "1"
    (failure,) = suite.iter("failure")
    assert "baseline" in failure.get("message")
    assert "FAIL" in capsys.readouterr().out


def test_gate_page_links_every_part(tmp_path, small_cube_stl):
    # a regressed (plan-only) part and one that cannot plan (its mesh is missing): the page
    # says so, the part that planned links its own report, the other has none
    path = _baseline(tmp_path, small_cube_stl, 0.5, extra="")
    with open(path, "a") as fh:
        fh.write('\n[[part]]\nname = "gone"\nmesh = "nothere.stl"\nquality = 0.1\n')
    page = tmp_path / "out" / "gate.html"
    page.parent.mkdir()
    assert main(["check", path, "--html", str(page), "-q", "-j", "1"]) == 1
    text = page.read_text()
    assert "2 of 2 parts failed" in text and "cannot plan" in text
    assert '<a href="gate_parts/small.html">small</a>' in text
    assert "<td>gone</td>" in text and "nothere.stl" in text
    assert text.count('<tr class="fail">') == 2
    own = (tmp_path / "out" / "gate_parts" / "small.html").read_text()
    assert "planned, not verified" in own and 'data-fv' not in own.split("<script>")[0]
    assert "FV.start(" in own  # its 3-D view
    assert not (tmp_path / "out" / "gate_parts" / "gone.html").exists()


@pytest.mark.parametrize("text, message", [
    ("[[part]]\nname = 'a'\nmesh = 'c.stl'\nquality = 'high'\n", "'quality' must be"),
    ("[[part]]\nname = 'a'\nmesh = 'c.stl'\n", "missing 'quality'"),
    ("[[part]]\nname = 'a'\nmesh = 'c.stl'\nquality = 0.1\n[part.plan]\nseed = true\n", "'seed' must be int"),
    ("[[part]]\nname = 'a'\nmesh = 'c.stl'\nquality = 0.1\n[part.plan]\nspeed = 3\n", "unknown plan option"),
    ("this is [ not toml", "not valid TOML"),
    ("[defaults]\ntolerance = 0.1\n", "at least one"),
    ("[[part]]\nname = 'a'\nmesh = 'c.stl'\nquality = 0.1\n[part.plan]\ncatalogue = 'kit.toml'\n",
     "catalogue .*kit.toml: no such file"),
])
def test_malformed_baseline_exit_2(tmp_path, text, message, capsys):
    path = tmp_path / "b.toml"
    path.write_text(text)
    with pytest.raises(BaselineError, match=message):
        read_baseline(str(path))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_a_baseline_names_the_kit_a_part_is_planned_for(tmp_path):
    # [part.plan] catalogue: relative to the baseline, handed to plan() as the kit, and
    # written back relative by --init/--update's text
    from fixverify.gate.check import CheckResult, baseline_text

    (tmp_path / "kits").mkdir()
    (tmp_path / "kits" / "kit.toml").write_text(open(fixverify.bundled("catalogue.toml")).read())
    path = tmp_path / "b.toml"
    path.write_text("[[part]]\nname = 'a'\nmesh = 'c.stl'\nquality = 0.1\n[part.plan]\n"
                    "buildable_from = 'base'\ncatalogue = 'kits/kit.toml'\n")
    (part,) = read_baseline(str(path))
    assert part.plan["catalogue"] == str(tmp_path / "kits" / "kit.toml")
    text, _ = baseline_text([CheckResult(part, 0.1, None, True, "ok", 0.0)], str(path), False)
    assert 'catalogue = "kits/kit.toml"' in text
