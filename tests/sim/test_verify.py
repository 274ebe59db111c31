"""Verification in MuJoCo: good plans pass, bad ones and broken fixtures are caught."""

from __future__ import annotations

import json
import os

import mujoco
import numpy as np
import pytest

from fixverify import plan
from fixverify.geometry.decompose import decompose
from fixverify.geometry.mesh import load_part, part_from_arrays
from fixverify.planning.files import plan_from_dict, plan_to_dict
from fixverify.shapes import cube
from fixverify.sim.scene import assemble_scene
from fixverify.sim.verify import Reason, Verdict, verify

from ..conftest import FINE_GROUP, SCENES


@pytest.fixture(scope="module")
def cube_case():
    part = part_from_arrays(*cube(10), remesh="never")
    return part, plan(part, seed=0)


def _strip(rep):
    d = json.loads(json.dumps(rep.as_dict()))
    d.pop("seconds")
    d["settings"]["coacd"].pop("cached")
    return d


def test_good_plan_passes_and_controls_move_far_beyond_bound(cube_case):
    part, p = cube_case
    r = verify(p, part=part, trials=4)
    assert r.verdict is Verdict.PASS and r.reason is Reason.OK, r.as_dict()["notes"]
    assert r.rigid.held == 4 and r.capped.held == 4
    assert r.threshold[0].held and not r.threshold[1].held
    # a 6-fixture set must not pass: every control moves >= 10x the rigid drift bound
    assert len(r.controls) == 8
    for c in r.controls:
        motion = max(c.max_translation, part.rho * c.max_rotation)
        assert motion > 10 * r.rigid.drift_bound, c.kind
    # and good trials stay well inside the bound
    assert max(t.max_translation for t in r.rigid.trials) < 0.5 * r.rigid.drift_bound


def test_verify_is_deterministic(cube_case):
    part, p = cube_case
    assert _strip(verify(p, part=part, trials=3, seed=5)) == _strip(
        verify(p, part=part, trials=3, seed=5))


def test_not_form_closure_fails_with_escape_reason(cube_case):
    part, p = cube_case
    bottom = np.nonzero(part.normals[:, 2] > 0.99)[0][:7]  # all push up from the bottom face
    d = plan_to_dict(p)
    for c, t in zip(d["contacts"], bottom):
        c.update(triangle=int(t), point=part.centroids[t].tolist(), normal=part.normals[t].tolist())
    from fixverify.geometry.wrench import assess

    a = assess(part.centroids[bottom], part.normals[bottom], p.lam, p.reference_point)
    d.update(quality=a.quality, quality_capped=a.quality_capped, form_closure=False)
    r = verify(plan_from_dict(d), part=part, trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.NOT_FORM_CLOSURE
    (escape,) = r.controls
    assert not escape.held and escape.max_translation > 0.005 * part.size
    assert r.check("rigid").status == "skip"
    # simulate_always runs the trials anyway: seven pushes up from below cannot stop a
    # push with a downward part, and the verdict still counts the closure check
    s = verify(plan_from_dict(d), part=part, trials=6, simulate_always=True)
    assert s.verdict is Verdict.FAIL and s.reason is Reason.NOT_FORM_CLOSURE
    rigid = s.check("rigid")
    assert rigid.status == "fail" and rigid.data["analytic_gate"] == "off"
    assert rigid.data["trials"] == 6 and rigid.data["held"] < 6
    assert s.settings["simulate_always"] is True
    assert any("simulate_always" in n for n in rigid.notes)


def test_inflated_quality_fails(cube_case):
    part, p = cube_case
    d = plan_to_dict(p)
    d["quality"] *= 3
    r = verify(plan_from_dict(d), part=part, trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.QUALITY_MISMATCH


def test_scale_three_makes_capped_mode_slip(cube_case):
    part, p = cube_case
    r = verify(p, part=part, trials=3, scale=3.0)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.CAPPED_SLIP
    assert r.rigid.held == 3  # rigid fixtures hold any wrench; only the force cap gives way


def test_plan_from_another_mesh_is_refused(cube_case, tmp_path):
    from fixverify.errors import PlanFileError

    part, p = cube_case
    d = plan_to_dict(p)
    d["contacts"][0]["triangle"] = part.triangle_count + 5
    with pytest.raises(PlanFileError, match="not in the mesh"):
        verify(plan_from_dict(d), part=part)


@pytest.mark.parametrize("name", ["cube.stl", "sausage.stl", "bracket.stl"])
def test_every_scene_compiles_and_steps_without_warning(name):
    part = load_part(f"{SCENES}/{name}")
    p = plan(part, max_visits=400)
    pieces, _ = decompose(part.vertices, part.faces)
    mass = 1000.0 * part.volume
    for capped in (False, True):
        sc = assemble_scene(part, pieces, p.points, p.normals, mass=mass, force=9.81 * mass,
                         capped=capped)
        m, d = sc.model, sc.data
        d.xfrc_applied[sc.part_body, :3] = 0.05 * 9.81 * mass * np.array([0.3, -0.5, 0.8])
        for _ in range(200):
            mujoco.mj_step(m, d)
        assert int(np.sum(d.warning.number)) == 0, (name, capped)
        assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("side", [0.02, 2.0])
def test_small_and_large_parts_verify_without_flags(side):
    # settings scale with size and mass: a 20 mm part and a 2 m part both work as they are
    v, f = cube(8)
    part = part_from_arrays(v * side, f, remesh="never")
    p = plan(part, seed=1)
    r = verify(p, part=part, trials=3)
    assert r.verdict is Verdict.PASS, (r.reason, r.notes)
    np.testing.assert_allclose(r.settings["size"], side * np.sqrt(3), rtol=1e-9)


def test_build_scene_from_a_plan(cube_case):
    from fixverify import build_scene as public_build_scene

    part, p = cube_case
    sc = public_build_scene(p, part=part)
    assert len(sc.fixture_geoms) == 7 and len(sc.sim_points) == 7
    assert float(np.max(np.abs(sc.gaps))) < 1e-5 * part.size


def test_body_of_revolution_is_flagged_and_fails():
    # a torus spins about its axis with no normal resisting it: any Q is the facets'
    from fixverify.shapes import torus

    part = part_from_arrays(*torus(n_u=48, n_v=24), remesh="never")
    ratio, twist = part.free_motion()
    assert ratio < 0.03 and abs(twist[5]) > 0.9  # the free motion is the spin about z
    with pytest.warns(UserWarning, match="free motion"):
        p = plan(part, max_visits=600)
    assert p.mesh["free_motion_ratio"] < 0.03
    r = verify(p, part=part, trials=6)
    assert r.verdict is Verdict.FAIL
    assert any("free motion" in n for n in r.notes)


def test_real_parts_are_not_flagged(cube_case):
    part, p = cube_case
    assert part.free_motion()[0] > 0.3 and p.mesh["free_motion_ratio"] > 0.3


def test_gravity_controls_still_move_and_weight_beyond_capped_is_explained(cube_case):
    part, p = cube_case
    mass = 1000.0 * part.volume
    weak = verify(p, part=part, trials=2, gravity=True)  # default F = m g: the weight is 1 F
    assert p.quality_capped < 1.0
    assert any("weight alone" in n and "raise --force" in n for n in weak.notes)
    assert not any(c.held for c in weak.controls)
    if weak.reason is not Reason.CAPPED_SLIP:  # then the fixtures can hold the weight itself
        assert any("can hold the weight itself" in n for n in weak.notes)
    strong = verify(p, part=part, trials=2, gravity=True, force=40 * 9.81 * mass)
    assert strong.verdict is Verdict.PASS, (strong.reason, strong.notes)


def test_reasons_name_the_real_cause():
    # a turned shaft (every CAD face coaxial) is not holdable: the reason says so, not
    # "lower --coacd-threshold"
    import warnings

    from ..conftest import ROOT

    corpus = os.path.join(ROOT, "tests", "data", "corpus")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shaft = load_part(os.path.join(corpus, "shaft.step"))
        p = plan(shaft, kicks=0, max_visits=3000)
    r = verify(p, part=shaft, trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.FREE_MOTION


@pytest.mark.slow
def test_seven_pins_on_a_thin_plate_are_judged_in_a_stiffer_scene():
    # seven pins hold a 3 mm plate (Q = 0.0011) and move it ~400 times as far as their
    # contacts give: at the default stiffness the drift bounds would be 7e-3 L and 0.05 L,
    # too loose to judge. The scene is made stiffer until they are within 5e-4 L, the
    # pushes last long enough to show a slip, and the plan verifies; the controls still move
    import warnings

    from fixverify.sim.checks import BOUND_TARGET

    from ..conftest import ROOT

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plate = load_part(os.path.join(ROOT, "tests", "data", "corpus", "plate_holes.step"))
        p = plan(plate, kicks=5)
    assert p.quality < 0.01 and len(p.contacts) == 7
    r = verify(p, part=plate, trials=2)
    assert r.verdict is Verdict.PASS, (r.reason, r.notes)
    size = r.settings["size"]
    rigid = r.check("rigid").data
    assert rigid["amplification"] > 100 and r.settings["stiffening"] > 10
    assert r.rigid.drift_bound < BOUND_TARGET * size
    assert r.capped.drift_bound < 1.1 * BOUND_TARGET * size  # the stiffening is capped at 100
    assert any("times stiffer" in n for n in r.notes)
    hold, slip = r.threshold
    assert hold.held and hold.hold_T > 3.0
    t = r.check("threshold")
    if slip.held:  # it re-seated: where it settled its pins resist the push (this plan: 1.13)
        assert t.data["capacity_where_it_settled"] >= 1.05 * t.data["quality_capped_sim"] * 0.999
        assert "re-seated" in t.line and any("re-seated" in n for n in r.notes)
    assert all(not t.held for t in r.controls) and len(r.controls) == 8
    # pushed 1000 times harder, the bound passes 1 % of L even in the stiffest scene (0.54 %
    # at 300 times for this plan): the settings cannot judge, and nothing counts as held
    hard = verify(p, part=plate, trials=1, scale=1000.0)
    assert Reason.BOUND_TOO_LOOSE in hard.check("rigid").reasons
    assert hard.verdict is Verdict.FAIL


def test_a_slip_that_nothing_explains_still_fails(cube_case, monkeypatch):
    # a simulation that holds the part at 1.05 Q_capped F although, where the part is, its
    # pins resist only Q_capped (here: the push cut short before the part can move) is
    # not re-seating: the threshold check fails
    import fixverify.sim.checks as checks

    part, p = cube_case
    real = checks.run_trial

    def cut_short(ctx, scene, kind, direction, magnitude, bound, hold_t=2.0, **kw):
        return real(ctx, scene, kind, direction, magnitude, bound,
                    hold_t=0.01 if kind == "slip_1.05" else hold_t, **kw)

    monkeypatch.setattr(checks, "run_trial", cut_short)
    r = verify(p, part=part, trials=1)
    t = r.check("threshold")
    assert r.threshold[1].held and Reason.THRESHOLD in t.reasons
    assert t.data["capacity_where_it_settled"] < 1.01 * t.data["quality_capped_sim"]
    assert "something else holds it" in t.line


def test_ordinary_fixtures_keep_the_default_stiffness(cube_case):
    part, p = cube_case
    r = verify(p, part=part, trials=1)
    assert r.settings["stiffening"] == 1.0
    assert 1.0 <= r.check("rigid").data["amplification"] < 3.0


@pytest.mark.slow
@pytest.mark.xdist_group(FINE_GROUP)
def test_a_fine_cad_stl_export_plans_and_verifies(tmp_path):
    # the corpus block as a CAD system writes a fine STL (OpenCASCADE at a 0.001 mm chord,
    # float32, mm): 113,032 triangles. Decimated for the planner, decimated further for
    # CoACD, decomposed without CoACD's voxel rebuild (which made every piece 1/200 of the
    # size too large and left no triangle contactable); plans and verifies PASS
    from fixverify.shapes import stl_bytes

    from ..conftest import fine_tessellation

    v, f = fine_tessellation("block_bores", 1e-3, 0.004)
    path = tmp_path / "block_fine.stl"
    path.write_bytes(stl_bytes(v * 1000.0, f))
    part = load_part(str(path), units="mm")
    assert any("decimated" in s for s in part.source["preprocess"])
    assert len(part.original_faces) <= 2_000 < part.triangle_count
    p = plan(part, kicks=2)
    assert p.pins["pin_radius"] > 0 and p.pins["contactable_share"] > 0.5
    r = verify(p, part=part, trials=4)
    assert r.verdict is Verdict.PASS, (r.reason, r.notes)


def test_a_pin_the_collision_model_blocks_is_inconclusive(cube_case, monkeypatch, tmp_path,
                                                        small_cube_stl):
    # the simulator's limit is not the fixture's fault: where a convex piece touches a
    # pin's body but the part's own surface leaves the pin room, the verdict says the
    # simulation cannot judge it (exit 3)
    import fixverify.sim.scene as scene
    from fixverify.cli import EXIT_INCONCLUSIVE, main
    from fixverify.planning.files import write_plan

    part, p = cube_case
    real = scene.stray_contacts

    def piece_touches_c1(sc, points, radii):
        return real(sc, points, radii) + ((0, "body", points[0] - 2 * radii[0] * sc.fixture_normals[0], 0.0),)

    monkeypatch.setattr(scene, "stray_contacts", piece_touches_c1)
    r = verify(p, part=part, trials=2)
    assert r.verdict is Verdict.INCONCLUSIVE and r.reason is Reason.NOT_SIMULABLE
    b = r.check("buildable")
    assert b.status == "fail" and b.data["locators"][0]["fault_kind"] == "model"
    assert "leaves the pin room" in b.data["locators"][0]["fault"]
    assert all(row["fault"] is None for row in b.data["locators"][1:])
    assert not r.passed and "cannot be simulated faithfully" in " ".join(r.notes)
    path = tmp_path / "p.json"
    write_plan(plan(small_cube_stl, kicks=2), path)
    assert main(["verify", str(path), "-q", "--trials", "2"]) == EXIT_INCONCLUSIVE


def test_a_pin_that_does_not_fit_still_fails_when_the_model_departs_elsewhere(
        cube_case, monkeypatch):
    import fixverify.planning.pins as pins

    part, p = cube_case
    real_faults = pins.pin_faults

    def two_faults(*args, kinds=None, **kw):
        faults = real_faults(*args, kinds=kinds, **kw)
        faults[0], faults[1] = "the pin's disc crosses an edge", "the pieces depart there"
        if kinds is not None:
            kinds[0], kinds[1] = pins.BUILD, pins.MODEL
        return faults

    import fixverify.sim.checks as checks

    monkeypatch.setattr(checks, "pin_faults", two_faults)
    r = verify(p, part=part, trials=2)
    assert r.verdict is Verdict.FAIL and r.reason is Reason.NOT_BUILDABLE


def _l_prism():
    """An L-shaped prism, 20 triangles: CoACD cuts it in about a second."""
    ring = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    v = np.vstack([np.c_[ring, np.zeros(6)], np.c_[ring, np.ones(6)]])
    caps = [[0, 2, 1], [0, 3, 2], [0, 5, 3], [3, 5, 4]]
    f = [c for c in caps] + [[a + 6, c + 6, b + 6] for a, b, c in caps]
    for i in range(6):
        j = (i + 1) % 6
        f += [[i, j, j + 6], [i, j + 6, i + 6]]
    return v, np.array(f)


def test_the_scene_check_of_run_no_cache_decomposes_once_and_writes_nothing(tmp_path,
                                                                          monkeypatch):
    from fixverify.planning.fixture import fixture_from_plan
    from fixverify.sim.verify import scene_check

    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    from fixverify.geometry.decompose import CoacdOptions

    part = part_from_arrays(*_l_prism())  # remeshed: a plan needs its triangles
    # CoACD's pieces (the L is prismatic: its exact pieces take no CoACD and no cache)
    p = plan(part, kicks=1, max_visits=500, coacd=CoacdOptions(prisms=False))
    heard = []
    check = scene_check(use_cache=False, announce=lambda: heard.append(1))
    said = [check(fixture_from_plan(p, part), None) for _ in range(3)]
    assert heard == [1]  # one decomposition for the three checks
    assert all(s is None or s.contacts for s in said)
    assert not any(files for _, _, files in os.walk(tmp_path))  # --no-cache: no entry


def test_coacd_is_announced_when_it_runs_and_not_when_the_cache_has_the_pieces(tmp_path,
                                                                             monkeypatch):
    # fixverify run says on stderr that it waits for CoACD (up to a minute cold); a
    # cached decomposition, a convex part's hull or a prismatic part's prisms say nothing
    from fixverify.geometry.decompose import CoacdOptions, decompose_part

    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    heard = []
    part = part_from_arrays(*_l_prism(), remesh="never")
    coacd = CoacdOptions(prisms=False)
    first, info = decompose_part(part, coacd, announce=lambda: heard.append(1))
    assert heard == [1] and not info["cached"]
    _, info = decompose_part(part, announce=lambda: heard.append(4))
    assert heard == [1] and info["method"] == "prisms"
    again, info = decompose_part(part, coacd, announce=lambda: heard.append(2))
    assert heard == [1] and info["cached"] and len(again) == len(first)
    cube_part = load_part(f"{SCENES}/cube.stl")
    _, info = decompose_part(cube_part, announce=lambda: heard.append(3))
    assert heard == [1] and info["convex"]


@pytest.mark.slow
def test_a_keyway_pin_that_only_coacd_touches_is_judged_with_its_body_left_out(monkeypatch):
    # a keyed shaft: only its keyway stops the spin, and a pin on the keyway's floor stands
    # in the pocket CoACD's pieces fill. Its body touched the pieces, and verification was
    # INCONCLUSIVE whatever the plan. The planner keeps the body off the keyway's walls
    # (pins.BODY_MARGIN) and the scene leaves it out of MuJoCo's collisions: PASS
    from fixverify.sim.verify import scene_check

    from ..conftest import CORPUS

    part = load_part(os.path.join(CORPUS, "keyed_shaft.step"))
    p = plan(part, layout_check=scene_check())  # as fixverify run plans
    keyway = [k for k, c in enumerate(p.contacts) if abs(p.points[k, 0] - 0.011) < 1e-6]
    assert keyway and p.form_closure
    r = verify(p, part=part, trials=4)
    assert r.verdict is Verdict.PASS, r.reason
    rows = r.check("buildable").data["locators"]
    freed = [k for k, row in enumerate(rows) if not row["body_collides"]]
    assert freed and set(freed) <= set(keyway)
    # mm: at least the scene's smallest step, 1 % of the 127 mm part halved four times
    # (0.079 mm), times (1 + D / rho); the keyway pin's body is cleared by 0.099 mm
    assert all(rows[k]["body_clearance_shown"] > 0.08 for k in freed)
    assert any("collides with nothing in MuJoCo" in n for n in r.check("buildable").notes)
    # the body is left out only as far as the part's own surface clears it: a trial the
    # part fails whose bound that clearance does not cover is not judged
    monkeypatch.setattr("fixverify.sim.scene.BOUND_LIMIT", 1e-9)
    r = verify(p, part=part, trials=4)
    assert r.verdict is Verdict.INCONCLUSIVE and r.reason is Reason.BODY_UNJUDGED
