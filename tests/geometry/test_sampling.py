"""The paper's surface sampling: hand-worked example, each order's rule, a scalar reference, coverage."""

from __future__ import annotations

import numpy as np
import pytest

from fixverify.errors import OptionError
from fixverify.geometry.mesh import part_from_arrays
from fixverify.geometry.sampling import (
    ORDERS,
    SharedSequence,
    SurfaceSampler,
    _below,
    random_sequence,
    surface_sequence,
)
from fixverify.shapes import cube, octahedron

_GRAPHS: dict = {}


def bfs(neighbors, s):
    """Hop distances from triangle ``s`` over the dual graph, -1 where unreachable:
    scipy's breadth-first search (independent of the sampler's numba BFS), on a sparse
    graph made once per neighbour table."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    held = _GRAPHS.get(id(neighbors))
    if held is None or held[0] is not neighbors:
        n = len(neighbors)
        rows = np.repeat(np.arange(n), [len(x) for x in neighbors])
        cols = np.concatenate([np.asarray(x, dtype=np.int64) for x in neighbors])
        keep = cols >= 0
        graph = csr_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(n, n))
        held = _GRAPHS[id(neighbors)] = (neighbors, graph)
    d = shortest_path(held[1], indices=int(s), unweighted=True, directed=True)
    return np.where(np.isinf(d), -1, d).astype(np.int64)


def reference_sequence(neighbors, seed, order="literal"):
    """Plain-Python transcription of the paper's steps 1-7, with the same random stream.

    ``literal``: highest V, then highest U; ``farthest``: highest U, then highest V."""
    n = len(neighbors)
    rng = np.array([np.uint64(seed)], dtype=np.uint64)
    v = np.zeros(n, np.int64)
    u = np.full(n, 1 << 40)
    visited = np.zeros(n, bool)
    cur = int(_below(rng, n))
    visited[cur] = True
    out = [cur]
    while len(out) < n:
        d = bfs(neighbors, cur)
        v += d
        u = np.minimum(u, d)
        cand = np.nonzero(~visited)[0]
        for key in ((v, u) if order == "literal" else (u, v)):
            cand = cand[key[cand] == key[cand].max()]
        cur = int(cand[_below(rng, len(cand))]) if len(cand) > 1 else int(cand[0])
        visited[cur] = True
        out.append(cur)
    return np.array(out)


def test_octahedron_worked_by_hand():
    # The dual graph of an octahedron is the 3-cube: from any face, 3 faces at distance 1,
    # 3 at distance 2 and the opposite face at 3. After sampling face a, V = U = d(a, .), so
    # the second sample is the unique face at distance 3, the antipode of a. Then every
    # other face has V = 3 and U = 1 (d(a,x) + d(abar,x) = 3): a pure tie, broken at random.
    v, f = octahedron()
    part = part_from_arrays(v, f, remesh="never")
    nb = part.neighbors
    s = SurfaceSampler(nb, seed=3, order="literal")
    first = s.take(1)[0]
    d = bfs(nb, first)
    assert sorted(d.tolist()) == [0, 1, 1, 1, 2, 2, 2, 3]
    second = s.take(1)[0]
    assert d[second] == 3
    np.testing.assert_array_equal(s._v, d)  # V and U so far: distances from the first
    third = s.take(1)[0]  # chosen with V = d(a) + d(abar), U = min of the two
    np.testing.assert_array_equal(s._v, d + bfs(nb, second))
    rest = s._u != 0  # every triangle but the samples BFS'd from (U = 0: first, second)
    rest[third] = True
    assert set(s._v[rest].tolist()) == {3}
    assert set(s._u[rest].tolist()) == {1}
    fourth = s.take(1)[0]
    assert bfs(nb, third)[fourth] == 3  # V = 6 only at the antipode of the third


@pytest.mark.slow
@pytest.mark.parametrize("order", ["literal", "farthest"])
def test_sequence_matches_scalar_reference(small_cube, order):
    for seed in (0, 1, 7):
        np.testing.assert_array_equal(
            surface_sequence(small_cube, seed=seed, order=order),
            reference_sequence(small_cube.neighbors, seed, order),
        )


def _distances(neighbors, seq):
    return np.array([bfs(neighbors, int(t)) for t in seq])


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("mesh", ["cube", "sausage"])
def test_order_rule_at_every_step(small_cube, small_sausage, order, mesh):
    part = small_cube if mesh == "cube" else small_sausage
    nb = part.neighbors
    seq = surface_sequence(part, count=300, seed=5, order=order)
    dist = _distances(nb, seq)
    visited = np.zeros(len(nb), bool)
    visited[seq[0]] = True
    for k in range(1, len(seq)):
        v = dist[:k].sum(axis=0)
        u = dist[:k].min(axis=0)
        cand = ~visited
        first, second = (v, u) if order == "literal" else (u, v)
        assert first[seq[k]] == first[cand].max(), (order, k)
        if order != "fps":  # fps breaks U ties at random, without V
            tied = cand & (first == first[seq[k]])
            assert second[seq[k]] == second[tied].max(), (order, k)
        visited[seq[k]] = True


def _covering_radius(neighbors, seq, k):
    """Largest hop distance from any triangle to its nearest of the first k samples."""
    return int(_distances(neighbors, seq[:k]).min(axis=0).max())


@pytest.mark.slow
@pytest.mark.parametrize("mesh", ["cube", "sausage", "irregular"])
def test_farthest_covers_no_worse_than_random(small_cube, small_sausage, mesh):
    if mesh == "irregular":
        part = part_from_arrays(*cube(10, diagonals="random", seed=2), remesh="never")
    else:
        part = small_cube if mesh == "cube" else small_sausage
    nb = part.neighbors
    for seed in (0, 1):
        far = surface_sequence(part, count=200, seed=seed, order="farthest")
        fps = surface_sequence(part, count=200, seed=seed, order="fps")
        rnd = random_sequence(part, count=200, seed=seed)
        for k in (10, 30, 100, 200):
            r_rand = _covering_radius(nb, rnd, k)
            assert _covering_radius(nb, far, k) <= r_rand, (mesh, seed, k)
            assert _covering_radius(nb, fps, k) <= r_rand, (mesh, seed, k)


def test_literal_covers_worse_than_farthest(small_cube):
    # the reason the order matters: V first leaves triangles far from every sample
    nb = small_cube.neighbors
    lit = surface_sequence(small_cube, count=100, seed=0, order="literal")
    far = surface_sequence(small_cube, count=100, seed=0, order="farthest")
    assert _covering_radius(nb, lit, 100) > 2 * _covering_radius(nb, far, 100)


def test_unknown_order_is_refused(small_cube):
    with pytest.raises(OptionError, match="order"):
        surface_sequence(small_cube, count=5, order="spiral")


@pytest.mark.parametrize("order", ORDERS)
def test_sequence_is_a_permutation_and_lazy_equals_whole(small_cube, order):
    whole = surface_sequence(small_cube, seed=2, order=order)
    assert sorted(whole.tolist()) == list(range(small_cube.triangle_count))
    s = SurfaceSampler(small_cube.neighbors, seed=2, order=order)
    parts = [s.take(1), s.take(6), s.take(500), s.take(10**6), s.take(5)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


@pytest.mark.parametrize("order", ORDERS)
def test_readers_of_a_shared_sequence_each_read_the_whole_sequence(small_cube, order):
    # readers interleaved, in other chunks, one from threads: each gets what a fresh
    # sampler gives, from the first triangle to the last, and nothing after it
    from concurrent.futures import ThreadPoolExecutor

    whole = surface_sequence(small_cube, seed=2, order=order)
    shared = SharedSequence(small_cube.neighbors, seed=2, order=order)
    a, b = shared.reader(), shared.reader()
    got_a, got_b = [a(7)], [b(1), b(300)]
    got_a.append(a(10**6))
    got_b.append(b(10**6))
    assert len(a(5)) == 0
    np.testing.assert_array_equal(np.concatenate(got_a), whole)
    np.testing.assert_array_equal(np.concatenate(got_b), whole)

    fresh = SharedSequence(small_cube.neighbors, seed=2, order=order)

    def read_fresh(chunk):
        take = fresh.reader()
        return np.concatenate([take(chunk) for _ in range(len(whole) // chunk + 1)])

    with ThreadPoolExecutor(4) as pool:
        for seq in pool.map(read_fresh, (1, 13, 64, 999)):
            np.testing.assert_array_equal(seq, whole)


@pytest.mark.parametrize("order", ORDERS)
def test_seed_decides_sequence(small_cube, order):
    a = surface_sequence(small_cube, count=50, seed=0, order=order)
    np.testing.assert_array_equal(a, surface_sequence(small_cube, count=50, seed=0, order=order))
    assert not np.array_equal(a, surface_sequence(small_cube, count=50, seed=1, order=order))


@pytest.mark.parametrize("order", ORDERS)
def test_second_sample_is_farthest_from_first(small_cube, order):
    seq = surface_sequence(small_cube, count=2, seed=4, order=order)
    d = bfs(small_cube.neighbors, int(seq[0]))
    assert d[seq[1]] == d.max()


def test_random_baseline_is_a_seeded_permutation(small_cube):
    r = random_sequence(small_cube, seed=3)
    assert sorted(r.tolist()) == list(range(small_cube.triangle_count))
    np.testing.assert_array_equal(r, random_sequence(small_cube, seed=3))


@pytest.mark.parametrize("order", ["farthest", "literal"])
def test_either_bfs_gives_the_same_sequence(order):
    # the sampler times a branch-free BFS against a branching one and keeps the faster
    # (_pick_bfs): the distances, and so the sequence, must not depend on which it keeps
    from fixverify.geometry.sampling import _bfs

    part = part_from_arrays(*cube(10))  # remeshed: 21,168 triangles, above _PICK_BFS_MIN
    nb = np.ascontiguousarray(part.neighbors, dtype=np.int32)
    queue = np.empty(len(nb) + 1, np.int32)
    for s in (0, len(nb) // 3, len(nb) - 1):
        a, b = np.full(len(nb), -1, np.int32), np.full(len(nb), -1, np.int32)
        assert _bfs(nb, s, a, queue, True) == _bfs(nb, s, b, queue, False) == len(nb)
        np.testing.assert_array_equal(a, bfs(nb, s))
        np.testing.assert_array_equal(b, a)
    seqs = []
    for branch_free in (True, False):
        s = SurfaceSampler(nb, seed=5, order=order)
        s._branch_free = branch_free
        seqs.append(np.concatenate([s.take(1), s.take(150), s.take(149)]))
    np.testing.assert_array_equal(seqs[0], seqs[1])
    assert len(np.unique(seqs[0])) == 300
