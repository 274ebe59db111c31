"""STEP (and STP) input through cascadio, OpenCASCADE's tessellation as trimesh uses it.

cascadio turns the B-rep into a GLB whose mesh carries, per triangle, the index of the CAD
face it tessellates, and for analytic faces the surface itself (plane, cylinder, cone,
sphere, torus with its parameters). We keep both: every triangle knows its CAD face and
surface type through remeshing, contacts name their face, and on an analytic face the
contact normal is the surface's exact normal at the contact, not the facet's.

Coordinates arrive in metres (glTF's unit): cascadio honours the STEP file's own length
unit. Its name is read from the file's header so that ``units=...`` can override it.
"""

from __future__ import annotations

import json
import os
import re
import struct
from dataclasses import dataclass

import numpy as np

from ..errors import MeshError

__all__ = ["CadMesh", "STEP_SUFFIXES", "exact_normals", "read_step", "revolution_axis",
           "step_unit", "without_colours"]

STEP_SUFFIXES = (".step", ".stp")
#: Surface types a triangle can carry; "other" is a B-spline or any non-analytic face.
SURFACE_TYPES = ("plane", "cylinder", "cone", "sphere", "torus", "other")
#: Tessellation chord tolerance relative to each edge's length (cascadio tol_relative),
#: and the angular deflection in radians: fine enough that facets follow curved faces to
#: ~1e-4 of their size, coarse enough that a machined part stays in a few 10^4 triangles.
TOL_RELATIVE, TOL_ANGULAR = 0.002, 0.2
#: A solid whose tessellation is still open after its cracks are closed is tessellated
#: again this many times finer: each face then meshes its edges with more points, and a
#: neighbour's that missed them at the default may now meet them.
RETESSELLATE = 5.0

_UNITS = {".MILLI.": ("mm", 1e-3), ".CENTI.": ("cm", 1e-2), "$": ("m", 1.0), ".KILO.": ("km", 1e3),
          ".MICRO.": ("um", 1e-6)}


@dataclass(frozen=True)
class CadMesh:
    """A tessellated STEP solid: metres, one label per triangle, the CAD faces."""

    vertices: np.ndarray  # (v, 3) float, metres
    faces: np.ndarray  # (f, 3) int
    face_ids: np.ndarray  # (f,) int, index into ``cad_faces``
    cad_faces: tuple  # dicts: {"index", "type", and the surface's parameters}
    unit: tuple  # (name, metres per unit) of the file's own length unit
    bodies: tuple  # names of the GLB meshes (STEP solids or assembly components)
    notes: tuple = ()  # what reading it took beyond the plain tessellation
    surfaces: bool = False  # the file declares a surface model (open shells) too


def step_unit(path: str, data: bytes | None = None) -> tuple[str, float]:
    """The STEP file's length unit as (name, metres per unit); (m, 1) if none is named.
    ``data``: the file's bytes when the caller has read them already."""
    if data is None:
        with open(path, "rb") as fh:
            data = fh.read()
    text = data.decode("latin-1", errors="replace")
    m = re.search(r"CONVERSION_BASED_UNIT\s*\(\s*'([^']+)'", text)
    if m and "LENGTH_UNIT" in text[max(0, m.start() - 200): m.end() + 200]:
        name = m.group(1).strip().upper()
        if name in ("INCH", "IN"):
            return "in", 0.0254
        if name in ("FOOT", "FT"):
            return "ft", 0.3048
    m = re.search(r"LENGTH_UNIT\s*\(\s*\)\s*NAMED_UNIT\s*\(\s*\*\s*\)\s*SI_UNIT\s*\(\s*([^,]+),",
                  text)
    if m and m.group(1).strip() in _UNITS:
        return _UNITS[m.group(1).strip()]
    return "m", 1.0


def _glb(data: bytes):
    if len(data) < 20 or data[:4] != b"glTF":
        raise ValueError("not a GLB")
    jlen = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + jlen])
    off = 20 + jlen
    blen = struct.unpack("<I", data[off:off + 4])[0]
    return doc, data[off + 8: off + 8 + blen]


def _accessor(doc, binary, i):
    a = doc["accessors"][i]
    view = doc["bufferViews"][a["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[a["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    arr = np.frombuffer(binary, dtype=dtype, count=a["count"] * width, offset=start)
    return arr.reshape(a["count"], width) if width > 1 else arr


def _node_matrix(node) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    if "scale" in node:
        m = m @ np.diag(list(node["scale"]) + [1.0])
    if "rotation" in node:
        x, y, z, w = node["rotation"]
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        rm = np.eye(4)
        rm[:3, :3] = r
        m = rm @ m
    if "translation" in node:
        t = np.eye(4)
        t[:3, 3] = node["translation"]
        m = t @ m
    return m


def read_step(path: str, tol_relative: float = TOL_RELATIVE,
              tol_angular: float = TOL_ANGULAR) -> CadMesh:
    """Tessellate a STEP file with its CAD faces (see module doc); MeshError on failure.
    ``tol_relative`` and ``tol_angular``: the tessellation's chord (relative to each edge)
    and angle tolerances.

    A solid whose faces carry different colours comes out of cascadio as one primitive per
    colour, and only the first primitive names its CAD faces; such a file is tessellated
    again with its colours taken out (:func:`without_colours`), and ``notes`` says so."""
    with open(path, "rb") as fh:
        data, notes = _as_written(fh.read())
    doc, binary = _tessellate(path, data, tol_relative, tol_angular)
    unlabelled = _unlabelled_primitives(doc)
    if unlabelled:
        doc, binary = _tessellate(path, without_colours(data), tol_relative, tol_angular)
        notes += (f"read without its face colours: they split the solid into {unlabelled + 1} "
                  "meshes, and only the first named its CAD faces",)
    return _cad_mesh(path, data, doc, binary, notes)


def _as_written(data: bytes) -> tuple[bytes, tuple]:
    """(the STEP file's bytes as ISO 10303-21 writes them, notes): a byte-order mark that
    a Windows editor or PDM system put before ``ISO-10303-21;`` (OpenCASCADE then reads
    nothing) taken off, a UTF-16 file written back as Latin-1 (STEP's own characters)."""
    if data.startswith(b"\xef\xbb\xbf"):
        return data[3:], ("read past a UTF-8 byte-order mark before its header",)
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        text = data.decode("utf-16", errors="replace")
        return text.encode("latin-1", errors="replace"), ("read as UTF-16 text, written back as "
                                                          "Latin-1 for OpenCASCADE",)
    return data, ()


def _tessellate(path: str, data: bytes, tol_relative: float, tol_angular: float):
    """cascadio's GLB of the STEP ``data`` as (json document, binary chunk)."""
    try:
        import cascadio
    except ImportError:  # pragma: no cover - a default dependency
        raise MeshError(
            f"{path}: reading STEP needs cascadio, which fixverify installs by default; "
            "reinstall fixverify (pip install fixverify), or export the part as STL"
        ) from None
    try:
        glb = cascadio.to_glb_bytes(data, cascadio.FileType.STEP, tol_linear=tol_relative,
                                    tol_angular=tol_angular, tol_relative=True,
                                    merge_primitives=True, use_parallel=False,
                                    include_brep=True)
        return _glb(glb)
    except Exception:  # cascadio returns empty bytes or raises on files it cannot read
        raise MeshError(
            f"{path}: OpenCASCADE could not read it as STEP; export the part again "
            "(AP203/AP214/AP242) or as STL"
        ) from None


def _triangle_primitives(doc):
    """(node, primitive) for every triangle primitive of a mesh node, in file order."""
    for node in doc.get("nodes", []):
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]].get("primitives", []):
                if prim.get("mode", 4) == 4:
                    yield node, prim


def _world_matrices(doc) -> dict:
    """{id(node): its 4 x 4 placement in the file's frame}: its own transform after every
    parent's (an assembly places a part through the nodes above it, and a part exported
    as an assembly of one sits under its root's placement)."""
    nodes = doc.get("nodes", [])
    parent = {c: k for k, n in enumerate(nodes) for c in n.get("children", [])}
    world: dict = {}

    def of(k: int) -> np.ndarray:
        if k not in world:
            own = _node_matrix(nodes[k])
            world[k] = own if k not in parent else of(parent[k]) @ own
        return world[k]

    return {id(n): of(k) for k, n in enumerate(nodes)}


def _unlabelled_primitives(doc) -> int:
    """How many triangle primitives carry no CAD faces (TM_brep_faces)."""
    return sum("TM_brep_faces" not in prim.get("extensions", {})
               for _, prim in _triangle_primitives(doc))


#: The STEP entities that colour faces and solids: a styled item (and its overrides) ties a
#: presentation style to a face or solid, and a presentation representation lists them.
_COLOURING = re.compile(rb"#\d+\s*=\s*(?:(?:CONTEXT_DEPENDENT_)?OVER_RIDING_)?STYLED_ITEM\s*\(|"
                        rb"#\d+\s*=\s*MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION"
                        rb"\s*\(")


def without_colours(data: bytes) -> bytes:
    """The STEP file ``data`` with the entities that colour its faces taken out (the
    styles they point to stay, unused); its geometry and topology are untouched."""
    out, pos = [], 0
    for m in _COLOURING.finditer(data):
        if m.start() < pos:
            continue
        end, quoted = m.end(), False
        while end < len(data):  # the entity's ';', outside its quoted strings
            c = data[end]
            if c == 0x27:  # '
                quoted = not quoted
            elif c == 0x3B and not quoted:  # ;
                break
            end += 1
        out.append(data[pos:m.start()])
        pos = end + 1
    out.append(data[pos:])
    return b"".join(out)


#: A STEP surface model: faces that bound no solid (a construction or reference surface,
#: exported beside the part's solid).
_SURFACE_MODEL = re.compile(rb"\b(?:OPEN_SHELL|SHELL_BASED_SURFACE_MODEL)\s*\(")


def _cad_mesh(path: str, data: bytes, doc, binary, notes: tuple) -> CadMesh:
    """The GLB's nodes as one CadMesh: vertices moved by their node, CAD faces numbered
    across primitives."""
    verts, faces, ids, cad, names = [], [], [], [], []
    base = count_v = 0
    last = None
    placed = _world_matrices(doc)
    for node, prim in _triangle_primitives(doc):
        if last is not None and node is not last:
            names.append(_body_name(last, doc, len(names)))
        last = node
        mat = placed[id(node)]
        pos = _accessor(doc, binary, prim["attributes"]["POSITION"]).astype(np.float64)
        pos = pos @ mat[:3, :3].T + mat[:3, 3]
        tri = _accessor(doc, binary, prim["indices"]).astype(np.int64).reshape(-1, 3)
        ext = prim.get("extensions", {}).get("TM_brep_faces", {})
        if "faceIndices" in ext:
            fid = _accessor(doc, binary, ext["faceIndices"]).astype(np.int64)
        else:
            fid = np.zeros(len(tri), np.int64)
        info = ext.get("faces", [])
        count = int(fid.max()) + 1 if len(fid) else 0
        for k in range(count):
            d = dict(info[k]) if k < len(info) and isinstance(info[k], dict) else {}
            d = _transform_face(d, mat)
            d["index"] = len(cad)
            d.setdefault("type", "other")
            if d["type"] not in SURFACE_TYPES:
                d["type"] = "other"
            d["body"] = len(names)
            d.pop("face_index", None)
            cad.append(d)
        verts.append(pos)
        faces.append(tri + count_v)
        ids.append(fid + base)
        count_v += len(pos)
        base += count
    if last is not None:
        names.append(_body_name(last, doc, len(names)))
    if not faces or sum(len(f) for f in faces) == 0:
        raise MeshError(f"{path}: the STEP file holds no solid to tessellate; export the part "
                        "as a solid body")
    return CadMesh(np.vstack(verts), np.vstack(faces), np.concatenate(ids), tuple(cad),
                   step_unit(path, data), tuple(names), notes,
                   bool(_SURFACE_MODEL.search(data)))


def _body_name(node, doc, k: int) -> str:
    return str(node.get("name") or doc["meshes"][node["mesh"]].get("name") or f"body{k}")


def _transform_face(d: dict, mat: np.ndarray) -> dict:
    """A face's parameters moved by a node transform (rigid; scale taken as uniform)."""
    if np.allclose(mat, np.eye(4)):
        return d
    r, t = mat[:3, :3], mat[:3, 3]
    s = float(np.cbrt(abs(np.linalg.det(r))))
    out = dict(d)
    for key in ("origin", "center", "apex"):
        if key in d:
            out[key] = (r @ np.asarray(d[key], float) + t).tolist()
    for key in ("normal", "axis", "x_dir"):
        if key in d:
            v = r @ np.asarray(d[key], float)
            out[key] = (v / np.linalg.norm(v)).tolist()
    for key in ("radius", "major_radius", "minor_radius", "ref_radius"):
        if key in d:
            out[key] = float(d[key]) * s
    return out


def exact_normals(points: np.ndarray, facet_outward: np.ndarray, face_ids: np.ndarray,
                  cad_faces) -> tuple[np.ndarray, np.ndarray]:
    """Outward normals of the analytic CAD faces at ``points`` (m, 3).

    Returns (normals (m, 3), analytic (m,) bool); where a face is not analytic (or the
    formula is undefined, a point on a cylinder's axis) the facet normal is kept. Each
    surface normal is oriented to agree with the facet's outward normal.
    """
    n = np.array(facet_outward, dtype=np.float64, copy=True)
    ok = np.zeros(len(points), bool)
    for k, face in enumerate(cad_faces):
        sel = np.nonzero(face_ids == k)[0]
        if not len(sel):
            continue
        p = points[sel]
        kind = face.get("type")
        if kind == "plane":
            m = np.broadcast_to(np.asarray(face["normal"], float), p.shape).copy()
        elif kind == "cylinder":
            a = np.asarray(face["axis"], float)
            r = p - np.asarray(face["origin"], float)
            m = r - np.outer(r @ a, a)
        elif kind == "sphere":
            m = p - np.asarray(face["center"], float)
        elif kind == "cone":
            a = np.asarray(face["axis"], float)
            r = p - np.asarray(face["apex"], float)
            radial = r - np.outer(r @ a, a)
            radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-300)
            ang = float(face["semi_angle"])
            m = radial * np.cos(ang) - np.sign(r @ a)[:, None] * a * np.sin(ang)
        elif kind == "torus":
            a = np.asarray(face["axis"], float)
            q = p - np.asarray(face["center"], float)
            radial = q - np.outer(q @ a, a)
            radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-300)
            m = q - float(face["major_radius"]) * radial
        else:
            continue
        length = np.linalg.norm(m, axis=1)
        good = length > 1e-9 * max(1.0, float(np.max(np.abs(p))))
        m[good] /= length[good, None]
        flip = np.einsum("ij,ij->i", m, facet_outward[sel]) < 0
        m[flip] *= -1.0
        n[sel[good]] = m[good]
        ok[sel[good]] = True
    return n, ok


def revolution_axis(cad_faces, size: float):
    """(point, direction) of an axis every face is a surface of revolution about, or None.

    Cylinders, cones and tori must share one axis line, spheres have their centre on it and
    planes must be perpendicular to it; any other face (a B-spline) or a part of planes
    only (a box) is not a body of revolution here.
    """
    axes = [f for f in cad_faces if f.get("type") in ("cylinder", "cone", "torus")]
    if not axes or any(f.get("type") not in ("plane", "cylinder", "cone", "sphere", "torus")
                       for f in cad_faces):
        return None
    a = np.asarray(axes[0]["axis"], float)
    o = np.asarray(axes[0].get("origin", axes[0].get("apex", axes[0].get("center"))), float)
    tol = 1e-6 * size

    def off_axis(p):
        r = np.asarray(p, float) - o
        return np.linalg.norm(r - (r @ a) * a)

    for f in cad_faces:
        kind = f["type"]
        if kind == "plane":
            if abs(abs(np.dot(f["normal"], a)) - 1.0) > 1e-9:
                return None
        elif kind == "sphere":
            if off_axis(f["center"]) > tol:
                return None
        else:
            if abs(abs(np.dot(f["axis"], a)) - 1.0) > 1e-9:
                return None
            if off_axis(f.get("origin", f.get("apex", f.get("center")))) > tol:
                return None
    return o, a


def is_step(path: str) -> bool:
    return os.path.splitext(path)[1].lower() in STEP_SUFFIXES
