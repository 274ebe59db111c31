"""Remeshing for the sampling: near-equal triangle areas, a bounded count, the shape kept.

The paper's hop distance assumes triangles of similar size. CAD exports are the opposite
(a face of a block is two long triangles beside a fillet of a hundred slivers) and scans
are far too fine (the planner's cost is O(F^2) in the exact orders and CoACD's grows with
F). :func:`prepare_surface` brings any closed mesh to MIN_TRIANGLES..MAX_TRIANGLES
triangles with max/median area <= AREA_RATIO_LIMIT:

1. over-fine input (more than MAX_TRIANGLES, or so many small triangles that splitting the
   large ones would pass MAX_TRIANGLES) is decimated first by quadric error with a priority
   queue (libigl's qslim: MPL-2.0, wheels for every platform). Collapses on flat regions
   cost nothing in the metric, so they go first, and sharp edges are where the quadrics of
   two planes meet, so they stay. Measured exactly (:func:`hausdorff`), a 326,656-triangle
   CAD export of the machined block comes to 20,000 triangles within 4.3e-5 of its size
   and a 318,042-triangle scan within 1.1e-4; fast-simplification, used before, left 1.7e-4
   on the scan and no closed surface at all on the CAD export. The few flaps a collapse
   folds over (7 to 17 in 20,000) are collapsed away (:func:`_unfold`);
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

import numba
import numpy as np

from ..errors import MeshError
from ..tolerances import AREA_RATIO_LIMIT

__all__ = [
    "MAX_TRIANGLES", "MIN_TRIANGLES", "TARGET_TRIANGLES", "Remeshed", "bisect_to_area",
    "closest_points", "decimate", "hausdorff", "inverted_faces", "prepare_surface",
    "surface_distance",
]

#: Bounds of a prepared mesh: enough triangles to sample the surface uniformly, few enough
#: that the exact sampling orders (O(F^2)) and CoACD stay fast.
MIN_TRIANGLES = 5_000
MAX_TRIANGLES = 40_000
#: The area target is surface area / this: bisection leaves areas in (target/2, target],
#: about 1.5x this many triangles (~20,000) on the corpus.
TARGET_TRIANGLES = 13_000
#: Over-fine input is decimated to the first of these counts after which the bisection
#: lands within MAX_TRIANGLES (fine CAD exports keep many small triangles on their fillets).
DECIMATE_TARGETS = (20_000, 12_000, 8_000)
DECIMATE_TARGET = DECIMATE_TARGETS[0]
#: A decimated input is decimated on to this many triangles for the convex decomposition
#: (the 171,672-triangle fine block export: within 3.5e-5 of its size at 2,000 triangles;
#: flat faces stay flat, so the pieces reproduce them exactly).
COLLISION_TRIANGLES = 2_000
#: Target counts tried in turn when small triangles pull the median down.
_TARGET_STEPS = (TARGET_TRIANGLES, 18_000, 24_000)
REMESH_CHOICES = ("auto", "always", "never")


@dataclass(frozen=True)
class Remeshed:
    vertices: np.ndarray  # (v, 3) float
    faces: np.ndarray  # (f, 3) int
    labels: np.ndarray | None  # (f,) int, carried from the input's labels
    steps: tuple[str, ...]  # what was done, for the plan's ``mesh.preprocess``
    #: (vertices, faces) for the convex decomposition when the input was decimated: the
    #: decimation carried on to COLLISION_TRIANGLES (CoACD's time grows with the count:
    #: 94 s on 20,000 triangles of the fine block export, 14 s on 1,500); None: the input
    collision: tuple | None = None


def _edge_ids(faces: np.ndarray):
    """Unique undirected edges (e, 2), each as (low, high) vertex and in that order, and,
    per face, the id of its edges (0-1, 1-2, 2-0), (f, 3). np.unique's result, in linear
    time: the half-edges bucketed by their low vertex (a counting sort), each bucket of a
    few ordered by its high one (_edge_kernel); 6.6 ms against 1.0 ms on 23k triangles."""
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    return _edge_kernel(f, int(f.max()) + 1 if f.size else 1)


@numba.njit(cache=True, nogil=True)
def _edge_kernel(faces, vertices):
    nf = faces.shape[0]
    m = 3 * nf
    lo = np.empty(m, np.int64)
    hi = np.empty(m, np.int64)
    for i in range(nf):
        for k in range(3):
            a, b = faces[i, k], faces[i, (k + 1) % 3]
            lo[3 * i + k], hi[3 * i + k] = min(a, b), max(a, b)
    start = np.zeros(vertices + 1, np.int64)
    for j in range(m):
        start[lo[j] + 1] += 1
    for v in range(vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    slot = np.empty(m, np.int64)
    for j in range(m):
        slot[fill[lo[j]]] = j
        fill[lo[j]] += 1
    inv = np.empty(m, np.int64)
    edges = np.empty((m, 2), np.int64)
    count = 0
    for v in range(vertices):
        s, e = start[v], start[v + 1]
        for p in range(s + 1, e):  # insertion sort of the bucket by the high vertex
            x = slot[p]
            q = p - 1
            while q >= s and hi[slot[q]] > hi[x]:
                slot[q + 1] = slot[q]
                q -= 1
            slot[q + 1] = x
        for p in range(s, e):
            j = slot[p]
            if p == s or hi[j] != edges[count - 1, 1]:
                edges[count, 0], edges[count, 1] = v, hi[j]
                count += 1
            inv[j] = count - 1
    return edges[:count].copy(), inv.reshape(nf, 3)


def areas_of(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f,) triangle areas."""
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


#: Two edges of a triangle whose lengths differ by less than this fraction of the part's
#: size count as equal, and the first of them in the face's order is its longest. Bisection
#: makes such ties itself (a right triangle's children have two edges of half its
#: hypotenuse), and the rounding of the midpoints, not the shape, then chose: the bundled
#: bracket re-exported in mm in float32 (vertices moved by ~1e-8 of the size) came out of
#: the remesh with other triangles than the metre file, so it sampled and planned
#: differently (scripts/twins.py). 1e-6 of the size is ~50 times the float32 rounding of a
#: part's coordinates (~2e-8 of its size) and far below any real difference of two edges.
EDGE_TIE_RTOL = 1e-6
#: A triangle is split when its area exceeds the target by more than this fraction.
AREA_TIE_RTOL = 1e-6


def _longest_edge(v, edges, eid, tie: float) -> np.ndarray:
    """(f,) which edge (0, 1, 2) of each face is its longest: the first of those within
    ``tie`` of the longest (EDGE_TIE_RTOL), so that rounding does not choose."""
    lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)[eid]
    return np.argmax(lengths >= lengths.max(axis=1, keepdims=True) - tie, axis=1)


@numba.njit(cache=True, nogil=True)
def _close_marking(marked, longest, faces_by_edge, first):
    """Rivara's closure of ``marked`` (e,) bool in place: every face that has a marked edge
    gets its longest edge (``longest`` (f,)) marked, until none is left to mark. The faces
    on edge k are ``faces_by_edge[first[k]:first[k + 1]]``. A worklist of the edges newly
    marked: each face is looked at once per marked edge of it, where a pass over every
    face a round took 19,731 passes on a fine CAD export (113,032 triangles, 10 s)."""
    stack = np.flatnonzero(marked).astype(np.int64)
    top = len(stack)
    stack = np.concatenate((stack, np.empty(len(marked), np.int64)))
    while top > 0:
        top -= 1
        k = stack[top]
        for i in range(first[k], first[k + 1]):
            e = longest[faces_by_edge[i]]
            if not marked[e]:
                marked[e] = True
                stack[top] = e
                top += 1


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
    tie = EDGE_TIE_RTOL * float(np.linalg.norm(np.ptp(v, axis=0))) if len(v) else 0.0
    for _ in range(max_rounds):
        big = areas_of(v, f) > target_area * (1.0 + AREA_TIE_RTOL)
        if not np.any(big):
            return v, f, lab
        edges, eid = _edge_ids(f)
        longest_k = _longest_edge(v, edges, eid, tie)
        longest = eid[np.arange(len(f)), longest_k]
        marked = np.zeros(len(edges), bool)
        marked[longest[big]] = True
        _close_marking(marked, longest, *_faces_by_edge(eid, len(edges)))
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
    """Quadric-error decimation to ``target_count`` triangles (libigl's qslim).

    Labels follow each output triangle's birth triangle in the input. Returns (vertices,
    faces, labels); the input itself when it has no more than ``target_count`` triangles.
    """
    import igl

    v = np.asfortranarray(vertices, dtype=np.float64)
    f = np.asfortranarray(faces, dtype=np.int32)
    if len(f) <= target_count:
        return np.asarray(vertices, np.float64), np.asarray(faces, np.int64), labels
    v2, f2, birth, _ = igl.qslim(v, f, int(target_count))
    lab = None if labels is None else np.asarray(labels)[np.asarray(birth)]
    return np.ascontiguousarray(v2), np.ascontiguousarray(f2, dtype=np.int64), lab


def _face_normals(v, f):
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.linalg.norm(c, axis=1, keepdims=True)
    return c / np.where(n > 0, n, 1.0)


def _faces_by_edge(eid: np.ndarray, edges: int) -> tuple[np.ndarray, np.ndarray]:
    """(faces, first): the faces on edge k are ``faces[first[k]:first[k + 1]]``, in face
    order, for the per-face edge ids ``eid`` (f, 3) of ``_edge_ids`` (a counting sort)."""
    return _faces_by_edge_kernel(np.ascontiguousarray(eid, dtype=np.int64).ravel(), edges)


@numba.njit(cache=True, nogil=True)
def _faces_by_edge_kernel(flat, edges):
    first = np.zeros(edges + 1, np.int64)
    for j in range(flat.size):
        first[flat[j] + 1] += 1
    for k in range(edges):
        first[k + 1] += first[k]
    fill = first[:-1].copy()
    faces = np.empty(flat.size, np.int64)
    for j in range(flat.size):
        faces[fill[flat[j]]] = j // 3
        fill[flat[j]] += 1
    return faces, first


def _edge_faces(f) -> np.ndarray:
    """(e, 2) the two faces of each edge of a closed manifold, in ``_edge_ids`` order."""
    edges, eid = _edge_ids(f)
    return _faces_by_edge(eid, len(edges))[0].reshape(-1, 2)


def inverted_faces(v, f) -> np.ndarray:
    """Triangles folded over (a flap): the normal opposes those of two or more of the three
    edge neighbours (dot < -0.5, 120 deg). Needs a closed manifold (two faces per edge)."""
    n = _face_normals(v, f)
    pair = _edge_faces(f)
    opposed = np.einsum("ij,ij->i", n[pair[:, 0]], n[pair[:, 1]]) < -0.5
    count = np.bincount(pair[opposed].ravel(), minlength=len(f))
    return np.nonzero(count >= 2)[0]


def _unfold(v, f, labels, rounds: int = 20):
    """Remove folded flaps (a quadric collapse can leave a few on noisy or sliver-rich
    input: 7 and 17 of 20,000 triangles on the corpus block's dense export and scan, ~80
    at the chamfered corners of its fine CAD export) by collapsing an edge of each, until
    none is left or ``rounds`` have passed."""
    f = np.array(f, dtype=np.int64)
    lab = None if labels is None else np.asarray(labels)
    for _ in range(rounds):
        bad = inverted_faces(v, f)
        if not len(bad):
            break
        alive = np.ones(len(f), bool)
        touched = np.zeros(len(v), bool)
        vf = [[] for _ in range(len(v))]  # vertex -> faces
        for k, tri in enumerate(f):
            for x in tri:
                vf[x].append(k)
        n = _face_normals(v, f)
        flipped = np.zeros(len(f), bool)
        flipped[bad] = True
        for k in bad:
            tri = f[k]
            if not alive[k] or touched[tri].any():
                continue
            # of the six collapses of the flap's edges (b onto a), the one that moves b
            # least off the planes of its unfolded faces, and keeps the surface a manifold
            # (the ends share exactly the two opposite vertices)
            best = None
            for j in range(3):
                for a, b in ((int(tri[j]), int(tri[(j + 1) % 3])), (int(tri[(j + 1) % 3]), int(tri[j]))):
                    fa = [g for g in vf[a] if alive[g]]
                    fb = [g for g in vf[b] if alive[g]]
                    both = [g for g in fa if b in f[g]]
                    ring_a = {int(y) for g in fa for y in f[g]} - {a}
                    ring_b = {int(y) for g in fb for y in f[g]} - {b}
                    if len(both) != 2 or len(ring_a & ring_b) != 2:
                        continue
                    keep = [g for g in fb if g not in both and not flipped[g]]
                    cost = max((abs(float(n[g] @ (v[a] - v[b]))) for g in keep), default=np.inf)
                    if best is None or cost < best[0]:
                        best = (cost, a, b, both, fb, ring_a | ring_b)
            if best is None:
                continue
            _, a, b, both, fb, ring = best
            for g in both:
                alive[g] = False
            for g in fb:
                if alive[g]:
                    f[g][f[g] == b] = a
            touched[list(ring | {a, b})] = True
        if alive.all():
            break
        f, lab = f[alive], None if lab is None else lab[alive]
    used, f = np.unique(f, return_inverse=True)
    return v[used], f.reshape(-1, 3), lab


#: A decimated vertex within this fraction of the size of one flat face of the input is
#: moved onto that face's plane: qslim's placement leaves them 1e-13 off, which tilted
#: small triangles by 1e-9..1e-8 (0.7 % of the flat area of the dense block).
PLANE_SNAP_RTOL = 1e-8
#: Flat faces: coplanar patches (adjacent normals equal to 1e-12) of more than this
#: fraction of the area.
FLAT_FACE_SHARE = 0.01


def _flat_faces(v, f):
    """[(unit normal n, offset d, triangles)] of the input's flat faces: n . x + d = 0."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = _face_normals(v, f)
    area = areas_of(v, f)
    pair = _edge_faces(f)
    same = np.linalg.norm(n[pair[:, 0]] - n[pair[:, 1]], axis=1) <= 1e-12
    g = coo_matrix((np.ones(int(same.sum())), (pair[same, 0], pair[same, 1])),
                   shape=(len(f), len(f)))
    _, patch = connected_components(g, directed=False)
    sums = np.bincount(patch, area)
    out = []
    for k in np.flatnonzero(sums > FLAT_FACE_SHARE * area.sum()):
        tris = np.flatnonzero(patch == k)
        nk = (n[tris] * area[tris, None]).sum(axis=0)
        nk /= np.linalg.norm(nk)
        out.append((nk, -float(np.mean(v[f[tris]].reshape(-1, 3) @ nk)), tris))
    return out


def _snap_to_flat_faces(vd, planes, v, f, size):
    """Move the decimated vertices that lie inside one of the input's flat faces (within
    PLANE_SNAP_RTOL of it, and of no other) exactly onto its plane. A vertex on a crease
    or a corner stays where the decimation put it: moved onto the crease, a sliver along
    it lost its area."""
    tol = PLANE_SNAP_RTOL * size
    near = np.zeros((len(vd), len(planes)), bool)
    for k, (_, _, tris) in enumerate(planes):
        near[:, k] = surface_distance(vd, v, f[tris]) <= tol
    out = vd.copy()
    alone = near.sum(axis=1) == 1
    for k, (normal, offset, _) in enumerate(planes):
        rows = alone & near[:, k]
        out[rows] -= (out[rows] @ normal + offset)[:, None] * normal
    return out


def _decimate_closed(v, f, labels, target):
    """Decimate to ``target`` and, when the result is not a closed manifold (a collapse can
    fold a noisy surface), retry with more triangles left."""
    for t in (target, int(1.4 * target), int(1.9 * target)):
        v2, f2, lab2 = decimate(v, f, t, labels)
        v2, f2, lab2 = _unfold(v2, f2, lab2)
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
            used, f2 = np.unique(f2, return_inverse=True)  # drop collapsed-away vertices
            return v2[used], f2.reshape(-1, 3), lab2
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
    n0, ratio0 = len(f), _ratio(areas)
    steps = []
    # bisection alone when the input is not over-fine; otherwise, or when it would leave
    # more than MAX_TRIANGLES, decimation first, to fewer triangles until it fits
    result = _bisect_within_bounds(v, f, labels) if n0 <= MAX_TRIANGLES else None
    vd, fd, ld = v, f, labels
    planes = None  # the input's flat faces, found once decimation is needed
    size = float(np.linalg.norm(np.ptp(v, axis=0)))
    for target in DECIMATE_TARGETS:
        if result is not None and result[4]:
            break
        vd, fd, ld = _decimate_closed(vd, fd, ld, target)  # each from the last: faster
        if planes is None:
            planes = _flat_faces(v, f)
        vd = _snap_to_flat_faces(vd, planes, v, f, size)
        steps = [f"decimated (quadric error) {n0} -> {len(fd)} triangles"]
        result = _bisect_within_bounds(vd, fd, ld)
    v2, f2, lab2, count, _, n_before = result
    collision = None
    if steps:  # decimated: carry on, from the last mesh, for CoACD
        vc, fc, _ = _decimate_closed(vd, fd, None, COLLISION_TRIANGLES)
        collision = (vc, fc)
    steps.append(
        f"split by longest-edge bisection to area <= A/{count} (rule: {n0} triangles, "
        f"max/median area {ratio0:.3g}; wanted {MIN_TRIANGLES}-{MAX_TRIANGLES} and <= "
        f"{AREA_RATIO_LIMIT:g}): {n_before} -> {len(f2)} triangles, max/median area now "
        f"{_ratio(areas_of(v2, f2)):.3g}"
    )
    return Remeshed(v2, f2, lab2, tuple(steps), collision)


def _bisect_within_bounds(v, f, labels):
    """Bisection to the first target count of _TARGET_STEPS that meets the area ratio
    within MAX_TRIANGLES. Returns (v, f, labels, count, within bounds, input count)."""
    total = float(areas_of(v, f).sum())
    for count in _TARGET_STEPS:
        v2, f2, lab2 = bisect_to_area(v, f, total / count, labels)
        ok = _ratio(areas_of(v2, f2)) <= AREA_RATIO_LIMIT and len(f2) <= MAX_TRIANGLES
        if ok or len(f2) > MAX_TRIANGLES:  # a larger count only adds triangles
            break
    return v2, f2, lab2, count, ok and len(f2) >= MIN_TRIANGLES, len(f)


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


def closest_points(points, vertices, faces):
    """Closest surface points of ``points`` (m, 3) on the surface (vertices, faces), exact:
    libigl's AABB tree over the triangles (long CAD slivers included).

    Returns (closest (m, 3), triangle (m,) int, distance (m,)).
    """
    import igl

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    tree = igl.AABB()
    tree.init(v, f)
    d2, which, where = tree.squared_distance(v, f, p)
    return np.asarray(where), np.asarray(which, dtype=np.int64), np.sqrt(np.asarray(d2))


def surface_distance(points, vertices, faces) -> np.ndarray:
    """Distance from each point (m, 3) to the surface (see :func:`closest_points`)."""
    return closest_points(points, vertices, faces)[2]


def hausdorff(va, fa, vb, fb, max_points: int | None = 20_000, seed: int = 0) -> float:
    """Symmetric Hausdorff distance between two surfaces, measured exactly from the
    vertices, edge midpoints and centroids of each (a seeded sample of ``max_points`` of
    them per side when there are more) to the other surface."""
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
