"""The search: modes, finishing conditions, determinism, invariance, the plan file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fixverify import plan, quality, read_plan, write_plan
from fixverify.errors import OptionError, PlanFileError
from fixverify.geometry.mesh import part_from_arrays
from fixverify.planning.files import FORMAT, plan_from_dict, plan_to_dict
from fixverify.planning.pins import _point_triangle_distance
from fixverify.planning.search import StopReason
from fixverify.shapes import cube, sausage


def _strip(d):
    d = json.loads(json.dumps(d))
    d["search"].pop("seconds")
    return d


def test_same_seed_same_plan(small_cube):
    a = plan_to_dict(plan(small_cube, seed=3))
    b = plan_to_dict(plan(small_cube, seed=3))
    assert _strip(a) == _strip(b)
    c = plan_to_dict(plan(small_cube, seed=4))
    assert _strip(c) != _strip(a)


def test_plan_quality_is_the_quality_of_its_contacts(small_cube):
    for mode in ("paper", "refined"):
        p = plan(small_cube, mode=mode, lam=100.0)
        q = quality(p.points, p.normals, p.lam, p.reference_point)
        np.testing.assert_allclose(p.quality, q, rtol=1e-12)
        assert p.form_closure and p.quality > 0
        assert len({c.triangle for c in p.contacts}) == 7
        for c in p.contacts:
            # the paper's contacts are barycentres; refined mode's slide on their triangles
            a, b, cc = small_cube.vertices[small_cube.faces[c.triangle]]
            assert _point_triangle_distance(np.array(c.point), a, b, cc) <= 1e-12
            if mode == "paper":
                np.testing.assert_allclose(c.point, small_cube.centroids[c.triangle])
            np.testing.assert_allclose(c.normal, small_cube.normals[c.triangle])
        assert p.trace_quality[-1] == p.search.quality_after_sweep
        assert p.quality >= p.search.quality_after_sweep - 1e-12
        assert (p.search.slide_steps > 0) == (mode == "refined")
        if mode == "refined":
            assert p.quality > p.search.quality_before_slide


def test_refined_beats_paper_on_same_mesh_and_budget(small_cube):
    for seed in range(3):
        paper = plan(small_cube, mode="paper", lam=100.0, seed=seed)
        ours = plan(small_cube, mode="refined", lam=100.0, seed=seed)
        assert ours.search.visits == paper.search.visits
        assert ours.quality >= paper.quality


def test_paper_trace_is_non_decreasing_with_equal_accept(small_cube):
    p = plan(small_cube, mode="paper", lam=100.0, seed=1)
    # "does not drop" allows rounding-level ties only: relative to Q, and near Q = 0 (sets on
    # the hull's boundary) relative to the wrench scale, where the min-norm point rounds
    scale = np.max(np.linalg.norm(p.wrenches, axis=1))
    assert np.all(np.diff(p.trace_quality) >= -1e-12 * np.abs(p.trace_quality[1:]) - 1e-12 * scale)
    assert p.search.stop is StopReason.ALL_VISITED
    assert p.search.visits == small_cube.triangle_count


def test_finishing_conditions(small_cube):
    p = plan(small_cube, mode="paper", max_visits=100)
    assert p.search.visits == 100 and p.search.stop is StopReason.MAX_VISITS
    p = plan(small_cube, mode="paper", patience=50)
    assert p.search.stop is StopReason.PATIENCE
    assert p.search.visits < small_cube.triangle_count
    p = plan(small_cube, mode="paper", target_q=0.01)
    assert p.search.stop is StopReason.TARGET and p.quality >= 0.01
    p = plan(small_cube, mode="paper", time_budget=1e-9)
    assert p.search.stop is StopReason.TIME_BUDGET and not p.search.complete


def test_stats_definitions(small_cube):
    p = plan(small_cube, mode="paper", lam=100.0)
    s = p.search
    trace = np.full(s.visits, np.nan)
    for v, q in zip(p.trace_visit, p.trace_quality):
        trace[v - 1:] = q
    k10 = int(np.ceil(0.1 * s.visits))
    assert s.quality_at_10pct == trace[k10 - 1]
    assert trace[s.visits_to_90pct - 1] >= 0.9 * p.quality
    assert trace[s.visits_to_90pct - 2] < 0.9 * p.quality


def _rot(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_plan_invariant_under_rigid_motion_and_scaling_with_auto_lam():
    # The sweep and the 1-swap refinement make the same choices on a moved or scaled part,
    # and so do the kicks (below): they compare many near-equal Q of a cube's symmetric
    # sets, and rounding broke those exact ties differently (2.3 % and 1.4 % apart, with
    # other contacts) until the search took the first of tied choices (TIE_Q_RTOL).
    # The slide then ends on the same optimum to within ~1e-6 of Q: its plane coordinates
    # and the LP solver's path differ with the motion, and Q is flat near its maximum.
    v, f = cube(10)
    opts = dict(seed=2, kicks=0, pin_radius=0)
    base = plan(part_from_arrays(v, f, remesh="never"), slide=False, **opts)
    slid = plan(part_from_arrays(v, f, remesh="never"), **opts)
    assert slid.quality > 1.2 * base.quality
    rot, t = _rot(1), np.array([3.0, -2.0, 7.0])
    for vv in (v @ rot.T + t, v * 0.02, (v * 40.0) @ rot.T):
        p = plan(part_from_arrays(vv, f, remesh="never"), slide=False, **opts)
        assert [c.triangle for c in p.contacts] == [c.triangle for c in base.contacts]
        np.testing.assert_allclose(p.quality, base.quality, rtol=1e-9)
        p = plan(part_from_arrays(vv, f, remesh="never"), **opts)
        np.testing.assert_allclose(p.quality, slid.quality, rtol=1e-5)
    kicked = plan(part_from_arrays(v, f, remesh="never"), slide=False, seed=2, pin_radius=0)
    for vv in (v @ rot.T + t, v * 0.02, (v * 40.0) @ rot.T):
        p = plan(part_from_arrays(vv, f, remesh="never"), slide=False, seed=2, pin_radius=0)
        assert [c.triangle for c in p.contacts] == [c.triangle for c in kicked.contacts]
        np.testing.assert_allclose(p.quality, kicked.quality, rtol=1e-9)


def test_a_moved_part_takes_the_same_pin_and_plan():
    # the default pin is 1.5 % of the part's size, the diagonal of its box along its datum
    # axes: a turned cube's axis-aligned box is larger (1.45 times here), and took a larger
    # pin and another plan until the size followed the part
    v, f = cube(10)
    opts = dict(seed=2, kicks=0, slide=False)
    base = plan(part_from_arrays(v, f, remesh="never"), **opts)
    rot = _rot(1)
    moved = part_from_arrays(v @ rot.T + np.array([3.0, -2.0, 7.0]), f, remesh="never")
    assert np.linalg.norm(np.ptp(moved.vertices, axis=0)) > 1.2 * moved.size
    p = plan(moved, **opts)
    assert p.pins["pin_radius"] == pytest.approx(base.pins["pin_radius"], rel=1e-12)
    assert [c.triangle for c in p.contacts] == [c.triangle for c in base.contacts]
    np.testing.assert_allclose(p.quality, base.quality, rtol=1e-9)


def test_bent_sausage_plans_form_closure():
    v, f = sausage(n_theta=24, n_phi=24)
    part = part_from_arrays(v, f, remesh="never")
    p = plan(part, mode="refined")
    assert p.form_closure and p.quality > 0.01


def test_plan_file_round_trip_and_errors(small_cube, tmp_path):
    p = plan(small_cube, seed=1)
    path = tmp_path / "plan.json"
    write_plan(p, path)
    d = json.loads(path.read_text())
    assert d["format"] == FORMAT
    for key in ("mesh", "lam", "rho", "reference_point", "quality", "quality_capped",
                "form_closure", "contacts", "search", "trace"):
        assert key in d
    for key in ("mode", "seed", "visits", "changes", "visits_to_90pct", "quality_at_10pct",
                "seconds"):
        assert key in d["search"]
    back = read_plan(path)
    assert plan_to_dict(back) == plan_to_dict(p)
    bad = dict(d, format="fixverify.plan/0")
    with pytest.raises(PlanFileError, match="format"):
        plan_from_dict(bad)
    with pytest.raises(PlanFileError, match="missing field 'quality'"):
        plan_from_dict({k: v for k, v in d.items() if k != "quality"})
    path.write_text(path.read_text()[:200])
    with pytest.raises(PlanFileError, match="not valid JSON"):
        read_plan(path)


def test_option_errors(small_cube):
    with pytest.raises(OptionError, match="mode"):
        plan(small_cube, mode="fast")
    with pytest.raises(OptionError, match="lam"):
        plan(small_cube, lam=-1)
    with pytest.raises(OptionError, match="patience"):
        plan(small_cube, patience=0)
    with pytest.raises(OptionError, match="7 visits"):
        plan(small_cube, max_visits=3)
    with pytest.raises(OptionError, match="catalogue=3: give the path"):
        plan(small_cube, catalogue=3)


def test_a_face_plan_records_no_kit(small_cube, tmp_path):
    # a face plan's contacts owe nothing to the kit, whichever is given: its file names
    # none, and a build from any kit has nothing to warn of; a kit that cannot be read is an
    # error all the same
    import fixverify

    p = plan(small_cube, max_visits=60, kicks=0, catalogue=fixverify.bundled("catalogue.toml"))
    assert "kit" not in p.pins
    with pytest.raises(PlanFileError, match="none.toml: cannot read the catalogue"):
        plan(small_cube, max_visits=60, kicks=0, catalogue=str(tmp_path / "none.toml"))


def test_kicks_never_lower_quality_and_are_deterministic(small_cube):
    a = plan(small_cube, lam=100.0, seed=4, kicks=0)
    b = plan(small_cube, lam=100.0, seed=4, kicks=20)
    assert b.quality >= a.quality - 1e-12
    assert b.search.kicks == 20 and 0 <= b.search.kicks_kept <= 20
    c = plan(small_cube, lam=100.0, seed=4, kicks=20)
    assert [x.triangle for x in c.contacts] == [x.triangle for x in b.contacts]


def test_irregular_mesh_plans_and_refined_beats_paper():
    v, f = cube(10, diagonals="random", seed=5)
    part = part_from_arrays(v, f, remesh="never")
    paper = plan(part, mode="paper", lam=100.0, seed=0)
    ours = plan(part, mode="refined", lam=100.0, seed=0)
    assert paper.form_closure and ours.quality >= paper.quality


@pytest.mark.slow
@pytest.mark.parametrize("name,seeds", [("bracket.stl", (1, 4)), ("cube.stl", (1, 5))])
def test_a_float32_re_export_in_another_unit_plans_as_its_original(tmp_path, name, seeds):
    """A bundled part written again in mm in float32, as an STL exporter writes it (its
    numbers ~2e-8 of the size from the metre file's): the remesh splits the same edges and
    the search, kicks and slide make the same choices, so a CI baseline holds where numpy
    rounds differently. Before ties were broken by order (TIE_Q_RTOL, EDGE_TIE_RTOL), the
    bracket remeshed to other triangles and seed 4 planned 0.85 % apart, and the cube (the
    same triangles) planned other contacts for seeds 1 and 5."""
    import os

    import trimesh

    from fixverify.geometry.mesh import load_part

    from ..conftest import SCENES

    src = os.path.join(SCENES, name)
    m = trimesh.load(src, process=False)
    out = str(tmp_path / "mm.stl")
    trimesh.Trimesh(np.asarray(m.vertices * 1000.0, np.float32).astype(np.float64),
                    np.asarray(m.faces), process=False).export(out)
    metre, mm = load_part(src, units="m"), load_part(out, units="mm")
    assert np.array_equal(metre.faces, mm.faces)
    for seed in seeds:
        a, b = plan(metre, seed=seed), plan(mm, seed=seed)
        assert [c.triangle for c in a.contacts] == [c.triangle for c in b.contacts]
        np.testing.assert_allclose(a.quality, b.quality, rtol=1e-6)
