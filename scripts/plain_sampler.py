"""The baseline that scripts/bench.py times fixverify against: the paper's method on an STL,
written the plain way.

    python scripts/plain_sampler.py fixverify/scenes/cube.stl

Every visit runs one breadth-first search from the newest sample over the whole dual graph
(compiled with numba: a textbook queue), then numpy folds the distances into V (their sum)
and U (the nearest sample) and takes the unvisited triangle of highest V, ties by U (the
paper's Steps 3-4 as written; the first tie in index order). The replacement rule is the
paper's eq. (1): the contact whose wrench direction is closest to the new one is swapped
when Q does not fall, Q evaluated exactly by fixverify's compiled 7-set evaluator (so this
baseline measures the sampler and the loop, not the Q evaluation, which bench.py compares
with qhull separately). No pins, no early stop: every triangle is visited. It prints Q and
the seconds of the run after loading.
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
import trimesh

from fixverify.geometry.wrench import _quality7


@numba.njit(cache=True)
def bfs(neighbors, source):
    """Hop distances (n,) int64 from ``source`` in the graph of ``neighbors`` (n, 3)."""
    n = neighbors.shape[0]
    dist = np.full(n, -1, np.int64)
    queue = np.empty(n, np.int64)
    dist[source] = 0
    queue[0] = source
    head, tail = 0, 1
    while head < tail:
        t = queue[head]
        head += 1
        for k in range(3):
            s = neighbors[t, k]
            if dist[s] < 0:
                dist[s] = dist[t] + 1
                queue[tail] = s
                tail += 1
    return dist


def dual_graph(mesh: trimesh.Trimesh) -> np.ndarray:
    """(n, 3) int64: the three triangles across each triangle's edges."""
    adj = mesh.face_adjacency
    nb = np.full((len(mesh.faces), 3), -1, np.int64)
    fill = np.zeros(len(mesh.faces), np.int64)
    for a, b in adj:
        nb[a, fill[a]] = b
        fill[a] += 1
        nb[b, fill[b]] = a
        fill[b] += 1
    return nb


def run(mesh: trimesh.Trimesh, seed: int = 0) -> float:
    """The paper's process over every triangle; returns Q of the final seven."""
    nb = dual_graph(mesh)
    n = len(nb)
    c = mesh.triangles_center
    inward = -mesh.face_normals
    ref = mesh.center_mass
    rho = np.max(np.linalg.norm(mesh.vertices - ref, axis=1))
    wall = np.hstack([inward, np.cross(c - ref, inward) / rho])
    v_sum = np.zeros(n, np.int64)
    u_min = np.full(n, np.iinfo(np.int64).max)
    visited = np.zeros(n, bool)
    current = int(np.random.default_rng(seed).integers(n))
    cur = []
    q = -np.inf
    for _ in range(n):
        visited[current] = True
        if len(cur) < 7:
            cur.append(current)
            if len(cur) == 7:
                q = _quality7(np.ascontiguousarray(wall[cur]))
        else:
            w = wall[cur]
            wj = wall[current]
            cos = (w @ wj) / np.linalg.norm(w, axis=1)
            i = int(np.argmax(cos))
            trial = w.copy()
            trial[i] = wj
            qn = _quality7(trial)
            if qn >= q:
                cur[i], q = current, qn
        if visited.all():
            break
        dist = bfs(nb, current)
        v_sum += dist
        np.minimum(u_min, dist, out=u_min)
        key = np.where(visited, -1, v_sum)
        best = key.max()
        ties = np.nonzero(key == best)[0]
        current = int(ties[np.argmax(u_min[ties])])
    return q


def main(argv=None) -> int:
    path = (argv if argv is not None else sys.argv[1:])[0]
    mesh = trimesh.load(path, force="mesh")
    t = time.perf_counter()
    q = run(mesh)
    print(f"Q {q:.6f}; {len(mesh.faces)} triangles visited in {time.perf_counter() - t:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
