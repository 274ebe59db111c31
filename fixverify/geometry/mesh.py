"""Mesh intake: load (meshes and STEP), merge, check, orient, remesh, and the dual graph.

A part is one closed, edge-manifold, outward-oriented triangle surface bounding a volume.
Everything that is not gets a :class:`MeshError` that names the file, says what is wrong
and one thing to do.

Every step before the final conversion to metres works on the file's own numbers with
tolerances relative to the part (merging, remeshing), so the prepared mesh is the same, up
to scale, whatever ``units`` says; the planner computes its wrenches from those numbers
too (``Part.unit_centroids`` ...), so the plan is identical in m, cm, mm and in.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numba
import numpy as np

from ..errors import MeshError, OptionError
from ..tolerances import (
    CRACK_RTOL,
    MERGE_RTOL,
    SIZE_WARN_MAX,
    SIZE_WARN_MIN,
    VOLUME_RTOL,
    ZERO_AREA_RTOL,
)
from .remesh import REMESH_CHOICES, _edge_ids, prepare_surface

if TYPE_CHECKING:
    from .cad import CadMesh

__all__ = ["UNITS", "Part", "RayCaster", "dual_graph", "load_part", "merge_close",
           "part_from_arrays"]

#: Length of one mesh unit in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

#: The fewest triangles a seven-contact search can use.
MIN_TRIANGLES = 7
#: Vertices of a shell at which another shell's winding number decides whether the one
#: lies inside the other (their median: a few shared vertices of touching bodies sit on
#: the other's surface, at one half, and cannot decide it).
NEST_PROBES = 7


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
    #: metres per unit of the numbers below (the input's own unit)
    scale: float = 1.0
    #: (f, 3), (3,), float: centroids, centre of mass and rho in the input's own numbers;
    #: the planner's wrenches come from these, so plans do not depend on ``units``
    unit_centroids: np.ndarray | None = None
    unit_center: np.ndarray | None = None
    unit_rho: float | None = None
    #: (f,) int: the CAD face of each triangle (STEP input), index into ``cad_faces``
    face_ids: np.ndarray | None = None
    #: the CAD faces: dicts with "index", "type" (plane, cylinder, cone, sphere, torus,
    #: other) and the surface's parameters in metres
    cad_faces: tuple | None = None
    #: (point, direction) of an axis every CAD face is a surface of revolution about
    revolution: tuple | None = None
    #: (v, 3) float metres and (f, 3) int: the checked surface before remeshing, which the
    #: convex decomposition uses (the remeshed one only adds vertices on the same surface);
    #: for an over-fine input, its decimation to COLLISION_TRIANGLES (remesh.Remeshed)
    original_vertices: np.ndarray | None = None
    original_faces: np.ndarray | None = None
    #: the original surface is a decimation (of an over-fine input), not the planner's shape
    decimated: bool = False
    #: (v, 3) float: ``vertices`` and ``original_vertices`` in the input's own numbers
    unit_vertices: np.ndarray | None = None
    unit_original_vertices: np.ndarray | None = None

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0])

    def free_motion(self) -> tuple[float, np.ndarray]:
        """How close the surface is to admitting a motion no frictionless contact resists.

        Returns (ratio, twist): the smallest over the largest singular value of the
        area-weighted matrix of every triangle's contact wrench (lam = 1/rho), and the
        (6,) direction of the smallest, in the wrench metric (force part, torque part).
        Near 0 for bodies of revolution (see tolerances.FREE_MOTION_RTOL); exactly 0, with
        the spin about the axis, when the CAD faces say the part is one.
        """
        from .wrench import contact_wrenches

        if self.revolution is not None:
            point, axis = (np.asarray(x, dtype=np.float64) for x in self.revolution)
            r = self.center_mass - point
            r = r - (r @ axis) * axis  # the COM is on the axis for a body of revolution
            twist = np.concatenate([np.cross(axis, r) / self.rho, axis])
            return 0.0, twist / np.linalg.norm(twist)

        w = contact_wrenches(self.centroids, self.normals, 1.0 / self.rho, self.center_mass)
        w = w * np.sqrt(self.areas / self.areas.sum())[:, None]
        _, s, vt = np.linalg.svd(w, full_matrices=False)
        return float(s[-1] / s[0]), vt[-1]

    @cached_property
    def size(self) -> float:
        """Diagonal of the bounding box along the part's datum axes, metres: the
        axis-aligned box of a part modelled on the CAD's planes, its own box for one on a
        tilted work plane, so that a turned part is as large as its upright twin (its
        default pin the same). Computed once: the hardware's layout asks it thousands of
        times."""
        return self.box_diagonal(self.vertices)

    def box_diagonal(self, points: np.ndarray) -> float:
        """Diagonal of the bounding box of ``points`` along the part's datum axes."""
        axes = self.datum_axes
        p = points if np.array_equal(axes, np.eye(3)) else points @ axes
        return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))

    @property
    def frame_diameter(self) -> float:
        """The part's diameter about its centre of mass, 2 rho, in the planning frame's
        numbers (the input's unit where it has one, else metres): the same under any rigid
        motion, as a bounding box is not; the slide and the joint steps measure in it."""
        return 2.0 * float(self.unit_rho if self.unit_rho is not None else self.rho)

    @cached_property
    def datum_axes(self) -> np.ndarray:
        """(3, 3) columns: the part's datum axes (:func:`datum_axes`), along which its
        fixtures stand: the world's for a part modelled on the CAD system's planes."""
        return datum_axes(self.normals, self.areas)

    @property
    def datum_directions(self) -> list[np.ndarray]:
        """The six directions along its datum axes (:func:`datum_directions`)."""
        return datum_directions(self.datum_axes)

    def surface_of(self, triangle: int) -> tuple[int | None, str | None]:
        """(CAD face index, surface type) of a triangle, or (None, None) without CAD faces."""
        if self.face_ids is None or self.cad_faces is None:
            return None, None
        k = int(self.face_ids[triangle])
        return k, str(self.cad_faces[k].get("type", "other"))

    def planning_frame(self, lam: float, lam_auto: bool):
        """(centroids, normals, lam, reference) in the input's own numbers: wrenches from
        these are the same for any ``units`` (bit for bit with ``lam="auto"``)."""
        if self.unit_centroids is None:
            return self.centroids, self.normals, lam, self.center_mass
        lam_unit = 1.0 / self.unit_rho if lam_auto else lam * self.scale
        return self.unit_centroids, self.normals, lam_unit, self.unit_center


#: Datum axes (:func:`datum_axes`): a datum plane's triangles lie within DATUM_DEG of its
#: normal (a CAD face's exactly, an STL's facets to rounding); a datum plane is at least
#: DATUM_AREA_SHARE of the part's area, so that a strip of a faceted cylinder (its side over
#: 8 facets or more: shaft.stl's strips are 5.0 % of its area) or a cam's short flat is not
#: one, while a prism's side faces are (the tilted link's second datum face is 24 %);
#: candidate normals from cells 1/DATUM_GRID wide on the unit sphere (about 1 deg), the
#: DATUM_CANDIDATES cells of most area.
DATUM_DEG = 1.0
DATUM_AREA_SHARE = 0.1
DATUM_GRID = 50
DATUM_CANDIDATES = 32


def datum_axes(normals: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal columns: a part's datum axes, nearest the world's x, y and z.

    A part modelled on the CAD system's planes gets the world's axes, exactly; one modelled
    on a tilted work plane gets its own, along which a toolmaker stands it. The first is
    the direction along which most of the part's area lies flat (normal within DATUM_DEG
    of it, either way: a face and the one opposite it count together); the second the same
    among the directions square to the first (within DATUM_DEG); the third their cross
    product. A datum plane has at least DATUM_AREA_SHARE of the area: without a first, the
    world's axes; without a second, the world's axis most square to the first, made square.
    The world's axes are kept when each datum axis is within DATUM_DEG of one of them.

    Parameters
    ----------
    normals : (f, 3) float
        Unit normals of the triangles (either way).
    areas : (f,) float

    Examples
    --------
    >>> import numpy as np
    >>> from fixverify.shapes import cube
    >>> v, f = cube(4)
    >>> v = v * [3.0, 2.0, 1.0]  # a 3 x 2 x 1 box
    >>> c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    >>> a = np.linalg.norm(c, axis=1)
    >>> bool(np.array_equal(datum_axes(c / a[:, None], a / 2), np.eye(3)))
    True
    >>> turn = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    >>> np.round(datum_axes(c / a[:, None] @ turn.T, a / 2), 6) + 0.0
    array([[ 0.8, -0.6,  0. ],
           [ 0.6,  0.8,  0. ],
           [ 0. ,  0. ,  1. ]])
    """
    eye = np.eye(3)
    n, a = np.asarray(normals, dtype=np.float64), np.asarray(areas, dtype=np.float64)
    cells, inverse = np.unique(np.round(n * DATUM_GRID).astype(np.int64), axis=0,
                               return_inverse=True)
    inverse = inverse.reshape(-1)
    weight = np.bincount(inverse, a, len(cells))
    mean = np.stack([np.bincount(inverse, a * n[:, k], len(cells)) for k in range(3)], axis=1)
    top = np.argsort(-weight, kind="stable")[:DATUM_CANDIDATES]
    cands = mean[top] / np.linalg.norm(mean[top], axis=1, keepdims=True)
    cos_flat, sin_flat = np.cos(np.radians(DATUM_DEG)), np.sin(np.radians(DATUM_DEG))
    least = DATUM_AREA_SHARE * float(a.sum())

    def flat_area(d: np.ndarray) -> float:
        return float(a[np.abs(n @ d) >= cos_flat].sum())

    first = max(cands, key=flat_area)  # (max keeps the first of equals: the largest cell)
    if flat_area(first) < least:
        return eye
    square = [c - (c @ first) * first for c in cands if abs(c @ first) <= sin_flat]
    square = [c / np.linalg.norm(c) for c in square]
    second = max(square, key=flat_area) if square else None
    if second is None or flat_area(second) < least:
        e = eye[int(np.argmin(np.abs(first)))]
        second = (e - (e @ first) * first) / np.linalg.norm(e - (e @ first) * first)
    found = [first, second, np.cross(first, second)]
    if all(np.max(np.abs(eye @ d)) >= cos_flat for d in found):
        return eye
    z = max(found, key=lambda d: abs(d[2]))
    x = max((d for d in found if d is not z), key=lambda d: abs(d[0]))
    z, x = (z if z[2] >= 0 else -z), (x if x[0] >= 0 else -x)
    return np.column_stack([x, np.cross(z, x), z])


def datum_directions(axes: np.ndarray) -> list[np.ndarray]:
    """The six directions along the datum ``axes`` (columns), both ways: +z's axis first
    (the CAD's up), then x's and y's; a base plate's ups are tried in this order."""
    return [s * axes[:, k] for k in (2, 0, 1) for s in (1.0, -1.0)]


def dual_graph(faces, name: str = "the mesh") -> np.ndarray:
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
            f"{name}: the mesh is not closed: {int(np.sum(counts == 1))} edges border a hole "
            f"(vertices closer than {MERGE_RTOL:g} of the part's size were merged); export the "
            "part from CAD as a closed solid body, or as STEP"
        )
    if np.any(counts > 2):
        raise MeshError(
            f"{name}: the mesh has {int(np.sum(counts > 2))} non-manifold edges (shared by "
            "more than two triangles), so the surface distance is undefined; export each "
            "solid body on its own" + ("" if name.lower().endswith((".step", ".stp"))
                                       else ", or the part as STEP")
        )
    order = np.argsort(flat, kind="stable")
    pairs = order.reshape(-1, 2)  # positions in flat of the two uses of each edge
    nb = np.empty(flat.size, dtype=np.int64)
    nb[pairs[:, 0]] = pairs[:, 1] // 3
    nb[pairs[:, 1]] = pairs[:, 0] // 3
    return nb.reshape(-1, 3).astype(np.int32)


def shell_graph(vertices, faces, name: str = "the mesh") -> np.ndarray:
    """The dual graph of closed shells that may touch: :func:`dual_graph`, where an edge
    used by more than two triangles (two bodies of an assembly that share it, as solids
    exported together do) pairs each triangle with the next one around the edge on its
    inner side, so each body's shell stays its own.

    Around an edge a->b, a triangle holding a->b has the solid on its inner side, turning
    clockwise about a->b, and a triangle holding b->a has it turning anticlockwise. A
    triangle pairs with the first triangle of the opposite direction met on its inner
    side. A triangle coincident with it, the face of a body that touches, is met last.
    MeshError (as :func:`dual_graph`) when an edge has a hole, or unequal counts of the two
    directions.
    """
    faces = np.asarray(faces, dtype=np.int64)
    _, eid = _edge_ids(faces)
    counts = np.bincount(eid.ravel())
    if not np.any(counts > 2):
        return dual_graph(faces, name)
    nb = dual_graph_where_manifold(faces, eid, counts)
    v = np.asarray(vertices, dtype=np.float64)
    order = np.argsort(eid.ravel(), kind="stable")  # the uses of each edge, together
    start = np.concatenate([[0], np.cumsum(counts)])
    for e in np.flatnonzero(counts > 2):
        uses = order[start[e]:start[e + 1]]
        t, k = uses // 3, uses % 3
        a, b = faces[t[0], k[0]], faces[t[0], (k[0] + 1) % 3]
        forward = faces[t, k] == a  # the triangle holds a->b
        if 2 * int(forward.sum()) != len(t):
            dual_graph(faces, name)  # raises: the edge cannot be paired
        axis = v[b] - v[a]
        axis /= np.linalg.norm(axis)
        third = v[faces[t, (k + 2) % 3]] - v[a]
        u = third - np.outer(third @ axis, axis)
        ref = u[0] / np.linalg.norm(u[0])
        theta = np.arctan2(np.cross(axis, ref) @ u.T, u @ ref)
        for i in np.flatnonzero(forward):  # turning clockwise from i: the inner side
            back = np.flatnonzero(~forward)
            turn = np.mod(theta[i] - theta[back], 2 * np.pi)
            turn[turn <= 1e-12] = 2 * np.pi  # coincident: a touching body's face, met last
            j = back[np.argmin(turn)]
            nb[t[i], k[i]], nb[t[j], k[j]] = t[j], t[i]
    if np.any(nb < 0):
        dual_graph(faces, name)  # raises: an edge was paired twice
    return nb.astype(np.int32)


def dual_graph_where_manifold(faces, eid, counts) -> np.ndarray:
    """(f, 3) int64 neighbours across the edges used exactly twice; -1 elsewhere."""
    flat = eid.ravel()
    nb = np.full(flat.size, -1, dtype=np.int64)
    two = np.flatnonzero(counts[flat] == 2)
    order = two[np.argsort(flat[two], kind="stable")]
    pairs = order.reshape(-1, 2)
    nb[pairs[:, 0]] = pairs[:, 1] // 3
    nb[pairs[:, 1]] = pairs[:, 0] // 3
    return nb.reshape(-1, 3)


def _read_mesh(path: str):
    """(vertices, faces, unit) of a mesh file: binary STL directly, anything else through
    trimesh (importing trimesh costs ~0.6 s, more than reading a 20,000-triangle STL);
    ``unit`` is the file's own length unit where its format declares one (3MF), else
    None."""
    _check_file(path)
    if _check_binary_stl(path):  # raises on a truncated one
        rec = np.fromfile(path, dtype=_STL_RECORD, offset=84)
        if len(rec) == 0:
            raise MeshError(f"{path}: holds no triangles; export the part as a triangle mesh")
        v = rec["v"].reshape(-1, 3).astype(np.float64)
        return v, np.arange(len(v), dtype=np.int64).reshape(-1, 3), None
    loaded = _read_trimesh(path)
    unit = None
    if path.lower().endswith(".3mf"):
        declared = str(loaded.units or "millimeter").lower()  # 3MF's default unit
        if declared not in _3MF_UNITS:
            raise MeshError(f"{path}: its unit is {declared!r}; give the part's unit with "
                            f"--units ({', '.join(UNITS)})")
        unit = _3MF_UNITS[declared]
    return (np.asarray(loaded.vertices, dtype=np.float64),
            np.asarray(loaded.faces, dtype=np.int64), unit)


#: 3MF's units (its model's ``unit`` attribute, millimetres when it has none) as ours;
#: a micron or a foot needs ``--units``.
_3MF_UNITS = {"millimeter": "mm", "centimeter": "cm", "meter": "m", "inch": "in",
              # trimesh's names, where a model names none
              "millimeters": "mm", "centimeters": "cm", "meters": "m", "inches": "in"}


_STL_RECORD = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])


def _read_trimesh(path: str):
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on malformed files
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshError(
            f"{path}: cannot read it as a mesh ({msg[:160]}); export it as STL, OBJ, PLY, OFF "
            "or STEP"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(getattr(loaded, "faces", [])) == 0:
        raise MeshError(f"{path}: holds no triangles; export the part as a triangle mesh")
    return loaded


def _check_binary_stl(path: str) -> bool:
    """True for a binary STL; one whose size disagrees with its triangle count is truncated
    or padded (MeshError)."""
    if not path.lower().endswith(".stl"):
        return False
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(84)
    if head[:5].lower() == b"solid" and b"\0" not in head[:80]:
        return False  # ASCII STL
    if len(head) < 84:
        raise MeshError(f"{path}: {size} bytes is too short for an STL file; export it again")
    count = int.from_bytes(head[80:84], "little")
    if size != 84 + 50 * count:
        raise MeshError(
            f"{path}: binary STL header says {count} triangles ({84 + 50 * count} bytes) but "
            f"the file has {size} bytes: it is truncated or corrupt; export it again"
        )
    return True


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_part(
    path: str | os.PathLike,
    units: str | None = None,
    remesh: str = "auto",
    body: int | None = None,
) -> Part:
    """Read a mesh or STEP file and check it is a part fixverify can plan on.

    Parameters
    ----------
    path : str
        A mesh (STL, OBJ, PLY, OFF, GLB, 3MF... anything trimesh reads) or a STEP file
        (.step, .stp; through cascadio, with its CAD faces).
    units : {"m", "cm", "mm", "in"}, optional
        Length unit of the file's numbers. Default: metres for meshes, the file's own unit
        for STEP and 3MF (given, it overrides the file's).
    remesh : {"auto", "always", "never"}
        "auto" brings the mesh to 5,000-40,000 triangles of near-equal area when it is not
        (:func:`fixverify.geometry.remesh.prepare_surface`).
    body : int, optional
        Which body of a file that holds several (largest first); by default such a file is
        refused with the list of its bodies.

    Returns
    -------
    Part
        The checked (closed, one body, outward), remeshed part, in metres.

    Examples
    --------
    >>> import fixverify
    >>> part = fixverify.load_part(fixverify.bundled("block.stl"), units="mm")
    >>> part.triangle_count >= 5000, round(part.size, 4)   # remeshed; diagonal in metres
    (True, 0.1204)
    """
    from .cad import is_step

    path = os.fspath(path)
    if units is not None and units not in UNITS:
        raise OptionError(f"units={units!r}: choose one of {', '.join(UNITS)}")
    if is_step(path):
        _check_file(path)
        part = _load_step(path, units, remesh, body)
    else:
        v, f, declared = _read_mesh(path)
        unit_name = units or declared or "m"
        part = _prepare(v, f, scale=UNITS[unit_name], unit_name=unit_name, remesh=remesh,
                        name=path, body=body)
    source = dict(part.source)
    source["path"] = path
    source["sha256"] = _sha256(path)
    source["body"] = body
    return Part(**{**part.__dict__, "source": source})


def _load_step(path: str, units, remesh: str, body) -> Part:
    """A STEP part through its tessellation; a solid whose tessellation is open even after
    its cracks are closed is tessellated again, RETESSELLATE times finer, before it is
    refused."""
    from .cad import RETESSELLATE, TOL_ANGULAR, TOL_RELATIVE, read_step

    def attempt(finer: float) -> Part:
        mesh = read_step(path, TOL_RELATIVE / finer, TOL_ANGULAR / finer)
        if mesh.surfaces and len(mesh.bodies) > 1:
            mesh = _without_open_bodies(mesh)
        name, unit_m = mesh.unit
        # cascadio gives metres: back to the file's own numbers, so that "the part's unit"
        # (pin radius, boxes, fixture files) is the unit the designer drew in; --units
        # reinterprets those numbers
        part = _prepare(mesh.vertices / unit_m, mesh.faces,
                        scale=unit_m if units is None else UNITS[units],
                        unit_name=name if units is None else units, remesh=remesh, name=path,
                        labels=mesh.face_ids, cad_faces=scale_faces(mesh.cad_faces, 1.0 / unit_m),
                        body=body)
        steps = list(mesh.notes)
        if finer != 1.0:
            steps.append(f"tessellated {finer:g} times finer: the default tessellation stayed open")
        if steps:
            steps = part.source["preprocess"] + steps
            part = Part(**{**part.__dict__, "source": {**part.source, "preprocess": steps}})
        return part

    try:
        return attempt(1.0)
    except MeshError as exc:
        if "not closed" not in str(exc) and "non-manifold" not in str(exc):
            raise
        first = exc
    try:
        return attempt(RETESSELLATE)
    except MeshError:
        raise first from None


def _without_open_bodies(mesh: CadMesh) -> CadMesh:
    """``mesh`` without its bodies whose surface is open (sheets of a surface model: a
    construction surface, a reference plane), when one that is closed remains; the notes
    say what was left out. (A closed solid's faces share their edges once the vertices
    that CAD writes once a face are merged, MERGE_RTOL of the size apart.)"""
    from dataclasses import replace

    body = np.array([d["body"] for d in mesh.cad_faces], np.int64)[mesh.face_ids]
    tol = MERGE_RTOL * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    opened = []
    for b in range(len(mesh.bodies)):
        _, f, _ = merge_close(mesh.vertices, mesh.faces[body == b], tol)
        opened.append(bool(len(f)) and bool(np.any(np.bincount(_edge_ids(f)[1].ravel()) == 1)))
    if not any(opened) or all(opened):
        return mesh
    keep = ~np.asarray(opened)[body]
    used = np.unique(mesh.face_ids[keep])
    renumber = np.full(len(mesh.cad_faces), -1, np.int64)
    renumber[used] = np.arange(len(used))
    kept = np.cumsum(~np.asarray(opened)) - 1  # each kept body's new index
    faces = tuple({**mesh.cad_faces[k], "index": i, "body": int(kept[mesh.cad_faces[k]["body"]])}
                  for i, k in enumerate(used))
    sheets = sum(opened)
    ext = _extent(mesh.vertices[np.unique(mesh.faces[~keep])], 1.0 / mesh.unit[1], mesh.unit[0])
    note = (f"left out {sheets} open surface bod{'ies' if sheets > 1 else 'y'} ({ext}): a "
            "surface model beside the solid (a construction or reference surface), not a solid")
    return replace(mesh, faces=mesh.faces[keep], face_ids=renumber[mesh.face_ids[keep]],
                   cad_faces=faces, notes=mesh.notes + (note,),
                   bodies=tuple(n for b, n in enumerate(mesh.bodies) if not opened[b]))


def scale_faces(cad_faces, factor: float) -> tuple:
    """CAD faces' parameters with every length multiplied by ``factor``."""
    from .cad import _transform_face

    mat = np.diag([factor, factor, factor, 1.0])
    out = []
    for d in cad_faces:
        d = _transform_face(d, mat)
        for key in ("extent_x", "extent_y"):  # in the face's own plane coordinates
            if key in d:
                d[key] = [float(x) * factor for x in d[key]]
        out.append(d)
    return tuple(out)


def _check_file(path: str) -> None:
    if not os.path.exists(path):
        raise MeshError(f"{path}: no such file; give the path of an STL, OBJ, PLY, OFF or STEP file")
    if os.path.isdir(path):
        raise MeshError(f"{path}: is a directory; give the path of a mesh or STEP file")
    if os.path.getsize(path) == 0:
        raise MeshError(f"{path}: the file is empty; export the part again")


def _split_caps(v, f, lab, zero):
    """Drop the zero-area triangles ``zero``. A *cap*, three distinct collinear vertices
    (a fine CAD export in float32 writes a few), has one vertex c on the edge ab of the
    others; dropping it alone would leave a hole, so the triangle across ab is split at c
    (each half keeps its orientation and label). Returns (faces, labels, (dropped, caps))."""
    f = np.asarray(f, dtype=np.int64)
    lab = None if lab is None else np.asarray(lab)
    drop = np.flatnonzero(zero)
    alive = np.ones(len(f), bool)
    alive[drop] = False
    caps = 0
    for k in drop:  # a few: a Python loop over them, numpy over the faces
        t = [int(x) for x in f[k]]
        if len(set(t)) < 3:
            continue
        for j in range(3):  # c: the vertex strictly between the other two
            a, b, c = t[(j + 1) % 3], t[(j + 2) % 3], t[j]
            ab = v[b] - v[a]
            if 0.0 < float((v[c] - v[a]) @ ab) < float(ab @ ab):
                break
        else:
            continue
        across = np.flatnonzero(alive & (f == a).any(axis=1) & (f == b).any(axis=1))
        if len(across) != 1:
            continue
        u = int(across[0])
        tu = f[u].copy()
        f[u] = np.where(tu == b, c, tu)  # the half on a's side
        f = np.vstack([f, np.where(tu == a, c, tu)])  # the half on b's side
        alive = np.append(alive, True)
        if lab is not None:
            lab = np.append(lab, lab[u])
        caps += 1
    return f[alive], None if lab is None else lab[alive], (len(drop), caps)


def merge_close(vertices: np.ndarray, faces: np.ndarray, tol: float):
    """Merge vertices closer than ``tol`` (each group takes its lowest-index member's
    coordinates, so nothing moves); returns (vertices, faces, number merged)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    uniq, inverse = np.unique(vertices, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    merged = 0
    if tol > 0 and len(uniq) > 1:
        pairs = cKDTree(uniq).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            n = len(uniq)
            g = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
            count, label = connected_components(g, directed=False)
            first = np.full(count, n, dtype=np.int64)
            np.minimum.at(first, label, np.arange(n))
            keep = np.sort(first)
            new_index = np.empty(count, dtype=np.int64)
            new_index[np.argsort(first)] = np.arange(count)
            merged = n - count
            faces = new_index[label][faces]
            uniq = uniq[keep]
    return uniq, faces, merged


def part_from_arrays(vertices, faces, units: str = "m", remesh: str = "auto",
                     name: str = "mesh", body: int | None = None) -> Part:
    """Check and prepare a part given as arrays in ``units`` (see :func:`load_part`).

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    if units not in UNITS:
        raise OptionError(f"units={units!r}: choose one of {', '.join(UNITS)}")
    return _prepare(vertices, faces, scale=UNITS[units], unit_name=units, remesh=remesh,
                    name=name, body=body)


def _prepare(vertices, faces, *, scale: float, unit_name: str, remesh: str, name: str,
             labels=None, cad_faces=None, body=None) -> Part:
    """The intake pipeline on the file's own numbers; metres only at the end. Each step
    appends what it did to ``steps`` (the report's preprocessing lines)."""
    if remesh not in REMESH_CHOICES:
        raise OptionError(f"remesh={remesh!r}: choose one of {', '.join(REMESH_CHOICES)}")
    v, f = _checked_arrays(vertices, faces, name)
    lab = None if labels is None else np.asarray(labels, dtype=np.int64)
    steps: list[str] = []
    v, f, lab = _clean(v, f, lab, name, steps)
    v, f, lab = _close_cracks(v, f, lab, steps)
    v, f, lab, voids = _one_body(v, f, lab, body, name, scale, unit_name, steps)
    f = _outward(v, f, name, scale, unit_name, steps)
    r = prepare_surface(v, f, lab, remesh)
    steps.extend(r.steps)
    faces_now = np.ascontiguousarray(r.faces, dtype=np.int64)
    neighbors = dual_graph(faces_now, name)
    if len(faces_now) < MIN_TRIANGLES:
        raise MeshError(
            f"{name}: {len(faces_now)} triangles, the search needs at least {MIN_TRIANGLES}; "
            "allow remeshing (remesh='auto')"
        )
    part = _build(np.ascontiguousarray(r.vertices, dtype=np.float64), faces_now, neighbors,
                  r.labels, cad_faces, scale, unit_name, name, steps, remesh, voids)
    if r.collision is not None:  # over-fine input: CoACD decomposes a decimated surface
        v, f = r.collision
    return Part(**{**part.__dict__, "original_vertices": v * scale, "original_faces": f,
                   "unit_original_vertices": v, "decimated": r.collision is not None})


def _checked_arrays(vertices, faces, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(v (n, 3) float64, f (m, 3) int64), or a MeshError saying what is wrong."""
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
    return v, f


def _clean(v, f, lab, name: str, steps: list[str]):
    """Close vertices merged (MERGE_RTOL), zero-area triangles split away, duplicates
    dropped; (v, f, labels)."""
    used = np.unique(f)
    diag = float(np.linalg.norm(np.ptp(v[used], axis=0)))
    v, f, merged = merge_close(v, f, MERGE_RTOL * diag)
    if merged:
        steps.append(f"merged {merged} vertices closer than {MERGE_RTOL:g} of the size")
    tri = v[f]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    med = float(np.median(areas)) if len(areas) else 0.0
    keep = areas > ZERO_AREA_RTOL * max(med, np.finfo(float).tiny)
    if med == 0.0 or not np.any(keep):
        raise MeshError(f"{name}: every triangle has zero area; the mesh is not a solid")
    if not np.all(keep):
        f, lab, split = _split_caps(v, f, lab, ~keep)
        steps.append(f"dropped {split[0]} zero-area triangles"
                     + (f" ({split[1]} with a vertex on the opposite edge: the neighbour across "
                        "that edge was split at the vertex)" if split[1] else ""))
    # a duplicate repeats a triangle with its orientation; the same three vertices the
    # other way round are two bodies touching there, each keeps its face
    roll = np.argmin(f, axis=1)
    cyclic = np.take_along_axis(f, (roll[:, None] + np.arange(3)) % 3, axis=1)
    _, first = np.unique(cyclic, axis=0, return_index=True)
    if len(first) != len(f):
        steps.append(f"dropped {len(f) - len(first)} duplicate triangles")
        first = np.sort(first)
        f, lab = f[first], None if lab is None else lab[first]
    if len(f) < 4:
        raise MeshError(
            f"{name}: {len(f)} triangle(s) cannot enclose a volume; "
            "give the closed surface of a solid part"
        )
    return v, f, lab


def _close_cracks(v, f, lab, steps: list[str]):
    """A surface open only along cracks, closed; anything else unchanged (CRACK_RTOL).

    Two steps, on the boundary (the edges of one triangle) only:
    - boundary vertices within CRACK_RTOL of each other become one;
    - a boundary vertex on another boundary edge splits that edge's triangle there (a
      T-junction: one face meshed the shared edge with more points than its neighbour).
    The result is kept only when no boundary is left. A real hole is wider than the
    tolerance, so it stays open and is refused with its edges counted.
    """
    f = np.asarray(f, dtype=np.int64)
    _, eid = _edge_ids(f)
    if not np.any(np.bincount(eid.ravel()) == 1):
        return v, f, lab
    diag = float(np.linalg.norm(np.ptp(v[np.unique(f)], axis=0)))
    tol = CRACK_RTOL * diag
    f2, lab2 = f.copy(), None if lab is None else np.asarray(lab).copy()
    merged = splits = 0
    for _ in range(CRACK_ROUNDS):
        f2, lab2, made = _merge_boundary(v, f2, lab2, tol)
        merged += made
        f2, lab2, made = _split_t_junctions(v, f2, lab2, tol)
        splits += made
        counts = np.bincount(_edge_ids(f2)[1].ravel())
        if not np.any(counts == 1) or made == 0:
            break
    if np.any(counts == 1) or np.any(counts > 2):
        return v, f, lab  # not only cracks: refused as it came, with its own edge counts
    steps.append(f"closed cracks in the tessellation: {merged} boundary vertices within "
                 f"{CRACK_RTOL:g} of the size merged, {splits} T-junctions split")
    return v, f2, lab2


#: Rounds of merging and splitting a crack may take (each round resolves every
#: T-junction it finds; a vertex exposed by a split is resolved in the next).
CRACK_ROUNDS = 8


def _boundary(f):
    """(edges (b, 2) as directed in their triangle, triangle of each, its third vertex)."""
    e = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2)
    _, eid = _edge_ids(f)
    flat = eid.ravel()
    one = np.flatnonzero(np.bincount(flat)[flat] == 1)
    third = f.reshape(-1)[np.arange(len(flat)).reshape(-1, 3)[:, [2, 0, 1]].ravel()[one]]
    return e[one], one // 3, third


def _merge_boundary(v, f, lab, tol):
    """Boundary vertices within ``tol`` merged into the lowest index; triangles that
    collapse dropped. Returns (faces, labels, vertices merged)."""
    from scipy.spatial import cKDTree

    edges, _, _ = _boundary(f)
    bv = np.unique(edges)
    if len(bv) < 2:
        return f, lab, 0
    pairs = cKDTree(v[bv]).query_pairs(tol, output_type="ndarray")
    if not len(pairs):
        return f, lab, 0
    target = np.arange(len(v))
    for a, b in sorted((min(bv[i], bv[j]), max(bv[i], bv[j])) for i, j in pairs):
        ra, rb = target[a], target[b]
        while target[ra] != ra:
            ra = target[ra]
        while target[rb] != rb:
            rb = target[rb]
        if ra != rb:
            target[max(ra, rb)] = min(ra, rb)
    for i in range(len(target)):  # every vertex to its root
        r = i
        while target[r] != r:
            r = target[r]
        target[i] = r
    made = int(np.sum(target != np.arange(len(v))))
    f = target[f]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return f[keep], None if lab is None else lab[keep], made


def _split_t_junctions(v, f, lab, tol):
    """Each boundary edge with boundary vertices on it (within ``tol``, strictly between
    its ends) split there: its triangle becomes a fan from its third vertex. Returns
    (faces, labels, splits)."""
    from scipy.spatial import cKDTree

    edges, tris, third = _boundary(f)
    bv = np.unique(edges)
    if not len(edges):
        return f, lab, 0
    tree = cKDTree(v[bv])
    a, b = v[edges[:, 0]], v[edges[:, 1]]
    mid, half = 0.5 * (a + b), 0.5 * np.linalg.norm(b - a, axis=1)
    near = tree.query_ball_point(mid, half + tol)
    out_f, out_l, drop, splits = [], [], set(), 0
    for k, cand in enumerate(near):
        t = int(tris[k])
        if t in drop:
            continue
        ab = b[k] - a[k]
        length2 = float(ab @ ab)
        on = []
        for i in cand:
            p = bv[i]
            if p in (edges[k, 0], edges[k, 1]):
                continue
            s = float((v[p] - a[k]) @ ab) / length2
            if 0.0 < s < 1.0 and np.linalg.norm(v[p] - (a[k] + s * ab)) <= tol:
                on.append((s, int(p)))
        if not on:
            continue
        chain = [int(edges[k, 0])] + [p for _, p in sorted(on)] + [int(edges[k, 1])]
        drop.add(t)
        for x, y in zip(chain[:-1], chain[1:]):
            out_f.append([x, y, int(third[k])])
            if lab is not None:
                out_l.append(lab[t])
        splits += len(on)
    if not splits:
        return f, lab, 0
    keep = np.ones(len(f), bool)
    keep[list(drop)] = False
    f = np.vstack([f[keep], np.asarray(out_f, dtype=np.int64)])
    lab = None if lab is None else np.concatenate([lab[keep], np.asarray(out_l, dtype=lab.dtype)])
    return f, lab, splits


def _one_body(v, f, lab, body, name: str, scale: float, unit_name: str, steps: list[str]):
    """A closed manifold surface of one body (``body`` of several, by volume), unused
    vertices dropped, winding made consistent; (v, f, labels, voids).

    A shell that lies inside another (a cast cavity, a sealed tube's bore) is a *void* of
    that body, not a body (:func:`_nesting`): no pin reaches it, so it leaves the surface
    the planner sees, and ``voids`` ((v, 3), (k, 3)) keeps it for the mass properties."""
    neighbors = shell_graph(v, f, name)  # raises on holes and unpairable edges
    count, comp = _components(neighbors)
    void_of = _nesting(v, f, comp, count) if count > 1 else np.full(count, -1)
    bodies = np.flatnonzero(void_of < 0)
    if len(bodies) > 1 or body is not None:
        keep, picked = _pick_body(v, f, comp, void_of, body, name, scale, unit_name)
        f, comp = f[keep], comp[keep]
        lab = None if lab is None else lab[keep]
        if len(bodies) > 1:
            steps.append(f"kept body {body} of {len(bodies)} ({picked})")
    used, f = np.unique(f, return_inverse=True)  # drop unreferenced vertices
    v, f = v[used], f.reshape(-1, 3)
    if not _winding_consistent(f):
        import trimesh  # rare: orient by trimesh's propagation over the face graph

        mesh = trimesh.Trimesh(v, f, process=False)
        trimesh.repair.fix_winding(mesh)
        f = np.asarray(mesh.faces, dtype=np.int64)
        steps.append("made triangle winding consistent")
    in_void = void_of[comp] >= 0
    if not in_void.any():
        return v, f, lab, None
    voids = _as_cavities(v, f[in_void], comp[in_void])
    shells = len(np.unique(comp[in_void]))
    ext = _extent(voids[0], scale / UNITS.get(unit_name, 1.0), unit_name)
    steps.append(f"{shells} closed inner void{'s' if shells > 1 else ''} ({ext}) left out of "
                 "the surface: no pin reaches it; the mass and inertia leave it out")
    lab = None if lab is None else lab[~in_void]
    used, f = np.unique(f[~in_void], return_inverse=True)
    return v[used], f.reshape(-1, 3), lab, voids


def _extent(points: np.ndarray, factor: float, unit_name: str) -> str:
    """"a x b x c unit": the bounding box of ``points``, its sides times ``factor`` (the
    unit's per number of ``points``)."""
    return f"{' x '.join(f'{e:.4g}' for e in np.ptp(points, axis=0) * factor)} {unit_name}"


def _nesting(v, f, comp, count: int) -> np.ndarray:
    """(count,) int: for each shell (edge-connected component) the shell it is a void of,
    -1 for a body's outer shell. A shell inside an odd number of others is a void of the
    innermost of them; inside an even number (a loose part in a cavity), a body of its own.
    Inside means: the other shell's winding number at its vertices (the median of up to
    NEST_PROBES of them, so that a shared vertex of touching bodies cannot decide) is
    above one half."""
    tri = v[f]
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, comp, tri.min(axis=1))
    np.maximum.at(hi, comp, tri.max(axis=1))
    inside = np.zeros((count, count), bool)  # [j, i]: shell i inside shell j
    shells: dict = {}  # j: its triangles, for those some shell may lie in
    for i in range(count):
        boxed = np.flatnonzero(np.all(lo <= lo[i], axis=1) & np.all(hi >= hi[i], axis=1))
        boxed = boxed[boxed != i]
        if not len(boxed):
            continue
        mine = np.unique(f[comp == i])
        probes = v[mine[np.linspace(0, len(mine) - 1, min(NEST_PROBES, len(mine))).astype(int)]]
        for j in boxed:
            if j not in shells:
                shells[j] = tri[comp == j]
            inside[j, i] = np.median(np.abs(_winding_numbers(shells[j], probes))) > 0.5
    depth = inside.sum(axis=0)
    void_of = np.full(count, -1)
    for i in np.flatnonzero(depth % 2 == 1):
        around = np.flatnonzero(inside[:, i])
        void_of[i] = around[np.argmax(depth[around])]  # the innermost shell around it
    return void_of


def _winding_numbers(tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(m,) the winding number of the closed surface ``tri`` (t, 3, 3) at ``points`` (m, 3):
    the triangles' solid angles (Van Oosterom and Strackee) over 4 pi; 1 inside, 0 outside
    (-1 inside an inside-out surface)."""
    out = np.empty(len(points))
    for k, p in enumerate(points):
        a, b, c = tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
               + np.einsum("ij,ij->i", b, c) * la + np.einsum("ij,ij->i", c, a) * lb)
        out[k] = 2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi)
    return out


def _as_cavities(v, f, shell):
    """(vertices, faces) of the void shells ``f`` (``shell``: each face's shell), each wound
    as a cavity (facing into it: negative signed volume), so that the mass properties of
    the outer surface and the voids together leave the voids out."""
    f = f.copy()
    for k in np.unique(shell):
        sel = shell == k
        if mass_properties(v, f[sel])[0] > 0:
            f[sel] = f[sel][:, ::-1]
    used, f = np.unique(f, return_inverse=True)
    return v[used], f.reshape(-1, 3)


def _outward(v, f, name: str, scale: float, unit_name: str, steps: list[str]) -> np.ndarray:
    """The faces wound outward (an inside-out mesh inverted, with a warning); a MeshError
    when the surface encloses no volume; a warning when the size suggests a wrong unit."""
    bbox = np.ptp(v, axis=0)
    vol = mass_properties(v, f)[0]
    if not np.isfinite(vol) or abs(vol) <= VOLUME_RTOL * float(np.prod(bbox)) or np.any(bbox == 0):
        raise MeshError(
            f"{name}: the closed surface encloses no volume (volume {vol:.3g}); "
            "a fixture needs a solid part"
        )
    if vol < 0:
        f = f[:, ::-1].copy()
        steps.append("inverted inside-out mesh (normals now point outward)")
        warnings.warn(f"{name}: mesh was inside-out; inverted it", stacklevel=4)
    size_m = float(np.linalg.norm(bbox)) * scale
    if not SIZE_WARN_MIN <= size_m <= SIZE_WARN_MAX:
        warnings.warn(
            f"{name}: the part is {size_m:.4g} m across read in {unit_name}; if that is not "
            "its real size, give its unit with --units (m, cm, mm, in)", stacklevel=4)
    return f


def _pick_body(v, f, comp, void_of, body, name, scale, unit_name):
    """(mask of the faces of body ``body``, its description): a body is an outer shell
    with its voids (``void_of``, :func:`_nesting`), bodies ordered by volume (the outer
    shell's less its voids'), largest first; a MeshError listing them when ``body`` is
    None."""
    tri = v[f]
    vols = np.zeros(len(void_of))
    np.add.at(vols, comp, np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6)
    net = np.abs(vols)
    for k in np.flatnonzero(void_of >= 0):
        net[void_of[k]] -= net[k]
    bodies = np.flatnonzero(void_of < 0)
    order = bodies[np.argsort(-net[bodies], kind="stable")]
    per_unit = scale / UNITS.get(unit_name, 1.0)

    def describe(k):
        return f"{k}: {_extent(v[np.unique(f[comp == order[k]])], per_unit, unit_name)}"

    count = len(bodies)
    if body is None:
        listing = "; ".join(describe(k) for k in range(min(count, 8)))
        touch = bool(np.any(np.bincount(_edge_ids(f)[1].ravel()) > 2))
        raise MeshError(
            f"{name}: the file holds {count} separate bodies ({listing}{'; ...' if count > 8 else ''})"
            + (", some touching: an assembly exported as one" if touch else "")
            + "; a fixture holds one rigid part: pick one with --body N"
        )
    if not 0 <= body < count:
        raise OptionError(f"body={body}: {name} has bodies 0..{count - 1}")
    owner = np.where(void_of[comp] >= 0, void_of[comp], comp)
    return owner == order[body], describe(body)


def _build(v, f, neighbors, labels, cad_faces, scale, unit_name, name, steps, remesh,
           voids=None) -> Part:
    """The Part: geometry from the input's numbers, then converted to metres; ``voids``
    (wound as cavities) count in its mass properties only."""
    from .cad import exact_normals, revolution_axis

    solid_v, solid_f = v, f
    if voids is not None:
        solid_v, solid_f = np.vstack([v, voids[0]]), np.vstack([f, voids[1] + len(v)])
    volume, com, inertia = mass_properties(solid_v, solid_f)  # unit density, about the COM
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dbl = np.linalg.norm(cross, axis=1)
    outward = cross / dbl[:, None]
    centroids = tri.mean(axis=1)
    revolution = None
    analytic = 0
    if cad_faces is not None and labels is not None:
        outward, ok = exact_normals(centroids, outward, labels, cad_faces)
        analytic = int(ok.sum())
        revolution = revolution_axis(cad_faces, float(np.linalg.norm(np.ptp(v, axis=0))))
        if revolution is not None:
            revolution = (tuple(float(x) * scale for x in revolution[0]),
                          tuple(float(x) for x in revolution[1]))
        steps.append(f"{len(cad_faces)} CAD faces; exact normals on {analytic} of {len(f)} "
                     "triangles (analytic faces)")
    rho = float(np.max(np.linalg.norm(v - com, axis=1)))
    source = {
        "path": name,
        "sha256": None,
        "triangles": int(len(f)),
        "units": unit_name,
        "scale": scale,
        "preprocess": steps,
        "remesh": remesh,
    }
    return Part(
        vertices=v * scale,
        faces=f,
        centroids=centroids * scale,
        normals=-outward,
        areas=0.5 * dbl * scale**2,
        neighbors=neighbors,
        center_mass=com * scale,
        volume=volume * scale**3,
        rho=rho * scale,
        source=source,
        inertia=inertia * scale**5,
        scale=float(scale),
        unit_centroids=centroids,
        unit_vertices=v,
        unit_center=com,
        unit_rho=rho,
        face_ids=None if labels is None else np.asarray(labels, dtype=np.int64),
        cad_faces=None if cad_faces is None else scale_faces(cad_faces, scale),
        revolution=revolution,
    )


def mass_properties(vertices: np.ndarray, faces: np.ndarray):
    """(volume, centre of mass (3,), inertia (3, 3) about it) of the solid a closed outward
    surface bounds, at unit density: a signed tetrahedron per triangle with the origin
    (divergence theorem; the second moment of a tetrahedron (0, a, b, c) is
    det/120 (a a^T + b b^T + c c^T + s s^T), s = a + b + c). The origin is moved to the
    bounding-box centre first, so far-off parts lose no precision."""
    origin = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    t = vertices[faces] - origin
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = float(det.sum() / 6.0)
    if volume == 0.0 or not np.isfinite(volume):
        return volume, origin.copy(), np.zeros((3, 3))
    s = a + b + c
    com = (det[:, None] * s).sum(axis=0) / (24.0 * volume)
    second = np.einsum("i,ij,ik->jk", det, a, a) + np.einsum("i,ij,ik->jk", det, b, b) \
        + np.einsum("i,ij,ik->jk", det, c, c) + np.einsum("i,ij,ik->jk", det, s, s)
    cov = second / 120.0 - volume * np.outer(com, com)  # about the centre of mass
    inertia = np.trace(cov) * np.eye(3) - cov
    return volume, com + origin, inertia


def _winding_consistent(faces: np.ndarray) -> bool:
    """Every edge of a closed manifold mesh is used once in each direction."""
    directed = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    key = directed[:, 0] * (int(faces.max()) + 1) + directed[:, 1]
    return len(np.unique(key)) == len(key)


class RayCaster:
    """Rays against every triangle of a part: a uniform grid of cells, each listing the
    triangles whose bounding box meets it, walked cell by cell along each ray (Amanatides
    and Woo's 3-D DDA), and Moller-Trumbore in the cells a ray crosses; compiled, so a
    ray over a 100,000-triangle part costs microseconds. trimesh's ray module would need
    rtree or embree for the same."""

    def __init__(self, part: Part):
        tri = np.ascontiguousarray(part.vertices[part.faces], dtype=np.float64)
        self.tri = tri
        self.eps = 1e-12 * part.size
        # about one cell per triangle, cubic cells, at most RAY_GRID_MAX along an axis
        self.lo, self.cell, self.dims = uniform_grid(tri.reshape(-1, 3), 1e-9 * part.size,
                                                     len(tri), 1.0, RAY_GRID_MAX)
        self.starts, self.items = _grid_cells(tri, self.lo, self.cell, self.dims)

    def first_hits(self, origins, directions) -> np.ndarray:
        """(q,) distances along each ray from ``origins`` (q, 3) along unit ``directions``
        (q, 3), beyond eps, to the first triangle it crosses; inf where it crosses none."""
        o = np.ascontiguousarray(np.asarray(origins, dtype=np.float64).reshape(-1, 3))
        d = np.ascontiguousarray(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
        return _grid_rays(self.tri, self.starts, self.items, self.lo, self.cell, self.dims,
                          o, d, self.eps)

    def first_hit(self, origin, direction) -> float:
        """:meth:`first_hits` of one ray."""
        return float(self.first_hits(origin, direction)[0])


#: A ray grid has at most this many cells along its longest axis.
RAY_GRID_MAX = 128


def uniform_grid(points: np.ndarray, pad: float, count: int, per_cell: float, most: int):
    """(lo (3,), cell (3,), dims (3,) int64): a grid of near-cubic cells over the box of
    ``points`` widened by ``pad``, about ``per_cell`` of ``count`` items a cell and at most
    ``most`` cells along its longest axis; :func:`_grid_cells` sorts items into it."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = pad + 1e-300
    lo, span = lo - pad, (hi - lo) + 2 * pad
    cell = float(np.cbrt(np.prod(span) * per_cell / max(count, 1)))
    cell = max(cell, float(span.max()) / most)
    dims = np.maximum(1, np.ceil(span / cell).astype(np.int64))
    return lo, span / dims, dims


@numba.njit(cache=True, nogil=True)
def _grid_cells(tri, lo, cell, dims):
    """(starts (cells + 1,), items): the triangles of each cell (CSR), each triangle in
    every cell its bounding box meets."""
    n = tri.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    box = np.empty((n, 6), np.int64)
    counts = np.zeros(ncell + 1, np.int64)
    for t in range(n):
        for a in range(3):
            mn = min(tri[t, 0, a], tri[t, 1, a], tri[t, 2, a])
            mx = max(tri[t, 0, a], tri[t, 1, a], tri[t, 2, a])
            box[t, a] = min(max(int((mn - lo[a]) / cell[a]), 0), dims[a] - 1)
            box[t, 3 + a] = min(max(int((mx - lo[a]) / cell[a]), 0), dims[a] - 1)
        for i in range(box[t, 0], box[t, 3] + 1):
            for j in range(box[t, 1], box[t, 4] + 1):
                for k in range(box[t, 2], box[t, 5] + 1):
                    counts[(i * dims[1] + j) * dims[2] + k + 1] += 1
    starts = np.cumsum(counts)
    fill = starts[:-1].copy()
    items = np.empty(starts[-1], np.int64)
    for t in range(n):
        for i in range(box[t, 0], box[t, 3] + 1):
            for j in range(box[t, 1], box[t, 4] + 1):
                for k in range(box[t, 2], box[t, 5] + 1):
                    c = (i * dims[1] + j) * dims[2] + k
                    items[fill[c]] = t
                    fill[c] += 1
    return starts, items


@numba.njit(cache=True, nogil=True)
def _ray_triangle(o, d, tri, t, eps):
    """Moller-Trumbore: the distance along (o, d) to triangle t beyond eps, or inf."""
    ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
    e1x, e1y, e1z = tri[t, 1, 0] - ax, tri[t, 1, 1] - ay, tri[t, 1, 2] - az
    e2x, e2y, e2z = tri[t, 2, 0] - ax, tri[t, 2, 1] - ay, tri[t, 2, 2] - az
    hx, hy, hz = d[1] * e2z - d[2] * e2y, d[2] * e2x - d[0] * e2z, d[0] * e2y - d[1] * e2x
    a = e1x * hx + e1y * hy + e1z * hz
    if abs(a) <= eps:
        return np.inf
    f = 1.0 / a
    sx, sy, sz = o[0] - ax, o[1] - ay, o[2] - az
    u = f * (sx * hx + sy * hy + sz * hz)
    if u < 0.0 or u > 1.0:
        return np.inf
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = f * (d[0] * qx + d[1] * qy + d[2] * qz)
    if v < 0.0 or u + v > 1.0:
        return np.inf
    s = f * (e2x * qx + e2y * qy + e2z * qz)
    return s if s > eps else np.inf


@numba.njit(cache=True, nogil=True)
def _grid_rays(tri, starts, items, lo, cell, dims, origins, dirs, eps):
    out = np.full(origins.shape[0], np.inf)
    hi = lo + cell * dims
    for r in range(origins.shape[0]):
        o, d = origins[r], dirs[r]
        # clip the ray to the grid's box
        t0, t1 = 0.0, np.inf
        for a in range(3):
            if abs(d[a]) < 1e-300:
                if o[a] < lo[a] or o[a] > hi[a]:
                    t1 = -1.0
            else:
                ta, tb = (lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]
                t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t1 < t0:
            continue
        idx = np.empty(3, np.int64)
        step = np.empty(3, np.int64)
        tmax = np.empty(3)
        tdelta = np.empty(3)
        for a in range(3):
            x = o[a] + t0 * d[a]
            idx[a] = min(max(int((x - lo[a]) / cell[a]), 0), dims[a] - 1)
            if d[a] > 0:
                step[a] = 1
                tmax[a] = (lo[a] + (idx[a] + 1) * cell[a] - o[a]) / d[a]
                tdelta[a] = cell[a] / d[a]
            elif d[a] < 0:
                step[a] = -1
                tmax[a] = (lo[a] + idx[a] * cell[a] - o[a]) / d[a]
                tdelta[a] = -cell[a] / d[a]
            else:
                step[a] = 0
                tmax[a] = np.inf
                tdelta[a] = np.inf
        best = np.inf
        while True:
            c = (idx[0] * dims[1] + idx[1]) * dims[2] + idx[2]
            for k in range(starts[c], starts[c + 1]):
                s = _ray_triangle(o, d, tri, items[k], eps)
                if s < best:
                    best = s
            a = 0
            if tmax[1] < tmax[a]:
                a = 1
            if tmax[2] < tmax[a]:
                a = 2
            if best <= tmax[a]:  # the nearest hit lies in the cells walked already
                break
            idx[a] += step[a]
            if idx[a] < 0 or idx[a] >= dims[a]:
                break
            tmax[a] += tdelta[a]
        out[r] = best
    return out


def smooth_components(part: Part, degrees: float) -> tuple[int, np.ndarray]:
    """(count, label per triangle): the triangles grouped by connected smooth
    neighbourhoods, the edge-connected components once every neighbour whose normal differs
    by ``degrees`` or more is cut (made the triangle itself)."""
    own = np.repeat(np.arange(part.triangle_count)[:, None], 3, axis=1)
    smooth = np.einsum("ijk,ik->ij", part.normals[part.neighbors], part.normals) > np.cos(
        np.radians(degrees))
    return _components(np.where(smooth, part.neighbors, own))


def _components(neighbors: np.ndarray):
    """(count, label per triangle) of the edge-connected components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(neighbors)
    rows = np.repeat(np.arange(n), 3)
    g = coo_matrix((np.ones(rows.size, np.int8), (rows, neighbors.ravel())), shape=(n, n))
    count, label = connected_components(g, directed=False)
    return int(count), label
