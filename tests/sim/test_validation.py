"""A small sample of scripts/validate_verifier.py: theory (an exact LP written apart from
the planner's Q code) against the simulation with the analytic gate off and on."""

from __future__ import annotations

import os
import sys

import pytest

from ..conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, "scripts"))
validate = pytest.importorskip("validate_verifier")


@pytest.mark.slow
def test_sample_of_the_study_on_the_cube_agrees_with_theory():
    rows = validate.run_part(("fixverify/scenes/cube.stl", None, "convex", 6, 0, 3, 600.0))
    assert len(rows) == 6 and sum(r["lp_closure"] for r in rows) == 3  # half closures
    for r in rows:
        assert r["sim_ran"]  # simulate_always: the trials ran whatever the theory said
        assert r["lp_closure"] == (r["quality"] > 0)  # the LP and fixverify's Q agree
        assert not (r["verdict"] == "PASS" and not r["lp_closure"])  # no false PASS
        assert not (r["sim_held"] and not r["lp_closure"])  # the trials see every non-closure
        if r["lp_closure"] and r["quality"] >= 1e-2:  # the cube's pieces are its hull
            assert r["verdict"] == "PASS" and r["sim_held"]


def test_the_studys_lp_labels_as_fixverifys_q_does(small_cube):
    # the study's LP and fixverify's Q are written apart: on its draws (half closures,
    # chosen by the LP) they agree on which sets are form closure
    from fixverify import quality

    draws = validate.draw_fixtures(small_cube, 40, seed=3)
    assert len(draws) == 40 and sum(d[3] for d in draws) == 20
    for pts, nrm, _, label, t in draws:
        q = quality(pts, nrm, 1.0 / small_cube.rho, small_cube.center_mass)
        assert label == (q > 0), (t, q)


@pytest.mark.slow
def test_on_a_non_convex_part_a_closure_passes_where_the_pieces_depart():
    # the bracket's two CoACD pieces do not follow its inner faces; its contacts' tips meet
    # the part's own surface (patches), so the closures PASS there as on the cube (on the
    # pieces, 1 of the study's 4 did; the rest were INCONCLUSIVE). The bracket is prismatic
    # and takes exact pieces by default; this is CoACD's (prisms=False), which depart
    from fixverify import load_part
    from fixverify.geometry.decompose import CoacdOptions, decompose_part
    from fixverify.planning.pins import on_collision_surface

    coacd = CoacdOptions(prisms=False)
    rows = validate.run_part(("fixverify/scenes/bracket.stl", None, "non-convex", 8, 2000, 3, 600.0,
                              coacd))
    part = load_part(os.path.join(ROOT, "fixverify/scenes/bracket.stl"))
    draws = validate.draw_fixtures(part, 8, 2000)
    pieces, _ = decompose_part(part, coacd)
    departs = 0
    for r, (pts, nrm, *_) in zip(rows, draws):
        assert not (r["verdict"] == "PASS" and not r["lp_closure"])
        if r["lp_closure"] and r["quality"] >= 1e-2:
            assert r["verdict"] == "PASS", (r["index"], r["reason"], r["failed"])
            departs += int(not on_collision_surface(part, pieces, pts, nrm).all())
    assert departs >= 1  # at least one of them has a contact the pieces do not reproduce
