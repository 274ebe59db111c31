"""The fixture's hardware (fixverify.planning.hardware): a pose on a base plate, a support
under every pin, interference and loading checks, and the files a toolmaker gets."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import fixverify
from fixverify.errors import PlanFileError
from fixverify.planning.hardware import Catalogue, _box, _cylinder, build_fixture

from ..conftest import ROOT

#: one worker runs this module, so that its module fixture (the plate's build) is made once
pytestmark = pytest.mark.xdist_group(__name__)

FIXTURES = os.path.join(ROOT, "tests", "data", "fixtures")


@pytest.fixture(scope="module")
def plate():
    f = fixverify.read_fixture(fixverify.bundled("plate_fixture.toml"))
    return f, build_fixture(f)


def test_the_plate_stands_on_posts_loads_upward_and_clears_the_part(plate):
    f, b = plate
    assert b.ok and b.interferences == ()
    np.testing.assert_allclose(b.up, [0, 0, 1])
    np.testing.assert_allclose(b.loading, [0, 0, 1])  # lifted off its rests, off its pins
    kinds = [p.kind for p in b.pieces]
    assert kinds.count("plate") == 1 and kinds.count("post") == 5  # three rests, two hole pins
    assert kinds.count("pin") == 6  # R1-R3, P1, P2 and the clamp K1
    cat = b.catalogue
    for p in b.pieces:  # the kit's clearance to the part, but where a pin meets its contact
        assert b.clearances[p.name] >= cat.clearance, p.name
    # every post stands on the plate and reaches its pin's end
    plate_top = b.pieces[0].centre[2] + b.pieces[0].half[2]
    for p in b.pieces:
        if p.kind == "post":
            assert p.centre[2] - p.half[2] == pytest.approx(plate_top, abs=1e-12)
            heights = 2 * p.half[2] / cat.height_step
            assert heights == pytest.approx(round(heights))  # on the kit's steps


def test_a_clamp_that_cannot_retract_leaves_no_way_in():
    f = fixverify.read_fixture(os.path.join(FIXTURES, "plate_boxed_in_fixture.toml"))
    b = build_fixture(f)
    assert b.loading is None and not b.ok
    said = dict((tuple(d), why) for d, why in b.loading_tried)
    assert said[(0.0, 0.0, 1.0)] == "locators K1 stand in the way"
    assert len(said) == 6 and all(why != "clear" for why in said.values())


def test_the_swept_test_is_exact_for_boxes_and_cylinders():
    rng = np.random.default_rng(1)
    frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    for piece in (_box("b", "tower", [-1, -2, -0.5], [1, 2, 0.5], frame),
                  _cylinder("c", "pin", [0, 0, -1], [0.3, 0.2, 1], 0.4)):
        pts = rng.uniform(-3, 3, size=(3000, 3))
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        stepped = np.zeros(len(pts), bool)
        for t in np.linspace(0.0, 2.0, 2001):
            stepped |= piece.contains(pts + u * t)
        exact = piece.swept(pts, u, 2.0)
        assert exact.sum() > 20
        assert np.count_nonzero(exact != stepped) <= 2  # a step of 1e-3 may graze past a corner


def test_a_catalogue_of_your_own_and_its_errors(tmp_path):
    path = tmp_path / "kit.toml"
    text = open(fixverify.bundled("catalogue.toml")).read()
    path.write_text(text.replace('units = "mm"', 'units = "in"').replace("width = 20.0", "width = 1.0"))
    cat = Catalogue.read(path)
    assert cat.support_width == pytest.approx(0.0254)
    path.write_text(text.replace("stroke = 8.0", "stroke = -1"))
    with pytest.raises(PlanFileError, match=r"\[clamp\] stroke = -1; give a positive number of mm"):
        Catalogue.read(path)


@pytest.mark.slow
def test_the_files_a_toolmaker_gets(plate, tmp_path):
    from fixverify.report.build import cad_available, write_build

    f, b = plate
    out = write_build(str(tmp_path), f, b)
    doc = json.load(open(out["build.json"]))
    assert doc["loading_direction"] == [0.0, 0.0, 1.0] and len(doc["pieces"]) == len(b.pieces)
    import trimesh

    glb = trimesh.load(out["fixture.glb"])
    assert len(glb.geometry) == len(b.pieces) + 1  # and the part
    assert open(out["fixture.png"], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    if cad_available():
        from build123d import import_step

        back = import_step(out["fixture.step"])
        assert len(back.solids()) == len(b.pieces) + 1  # one solid per piece, and the part


@pytest.mark.parametrize("name", ["bracket_fixture.toml", "block_fixture.toml"])
def test_the_bundled_3_2_1_fixtures_build_and_lift_off_their_rests(name):
    f = fixverify.read_fixture(fixverify.bundled(name))
    b = build_fixture(f)
    assert b.ok, (b.interferences, b.loading_tried)
    np.testing.assert_allclose(b.up, [0, 0, 1])
    np.testing.assert_allclose(b.loading, [0, 0, 1])
    rests = [p for p in b.pieces if p.kind == "post"]
    assert {p.carries for p in rests} == {"A1", "A2", "A3"}  # the rests stand on posts


def test_a_plans_clamps_are_the_contacts_its_loading_direction_needs_to_retract():
    from fixverify.planning.files import part_for_plan
    from fixverify.planning.fixture import fixture_from_plan

    p = fixverify.plan(fixverify.bundled("bracket.stl"), kicks=2)
    f = fixture_from_plan(p, part_for_plan(p))
    b = build_fixture(f)
    assert b.ok and b.roles, b.loading_tried
    u = np.asarray(b.loading)
    against = {k for k in range(f.count) if f.normals[k] @ u < -1e-6}
    assert against and {k for k, r in enumerate(b.roles) if r == "clamp"} >= against
    assert b.fixture_of(f).locators_and_clamps()[1] == tuple(
        k for k, r in enumerate(b.roles) if r == "clamp")


def test_an_arm_finds_its_way_round_the_towers_it_would_cross():
    # block_inch's Q plan, its top contact the clamp: the arm from the part's centre
    # through the clamp's pin ran into tower c6 (0.0756 in); another way round is taken
    f = fixverify.read_fixture(os.path.join(FIXTURES, "block_inch_arm_fixture.toml"))
    b = build_fixture(f)
    assert b.ok and b.interferences == (), b.interferences
    np.testing.assert_allclose(b.up, [0, 0, 1])
    np.testing.assert_allclose(b.loading, [0, 0, 1])
    arm = next(p for p in b.pieces if p.kind == "arm")
    assert arm.carries == "c2"


def _l_bracket():
    from fixverify.geometry.mesh import part_from_arrays
    from fixverify.shapes import bracket

    v, faces = bracket()  # base 80 x 12 mm, wall 12 mm thick and 60 high, 40 deep
    return part_from_arrays(v - v.min(axis=0), faces), 1e-3


def test_the_planners_pin_test_is_the_builds_clearance():
    from fixverify.planning.hardware import pins_clear

    part, mm = _l_bracket()
    # pins of 2 mm radius on the base's top beside the wall (its face at x = 12 mm): a gap
    # of 1 mm, of 0.2 mm (below the kit's 0.5), and one cutting into the wall
    tips = np.array([[x, 20, 12] for x in (15.0, 14.2, 13.0)]) * mm
    ok = pins_clear(part, tips, np.tile([0.0, 0.0, -1.0], (3, 1)), np.full(3, 2 * mm))
    assert ok.tolist() == [True, False, False]


def test_a_locator_stands_where_its_support_clears_the_part():
    from fixverify.planning.hardware import supports_clear

    part, mm = _l_bracket()
    tips = np.array([[40, 20, 0], [12, 20, 40], [0, 20, 30], [6, 20, 60]]) * mm
    inward = np.array([[0, 0, 1], [-1, 0, 0], [1, 0, 0], [0, 0, -1]], float)
    ok = supports_clear(part, tips, inward, np.full(4, 2 * mm), [0, 0, 1])
    # a rest's post under the base; the wall's inner face, whose tower would stand in the
    # base; its outer face, a tower beside the part; the wall's top (an arm's, counted clear)
    assert ok.tolist() == [True, False, True, True]
    # upside down, the base's top is the rests' face: a post 20 mm wide fits 40 mm from the
    # wall, not 3 mm from it
    tips = np.array([[40, 20, 12], [15, 20, 12]]) * mm
    ok = supports_clear(part, tips, np.tile([0.0, 0.0, -1.0], (2, 1)), np.full(2, 2 * mm), [0, 0, -1])
    assert ok.tolist() == [True, False]


def test_a_fixture_standing_on_its_side_is_drawn_standing_on_its_plate():
    from dataclasses import replace

    from fixverify.planning.hardware import plate_frame
    from fixverify.report.build import upright

    f = fixverify.read_fixture(fixverify.bundled("bracket_fixture.toml"))
    b = build_fixture(f)
    view, drawn = upright(f, b)
    assert drawn is f.part and view.title_note is None  # standing on +z: as it is
    side = replace(b, up=(0.0, -1.0, 0.0))
    view, drawn = upright(f, side)
    turn = plate_frame(np.array([0.0, -1.0, 0.0])).T
    np.testing.assert_allclose(turn @ [0.0, -1.0, 0.0], [0, 0, 1], atol=1e-15)  # up drawn as +z
    np.testing.assert_allclose(drawn.center_mass, turn @ np.asarray(f.part.center_mass), atol=1e-9)
    turned = f.part.vertices @ turn.T
    np.testing.assert_allclose(np.sort(drawn.vertices, axis=0), np.sort(turned, axis=0), atol=1e-12)
    np.testing.assert_allclose(view.points, f.points @ turn.T, atol=1e-12)
    np.testing.assert_allclose(view.hardware[0].centre, turn @ np.asarray(b.pieces[0].centre), atol=1e-12)
    assert view.title_note == "on its base plate: drawn x, y, z are the part's +x, +z, -y"
    assert drawn.scale == f.part.scale


def test_a_fixture_with_pins_in_holes_is_drawn_turned_with_its_pins():
    from dataclasses import replace

    from fixverify.planning.hardware import plate_frame
    from fixverify.report.build import upright

    f = fixverify.read_fixture(fixverify.bundled("plate_fixture.toml"))
    assert f.hole_pins
    side = replace(build_fixture(f), up=(0.0, -1.0, 0.0))
    view, _ = upright(f, side)
    turn = plate_frame(np.array([0.0, -1.0, 0.0])).T
    assert len(view.hole_pins) == len(f.hole_pins)
    for was, now in zip(f.hole_pins, view.hole_pins):
        np.testing.assert_allclose(now.hole.direction, turn @ np.asarray(was.hole.direction), atol=1e-15)
        np.testing.assert_allclose(now.hole.entry, turn @ np.asarray(was.hole.entry), atol=1e-15)
        np.testing.assert_allclose(now.contacts()[0], was.contacts()[0] @ turn.T, atol=1e-15)
    np.testing.assert_allclose(view.points, f.points @ turn.T, atol=1e-12)


def test_a_part_smaller_than_the_kit_is_refused_in_a_line():
    from dataclasses import replace

    from fixverify.errors import OptionError

    part, mm = _l_bracket()  # 80 mm; read in the wrong unit it is 80 um across
    from fixverify.geometry.mesh import part_from_arrays

    tiny = part_from_arrays(part.vertices * 1e-3, part.faces, remesh="never")
    f = fixverify.read_fixture(fixverify.bundled("bracket_fixture.toml"))
    with pytest.raises(OptionError, match=r"smaller than the kit's supports .*check the part's unit"):
        build_fixture(replace(f, part=tiny))


def test_a_designers_up_without_roles_stands_there_and_gets_the_clamps_it_needs(tmp_path):
    import re

    src = fixverify.bundled("bracket_fixture.toml")
    text = re.sub(r'role = "\w+"\n', "", open(src).read())
    text = text.replace('units = "m"', 'units = "m"\nup = [0, 0, 1]')
    path = tmp_path / "bracket.toml"
    path.write_text(text.replace('mesh = "bracket.stl"', f'mesh = "{os.path.join(os.path.dirname(src), "bracket.stl")}"'))
    f = fixverify.read_fixture(path)
    assert f.up == (0.0, 0.0, 1.0) and not any(f.roles)
    b = build_fixture(f)
    assert b.ok and b.roles, b.interferences
    np.testing.assert_allclose(b.up, [0, 0, 1])
    u = np.asarray(b.loading)
    assert {k for k, r in enumerate(b.roles) if r == "clamp"} >= {k for k in range(f.count) if f.normals[k] @ u < -1e-6}


def test_the_least_distance_of_a_piece_is_every_points_least():
    # _Clearance.least skips the points whose distance to the part's box exceeds the least
    # found so far: it must still give the least over all of them, inside the part too
    from fixverify.planning.hardware import _Clearance

    part = fixverify.load_part(fixverify.bundled("bracket.stl"))
    gauge = _Clearance(part, [], Catalogue.read())
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    rng = np.random.default_rng(0)
    span = hi - lo
    for centre, spread in ((lo - 0.3 * span, 0.2), (hi + 0.1 * span, 0.5),
                           ((lo + hi) / 2, 0.6), (lo + 0.05 * span, 0.05)):
        s = centre + rng.normal(size=(2000, 3)) * spread * span
        assert gauge.least(s) == float(np.min(gauge.signed(s)))
    # under the surface (normals point inward), deeper down the list: the deepest is not
    # among the first points asked, all at the box's distance 0
    depth = np.linspace(1e-5, 1e-3, 500)[:, None] * part.size
    s = np.vstack([part.centroids[:500] + depth * part.normals[:500], hi + 2 * span])
    assert gauge.least(s) == float(np.min(gauge.signed(s))) < 0


def test_the_compiled_inside_test_is_the_pieces_own():
    # supports_clear asks which supports have a point of the part inside them: the compiled
    # scan must say what Piece.contains says, box and cylinder, turned any way, with points
    # on and near their faces
    from fixverify.planning.hardware import _any_inside, _piece_arrays

    rng = np.random.default_rng(5)
    pieces = []
    for k in range(60):
        a, b = rng.normal(size=3), rng.normal(size=3)
        if k % 2:
            frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
            pieces.append(_box(f"b{k}", "post", np.minimum(a, a + b), np.maximum(a, a + b), frame))
        else:
            pieces.append(_cylinder(f"c{k}", "pin", a, a + b, rng.uniform(0.1, 1.0)))
    points = rng.normal(size=(400, 3)) * 1.5
    points = np.vstack([points] + [p.samples(0.3) for p in pieces[:10]])  # on faces
    for near in (points, points[:40]):
        want = np.array([p.contains(near).any() for p in pieces])
        assert 0 < want.sum() < len(pieces)
        np.testing.assert_array_equal(_any_inside(near, *_piece_arrays(pieces)), want)
