"""The command line: exit codes, one-line errors, no traceback, no half-written output."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import fixverify
from fixverify.cli import main
from fixverify.shapes import cube

from .conftest import cli, write_stl


def run_cli(*args):
    """The command in a fresh process, as a shell runs it."""
    return subprocess.run([sys.executable, "-m", "fixverify.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_plan_writes_file_and_json(small_cube_stl, tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", small_cube_stl, "-o", str(out), "--json", "-q"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["format"] == "fixverify.plan/1"
    assert json.loads(out.read_text())["contacts"] == printed["contacts"]


@pytest.mark.slow
def test_plan_scene_check_plans_as_run_does(tmp_path, capsys, monkeypatch):
    # tray.step, seed 0: slid, c3's pin touches CoACD's piece of the pocket's wall; where
    # the scene may not leave its body out of its collisions (as it does, the part's own
    # surface clearing it: test_slide), --scene-check holds c3 where the search put it, as
    # fixverify run plans
    from .conftest import CORPUS

    monkeypatch.setattr("fixverify.sim.scene.FREE_HALVINGS", -1)
    monkeypatch.setattr("fixverify.planning.pins.BODY_MARGIN", 0.0)

    tray = os.path.join(CORPUS, "tray.step")
    out = tmp_path / "p.json"
    # on CoACD's pieces (--no-prisms: the tray is prismatic, and its exact pieces leave
    # every pin clear)
    assert main(["plan", tray, "-q", "--no-prisms", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["search"]["slide_held"] == []
    assert main(["plan", tray, "-q", "--no-prisms", "--scene-check", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["search"]["slide_held"] == [2]
    assert "c3 held where the search put it" in capsys.readouterr().out


@pytest.mark.parametrize("make, message", [
    (lambda d: (d / "missing.stl").as_posix(), "no such file"),
    (lambda d: write_stl(d / "open.stl", *(lambda v, f: (v, f[1:]))(*cube(6))), "not closed"),
    (lambda d: write_stl(d / "two.stl", np.vstack([cube(6)[0], cube(6)[0] + 3]),
                         np.vstack([cube(6)[1], cube(6)[1] + len(cube(6)[0])])), "separate bodies"),
])
def test_bad_mesh_exit_2_one_line_no_output(tmp_path, make, message):
    path = make(tmp_path)
    out = tmp_path / "plan.json"
    r = run_cli("plan", path, "-o", str(out))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".fixverify-")]


def test_usage_error_exit_2_one_line(small_cube_stl, capsys):
    r = cli(capsys, "plan", small_cube_stl, "--mode", "nonsense")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = cli(capsys, "plan", small_cube_stl, "--lam", "-3")
    assert r.returncode == 2 and "lam" in r.stderr


def test_output_folder_missing_exit_2(small_cube_stl, tmp_path, capsys):
    r = cli(capsys, "plan", small_cube_stl, "-o", str(tmp_path / "no" / "such" / "p.json"))
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_verify_bad_plan_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "fixverify.plan/1", "mesh": {}')
    r = cli(capsys, "verify", str(bad))
    assert r.returncode == 2 and "not valid JSON" in r.stderr and "Traceback" not in r.stderr


def test_plan_file_finds_its_mesh_from_any_folder(small_cube_stl, tmp_path, monkeypatch):
    from fixverify import read_plan

    sub = tmp_path / "plans"
    sub.mkdir()
    out = sub / "p.json"
    assert main(["plan", small_cube_stl, "-o", str(out), "-q", "--max-visits", "50"]) == 0
    monkeypatch.chdir(tmp_path)
    p = read_plan("plans/p.json")
    assert os.path.samefile(p.mesh["path"], small_cube_stl)


BLOCK_FIXTURE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                             "fixverify", "scenes", "block_fixture.toml")


def test_verify_fixture_exit_codes_and_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    r = cli(capsys, "verify", "--fixture", BLOCK_FIXTURE, "--trials", "2", "-q", "--locator-tolerance",
            "0.05", "-o", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    for name in ("closure", "buildable", "rigid", "controls", "accuracy"):
        assert any(line.startswith(name) for line in r.stdout.splitlines()), name
    doc = json.loads(out.read_text())
    assert doc["verdict"] == "PASS" and doc["accuracy"]["locators"][0] == "A1"
    assert doc["accuracy"]["worst_displacement"] == pytest.approx(
        0.05 * doc["accuracy"]["worst_displacement_per_unit"])
    r = cli(capsys, "verify", "--fixture", BLOCK_FIXTURE.replace(".toml", "_misplaced.toml"),
            "--trials", "1", "-q")
    assert r.returncode == 1 and "'B2'" in r.stdout


def test_verify_fixture_bad_input_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(open(BLOCK_FIXTURE).read().replace("point = [38.0, 0.0, 8.0]",
                                                      "point = [38.0, -9.0, 8.0]"))
    r = cli(capsys, "verify", "--fixture", str(bad), "-q")  # its mesh, block.stl, is not beside it
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    scenes = os.path.dirname(BLOCK_FIXTURE)
    r = cli(capsys, "verify", "--fixture", str(bad), os.path.join(scenes, "block.stl"), "-q")
    assert r.returncode == 2 and "locator 'B1' is 9 mm from the part's surface" in r.stderr
    assert "Traceback" not in r.stderr
    r = cli(capsys, "verify", "-q")
    assert r.returncode == 2 and "--fixture" in r.stderr


def test_plan_fixture_out_then_verify_it(small_cube_stl, tmp_path, capsys):
    fx = tmp_path / "fx.toml"
    assert main(["plan", small_cube_stl, "-q", "--max-visits", "2000", "--fixture-out", str(fx)]) == 0
    text = fx.read_text()
    assert text.startswith('format = "fixverify.fixture/1"') and text.count("[[locator]]") == 7
    assert text.count('role = "clamp"') == 1
    r = cli(capsys, "verify", "--fixture", str(fx), "--trials", "2", "-q", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["verdict"] == "PASS"


def test_plan_objective_options(small_cube_stl, capsys):
    r = cli(capsys, "plan", small_cube_stl, "--objective", "bounded", "-q")
    assert r.returncode == 2 and "max_displacement" in r.stderr
    r = cli(capsys, "plan", small_cube_stl, "--objective", "bounded", "--max-displacement", "-1", "-q")
    assert r.returncode == 2 and "positive" in r.stderr


def test_plan_contacts_option(small_cube_stl, tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", small_cube_stl, "--contacts", "9", "-o", str(out), "--json", "-q",
                 "--max-visits", "300", "--kicks", "0"]) == 0
    assert len(json.loads(out.read_text())["contacts"]) == 9
    r = cli(capsys, "plan", small_cube_stl, "--contacts", "5", "-q")
    assert r.returncode == 2 and "contacts=5" in r.stderr and "Traceback" not in r.stderr


def test_build_writes_the_toolmakers_files_and_says_how_the_part_loads(tmp_path, capsys):
    out = tmp_path / "built"
    r = run_cli("build", BLOCK_FIXTURE, "-o", str(out), "--no-verify", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "loading   along (+0, +0, +1), clamps retracted" in r.stdout
    for name in ("build.json", "fixture.glb", "fixture.png"):
        assert (out / name).is_file(), name
    from fixverify.report.build import cad_available

    assert (out / "fixture.step").is_file() == cad_available()
    doc = json.loads((out / "build.json").read_text())
    assert doc["unit"] == "mm" and doc["interferences"] == [] and doc["loading_direction"] == [0.0, 0.0, 1.0]
    bad = tmp_path / "kit.toml"
    bad.write_text('format = "fixverify.catalogue/1"\n[plate]\nthickness = 0\n')
    r = cli(capsys, "build", BLOCK_FIXTURE, "-o", str(tmp_path / "x"), "--catalogue", str(bad), "-q")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "[plate] thickness = 0; give a positive number of mm" in r.stderr
    assert not (tmp_path / "x").exists()  # nothing half-written


def test_what_run_writes_is_read_as_a_plan(tmp_path, capsys):
    # fixverify run -o writes the plan and its report: render and plot read the plan in it
    from fixverify.planning.files import read_plan

    out = tmp_path / "run.json"
    assert main(["run", fixverify.bundled("cube.stl"), "-q", "--trials", "2", "--max-visits",
                 "300", "--kicks", "2", "-o", str(out)]) == 0
    both = json.loads(out.read_text())
    assert set(both) == {"plan", "report"} and both["report"]["verdict"] == "PASS"
    assert read_plan(out).quality == both["plan"]["quality"]
    assert main(["plot", str(out), "-o", str(tmp_path / "trace.png")]) == 0
    assert (tmp_path / "trace.png").stat().st_size > 1000
