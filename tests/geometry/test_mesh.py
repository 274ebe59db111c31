"""Mesh intake: checks, orientation, remeshing and the dual graph."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fixverify.errors import MeshError, OptionError
from fixverify.geometry.mesh import dual_graph, load_part, part_from_arrays
from fixverify.geometry.remesh import _edge_ids, _faces_by_edge, bisect_to_area
from fixverify.shapes import cube

from ..conftest import write_stl


def test_dual_graph_edges_only():
    # two triangles sharing an edge are neighbours; a third touching only at a vertex is not
    v, f = cube(1)
    nb = dual_graph(f)
    assert nb.shape == (12, 3)
    for t in range(12):
        for k in range(3):
            s = nb[t, k]
            assert len(set(f[t]) & set(f[s])) == 2


@pytest.mark.parametrize("vertices, count", [(4, 6), (500, 3000), (40, 2000), (3, 1), (1, 0)])
def test_edge_ids_are_numpys_unique_edges(vertices, count):
    # the linear-time edge table against np.unique and a stable argsort, on meshes with
    # repeated, non-manifold and degenerate triangles (and none)
    f = np.random.default_rng(count).integers(0, vertices, size=(count, 3))
    low_high = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, inv = np.unique(low_high[:, 0] * vertices + low_high[:, 1], return_inverse=True)
    edges, eid = _edge_ids(f)
    np.testing.assert_array_equal(edges, np.stack([keys // vertices, keys % vertices], axis=1))
    np.testing.assert_array_equal(eid, inv.reshape(-1, 3))
    faces, first = _faces_by_edge(eid, len(edges))
    order = np.argsort(eid.ravel(), kind="stable")
    np.testing.assert_array_equal(faces, order // 3)
    np.testing.assert_array_equal(first, np.searchsorted(eid.ravel()[order], np.arange(len(edges) + 1)))


def test_box_is_remeshed_watertight_with_equal_areas():
    b = trimesh.creation.box((1.0, 2.0, 0.5))
    part = part_from_arrays(b.vertices, b.faces)
    assert 5000 <= part.triangle_count <= 40000
    assert any("bisection" in s for s in part.source["preprocess"])
    m = trimesh.Trimesh(part.vertices, part.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent
    np.testing.assert_allclose(m.volume, 1.0, rtol=1e-9)
    assert part.areas.max() / np.median(part.areas) <= 4.0


def test_remesh_bounds_area_and_keeps_surface():
    v, f = cube(2)
    target = 0.01
    v2, f2, _ = bisect_to_area(v, f, target)
    m = trimesh.Trimesh(v2, f2, process=False)
    assert m.area_faces.max() <= target * (1 + 1e-9)
    assert m.is_watertight
    np.testing.assert_allclose(m.area, 6.0)


def test_units_scale_to_metres(tmp_path):
    v, f = cube(8)
    path = write_stl(tmp_path / "c.stl", v * 100.0, f)  # a 100 mm cube written in mm
    part = load_part(path, units="mm", remesh="never")
    np.testing.assert_allclose(part.size, np.sqrt(3) * 0.1, rtol=1e-6)
    np.testing.assert_allclose(part.volume, 1e-3, rtol=1e-5)


def test_inside_out_mesh_is_inverted_with_warning():
    v, f = cube(8)
    with pytest.warns(UserWarning, match="inside-out"):
        part = part_from_arrays(v, f[:, ::-1], remesh="never")
    assert part.volume > 0
    assert any("inverted" in s for s in part.source["preprocess"])
    # inward normals point towards the centre
    assert np.all(np.einsum("ij,ij->i", part.normals, part.centroids) < 0)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda v, f: (v, f[1:]), "not closed"),
        (lambda v, f: (np.vstack([v, v + 3]), np.vstack([f, f + len(v)])), "separate bodies"),
        (lambda v, f: (np.where(np.arange(len(v))[:, None] == 0, np.nan, v), f), "NaN"),
        (lambda v, f: (v * [1, 1, 0], f), "no volume|zero area|not closed"),
        # a fin: a third triangle on an existing edge
        (lambda v, f: (np.vstack([v, [[5, 5, 5]]]), np.vstack([f, [[f[0, 0], f[0, 1], len(v)]]])),
         "not closed|non-manifold"),
    ],
)
def test_bad_meshes_are_refused(make, message):
    v, f = cube(4)
    v2, f2 = make(v.copy(), f.copy())
    with pytest.raises(MeshError, match=message):
        part_from_arrays(v2, f2, remesh="never")


def test_duplicate_and_zero_area_triangles_are_dropped():
    v, f = cube(6)
    f2 = np.vstack([f, f[:3], [[f[0, 0], f[0, 0], f[0, 1]]]])
    part = part_from_arrays(v, f2, remesh="never")
    assert part.triangle_count == len(f)
    assert any("duplicate" in s for s in part.source["preprocess"])
    assert any("zero-area" in s for s in part.source["preprocess"])


def test_file_errors(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_part(tmp_path / "missing.stl")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(MeshError, match="empty"):
        load_part(empty)
    junk = tmp_path / "junk.stl"
    junk.write_bytes(np.random.default_rng(0).bytes(3000))
    with pytest.raises(MeshError):
        load_part(junk)
    with pytest.raises(OptionError, match="units"):
        load_part(junk, units="furlong")


def _faces_of_box(n_top: int, n_side: int, jitter: float, seed: int = 0):
    """A unit box whose six faces were meshed on their own, as a CAD tessellator meshes
    each B-rep face: the top with n_top points along each edge, the others n_side, each
    face's vertices written separately and the top's moved by up to ``jitter``."""
    rng = np.random.default_rng(seed)
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = n_top if (axis, sign) == (2, 1.0) else n_side
            g = np.linspace(-0.5, 0.5, n + 1)
            uu, ww = np.meshgrid(g, g, indexing="ij")
            p = np.zeros(((n + 1) ** 2, 3))
            others = [a for a in range(3) if a != axis]
            p[:, others[0]], p[:, others[1]], p[:, axis] = uu.ravel(), ww.ravel(), 0.5 * sign
            if (axis, sign) == (2, 1.0):
                p += rng.uniform(-jitter, jitter, p.shape) * [1, 1, 0]
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
            quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
            tri = np.vstack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
            # outward winding: the cross of the in-plane axes along +axis, times sign
            e = np.zeros(3)
            e[axis] = 1.0
            cross = np.cross(np.eye(3)[others[0]], np.eye(3)[others[1]]) @ e
            if cross * sign < 0:
                tri = tri[:, ::-1]
            faces.append(tri + sum(len(x) for x in verts))
            verts.append(p)
    return np.vstack(verts), np.vstack(faces)


def test_cracked_tessellation_is_closed():
    # the top meshed with twice the points along its edges (T-junctions) and its vertices
    # moved by 1e-5 of the size (a crack): closed, and the box's volume kept
    v, f = _faces_of_box(8, 4, 1e-5)
    part = part_from_arrays(v, f, remesh="never")
    assert part.volume == pytest.approx(1.0, rel=1e-4)
    assert any("closed cracks in the tessellation" in s for s in part.source["preprocess"])


def test_a_real_hole_is_not_closed():
    v, f = _faces_of_box(8, 4, 1e-5)
    # the same box with one triangle of the top taken away: a hole a triangle wide stays
    with pytest.raises(MeshError, match="not closed"):
        part_from_arrays(v, np.delete(f, len(f) - 1, axis=0), remesh="never")
    # and a crack wider than CRACK_RTOL is a gap, not a crack
    v, f = _faces_of_box(8, 4, 5e-3)
    with pytest.raises(MeshError, match="not closed"):
        part_from_arrays(v, f, remesh="never")
