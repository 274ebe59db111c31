"""Exact convex pieces of prismatic parts (fixverify.geometry.prisms)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from fixverify.geometry import prisms
from fixverify.geometry.mesh import load_part, mass_properties, part_from_arrays
from fixverify.geometry.prisms import prism_axis, prism_pieces
from fixverify.planning.pins import on_collision_surface

from ..conftest import ROOT, SCENES, corpus_parts

CORPUS = os.path.join(ROOT, "tests", "data", "corpus")
#: prismatic parts of the corpus, as CAD systems export them: holes, bosses, pockets, a
#: closed inner void, counterbores, inch and mm, STEP and STL, along a skew axis
PRISMATIC = ("flange.stl", "housing.step", "sealed_tube.stl", "thin_key_inch.step",
             "engraved.stl", "tray.stl", "ring_bracket.stl", "link_tilted.stl")


def _surface(name: str):
    """The part and the surface its pieces are made of: the planner's, in the file's
    numbers."""
    part = load_part(os.path.join(CORPUS, name))
    v = part.vertices if part.unit_vertices is None else part.unit_vertices
    return part, v, part.faces


def _inside_counts(pieces, points: np.ndarray, tol: float) -> np.ndarray:
    """How many pieces hold each point more than ``tol`` inside."""
    counts = np.zeros(len(points), dtype=np.int64)
    for pv, _ in pieces:
        eq = ConvexHull(pv).equations
        counts += np.all(points @ eq[:, :3].T + eq[:, 3] < -tol, axis=1)
    return counts


def _in_part(v, f, points):
    import igl

    return np.abs(igl.winding_number(np.ascontiguousarray(v, dtype=np.float64),
                                     np.ascontiguousarray(f, dtype=np.int64), points)) > 0.5


@pytest.mark.parametrize("name", PRISMATIC)
def test_pieces_are_convex_and_tile_the_part(name):
    _, v, f = _surface(name)
    pieces = prism_pieces(v, f)
    assert pieces is not None, f"{name} is prismatic"
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    total = 0.0
    for pv, pf in pieces:
        own = mass_properties(pv, pf)[0]
        assert own > 0  # wound outward
        # convex: the piece is its own hull, within the merge's slack (a corner may be
        # PRISM_STRAIGHT_RTOL L reflex: so much times the piece's area)
        hull = ConvexHull(pv)
        slack = prisms.PRISM_STRAIGHT_RTOL * size * hull.area
        assert abs(hull.volume - own) <= 1e-9 * abs(own) + slack
        total += own
    # to rounding: a float32 STL on a skew axis stands ~1e-7 L off its prisms
    assert total == pytest.approx(mass_properties(v, f)[0], rel=1e-7)
    # every point of the part in exactly one piece, every point outside in none (points
    # within 1e-4 of the size of a piece's boundary are not judged)
    rng = np.random.default_rng(7)
    lo, hi = v.min(axis=0), v.max(axis=0)
    pts = rng.uniform(lo, hi, size=(3000, 3))
    counts = _inside_counts(pieces, pts, 1e-4 * size)
    loose = _inside_counts(pieces, pts, -1e-4 * size)  # within 1e-4 L of a piece
    inside = _in_part(v, f, pts)
    assert np.all(counts <= 1), "two pieces overlap"
    assert np.all(loose[inside] >= 1), "a point of the part is in no piece"
    assert np.all(counts[~inside] == 0), "a piece holds a point outside the part"


#: the corpus's STL files that are prismatic (every other one is not: fillets, chamfers,
#: countersinks, a spline side, bends, a turned shaft, holes across two axes)
PRISMATIC_STL = {"block_inch.stl", "bracket_boss.stl", "flange.stl", "flange_inch.stl",
                 "hat_bracket.stl", "housing.stl", "link_tilted.stl", "plate_holes.stl",
                 "ring_bracket.stl", "sealed_tube.stl", "thin_key_inch.stl", "tray.stl",
                 "engraved.stl"}


@pytest.mark.parametrize("name", corpus_parts(".stl"))
def test_the_pieces_reproduce_every_triangle_of_the_surface(name):
    # where CoACD's pieces reproduce 0.5-0.8 of a part's surface, a pin can sit anywhere
    # (STL: a STEP part's normals are its CAD faces', up to the tessellation's 2.5 deg off
    # the facets, on either collision model)
    from fixverify.geometry.decompose import _prisms_of

    part = load_part(os.path.join(CORPUS, name), units="in" if "_inch" in name else "mm")
    pieces = _prisms_of(part)  # in metres
    assert (pieces is not None) == (name in PRISMATIC_STL)
    if pieces is None:
        return
    on = on_collision_surface(part, pieces)
    assert on.all(), f"{np.count_nonzero(~on)} of {len(on)} triangles off the pieces"


def test_a_part_drawn_on_a_tilted_plane_is_prismatic_along_its_normal():
    # link_tilted was modelled on XY turned by make_corpus.LINK_TILT: no coordinate axis
    _, v, f = _surface("link_tilted.step")
    axis = prism_axis(v, f)
    assert axis is not None and np.max(np.abs(axis)) < 0.95
    # the work plane's normal: its counterbores' caps and its faces all across or along it
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    c = np.abs(n @ axis)
    assert np.all((c > 1 - 1e-6) | (c < 1e-4))


def test_any_axis_and_any_frame():
    """The axis is found wherever the part lies: turned and moved, the same pieces."""
    _, v, f = _surface("flange.stl")
    base = prism_pieces(v, f)
    rot = Rotation.from_euler("xyz", [0.3, -1.1, 2.0])
    turned = rot.apply(v) + [0.4, -2.0, 7.0]
    axis = prism_axis(turned, f)
    assert axis is not None
    assert abs(abs(axis @ rot.apply([0.0, 0.0, 1.0])) - 1.0) < 1e-9
    pieces = prism_pieces(turned, f)  # the triangulation of a section depends on its frame
    assert pieces is not None and abs(len(pieces) - len(base)) <= 0.1 * len(base)
    assert sum(mass_properties(pv, pf)[0] for pv, pf in pieces) == pytest.approx(
        mass_properties(v, f)[0], rel=1e-9)


@pytest.mark.parametrize("name", ("cam_spline.stl", "angle_plate_inch.stl", "shaft.stl"))
def test_parts_that_are_not_prismatic_are_left_to_coacd(name):
    # a spline profile tessellated with slanted walls, fillets, a turned shaft
    _, v, f = _surface(name)
    assert prism_pieces(v, f) is None


def test_a_wall_off_the_axis_is_not_prismatic():
    """One corner moved across the axis by 1e-4 of the size tilts its walls: no exact
    pieces of a surface they would not reproduce."""
    _, v, f = _surface("tray.stl")
    assert prism_pieces(v, f) is not None
    moved = v.copy()
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    axis = prism_axis(v, f)
    across = np.cross(axis, [0.3, 0.5, 0.7])
    moved[0] += 1e-4 * size * across / np.linalg.norm(across)
    assert prism_pieces(moved, f) is None


def test_pieces_that_miss_the_volume_are_refused(monkeypatch):
    # the pieces' own check: a lost polygon leaves volume out, and CoACD is asked instead
    _, v, f = _surface("housing.step")
    real = prisms._convex_polygons

    def lose_one(*args):
        return real(*args)[1:]

    monkeypatch.setattr(prisms, "_convex_polygons", lose_one)
    assert prism_pieces(v, f) is None


def test_decompose_part_takes_prisms_without_coacd(tmp_path, monkeypatch):
    from fixverify.geometry import decompose

    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    heard = []
    part = load_part(os.path.join(SCENES, "bracket.stl"))
    pieces, info = decompose.decompose_part(part, announce=lambda: heard.append(1))
    assert info["method"] == "prisms" and not heard and info["pieces"] == len(pieces)
    assert not os.listdir(tmp_path)  # nothing cached: they take milliseconds
    _, info = decompose.decompose_part(part, decompose.CoacdOptions(prisms=False),
                                       announce=lambda: heard.append(2))
    assert info["method"] == "coacd" and heard == [2]


def _voxel_surface(filled: np.ndarray):
    """The closed outward surface of a set of unit voxels (no two touching only along an
    edge): a square for each face between a filled and an empty cell."""
    corners, faces = {}, []

    def vid(p):
        return corners.setdefault(tuple(p), len(corners))

    padded = np.pad(filled, 1)
    for c in np.argwhere(filled):
        for axis in range(3):
            for sign in (-1, 1):
                n = np.zeros(3, dtype=int)
                n[axis] = sign
                if padded[tuple(c + 1 + n)]:
                    continue
                u, w = np.eye(3, dtype=int)[[(axis + 1) % 3, (axis + 2) % 3]]
                base = c + (n > 0).astype(int) * n
                quad = [vid(base), vid(base + u), vid(base + u + w), vid(base + w)]
                if sign < 0:
                    quad = quad[::-1]
                faces += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]]
    v = np.array(sorted(corners, key=corners.get), dtype=float)
    return v, np.array(faces)


def test_a_stepped_part_with_an_arch_is_tiled():
    """Built by hand: a plate, two pillars and a bridge (an arch, open along one axis and
    stepped along the others), whichever axis the pieces are cut along."""
    grid = np.zeros((4, 4, 4), dtype=bool)
    grid[:, :, 0] = True
    grid[[0, 3], 1:3, 1:3] = True
    grid[:, 1:3, 3] = True
    v, f = _voxel_surface(grid)
    part = part_from_arrays(v, f, remesh="never")  # the intake finds it closed and outward
    pieces = prism_pieces(part.vertices, part.faces)
    assert pieces is not None
    assert sum(mass_properties(pv, pf)[0] for pv, pf in pieces) == pytest.approx(
        float(grid.sum()), rel=1e-12)
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 4.0, size=(4000, 3))
    pts = pts[np.all(np.abs(pts - np.round(pts)) > 1e-3, axis=1)]  # off the cells' faces
    counts = _inside_counts(pieces, pts, 0.0)
    assert np.array_equal(counts, grid[tuple(np.floor(pts).astype(int).T)].astype(int))


def test_too_many_prisms_are_left_to_coacd(tmp_path, monkeypatch):
    # MuJoCo pays for every piece in every scene: past PRISM_MAX_PIECES, CoACD's fewer
    from fixverify.geometry import decompose

    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    monkeypatch.setattr(decompose, "PRISM_MAX_PIECES", 1)
    part = load_part(os.path.join(SCENES, "bracket.stl"))  # two prisms
    _, info = decompose.decompose_part(part)
    assert info["method"] == "coacd"


def test_a_fine_export_with_staggered_fillet_strips_is_tiled():
    """A fine CAD export (bracket_boss at a 2 um chord, float32 as an STL stores it)
    tessellates its round walls in strips whose corners above and below do not line up:
    no wall edge stands upright there, and a section made only of upright edges cut the
    round off. The section is the walls' own, so the pieces still tile the surface."""
    from ..conftest import fine_tessellation

    v, f = fine_tessellation("bracket_boss", 2e-3, 0.01)
    v = v.astype(np.float32).astype(np.float64)
    part = part_from_arrays(v, f, units="mm", remesh="never")
    pieces = prism_pieces(part.vertices, part.faces)
    assert pieces is not None and len(pieces) > 1000  # more than decompose_part takes
    total = sum(mass_properties(pv, pf)[0] for pv, pf in pieces)
    assert total == pytest.approx(mass_properties(part.vertices, part.faces)[0], rel=1e-6)
    size = part.size
    rng = np.random.default_rng(5)
    pts = rng.uniform(part.vertices.min(axis=0), part.vertices.max(axis=0), size=(1500, 3))
    inside = _in_part(part.vertices, part.faces, pts)
    assert np.all(_inside_counts(pieces, pts, 1e-4 * size) <= 1)
    assert np.all(_inside_counts(pieces, pts, -1e-4 * size)[inside] >= 1)
    assert np.all(_inside_counts(pieces, pts, 1e-4 * size)[~inside] == 0)


# --------------------------------------------------------------------------------------
# Lofted slabs: layered parts (drafts, chamfers, fillets along the axis, holes across it)
# --------------------------------------------------------------------------------------

#: layered corpus parts as CAD systems export them: a drafted casting with filleted edges,
#: a bracket with gussets and holes across two axes, a gear, a spline cam, a keyed shaft,
#: bent sheet metal in inches, a moulded cover (drafted, shelled, bosses and a rib), a
#: forged rod (drafted both ways from its parting line: some of its slabs are halved six times)
LAYERED = ("cast_housing.stl", "gusset_bracket.stl", "spur_gear.stl", "cam_spline.stl", "moulded_cover.stl",
           "keyed_shaft.stl", "sheet_bracket_inch.stl", "angle_plate_inch.step",
           "forged_rod.step")


def _original(name: str):
    """The part and the surface its lofts are made of: before remeshing, in the file's
    numbers."""
    units = {} if name.endswith(".step") else {"units": "in" if "_inch" in name else "mm"}
    part = load_part(os.path.join(CORPUS, name), **units)
    return part, part.unit_original_vertices, part.original_faces


@pytest.mark.parametrize("name", LAYERED)
def test_lofted_slabs_hold_the_part_and_nothing_outside_it(name):
    part, v, f = _original(name)
    assert prism_pieces(v, f) is None  # not prismatic: each has walls that slope
    pieces = prisms.loft_pieces(v, f)
    assert pieces is not None
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    rng = np.random.default_rng(7)
    pts = rng.uniform(v.min(axis=0), v.max(axis=0), size=(4000, 3))
    inside = _in_part(v, f, pts)
    # the hulls (what MuJoCo collides) bulge into each other inside the part, never out
    assert np.all(_inside_counts(pieces, pts, 1e-4 * size)[~inside] == 0), "a piece leaves the part"
    assert np.all(_inside_counts(pieces, pts, -1e-4 * size)[inside] >= 1), "a point of the part is in no piece"
    # the planner's triangles lie on the pieces' walls, facing the way the surface does
    scaled = [(pv * part.scale, pf) for pv, pf in pieces]
    if name.endswith(".stl"):  # a STEP part's normals are its CAD faces' (see above)
        assert on_collision_surface(part, scaled).all()


def test_a_drafted_block_with_a_hole_is_lofted_exactly():
    """A frustum (every side drafted 5 deg) with an upright square hole: one slab, whose
    four lofts hold the frustum's volume less the hole's to rounding (Simpson's rule)."""
    lo, hi, d, hole = 10.0, 10.0 - 2 * 10.0 * np.tan(np.radians(5.0)), 10.0, 2.0
    def ring(s, z):
        return [(-s / 2, -s / 2, z), (s / 2, -s / 2, z), (s / 2, s / 2, z), (-s / 2, s / 2, z)]
    v = np.array(ring(lo, 0.0) + ring(hi, d) + ring(hole, 0.0) + ring(hole, d))
    f = []
    for a, b in ((0, 4), (8, 12)):  # the outer walls, then the hole's (wound inward)
        for i in range(4):
            j = (i + 1) % 4
            quad = [a + i, a + j, b + j, b + i]
            f += [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]] if a == 0 else [
                [quad[0], quad[2], quad[1]], [quad[0], quad[3], quad[2]]]
    for i in range(4):  # the bottom and the top, each a ring round the hole
        j = (i + 1) % 4
        f += [[i, 8 + j, j], [i, 8 + i, 8 + j], [4 + i, 4 + j, 12 + j], [4 + i, 12 + j, 12 + i]]
    v, f = np.array(v), np.array(f)
    frustum = d / 3.0 * (lo * lo + hi * hi + lo * hi) - hole * hole * d
    assert mass_properties(v, f)[0] == pytest.approx(frustum, rel=1e-12)  # a closed surface
    assert prism_pieces(v, f) is None
    pieces = prisms.loft_pieces(v, f)
    assert pieces is not None and len(pieces) >= 4  # a convex piece holds one side of the hole
    # each loft's own walls, its volume: they tile the solid
    assert sum(mass_properties(pv, pf)[0] for pv, pf in pieces) == pytest.approx(frustum, rel=1e-9)


def test_lofts_on_one_line_are_one_piece():
    """_stacked joins a loft to the one below where the corners run on, and only there."""
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    def shrink(t):
        return sq * (1.0 - 0.1 * t)  # a drafted column: every corner on one line
    lofts = [(shrink(0), shrink(1), 0.0, 1.0), (shrink(1)[[2, 3, 0, 1]], shrink(3)[[2, 3, 0, 1]], 1.0, 3.0)]
    (low, high, z0, z1), = prisms._stacked(lofts, 1e-9)
    assert (z0, z1) == (0.0, 3.0) and np.allclose(low, shrink(0)) and np.allclose(high, shrink(3))
    # a kink at the level between (a fillet's ring): two pieces
    kinked = [(shrink(0), shrink(1), 0.0, 1.0), (shrink(1), shrink(1) * 0.5, 1.0, 2.0)]
    assert len(prisms._stacked(kinked, 1e-9)) == 2


def test_decompose_part_takes_lofts_without_coacd(tmp_path, monkeypatch):
    from fixverify.geometry import decompose

    monkeypatch.setenv("FIXVERIFY_CACHE", str(tmp_path))
    heard = []
    part = load_part(os.path.join(CORPUS, "gusset_bracket.stl"), units="mm")
    pieces, info = decompose.decompose_part(part, announce=lambda: heard.append(1))
    assert info["method"] == "lofts" and not heard and info["pieces"] == len(pieces)
    assert decompose.pieces_said(info) == f"{len(pieces)} exact lofted slabs"
    assert not os.listdir(tmp_path)
    # too many: CoACD's fewer (its run stood in for: it takes 12 s on this part)
    monkeypatch.setattr(decompose, "LOFT_MAX_PIECES", 1)
    monkeypatch.setattr(decompose, "decompose", lambda *a, **k: ([], {"pieces": 0}))
    again = load_part(os.path.join(CORPUS, "gusset_bracket.stl"), units="mm")
    assert decompose.decompose_part(again)[1]["method"] == "coacd"
