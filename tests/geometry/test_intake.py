"""Real parts in: the CAD corpus (STEP and STL from build123d), jittered and dense exports,
bounded remeshing that keeps the shape, unit-free results, STEP faces and units."""

from __future__ import annotations

import functools
import os
import warnings

import numpy as np
import pytest
import trimesh

from fixverify import load_part, plan
from fixverify.errors import MeshError
from fixverify.geometry.mesh import UNITS, part_from_arrays
from fixverify.geometry.remesh import (
    MAX_TRIANGLES,
    MIN_TRIANGLES,
    areas_of,
    closest_points,
    hausdorff,
    inverted_faces,
    prepare_surface,
)
from fixverify.shapes import cube, stl_bytes

from ..conftest import CORPUS, FINE_GROUP, corpus_parts, fine_tessellation

STL = [os.path.join(CORPUS, f) for f in corpus_parts(".stl")]
STEP = [os.path.join(CORPUS, f) for f in corpus_parts(".step")]


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the size warning for STL read in metres
        return load_part(path, **kw)


def _unit(path):
    return "in" if "_inch" in path else "mm"


@pytest.mark.parametrize("path", STL + STEP, ids=os.path.basename)
def test_every_corpus_part_loads_bounded_and_near_equal_area(path):
    part = _load(path, units=_unit(path) if path.endswith(".stl") else None)
    assert MIN_TRIANGLES <= part.triangle_count <= MAX_TRIANGLES
    assert part.areas.max() / np.median(part.areas) <= 4.0
    m = trimesh.Trimesh(part.vertices, part.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    # its size: the diagonal of its box along its datum axes (the world's box but for the
    # link modelled on a tilted work plane, whose own box is 1.14 times smaller)
    np.testing.assert_allclose(part.size, np.linalg.norm(np.ptp(part.vertices @ part.datum_axes, axis=0)))
    if np.array_equal(part.datum_axes, np.eye(3)):
        assert part.size == float(np.linalg.norm(np.ptp(part.vertices, axis=0)))
    else:
        assert part.size < np.linalg.norm(np.ptp(part.vertices, axis=0))


def _triangle_distance_bound(p, tri):
    """(n,) an upper bound of the distance from p (n, 3) to triangles tri (n, 3, 3), well
    conditioned on needles: to the plane where the projection is inside, else to the
    nearest edge."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=1)
    n = n / area2[:, None]
    plane = np.abs(np.einsum("ij,ij->i", p - a, n))
    q = p - np.einsum("ij,ij->i", p - a, n)[:, None] * n
    inside = np.ones(len(p), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= -1e-12 * area2
    edges = np.min([_segment_distances(p, u, v) for u, v in ((a, b), (b, c), (c, a))], axis=0)
    return np.where(inside, plane, edges)


def _segment_distances(p, a, b):
    """(n,) distance from each point p (n, 3) to its segment a-b (n, 3) each."""
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + ab * t[:, None]), axis=1)


@pytest.mark.parametrize("path", STL, ids=os.path.basename)
def test_remeshing_keeps_the_surface_and_flat_faces_exactly(path):
    m = trimesh.load(path, force="mesh")  # trimesh's merge: the exporter's shared vertices
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    r = prepare_surface(v, f, labels=np.arange(len(f)))
    size = np.linalg.norm(np.ptp(v, axis=0))
    assert hausdorff(r.vertices, r.faces, v, f, max_points=4000) <= 1e-4 * size
    # exactly: every new vertex lies in its parent triangle, and the children of each
    # parent cover its area, so the surface did not move at all
    parent = v[f][r.labels]
    for corner in range(3):
        from fixverify.geometry.remesh import _closest_on_triangles

        p = r.vertices[r.faces[:, corner]]
        q = _closest_on_triangles(p, parent[:, 0], parent[:, 1], parent[:, 2])
        # the closest point on a needle (a bent sheet's bend: 10 x 0.0013 in) loses digits:
        # a point inside it (signed sub-areas) is as far as its plane, one outside as its
        # nearest edge; each is an upper bound of the exact distance, as the routine's is
        d = np.minimum(np.linalg.norm(p - q, axis=1), _triangle_distance_bound(p, parent))
        assert d.max() <= 1e-10 * size  # rounding of slivers
    covered = np.bincount(r.labels, weights=areas_of(r.vertices, r.faces), minlength=len(f))
    np.testing.assert_allclose(covered, areas_of(v, f), rtol=1e-9)
    # every new triangle lies on its parent's plane: normals unchanged to 1e-9
    def normals(vv, ff):
        c = np.cross(vv[ff][:, 1] - vv[ff][:, 0], vv[ff][:, 2] - vv[ff][:, 0])
        return c / np.linalg.norm(c, axis=1, keepdims=True)
    np.testing.assert_allclose(normals(r.vertices, r.faces), normals(v, f)[r.labels], atol=1e-9)


@pytest.mark.parametrize("path", STL + STEP, ids=os.path.basename)
def test_planning_inputs_identical_in_every_unit(path):
    # the plan is a deterministic function of these arrays and the options: equal arrays,
    # equal plans (test_plans_identical_across_units checks whole plans on two parts)
    parts = [_load(path, units=u) for u in UNITS]
    ref = parts[0]
    for p in parts[1:]:
        assert p.triangle_count == ref.triangle_count
        np.testing.assert_array_equal(p.faces, ref.faces)
        np.testing.assert_array_equal(p.neighbors, ref.neighbors)
        np.testing.assert_array_equal(p.unit_centroids, ref.unit_centroids)
        np.testing.assert_array_equal(p.normals, ref.normals)
        np.testing.assert_array_equal(p.unit_center, ref.unit_center)
        assert p.unit_rho == ref.unit_rho
        np.testing.assert_allclose(p.vertices / p.scale, ref.vertices / ref.scale, rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bracket_boss.stl", "ring_bracket.step"])
def test_plans_identical_across_units(name):
    plans = [plan(_load(os.path.join(CORPUS, name), units=u), kicks=2) for u in UNITS]
    for p in plans[1:]:
        assert [c.triangle for c in p.contacts] == [c.triangle for c in plans[0].contacts]
        np.testing.assert_allclose(p.quality, plans[0].quality, rtol=1e-9, atol=0)
        np.testing.assert_allclose(p.quality_capped, plans[0].quality_capped, rtol=1e-9)


def test_float32_jittered_duplicates_load_like_the_clean_export(tmp_path):
    m = trimesh.load(os.path.join(CORPUS, "block_bores.stl"), force="mesh")
    tri = m.vertices[m.faces].astype(np.float32)  # each triangle writes its own copies
    rng = np.random.default_rng(0)
    bump = rng.integers(0, 2, size=tri.shape).astype(bool)  # +1 ulp on half the copies
    jittered = np.where(bump, np.nextafter(tri, np.float32(np.inf)), tri)
    assert np.any(jittered != tri)
    v = jittered.reshape(-1, 3).astype(np.float64)
    f = np.arange(len(v)).reshape(-1, 3)
    path = tmp_path / "jitter.stl"
    path.write_bytes(stl_bytes(v, f))
    clean = _load(os.path.join(CORPUS, "block_bores.stl"), units="mm", remesh="never")
    part = _load(str(path), units="mm", remesh="never")
    assert part.triangle_count == clean.triangle_count == len(m.faces)
    assert any("merged" in s for s in part.source["preprocess"])
    assert MIN_TRIANGLES <= _load(str(path), units="mm").triangle_count <= MAX_TRIANGLES


#: the two tests of the dense block run on one worker, which bisects it once (3.6 s)
DENSE_GROUP = pytest.mark.xdist_group("dense_block")


@functools.cache
def _dense_block():
    """The machined block's CAD export bisected to ~318k triangles: an over-fine export
    with exactly flat faces (the arrays are shared: do not write to them)."""
    from fixverify.geometry.remesh import bisect_to_area

    m = trimesh.load(os.path.join(CORPUS, "block_bores.stl"), force="mesh")
    v, f, _ = bisect_to_area(m.vertices, m.faces, m.area / 200_000)
    assert len(f) > 300_000
    v.flags.writeable = f.flags.writeable = False
    return m, v, f


def _normals(v, f):
    c = np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0])
    return c / np.linalg.norm(c, axis=1, keepdims=True)


def _decimated_well(r, v, f, size):
    assert MIN_TRIANGLES <= len(r.faces) <= MAX_TRIANGLES
    a = areas_of(r.vertices, r.faces)
    assert a.max() / np.median(a) <= 4.0
    assert any("decimated" in s for s in r.steps)
    m = trimesh.Trimesh(r.vertices, r.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent
    assert len(inverted_faces(r.vertices, r.faces)) == 0  # no folded flap left
    # exact distances, every vertex, edge midpoint and centroid of both surfaces
    return hausdorff(r.vertices, r.faces, v, f, max_points=None) / size


@pytest.mark.slow
@DENSE_GROUP
def test_dense_scan_like_mesh_is_decimated_into_bounds_and_onto_the_scan():
    # a 300k-triangle scan of the machined block: vertices of the dense export moved along
    # their normals by seeded noise of 2e-5 of the size (at most 9.5e-5 of it)
    m, v, f = _dense_block()
    size = np.linalg.norm(np.ptp(v, axis=0))
    normals = trimesh.Trimesh(v, f, process=False).vertex_normals
    v = v + normals * np.random.default_rng(0).normal(scale=2e-5 * size, size=(len(v), 1))
    r = prepare_surface(v, f)
    # measured 8.8e-5, and 1.1e-4 on the same scan bisected with ties broken by the face's
    # order rather than by rounding (remesh.EDGE_TIE_RTOL): within its noise (9.5e-5 at
    # most) and well below fast-simplification's 1.7e-4
    assert _decimated_well(r, v, f, size) <= 1.25e-4
    # and near the part that was scanned
    assert hausdorff(r.vertices, r.faces, m.vertices, m.faces, max_points=None) <= 1e-4 * size


@pytest.mark.slow
@DENSE_GROUP
def test_dense_export_is_decimated_with_its_flat_faces_flat():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, v, f = _dense_block()
    size = np.linalg.norm(np.ptp(v, axis=0))
    r = prepare_surface(v, f)
    assert _decimated_well(r, v, f, size) <= 1e-5  # measured 1.1e-7
    # the block's flat faces (planar patches of more than 1 % of the area) ...
    n = _normals(v, f)
    adj = trimesh.Trimesh(v, f, process=False).face_adjacency
    same = np.linalg.norm(n[adj[:, 0]] - n[adj[:, 1]], axis=1) < 1e-12
    _, patch = connected_components(coo_matrix(
        (np.ones(same.sum()), (adj[same, 0], adj[same, 1])), shape=(len(f), len(f))))
    area = areas_of(v, f)
    flat = np.bincount(patch, area)[patch] > 0.01 * area.sum()
    # ... are as flat after decimation (the vertices inside them snapped onto their
    # planes): normals the face's to 1e-9 on all but 3.2e-4 of their area, to 1e-8 on all
    # but 1.2e-13 (two slivers of no area that qslim leaves along a crease)
    _, under, _ = closest_points(r.vertices[r.faces].mean(axis=1), v, f)
    over = flat[under]
    dev = np.linalg.norm(_normals(r.vertices, r.faces) - n[under], axis=1)
    a = areas_of(r.vertices, r.faces)
    assert a[over].sum() == pytest.approx(area[flat].sum(), rel=1e-6)
    assert a[over & (dev > 1e-8)].sum() <= 1e-9 * a[over].sum()
    assert a[over & (dev > 1e-9)].sum() <= 1e-3 * a[over].sum()


@pytest.mark.slow
@pytest.mark.parametrize("name,tolerance", [
    ("bracket_boss", (2e-3, 0.01)),
    pytest.param("block_bores", (1e-3, 0.004), marks=pytest.mark.xdist_group(FINE_GROUP))])
def test_fine_cad_exports_are_brought_into_bounds(name, tolerance):
    # a CAD system's fine STL export: cylinders and fillets in thousands of slivers. Before
    # qslim, bracket_boss's (20,144 triangles) came out at 55,774 and block_bores's
    # (113,032) at 153,860 in 31 s; a 171,672-triangle one was refused as not closed
    v, f = fine_tessellation(name, *tolerance)
    assert len(f) > 20_000
    r = prepare_surface(v, f)
    assert _decimated_well(r, v, f, np.linalg.norm(np.ptp(v, axis=0))) <= 1e-4


@pytest.mark.slow
def test_step_faces_reach_the_contacts_with_exact_normals():
    part = _load(os.path.join(CORPUS, "block_bores.step"))
    assert part.face_ids is not None and len(part.face_ids) == part.triangle_count
    types = {f["type"] for f in part.cad_faces}
    assert {"plane", "cylinder"} <= types
    outward = -part.normals
    for k, face in enumerate(part.cad_faces):
        sel = part.face_ids == k
        if face["type"] == "plane":
            np.testing.assert_allclose(np.abs(outward[sel] @ np.asarray(face["normal"])), 1.0,
                                       atol=1e-12)
        if face["type"] == "cylinder":
            np.testing.assert_allclose(outward[sel] @ np.asarray(face["axis"]), 0.0, atol=1e-12)
    p = plan(part, kicks=2, max_visits=3000)
    for c in p.contacts:
        face = part.cad_faces[c.face]
        assert c.face == part.face_ids[c.triangle] and c.surface == face["type"]


def test_step_unit_is_honoured_and_units_override_it():
    inch = _load(os.path.join(CORPUS, "block_inch.step"))
    assert inch.source["units"] == "in"
    np.testing.assert_allclose(np.ptp(inch.vertices, axis=0), np.array([3, 2, 1]) * 0.0254,
                               rtol=1e-6)
    as_mm = _load(os.path.join(CORPUS, "block_inch.step"), units="mm")
    np.testing.assert_allclose(as_mm.size, inch.size / 25.4, rtol=1e-9)
    mm = _load(os.path.join(CORPUS, "block_bores.step"))
    np.testing.assert_allclose(np.ptp(mm.vertices, axis=0), [0.08, 0.05, 0.03], rtol=1e-6)


@pytest.mark.slow
def test_step_part_unit_is_the_files_own_for_pins_boxes_and_fixtures():
    """A STEP drawn in mm: the part's unit is mm (as for its STL export read --units mm),
    so a 2 mm pin is 2 mm, not 2 m, and a fixture file in mm lands on the surface."""
    step = _load(os.path.join(CORPUS, "housing.step"))
    stl = _load(os.path.join(CORPUS, "housing.stl"), units="mm")
    assert step.scale == stl.scale == 0.001 and step.source["units"] == "mm"
    np.testing.assert_allclose(np.ptp(step.unit_vertices, axis=0), np.ptp(stl.unit_vertices, axis=0),
                               rtol=1e-6)
    # CAD faces in metres in the Part, as documented
    plane = next(f for f in step.cad_faces if f["type"] == "plane")
    assert np.max(np.abs(plane["origin"])) < 0.1
    p = plan(step, pin_radius=2.0, kicks=0, max_visits=2000)
    assert p.pins["pin_radius"] == pytest.approx(0.002) and p.pins["pin_radius_units"] == 2.0
    inch = _load(os.path.join(CORPUS, "block_inch.step"))
    assert inch.scale == 0.0254 and np.ptp(inch.unit_vertices[:, 0]) == pytest.approx(3.0)


def test_assembly_lists_its_bodies_and_body_picks_one():
    path = os.path.join(CORPUS, "two_blocks.step")
    with pytest.raises(MeshError, match=r"2 separate bodies \(0: 20 x 20 x 20 mm; 1: 10 x 30 x 20 mm\).*--body"):
        _load(path)
    small = _load(path, body=1)
    np.testing.assert_allclose(np.sort(np.ptp(small.vertices, axis=0)), [0.01, 0.02, 0.03],
                               rtol=1e-6)


@pytest.mark.parametrize("name", ["assembly_stack_inch.step", "assembly_stack_inch.stl"])
def test_touching_bodies_are_named_an_assembly(name):
    # two bodies that share edges: the export welds them into one vertex set, where the
    # four edges of the shared face are used by four triangles each; each body's shell is
    # paired on its own side (mesh.shell_graph), so the file is named what it is
    path = os.path.join(CORPUS, name)
    units = None if name.endswith(".step") else "in"
    with pytest.raises(MeshError, match=r"2 separate bodies \(0: 4 x 3 x 1 in; 1: 4 x 3 x 0.5 "
                                        r"in\), some touching: an assembly.*--body"):
        _load(path, units=units)
    cover = _load(path, units=units, body=1)
    np.testing.assert_allclose(np.sort(np.ptp(cover.unit_vertices, axis=0)), [0.5, 3, 4], rtol=1e-6)
    assert cover.volume == pytest.approx(6 * 0.0254 ** 3, rel=1e-6)


def test_touching_bodies_with_one_triangulation_keep_both_faces():
    # the shared face tessellated alike in both bodies: the same three vertices, one way
    # round in each; neither is a duplicate of the other
    v, f = cube(4)
    both = part_from_arrays(*_stacked(v, f), body=0, remesh="never")
    assert both.volume == pytest.approx(1.0)
    with pytest.raises(MeshError, match="2 separate bodies.*some touching"):
        part_from_arrays(*_stacked(v, f), remesh="never")


def _stacked(v, f):
    return np.vstack([v, v + [0, 0, 1.0]]), np.vstack([f, f + len(v)])


def test_an_open_tessellation_is_made_again_finer(monkeypatch):
    # a B-rep that tessellates open at the default tolerances (a face missed its
    # neighbour's edge points) is tessellated again, finer, before it is refused
    import dataclasses

    from fixverify.geometry import cad

    real = cad.read_step
    asked = []

    def flaky(path, tol_relative=cad.TOL_RELATIVE, tol_angular=cad.TOL_ANGULAR):
        asked.append(tol_relative)
        mesh = real(path, tol_relative, tol_angular)
        if tol_relative == cad.TOL_RELATIVE:  # the default: one triangle missing
            keep = np.arange(len(mesh.faces)) != 0
            mesh = dataclasses.replace(mesh, faces=mesh.faces[keep], face_ids=mesh.face_ids[keep])
        return mesh

    monkeypatch.setattr(cad, "read_step", flaky)
    part = _load(os.path.join(CORPUS, "calib_cube.step"))
    assert asked == [cad.TOL_RELATIVE, cad.TOL_RELATIVE / cad.RETESSELLATE]
    assert any("times finer" in s for s in part.source["preprocess"])
    # open at every tolerance: the first error is the one reported
    monkeypatch.setattr(cad, "read_step", lambda path, *a: dataclasses.replace(
        real(path), faces=real(path).faces[1:], face_ids=real(path).face_ids[1:]))
    with pytest.raises(MeshError, match="not closed"):
        _load(os.path.join(CORPUS, "calib_cube.step"))


def test_a_solid_split_by_its_face_colours_reads_every_cad_face():
    # a STEP whose faces carry colours (machined blue, cast grey) comes out of cascadio as
    # one primitive per colour, and only the first names its CAD faces: it is read again
    # without its colours, and every B-rep face keeps its own surface
    import re

    from fixverify.geometry import cad

    path = os.path.join(CORPUS, "bearing_block_colour.step")
    data = open(path, "rb").read()
    doc, _ = cad._tessellate(path, data, cad.TOL_RELATIVE, cad.TOL_ANGULAR)
    assert cad._unlabelled_primitives(doc) == 1  # the premise: cascadio splits it

    mesh = cad.read_step(path)
    assert len(mesh.cad_faces) == len(re.findall(rb"ADVANCED_FACE", data)) == 15
    assert {f["type"] for f in mesh.cad_faces} == {"plane", "cylinder"}
    assert np.array_equal(np.unique(mesh.face_ids), np.arange(15))
    assert mesh.notes and "face colours" in mesh.notes[0]
    part = _load(path)
    assert part.source["preprocess"][-1] == mesh.notes[0]
    assert part.cad_faces is not None and len(part.cad_faces) == 15
    exact = [s for s in part.source["preprocess"] if "exact normals on" in s]
    assert exact == [f"15 CAD faces; exact normals on {part.triangle_count} of "
                     f"{part.triangle_count} triangles (analytic faces)"]


def test_taking_colours_out_leaves_every_other_entity_as_written():
    from fixverify.geometry.cad import without_colours

    step = (b"DATA;\n#1=ADVANCED_FACE('a;b',(#2),#3,.T.);\n"
            b"#4 = STYLED_ITEM('it''s; red',(#5),#1);\n"
            b"#6=OVER_RIDING_STYLED_ITEM('',(#5),#1,#4);\n#5=PRESENTATION_STYLE_ASSIGNMENT((#7));\n"
            b"#8=MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION('',(#4,#6),#9);\n"
            b"#10=CLOSED_SHELL('',(#1));\nENDSEC;\n")
    assert without_colours(step) == (b"DATA;\n#1=ADVANCED_FACE('a;b',(#2),#3,.T.);\n\n\n"
                                     b"#5=PRESENTATION_STYLE_ASSIGNMENT((#7));\n\n"
                                     b"#10=CLOSED_SHELL('',(#1));\nENDSEC;\n")
    plain = open(os.path.join(CORPUS, "block_bores.step"), "rb").read()
    assert b"STYLED_ITEM" not in plain and without_colours(plain) == plain


def _box(lo, hi):
    b = trimesh.creation.box(bounds=[lo, hi])
    return np.asarray(b.vertices, float), np.asarray(b.faces, np.int64)


def _shells(*boxes, flip=()):
    vs, fs, n = [], [], 0
    for k, (lo, hi) in enumerate(boxes):
        v, f = _box(lo, hi)
        vs.append(v)
        fs.append((f[:, ::-1] if k in flip else f) + n)
        n += len(v)
    return np.vstack(vs), np.vstack(fs)


def _box_inertia(lo, hi, about):
    """Inertia (unit density) of the box [lo, hi] about the point ``about``."""
    d = np.subtract(hi, lo)
    m = float(np.prod(d))
    c = 0.5 * (np.add(lo, hi)) - about
    own = m / 12.0 * np.diag([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])
    return own + m * (c @ c * np.eye(3) - np.outer(c, c))


@pytest.mark.parametrize("flip", [(1,), (), (0, 1)], ids=["cavity", "void-wound-out", "inside-out"])
def test_a_closed_inner_void_belongs_to_its_body(flip):
    # a hollow part (a casting's core, a capped tube): the inner shell is a void of the body,
    # not a second body; it leaves the surface (no pin reaches it) and the mass properties,
    # however the export wound it
    outer, inner = ([-30, -20, -15], [30, 20, 15]), ([-10, -10, -5], [20, 10, 5])
    v, f = _shells(outer, inner, flip=flip)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the inside-out warning
        part = part_from_arrays(v, f, units="mm", remesh="never")
    assert any("1 closed inner void (30 x 20 x 10 mm)" in s for s in part.source["preprocess"])
    on_outer = np.isclose(np.abs(part.unit_vertices), [30, 20, 15]).any(axis=1)
    assert on_outer.all()  # every vertex left is on the outer box
    volume = 60 * 40 * 30 - 30 * 20 * 10
    com = np.array([-(5.0 * 30 * 20 * 10) / volume, 0, 0])
    np.testing.assert_allclose(part.volume / 1e-9, volume, rtol=1e-12)
    np.testing.assert_allclose(part.unit_center, com, atol=1e-12)
    inertia = _box_inertia(*outer, com) - _box_inertia(*inner, com)
    np.testing.assert_allclose(part.inertia / 1e-15, inertia, rtol=1e-10)
    from fixverify.geometry.decompose import decompose_part

    pieces, info = decompose_part(part, use_cache=False)  # its outside is convex: the hull
    assert info["convex"] and len(pieces) == 1


def test_a_loose_part_in_a_cavity_is_a_body_of_its_own():
    # a shell inside a void (two shells around it) is a separate body: a loose part, which
    # a fixture of the outer one does not hold
    shells = ([-30, -20, -15], [30, 20, 15]), ([-20, -10, -10], [20, 10, 10]), ([-5, -5, -5], [5, 5, 5])
    v, f = _shells(*shells, flip=(1,))
    with pytest.raises(MeshError, match=r"2 separate bodies \(0: 60 x 40 x 30 mm; 1: 10 x 10 x 10 mm\)"):
        part_from_arrays(v, f, units="mm", remesh="never")
    part = part_from_arrays(v, f, units="mm", remesh="never", body=0)
    np.testing.assert_allclose(part.volume / 1e-9, 60 * 40 * 30 - 40 * 20 * 20)
    loose = part_from_arrays(v, f, units="mm", remesh="never", body=1)
    np.testing.assert_allclose(loose.volume / 1e-9, 1000.0)


@pytest.mark.parametrize("suffix", [".step", ".stl"])
def test_a_capped_tube_loads_as_one_hollow_body(suffix):
    # the corpus weldment: a 200 x 50 x 30 tube, wall 2.5, capped, with a lug and its hole
    part = _load(os.path.join(CORPUS, "sealed_tube" + suffix), units="mm")
    volume = 200 * 50 * 30 - 195 * 45 * 25 + 40 * 30 * 8 - np.pi * 5**2 * 8
    np.testing.assert_allclose(part.volume / 1e-9, volume, rtol=2e-4)  # (the hole's facets)
    assert part.unit_vertices.min(axis=0)[0] == pytest.approx(-100)
    assert not np.any(np.all(np.abs(part.unit_centroids) < [97.5 - 1e-6, 22.5 - 1e-6, 12.5 - 1e-6], axis=1))


def test_a_construction_surface_beside_the_solid_is_left_out():
    # NX and CATIA export a part with its reference geometry: a surface model (an open
    # shell) beside the solid. The solid is the part: it loads as the solid alone does
    part = _load(os.path.join(CORPUS, "bracket_sheet.step"))
    alone = _load(os.path.join(CORPUS, "bracket_boss.step"))
    assert any(s.startswith("left out 1 open surface body (100 x 60 x 0 mm)")
               for s in part.source["preprocess"])
    for key in ("vertices", "faces", "face_ids", "normals"):
        np.testing.assert_array_equal(getattr(part, key), getattr(alone, key))
    assert part.cad_faces == alone.cad_faces and part.volume == alone.volume


@pytest.mark.parametrize("encode", ["bom", "utf-16"])
def test_a_step_file_resaved_by_a_windows_tool_reads_as_written(tmp_path, encode):
    # a UTF-8 byte-order mark before the header (OpenCASCADE then reads nothing) or the
    # whole file in UTF-16, as an editor or a PDM system may save it
    from fixverify.geometry import cad

    path = os.path.join(CORPUS, "calib_cube.step")
    data = open(path, "rb").read()
    out = tmp_path / "resaved.step"
    out.write_bytes(b"\xef\xbb\xbf" + data if encode == "bom" else data.decode("latin-1").encode("utf-16"))
    mesh, plain = cad.read_step(str(out)), cad.read_step(path)
    assert mesh.notes and ("byte-order mark" in mesh.notes[0] if encode == "bom" else "UTF-16" in mesh.notes[0])
    for key in ("vertices", "faces", "face_ids"):
        np.testing.assert_array_equal(getattr(mesh, key), getattr(plain, key))
    assert mesh.cad_faces == plain.cad_faces and mesh.unit == plain.unit


def _write_3mf(path, vertices, faces, unit):
    """A 3MF package (the core spec's three parts) of one mesh object in ``unit``."""
    import zipfile

    vs = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in vertices.tolist())
    ts = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in faces.tolist())
    unit_attr = f' unit="{unit}"' if unit else ""
    model = ('<?xml version="1.0" encoding="UTF-8"?>'
             f'<model{unit_attr} xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             f'<resources><object id="1" type="model"><mesh><vertices>{vs}</vertices>'
             f'<triangles>{ts}</triangles></mesh></object></resources>'
             '<build><item objectid="1"/></build></model>')
    types = ('<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.openxmlformats.org/'
             'package/2006/content-types"><Default Extension="rels" ContentType="application/'
             'vnd.openxmlformats-package.relationships+xml"/><Default Extension="model" '
             'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.'
            'openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model"'
            ' Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
            '</Relationships>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("[Content_Types].xml", types)
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)


@pytest.mark.parametrize("unit, ours", [("millimeter", "mm"), ("inch", "in"), (None, "mm")])
def test_a_3mf_file_is_read_in_the_unit_it_declares(tmp_path, unit, ours):
    stl = trimesh.load(os.path.join(CORPUS, "block_inch.stl"), process=False)
    v, f = np.asarray(stl.vertices), np.asarray(stl.faces)
    path = tmp_path / "part.3mf"
    _write_3mf(path, v, f, unit)
    part = _load(str(path))
    assert part.source["units"] == ours and part.scale == UNITS[ours]
    same = part_from_arrays(v, f, units=ours)
    np.testing.assert_array_equal(part.unit_vertices, same.unit_vertices)
    assert _load(str(path), units="cm").scale == UNITS["cm"]  # --units overrides it
    _write_3mf(path, v, f, "micron")
    with pytest.raises(MeshError, match="its unit is 'micron'; give the part's unit with --units"):
        _load(str(path))


def test_a_part_placed_through_its_assembly_reads_where_the_assembly_puts_it():
    # Creo and NX export a part from its assembly: the solid under two levels of the product
    # structure, each with a placement. The part is where the assembly puts it, not at its
    # own origin, so that a designer's fixture file in the file's frame fits it
    import importlib.util

    from fixverify.geometry import cad

    spec = importlib.util.spec_from_file_location(
        "make_corpus", os.path.join(CORPUS, "..", "..", "..", "scripts", "make_corpus.py"))
    corpus = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(corpus)
    (offset, angles), top = corpus.PLACED_SUB, corpus.PLACED_TOP
    assert angles == (0, 0, 90)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    shift = (np.add(offset, top)) * 1e-3
    placed = cad.read_step(os.path.join(CORPUS, "block_placed.step"))
    alone = cad.read_step(os.path.join(CORPUS, "block_bores.step"))
    np.testing.assert_allclose(placed.vertices, alone.vertices @ turn.T + shift, atol=1e-8)
    assert [f["type"] for f in placed.cad_faces] == [f["type"] for f in alone.cad_faces]
    planes = [(f, g) for f, g in zip(placed.cad_faces, alone.cad_faces) if f["type"] == "plane"]
    for f, g in planes:  # the CAD faces are placed with it
        np.testing.assert_allclose(f["normal"], turn @ np.asarray(g["normal"]), atol=1e-12)
    part = _load(os.path.join(CORPUS, "block_placed.step"))
    np.testing.assert_allclose(part.unit_vertices.min(axis=0), [75, 10, -15], atol=1e-6)
