"""Mesh intake: load, check, orient, remesh to near-equal areas, and the dual graph.

A part is one closed, edge-manifold, outward-oriented triangle surface bounding a volume.
Everything that is not gets a :class:`MeshError` that says what is wrong and what to do.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import MeshError, OptionError
from ..tolerances import (
    AREA_RATIO_LIMIT,
    MIN_SAMPLING_TRIANGLES,
    REMESH_TARGET_TRIANGLES,
    VOLUME_RTOL,
    ZERO_AREA_RTOL,
)

__all__ = ["UNITS", "Part", "dual_graph", "load_part", "part_from_arrays", "remesh_equal_area"]

#: Length of one mesh unit in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

REMESH_CHOICES = ("auto", "always", "never")

#: The fewest triangles a seven-contact search can use.
MIN_TRIANGLES = 7


@dataclass(frozen=True)
class Part:
    """A checked part, in metres, ready for sampling and planning.

    Attributes
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int, outward winding
    centroids : (f, 3) float, triangle barycentres
    normals : (f, 3) float, unit *inward* normals (minus the face normals)
    areas : (f,) float
    neighbors : (f, 3) int, the three edge-adjacent triangles of each triangle
    center_mass : (3,) float, of the solid at uniform density
    volume : float
    rho : float, largest distance from ``center_mass`` to a vertex
    source : dict, what was read and what preprocessing did (the plan's ``mesh`` block)
    """

    vertices: np.ndarray
    faces: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    neighbors: np.ndarray
    center_mass: np.ndarray
    volume: float
    rho: float
    source: dict = field(default_factory=dict)
    inertia: np.ndarray | None = None  # (3, 3) about center_mass, unit density

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0])

    def free_motion(self) -> tuple[float, np.ndarray]:
        """How close the surface is to admitting a motion no frictionless contact resists.

        Returns (ratio, twist): the smallest over the largest singular value of the
        area-weighted matrix of every triangle's contact wrench (lam = 1/rho), and the
        (6,) direction of the smallest, in the wrench metric (force part, torque part).
        Near 0 for bodies of revolution (see tolerances.FREE_MOTION_RTOL).
        """
        from .wrench import contact_wrenches

        w = contact_wrenches(self.centroids, self.normals, 1.0 / self.rho, self.center_mass)
        w = w * np.sqrt(self.areas / self.areas.sum())[:, None]
        _, s, vt = np.linalg.svd(w, full_matrices=False)
        return float(s[-1] / s[0]), vt[-1]

    @property
    def size(self) -> float:
        """Diagonal of the axis-aligned bounding box, metres."""
        return float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))


def _edge_ids(faces: np.ndarray):
    """Unique undirected edges and, per face, the id of edges (0-1, 1-2, 2-0)."""
    e = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)  # (f,3,2)
    e_sorted = np.sort(e.reshape(-1, 2), axis=1)
    uniq, inv = np.unique(e_sorted, axis=0, return_inverse=True)
    return uniq, inv.reshape(-1, 3)


def dual_graph(faces) -> np.ndarray:
    """Edge-adjacency of a closed, edge-manifold triangle mesh.

    Parameters
    ----------
    faces : (f, 3) int

    Returns
    -------
    neighbors : (f, 3) int32
        ``neighbors[t, k]`` is the triangle across edge k (vertices k, k+1) of triangle t.
        Triangles that share only a vertex are not neighbours.

    Raises
    ------
    MeshError
        When an edge belongs to one triangle (a hole) or to more than two (non-manifold).
    """
    faces = np.asarray(faces, dtype=np.int64)
    _, eid = _edge_ids(faces)
    flat = eid.ravel()
    counts = np.bincount(flat)
    if np.any(counts == 1):
        raise MeshError(
            f"the mesh is not closed: {int(np.sum(counts == 1))} edges border a hole; "
            "fill the holes (e.g. trimesh.repair.fill_holes) and export a watertight solid"
        )
    if np.any(counts > 2):
        raise MeshError(
            f"the mesh has {int(np.sum(counts > 2))} non-manifold edges (shared by more than "
            "two triangles), so the surface distance is undefined; split or repair the "
            "mesh so every edge has exactly two triangles"
        )
    order = np.argsort(flat, kind="stable")
    pairs = order.reshape(-1, 2)  # positions in flat of the two uses of each edge
    nb = np.empty(flat.size, dtype=np.int64)
    nb[pairs[:, 0]] = pairs[:, 1] // 3
    nb[pairs[:, 1]] = pairs[:, 0] // 3
    return nb.reshape(-1, 3).astype(np.int32)


def _areas(vertices, faces):
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def remesh_equal_area(vertices, faces, target_area: float, max_rounds: int = 60):
    """Conforming longest-edge bisection until no triangle is larger than ``target_area``.

    Each round marks the longest edge of every too-large triangle, closes the marking so
    that any triangle with a marked edge also has its longest edge marked (Rivara's rule,
    which keeps the mesh conforming, hence watertight, and bounds the angles), and splits.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    target_area : float

    Returns
    -------
    vertices : (v', 3) float
    faces : (f', 3) int
        Same surface, same orientation, every area <= target_area (up to 1e-9 relative).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    for _ in range(max_rounds):
        areas = _areas(v, f)
        big = areas > target_area * (1.0 + 1e-9)
        if not np.any(big):
            return v, f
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
        rot = longest_k
        idx = (np.arange(3)[None, :] + rot[:, None]) % 3
        fr = np.take_along_axis(f, idx, axis=1)
        er = np.take_along_axis(eid, idx, axis=1)
        split = marked[er[:, 0]]
        a, b, c = fr[:, 0], fr[:, 1], fr[:, 2]
        out = [np.stack([a, b, c], axis=1)[~split]]
        s = split
        m = mid_index[er[s, 0]]
        mb = mid_index[er[s, 1]]  # on edge b-c
        mc = mid_index[er[s, 2]]  # on edge c-a
        a, b, c = a[s], b[s], c[s]
        has_b = mb >= 0
        has_c = mc >= 0
        # half (m, b, c), split at mb when b-c is marked
        out.append(np.stack([m, b, c], axis=1)[~has_b])
        out.append(np.stack([m, b, mb], axis=1)[has_b])
        out.append(np.stack([m, mb, c], axis=1)[has_b])
        # half (a, m, c), split at mc when c-a is marked
        out.append(np.stack([a, m, c], axis=1)[~has_c])
        out.append(np.stack([a, m, mc], axis=1)[has_c])
        out.append(np.stack([mc, m, c], axis=1)[has_c])
        f = np.vstack(out)
    raise MeshError(
        f"remeshing did not reach triangles of area <= {target_area:.3g} in {max_rounds} "
        "rounds; pass remesh='never' or a mesh with fewer extreme triangles"
    )


def _read_trimesh(path: str):
    import trimesh

    if not os.path.exists(path):
        raise MeshError(f"{path}: no such file; give the path of an STL, OBJ, PLY or OFF mesh")
    if os.path.isdir(path):
        raise MeshError(f"{path}: is a directory; give the path of a mesh file")
    if os.path.getsize(path) == 0:
        raise MeshError(f"{path}: the file is empty; export the part again")
    _check_binary_stl(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on malformed files
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshError(
            f"{path}: cannot read it as a mesh ({msg[:160]}); export it as STL, OBJ, PLY or OFF"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(getattr(loaded, "faces", [])) == 0:
        raise MeshError(f"{path}: holds no triangles; export the part as a triangle mesh")
    return loaded


def _check_binary_stl(path: str) -> None:
    """A binary STL whose size disagrees with its triangle count is truncated or padded."""
    if not path.lower().endswith(".stl"):
        return
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(84)
    if head[:5].lower() == b"solid" and b"\0" not in head[:80]:
        return  # ASCII STL
    if len(head) < 84:
        raise MeshError(f"{path}: {size} bytes is too short for an STL file; export it again")
    count = int.from_bytes(head[80:84], "little")
    if size != 84 + 50 * count:
        raise MeshError(
            f"{path}: binary STL header says {count} triangles ({84 + 50 * count} bytes) but "
            f"the file has {size} bytes: it is truncated or corrupt; export it again"
        )


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_part(
    path: str | os.PathLike,
    units: str = "m",
    remesh: str = "auto",
    target_triangles: int = REMESH_TARGET_TRIANGLES,
) -> Part:
    """Read a mesh file and check it is a part fixverify can plan on.

    Parameters
    ----------
    path : str
        Any format trimesh reads (STL, OBJ, PLY, OFF, GLB...).
    units : {"m", "cm", "mm", "in"}
        Length unit of the file; the part is converted to metres.
    remesh : {"auto", "always", "never"}
        "auto" refines when triangle areas vary more than AREA_RATIO_LIMIT or there are
        fewer than MIN_SAMPLING_TRIANGLES triangles (the paper assumes near-equal areas).
    target_triangles : int
        Refinement aims for triangles of area <= surface area / target_triangles.
    """
    path = os.fspath(path)
    if units not in UNITS:
        raise OptionError(f"units={units!r}: choose one of {', '.join(UNITS)}")
    loaded = _read_trimesh(path)
    part = part_from_arrays(
        np.asarray(loaded.vertices, dtype=np.float64),
        np.asarray(loaded.faces, dtype=np.int64),
        units=units,
        remesh=remesh,
        target_triangles=target_triangles,
        name=path,
    )
    source = dict(part.source)
    source["path"] = path
    source["sha256"] = _sha256(path)
    return Part(**{**part.__dict__, "source": source})


def part_from_arrays(
    vertices,
    faces,
    units: str = "m",
    remesh: str = "auto",
    target_triangles: int = REMESH_TARGET_TRIANGLES,
    name: str = "mesh",
) -> Part:
    """Check and prepare a part given as arrays (see :func:`load_part`).

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    import trimesh

    if units not in UNITS:
        raise OptionError(f"units={units!r}: choose one of {', '.join(UNITS)}")
    if remesh not in REMESH_CHOICES:
        raise OptionError(f"remesh={remesh!r}: choose one of {', '.join(REMESH_CHOICES)}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{name}: vertices must have shape (v, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] == 0:
        raise MeshError(f"{name}: faces must have shape (f, 3) with f >= 1, got {f.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError(
            f"{name}: {int(np.sum(~np.isfinite(v).all(axis=1)))} vertices have NaN or "
            "infinite coordinates; fix the export"
        )
    f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{name}: faces index vertices that do not exist; the file is corrupt")
    steps: list[str] = []
    scale = UNITS[units]
    v = v * scale
    # merge vertices with identical coordinates only: STL repeats shared vertices bit for
    # bit, and a distance tolerance (trimesh's is 1e-8 absolute) would collapse tiny parts
    uniq, inverse = np.unique(v, axis=0, return_inverse=True)
    v, f = uniq, inverse.reshape(-1)[f]
    mesh = trimesh.Trimesh(v, f, process=False)
    areas = mesh.area_faces
    med = float(np.median(areas)) if len(areas) else 0.0
    keep = areas > ZERO_AREA_RTOL * max(med, np.finfo(float).tiny)
    if med == 0.0 or not np.any(keep):
        raise MeshError(f"{name}: every triangle has zero area; the mesh is not a solid")
    mesh.update_faces(keep)
    if not np.all(keep):
        steps.append(f"dropped {int(np.sum(~keep))} zero-area triangles")
    _, first = np.unique(np.sort(mesh.faces, axis=1), axis=0, return_index=True)
    if len(first) != len(mesh.faces):
        dup = len(mesh.faces) - len(first)
        mask = np.zeros(len(mesh.faces), bool)
        mask[first] = True
        mesh.update_faces(mask)
        steps.append(f"dropped {dup} duplicate triangles")
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) < 4:
        raise MeshError(
            f"{name}: {len(mesh.faces)} triangle(s) cannot enclose a volume; "
            "give the closed surface of a solid part"
        )
    faces_now = np.asarray(mesh.faces, dtype=np.int64)
    neighbors = dual_graph(faces_now)  # raises on holes and non-manifold edges
    n_comp = _components(neighbors)
    if n_comp > 1:
        raise MeshError(
            f"{name}: the mesh has {n_comp} separate bodies; a fixture holds one rigid part, "
            "so pass each body as its own file"
        )
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        steps.append("made triangle winding consistent")
    bbox = np.ptp(mesh.vertices, axis=0)
    vol = float(mesh.volume)
    if not np.isfinite(vol) or abs(vol) <= VOLUME_RTOL * float(np.prod(bbox)) or np.any(bbox == 0):
        raise MeshError(
            f"{name}: the closed surface encloses no volume (volume {vol:.3g}); "
            "a fixture needs a solid part"
        )
    if vol < 0:
        mesh.invert()
        steps.append("inverted inside-out mesh (normals now point outward)")
        warnings.warn(f"{name}: mesh was inside-out; inverted it", stacklevel=2)
    areas = mesh.area_faces
    ratio = float(areas.max() / np.median(areas))
    do_remesh = remesh == "always" or (
        remesh == "auto" and (ratio > AREA_RATIO_LIMIT or len(mesh.faces) < MIN_SAMPLING_TRIANGLES)
    )
    if do_remesh:
        target = min(float(np.median(areas)), float(mesh.area) / target_triangles)
        before = len(mesh.faces)
        nv, nf = remesh_equal_area(mesh.vertices, mesh.faces, target)
        mesh = trimesh.Trimesh(nv, nf, process=False)
        a2 = mesh.area_faces
        steps.append(
            f"remeshed by longest-edge bisection to area <= {target:.4g} m^2 "
            f"(rule: max/median area {ratio:.3g} > {AREA_RATIO_LIMIT:g} or fewer than "
            f"{MIN_SAMPLING_TRIANGLES} triangles): {before} -> {len(nf)} triangles, "
            f"max/median area now {a2.max() / np.median(a2):.3g}"
        )
    elif len(mesh.faces) < MIN_TRIANGLES:
        raise MeshError(
            f"{name}: {len(mesh.faces)} triangles, the search needs at least {MIN_TRIANGLES}; "
            "allow remeshing (remesh='auto')"
        )
    verts = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces_now = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    neighbors = dual_graph(faces_now)
    props = trimesh.Trimesh(verts, faces_now, process=False)
    com = np.asarray(props.center_mass, dtype=np.float64)
    inertia = np.asarray(props.moment_inertia, dtype=np.float64)  # unit density, about COM
    tri = verts[faces_now]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dbl = np.linalg.norm(cross, axis=1)
    normals_in = -cross / dbl[:, None]
    rho = float(np.max(np.linalg.norm(verts - com, axis=1)))
    source = {
        "path": name,
        "sha256": None,
        "triangles": int(len(faces_now)),
        "units": units,
        "scale": scale,
        "preprocess": steps,
        "remesh": remesh,
    }
    return Part(
        vertices=verts,
        faces=faces_now,
        centroids=tri.mean(axis=1),
        normals=normals_in,
        areas=0.5 * dbl,
        neighbors=neighbors,
        center_mass=com,
        volume=float(props.volume),
        rho=rho,
        source=source,
        inertia=inertia,
    )


def _components(neighbors: np.ndarray) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(neighbors)
    rows = np.repeat(np.arange(n), 3)
    g = coo_matrix((np.ones(rows.size, np.int8), (rows, neighbors.ravel())), shape=(n, n))
    count, _ = connected_components(g, directed=False)
    return int(count)
