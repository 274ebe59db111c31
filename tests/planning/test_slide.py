"""The slide: contacts moved together on their flat faces to the optimum of Q."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixverify import plan
from fixverify.geometry.mesh import load_part, part_from_arrays
from fixverify.geometry.wrench import _quality7, contact_wrenches
from fixverify.planning.pins import _point_triangle_distance, allowed_mask, pin_faults
from fixverify.planning.slide import FLAT_NORMAL_RAD, _gradients, facet_distances, flat_faces
from fixverify.shapes import cube, sausage

from ..conftest import CORPUS


def _closure_sets(count, seed=0):
    """Random seven-wrench sets whose simplex holds the origin."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        w = rng.normal(size=(7, 6))
        if _quality7(w) > 0:
            out.append(w)
    return out


def test_facet_distances_give_q():
    for w in _closure_sets(20):
        d, u, c = facet_distances(w)
        assert d.min() == pytest.approx(_quality7(w), rel=1e-10)
        # f_j is 1 at w_j and 0 at every other wrench
        f = w @ u.T + c
        np.testing.assert_allclose(f, np.eye(7), atol=1e-10)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(3)
    for w0 in _closure_sets(5, seed=1):
        normals = w0[:, :3] / np.linalg.norm(w0[:, :3], axis=1, keepdims=True)
        points = rng.normal(size=(7, 3))
        ref, lam = np.zeros(3), 0.7
        w = contact_wrenches(points, normals, lam, ref)
        if not _quality7(w) > 0:
            continue
        bases = {}
        for k in range(7):
            e1 = np.cross(normals[k], [1.0, 0.0, 0.0])
            e1 /= np.linalg.norm(e1)
            bases[k] = np.stack([e1, np.cross(normals[k], e1)], axis=1)
        movable = [0, 2, 3, 6]
        g = _gradients(w, normals, lam, bases, movable)
        h = 1e-6
        for col, k in enumerate(movable):
            for a in range(2):
                p = points.copy()
                p[k] += h * bases[k][:, a]
                up = facet_distances(contact_wrenches(p, normals, lam, ref))[0]
                p[k] -= 2 * h * bases[k][:, a]
                down = facet_distances(contact_wrenches(p, normals, lam, ref))[0]
                np.testing.assert_allclose(g[:, 2 * col + a], (up - down) / (2 * h), rtol=1e-5,
                                           atol=1e-8)


@pytest.fixture(scope="module")
def cube_part():
    return part_from_arrays(*cube(10), remesh="never")


def test_every_seed_and_a_float32_twin_slide_to_one_optimum(cube_part):
    # the 1-swap optima differ by seed, and a re-export's rounding changes the path; the
    # slide's optimum does not (issue 20 item 8: within 1 % of the best found)
    v, f = cube(10)
    twin = part_from_arrays(np.asarray(v * 1000.0, np.float32).astype(np.float64), f,
                            units="mm", remesh="never")
    before, after = [], []
    for part in (cube_part, twin):
        for seed in range(4):
            p = plan(part, seed=seed, kicks=3)
            before.append(p.search.quality_before_slide)
            after.append(p.quality)
    assert max(after) <= 1.01 * min(after)
    assert min(after) > max(before)  # every slid plan beats every unslid one
    assert max(before) > 1.01 * min(before)  # ... which do spread


def test_slid_contacts_are_buildable_apart_and_on_their_triangles(cube_part):
    p = plan(cube_part, seed=1, kicks=3)
    assert p.search.slide_steps > 0 and p.search.slid == 7
    r = p.pin_radii
    tris = [c.triangle for c in p.contacts]
    assert pin_faults(cube_part, p.points, p.normals, tris, r) == [None] * 7
    d = np.linalg.norm(p.points[:, None] - p.points[None], axis=2) + np.eye(7) * 1e9
    assert np.all(d >= (r[:, None] + r[None]) * (1 - 1e-12))
    for c in p.contacts:
        a, b, cc = cube_part.vertices[cube_part.faces[c.triangle]]
        assert _point_triangle_distance(np.array(c.point), a, b, cc) <= 1e-12 * cube_part.size
        np.testing.assert_array_equal(c.normal, cube_part.normals[c.triangle])
    # each disc stays inside its face of the cube: the pin does not overhang an edge
    half = 0.5 * np.ptp(cube_part.vertices, axis=0)
    for pt, n, rad in zip(p.points, p.normals, r):
        axis = int(np.argmax(np.abs(n)))
        for a in range(3):
            if a != axis:
                assert abs(pt[a]) <= half[a] - rad


def test_forbidden_triangles_stay_forbidden(cube_part):
    # half of the top face forbidden: the contact that slides on the top stays on the half
    # the user allows (a region's triangles, x <= -0.1 on this 10 x 10 grid)
    box = {"box": [[-0.1, -1, 0.45], [1, 1, 1]]}
    p = plan(cube_part, seed=0, kicks=2, forbid=[box])
    assert p.search.slide_steps > 0
    assert allowed_mask(cube_part, forbid=[box])[[c.triangle for c in p.contacts]].all()
    top = [c for c in p.contacts if c.normal[2] < -0.5]
    assert top and all(c.point[0] <= -0.1 + 1e-12 for c in top)


def test_flat_faces_are_coplanar_and_cad_curves_do_not_slide():
    part = load_part(os.path.join(CORPUS, "bracket_boss.step"))
    kinds = [part.surface_of(t)[1] for t in range(part.triangle_count)]
    cyl, plane = kinds.index("cylinder"), kinds.index("plane")
    verts = part.unit_vertices
    size = 2 * part.unit_rho
    faces = flat_faces(part, verts, [cyl, plane], part.normals[[cyl, plane]], size)
    assert faces[0] is None  # a cylinder's contact keeps its barycentre
    face = faces[1]
    assert plane in face.tris
    assert np.all(part.normals[face.tris] @ part.normals[plane] >= np.cos(FLAT_NORMAL_RAD))
    assert {part.surface_of(t)[1] for t in face.tris} == {"plane"}
    # the face's edge is where it ends: every edge segment borders a triangle not on it
    assert len(face.seg) > 0
    # an STL's facets: a sausage's flat faces hold only coplanar triangles
    sp = part_from_arrays(*sausage(n_theta=24, n_phi=24), remesh="never")
    f = flat_faces(sp, sp.vertices, [0], sp.normals[[0]], 2 * sp.rho)[0]
    assert np.all(sp.normals[f.tris] @ sp.normals[0] >= np.cos(FLAT_NORMAL_RAD))


def test_no_slide_keeps_the_search_result(cube_part):
    a = plan(cube_part, seed=2, kicks=2, slide=False)
    b = plan(cube_part, seed=2, kicks=2)
    assert a.search.slide_steps == 0
    assert b.search.quality_before_slide == pytest.approx(a.quality, rel=1e-12)
    assert b.quality > a.quality


def test_the_plan_keeps_the_best_of_its_starts(cube_part):
    # the search's own set slid is one start; the plan is at least as good as it
    import time

    from fixverify.planning.options import PlanOptions
    from fixverify.planning.search import SearchProblem
    from fixverify.planning.slide import slide

    unslid = plan(cube_part, seed=3, kicks=6, slide=False)
    slid = plan(cube_part, seed=3, kicks=6)
    problem = SearchProblem.build(cube_part, PlanOptions.from_flat(seed=3), time.perf_counter())
    cur = np.array([c.triangle for c in unslid.contacts])
    radii = np.full(cube_part.triangle_count, unslid.pins["pin_radius_units"])
    alone = slide(cube_part, problem.frame, [cur], radii, np.ones(cube_part.triangle_count, bool),
                  problem.approach(), problem.frame[2])
    assert alone is not None and alone.quality > unslid.quality
    assert slid.quality >= alone.quality * (1 - 1e-9)
    assert slid.search.quality_before_slide == pytest.approx(unslid.quality, rel=1e-12)


def test_remember_keeps_the_best_set_of_each_assignment():
    from fixverify.planning.options import PlanOptions
    from fixverify.planning.search import SLIDE_STARTS, SearchOutcome, SearchProblem, SearchState

    part = part_from_arrays(*cube(6), remesh="never")
    problem = SearchProblem.build(part, PlanOptions(), 0.0)
    p = plan(part, kicks=0, pin_radius=0, slide=False)
    cur = np.array([c.triangle for c in p.contacts])
    state = SearchState.start(problem, cur)
    out = SearchOutcome(state, np.zeros(0), 0, None, state.q)
    out.remember(problem, state)
    out.remember(problem, state)  # the same set again: still one entry
    assert len(out.optima) == 1 and out.optima[0][0] == pytest.approx(p.quality)
    # a neighbour on the same face plane: the same assignment, kept only if better
    other = cur.copy()
    face = np.flatnonzero(np.all(np.isclose(part.normals, part.normals[cur[0]]), axis=1))
    other[0] = next(t for t in face if t not in cur)
    moved = SearchState.start(problem, other)
    out.remember(problem, moved)
    assert len(out.optima) == 1
    assert out.optima[0][0] == pytest.approx(max(p.quality, moved.q))
    assert SLIDE_STARTS >= 2


def _digest(p):
    from fixverify.planning.files import plan_to_dict

    d = plan_to_dict(p)
    d["search"].pop("seconds")
    return d


def test_a_layout_check_that_objects_to_nothing_leaves_the_plan_as_it_was(cube_part):
    free = plan(cube_part, seed=1, kicks=3)
    seen = []
    checked = plan(cube_part, seed=1, kicks=3, layout_check=lambda f, b: seen.append(f) or None)
    assert seen, "the check was asked"
    assert _digest(checked) == _digest(free)


def test_a_pin_the_check_names_is_held_where_it_started_and_the_others_slide_on(cube_part):
    from fixverify.planning.fixture import Objection

    free = plan(cube_part, seed=1, kicks=3)
    start = free.search  # the slid plan's contact 2 is the one the check will not take slid
    bary = cube_part.centroids[[c.triangle for c in plan(cube_part, seed=1, kicks=3,
                                                         slide=False).contacts]]
    assert start.slid == 7 and not np.allclose(free.points[2], bary[2])

    def check(f, build):  # objects to contact 2 anywhere but at its barycentre
        off = np.linalg.norm(f.points[2] - bary[2]) > 1e-9 * cube_part.size
        return Objection("contact 2 moved", (2,)) if off else None

    held = plan(cube_part, seed=1, kicks=3, layout_check=check)
    assert held.search.slide_held == (2,)
    np.testing.assert_allclose(held.points[2], bary[2], atol=1e-12 * cube_part.size)
    assert held.search.slide_steps > 0 and held.search.slid == 6
    assert free.quality >= held.quality > held.search.quality_before_slide
    assert "scene_objection" not in held.pins


def test_a_plan_nothing_clears_keeps_the_objection_and_warns(cube_part):
    from fixverify.planning.fixture import Objection

    def check(f, build):
        return Objection("the pin of c1 touches a piece", (0,))

    with pytest.warns(UserWarning, match="the pin of c1 touches a piece, and no other plan"):
        p = plan(cube_part, seed=1, kicks=3, layout_check=check)
    said = p.pins["scene_objection"]
    assert said["passed_over"] is False and said["reason"] == "the pin of c1 touches a piece"
    assert p.search.slide_steps == 0  # no slide clears c1: the search's set at its barycentres
    import io

    from fixverify.cli import _print_plan

    out = io.StringIO()
    _print_plan(p, out)
    assert ("scene     the pin of c1 touches a piece, and no other plan avoids it: verification "
            "will be INCONCLUSIVE") in out.getvalue()


@pytest.mark.slow
def test_plans_checked_against_the_scene_have_no_pin_touching_the_convex_pieces(monkeypatch):
    # tray.step: the slide takes a pocket-floor pin to 1.1 r of the pocket's wall, and
    # CoACD's piece of that wall bulges into the pocket: MuJoCo finds the pin's body
    # touching it 7 mm above the contact. The part's own surface clears that body by more
    # than any trial moves the part, so the scene leaves the body out of its collisions
    # (fixverify.sim.scene.FREE_HALVINGS) and nothing objects
    from fixverify.geometry.decompose import CoacdOptions
    from fixverify.planning.fixture import fixture_from_plan
    from fixverify.sim.scene import fixture_scene
    from fixverify.sim.verify import scene_objection

    part = load_part(os.path.join(CORPUS, "tray.step"))
    coacd = CoacdOptions(prisms=False)  # the tray is prismatic: on its exact pieces no pin
    assert scene_objection(fixture_from_plan(plan(part), part), None) is None  # touches one
    slid = fixture_from_plan(plan(part, seed=0, coacd=coacd), part)
    assert scene_objection(slid, None) is None
    assert [k for k, *_ in fixture_scene(slid).freed] == [2]
    # where no body may be left out, verification would be INCONCLUSIVE: checked against
    # the scene, the plan holds that pin back (seed 0), or (seed 3, where the pin's own
    # triangle touches) takes a start that slides clear
    monkeypatch.setattr("fixverify.sim.scene.FREE_HALVINGS", -1)
    monkeypatch.setattr("fixverify.planning.pins.BODY_MARGIN", 0.0)
    for seed in (0, 3):
        free = plan(part, seed=seed, coacd=coacd)
        assert scene_objection(fixture_from_plan(free, part), None) is not None
        checked = plan(part, seed=seed, coacd=coacd, layout_check=scene_objection)
        assert scene_objection(fixture_from_plan(checked, part), None) is None
        assert checked.quality > 0.9 * free.quality
        if seed == 0:
            assert checked.search.slide_held == (2,)
