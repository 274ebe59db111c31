"""Remeshing for the sampling: near-equal triangle areas, a bounded count, the shape kept.

The paper's hop distance assumes triangles of similar size. CAD exports are the opposite
(a face of a block is two long triangles beside a fillet of a hundred slivers) and scans
are far too fine (the planner's cost is O(F^2) in the exact orders and CoACD's grows with
F). :func:`prepare_surface` brings any closed mesh to MIN_TRIANGLES..MAX_TRIANGLES
triangles with max/median area <= AREA_RATIO_LIMIT:

1. over-fine input (more than MAX_TRIANGLES) is decimated first (quadric error metric,
   fast-simplification: MIT licence, wheels for every platform, ~0.2 s for 600k
   triangles); collapses on flat regions cost nothing in the metric, so they go first,
   and sharp edges are where the quadrics of two planes meet, so they stay;
2. then every triangle larger than the target area A / n is split by conforming
   longest-edge bisection (Rivara). Bisection only adds midpoints of existing edges: flat
   faces stay exactly flat, sharp edges stay where they are and the surface does not move
   at all (Hausdorff distance 0). Triangles smaller than the target are left as they are,
   so small features (a fillet, an engraved letter) do not multiply the count;
3. when the small triangles are so many that the median falls below max / 4, the target
   count is raised (up to MAX_TRIANGLES) until the split triangles are the majority.

Every step is relative to the mesh itself (its area, its count), so the result is the same,
up to scale, in any length unit. Per-triangle labels (CAD face indices) follow the splits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MeshError
from ..tolerances import AREA_RATIO_LIMIT

__all__ = [
    "MAX_TRIANGLES", "MIN_TRIANGLES", "TARGET_TRIANGLES", "Remeshed", "bisect_to_area",
    "decimate", "prepare_surface",
]

#: Bounds of a prepared mesh: enough triangles to sample the surface uniformly, few enough
#: that the exact sampling orders (O(F^2)) and CoACD stay fast.
MIN_TRIANGLES = 5_000
MAX_TRIANGLES = 40_000
#: The area target is surface area / this: bisection leaves areas in (target/2, target],
#: about 1.5x this many triangles (~20,000) on the corpus.
TARGET_TRIANGLES = 13_000
#: Over-fine input is decimated to this many triangles before the bisection.
DECIMATE_TARGET = 20_000
#: Target counts tried in turn when small triangles pull the median down.
_TARGET_STEPS = (TARGET_TRIANGLES, 18_000, 24_000)
REMESH_CHOICES = ("auto", "always", "never")


@dataclass(frozen=True)
class Remeshed:
    vertices: np.ndarray  # (v, 3) float
    faces: np.ndarray  # (f, 3) int
    labels: np.ndarray | None  # (f,) int, carried from the input's labels
    steps: tuple[str, ...]  # what was done, for the plan's ``mesh.preprocess``


def _edge_ids(faces: np.ndarray):
    """Unique undirected edges and, per face, the id of edges (0-1, 1-2, 2-0)."""
    e = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)  # (f,3,2)
    e_sorted = np.sort(e.reshape(-1, 2), axis=1)
    uniq, inv = np.unique(e_sorted, axis=0, return_inverse=True)
    return uniq, inv.reshape(-1, 3)


def areas_of(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f,) triangle areas."""
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def bisect_to_area(vertices, faces, target_area: float, labels=None, max_rounds: int = 60):
    """Conforming longest-edge bisection until no triangle is larger than ``target_area``.

    Each round marks the longest edge of every too-large triangle, closes the marking so
    that any triangle with a marked edge also has its longest edge marked (Rivara's rule,
    which keeps the mesh conforming, hence watertight, and bounds the angles), and splits.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    target_area : float
    labels : (f,) int, optional
        Carried to the children of each split triangle.

    Returns
    -------
    vertices : (v', 3) float
    faces : (f', 3) int
        Same surface, same orientation, every area <= target_area (up to 1e-9 relative).
    labels : (f',) int or None
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    lab = None if labels is None else np.asarray(labels)
    for _ in range(max_rounds):
        big = areas_of(v, f) > target_area * (1.0 + 1e-9)
        if not np.any(big):
            return v, f, lab
        edges, eid = _edge_ids(f)
        lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
        # longest edge per face (first of equals); the closure below makes the marking
        # conforming whatever neighbours chose
        longest_k = np.argmax(lengths[eid], axis=1)
        longest = eid[np.arange(len(f)), longest_k]
        marked = np.zeros(len(edges), bool)
        marked[longest[big]] = True
        while True:
            has = marked[eid].any(axis=1)
            need = has & ~marked[longest]
            if not np.any(need):
                break
            marked[longest[need]] = True
        mid_index = np.full(len(edges), -1, dtype=np.int64)
        m_ids = np.nonzero(marked)[0]
        mid_index[m_ids] = len(v) + np.arange(len(m_ids))
        v = np.vstack([v, 0.5 * (v[edges[m_ids, 0]] + v[edges[m_ids, 1]])])
        # rotate each face so its longest edge is edge 0 (a -> b), opposite vertex c
        idx = (np.arange(3)[None, :] + longest_k[:, None]) % 3
        fr = np.take_along_axis(f, idx, axis=1)
        er = np.take_along_axis(eid, idx, axis=1)
        s = marked[er[:, 0]]
        a, b, c = fr[:, 0], fr[:, 1], fr[:, 2]
        m = mid_index[er[s, 0]]
        mb = mid_index[er[s, 1]]  # on edge b-c
        mc = mid_index[er[s, 2]]  # on edge c-a
        a, b, c = a[s], b[s], c[s]
        has_b = mb >= 0
        has_c = mc >= 0
        pieces = [
            (np.stack([fr[~s, 0], fr[~s, 1], fr[~s, 2]], axis=1), ~s, None),
            # half (m, b, c), split at mb when b-c is marked
            (np.stack([m, b, c], axis=1)[~has_b], s, ~has_b),
            (np.stack([m, b, mb], axis=1)[has_b], s, has_b),
            (np.stack([m, mb, c], axis=1)[has_b], s, has_b),
            # half (a, m, c), split at mc when c-a is marked
            (np.stack([a, m, c], axis=1)[~has_c], s, ~has_c),
            (np.stack([a, m, mc], axis=1)[has_c], s, has_c),
            (np.stack([mc, m, c], axis=1)[has_c], s, has_c),
        ]
        f = np.vstack([p for p, _, _ in pieces])
        if lab is not None:
            lab = np.concatenate([lab[rows] if sub is None else lab[rows][sub]
                                  for _, rows, sub in pieces])
    raise MeshError(
        f"remeshing did not reach triangles of area <= {target_area:.3g} in {max_rounds} "
        "rounds; pass remesh='never' or a mesh with fewer extreme triangles"
    )


def decimate(vertices, faces, target_count: int, labels=None):
    """Quadric-error decimation to about ``target_count`` triangles (fast-simplification).

    Labels are carried over by the nearest input triangle centroid of each output centroid.
    Returns (vertices, faces, labels).
    """
    import fast_simplification

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    v2, f2 = fast_simplification.simplify(v, f, target_count=int(target_count))
    v2 = np.asarray(v2, dtype=np.float64)
    f2 = np.asarray(f2, dtype=np.int64)
    lab = None
    if labels is not None:
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(v[f].mean(axis=1)).query(v2[f2].mean(axis=1))
        lab = np.asarray(labels)[nearest]
    return v2, f2, lab


def _decimate_closed(v, f, labels):
    """Decimate to DECIMATE_TARGET, and when the result is not a closed manifold (quadric
    collapses can fold a noisy surface), retry with more triangles left."""
    for target in (DECIMATE_TARGET, int(1.4 * DECIMATE_TARGET), int(1.9 * DECIMATE_TARGET)):
        v2, f2, lab2 = decimate(v, f, target, labels)
        a = areas_of(v2, f2)
        keep = a > 1e-12 * np.median(a)
        # a collapse can leave a folded pair: the same triangle twice, back to back;
        # dropping both copies closes the surface again
        _, inverse, counts = np.unique(np.sort(f2, axis=1), axis=0, return_inverse=True,
                                       return_counts=True)
        keep &= counts[inverse.reshape(-1)] == 1
        f2, lab2 = f2[keep], None if lab2 is None else lab2[keep]
        _, eid = _edge_ids(f2)
        counts = np.bincount(eid.ravel())
        if len(f2) and np.all(counts == 2):
            return v2, f2, lab2
    raise MeshError(
        f"decimating {len(f)} triangles did not give a closed surface; pass remesh='never' "
        "(--remesh never) to plan on the mesh as it is"
    )


def _ratio(areas: np.ndarray) -> float:
    return float(areas.max() / np.median(areas))


def needs_remesh(faces, areas, mode: str) -> bool:
    if mode == "never":
        return False
    n = len(faces)
    return mode == "always" or not (MIN_TRIANGLES <= n <= MAX_TRIANGLES) or (
        _ratio(areas) > AREA_RATIO_LIMIT)


def prepare_surface(vertices, faces, labels=None, mode: str = "auto") -> Remeshed:
    """The mesh the planner samples (module doc); ``mode`` is auto, always or never."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    areas = areas_of(v, f)
    if not needs_remesh(f, areas, mode):
        return Remeshed(v, f, labels, ())
    steps = []
    n0, ratio0 = len(f), _ratio(areas)
    if len(f) > MAX_TRIANGLES:
        v, f, labels = _decimate_closed(v, f, labels)
        steps.append(f"decimated (quadric error) {n0} -> {len(f)} triangles")
    total = float(areas_of(v, f).sum())
    best = None
    for count in _TARGET_STEPS:
        v2, f2, lab2 = bisect_to_area(v, f, total / count, labels)
        a2 = areas_of(v2, f2)
        best = (v2, f2, lab2, a2, count)
        if _ratio(a2) <= AREA_RATIO_LIMIT and len(f2) <= MAX_TRIANGLES:
            break
    v2, f2, lab2, a2, count = best
    steps.append(
        f"split by longest-edge bisection to area <= A/{count} (rule: {n0} triangles, "
        f"max/median area {ratio0:.3g}; wanted {MIN_TRIANGLES}-{MAX_TRIANGLES} and <= "
        f"{AREA_RATIO_LIMIT:g}): {len(f)} -> {len(f2)} triangles, max/median area now "
        f"{_ratio(a2):.3g}"
    )
    return Remeshed(v2, f2, lab2, tuple(steps))


def _closest_on_triangles(p, a, b, c):
    """Closest points on triangles (a, b, c) (m, 3) to points p (m, 3) (Ericson, 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
        out = a + ab * v[:, None] + ac * w[:, None]  # inside the face
        # edge regions
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    e_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    e_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    e_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    out = np.where(e_bc[:, None], b + (c - b) * t_bc[:, None], out)
    out = np.where(e_ac[:, None], a + ac * t_ac[:, None], out)
    out = np.where(e_ab[:, None], a + ab * t_ab[:, None], out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    return out  # NaN rows only for degenerate triangles; callers also try the corners


def closest_points(points, vertices, faces, candidates: int = 64):
    """Closest surface points of ``points`` (m, 3) on the surface (vertices, faces).

    Returns (closest (m, 3), triangle (m,) int, distance (m,)). Exact against every
    triangle when there are at most 4096 (coarse CAD meshes); otherwise against the
    triangles owning the ``candidates`` nearest of their corners, edge midpoints and
    centroids (long slivers have far-away centroids but near corners). An upper bound when
    the closest triangle is not among them, so a bound it passes holds.
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    if len(tri) <= 4096:
        near = np.broadcast_to(np.arange(len(tri)), (len(points), len(tri)))
    else:
        marks = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2], 0.5 * (tri[:, 0] + tri[:, 1]),
                                0.5 * (tri[:, 1] + tri[:, 2]), 0.5 * (tri[:, 2] + tri[:, 0]),
                                tri.mean(axis=1)])
        owner = np.tile(np.arange(len(tri)), 7)
        _, idx = cKDTree(marks).query(points, k=candidates)
        near = owner[idx.reshape(len(points), candidates)]
    best = np.full(len(points), np.inf)
    where = np.zeros((len(points), 3))
    which = np.zeros(len(points), dtype=np.int64)
    for j in range(near.shape[1]):
        t = tri[near[:, j]]
        cands = [_closest_on_triangles(points, t[:, 0], t[:, 1], t[:, 2])]
        cands += [t[:, corner] for corner in range(3)]  # degenerate triangles: their corners
        for q in cands:
            d = np.linalg.norm(points - q, axis=1)
            better = d < best  # NaN rows (degenerate triangles) never win
            best[better] = d[better]
            where[better] = q[better]
            which[better] = near[better, j]
    return where, which, best


def surface_distance(points, vertices, faces, candidates: int = 64) -> np.ndarray:
    """Distance from each point (m, 3) to the surface (see :func:`closest_points`)."""
    return closest_points(points, vertices, faces, candidates)[2]


def hausdorff(va, fa, vb, fb, max_points: int | None = 20_000, seed: int = 0) -> float:
    """Symmetric Hausdorff distance between two surfaces, measured at the vertices, edge
    midpoints and centroids of each (a seeded sample of ``max_points`` of them per side
    when there are more; see :func:`surface_distance`)."""
    rng = np.random.default_rng(seed)

    def samples(v, f):
        t = v[f]
        s = np.vstack([v, t.mean(axis=1), 0.5 * (t[:, 0] + t[:, 1]), 0.5 * (t[:, 1] + t[:, 2]),
                       0.5 * (t[:, 2] + t[:, 0])])
        if max_points is not None and len(s) > max_points:
            s = s[rng.choice(len(s), max_points, replace=False)]
        return s

    va, vb = np.asarray(va, float), np.asarray(vb, float)
    return float(max(surface_distance(samples(va, fa), vb, fb).max(),
                     surface_distance(samples(vb, fb), va, fa).max()))
