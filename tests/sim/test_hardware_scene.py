"""A built fixture's hardware in the MuJoCo scene: it collides with the part, the built
plate fixture passes with it, and a support the part meets is named."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import fixverify
from fixverify.planning.hardware import _box, build_fixture, plate_frame
from fixverify.sim import checks
from fixverify.sim.reasons import Reason
from fixverify.sim.verify import Verdict, _context


def _plate():
    return fixverify.read_fixture(fixverify.bundled("plate_fixture.toml"))


def _block_under_r1(gap: float):
    """A block under the plate's rest R1, ``gap`` m below the plate's bottom face."""
    frame = plate_frame(np.array([0.0, 0.0, 1.0]))
    return _box("block under R1", "tower", [-0.075, -0.05, -0.0015 - gap - 0.01],
                [-0.045, -0.02, -0.0015 - gap], frame)


def test_the_built_plate_fixture_passes_with_its_hardware_in_the_scene():
    f = _plate()
    b = build_fixture(f)
    r = fixverify.verify(f, hardware=b, trials=4)
    assert r.verdict is Verdict.PASS, r.notes
    assert not any(t.touched for c in r.checks for t in c.trials)


def test_a_support_the_part_meets_in_a_trial_is_named_and_fails_a_holding_trial():
    f = _plate()
    ctx = _context(f, force=None, mass=None, density=1000.0, trials=2, seed=0, scale=1.0,
                   gravity=False, coacd=None, use_cache=True, locator_tolerance=None,
                   prove_accuracy=False, progress=None, hardware=(_block_under_r1(5e-6),))
    assert ctx.scene.hardware_touching == ()  # 5 um below: clear at rest
    keep = [k for k in range(f.count) if f.names[k] != "R1"]
    tr = checks._control(ctx, ctx.subscene(keep), "removed_R1", f.points[keep], f.normals[keep])
    assert tr.touched == ("block under R1",)  # the part, freed at R1, comes down on it
    res = checks._mode_result(ctx, "rigid", (replace(tr, held=True),), 1.0, Reason.RIGID_DRIFT)
    assert res.status == "fail" and Reason.HARDWARE_CONTACT in res.reasons
    assert "the part touched block under R1" in res.line


def test_hardware_that_runs_into_the_part_is_not_buildable():
    r = fixverify.verify(_plate(), hardware=[_block_under_r1(-0.5e-3)], trials=2)  # 0.5 mm in
    assert r.verdict is Verdict.FAIL and r.reason is Reason.NOT_BUILDABLE
    assert r.check("buildable").data["hardware_touching"] == ["block under R1"]
    assert "block under R1 of the built fixture runs into the part" in r.check("buildable").line


def test_the_planners_scene_check_objects_to_what_mujocos_model_touches_at_rest():
    from fixverify.sim.verify import scene_objection

    f = _plate()
    b = build_fixture(f)
    assert scene_objection(f, b) is None  # the built plate fixture: nothing touches at rest
    into = replace(b, pieces=b.pieces + (_block_under_r1(-0.5e-3),))
    said = scene_objection(f, into)
    assert str(said) == "in MuJoCo block under R1 touches the part at rest"
    assert said.contacts == ()  # the hardware's fault, no pin's: nothing for the slide to hold
