"""The face-and-two-holes layout: a round and a diamond pin in two of the part's holes and
face contacts (fixverify.planning.layout), planned, written, read back and verified."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

import fixverify
from fixverify import plan, read_plan, verify, write_plan
from fixverify.errors import OptionError
from fixverify.geometry.holes import find_holes
from fixverify.planning.layout import hole_pairs

from ..conftest import CORPUS


def _quiet_plan(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return plan(path, **kw)


def test_pairs_are_parallel_entered_from_one_side_and_farthest_first():
    part = fixverify.load_part(os.path.join(CORPUS, "flange.step"))
    holes = find_holes(part)
    pairs = hole_pairs(holes)
    assert len(pairs) == 7 * 6  # every ordered pair: all seven axes are parallel
    for a, b in pairs:
        assert np.dot(a.direction, b.direction) > 0.9998
    gaps = [round(float(np.linalg.norm(np.subtract(b.entry, a.entry)[:2])), 9) for a, b in pairs]
    assert gaps == sorted(gaps, reverse=True)
    assert gaps[0] == pytest.approx(0.090)  # opposite bolt holes first


def test_the_flange_no_face_fixture_holds_plans_on_its_holes():
    # close to a body of revolution: its faces admit a free turn; its holes do not
    p = _quiet_plan(os.path.join(CORPUS, "flange.step"), kicks=0, max_visits=300)
    assert p.pins["layout"] == "face and two holes" and p.form_closure and p.quality > 0.15
    assert len(p.contacts) == 10
    assert p.contact_names == ["c1", "c2", "c3", "c4", "P1.1", "P1.2", "P1.3", "P1.4", "P2.1", "P2.2"]
    kinds = [h["pin"] for h in p.pins["hole_pins"]]
    assert kinds == ["round", "diamond"]
    assert [c.hole for c in p.contacts] == [None] * 4 + ["P1"] * 4 + ["P2"] * 2
    face_only = _quiet_plan(os.path.join(CORPUS, "flange.step"), kicks=0, max_visits=300,
                            layout="faces")
    assert not face_only.form_closure and "layout" not in face_only.pins


def test_a_layout_plan_is_written_read_and_verified(tmp_path):
    p = _quiet_plan(os.path.join(CORPUS, "plate_holes.step"), layout="holes", kicks=0,
                    max_visits=300)
    assert p.form_closure and len(p.contacts) == 10
    path = tmp_path / "plan.json"
    write_plan(p, path)
    back = read_plan(path)
    assert back.contacts == p.contacts and back.pins["hole_pins"] == p.pins["hole_pins"]
    assert [h.name if h else None for h in back.hole_of] == [None] * 4 + ["P1"] * 4 + ["P2"] * 2
    r = verify(back, trials=4)
    assert r.verdict.name == "PASS", r.notes
    assert r.check("buildable").status == "pass"


def test_holes_asked_of_a_part_without_two_holes_is_an_option_error():
    with pytest.raises(OptionError, match="layout='holes' needs two holes.*or one hole.*0 holes found"):
        _quiet_plan(fixverify.bundled("cube.stl"), layout="holes", kicks=0, max_visits=200)
    with pytest.raises(OptionError, match="layout='grid'"):
        plan(fixverify.bundled("cube.stl"), layout="grid")


@pytest.mark.slow
def test_an_stl_whose_facets_alone_hold_it_is_searched_on_its_smooth_surface():
    # the keyed shaft's coarse STL: 13 facets round its 30 mm shaft. On the facets the
    # search's set held Q 0.021 and the real shaft 6e-5 (a FACETS_ONLY fail); searched
    # again on the smooth surface's normals it stands a pin in the keyway, the only feature
    # that stops the real shaft's spin, and holds the real part and the facets both. With
    # the default kicks the smooth search's best set (Q 0.0128) does not close on the
    # facets; the fourth of its optima (0.0127) does, at 0.0105: the plan is made of that
    from fixverify.geometry.surfaces import smooth_normals
    from fixverify.geometry.wrench import quality

    part = fixverify.load_part(os.path.join(CORPUS, "keyed_shaft.stl"), units="mm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no facets-only warning: the plan is real
        p = plan(part)
    assert "smooth surface" in p.pins["searched_on"] and p.form_closure
    smooth = smooth_normals(part, p.points, [c.triangle for c in p.contacts])
    assert quality(p.points, smooth, p.lam, p.reference_point) >= 0.5 * p.quality > 0
    mm = p.points * 1000
    keyway = (mm[:, 0] > 10.9) & (mm[:, 0] < 14.6) & (np.abs(mm[:, 1]) < 4.01) & (
        mm[:, 2] > 15) & (mm[:, 2] < 65)
    assert keyway.any(), mm


def test_a_face_plan_on_a_rims_facets_is_flagged_and_auto_plans_the_holes():
    # the STL twin of the inch flange: its rim's facets give the face search a closure
    # that the real, round rim does not have
    path = os.path.join(CORPUS, "flange_inch.stl")
    with pytest.warns(UserWarning, match="holds the mesh's facets only"):
        faces = plan(path, units="in", layout="faces", kicks=0, max_visits=300)
    assert faces.form_closure and "layout" not in faces.pins
    auto = _quiet_plan(path, units="in", kicks=0, max_visits=300)
    assert auto.pins["layout"] == "face and two holes" and auto.quality > 0.1


def test_a_part_with_one_bore_is_held_on_it_with_stops_on_its_profile():
    # a plate cam: one bore, no two holes to pair. A toolmaker locates it on its bore, rests
    # it on its face, clamps it down and stops its turn with pins on its profile; none of
    # them stands in its way along the bore
    import math

    from fixverify.planning.layout import REST_DEG, STOPS

    p = _quiet_plan(os.path.join(CORPUS, "cam_spline.step"), layout="holes", kicks=0,
                    max_visits=300)
    assert p.pins["layout"] == "face, a hole and profile stops" and p.form_closure
    assert [h["pin"] for h in p.pins["hole_pins"]] == ["round"]
    assert p.contact_names == [f"c{k}" for k in range(1, 5 + STOPS)] + [f"P1.{k}" for k in range(1, 5)]
    axis = np.asarray(p.pins["hole_pins"][0]["direction"])
    along = np.array([c.normal for c in p.contacts[:4 + STOPS]]) @ axis
    cos, sin = math.cos(math.radians(REST_DEG)), math.sin(math.radians(REST_DEG))
    assert np.all(along[:3] >= cos) and along[3] <= -cos  # rests and the clamp
    assert np.all(np.abs(along[4:]) <= sin)  # the stops: square to the bore
    # without the stops the part turns on its pin: they are what holds it
    from fixverify.geometry.wrench import assess

    part = fixverify.load_part(os.path.join(CORPUS, "cam_spline.step"))
    pts, nrm = p.points / part.scale, p.normals
    keep = np.r_[0:4, 4 + STOPS:len(pts)]
    assert not assess(pts[keep], nrm[keep], p.lam, np.asarray(p.reference_point) / part.scale).form_closure


def test_a_rest_keeps_its_post_clear_of_a_hole_pins_post():
    # a rest's post and a hole pin's stand side by side on the base, each thinned to share
    # the gap down to its pin's radius (hardware._thin_posts): a rest nearer a pin's axis
    # than twice the larger radius and the clearance could not be built (link_tilted's
    # hole layout had its rests' posts 0.3 and 1.1 mm into the hole pins'); only rests
    # are held to it, and only with the kit's clearance given
    from fixverify.geometry.holes import Hole, hole_pin
    from fixverify.planning.layout import _clear_of_pins

    hole = Hole((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.007, 0.004, True, (), (), "cad", 0.0)
    pin = hole_pin(hole, "round", "P1")  # 6.993 mm
    x = np.array([8.0, 9.5, 14.0, 15.0, 15.5, 30.0])  # mm from the axis
    points = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    radii = np.full(len(x), 2.0)
    rest = np.ones(len(x), bool)
    plain = _clear_of_pins(points, radii, [pin], 0.001)
    np.testing.assert_array_equal(plain, x >= 7.0 + 2.0)
    np.testing.assert_array_equal(_clear_of_pins(points, radii, [pin], 0.001, rest, 0.0), plain)
    posts = _clear_of_pins(points, radii, [pin], 0.001, rest, 0.5)
    np.testing.assert_array_equal(posts, x >= 2 * (6.993 + 0.5))
    np.testing.assert_array_equal(_clear_of_pins(points, radii, [pin], 0.001, ~rest, 0.5), plain)


def test_a_hole_whose_pin_cannot_be_built_is_passed_over(monkeypatch):
    # ring_bracket's 18 mm hole: its rim's chord midpoints stand 0.011 mm inside the bore's
    # circle, which is the STEP's tessellation (its chords' sag), so the kit's 8.991 mm pin
    # fits, and every pair builds
    import fixverify.planning.layout as layout
    from fixverify.planning.files import plan_hole_pins
    from fixverify.planning.pins import pin_faults

    part = fixverify.load_part(os.path.join(CORPUS, "ring_bracket.step"))
    p = _quiet_plan(part, layout="holes", max_visits=600, kicks=1)
    assert p.pins["layout"] == "face and two holes"
    assert not [t for t in p.pins["hole_pairs_tried"] if t.get("fault")]
    # a pin the verifier's buildable test refuses (here: the 18 mm hole's, whatever its
    # pin): the layout passes over each pair with it, saying why, and no pin of the plan is
    # refused
    real = layout.hole_pin_fault

    def refuse_the_bore(part_, pin):
        if pin.hole.radius > 0.008:
            return "the pin's body runs into the part beside the hole's wall"
        return real(part_, pin)

    monkeypatch.setattr(layout, "hole_pin_fault", refuse_the_bore)
    part = fixverify.load_part(os.path.join(CORPUS, "ring_bracket.step"))
    p = _quiet_plan(part, layout="holes", max_visits=600, kicks=1)
    tried = p.pins["hole_pairs_tried"]
    passed_over = [t for t in tried if t.get("fault")]
    assert passed_over and all("runs into the part beside the hole's wall" in t["fault"]
                               for t in passed_over)
    assert p.pins["layout"] != "face and two holes"
    faults = pin_faults(part, p.points, p.normals, [c.triangle for c in p.contacts], p.pin_radii,
                        hole_of=plan_hole_pins(p, part))
    assert faults == [None] * len(p.contacts), faults
