"""Parametric test parts: the bundled scenes and small meshes for tests and benchmarks.

All functions return ``(vertices (v, 3) float, faces (f, 3) int)``, closed, outward,
deterministic (the same arrays on every run), so ``scripts/make_scenes.py`` rebuilds the
files in ``fixverify/scenes/`` byte for byte.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["bracket", "cube", "octahedron", "sausage", "stl_bytes", "torus"]

HEADER = b"fixverify scenes/make_scenes.py".ljust(80, b" ")


def stl_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL of a triangle mesh, deterministic (fixed header, float32, attr 0)."""
    tri = vertices[faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)  # zero-area: normal 0
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = n
    rec["v"] = tri
    return HEADER + struct.pack("<I", len(faces)) + rec.tobytes()


def _orient_outward(vertices, faces):
    tri = vertices[faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    return faces if vol > 0 else faces[:, ::-1].copy()


def cube(n: int = 42, side: float = 1.0, diagonals: str = "same", seed: int = 0):
    """Cube surface, each face an n x n grid of squares split into two triangles.

    ``diagonals="same"`` splits every square along the same diagonal (the bundled cube);
    ``"random"`` picks each square's diagonal at random (seeded), a less regular mesh.
    """
    rng = np.random.default_rng(seed)
    verts, faces = [], []
    g = np.linspace(-0.5, 0.5, n + 1) * side
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = np.meshgrid(g, g, indexing="ij")
            pts = np.zeros((n + 1, n + 1, 3))
            a1, a2 = [a for a in range(3) if a != axis]
            pts[..., axis] = sign * 0.5 * side
            pts[..., a1] = u
            pts[..., a2] = v
            base = sum(len(x) for x in verts)
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + base
            q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1)
            q = q.reshape(-1, 4)
            f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
            if diagonals == "random":
                flip = np.tile(rng.random(len(q)) < 0.5, 2)
                other = np.concatenate([q[:, [0, 1, 3]], q[:, [1, 2, 3]]])
                f = np.where(flip[:, None], other, f)
            # outward: normal of (u, v) grid is +axis for this a1<a2 order when sign > 0
            nrm = np.cross(pts.reshape(-1, 3)[f[0, 1] - base] - pts.reshape(-1, 3)[f[0, 0] - base],
                           pts.reshape(-1, 3)[f[0, 2] - base] - pts.reshape(-1, 3)[f[0, 0] - base])
            if nrm[axis] * sign < 0:
                f = f[:, ::-1]
            verts.append(pts.reshape(-1, 3))
            faces.append(f)
    v = np.concatenate(verts)
    f = np.concatenate(faces)
    uniq, inv = np.unique(v, axis=0, return_inverse=True)
    return uniq, inv.reshape(-1)[f]


def _zip_rings(a_idx, a_theta, b_idx, b_theta):
    """Triangulate the band between two closed rings ordered by angle in [0, 2 pi).

    A ring of one vertex (a pole) takes no steps: the band is then a fan.
    """
    tris = []
    na, nb = len(a_idx), len(b_idx)
    steps_a = na if na > 1 else 0
    steps_b = nb if nb > 1 else 0
    i = j = 0
    while i < steps_a or j < steps_b:
        ta = a_theta[i + 1] if i + 1 < na else 2 * np.pi
        tb = b_theta[j + 1] if j + 1 < nb else 2 * np.pi
        if i < steps_a and (j >= steps_b or ta <= tb):
            tris.append((a_idx[i % na], a_idx[(i + 1) % na], b_idx[j % nb]))
            i += 1
        else:
            tris.append((a_idx[i % na], b_idx[(j + 1) % nb], b_idx[j % nb]))
            j += 1
    return tris


def _equal_area_angles(n: int, big_r: float, r: float) -> np.ndarray:
    """Angles theta_k with R*theta + r*sin(theta) evenly spaced over [0, 2 pi R)."""
    target = 2 * np.pi * big_r * np.arange(n) / n
    th = target / big_r
    for _ in range(50):
        th -= (big_r * th + r * np.sin(th) - target) / (big_r + r * np.cos(th))
    return th


def sausage(big_r: float = 2.0, r: float = 0.5, n_theta: int = 85, n_phi: int = 85):
    """Bent capsule: tube around a 90-degree arc of radius big_r, hemispherical ends."""
    phi = np.linspace(0.0, np.pi / 2, n_phi + 1)
    theta_t = _equal_area_angles(n_theta, big_r, r)
    dpsi_target = (2 * np.pi / n_theta)  # square cells on the caps at the mean radius
    n_bands = max(2, int(round((np.pi / 2) / dpsi_target)))
    psi = np.linspace(0.0, np.pi / 2, n_bands + 1)  # 0 at the junction, pi/2 at the pole
    verts: list[np.ndarray] = []
    rings: list[tuple[np.ndarray, np.ndarray]] = []

    def add_ring(points, theta):
        base = sum(len(x) for x in verts)
        verts.append(points)
        rings.append((np.arange(len(points)) + base, theta))

    def frame(ph):
        centre = big_r * np.array([np.cos(ph), np.sin(ph), 0.0])
        e_r = np.array([np.cos(ph), np.sin(ph), 0.0])
        e_z = np.array([0.0, 0.0, 1.0])
        tangent = np.array([-np.sin(ph), np.cos(ph), 0.0])
        return centre, e_r, e_z, tangent

    def cap_ring(ph, ps, outward_sign, theta):
        centre, e_r, e_z, t = frame(ph)
        circ = np.cos(theta)[:, None] * e_r + np.sin(theta)[:, None] * e_z
        return centre + r * (np.cos(ps) * circ + np.sin(ps) * outward_sign * t)

    # start cap (phi = 0), pole first
    for ps in psi[::-1][:-1]:
        if ps == np.pi / 2:
            th = np.zeros(1)
        else:
            m = max(3, int(round(n_theta * np.cos(ps))))
            th = 2 * np.pi * np.arange(m) / m
        add_ring(cap_ring(0.0, ps, -1.0, th), th)
    for ph in phi:
        centre, e_r, e_z, _ = frame(ph)
        circ = np.cos(theta_t)[:, None] * e_r + np.sin(theta_t)[:, None] * e_z
        add_ring(centre + r * circ, theta_t)
    for ps in psi[1:]:
        if ps == np.pi / 2:
            th = np.zeros(1)
        else:
            m = max(3, int(round(n_theta * np.cos(ps))))
            th = 2 * np.pi * np.arange(m) / m
        add_ring(cap_ring(np.pi / 2, ps, 1.0, th), th)
    tris = []
    for (ai, at), (bi, bt) in zip(rings[:-1], rings[1:]):
        tris.extend(_zip_rings(ai, at, bi, bt))
    v = np.concatenate(verts)
    f = _orient_outward(v, np.array(tris, dtype=np.int64))
    return _recentre(v, f), f


def _recentre(v, f):
    """Translate so the solid's centre of mass is at the origin."""
    tri = v[f]
    vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    com = (vol6[:, None] * tri.sum(axis=1)).sum(axis=0) / (4.0 * vol6.sum())
    return v - com


def bracket():
    """L-shaped bracket in metres: a coarse prism (few triangles) over an L profile."""
    # L profile in the xz plane (mm): 80 along x, 60 up z, legs 12 thick; extruded 40 in y
    prof = np.array([[0, 0], [80, 0], [80, 12], [12, 12], [12, 60], [0, 60]], float) / 1000
    depth = 0.040
    n = len(prof)
    bottom = np.column_stack([prof[:, 0], np.zeros(n), prof[:, 1]])
    top = bottom + [0.0, depth, 0.0]
    v = np.vstack([bottom, top])
    cap = [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)]
    f = [c for c in cap] + [(a + n, c + n, b + n) for a, b, c in cap]
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j + n, j), (i, i + n, j + n)]
    f = _orient_outward(v, np.array(f, dtype=np.int64))
    return _recentre(v, f), f


def chamfered_block():
    """A 100 x 60 x 30 block in millimetres, corner (0, 0, 0) at the origin, with the
    corner at (100, 60, 30) chamfered by the plane x + y + z = 165 (legs of 25): the
    oblique face takes the clamp of a 3-2-1 fixture, pushing the part into all three
    datum faces at once. Coarse (a convex polyhedron's few triangles): planning remeshes."""
    from scipy.spatial import ConvexHull

    corners = [(x, y, z) for x in (0, 100) for y in (0, 60) for z in (0, 30)
               if (x, y, z) != (100, 60, 30)]
    v = np.array(corners + [(75, 60, 30), (100, 35, 30), (100, 60, 5)], float)
    hull = ConvexHull(v)
    f = hull.simplices.astype(np.int64)
    tri = v[f]
    flip = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                     hull.equations[:, :3]) < 0
    f[flip] = f[flip][:, ::-1]  # each triangle wound outward, as the hull's facet normal
    return v, f[np.lexsort(f.T[::-1])]  # a fixed order, for byte-identical files


def octahedron():
    """Regular octahedron: 8 triangles whose dual graph is the 3-cube."""
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = []
    for sx in (0, 1):
        for sy in (2, 3):
            for sz in (4, 5):
                f.append((sx, sy, sz))
    f = np.array(f, dtype=np.int64)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, tri.mean(axis=1)) < 0
    f[flip] = f[flip][:, ::-1]
    return v, f


def torus(big_r: float = 0.05, r: float = 0.02, n_u: int = 96, n_v: int = 48):
    """Torus around z, a structured grid (non-convex; a ring part)."""
    u = 2 * np.pi * np.arange(n_u) / n_u
    vv = 2 * np.pi * np.arange(n_v) / n_v
    uu, vg = np.meshgrid(u, vv, indexing="ij")
    pts = np.stack([(big_r + r * np.cos(vg)) * np.cos(uu), (big_r + r * np.cos(vg)) * np.sin(uu),
                    r * np.sin(vg)], -1).reshape(-1, 3)
    idx = np.arange(n_u * n_v).reshape(n_u, n_v)
    a, b = idx, np.roll(idx, -1, axis=0)
    c, d = np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return pts, _orient_outward(pts, f)
