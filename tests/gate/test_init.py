"""`fixverify check --init DIR`: a baseline from a folder of parts."""

from __future__ import annotations

import os
import shutil

import pytest

from fixverify.gate.check import read_baseline

from ..conftest import SCENES, cli


def _cli(capsys, *args):
    return cli(capsys, "check", *args)


@pytest.mark.slow
def test_init_writes_the_parts_that_plan_and_lists_the_rest(tmp_path, capsys):
    parts = tmp_path / "parts"
    (parts / "sub").mkdir(parents=True)
    shutil.copy(os.path.join(SCENES, "bracket.stl"), parts / "bracket.stl")
    shutil.copy(os.path.join(SCENES, "block.stl"), parts / "sub" / "block.stl")
    (parts / "broken.stl").write_bytes(b"solid nothing\nendsolid\n")
    (parts / "notes.txt").write_text("not a part")
    out = tmp_path / "ci" / "baseline.toml"
    out.parent.mkdir()
    r = _cli(capsys, "--init", str(parts), "-o", str(out), "--no-verify", "--units", "mm", "-j", "1", "-q")
    assert r.returncode == 2, r.stdout + r.stderr  # a part was left out
    assert "left out: broken.stl: cannot plan:" in r.stdout
    assert "wrote" in r.stdout and "(2 of 3 parts)" in r.stdout
    got = read_baseline(str(out))
    assert [p.name for p in got] == ["bracket.stl", "sub/block.stl"]
    assert all(p.quality > 0 and p.plan == {"units": "mm"} and not p.verify for p in got)
    assert os.path.samefile(got[1].mesh, parts / "sub" / "block.stl")  # relative to the file
    # the written baseline gates green
    r = _cli(capsys, str(out), "-j", "1", "-q")
    assert r.returncode == 0, r.stdout + r.stderr


def test_init_needs_output_and_a_folder(tmp_path, capsys):
    r = _cli(capsys, "--init", str(tmp_path), "-q")
    assert r.returncode == 2 and "-o baseline.toml" in r.stderr
    r = _cli(capsys, "--init", str(tmp_path / "none"), "-o", str(tmp_path / "b.toml"), "-q")
    assert r.returncode == 2 and "not a folder" in r.stderr
    r = _cli(capsys, "--init", str(tmp_path), "-o", str(tmp_path / "b.toml"), "-q")
    assert r.returncode == 2 and "holds no part files" in r.stderr and not (tmp_path / "b.toml").exists()
    r = _cli(capsys, "-q")
    assert r.returncode == 2 and "--init DIR" in r.stderr
