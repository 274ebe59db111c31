"""The paper's surface sampling: hand-worked example, the V-then-U rule, a scalar reference."""

from __future__ import annotations

from collections import deque

import numpy as np

from fixverify.geometry.mesh import part_from_arrays
from fixverify.geometry.sampling import SurfaceSampler, _below, random_sequence, surface_sequence
from fixverify.shapes import octahedron


def bfs(neighbors, s):
    d = np.full(len(neighbors), -1)
    d[s] = 0
    q = deque([s])
    while q:
        t = q.popleft()
        for u in neighbors[t]:
            if d[u] < 0:
                d[u] = d[t] + 1
                q.append(u)
    return d


def reference_sequence(neighbors, seed):
    """Plain-Python transcription of the paper's steps 1-7, with the same random stream."""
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
        best_v = v[cand].max()
        cand = cand[v[cand] == best_v]
        best_u = u[cand].max()
        cand = cand[u[cand] == best_u]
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
    s = SurfaceSampler(nb, seed=3)
    first = s.take(1)[0]
    d = bfs(nb, first)
    assert sorted(d.tolist()) == [0, 1, 1, 1, 2, 2, 2, 3]
    second = s.take(1)[0]
    assert d[second] == 3
    np.testing.assert_array_equal(s._v, d)  # V and U so far: distances from the first
    third = s.take(1)[0]  # chosen with V = d(a) + d(abar), U = min of the two
    np.testing.assert_array_equal(s._v, d + bfs(nb, second))
    rest = ~s._visited.astype(bool)
    rest[third] = True
    assert set(s._v[rest].tolist()) == {3}
    assert set(s._u[rest].tolist()) == {1}
    fourth = s.take(1)[0]
    assert bfs(nb, third)[fourth] == 3  # V = 6 only at the antipode of the third


def test_sequence_matches_scalar_reference(small_cube):
    for seed in (0, 1, 7):
        np.testing.assert_array_equal(
            surface_sequence(small_cube, seed=seed), reference_sequence(small_cube.neighbors, seed)
        )


def test_v_then_u_rule_at_every_step(small_cube):
    nb = small_cube.neighbors
    seq = surface_sequence(small_cube, count=300, seed=5)
    dist = np.array([bfs(nb, int(t)) for t in seq])
    visited = np.zeros(len(nb), bool)
    visited[seq[0]] = True
    for k in range(1, len(seq)):
        v = dist[:k].sum(axis=0)
        u = dist[:k].min(axis=0)
        cand = ~visited
        assert v[seq[k]] == v[cand].max(), k
        tied = cand & (v == v[seq[k]])
        assert u[seq[k]] == u[tied].max(), k
        visited[seq[k]] = True


def test_sequence_is_a_permutation_and_lazy_equals_whole(small_cube):
    whole = surface_sequence(small_cube, seed=2)
    assert sorted(whole.tolist()) == list(range(small_cube.triangle_count))
    s = SurfaceSampler(small_cube.neighbors, seed=2)
    parts = [s.take(1), s.take(6), s.take(500), s.take(10**6), s.take(5)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_seed_decides_sequence(small_cube):
    a = surface_sequence(small_cube, count=50, seed=0)
    np.testing.assert_array_equal(a, surface_sequence(small_cube, count=50, seed=0))
    assert not np.array_equal(a, surface_sequence(small_cube, count=50, seed=1))


def test_second_sample_is_farthest_from_first(small_cube):
    seq = surface_sequence(small_cube, count=2, seed=4)
    d = bfs(small_cube.neighbors, int(seq[0]))
    assert d[seq[1]] == d.max()


def test_random_baseline_is_a_seeded_permutation(small_cube):
    r = random_sequence(small_cube, seed=3)
    assert sorted(r.tolist()) == list(range(small_cube.triangle_count))
    np.testing.assert_array_equal(r, random_sequence(small_cube, seed=3))
