"""Plans a base plate builds (fixverify.planning.buildable): the 3-2-1 and its clamps, the
hardware built and loaded while planning."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import fixverify
from fixverify.errors import OptionError
from fixverify.planning.buildable import REST_DEG
from fixverify.planning.files import part_for_plan, write_plan
from fixverify.planning.fixture import fixture_from_plan
from fixverify.planning.hardware import build_fixture

#: one worker runs the tests of the block's buildable plan (the module fixture), so that it
#: is made once; the module's other tests, each planning a part of its own, go anywhere
BLOCK_PLAN = pytest.mark.xdist_group(__name__)


@pytest.fixture(scope="module")
def block_plan():
    return fixverify.plan(fixverify.bundled("block.stl"), units="mm", buildable_from="base", kicks=2)


@pytest.mark.slow
@BLOCK_PLAN
def test_a_buildable_plan_is_a_3_2_1_that_builds_and_loads(block_plan):
    p = block_plan
    assert p.form_closure and p.quality > 0
    pins = p.pins
    assert pins["layout"] == "3-2-1 from the base" and pins["builds"] is True
    roles = pins["roles"]
    assert roles[:6] == ["locator"] * 6 and set(roles[6:]) == {"clamp"}
    up, side, end = (np.asarray(pins[k]) for k in ("up", "side", "end"))
    cos = math.cos(math.radians(REST_DEG))
    n = p.normals
    assert np.all(n[:3] @ up >= cos) and np.all(n[3:5] @ side >= cos) and n[5] @ end >= cos
    for k in range(6, len(n)):  # each clamp pushes against one of the corner's ways
        assert min(n[k] @ up, n[k] @ side, n[k] @ end) < 0

    f = fixture_from_plan(p, part_for_plan(p))
    assert f.roles == tuple(roles) and f.up == tuple(up)
    b = build_fixture(f)
    assert b.ok and b.interferences == ()
    np.testing.assert_allclose(b.up, up)
    np.testing.assert_allclose(b.loading, up)  # the part lifts off its rests, past its locators
    assert f.locators_and_clamps()[1] == tuple(range(6, len(n)))


def test_buildable_from_takes_base_only():
    with pytest.raises(OptionError, match=r"buildable_from='sides': choose one of base"):
        fixverify.plan(fixverify.bundled("cube.stl"), buildable_from="sides")


def test_the_command_line_asks_for_it():
    from fixverify.cli import _plan_kwargs, build_parser

    a = build_parser().parse_args(["plan", "part.stl", "--buildable-from", "base"])
    assert _plan_kwargs(a)["buildable_from"] == "base"
    a = build_parser().parse_args(["plan", "part.stl"])
    assert _plan_kwargs(a)["buildable_from"] is None


@pytest.mark.slow
@BLOCK_PLAN
def test_a_buildable_plan_written_as_a_fixture_file_keeps_its_plate_and_roles(block_plan, tmp_path):
    from fixverify.errors import PlanFileError
    from fixverify.planning.fixture import read_fixture, write_fixture

    f = fixture_from_plan(block_plan, part_for_plan(block_plan))
    path = tmp_path / "fixture.toml"
    write_fixture(f, path)
    back = read_fixture(path)
    assert back.up == f.up and back.roles == f.roles
    b = build_fixture(back)
    assert b.ok
    np.testing.assert_allclose(b.up, f.up)
    path.write_text(path.read_text().replace(f"up = [{', '.join(repr(float(x) + 0.0) for x in f.up)}]",
                                             "up = [0.6, 0.8, 0]"))
    with pytest.raises(PlanFileError, match=r"up = \[0.6, 0.8, 0\]; give one of the part's axis"):
        read_fixture(path)


def test_a_part_no_pins_can_hold_gets_the_plan_q_likes_at_once_and_says_so():
    # the shaft's round faces take pins (a flat tip rests on a convex curve), but the pin
    # search finds them free to spin about the axis: a 3-2-1 is pins on the same surface,
    # so none is tried (they took 6 s of clearance tests to find nothing)
    import os

    from ..conftest import ROOT

    shaft = fixverify.load_part(os.path.join(ROOT, "tests", "data", "corpus", "shaft.step"))
    with pytest.warns(UserWarning, match=r"buildable_from='base' tried no 3-2-1: no pins on its faces "
                                         r"can hold this part \(the surface a pin can touch admits a free motion"):
        p = fixverify.plan(shaft, buildable_from="base")
    q = fixverify.plan(shaft)
    assert [c.triangle for c in p.contacts] == [c.triangle for c in q.contacts]
    assert "roles" not in p.pins and p.search.slid == q.search.slid and not p.form_closure


def test_a_part_with_no_pose_for_a_3_2_1_gets_the_plan_q_likes_and_says_so(monkeypatch, small_cube):
    # where no pose has the faces for a 3-2-1 and the part has no holes, the plan is the
    # one Q likes (the layout patched to find none: no corpus part reaches this any more)
    from fixverify.planning import buildable

    monkeypatch.setattr(buildable, "plan_base_layout", lambda *a, **k: None)
    with pytest.warns(UserWarning, match=r"found no pose with faces for a 3-2-1 .* and no layout on "
                                         r"its holes builds; the plan is the one Q likes"):
        p = fixverify.plan(small_cube, buildable_from="base")
    q = fixverify.plan(small_cube)
    assert [c.triangle for c in p.contacts] == [c.triangle for c in q.contacts]
    assert "roles" not in p.pins and p.search.slid == q.search.slid and p.form_closure


def test_a_3_2_1_whose_q_is_below_the_floor_is_not_taken_for_a_fixture(monkeypatch, small_cube):
    # link_tilted.stl's poses with an end locator on a facet of its round end closed at
    # Q 1e-7 and were built as a 3-2-1; a layout closes only above PIN_Q_FLOOR of the
    # pins' Q. The floor raised to ten times the pins' Q here (a 3-2-1 of nine contacts
    # can beat seven): the cube's 3-2-1s stay below it, none is built, and the plan is
    # the one Q likes, saying why
    from fixverify.planning import search

    monkeypatch.setattr(search, "PIN_Q_FLOOR", 10.0)
    with pytest.warns(UserWarning, match=r"found no 3-2-1 that holds \(its best Q \S+ is below 1000 % "
                                         r"of the pins' Q \S+\), and no layout on its holes builds"):
        p = fixverify.plan(small_cube, buildable_from="base")
    q = fixverify.plan(small_cube)
    assert [c.triangle for c in p.contacts] == [c.triangle for c in q.contacts]
    assert "roles" not in p.pins and p.form_closure


def _frame_of(mesh):
    """(centroids, inward normals, areas) of a trimesh."""
    return (np.asarray(mesh.triangles_center), -np.asarray(mesh.face_normals),
            np.asarray(mesh.area_faces))


def test_a_pose_rest_face_is_the_largest_plane_facing_its_plate():
    import trimesh

    from fixverify.planning.buildable import _pose_tiers, rest_area

    c, n, a = _frame_of(trimesh.creation.box(bounds=[[0, 0, 0], [60, 40, 20]]))
    assert rest_area(c, n, a, (0, 0, 1)) == pytest.approx(2400)  # on its underside
    assert rest_area(c, n, a, (1, 0, 0)) == pytest.approx(800)  # on its 40 x 20 end
    ups = [s * np.eye(3)[k] for k in range(3) for s in (1, -1)]
    tiers = _pose_tiers(c, n, a, ups)
    assert tiers == {(0, 0, 1): 0, (0, 0, -1): 0, (0, 1, 0): 1, (0, -1, 0): 1, (1, 0, 0): 2,
                     (-1, 0, 0): 2}
    # a step (a 30 x 40 block 10 high beside one 20 high): the two undersides are one
    # plane (as a hat section's flanges), the two tops two planes 10 apart
    two = [_frame_of(trimesh.creation.box(bounds=b)) for b in
           ([[0, 0, 0], [30, 40, 10]], [[30, 0, 0], [60, 40, 20]])]
    c, n, a = (np.concatenate(x) for x in zip(*two))
    assert rest_area(c, n, a, (0, 0, 1)) == pytest.approx(2400)
    assert rest_area(c, n, a, (0, 0, -1)) == pytest.approx(1200)
    # a cube's six faces tie; without areas every pose ties
    c, n, a = _frame_of(trimesh.creation.box(extents=[20, 20, 20]))
    assert set(_pose_tiers(c, n, a, ups).values()) == {0}
    assert set(_pose_tiers(c, n, None, ups).values()) == {0}


@pytest.mark.slow
def test_a_pillow_block_stands_on_its_base_not_its_end():
    # Q alone stood it on its end face (up = +y) with towers round it; the 3-2-1 puts its
    # rests on its largest face, the machined base
    import os

    part = fixverify.load_part(os.path.join(os.path.dirname(__file__), "..", "data", "corpus",
                                            "bearing_block_colour.step"))
    p = fixverify.plan(part, buildable_from="base")
    assert p.pins["up"] == [0.0, 0.0, 1.0] and p.pins["builds"]
    # its locators on planes, a clamp on the boss's cylinder: a clamp locates nothing, and
    # with clamps on planes only the 3-2-1 had Q 0.126 where the STL's, moved onto the
    # STEP, has 0.173 (its clamp on the boss's facets)
    kinds = [part.surface_of(c.triangle)[1] for c in p.contacts]
    assert kinds[:6] == ["plane"] * 6 and "cylinder" in kinds[6:] and p.quality > 0.16


@pytest.mark.slow
def test_a_cam_with_no_pose_for_a_3_2_1_is_built_on_its_bore():
    # its profile is one B-spline face: a pin rests on most of it (a convex curve), but a
    # 3-2-1's locators stand on datum planes, flat to PIN_NORMAL_DEG, and too little of it
    # is: no 3-2-1; the plan is its bore, rests, a clamp and profile stops, and that builds
    # and loads
    import os

    from fixverify.planning.pins import contactable, flat_discs

    part = fixverify.load_part(os.path.join(os.path.dirname(__file__), "..", "data", "corpus",
                                            "cam_spline.step"))
    profile = np.array([part.cad_faces[k]["type"] != "plane" for k in part.face_ids])
    side = np.abs(part.normals[:, 0]) > math.cos(math.radians(REST_DEG))
    c = contactable(part, 0.015 * part.size)
    on = np.flatnonzero(c.mask & profile & side)
    flat = flat_discs(part, on, np.full(len(on), c.radius / part.scale))
    assert len(on) > 100 and 0 < flat.sum() < 0.2 * len(on)
    with pytest.warns(UserWarning, match="no pose with faces for a 3-2-1 .*; the plan is the "
                                         "face, a hole and profile stops layout, which builds"):
        p = fixverify.plan(part, buildable_from="base")
    assert p.pins["layout"] == "face, a hole and profile stops" and p.form_closure
    b = build_fixture(fixture_from_plan(p, part))
    axis = np.asarray(p.pins["hole_pins"][0]["direction"])
    assert b.ok and abs(np.asarray(b.loading) @ axis) == pytest.approx(1.0)  # off along the bore


@pytest.mark.slow
def test_a_drafted_casting_stands_on_its_machined_base_on_two_bolt_holes():
    # every wall drafted 2-3 deg, narrower at the top: lowered onto its base, the part would
    # run into any side locator on a wall, so no 3-2-1 stands on the base (the largest rest
    # face) and the best stood on its side. The base and two bolt holes build, and take
    # that 3-2-1's place (at a lower Q, as a 3-2-1 on a smaller rest face gives way to one
    # on a larger face); the plan says what it replaced and why
    from fixverify.planning.buildable import REST_AREA_RTOL, rest_area

    part = fixverify.load_part(os.path.join(os.path.dirname(__file__), "..", "data", "corpus",
                                            "cast_housing.step"))
    p = fixverify.plan(part, buildable_from="base")
    assert p.pins["layout"] == "face and two holes" and p.form_closure
    np.testing.assert_allclose(p.normals[:3], [[0, 0, 1]] * 3, atol=1e-9)  # rests: on the base
    assert [h["hole_radius"] for h in p.pins["hole_pins"]] == pytest.approx([0.0045] * 2)
    instead = p.pins["instead_of"]
    assert instead["layout"] == "3-2-1 from the base" and instead["builds"]
    assert "largest rest face" in instead["why"] and instead["quality"] > 0
    c, n, a = part.centroids, part.normals, part.areas
    assert rest_area(c, n, a, instead["up"]) < (1 - REST_AREA_RTOL) * rest_area(c, n, a, (0, 0, 1))
    b = build_fixture(fixture_from_plan(p, part))
    assert b.ok and np.asarray(b.up) @ [0, 0, 1] == pytest.approx(1.0)


@pytest.mark.slow
def test_each_corner_takes_the_clamps_it_needs_a_gusset_bracket_stands_on_its_base():
    # the gussets' slopes let some corners close with two clamps, while the base's corners
    # (a box: a clamp into each side) need three; when one corner's closing stopped every
    # corner at two clamps, the base's 16 corners came first and none closed, and the plan
    # fell back to the base and two bolt holes (Q 0.115) with "found no 3-2-1 that holds"
    part = fixverify.load_part(os.path.join(os.path.dirname(__file__), "..", "data", "corpus",
                                            "gusset_bracket.step"))
    p = fixverify.plan(part, buildable_from="base")
    pins = p.pins
    assert pins["layout"] == "3-2-1 from the base" and pins["builds"] and pins["up"] == [0, 0, 1]
    assert pins["roles"] == ["locator"] * 6 + ["clamp"] * 3 and p.quality > 0.15
    assert all(t["quality"] > 0 for t in pins["layouts_tried"])  # no layout tried was open


@pytest.mark.slow
@BLOCK_PLAN
def test_a_part_modelled_on_a_tilted_work_plane_stands_on_its_own_datum_faces(block_plan, tmp_path):
    # the block turned 25 deg off every world axis, where no face is within REST_DEG of a
    # world axis: the 3-2-1's poses go along its own faces (the part's datum axes), its
    # size (and so its default pin) is its own box's, and its plan is the upright block's
    # turned with it, and builds
    import trimesh
    from scipy.spatial.transform import Rotation

    from fixverify.geometry.mesh import part_from_arrays

    mesh = trimesh.load(fixverify.bundled("block.stl"), force="mesh")
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    turn = Rotation.from_rotvec([0.25, -0.3, 0.2]).as_matrix()
    upright = part_from_arrays(v, f, units="mm")
    tilted = part_from_arrays(v @ turn.T, f, units="mm")
    np.testing.assert_array_equal(upright.datum_axes, np.eye(3))
    np.testing.assert_allclose(tilted.datum_axes, turn, atol=1e-9)  # each nearest its world axis
    assert tilted.size == pytest.approx(upright.size, rel=1e-12)  # (the world's box: 1.29 x)
    cos = math.cos(math.radians(REST_DEG))
    assert np.max(np.abs(tilted.normals @ np.eye(3)), axis=1).max() < cos

    a = block_plan  # the upright block's
    b = fixverify.plan(tilted, buildable_from="base", kicks=2)
    assert b.pins["layout"] == "3-2-1 from the base" and a.pins["builds"] and b.pins["builds"]
    assert [c.triangle for c in b.contacts] == [c.triangle for c in a.contacts]
    assert b.quality == pytest.approx(a.quality, rel=1e-9)
    for k in ("up", "side", "end"):
        np.testing.assert_allclose(b.pins[k], turn @ np.asarray(a.pins[k]), atol=1e-9)
    from fixverify.planning.fixture import read_fixture, write_fixture

    f = fixture_from_plan(b, tilted)  # written as a fixture file and read back: its tilted up
    write_fixture(f, tmp_path / "fixture.toml")
    back = read_fixture(tmp_path / "fixture.toml", tilted)
    assert back.up == f.up and back.roles == f.roles
    built = build_fixture(back)
    assert built.ok and built.interferences == ()
    np.testing.assert_allclose(built.loading, b.pins["up"], atol=1e-9)


@pytest.mark.slow
def test_a_buildable_plan_is_made_for_the_users_kit(tmp_path, capsys):
    # a kit of 40 mm supports, 30 mm pins and a 6 mm clearance: the bundled bracket's plan
    # for the bundled kit (these options: Q 0.1499) builds from it with its clamps' arms
    # crossing by 5.6 mm; planned for this kit (plan(catalogue=), --catalogue), its plan
    # builds from it
    from fixverify.cli import main
    from fixverify.planning.hardware import Catalogue

    text = open(fixverify.bundled("catalogue.toml")).read()
    path = tmp_path / "kit.toml"
    path.write_text(text.replace("width = 20.0", "width = 40.0").replace("length = 12.0", "length = 30.0")
                    .replace("clearance = 0.5", "clearance = 6.0"))
    kit = Catalogue.read(path)
    part = fixverify.load_part(fixverify.bundled("bracket.stl"))
    p = fixverify.plan(part, buildable_from="base", kicks=0, max_visits=600, catalogue=str(path))
    assert p.pins["builds"] is True and p.pins["layout"] == "3-2-1 from the base"
    b = build_fixture(fixture_from_plan(p, part), kit)
    assert b.ok and b.interferences == () and b.catalogue == kit
    # the plan records the kit it was planned for, and a build from another kit says so
    assert p.pins["kit"] == kit.record() and p.pins["kit"]["source"] == str(path)
    write_plan(p, tmp_path / "plan.json")
    import argparse
    import re
    import warnings

    from fixverify.cli import _build_target  # what fixverify build PLAN reads it with

    target = argparse.Namespace(target=str(tmp_path / "plan.json"))
    said = (f"plan.json was planned for the kit {path}, not the bundled kit (support_width 40 mm, "
            "here 20 mm; pin_length 30 mm, here 12 mm; clearance 6 mm, here 0.5 mm)")
    with pytest.warns(UserWarning, match=re.escape(said)):
        _build_target(target, Catalogue.read())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fixture, planned = _build_target(target, kit)
    assert planned is None and fixture.count == len(p.contacts)
    assert main(["plan", fixverify.bundled("cube.stl"), "--catalogue", str(tmp_path / "none.toml"),
                 "-o", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none.toml: cannot read the catalogue" in err, err
    assert not (tmp_path / "p.json").exists()


def test_a_face_s_spread_candidates_hold_its_extremes_and_no_seed_or_rounding_chooses():
    # pins.spread: farthest-point sampling, ties to the first: a grid of a face's centres
    # gives two opposite corners first, and 40 of them leave no centre more than 2 from
    # one (random draws of 40: 2.8 to 4.5, median 3.6, over seeds 0-19), the same after a
    # rounding's nudge
    from fixverify.planning.pins import spread

    g = np.stack(np.meshgrid(np.arange(21.0), np.arange(11.0)), -1).reshape(-1, 2)
    points = np.column_stack([g, np.zeros(len(g))])
    cands = np.arange(len(points))[::-1]  # any order in: sorted out
    two = sorted(map(tuple, points[spread(cands, points, 2)][:, :2]))
    assert two in ([(0, 0), (20, 10)], [(0, 10), (20, 0)])
    picks = spread(cands, points, 40)
    gap = np.linalg.norm(points[:, None] - points[picks][None], axis=2).min(axis=1)
    assert gap.max() <= 2.0
    assert np.array_equal(picks, np.sort(picks)) and len(set(picks)) == 40
    nudged = points * (1 + 1e-15) + 1e-13
    assert np.array_equal(spread(cands, nudged, 40), picks)
    assert np.array_equal(spread(cands[:3], points, 40), np.sort(cands[:3]))


def test_a_layout_s_kicks_never_lower_its_q_and_are_seeded():
    # buildable._kicked: iterated local search from the swapped layout, on random wrenches
    from fixverify.geometry.wrench import quality_of_wrenches
    from fixverify.planning.buildable import _kicked
    from fixverify.planning.layout import SWAP_PASSES, add_and_swap

    rng = np.random.default_rng(5)
    f = 240
    wall = rng.normal(size=(f, 6))
    points, radii = rng.normal(size=(f, 3)), np.zeros(f)
    pool = np.arange(f)
    slots = [pool[k::9] for k in range(9)]  # each contact its own pool, as a 3-2-1's
    start = [int(s[0]) for s in slots]
    cur, q = add_and_swap(wall, pool, points, radii, start, 0, SWAP_PASSES, slots=slots)
    kicked, qk = _kicked(wall, pool, points, radii, np.array(cur), q, slots, [0, 8191])
    assert qk >= q
    assert qk == pytest.approx(quality_of_wrenches(wall[kicked]), rel=1e-12)
    assert all(t in s for t, s in zip(kicked, slots))
    again, qa = _kicked(wall, pool, points, radii, np.array(cur), q, slots, [0, 8191])
    assert np.array_equal(again, kicked) and qa == qk


def test_a_layout_whose_hardware_meets_the_part_is_moved_off_and_built_on_its_pose():
    # hat_bracket.step, seed 1: every layout of its best pose (up -z) met the kit's
    # hardware (a hanger inside the part, a post and a pin overlapping) and the plan stood
    # on the next pose at Q 0.0926; the contacts the build names are moved off and the
    # layout built again (buildable._moved_off): it stands on its best pose at 0.137
    import warnings

    from fixverify.geometry.mesh import load_part

    from ..conftest import CORPUS

    part = load_part(os.path.join(CORPUS, "hat_bracket.step"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = fixverify.plan(part, buildable_from="base", seed=1)
    tried = p.pins["layouts_tried"]
    assert p.pins["builds"] and p.pins["up"] == pytest.approx([0, 0, -1])
    assert any(not t["builds"] and " c" in t["build"] for t in tried)
    assert all(t["up"] == pytest.approx([0, 0, -1]) for t in tried)
    assert p.quality > 0.13


def test_moved_off_takes_the_named_contacts_away_from_where_they_stood():
    from fixverify.geometry.wrench import quality_of_wrenches
    from fixverify.planning.buildable import REPAIR_RTOL, _moved_off
    from fixverify.planning.layout import SWAP_PASSES, add_and_swap

    rng = np.random.default_rng(2)
    f = 270
    wall = rng.normal(size=(f, 6))
    points, radii = rng.uniform(-1, 1, size=(f, 3)), np.zeros(f)
    pool = np.arange(f)
    slots = [pool[k::9] for k in range(9)]
    cur, _ = add_and_swap(wall, pool, points, radii, [int(s[0]) for s in slots], 0, SWAP_PASSES,
                          slots=slots)
    cur = np.array(cur)
    moved, q, left = _moved_off(wall, pool, points, radii, cur, slots, (2, 7))
    size = np.linalg.norm(np.ptp(points, axis=0))
    for i in (2, 7):
        assert np.linalg.norm(points[moved[i]] - points[cur[i]]) > REPAIR_RTOL * size
        assert cur[i] not in left[i] and set(left[i]) <= set(slots[i])
    assert all(t in s for t, s in zip(moved, left))
    assert q == pytest.approx(quality_of_wrenches(wall[moved]), rel=1e-12)
