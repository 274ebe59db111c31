"""The planner's objectives: Q, locating accuracy, Q under an accuracy bound."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fixverify import plan
from fixverify.geometry.locating import accuracy
from fixverify.geometry.mesh import load_part
from fixverify.planning.fixture import fixture_from_plan
from fixverify.planning.pins import contactable

from ..conftest import SCENES

#: one worker runs this module, so that its module fixture (the bracket's four plans) is made once
pytestmark = pytest.mark.xdist_group(__name__)


@pytest.fixture(scope="module")
def bracket():
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    plans = {o: plan(part, objective=o) for o in ("quality", "accuracy")}
    # bounded: halfway between the accuracy optimum and the Q plan
    bound = 0.5 * (_worst(plans["quality"], part) + _worst(plans["accuracy"], part))
    plans["bounded"] = plan(part, objective="bounded", max_displacement=bound)
    # the objectives start from the search's barycentres (the slide serves Q alone)
    plans["unslid"] = plan(part, slide=False)
    return part, plans, bound


def _worst(p, part):
    f = fixture_from_plan(p, part)
    loc, _ = f.locators_and_clamps()
    return accuracy(f.points, f.normals, f.reference_point, part.vertices, part.rho,
                    locators=loc).worst_displacement_per_unit


@pytest.mark.slow
def test_accuracy_objective_trades_q_for_accuracy(bracket):
    part, plans, bound = bracket
    q, a, b, u = plans["quality"], plans["accuracy"], plans["bounded"], plans["unslid"]
    wq, wa, wb, wu = (_worst(p, part) for p in (q, a, b, u))
    # what the planner optimised is what the report measures
    assert a.objective["worst_displacement_per_unit"] == pytest.approx(wa, rel=1e-9)
    assert a.objective["worst_displacement_per_unit_before"] == pytest.approx(wu, rel=1e-9)
    assert a.objective["quality_before"] == pytest.approx(u.quality, rel=1e-12)
    assert q.quality > u.quality and q.search.slide_steps > 0 and a.search.slide_steps == 0
    # the descent starts from the search's set, so its gain depends on it: 0.67-0.89 of the
    # Q plan's worst displacement over seeds 0-2, 0.82-0.91 since the search breaks ties by
    # order rather than by rounding
    assert wa < 0.95 * wq and a.form_closure and a.quality < q.quality
    # bounded: within the bound, and more Q than accuracy alone
    assert b.objective["bound_met"] and wb <= bound + 1e-9
    assert a.quality < b.quality <= q.quality and b.form_closure
    assert q.objective == {"objective": "quality"}


def test_objective_keeps_pins_buildable_and_apart(bracket):
    part, plans, _ = bracket
    for name in ("accuracy", "bounded"):
        p = plans[name]
        r = p.pins["pin_radius"]
        mask = contactable(part, r, unit_radius=p.pins["pin_radius_units"]).mask
        tris = [c.triangle for c in p.contacts]
        assert mask[tris].all(), name
        pts = p.points
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(7) * 1e9
        assert d.min() >= 2 * r * (1 - 1e-9), name


def test_unreachable_bound_warns_and_says_so():
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    with pytest.warns(UserWarning, match="no contact set found with a worst displacement"):
        p = plan(part, objective="bounded", max_displacement=0.5)
    assert not p.objective["bound_met"] and p.form_closure


def test_accuracy_objective_never_ends_on_the_hull():
    """engraved.step: the accuracy descent once ended at Q ~ 1e-17, which fixverify.quality
    reports as 0 (not form closure); a set within rounding of zero is not a candidate."""
    from ..geometry.test_intake import CORPUS

    p = plan(os.path.join(CORPUS, "engraved.step"), objective="accuracy")
    assert p.form_closure and p.quality > 1e-6


def test_bounded_is_never_worse_than_the_accuracy_optimum_within_the_bound():
    # block_bores: climbing from the Q-optimal set alone ended within the bound at Q 0.0031,
    # where the accuracy optimum already met it at Q 0.0213
    from ..conftest import ROOT

    part = load_part(os.path.join(ROOT, "tests", "data", "corpus", "block_bores.step"))
    a = plan(part, objective="accuracy", kicks=0)
    bound = 1.4 * a.objective["worst_displacement_per_unit"]
    b = plan(part, objective="bounded", max_displacement=bound, kicks=0)
    assert b.objective["bound_met"]
    assert b.quality >= a.quality
