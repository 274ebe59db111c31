"""Each fixture in the MuJoCo scene is its pin: a ball-nosed tip of the pin's radius and
the pin's body, so a pin that touches another feature of the part does so in MuJoCo too,
and the report names it."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest

from fixverify.geometry.decompose import decompose_part
from fixverify.geometry.mesh import load_part
from fixverify.planning.pins import PIN_LENGTH
from fixverify.sim.scene import assemble_scene
from fixverify.sim.verify import Reason, verify

from ..conftest import SCENES


@pytest.fixture(scope="module")
def bracket():
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    return part, decompose_part(part)[0]


def _on_leg(part, x_mm):
    """A point on the top of the bracket's horizontal leg (z = 12 mm), ``x_mm`` from the
    outside of its vertical leg, whose inner wall stands at x = 12 mm."""
    return part.vertices.min(axis=0) + np.array([x_mm, 20.0, 12.0]) / 1000


def test_the_scene_holds_pins_of_the_given_radius(bracket):
    part, pieces = bracket
    p = _on_leg(part, 40.0)
    sc = assemble_scene(part, pieces, p[None], np.array([[0.0, 0.0, -1.0]]), mass=1.0,
                        force=9.81, pin_radii=[0.004])
    m = sc.model
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "fixture0")
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "pin0")
    assert m.geom_type[tip] == mujoco.mjtGeom.mjGEOM_SPHERE and m.geom_size[tip][0] == 0.004
    assert m.geom_type[body] == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(m.geom_size[body][:2], [0.004, (PIN_LENGTH - 1) * 0.004 / 2])
    # the tip's lowest point is the contact, within the placement's preload
    np.testing.assert_allclose(sc.data.geom_xpos[tip] - [0, 0, 0.004], p, atol=1e-7)
    assert sc.stray == ()  # in the open: the pin touches the part only at its contact


def test_a_pin_beside_a_wall_touches_it_in_mujoco(bracket):
    part, pieces = bracket
    p = _on_leg(part, 14.0)  # 2 mm from the wall, pin radius 4 mm
    sc = assemble_scene(part, pieces, p[None], np.array([[0.0, 0.0, -1.0]]), mass=1.0,
                        force=9.81, pin_radii=[0.004])
    assert {(k, what) for k, what, _, _ in sc.stray} >= {(0, "body")}
    wall_x = part.vertices.min(axis=0)[0] + 0.012
    for _, _, pos, _ in sc.stray:  # in the wall, within the 2 mm the pin reaches into it
        assert wall_x - 2e-3 - 1e-6 <= pos[0] <= wall_x + 1e-6
    # a point contact (no pin) there touches only its point
    sc0 = assemble_scene(part, pieces, p[None], np.array([[0.0, 0.0, -1.0]]), mass=1.0,
                         force=9.81, pin_radii=[0.0])
    assert mujoco.mj_name2id(sc0.model, mujoco.mjtObj.mjOBJ_GEOM, "pin0") == -1


def test_the_report_names_the_pin_that_touches_the_wall(tmp_path):
    text = (f'format = "fixverify.fixture/1"\nmesh = {os.path.join(SCENES, "bracket.stl")!r}\n'
            'units = "m"\npin_radius = 0.004\n')
    lo = load_part(os.path.join(SCENES, "bracket.stl")).vertices.min(axis=0)
    pins = {"W1": (14, 20, 12, 0, 0, -1), "A1": (60, 20, 0, 0, 0, 1), "A2": (6, 5, 0, 0, 0, 1),
            "A3": (6, 35, 0, 0, 0, 1), "B1": (0, 20, 40, 1, 0, 0), "C1": (40, 0, 6, 0, 1, 0),
            "C2": (40, 40, 6, 0, -1, 0), "D1": (80, 20, 6, -1, 0, 0),
            "C3": (70, 0, 6, 0, 1, 0), "C4": (70, 40, 6, 0, -1, 0)}  # form closure: simulated
    for name, (x, y, z, *n) in pins.items():
        pt = ", ".join(repr(float(v)) for v in lo + np.array([x, y, z]) / 1000)
        text += (f'\n[[locator]]\nname = "{name}"\npoint = [{pt}]\n'
                 f'normal = [{", ".join(str(v) for v in n)}]\n')
    path = tmp_path / "bracket_fixture.toml"
    path.write_text(text.replace("'", '"'))
    r = verify(str(path), trials=2)
    b = r.check("buildable")
    assert b.status == "fail" and Reason.NOT_BUILDABLE in b.reasons
    rows = {row["name"]: row for row in b.data["locators"]}
    assert rows["W1"]["touches_elsewhere_in_mujoco"] and "in MuJoCo" in rows["W1"]["fault"]
    assert not any(rows[n]["touches_elsewhere_in_mujoco"] for n in pins if n != "W1")
