"""The paper's deterministic, uniform sampling of a surface's triangles (section II-A).

Distances are hop counts in the dual graph (triangles adjacent across an edge). For every
triangle we keep V (sum of distances to every sampled triangle) and U (distance to the
nearest sampled one). The first sample is random (seeded). Three orders:

* ``"farthest"`` (default): the unvisited triangle of highest U, ties by highest V,
  remaining ties uniformly at random. This is the paper's sentence ("the triangle of the
  mesh that is the farthest from all the previous triangles") and its Fig. 2, and it
  reproduces the paper's published cube results (docs/conventions.md, docs/paper.md).
* ``"literal"``: highest V first, ties by U, as the text's Steps 3-4 read. It piles samples
  on edges and corners (V peaks where triangles are far from everything on average).
* ``"fps"``: farthest-point sampling, highest U with ties at random (no V). U only ever
  falls, so each step is a breadth-first search pruned where the new distance no longer
  lowers U, and the arg-max is kept in a bucket queue: a shrinking part of the mesh is
  touched as samples accumulate, instead of all of it.

``farthest`` and ``literal`` need V, the sum of every distance, so each of their steps is
one breadth-first search from the newest sample over the whole mesh, fused with the V/U
update and the arg-max scan into a single compiled pass.
"""

from __future__ import annotations

import threading

import numba
import numpy as np

from ..errors import OptionError

__all__ = ["ORDERS", "SharedSequence", "SurfaceSampler", "random_sequence", "surface_sequence"]

#: Sampling orders (module doc); the first is the default.
ORDERS = ("farthest", "literal", "fps")

_U_INF = (1 << 21) - 1  # 'no sample yet': above any hop distance (U_BITS below)


@numba.njit(cache=True)
def _splitmix(state):
    """Advance the 64-bit SplitMix state (1,) uint64 and return a uint64 draw."""
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def _below(state, n):
    """Uniform integer in [0, n) from the SplitMix stream (n << 2**64: bias negligible)."""
    return np.int64(_splitmix(state) % np.uint64(n))


@numba.njit(cache=True, nogil=True)
def _bfs(neighbors, source, dist, queue, branch_free):
    """Hop distances from ``source`` into ``dist`` (all entries must be -1 on entry);
    ``queue`` holds at least one more entry than there are triangles.

    ``branch_free``: every neighbour is written at the queue's tail, and the tail moves on
    only for a new one; else a branch on whether it is new. The distances are the same.
    Whether a neighbour is new is a coin flip to the branch predictor on most meshes: the
    branch-free search took 0.6-0.7 of the other's time in paper-mode plans of four corpus
    parts, but 1.4 of it on the bundled cube, whose regular numbering the predictor learns
    (:func:`_pick_bfs` times both; the flag is loop-invariant, so each is its own loop).
    """
    dist[source] = 0
    queue[0] = source
    head = 0
    tail = 1
    while head < tail:
        t = queue[head]
        head += 1
        d1 = dist[t] + 1
        for k in range(3):
            s = neighbors[t, k]
            ds = dist[s]
            if branch_free:
                new = ds < 0
                dist[s] = d1 if new else ds
                queue[tail] = s
                tail += np.int64(new)
            elif ds < 0:
                dist[s] = d1
                queue[tail] = s
                tail += 1
    return tail


#: meshes smaller than this search branch-free without timing the two loops
_PICK_BFS_MIN = 4096


def _pick_bfs(neighbors, queue) -> bool:
    """Whether :func:`_bfs` is the faster branch-free (True) or branching on this mesh:
    each timed on searches from five sources spread over the numbering (one source
    searched again would teach the predictor its branches), the least of two rounds.
    Only the speed depends on the choice: both give the same distances, so a plan does
    not."""
    import time

    n = neighbors.shape[0]
    if n < _PICK_BFS_MIN:
        return True
    dist = np.full(n, -1, np.int32)
    best = [np.inf, np.inf]
    for r in range(2):
        for k, branch_free in enumerate((True, False)):
            t = time.perf_counter()
            for i in range(5):
                _bfs(neighbors, (n * (2 * i + r)) // 10, dist, queue, branch_free)
                dist[:] = -1
            best[k] = min(best[k], time.perf_counter() - t)
    return best[0] <= best[1]


#: (V, U) are packed into one int64 key: V < 2**41 and U < 2**21 hold for any mesh this
#: tool accepts (U <= hop diameter, V <= samples x diameter). ``literal`` puts V above U,
#: ``farthest`` U above V.
_U_BITS = 21
_V_BITS = 41
_VISITED = np.int64(1) << np.int64(62)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _advance(neighbors, v_sum, u_min, dist, queue, key, rng, current, out, count, u_first,
             branch_free):
    """Append ``count`` samples to ``out``; ``current`` is the newest sample so far.

    All arrays are the sampler's state, updated in place; ``dist`` is all -1 between
    calls. Returns the newest sample. Per step: one BFS (the irregular part, kept tight),
    then one branch-free linear pass that folds the distances into V and U, resets
    ``dist`` and builds the key of every triangle ((U, V) when ``u_first``, else (V, U);
    visited ones pushed far below any other), then the largest key; ties are resolved
    uniformly at random by counting them and drawing one. The visited triangles are those
    of U = 0 (only a sample is at no distance from a sample): no flag to read.
    ``branch_free`` chooses :func:`_bfs`'s loop.
    """
    n = neighbors.shape[0]
    for step in range(count):
        _bfs(neighbors, current, dist, queue, branch_free)
        best = np.int64(-(np.int64(1) << np.int64(62)))
        for i in range(n):
            d = dist[i]
            dist[i] = -1
            v = v_sum[i] + d
            v_sum[i] = v
            u32 = min(u_min[i], d)
            u_min[i] = u32
            u = np.int64(u32)
            if u_first:
                k = ((u << _V_BITS) | v) - np.int64(u32 == 0) * _VISITED
            else:
                k = ((v << _U_BITS) | u) - np.int64(u32 == 0) * _VISITED
            key[i] = k
            best = max(best, k)
        if best < 0:
            return current  # everything visited
        ties = 0
        for i in range(n):
            ties += key[i] == best
        pick = _below(rng, ties) if ties > 1 else 0
        chosen = -1
        for i in range(n):
            if key[i] == best:
                if pick == 0:
                    chosen = i
                    break
                pick -= 1
        out[step] = chosen
        current = chosen
    return current


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _fps_init(neighbors, first, u, order, pos, start, queue):
    """State of the ``fps`` order after its first sample: U = hop distance from ``first``,
    and the triangles counting-sorted by U into ``order`` (bucket k is
    ``order[start[k]:start[k + 1]]``; ``pos`` inverts ``order``)."""
    n = neighbors.shape[0]
    for i in range(n):
        u[i] = -1
    _bfs(neighbors, first, u, queue, True)
    for k in range(start.shape[0]):
        start[k] = 0
    for i in range(n):
        start[u[i] + 1] += 1
    for k in range(1, start.shape[0]):
        start[k] += start[k - 1]
    fill = start.copy()
    for i in range(n):
        k = u[i]
        order[fill[k]] = i
        pos[i] = fill[k]
        fill[k] += 1


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _fps_lower(i, new, u, order, pos, start):
    """Lower U of triangle ``i`` to ``new``, one bucket at a time: swap it with the first
    member of its bucket and move that bucket's start past it (O(1) a bucket)."""
    k = u[i]
    while k > new:
        j = start[k]
        other = order[j]
        pi = pos[i]
        order[j] = i
        order[pi] = other
        pos[i] = j
        pos[other] = pi
        start[k] = j + 1
        k -= 1
    u[i] = new


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _fps_advance(neighbors, u, order, pos, start, queue, rng, out, count):
    """Append ``count`` samples of the ``fps`` order to ``out``; returns how many.

    The next sample is drawn uniformly from the highest non-empty bucket (samples sit in
    bucket 0, so the highest is unvisited while any triangle is). Its BFS only continues
    through triangles whose U it lowers: a triangle whose U does not fall is at least as
    close to an older sample, and so is everything behind it.
    """
    n = neighbors.shape[0]
    for step in range(count):
        kmax = u[order[n - 1]]
        if kmax == 0:
            return step  # everything visited
        lo = start[kmax]
        ties = n - lo
        pick = lo + (_below(rng, ties) if ties > 1 else 0)
        chosen = order[pick]
        out[step] = chosen
        _fps_lower(chosen, 0, u, order, pos, start)
        queue[0] = chosen
        head = 0
        tail = 1
        while head < tail:
            t = queue[head]
            head += 1
            d1 = u[t] + 1
            for k in range(3):
                s = neighbors[t, k]
                if d1 < u[s]:
                    _fps_lower(s, d1, u, order, pos, start)
                    queue[tail] = s
                    tail += 1
    return count


class SurfaceSampler:
    """Lazy producer of the surface sequence: ``take(k)`` returns the next k triangles.

    Parameters
    ----------
    neighbors : (f, 3) int
        Dual graph of a closed mesh (``Part.neighbors``).
    seed : int
        Seeds the first triangle and every tie-break.
    order : {"farthest", "literal", "fps"}
        Which triangle comes next (module doc).
    """

    def __init__(self, neighbors, seed: int = 0, order: str = "farthest"):
        nb = np.ascontiguousarray(neighbors, dtype=np.int32)
        if nb.ndim != 2 or nb.shape[1] != 3 or nb.shape[0] == 0:
            raise ValueError(f"neighbors must have shape (f, 3), got {nb.shape}")
        if order not in ORDERS:
            raise OptionError(f"order={order!r}: choose one of {', '.join(ORDERS)}")
        self._nb = nb
        self.order = order
        n = nb.shape[0]
        self._queue = np.empty(n + 1, np.int32)  # _bfs writes one past the last
        self._rng = np.array([np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF)], dtype=np.uint64)
        self._current = -1
        self.produced = 0
        if order == "fps":
            self._u = np.empty(n, np.int32)
            self._order = np.empty(n, np.int32)
            self._pos = np.empty(n, np.int32)
            self._start = np.zeros(n + 2, np.int32)
        else:
            self._v = np.zeros(n, np.int64)
            self._u = np.full(n, _U_INF, np.int32)
            self._key = np.empty(n, np.int64)
            self._dist = np.full(n, -1, np.int32)
            self._branch_free = None  # which BFS: timed at the first step (_pick_bfs)

    @property
    def size(self) -> int:
        return int(self._nb.shape[0])

    def take(self, k: int) -> np.ndarray:
        """The next ``min(k, remaining)`` triangles of the sequence, (k,) int64."""
        k = max(0, min(int(k), self.size - self.produced))
        out = np.empty(k, np.int64)
        if k == 0:
            return out
        start = 0
        if self._current < 0:
            first = int(_below(self._rng, self.size))
            self._current = first
            out[0] = first
            start = 1
            if self.order == "fps":
                _fps_init(self._nb, first, self._u, self._order, self._pos, self._start,
                          self._queue)
        if k > start:
            if self.order == "fps":
                _fps_advance(self._nb, self._u, self._order, self._pos, self._start,
                             self._queue, self._rng, out[start:], k - start)
            else:
                if self._branch_free is None:
                    self._branch_free = _pick_bfs(self._nb, self._queue)
                self._current = _advance(
                    self._nb, self._v, self._u, self._dist, self._queue,
                    self._key, self._rng, self._current, out[start:], k - start,
                    self.order == "farthest", self._branch_free,
                )
        self.produced += k
        return out


class SharedSequence:
    """One surface sequence made once and read by many: each :meth:`reader` is a ``take(k)``
    from its first triangle, and what one reader made the others read back instead of
    sampling it again (each pin radius a plan tries searches the same sequence, and in paper
    mode each visit of it is a search over the whole mesh). The triangles are those of one
    :class:`SurfaceSampler`, so a reader gives what a fresh sampler gives; readers may run
    in threads.

    Examples
    --------
    >>> from fixverify.shapes import cube
    >>> from fixverify.geometry.mesh import part_from_arrays
    >>> part = part_from_arrays(*cube(10), remesh="never")
    >>> shared = SharedSequence(part.neighbors, seed=0)
    >>> a, b = shared.reader(), shared.reader()
    >>> first = a(30)
    >>> bool((b(10).tolist() + b(20).tolist()) == first.tolist())
    True
    >>> bool(first.tolist() == SurfaceSampler(part.neighbors, 0).take(30).tolist())
    True
    """

    def __init__(self, neighbors, seed: int = 0, order: str = "farthest"):
        self._sampler = SurfaceSampler(neighbors, seed, order)
        self._made = np.empty(64, np.int64)  # grows by doubling; the first _sampler.produced
        self._lock = threading.Lock()

    def _upto(self, end: int) -> np.ndarray:
        """The first ``end`` triangles (at most the mesh's), sampling what is not made yet."""
        with self._lock:
            have = self._sampler.produced
            if end > have:
                if end > len(self._made):
                    grown = np.empty(max(end, 2 * len(self._made)), np.int64)
                    grown[:have] = self._made[:have]
                    self._made = grown
                self._made[have:end] = self._sampler.take(end - have)
            return self._made

    def reader(self):
        """``take(k)``: the next ``min(k, remaining)`` triangles of the sequence, from the
        first, (k,) int64 (a fresh array)."""
        pos = 0
        size = self._sampler.size

        def take(k: int) -> np.ndarray:
            nonlocal pos
            end = min(pos + max(0, int(k)), size)
            out = self._upto(end)[pos:end].copy()
            pos = end
            return out

        return take


def surface_sequence(mesh, count: int | None = None, seed: int = 0,
                     order: str = "farthest") -> np.ndarray:
    """The paper's deterministic sampling sequence of a mesh's triangles.

    Parameters
    ----------
    mesh : Part, path, or (f, 3) int neighbours array
        A part (``fixverify.load_part``), a mesh file, or a dual graph.
    count : int, optional
        How many triangles; default all.
    seed : int
        First triangle and tie-breaks.
    order : {"farthest", "literal", "fps"}
        ``farthest`` (U first, ties by V: the paper's published results), ``literal`` (V
        first, as the text's Steps 3-4 read) or ``fps`` (U only, ties at random, pruned).

    Returns
    -------
    (k,) int64
        Triangle indices in sampling order, without repetition.

    Examples
    --------
    >>> import numpy as np
    >>> from fixverify import surface_sequence
    >>> from fixverify.geometry.mesh import part_from_arrays
    >>> from fixverify.shapes import cube
    >>> part = part_from_arrays(*cube(10), remesh="never")
    >>> seq = surface_sequence(part, count=50, seed=0)
    >>> len(seq), len(np.unique(seq))
    (50, 50)
    """
    nb = _neighbors_of(mesh)
    n = nb.shape[0]
    if count is None:
        count = n
    if int(count) < 0:
        raise OptionError(f"count must be >= 0, got {count}")
    return SurfaceSampler(nb, seed, order).take(min(int(count), n))


def random_sequence(mesh, count: int | None = None, seed: int = 0) -> np.ndarray:
    """Uniformly random order of the triangles: the baseline the paper compares against.

    Same parameters and return as :func:`surface_sequence`.
    """
    n = _neighbors_of(mesh).shape[0]
    if count is None:
        count = n
    return np.random.default_rng(seed).permutation(n)[: int(count)].astype(np.int64)


def _neighbors_of(mesh) -> np.ndarray:
    from .mesh import Part, load_part

    if isinstance(mesh, Part):
        return mesh.neighbors
    if isinstance(mesh, np.ndarray):
        return mesh
    return load_part(mesh).neighbors
