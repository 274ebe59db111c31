"""A built fixture's files: ``fixverify build PLAN_OR_FIXTURE -o DIR`` writes

* ``DIR/build.json``: the pose, the loading direction, every piece (kind, shape, centre,
  axes, size in the part's unit), each piece's clearance to the part, the interferences;
* ``DIR/fixture.glb``: the part and the hardware, one node per piece (metres);
* ``DIR/fixture.png``: the picture of the part, its pins and the hardware;
* ``DIR/fixture.step``: an assembly, one solid per piece (and the part, when it came from
  a STEP file), in millimetres, written with build123d (``pip install 'fixverify[cad]'``;
  without it the other files are written and the command says what to install).

build123d rather than cadquery (both wrap OpenCASCADE, checked on PyPI's metadata in
December 2026): build123d 0.13 builds with plain Python objects (``Box(l, w, h)`` moved
by a ``Location``), is typed, and takes the kernel without VTK (``cadquery-ocp-novtk``,
150 MB installed here) with ezdxf, sympy, scikit-learn and ipython beside it; cadquery 2.8
takes the kernel with VTK (``cadquery-ocp``) and adds casadi, nlopt, multimethod and the
trame web-viewer stack, for a fluent string-selector API fixverify does not need.
fixverify reads STEP with cascadio already, so CAD output is the only use: an optional
extra, ``fixverify[cad]``.

Every file is written to a temporary name and renamed.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..atomic import write_atomic
from ..planning.hardware import Build, Piece
from .page import FixtureView

__all__ = ["BuiltView", "cad_available", "piece_mesh", "upright", "write_build"]


class BuiltView(FixtureView):
    """A fixture with its hardware, as the pictures read it (``hardware``: the pieces)."""

    def __init__(self, fixture, build: Build, title_note: str | None = None):
        super().__init__(fixture)
        object.__setattr__(self, "hardware", build.pieces)
        object.__setattr__(self, "title_note", title_note)


def upright(fixture, build: Build):
    """(view, part) to draw: the built fixture turned so that its base plate lies at the
    bottom (the plate's frame, its up along +z: :func:`~fixverify.planning.hardware.plate_frame`),
    so that a fixture standing on its side or upside down is drawn as it stands (its pins
    in holes turned with it); as it is when it stands on +z."""
    from dataclasses import replace

    from ..geometry.mesh import part_from_arrays
    from ..planning.hardware import axis_name, plate_frame

    part = fixture.part
    if np.allclose(build.up, [0.0, 0.0, 1.0]):
        return BuiltView(fixture, build), part
    turn = plate_frame(np.asarray(build.up, dtype=np.float64), part.datum_axes).T  # rows: the plate's x, y, up
    unit = part.source.get("units") or "m"
    drawn = part_from_arrays(part.vertices @ turn.T / part.scale, part.faces, units=unit,
                             remesh="never", name=part.source.get("path") or "part")

    def turned(v) -> tuple:
        return tuple(float(x) + 0.0 for x in turn @ np.asarray(v, dtype=np.float64))

    pins = {id(h): replace(h, hole=replace(h.hole, entry=turned(h.hole.entry),
                                            direction=turned(h.hole.direction)),
                           across=turned(h.across)) for h in fixture.hole_pins}
    moved = replace(fixture, part=drawn, points=fixture.points @ turn.T, normals=fixture.normals @ turn.T,
                    reference_point=turned(fixture.reference_point),
                    hole_of=tuple(None if h is None else pins[id(h)] for h in fixture.hole_of))
    pieces = tuple(replace(p, centre=turned(p.centre),
                           axes=tuple(map(tuple, turn @ np.asarray(p.axes)))) for p in build.pieces)
    note = f"on its base plate: drawn x, y, z are the part's {', '.join(map(axis_name, turn))}"
    return BuiltView(moved, replace(build, pieces=pieces), note), drawn


def cad_available() -> bool:
    try:
        import build123d  # noqa: F401
    except ImportError:
        return False
    return True


def piece_mesh(piece: Piece):
    """The piece as a trimesh mesh (metres, part frame)."""
    import trimesh

    c, ax, h = piece.frame
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = ax, c
    if piece.shape == "box":
        return trimesh.creation.box(extents=2 * h, transform=t)
    return trimesh.creation.cylinder(radius=h[0], height=2 * h[2], sections=32, transform=t)


def _glb(part, build: Build) -> bytes:
    import trimesh

    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(part.vertices, part.faces, process=False), node_name="part",
                       geom_name="part")
    for k, p in enumerate(build.pieces):
        name = f"{k:02d} {p.name}"
        scene.add_geometry(piece_mesh(p), node_name=name, geom_name=name)
    return scene.export(file_type="glb")


def _step(part, build: Build, path: str) -> int:
    """Write the assembly (mm); returns the number of solids."""
    from build123d import Box, Compound, Cylinder, Location, Plane, Unit, export_step, import_step

    mm = 1000.0
    children = []
    for p in build.pieces:
        c, ax, h = p.frame
        solid = Box(*(2 * h * mm)) if p.shape == "box" else Cylinder(h[0] * mm, 2 * h[2] * mm)
        solid = solid.locate(Location(Plane(origin=tuple(c * mm), x_dir=tuple(ax[:, 0]),
                                            z_dir=tuple(ax[:, 2]))))
        solid.label = p.name
        children.append(solid)
    src = part.source.get("path") or ""
    if src.lower().endswith((".step", ".stp")):
        shape = import_step(src)
        shape.label = "part"
        children.append(shape)
    tmp = path + ".tmp.step"
    export_step(Compound(label="fixture", children=children), tmp, unit=Unit.MM)
    os.replace(tmp, path)
    return len(children)


def write_build(folder: str, fixture, build: Build, picture: bool = True) -> dict:
    """Write the build's files into ``folder`` (module doc); returns {file: path or the
    reason it was not written}."""
    os.makedirs(folder, exist_ok=True)
    part = fixture.part
    unit = fixture.unit
    out = {}
    doc = build.as_dict(part.scale, unit)
    path = os.path.join(folder, "build.json")
    write_atomic(path, json.dumps(doc, indent=1) + "\n")
    out["build.json"] = path
    path = os.path.join(folder, "fixture.glb")
    write_atomic(path, _glb(part, build))
    out["fixture.glb"] = path
    if picture:
        from .pictures import draw_plan

        view, drawn = upright(fixture, build)
        pic = draw_plan(view, part=drawn, verdict=None)
        path = os.path.join(folder, "fixture.png")
        write_atomic(path, pic.png)
        out["fixture.png"] = path
    path = os.path.join(folder, "fixture.step")
    if cad_available():
        _step(part, build, path)
        out["fixture.step"] = path
    else:
        out["fixture.step"] = "not written: the STEP needs build123d (pip install 'fixverify[cad]')"
    return out
