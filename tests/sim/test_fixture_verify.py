"""Verifying a designer's fixture: N contacts, buildability by name, locating accuracy
proven in MuJoCo, and the plan -> fixture file -> verify round trip."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from fixverify import plan
from fixverify.planning.files import part_for_plan
from fixverify.planning.fixture import fixture_from_plan, read_fixture, write_fixture
from fixverify.sim.accuracy import TOLERANCE, prove_accuracy
from fixverify.sim.verify import Reason, Verdict, _context, as_fixture, verify

from ..conftest import SCENES

#: one worker runs this module, so that its module fixture (the block fixture's report) is made once
pytestmark = pytest.mark.xdist_group(__name__)

BLOCK = os.path.join(SCENES, "block_fixture.toml")
TWO_TOP_CLAMPS = """
[[locator]]
name = "K2"
point = [30.0, 30.0, 30.0]
role = "clamp"

[[locator]]
name = "K3"
point = [60.0, 20.0, 30.0]
role = "clamp"
"""


@pytest.fixture(scope="module")
def block_report():
    return verify(BLOCK, trials=4, prove_accuracy=True, locator_tolerance=0.02)


def test_block_fixture_passes_and_its_accuracy_is_proven(block_report):
    r = block_report
    assert r.verdict is Verdict.PASS, [c.line for c in r.checks]
    assert [c.name for c in r.checks] == ["claimed", "closure", "buildable", "placement", "rigid",
                                          "capped", "threshold", "controls", "accuracy"]
    acc = r.accuracy
    assert acc["locators"] == ["A1", "A2", "A3", "B1", "B2", "C1"] and acc["clamps"] == ["K1"]
    assert acc["worst_displacement"] == pytest.approx(0.02 * acc["worst_displacement_per_unit"])
    assert acc["rms_displacement_per_unit"] < acc["worst_displacement_per_unit"]
    sim = acc["simulation"]
    assert sim["cases"] == 16 and sim["worst_error"] < TOLERANCE
    assert sim["control_caught"] and min(sim["control_errors"]) > TOLERANCE
    d = r.as_dict()
    assert d["contacts"]["names"][6] == "K1" and d["accuracy"] == acc


def test_misplaced_locator_fails_by_name():
    r = verify(os.path.join(SCENES, "block_fixture_misplaced.toml"), trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.NOT_BUILDABLE
    rows = {row["name"]: row["fault"] for row in r.check("buildable").data["locators"]}
    assert rows["B2"] and "edge" in rows["B2"]
    assert all(rows[n] is None for n in rows if n != "B2")
    assert any("'B2'" in n for n in r.notes)


def test_nine_contacts_verify_and_redundant_clamps_are_not_controls(tmp_path):
    shutil.copy(os.path.join(SCENES, "block.stl"), tmp_path / "block.stl")
    path = tmp_path / "nine.toml"
    path.write_text(open(BLOCK).read() + TWO_TOP_CLAMPS)
    r = verify(str(path), trials=3)
    assert r.verdict is Verdict.PASS, [c.line for c in r.checks]
    ctl = r.check("controls")
    assert set(ctl.data["redundant"]) >= {"K2", "K3"}
    assert len(ctl.trials) == 9 - len(ctl.data["redundant"]) and not any(t.held for t in ctl.trials)
    assert r.check("closure").data["contacts"] == 9
    assert r.accuracy["clamps"] == ["K1", "K2", "K3"]


def test_accuracy_proof_catches_a_wrong_matrix():
    f = read_fixture(BLOCK)
    ctx = _context(f, force=None, mass=None, density=1000.0, trials=1, seed=0, scale=1.0,
                   gravity=False, coacd=None, use_cache=True, locator_tolerance=None,
                   prove_accuracy=True, progress=None)
    loc, clamps = f.locators_and_clamps()
    from fixverify.geometry.locating import locator_matrix

    g = locator_matrix(f.points[list(loc)], f.normals[list(loc)], f.reference_point)
    right = prove_accuracy(ctx, loc, clamps, g)
    assert right["worst_error"] < TOLERANCE and right["worst_error_planned_matrix"] < TOLERANCE
    assert right["matrix"] == "MuJoCo's contacts"
    wrong = g.copy()
    wrong[[0, 3]] = wrong[[3, 0]]  # the motion MuJoCo shows is not this matrix's prediction
    assert prove_accuracy(ctx, loc, clamps, wrong)["worst_error_planned_matrix"] > 10 * TOLERANCE


def test_plan_fixture_file_verify_round_trip(small_cube_stl, tmp_path):
    p = plan(small_cube_stl, seed=2, max_visits=3000)
    part = part_for_plan(p)
    out = tmp_path / "fixture.toml"
    write_fixture(fixture_from_plan(p, part), out)
    a = verify(p, part=part, trials=3)
    b = verify(str(out), trials=3)
    assert a.verdict is b.verdict is Verdict.PASS
    assert b.check("closure").data["quality"] == pytest.approx(p.quality, rel=1e-12)
    for name in ("placement", "rigid", "capped", "threshold"):
        assert a.check(name).line == b.check(name).line, name
    # the same numbers, to rounding: a slid point on a shared edge may snap to the
    # neighbouring triangle of the same flat face
    assert a.accuracy.keys() == b.accuracy.keys()
    for key, value in a.accuracy.items():
        if isinstance(value, float):
            assert b.accuracy[key] == pytest.approx(value, rel=1e-9), key
        else:
            assert b.accuracy[key] == value, key
    assert as_fixture(str(out), None).count == 7
    assert np.isfinite(b.accuracy["worst_displacement_per_unit"])


def test_plan_records_its_decomposition_and_verify_uses_it(tmp_path):
    """Pins are placed where the collision model reproduces the surface: verifying on
    another decomposition would judge other pieces. The plan file carries the options."""
    from fixverify.geometry.decompose import CoacdOptions, decompose_part
    from fixverify.geometry.mesh import load_part
    from fixverify.planning.files import read_plan, write_plan

    part = load_part(os.path.join(SCENES, "bracket.stl"))
    opts = CoacdOptions(threshold=0.1, prisms=False)  # CoACD's pieces of a prismatic part
    p = plan(part, coacd=opts, max_visits=3000, kicks=0)
    assert p.pins["coacd"]["threshold"] == 0.1 and p.pins["coacd"]["prisms"] is False
    write_plan(p, tmp_path / "p.json")
    again = read_plan(tmp_path / "p.json")
    assert again.pins["coacd"] == p.pins["coacd"]
    r = verify(again, part=part, trials=1)
    assert r.settings["coacd"]["method"] == "coacd"
    assert r.settings["coacd"]["key"] == decompose_part(part, opts)[1]["key"]
    assert r.settings["coacd"]["key"] != decompose_part(
        part, CoacdOptions(prisms=False))[1]["key"]
    assert "convex pieces (CoACD))" in r.check("placement").line
    # without options, the exact prisms, and no CoACD key
    exact = verify(p, part=part, coacd=CoacdOptions(), trials=1)
    assert exact.settings["coacd"]["method"] == "prisms" and exact.settings["coacd"]["key"] is None
    assert exact.check("placement").line.endswith("(2 exact prisms)")


@pytest.mark.slow
def test_a_plate_takes_nine_contacts_where_seven_barely_hold():
    # seven frictionless contacts hold a 3 mm plate only through the edge pins' offset from
    # its mid-plane: the planner says so; a 3-2-1 with three clamps holds it well
    import warnings

    from ..conftest import ROOT

    data = os.path.join(ROOT, "tests", "data")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        p = plan(os.path.join(data, "corpus", "plate_holes.step"), kicks=0)
    assert p.quality < 0.01
    assert any("a thin plate" in str(w.message) and "--fixture" in str(w.message) for w in seen)
    r = verify(os.path.join(data, "fixtures", "plate_holes_fixture.toml"), trials=4)
    assert r.verdict is Verdict.PASS, (r.reason, r.notes)
    assert r.check("closure").data["contacts"] == 9 and r.check("closure").data["quality"] > 0.1


@pytest.mark.slow
def test_a_plate_planned_with_more_contacts_passes(tmp_path):
    # --contacts 8: the search's seven and one more where it raises Q most, then each
    # swapped for a better one; the plate's Q rises ~50x and verification passes
    from fixverify.planning.files import read_plan, write_plan
    from fixverify.planning.pins import contactable

    from ..conftest import ROOT

    path = os.path.join(ROOT, "tests", "data", "corpus", "plate_holes.step")
    seven = plan(path, kicks=0)
    eight = plan(path, kicks=0, contacts=8)
    assert len(eight.contacts) == 8 and eight.quality > 10 * seven.quality
    part = part_for_plan(eight)
    r = eight.pins["pin_radius"]
    mask = contactable(part, r, unit_radius=eight.pins["pin_radius_units"]).mask
    assert mask[[c.triangle for c in eight.contacts]].all()
    d = np.linalg.norm(eight.points[:, None] - eight.points[None], axis=2) + np.eye(8) * 1e9
    assert d.min() >= 2 * r * (1 - 1e-9)
    write_plan(eight, tmp_path / "p.json")  # a plan file of eight contacts reads back
    back = read_plan(tmp_path / "p.json")
    assert len(back.contacts) == 8 and back.quality == pytest.approx(eight.quality, rel=1e-9)
    rep = verify(back, part=part, trials=4)
    assert rep.verdict is Verdict.PASS, (rep.reason, rep.notes)


@pytest.mark.parametrize("bad", [6, 21, True, 7.5])
def test_contacts_out_of_range_is_an_option_error(bad):
    from fixverify.errors import OptionError

    with pytest.raises(OptionError, match="contacts="):
        plan(os.path.join(SCENES, "cube.stl"), contacts=bad, max_visits=50)


# --------------------------------------------------------------------------------------
# Pins in holes: the face-and-two-holes fixture (issue 22)
# --------------------------------------------------------------------------------------

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data",
                        "fixtures")


def test_face_and_two_holes_passes_with_its_accuracy_proven():
    # three rests, a round pin, a diamond pin, a clamp: the classic fixture of a plate
    r = verify(os.path.join(SCENES, "plate_fixture.toml"), trials=4,
               prove_accuracy=True, locator_tolerance=0.01)
    assert r.verdict is Verdict.PASS, r.notes
    assert r.check("buildable").status == "pass"
    proof = r.accuracy["simulation"]
    assert proof["worst_error"] <= TOLERANCE and proof["control_caught"]
    # every wall contact's MuJoCo contact is the hole's cylinder's, not a piece's facet
    assert r.check("placement").data["normal_deviation_deg"] < 1e-3
    # removing any one of a pin's wall contacts frees the part, and the trials see it
    assert {t.kind for t in r.check("controls").trials} >= {f"removed_P1.{k}" for k in range(1, 5)}


def test_a_round_pin_alone_leaves_the_turn_about_it_free_and_says_so():
    r = verify(os.path.join(FIXTURES, "plate_one_hole_fixture.toml"), trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.NOT_FORM_CLOSURE
    free = r.check("closure").data["free_motion"]
    assert free["kind"] == "rotation" and free["both_ways"]
    np.testing.assert_allclose(free["direction"], [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(free["point"][:2], [-60.0, -35.0], atol=1e-6)  # the pin's axis, mm
    assert "rotation about the axis through (-60, -35, 0) mm" in r.check("closure").line
