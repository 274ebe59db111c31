"""MuJoCo models built in memory with :class:`mujoco.MjSpec`: the one builder of the
physics scene (:mod:`fixverify.sim.scene`) and of the picture
(:mod:`fixverify.report.pictures`).

A model is a spec (:func:`new_spec`), the part's meshes on a body (:func:`add_meshes`), a
pin per contact (:func:`add_pin`), compiled by :func:`compile_spec`. Mesh vertices go to
MuJoCo as float32 and merged as its STL reader merges them (:func:`float32_mesh`), so a
scene compiles bit for bit as the XML-and-STL scenes of earlier versions did.

>>> import numpy as np
>>> from fixverify.shapes import cube
>>> v, f = cube(4)
>>> spec = new_spec(offwidth=64, offheight=48)
>>> geoms = add_meshes(spec, spec.worldbody, [(v, f)], "part")
>>> add_pin(spec.worldbody, np.array([0.0, 0.0, 0.6]), np.array([0.0, 0.0, 0.8]),
...         radius=0.05, rgba=(0.85, 0.2, 0.15, 1.0), tip="c1", shaft="c1_shaft")
>>> m = compile_spec(spec)
>>> m.nmesh, m.ngeom
(1, 3)
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import OptionError

__all__ = ["add_meshes", "add_pin", "compile_spec", "float32_mesh", "new_spec"]

#: A mesh of less volume than this (m^3) takes a shell's inertia: MuJoCo refuses a solid's
#: below its mjMINVAL (1e-15, "mesh volume is too small"), and a body's explicit inertia
#: never uses it.
MESH_MIN_VOLUME = 1e-12

INTEGRATORS = {"discrete": mujoco.mjtIntegrator.mjINT_DISCRETE,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def new_spec(*, offwidth: int = 1280, offheight: int = 960) -> mujoco.MjSpec:
    """An empty spec: angles in radians, inertias as given (no balancing), an offscreen
    buffer of ``offwidth`` x ``offheight`` pixels."""
    spec = mujoco.MjSpec()
    spec.modelname = "fixverify"
    spec.compiler.degree = False
    spec.compiler.balanceinertia = False
    spec.visual.global_.offwidth = int(offwidth)
    spec.visual.global_.offheight = int(offheight)
    return spec


def add_meshes(spec: mujoco.MjSpec, body, meshes, prefix: str, *,
               rgba=(0.7, 0.72, 0.75, 1.0), contype: int = 0, conaffinity: int = 0,
               group: int = 0, prepared: bool = False) -> list:
    """A mesh geom on ``body`` for each (vertices (n, 3) float, faces (m, 3) int) of
    ``meshes`` (already in the body's frame; ``prepared``: already as
    :func:`float32_mesh` makes them): mesh ``{prefix}{i}``, geom ``part_{prefix}{i}``.
    Returns the geoms."""
    geoms = []
    for i, (v, f) in enumerate(meshes):
        mesh = spec.add_mesh()
        mesh.name = f"{prefix}{i}"
        verts, faces = (v, f) if prepared else float32_mesh(v, f)
        mesh.uservert = verts.reshape(-1)
        mesh.userface = faces.reshape(-1)
        if _volume(verts, faces) < MESH_MIN_VOLUME:
            # a sliver (a lofted slab between two rings of a fillet 4 um apart): MuJoCo
            # refuses its volume as a solid's; its inertia is never used (the part's body
            # has its own), and a shell's is defined
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        g = body.add_geom()
        g.name = f"part_{prefix}{i}"
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = mesh.name
        g.group = group
        g.contype, g.conaffinity = contype, conaffinity
        g.rgba = rgba
        geoms.append(g)
    return geoms


def _volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """The closed mesh's volume (divergence theorem), from its float32 corners."""
    t = np.asarray(verts, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    return abs(float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum())) / 6.0


def add_pin(body, centre: np.ndarray, end: np.ndarray | None, *, radius: float, rgba,
            tip: str | None = None, shaft: str | None = None, collide: dict | None = None,
            group: int = 1) -> None:
    """A pin on ``body``: with a ``tip`` name, a ball of ``radius`` centred at ``centre``
    (3,); with an ``end`` (3,), its shaft: a cylinder of ``radius`` from ``centre`` to
    ``end``, named ``shaft``. ``collide`` sets contype, conaffinity, margin and gap on both
    (default: they collide with nothing)."""

    def geom(kind, name):
        g = body.add_geom()
        if name:
            g.name = name
        g.type = kind
        g.size = [radius, 0.0, 0.0]
        g.group = group
        g.rgba = rgba
        for key, value in (collide or {"contype": 0, "conaffinity": 0}).items():
            setattr(g, key, value)
        return g

    if tip is not None:
        geom(mujoco.mjtGeom.mjGEOM_SPHERE, tip).pos = np.asarray(centre, dtype=np.float64)
    if end is not None:
        geom(mujoco.mjtGeom.mjGEOM_CYLINDER, shaft).fromto = np.concatenate(
            [np.asarray(centre, dtype=np.float64), np.asarray(end, dtype=np.float64)])


def float32_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float32, faces (m, 3) int32) as MuJoCo makes them of an STL file:
    the triangles' corners in float32, equal corners merged, in the order of their first
    appearance. The compiled mesh (its vertices, hull and inertia) is then bit for bit the
    one MuJoCo compiles from the STL that ``fixverify scene`` used to write."""
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)].astype(np.float32)
    corners = corners.reshape(-1, 3)
    _, first, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return corners[first[order]], rank[inverse.reshape(-1)].reshape(-1, 3).astype(np.int32)


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """The compiled model; an OptionError with MuJoCo's first line when it refuses."""
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo compile errors are ValueError
        raise OptionError(f"MuJoCo rejected the scene: {str(exc).splitlines()[0]}") from None
