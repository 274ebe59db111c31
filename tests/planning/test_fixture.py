"""Fixture files: reading, snapping, errors that name the locator, the plan round trip."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from fixverify import plan
from fixverify.errors import PlanFileError
from fixverify.planning.files import part_for_plan
from fixverify.planning.fixture import fixture_from_plan, read_fixture, write_fixture
from fixverify.planning.pins import _point_triangle_distance

from ..conftest import SCENES

BLOCK = os.path.join(SCENES, "block_fixture.toml")


def _copy_block(tmp_path, text: str) -> str:
    shutil.copy(os.path.join(SCENES, "block.stl"), tmp_path / "block.stl")
    path = tmp_path / "f.toml"
    path.write_text(text)
    return str(path)


def _block_text(**replace) -> str:
    text = open(BLOCK).read()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


def test_block_fixture_reads_snaps_and_is_form_closure():
    f = read_fixture(BLOCK)
    assert f.names == ("A1", "A2", "A3", "B1", "B2", "C1", "K1")
    assert f.roles == ("locator",) * 6 + ("clamp",)
    assert f.unit == "mm" and f.mesh["units"] == "mm"
    assert np.max(f.offsets) < 1e-6 * f.part.size  # the points are on the surface
    assert np.allclose(f.pin_radii, 0.004)
    assert f.wrench_quality.form_closure
    assert f.locators_and_clamps() == ((0, 1, 2, 3, 4, 5), (6,))
    # the contact normal is the surface's (inward), here equal to the given axis
    assert np.allclose(f.normals[0], [0, 0, 1]) and max(f.normal_errors_deg) < 1e-3


def test_point_off_the_surface_by_more_than_its_pin_radius_names_the_locator(tmp_path):
    path = _copy_block(tmp_path, _block_text(**{"point = [38.0, 0.0, 8.0]": "point = [38.0, -5.0, 8.0]"}))
    with pytest.raises(PlanFileError, match=r"locator 'B1' is 5 mm from the part's surface.*pin radius \(4 mm\)"):
        read_fixture(path)
    # within its radius it snaps, and the offset is reported
    path = _copy_block(tmp_path, _block_text(**{"point = [38.0, 0.0, 8.0]": "point = [38.0, -3.0, 8.0]"}))
    f = read_fixture(path)
    assert f.offsets[3] / f.part.scale == pytest.approx(3.0)
    assert np.allclose(f.points[3] / f.part.scale, [38.0, 0.0, 8.0])


@pytest.mark.parametrize("replace, message", [
    ({'format = "fixverify.fixture/1"': 'format = "x"'}, "not a fixture file"),
    ({'units = "mm"': 'units = "ft"'}, "units = 'ft'"),
    ({'name = "A2"': 'name = "A1"'}, "two locators are named 'A1'"),
    ({'role = "clamp"': 'role = "pusher"'}, 'role = \'pusher\'; give "locator" or "clamp"'),
    ({"normal = [0, 0, 1]\nrole": "normal = [0, 0]\nrole"}, "normal: give three numbers"),
    ({'pin_radius = 4.0': 'pin_radius = -1'}, "pin_radius: give a number >= 0"),
    ({'mesh = "block.stl"': 'mesh = "nothere.stl"'}, "nothere.stl"),
])
def test_bad_fixture_files_say_what_is_wrong(tmp_path, replace, message):
    path = _copy_block(tmp_path, _block_text(**replace))
    with pytest.raises(Exception, match=message) as info:
        read_fixture(path)
    assert len(str(info.value).splitlines()) == 1


def test_too_few_contacts_and_too_many_locators(tmp_path):
    text = _block_text()
    six = text[:text.rindex("[[locator]]")]
    with pytest.raises(PlanFileError, match="6 contacts; frictionless form closure needs at least 7"):
        read_fixture(_copy_block(tmp_path, six))
    f = read_fixture(_copy_block(tmp_path, text.replace('role = "clamp"', 'role = "locator"')))
    with pytest.raises(PlanFileError, match='7 contacts have role = "locator"'):
        f.locators_and_clamps()


def test_given_part_overrides_the_file_mesh(tmp_path):
    path = _copy_block(tmp_path, _block_text(**{'mesh = "block.stl"': 'mesh = "gone.stl"'}))
    f = read_fixture(path, os.path.join(SCENES, "block.stl"))
    assert f.count == 7 and f.wrench_quality.form_closure


def test_plan_to_fixture_file_round_trip_keeps_q(small_cube_stl, tmp_path):
    p = plan(small_cube_stl, seed=1, max_visits=3000)
    part = part_for_plan(p)
    out = tmp_path / "plan_fixture.toml"
    write_fixture(fixture_from_plan(p, part), out)
    f = read_fixture(out)
    assert f.count == 7 and sorted(f.roles) == ["clamp"] + ["locator"] * 6
    for c, t in zip(p.contacts, f.triangles):  # slid points may lie on a shared edge
        a, b, cc = part.vertices[part.faces[t]]
        assert _point_triangle_distance(np.array(c.point), a, b, cc) <= 1e-12 * part.size
    assert f.wrench_quality.quality == pytest.approx(p.quality, rel=1e-12, abs=1e-15)
    assert np.max(f.offsets) < 1e-9 * part.size
    # and written again it is the same file
    again = tmp_path / "again.toml"
    write_fixture(f, again)
    assert again.read_text() == out.read_text()


# --------------------------------------------------------------------------------------
# Hole locators: kind = "hole"
# --------------------------------------------------------------------------------------

TWO_HOLES = os.path.join(SCENES, "plate_fixture.toml")


def _two_holes(tmp_path, **replace) -> str:
    text = open(TWO_HOLES).read().replace('mesh = "plate.step"',
                                          f'mesh = "{os.path.join(SCENES, "plate.step")}"')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "holes.toml"
    path.write_text(text)
    return str(path)


def test_a_hole_locator_is_its_pins_wall_contacts():
    f = read_fixture(TWO_HOLES)
    assert f.count == 10
    assert f.names == ("R1", "R2", "R3", "P1.1", "P1.2", "P1.3", "P1.4", "P2.1", "P2.2", "K1")
    round_pin, diamond = f.hole_pins
    assert (round_pin.kind, diamond.kind) == ("round", "diamond")
    assert [f.hole_pin(k) for k in range(10)] == [None] * 3 + [round_pin] * 4 + [diamond] * 2 + [None]
    # the diamond locates across the line between the two holes
    line = np.asarray(diamond.hole.entry) - np.asarray(round_pin.hole.entry)
    assert abs(np.dot(diamond.across, line)) < 1e-12 * np.linalg.norm(line)
    # each wall contact lies on its hole's cylinder, pushing radially out
    for k in range(3, 9):
        hp = f.hole_pin(k)
        rel = f.points[k] - hp.ring
        np.testing.assert_allclose(np.linalg.norm(rel), hp.hole.radius, rtol=1e-12)
        np.testing.assert_allclose(f.normals[k], rel / hp.hole.radius, atol=1e-12)
    assert f.wrench_quality.form_closure


def test_a_hole_fixture_written_and_read_is_the_same_file(tmp_path):
    f = read_fixture(TWO_HOLES)
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    write_fixture(f, first)
    g = read_fixture(first)
    write_fixture(g, second)
    assert first.read_text() == second.read_text()
    assert g.names == f.names
    np.testing.assert_array_equal(g.points, f.points)
    np.testing.assert_array_equal(g.normals, f.normals)
    assert first.read_text().count('kind = "hole"') == 2


@pytest.mark.parametrize("replace, message", [
    ({'kind = "hole"\npoint = [60.0': 'kind = "slot"\npoint = [60.0'}, 'kind = \'slot\'; give "face"'),
    ({'pin = "diamond"': 'pin = "square"'}, "pin = 'square'; give pin = \"round\""),
    ({'point = [60.0, 35.0, -1.5]': 'point = [50.0, 35.0, -1.5]'}, "no hole of the part has its axis "
     r"through \(50, 35, -1.5\) mm \(12 holes found; fixverify plan PART --holes lists them\)"),
    ({'pin = "diamond"': 'pin = "diamond"\npin_radius = 3.5'}, "does not fit the hole's 3 mm"),
    ({'pin = "diamond"': 'pin = "diamond"\nnormal = [0, 0, 1]'}, "unknown keys \\['normal'\\] for kind"),
    ({'pin = "round"': 'pin = "diamond"'}, "P1.*give across = \\[x, y, z\\].*0 round pins"),
])
def test_bad_hole_locators_say_what_is_wrong(tmp_path, replace, message):
    with pytest.raises(PlanFileError, match=message) as info:
        read_fixture(_two_holes(tmp_path, **replace))
    assert len(str(info.value).splitlines()) == 1
