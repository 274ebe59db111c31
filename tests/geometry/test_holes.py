"""Holes found on STEP parts (CAD faces) and on meshes (fitted cylinders): the twins agree,
fillets, bosses and shafts are not holes, through and blind are told apart."""

from __future__ import annotations

import functools
import json
import os
import warnings

import numpy as np
import pytest

from fixverify import load_part
from fixverify.geometry.holes import BLIND_ENGAGE, find_holes, hole_pin
from fixverify.geometry.mesh import part_from_arrays

from ..conftest import CORPUS


@functools.lru_cache(maxsize=None)
def _part(name: str):
    path = os.path.join(CORPUS, name)
    units = None
    if name.endswith(".stl"):
        units = "in" if "inch" in name else "mm"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_part(path, units=units)


def _holes(name: str) -> list[dict]:
    part = _part(name)
    return [h.as_dict(part.scale) for h in find_holes(part)]


def _key(h):
    return (h["kind"], round(h["diameter"], 3), tuple(round(x, 3) for x in h["entry"]))


@pytest.mark.parametrize("stem", ["block_bores", "bracket_boss", "flange", "plate_holes",
                                  "block_inch"])
def test_step_and_stl_twins_find_the_same_holes(stem):
    cad, fit = _holes(stem + ".step"), _holes(stem + ".stl")
    assert cad and len(cad) == len(fit)
    assert all(h["source"] == "cad" for h in cad) and all(h["source"] == "fit" for h in fit)
    for a, b in zip(sorted(cad, key=_key), sorted(fit, key=_key)):
        assert a["kind"] == b["kind"]
        assert b["diameter"] == pytest.approx(a["diameter"], rel=1e-5)
        assert b["depth"] == pytest.approx(a["depth"], rel=1e-5)
        assert np.allclose(a["entry"], b["entry"], atol=1e-5 * a["diameter"])
        assert np.allclose(a["direction"], b["direction"], atol=1e-6)


def test_the_flange_has_its_bore_and_six_bolt_holes():
    holes = _holes("flange.step")
    assert [h["kind"] for h in holes] == ["through"] * 7
    assert [h["diameter"] for h in holes] == pytest.approx([30.0] + [10.0] * 6)
    bolts = np.array([h["entry"] for h in holes[1:]])
    assert np.allclose(np.hypot(bolts[:, 0], bolts[:, 1]), 45.0)  # the bolt circle, 90 mm
    assert holes[0]["depth"] == pytest.approx(32.0)  # through the hub and the plate


def test_through_and_blind_bores_of_the_block():
    through, blind = _holes("block_bores.step")  # the block's vertical edges are filleted r 4:
    # four quarter cylinders of the same radius as the blind bore, and not holes
    assert through["kind"] == "through" and blind["kind"] == "blind"
    assert (through["diameter"], through["depth"], blind["diameter"]) == pytest.approx((10, 30, 8))
    assert blind["entry"][2] == pytest.approx(15.0)  # enters at the top face
    assert blind["direction"] == [0.0, 0.0, -1.0]  # and goes down into the part


@pytest.mark.parametrize("name", ["shaft.step", "shaft.stl", "housing.step", "tray.stl",
                                  "calib_cube.step"])
def test_bosses_shafts_and_fillets_are_not_holes(name):
    # the shaft's faces are all convex cylinders; the housing's and the tray's inside
    # corners are concave fillets, but quarter arcs
    assert _holes(name) == []


def test_a_jittered_mesh_finds_the_same_holes():
    # a scan-like copy: every vertex moved by up to 2e-5 of the size along a random
    # direction (the fit's residual grows, the holes stay)
    part = _part("block_bores.stl")
    rng = np.random.default_rng(5)
    v = part.unit_vertices + rng.uniform(-1, 1, part.vertices.shape) * 2e-5 * part.size / part.scale
    jittered = part_from_arrays(v, part.faces, remesh="never", units="mm")
    found = find_holes(jittered)
    assert [h.through for h in found] == [True, False]
    assert [2 * h.radius / jittered.scale for h in found] == pytest.approx([10.0, 8.0], rel=0.01)
    assert all(0 < h.residual < 0.01 for h in found)


def test_plan_lists_the_holes(capsys):
    from fixverify.cli import main

    path = os.path.join(CORPUS, "bracket_boss.step")
    assert main(["plan", path, "--holes", "--max-visits", "200", "-q"]) == 0
    out = capsys.readouterr().out
    assert "holes     3:" in out and "h1   through D 8 " in out
    assert main(["plan", path, "--holes", "--max-visits", "200", "--json", "-q"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [h["diameter"] for h in doc["holes"]] == pytest.approx([8.0, 6.0, 6.0])


# --------------------------------------------------------------------------------------
# Pins in holes: the locator model (fixverify.geometry.holes.HolePin)
# --------------------------------------------------------------------------------------


def _plate_holes():
    from fixverify.geometry.holes import hole_at

    holes = find_holes(_part("plate_holes.step"))
    return holes, hole_at(holes, [-0.060, -0.035, -0.0015]), hole_at(holes, [0.060, 0.035, 0.0])


def test_a_round_pin_touches_its_wall_four_times_a_diamond_twice():
    from fixverify.geometry.holes import HOLE_FIT, hole_pin

    _, h, _ = _plate_holes()
    assert h is not None and abs(h.radius - 0.003) < 1e-9
    for kind, count in (("round", 4), ("diamond", 2)):
        pin = hole_pin(h, kind, "P", across=[1.0, 1.0, 0.0])
        pts, nrm = pin.contacts()
        assert len(pts) == count
        a = np.asarray(h.direction)
        rel = pts - pin.ring
        np.testing.assert_allclose(rel @ a, 0.0, atol=1e-15)  # at mid-engagement
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), h.radius, rtol=1e-12)
        np.testing.assert_allclose(nrm, rel / h.radius, atol=1e-12)  # radial, outward
        np.testing.assert_allclose(nrm[0], [2 ** -0.5, 2 ** -0.5, 0.0], atol=1e-12)
        np.testing.assert_allclose(nrm.sum(axis=0), 0.0, atol=1e-12)  # opposing pairs
        assert pin.pin_radius == pytest.approx(HOLE_FIT * h.radius)
        assert pin.engaged == pytest.approx(h.depth)  # a 3 mm plate: less than a diameter


def test_a_pin_that_does_not_fit_or_an_across_along_the_axis_is_refused():
    from fixverify.geometry.holes import hole_pin

    _, h, _ = _plate_holes()
    with pytest.raises(ValueError, match="does not fit"):
        hole_pin(h, "round", pin_radius=1.01 * h.radius)
    with pytest.raises(ValueError, match="engaged"):
        hole_pin(h, "round", engaged=2 * h.depth)
    with pytest.raises(ValueError, match="along the hole's axis"):
        hole_pin(h, "diamond", across=h.direction)
    with pytest.raises(ValueError, match="pin = 'square'"):
        hole_pin(h, "square")


def test_the_hole_at_a_point_is_the_one_whose_axis_passes_there():
    from fixverify.geometry.holes import hole_at

    holes, a, b = _plate_holes()
    assert a is not b and b is not None
    np.testing.assert_allclose(b.entry[:2], [0.060, 0.035], atol=1e-9)
    assert hole_at(holes, [0.0, 0.017, 0.0]) is None  # between two holes, on no axis
    assert hole_at(holes, [-0.060, -0.035, 0.01]) is None  # on the axis, far above the plate


def test_a_pin_survives_its_record_and_finds_its_wall_again():
    from fixverify.geometry.holes import HolePin, hole_pin

    holes, h, _ = _plate_holes()
    pin = hole_pin(h, "diamond", "P2", across=[0.0, 1.0, 0.0])
    back = HolePin.from_dict(json.loads(json.dumps(pin.as_dict())), holes)
    assert back == pin
    bare = HolePin.from_dict(pin.as_dict())  # no part: no wall
    assert bare.hole.triangles == () and np.allclose(bare.contacts()[0], pin.contacts()[0])


@pytest.mark.parametrize("name", ["link_tilted.step", "link_tilted.stl"])
def test_a_counterbore_is_entered_from_its_open_end(name):
    # the link's 7 mm counterbores sit on 4 mm through bores: a ray down the axis runs on
    # through the smaller bore, but the step stands in the way of a pin of the
    # counterbore's size; they are blind, entered from the open end, and no material lies
    # within the pin's radius on that side
    part = _part(name)
    holes = find_holes(part)
    big = [h for h in holes if h.radius / part.scale == pytest.approx(7.0, rel=1e-3)]  # mm
    small = [h for h in holes if h.radius / part.scale == pytest.approx(4.0, rel=1e-3)]
    assert len(big) == 2 and len(small) == 2
    assert not any(h.through for h in big) and all(h.through for h in small)
    for h in big:
        e, d = np.asarray(h.entry), np.asarray(h.direction)
        t = (part.vertices - e) @ d
        radial = np.linalg.norm(part.vertices - e - np.outer(t, d), axis=1)
        inside = radial < 0.99 * h.radius
        assert inside.any() and t[inside].min() >= h.depth - 1e-6 * part.size  # the step, beyond
        # a pin stops short of the step: one that sat on it could not be loaded onto
        # (the part swept off along the pin met it at once)
        assert hole_pin(h, "round").engaged == pytest.approx(BLIND_ENGAGE * h.depth)


@pytest.mark.parametrize("name", ["spur_gear.step", "spur_gear.stl"])
def test_a_round_pin_in_a_keyed_bore_stands_its_contacts_off_the_keyway(name):
    # the gear's 10 mm bore has a 3 mm keyway along +x: a round pin's default contacts (+x
    # first) put one in the keyway, 1.4 mm from any wall, a contact the part does not have.
    # Its build check says so, and seated() turns the contacts to stand on the wall
    from fixverify.geometry.holes import WALL_MARGIN_DEG, seated, wall_margins
    from fixverify.planning.pins import hole_pin_fault

    part = load_part(os.path.join(CORPUS, name), units=None if name.endswith(".step") else "mm")
    (bore,) = [h for h in find_holes(part) if abs(h.radius - 0.005) < 1e-4]
    pin = hole_pin(bore, "round")
    margins = np.degrees(wall_margins(part, pin))
    assert margins[0] < -10 and np.all(margins[1:] > 45), margins  # the keyway spans 35 deg
    assert "falls in a gap of the hole's wall" in hole_pin_fault(part, pin)
    turned = seated(part, pin)
    assert np.degrees(wall_margins(part, turned)).min() >= max(WALL_MARGIN_DEG, 20)
    assert hole_pin_fault(part, turned) is None
    # a whole bore keeps its pin as it is
    flange = load_part(os.path.join(CORPUS, "flange.step"))
    whole = hole_pin(max(find_holes(flange), key=lambda h: h.radius), "round")
    assert seated(flange, whole) is whole and np.all(np.isinf(wall_margins(flange, whole)))


@pytest.mark.parametrize("name", ["forged_rod.step", "forged_rod.stl"])
def test_a_kit_pin_fits_a_faceted_bore_of_a_remeshed_export(name):
    """The forged rod's 21 mm bore, tessellated in 13.9 deg chords (STL) and remeshed: the
    rim's chord midpoints stand 0.08 mm inside the circle, a chord's sag, which is the
    tessellation's and not the part's. Measured from the remeshed wall's own corners (its
    bisection midpoints among them) the sag was 0.001 mm, and the kit's 10.49 mm pin "ran
    into the part beside the hole's wall": the STL twin got no face-and-two-holes layout
    where the STEP did. The sag is the input's corners' now, on both twins."""
    from fixverify.planning.pins import hole_pin_fault

    part = load_part(os.path.join(CORPUS, name), units=None if name.endswith(".step") else "mm")
    bore = max(find_holes(part), key=lambda h: h.radius)
    assert bore.radius == pytest.approx(0.0105, rel=1e-6)
    assert hole_pin_fault(part, hole_pin(bore, "round", pin_radius=0.01049)) is None
