"""Locator pins: every contact takes the pin, clears its approach, keeps 2 r apart; thin and
prismatic parts leave the Q = 0 plateau; point contacts stay the paper's."""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
import pytest
import trimesh

from fixverify import load_part, plan
from fixverify.geometry.mesh import part_from_arrays
from fixverify.planning.pins import PIN_LENGTH, contactable, default_pin_radius
from fixverify.planning.search import PIN_Q_SURE

from ..conftest import CORPUS, corpus_parts, first_hit_every_triangle


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_part(path, **kw)


def _feature_edges(part, degrees=20.0):
    """(m, 2, 3) segments between triangles whose normals differ by more than ``degrees``."""
    nb = part.neighbors
    n = part.normals
    segs = []
    for k in range(3):
        other = nb[:, k]
        sharp = (np.einsum("ij,ij->i", n, n[other]) < np.cos(np.radians(degrees))) & (
            np.arange(len(nb)) < other)
        a = part.faces[sharp, k]
        b = part.faces[sharp, (k + 1) % 3]
        segs.append(np.stack([part.vertices[a], part.vertices[b]], axis=1))
    return np.concatenate(segs)


def _segment_distance(p, segs):
    a, b = segs[:, 0], segs[:, 1]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return np.linalg.norm(p - (a + ab * t[:, None]), axis=1)


def _ray_hits(part, origin, direction, length):
    """Does the ray from ``origin`` along ``direction`` hit the part within ``length``?
    (Moller-Trumbore against every triangle: an independent check of the approach.)"""
    return first_hit_every_triangle(part, origin, direction, 1e-15 * part.size**2) < length


def assert_buildable(part, p):
    """The issue's test: every contact takes the pin, >= r from any feature edge in front of
    its plane (an edge behind it, across a thin wall, cannot touch a disc lying on it),
    clears its approach cylinder (rays on its axis and rim), and pairs keep >= r_i + r_j
    apart (r: each contact's pin, one radius or mixed)."""
    radii = p.pin_radii
    assert np.all(radii > 0)
    pts, outward = p.points, -p.normals
    edges = _feature_edges(part)
    for i, (c, o) in enumerate(zip(pts, outward)):
        r = radii[i]
        front = edges[np.einsum("ijk,k->ij", edges - c, o).max(axis=1) > -1e-6 * part.size]
        if len(front):
            assert _segment_distance(c, front).min() >= r * (1 - 1e-9), f"contact {i} near an edge"
        side = np.cross(o, [1.0, 0, 0] if abs(o[0]) < 0.9 else [0, 1.0, 0])
        side /= np.linalg.norm(side)
        up = np.cross(o, side)
        for ang in np.linspace(0, 2 * np.pi, 8, endpoint=False):
            for rad in (0.0, 0.98 * r):
                start = c + o * 0.06 * r + rad * (np.cos(ang) * side + np.sin(ang) * up)
                assert not _ray_hits(part, start, o, (PIN_LENGTH - 0.06) * r), f"contact {i} blocked"
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e9
    assert np.all(d >= (radii[:, None] + radii[None]) * (1 - 1e-9))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["block_bores.step", "housing.stl", "engraved.step",
                                  "bracket_boss.step", "tray.step"])
def test_corpus_contacts_are_buildable(name):
    part = _load(os.path.join(CORPUS, name), units="mm" if name.endswith(".stl") else None)
    p = plan(part, kicks=10)
    assert p.form_closure
    assert 0 < p.pins["contactable_share"] < 1
    assert_buildable(part, p)


def test_point_contacts_are_the_papers():
    part = _load(os.path.join(CORPUS, "block_bores.stl"), units="mm")
    p = plan(part, pin_radius=0, kicks=0)
    assert p.pins["pin_radius"] == 0 and p.pins["contactable_share"] == 1.0
    # the point optimum sits on edges: some contact lies within the default pin radius of one
    edges = _feature_edges(part)
    r = 0.015 * part.size
    assert min(_segment_distance(c, edges).min() for c in p.points) < r


def test_contactable_excludes_bores_and_edges():
    part = _load(os.path.join(CORPUS, "block_bores.step"))
    r = 0.015 * part.size
    c = contactable(part, r)
    small = np.array([part.cad_faces[k]["type"] == "cylinder" and part.cad_faces[k]["radius"] < 0.006
                      for k in part.face_ids])
    # a bore's wall is concave: its inward normal (into the material) points away from the
    # axis; the block's four 4 mm corner rounds are convex and take the pin on their outside
    axis_point = np.array([part.cad_faces[k].get("origin", (0, 0, 0)) for k in part.face_ids])
    axis = np.array([part.cad_faces[k].get("axis", (0, 0, 1)) for k in part.face_ids])
    off = part.centroids - axis_point
    radial = off - np.einsum("ij,ij->i", off, axis)[:, None] * axis
    bore = small & (np.einsum("ij,ij->i", radial, part.normals) > 0)
    assert bore.sum() > 100 and (small & ~bore).sum() > 100
    assert not np.any(c.mask & bore)  # no 3 mm pin on a 5 mm bore's wall
    assert np.any(c.mask & small & ~bore)  # a flat tip rests on a convex round
    near = _segment_distance_all(part.centroids, _feature_edges(part)) < r
    assert not np.any(c.mask & near)
    assert c.share > 0.3


def _segment_distance_all(points, segs):
    return np.array([_segment_distance(p, segs).min() for p in points])


@pytest.mark.slow
@pytest.mark.parametrize("dims", [(100, 50, 30), (4572, 305, 2438), (355, 355, 3), (150, 100, 3)])
@pytest.mark.parametrize("mode", ["refined", "paper"])
def test_prismatic_parts_leave_the_plateau(dims, mode):
    box = trimesh.creation.box(dims)  # 12 triangles, in mm
    part = part_from_arrays(box.vertices, box.faces, units="mm")
    for kw in ({}, {"max_visits": 4000}):
        p = plan(part, mode=mode, pin_radius=0, **kw)
        assert p.form_closure and p.quality > 0, (dims, mode, kw)
    p = plan(part, mode=mode, **kw)  # with pins (thin plates take smaller ones)
    assert p.form_closure, (dims, mode, p.pins)


def test_too_large_pin_is_explained():
    box = trimesh.creation.box((100, 50, 30))
    part = part_from_arrays(box.vertices, box.faces, units="mm")
    from fixverify.errors import OptionError

    with pytest.raises(OptionError, match="smaller --pin-radius"):
        plan(part, pin_radius=40.0)


@pytest.mark.slow
def test_forbidden_regions_keep_contacts_out():
    part = _load(os.path.join(CORPUS, "block_bores.step"))
    top = {"normal": [0, 0, 1], "angle": 10}
    p = plan(part, kicks=5, forbid=[top])
    assert p.form_closure
    assert np.all((-p.normals) @ [0, 0, 1] < np.cos(np.radians(10)))
    face = part.face_ids[p.contacts[0].triangle]
    q = plan(part, kicks=5, forbid=[top, {"face": [int(face)]}])
    assert all(part.face_ids[c.triangle] != face for c in q.contacts)
    box = {"box": [[-40, -25, -15], [0, 25, 15]]}  # mm: the block's -x half
    r = plan(part, kicks=5, allow=[box])
    assert np.all(r.points[:, 0] * 1000 <= 0 + 1e-9)
    # pins fit the -x half's faces but not its bores: nothing pushes the block back along
    # +x. The first radius's search ends open, and then no smaller pin is searched for
    first, *rest = r.pins["radius_trials"]
    assert first["why"] == "no form closure" and len(rest) == 4
    assert all(t["quality"] is None and "leaves a motion free, a translation along (+1.000, "
               "+0.000, +0.000)" in t["why"] for t in rest), rest
    assert r.pins["layout"] == "face, a hole and profile stops"  # held on a bore instead
    from fixverify.errors import OptionError

    with pytest.raises(OptionError, match="forbid 0: give exactly one"):
        plan(part, forbid=[{"face": [1], "box": [[0, 0, 0], [1, 1, 1]]}])
    with pytest.raises(OptionError, match="CAD faces need a STEP part"):
        plan(_load(os.path.join(CORPUS, "tray.stl"), units="mm"), forbid=[{"face": [0]}])


@pytest.mark.slow
def test_region_flags_on_the_command_line(tmp_path, capsys):
    import json

    from fixverify.cli import main

    out = tmp_path / "p.json"
    assert main(["plan", os.path.join(CORPUS, "tray.step"), "-q", "--kicks", "2",
                 "--forbid-normal", "0,0,1,10", "--forbid-box=-50,-30,-8,50,30,-6",
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "pins      radius" in printed and "% of the surface" in printed
    d = json.loads(out.read_text())
    assert d["pins"]["pin_radius"] > 0 and 0 < d["pins"]["contactable_share"] < 1
    for c in d["contacts"]:
        assert c["normal"][2] > -np.cos(np.radians(10))  # inward normal: not pushing down
    assert main(["plan", os.path.join(CORPUS, "tray.step"), "--forbid-box", "1,2,3"]) == 2


def test_scalar_point_triangle_distance_matches_the_vectorised_one():
    # two implementations of Ericson's closest point (numba for the disc, numpy for the
    # Hausdorff measure): they must agree on points in every Voronoi region
    from fixverify.geometry.remesh import _closest_on_triangles
    from fixverify.planning.pins import _point_triangle_distance

    rng = np.random.default_rng(3)
    tri = rng.normal(size=(2000, 3, 3))
    p = rng.normal(size=(2000, 3)) * 2
    q = _closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
    vec = np.linalg.norm(p - q, axis=1)
    scalar = np.array([_point_triangle_distance(p[i], *tri[i]) for i in range(len(p))])
    np.testing.assert_allclose(scalar, vec, rtol=1e-9, atol=1e-12)


def test_body_test_on_its_grid_is_the_test_of_every_point():
    # the body test reads only the grid cells a cylinder's box meets; on a part with bores
    # and fillets, at pins from a tenth to twice the default, at 600 barycentres and at
    # 300 random points off the surface, it says what testing every point of the part says
    from fixverify.planning.pins import ApproachTest, _cylinders_empty, _frame, default_pin_radius

    part = _load(os.path.join(CORPUS, "block_bores.stl"), units="mm")
    verts, centroids, scale = _frame(part)
    test = ApproachTest(part)
    rng = np.random.default_rng(5)
    off = centroids[rng.integers(0, part.triangle_count, 300)] + rng.normal(size=(300, 3)) * 2.0
    direction = rng.normal(size=(300, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    at = rng.choice(part.triangle_count, 600, replace=False)
    for factor in (0.1, 1.0, 2.0):
        r = default_pin_radius(part) * factor / scale
        for c, o in ((centroids[at], -part.normals[at]), (off, direction)):
            c, o = np.ascontiguousarray(c), np.ascontiguousarray(o)
            grid = test.body_clear(r, c, o)
            pts = test._points
            every = _cylinders_empty(pts, np.tile(np.arange(len(pts)), len(c)),
                                     np.arange(1, len(c) + 1) * len(pts), c, o, 0.05 * r,
                                     PIN_LENGTH * r, r)
            np.testing.assert_array_equal(grid, every)
            assert 0 < grid.sum() < len(grid)


def test_disc_test_is_a_plain_breadth_first_search_with_exact_distances():
    # the disc test settles most triangles by their bounding spheres: on a cube's faces
    # and edges and on a bent sausage (convex and saddle-shaped), at three radii each, it
    # says what the plain search says (grow the patch over the dual graph through
    # triangles within r, exact distances; the disc fits when every normal in it is within
    # PIN_NORMAL_DEG, or within CONVEX_NORMAL_DEG with no corner above the contact's
    # triangle's own plane)
    import math

    from fixverify.planning.pins import (
        CONVEX_NORMAL_DEG,
        CONVEX_RISE,
        PIN_NORMAL_DEG,
        _disc_ok,
        _point_triangle_distance,
    )
    from fixverify.shapes import cube, sausage

    cos_tol = math.cos(math.radians(PIN_NORMAL_DEG))
    cos_convex = math.cos(math.radians(CONVEX_NORMAL_DEG))
    for name, shape in (("cube", cube(12)), ("sausage", sausage(n_theta=24, n_phi=24))):
        part = part_from_arrays(*shape, remesh="never")
        tri = np.ascontiguousarray(part.vertices[part.faces])
        nrm, nb = part.normals, part.neighbors.astype(np.int64)
        bound = np.linalg.norm(tri - part.centroids[:, None], axis=2).max(axis=1)
        edge = float(np.median(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)))
        said, convex_only = [], 0
        for r in (0.1 * edge, edge, 3 * edge):
            fast = _disc_ok(tri, np.ascontiguousarray(part.centroids), nrm,
                            np.arange(part.triangle_count), nrm, nb, r, cos_tol, cos_convex)
            plain = []
            for t in range(part.triangle_count):
                c, n = part.centroids[t], nrm[t]
                h = np.cross(tri[t, 1] - tri[t, 0], tri[t, 2] - tri[t, 0])
                h *= np.sign(h @ n) / np.linalg.norm(h)
                top = float(np.max(-(tri[t] - c) @ h)) + CONVEX_RISE * bound[t]
                seen, queue, flat, convex = {t}, [t], True, True
                while queue and (flat or convex):
                    u = queue.pop()
                    for s in nb[u]:
                        if s in seen:
                            continue
                        seen.add(int(s))
                        if _point_triangle_distance(c, *tri[s]) > r:
                            continue
                        flat = flat and nrm[s] @ n >= cos_tol
                        convex = convex and nrm[s] @ n >= cos_convex and bool(
                            np.all(-(tri[s] - c) @ h <= top))
                        if not (flat or convex):
                            break
                        queue.append(int(s))
                plain.append(flat or convex)
                convex_only += bool(convex and not flat)
            np.testing.assert_array_equal(fast, plain)
            said.append(fast.mean())
        assert said[0] == 1.0 >= said[1] >= said[2]  # a disc inside its triangle always fits
        if name == "cube":
            assert said[1] > said[2] > 0
        else:  # the convex branch decides; 3 edges of this coarse sausage turn past 20 deg
            assert convex_only > 100 and said[1] > said[2] == 0


def test_a_pin_fits_on_a_convex_curve_and_not_on_a_concave_one():
    # a tube: a flat tip on its outside touches at the contact (the surface falls away
    # from the tip's plane), on its bore at the disc's rim; the outside turns by
    # r / R = 8.6 deg within the disc, far past PIN_NORMAL_DEG, so only the convex rule
    # lets a pin on it. A radius whose disc turns past CONVEX_NORMAL_DEG fits nowhere.
    import trimesh

    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.05, height=0.2, sections=256)
    part = part_from_arrays(tube.vertices, tube.faces, remesh="never")
    radial = np.linalg.norm(part.centroids[:, :2], axis=1)
    side = np.abs(part.normals[:, 2]) < 1e-6
    outer, inner = side & (radial > 0.04), side & (radial < 0.04)
    middle = np.abs(part.centroids[:, 2]) < 0.05  # away from the end faces' edges
    c = contactable(part, 0.0075)
    assert np.all(c.disc[outer & middle]) and not np.any(c.disc[inner & middle])
    assert not np.any(contactable(part, 0.02).disc[outer & middle])  # 23 deg within its disc


def test_a_pin_fits_a_step_parts_round_face_as_it_fits_its_facets():
    # a STEP part's normals are its CAD surfaces' (the keyed shaft's cylinders: up to half
    # the 13 deg facet angle off the facets). The convex rule asks whether the mesh falls
    # away below the contact's facet; asked across the CAD normal, the facet's own far side
    # rose above the plane, and 34 % of the shaft took the disc test against 83 % on the
    # facets' normals (its STL twin: 83 %)
    import dataclasses

    part = load_part(os.path.join(CORPUS, "keyed_shaft.step"))
    tri = part.vertices[part.faces]
    facet = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    facet *= np.sign(np.einsum("ij,ij->i", facet, part.normals))[:, None] / np.linalg.norm(
        facet, axis=1, keepdims=True)
    tilt = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", facet, part.normals), -1, 1)))
    assert tilt.max() > 3.0  # the CAD normals are not the facets'
    r = default_pin_radius(part)
    cad = contactable(part, r).disc
    facets = contactable(dataclasses.replace(part, normals=facet), r).disc
    round_faces = np.array([part.cad_faces[k]["type"] == "cylinder" for k in part.face_ids])
    assert cad[round_faces].mean() > 0.8
    assert abs(cad.mean() - facets.mean()) < 0.01


def test_collision_surface_kernel_matches_the_dense_formulation():
    # the numba kernel leaves a point at the first facet that puts it outside; the dense
    # (points x facets) formulation takes the largest plane distance of every point, and a
    # point within tol of the boundary is on the surface where any facet within tol of it
    # faces along: same answer on points spread around the boundary (on it, just inside,
    # just outside, deep)
    from scipy.spatial import ConvexHull

    from fixverify.planning.pins import _mark_piece

    rng = np.random.default_rng(11)
    hull = ConvexHull(rng.normal(size=(60, 3)))
    eq = np.ascontiguousarray(hull.equations)
    tol, cos_tol = 1e-3, np.cos(np.radians(2.0))
    faces = rng.integers(0, len(eq), 3000)
    # points on facet planes (projected from random points), then moved along the normal
    base = rng.normal(size=(3000, 3)) * 0.3
    on_plane = base - (np.einsum("ij,ij->i", base, eq[faces, :3]) + eq[faces, 3])[:, None] * eq[faces, :3]
    shift = rng.choice([0.0, 0.5e-3, -0.5e-3, 2e-3, -2e-3, -0.5], size=3000)
    p = np.ascontiguousarray(on_plane + shift[:, None] * eq[faces, :3])
    tilt = rng.normal(size=(3000, 3)) * rng.choice([0.0, 0.01, 0.5], size=3000)[:, None]
    outward = eq[faces, :3] + tilt
    outward = np.ascontiguousarray(outward / np.linalg.norm(outward, axis=1, keepdims=True))
    on = np.zeros(3000, bool)
    buried = np.zeros(3000, bool)
    _mark_piece(p, outward, eq, tol, cos_tol, on, buried)

    sd = p @ eq[:, :3].T + eq[:, 3]
    j = np.argmax(sd, axis=1)
    dist = sd[np.arange(3000), j]
    facing = np.any((sd >= -tol) & (outward @ eq[:, :3].T >= cos_tol), axis=1)
    np.testing.assert_array_equal(on, (np.abs(dist) <= tol) & facing)
    np.testing.assert_array_equal(buried, dist < -tol)
    assert 100 < on.sum() < 2900 and buried.sum() > 100  # every branch is taken


def test_a_closure_at_rounding_level_is_not_a_pin_radius_worth_keeping(small_cube):
    from fixverify.planning.options import PlanOptions
    from fixverify.planning.search import PIN_Q_FLOOR, SearchProblem, _QualityFloor

    problem = SearchProblem.build(small_cube, PlanOptions.from_flat(kicks=2), 0.0)
    floor = _QualityFloor(problem, np.ones(small_cube.triangle_count, bool))
    real, why = floor.judge(0.05)  # above PIN_Q_SURE of the wrenches: no point search
    assert real and "largest contact wrench" in why and floor.point_quality is None
    real, why = floor.judge(7e-7)  # the hat-section STL's Q
    assert not real and "rounding level" in why
    assert floor.point_quality > 0.1  # the cube's seven points
    assert floor.judge(2 * PIN_Q_FLOOR * floor.point_quality)[0]


@pytest.mark.slow
def test_the_plate_keeps_its_pin_radius_and_says_why():
    # seven pins on the 3 mm plate: Q 0.0011, below PIN_Q_SURE, so the point-contact Q
    # (0.0153) is asked, and 7 % of it is a real fixture (it PASSes in MuJoCo)
    p = plan(os.path.join(CORPUS, "plate_holes.step"), kicks=5)
    *before, kept = p.pins["radius_trials"]
    # the default pin fits only the two big faces: an in-plane slide is free, no search
    assert len(before) == 1 and "admits a free motion, a translation" in before[0]["why"]
    assert kept["kept"] and "% of the point-contact Q" in kept["why"]
    assert 0 < p.quality < PIN_Q_SURE and p.pins["point_quality"] > p.quality
    assert p.pins["pin_radius"] == kept["radius"] and not p.pins["needs_smaller_pin"]


@pytest.mark.slow
def test_sheet_metal_takes_thin_pins_on_its_edges_and_the_default_on_its_faces():
    # a bent 0.06 in sheet, 19 in long: its 1.5 mm edges, the only faces that stop a slide
    # along the bend lines, take no pin of the default radius (7.5 mm) nor of 1/8 of it
    part = _load(os.path.join(CORPUS, "sheet_bracket_inch.step"))
    p = plan(part, kicks=10)
    assert p.form_closure and p.pins["mixed"]
    assert [t["why"] for t in p.pins["radius_trials"][:-1]] == ["no form closure"] * 4 or all(
        "free motion" in t["why"] or t["why"] == "no form closure"
        for t in p.pins["radius_trials"][:-1])
    assert p.pins["radius_trials"][-1]["radius"] == "mixed" and p.pins["radius_trials"][-1]["kept"]
    radii = p.pin_radii
    thickness = 0.06 * 0.0254
    assert radii.min() < thickness / 2
    # thin pins where the sheet needs them only: a contact where the default pin fits has it
    default = p.pins["radii_tried"][0]
    takes = contactable(part, default).mask[[c.triangle for c in p.contacts]]
    np.testing.assert_allclose(radii[takes], default)
    assert np.all(radii[~takes] < default)
    assert_buildable(part, p)


@pytest.mark.slow
def test_a_part_whose_pinnable_faces_all_turn_about_an_axis_fails_fast_and_says_why():
    # a flange: hub, bore and six bolt holes; no pin fits in a hole, and every face a pin
    # can touch is a plane or a cylinder about the axis: nothing resists the spin
    part = _load(os.path.join(CORPUS, "flange.step"))
    with pytest.warns(UserWarning, match="no fixture of pins on its faces can hold this part"):
        p = plan(part, layout="faces")
    assert not p.form_closure and p.search.kicks == 0
    assert all("admits a free motion" in t["why"] for t in p.pins["radius_trials"])
    assert re.search(r"spin about an axis along \([+-]0\.000, [+-]0\.000, [+-]1\.000\)",
                     p.pins["free_motion"]) or "translation" in p.pins["free_motion"]
    assert not p.pins["needs_smaller_pin"]


@pytest.mark.slow
@pytest.mark.parametrize("name", corpus_parts())
def test_no_plan_fails_its_own_buildable_tests(name):
    # the planner and the verifier's buildable check ask the same questions of the same
    # surface (the part's own: disc, body, reach), so no plan's pin is refused by it; the
    # pins' tips meet the part's own surface in MuJoCo too (fixverify.sim.patches)
    from fixverify.planning.files import plan_hole_pins
    from fixverify.planning.pins import pin_faults

    unit = None if name.endswith(".step") else ("in" if "_inch" in name else "mm")
    part = _load(os.path.join(CORPUS, name), units=unit)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = plan(part, max_visits=600, kicks=1)
    faults = pin_faults(part, p.points, p.normals, [c.triangle for c in p.contacts], p.pin_radii,
                        hole_of=plan_hole_pins(p, part))
    assert faults == [None] * len(p.contacts), faults


def test_the_disc_test_reused_across_radii_is_the_full_test():
    # the planner tries radii in turn (the fallback halves, mixed pins ask several): a disc
    # fits where a larger one fitted and not where a smaller one did not, so only the
    # others are tested; the answer must be the full test's, triangle for triangle
    part = _load(os.path.join(CORPUS, "sheet_bracket_inch.step"))
    r = 0.015 * part.size
    full = {k: contactable(part, r / k) for k in (1, 2, 4)}
    assert full[1].disc.sum() < full[2].disc.sum() < full[4].disc.sum()  # not all alike
    mid = contactable(part, r / 2, disc_known=(full[1].disc, ~full[4].disc))
    np.testing.assert_array_equal(mid.disc, full[2].disc)
    np.testing.assert_array_equal(mid.mask, full[2].mask)
    assert not np.any(full[1].disc & ~full[2].disc) and not np.any(full[2].disc & ~full[4].disc)


def test_a_surface_no_contact_pushes_down_on_is_named_and_the_search_stops(small_cube):
    # the cube's top forbidden: every pin on the rest pushes up or sideways, so the cube
    # lifts off them all. The first search ends open; each smaller radius's surface is then
    # shown free by one linear program, not searched
    with pytest.warns(UserWarning, match="no fixture of pins on its faces can hold this part"):
        p = plan(small_cube, kicks=5, forbid=[{"normal": [0, 0, 1], "angle": 10}])
    assert not p.form_closure
    first, *rest = p.pins["radius_trials"]
    assert first["why"] == "no form closure" and rest
    lift = "leaves a motion free, a translation along (+0.000, +0.000, +1.000)"
    assert all(t["quality"] is None and lift in t["why"] for t in rest)
    assert lift in p.pins["free_motion"] and not p.pins["needs_smaller_pin"]
    # one radius given: its one search ends open, and the same program names the motion
    with pytest.warns(UserWarning, match="hold this part: with pins of radius 0.02 m, the surface a pin can touch leaves"):
        one = plan(small_cube, kicks=5, pin_radius=0.02, forbid=[{"normal": [0, 0, 1], "angle": 10}])
    assert [t["why"] for t in one.pins["radius_trials"]] == ["no form closure"]
    assert lift in one.pins["free_motion"]
    # the program finds no such motion on the whole cube, nor on the cube but its top
    # face's contacts within 0.4 of an edge (the top's middle pushes down on its own)
    import time

    from fixverify.planning.options import PlanOptions
    from fixverify.planning.search import SearchProblem, _free_motion

    problem = SearchProblem.build(small_cube, PlanOptions(), time.perf_counter())
    every = np.ones(small_cube.triangle_count, bool)
    assert _free_motion(problem, every, one_way=True) is None
    c = small_cube.centroids
    rim = (c[:, 2] > 0.499) & (np.abs(c[:, :2]).max(axis=1) > 0.1)
    assert _free_motion(problem, every & ~rim, one_way=True) is None
    assert lift in _free_motion(problem, every & ~(c[:, 2] > 0.499), one_way=True)


@pytest.mark.slow
def test_a_radius_whose_refinement_ends_open_still_takes_its_kicks():
    # keyed_shaft.step's refinement (seed 0) ends without form closure at its default pin
    # (its kicks do not close that either) and at half of it; a search that stopped there
    # fell through every radius to mixed pins of 0.24-1.91 mm (Q 0.0135). With its kicks,
    # half the default pin closes it (Q 0.0190)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = plan(os.path.join(CORPUS, "keyed_shaft.step"))
    kept = [t for t in p.pins["radius_trials"] if t.get("kept")]
    assert len(kept) == 1 and kept[0]["radius"] != "mixed"
    assert len(set(np.round(p.pin_radii, 12))) == 1 and p.form_closure and p.quality > 0.0135
