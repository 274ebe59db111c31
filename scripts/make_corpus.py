"""Build the real-part corpus in tests/data/corpus/ with build123d (OpenCASCADE).

    pip install build123d && python scripts/make_corpus.py

Machined parts as a CAD system exports them: STEP (B-rep, mm or inch) and STL (a coarse
tessellation with the long slivers CAD exporters write). The files are committed, so tests
and CI need neither build123d nor this script; it documents where they come from and
rebuilds them (STEP files carry a fixed timestamp, so a rebuild with the same build123d and
OCP versions gives the same bytes). Derived meshes (float32 jitter, a dense scan-like mesh)
are made by the tests themselves from these files.

Parts (mm unless named):
  block_bores    80 x 50 x 30 block: through bore 10, blind bore 8 x 15 deep, a 30 x 20 x 10
                 pocket, vertical edges filleted r 4, top edges chamfered 1
  bracket_boss   L bracket 70 x 40 x 50, legs 8 thick, a boss 18 x 10 with an 8 mm bore,
                 two 6 mm mounting holes
  plate_holes    150 x 100 x 3 plate, a 4 x 3 pattern of 6 mm holes
  engraved       60 x 30 x 15 block with "FIX" engraved 1 mm deep on top
  housing        sensor housing 50 x 40 x 30, walls 2, open at the top, filleted outside r 3
  ring_bracket   a bracket with a ring: 60 x 20 x 6 arm ending in a ring (outer 30, inner 18)
  tray           thin tray 100 x 60 x 15, walls and floor 1.5
  calib_cube     20 mm calibration cube with X, Y, Z embossed 0.6 mm
  block_inch     3 x 2 x 1 in block with a 0.5 in bore and a 1 x 0.75 x 0.25 in pocket; STEP in
                 inches, STL with coordinates in inches
  shaft          a turned shaft (a body of revolution: every face is coaxial)
  two_blocks     an assembly of two separate blocks (STEP only)
  hat_bracket    a hat-section extrusion 80 x 100 x 30: 2 mm walls, 20 mm flanges
  sheet_bracket_inch  bent sheet metal, 0.06 in: a 19 x 4 in web with flanges of 3 and 2 in,
                 bends of inner radius one thickness, three slots, a hole (inch)
  thin_key_inch  a flat key 5 x 1.9 x 0.5 in: a round bow with a hole, a notched blade (inch)
  flange         a flange: disc 120 x 12, hub 50 x 20, bore 30, six 10 mm bolt holes on a
                 90 mm circle (near a body of revolution: only its holes break it)
  assembly_stack_inch  an assembly (inch): a 4 x 3 x 0.5 in cover flush on a 4 x 3 x 1 in
                 base plate, STEP and one STL of both, as an assembly export writes them
  angle_plate_inch  an angle plate 4 x 2.5 x 3 in, legs 0.75 thick, three 0.4 in bolt holes
                 in the base and a 0.5 in hole through the upright (inch; its mm and m
                 re-exports are made by scripts/twins.py)
  flange_inch    a slip-on flange (inch): disc 4.75 x 0.5 in, hub 2 x 0.75 in, bore 1.25 in,
                 four 0.4375 in bolt holes on a 3.5 in circle (only holes locate it)
  cam_spline     a plate cam 12 thick: its outline one closed B-spline through eight points
                 (a 30 mm base circle rising to a 52 mm lobe), a 12 mm bore; the flat faces
                 are bounded by the spline, the side is a B-spline surface (where
                 tessellations crack: each face meshes the shared spline edge on its own)
  bearing_block_colour  a pillow block 100 x 40 x 50: base 15 thick with two 9 mm bolt holes,
                 a boss of radius 25 on a horizontal 30 mm bore; its machined faces (base,
                 ends, bore, bolt holes) blue and the cast ones grey, as Inventor and
                 SolidWorks colour them: the STEP carries a colour per face, which splits
                 the solid's tessellation by colour
  bracket_sheet  bracket_boss exported with a construction surface beside its solid (a
                 100 x 60 mm bounded plane 10 mm above it, a surface model), as NX and CATIA
                 export a part with its reference geometry (STEP only)
  block_placed   block_bores exported as an assembly of one, placed through two levels of
                 the product structure (a sub-assembly at (100, 0, 0) turned 90 deg about z,
                 in a top assembly at (0, 50, 0)), as Creo and NX export a part from its
                 assembly (STEP only)
  link_tilted    a link plate 120 x 40 x 10, round ends, two counterbored holes (8 / 14 x 4),
                 a slot with two side windows, a 3 mm rounded groove, modelled on a work
                 plane tilted by (25, 40, 10) deg: prismatic along a skew axis
  keyed_shaft    a stepped shaft 30 / 20 x 120, chamfered, with an 8 x 4 x 40 end-milled
                 keyway: a body of revolution but for the keyway, whose walls alone can stop
                 its spin
  spur_gear      a spur gear, module 2, 20 teeth, 10 thick: involute flanks as B-splines,
                 a 10 mm bore with a 3 mm keyway
  sealed_tube    a weldment: a 200 x 50 x 30 rectangular tube, wall 2.5, capped at both ends
                 (one closed inner void), with a 40 x 30 x 8 lug on one side and a 10 mm
                 hole through the lug
  cast_housing   a cast housing: a 100 x 70 x 10 flange drafted 2 deg, a 60 x 46 x 35 body
                 drafted 3 deg, its top edges filleted r 3, a blind 22 mm bore 25 deep, four
                 9 mm bolt holes; only the base (machined) and the tops are square to an
                 axis: a part lowered onto its base passes no side locator on a drafted wall
  gusset_bracket an angle bracket 80 x 60 x 68, legs 8 thick, two 6 mm triangular gussets,
                 two 9 mm bolt holes in the base and a 12 mm hole in the upright
  moulded_cover  an injection-moulded cover: 90 x 60 x 25, every outer wall drafted 1.5 deg,
                 its top edges filleted r 3, shelled 2.5 thick open at the bottom, two
                 drafted screw bosses with 2.5 mm pilot holes from the rim, a 1.6 mm rib
                 across the middle (build123d 0.14)
  forged_rod     a forged connecting rod, 144 x 34 x 16: two bosses (21 and 12 mm bores)
                 and a shank, every wall drafted 5 deg each way from the parting line at
                 mid-thickness, I-beam pockets 4 deep in both faces drafted 8 deg

Written with build123d 0.13 (the third, fourth and fifth waves; the first two with the version
named in the commit that added them): `--only NAME...` writes just those, the others stay as committed.
"""

from __future__ import annotations

import argparse
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "tests", "data", "corpus")
STAMP = "2026-12-14T00:00:00"
#: a coarse CAD export: 0.05 mm chord, 0.5 rad angle (slivers along fillets and holes)
STL_TOLERANCE, STL_ANGLE = 0.05, 0.5


def parts():
    from build123d import (
        Align,
        Axis,
        Box,
        BuildLine,
        BuildPart,
        BuildSketch,
        Circle,
        CounterBoreHole,
        Cylinder,
        Hole,
        Location,
        Locations,
        Mode,
        Plane,
        PolarLocations,
        Polygon,
        Polyline,
        Pos,
        Rectangle,
        RectangleRounded,
        SlotCenterToCenter,
        Spline,
        Text,
        chamfer,
        extrude,
        fillet,
        make_face,
        offset,
        revolve,
    )

    out = {}
    with BuildPart() as p:
        Box(80, 50, 30)
        fillet(p.edges().filter_by(Axis.Z), radius=4)
        chamfer(p.edges().group_by(Axis.Z)[-1], length=1)
        with Locations((-20, 0, 0)):
            Hole(5)
        with Locations(Location((10, 10, 15))):
            Cylinder(4, 15, mode=Mode.SUBTRACT)
        with Locations((20, -8, 10)):
            Box(30, 20, 10, mode=Mode.SUBTRACT)
    out["block_bores"] = p.part

    with BuildPart() as p:
        Box(70, 40, 8)
        with Locations((-31, 0, 25)):
            Box(8, 40, 50)
        with Locations((15, 0, 9)):
            Cylinder(9, 10)
        with Locations((15, 0, 14)):
            Hole(4, 40)
        with Locations((-10, 12, 4), (-10, -12, 4)):
            Hole(3, 40)
    out["bracket_boss"] = p.part

    with BuildPart() as p:
        Box(150, 100, 3)
        with Locations(*[(x, y, 0) for x in (-60, -20, 20, 60) for y in (-35, 0, 35)]):
            Hole(3)
    out["plate_holes"] = p.part

    with BuildPart() as p:
        Box(60, 30, 15)
        with BuildSketch(Plane.XY.offset(7.5)):
            Text("FIX", 14)
        extrude(amount=-1, mode=Mode.SUBTRACT)
    out["engraved"] = p.part

    with BuildPart() as p:
        Box(50, 40, 30)
        fillet(p.edges().filter_by(Axis.Z), radius=3)
        offset(amount=-2, openings=p.faces().sort_by(Axis.Z)[-1])
    out["housing"] = p.part

    with BuildPart() as p:
        with Locations((-20, 0, 0)):
            Box(40, 20, 6)
        with Locations((12, 0, 0)):
            Cylinder(15, 6)
        with Locations((12, 0, 0)):
            Cylinder(9, 6, mode=Mode.SUBTRACT)
        with Locations((-30, 0, 0)):
            Hole(3)
    out["ring_bracket"] = p.part

    with BuildPart() as p:
        Box(100, 60, 15)
        offset(amount=-1.5, openings=p.faces().sort_by(Axis.Z)[-1])
    out["tray"] = p.part

    with BuildPart() as p:
        Box(20, 20, 20)
        for plane, letter in ((Plane.XZ.offset(10), "X"), (Plane.YZ.offset(10), "Y"),
                              (Plane.XY.offset(10), "Z")):
            with BuildSketch(plane):
                Text(letter, 10)
            extrude(amount=0.6)
    out["calib_cube"] = p.part

    inch = 25.4
    with BuildPart() as p:
        Box(3 * inch, 2 * inch, 1 * inch)
        with Locations((-0.8 * inch, 0, 0)):
            Hole(0.25 * inch)
        with Locations((0.6 * inch, 0, 0.375 * inch)):
            Box(1 * inch, 0.75 * inch, 0.25 * inch, mode=Mode.SUBTRACT)
    out["block_inch"] = p.part

    with BuildPart() as p:
        with BuildSketch(Plane.XZ):
            with Locations((6, 30)):
                Rectangle(12, 60)
            with Locations((9, 20)):
                Rectangle(6, 20, mode=Mode.SUBTRACT)
            with Locations((12, 45)):
                Circle(1.5, mode=Mode.SUBTRACT)
        revolve(axis=Axis.Z)
    out["shaft"] = p.part

    with BuildPart() as p:
        Box(20, 20, 20)
        with Locations((40, 0, 0)):
            Box(10, 30, 20)
    out["two_blocks"] = p.part

    # the third wave: parts made the way sheet-metal, extrusion and turning CAD makes them
    with BuildPart() as p:  # a hat-section extrusion: 2 mm walls, 20 mm flanges
        with BuildSketch(Plane.XZ):
            Polygon(*HAT, align=None)
        extrude(amount=100)
    out["hat_bracket"] = p.part

    with BuildPart() as p:  # bent sheet metal, inch: 0.06 in sheet, two bends, slots, a hole
        with BuildSketch(Plane.XZ):
            with BuildLine():
                Polyline(*SHEET_PATH)
            make_face()
        extrude(amount=-4 * inch)  # along +y
        for (x, z), r in SHEET_BENDS:
            fillet(p.edges().filter_by(Axis.Y).filter_by(
                lambda e, x=x, z=z: abs(e.center().X - x) < 1e-6 and abs(e.center().Z - z) < 1e-6),
                radius=r)
        with BuildSketch(Plane.XY):
            with Locations(*[(x * inch, 2 * inch) for x in (5, 9, 13)]):
                SlotCenterToCenter(1.0 * inch, 0.3 * inch, rotation=90)
        extrude(amount=1 * inch, both=True, mode=Mode.SUBTRACT)
        with BuildSketch(Plane.YZ):
            with Locations((2 * inch, 1.8 * inch)):
                Circle(0.2 * inch)
        extrude(amount=1 * inch, both=True, mode=Mode.SUBTRACT)
    out["sheet_bracket_inch"] = p.part

    with BuildPart() as p:  # a thin key, inch: 5 x 1.9 x 0.5 in, a rounded bow and a hole
        with BuildSketch():
            with Locations((-1.55 * inch, 0)):
                Circle(0.95 * inch)
            with Locations((0.95 * inch, 0)):
                Rectangle(3.2 * inch, 0.7 * inch)
            with Locations((2.3 * inch, -0.25 * inch)):
                Rectangle(0.5 * inch, 0.25 * inch, mode=Mode.SUBTRACT)
            with Locations((-1.85 * inch, 0)):
                Circle(0.3 * inch, mode=Mode.SUBTRACT)
        extrude(amount=0.5 * inch)
    out["thin_key_inch"] = p.part

    with BuildPart() as p:  # a flange: hub with a bore, a bolt-hole circle
        Cylinder(60, 12)
        with Locations((0, 0, 16)):
            Cylinder(25, 20)
        Hole(15, 60)
        with PolarLocations(45, 6):
            Hole(5, 60)
    out["flange"] = p.part

    with BuildPart() as p:  # an angle plate, inch: legs 4 and 3 in, 0.75 thick, 2.5 deep
        with BuildSketch(Plane.XZ):
            Polygon(*[(x * inch, z * inch) for x, z in ANGLE], align=None)
        extrude(amount=-2.5 * inch)
        with Locations((1.5 * inch, 0.75 * inch, 0.75 * inch), (3.25 * inch, 0.75 * inch, 0.75 * inch),
                       (3.25 * inch, 1.75 * inch, 0.75 * inch)):
            Hole(0.2 * inch, 1 * inch)  # three bolt holes through the base leg
        with Locations(Location((0.75 * inch, 1.25 * inch, 2.0 * inch), (0, -90, 0))):
            Hole(0.25 * inch, 1 * inch)  # one through the upright
    out["angle_plate_inch"] = p.part

    with BuildPart() as p:  # a slip-on flange, inch: four bolt holes, a hub with a bore
        Cylinder(2.375 * inch, 0.5 * inch)
        with Locations((0, 0, 0.625 * inch)):
            Cylinder(1.0 * inch, 0.75 * inch)
        Hole(0.625 * inch, 3 * inch)
        with PolarLocations(1.75 * inch, 4, start_angle=45):
            Hole(0.21875 * inch, 3 * inch)
    out["flange_inch"] = p.part

    with BuildPart() as p:  # a plate cam: a closed B-spline outline, a bore
        with BuildSketch():
            with BuildLine():
                Spline(*CAM, periodic=True)
            make_face()
        extrude(amount=12)
        Hole(6, 30)
    out["cam_spline"] = p.part

    with BuildPart() as p:  # a pillow block: base, web, a boss on a bore along y
        with Locations((0, 0, 7.5)):
            Box(100, 40, 15)
        with Locations((0, 0, 25)):
            Box(60, 40, 20)
        with Locations(Location((0, 0, 35), (90, 0, 0))):
            Cylinder(25, 40)
            Cylinder(15, 40, mode=Mode.SUBTRACT)
        with Locations((-38, 0, 15), (38, 0, 15)):
            Hole(4.5, 15)
    out["bearing_block_colour"] = p.part

    with BuildPart() as p:  # a capped tube: the bore is a closed void inside the solid
        Box(200, 50, 30)
        Box(195, 45, 25, mode=Mode.SUBTRACT)
        with Locations((60, 25 + 15, 0)):
            Box(40, 30, 8)
        with Locations((60, 25 + 20, 0)):
            Hole(5, 10)
    out["sealed_tube"] = p.part
    # a link plate modelled on a tilted work plane (as a part drawn in its assembly position
    # exports): a 120 x 40 x 10 stadium, two counterbored holes, a slot with two side
    # windows, and a 3 mm deep rounded groove around them (prismatic along a skew axis)

    tilted = Plane.XY.rotated(LINK_TILT)
    with BuildPart() as p:
        with BuildSketch(tilted):
            SlotCenterToCenter(80, 40)
        extrude(amount=10)
        top = tilted.offset(10)
        with Locations(*[top.location * Pos(x, 0, 0) for x in (-40, 40)]):
            CounterBoreHole(4, 7, 4, 10)
        with BuildSketch(top):
            SlotCenterToCenter(30, 8)
            with Locations((0, 12), (0, -12)):
                Rectangle(20, 4)
        extrude(amount=-10, mode=Mode.SUBTRACT)
        with BuildSketch(top):
            RectangleRounded(60, 30, 5)
            RectangleRounded(56, 26, 3, mode=Mode.SUBTRACT)
        extrude(amount=-3, mode=Mode.SUBTRACT)
    out["link_tilted"] = p.part

    from build123d import Compound, Face

    sheet = Pos(0, 0, 60) * Face.make_rect(100, 60)
    solid = Pos(0, 0, 0) * out["bracket_boss"]  # a copy: a child of the compound is moved
    out["bracket_sheet"] = Compound(label="bracket_sheet", children=[solid, sheet])
    from build123d import Location

    block = Pos(0, 0, 0) * out["block_bores"]
    block.label = "block_bores"
    sub = Compound(label="fixture_side", children=[block])
    sub.location = Location(PLACED_SUB[0], PLACED_SUB[1])
    top = Compound(label="cell", children=[sub])
    top.location = Location(PLACED_TOP)
    out["block_placed"] = top

    # an assembly in inches whose bodies touch: a cover flush on a base plate, sharing its
    # top face's four edges (the export welds them: non-manifold edges, not two meshes)
    plate = Box(4 * inch, 3 * inch, 1 * inch)
    cover = Pos(0, 0, 0.75 * inch) * Box(4 * inch, 3 * inch, 0.5 * inch)
    plate.label, cover.label = "base_plate", "cover"
    out["assembly_stack_inch"] = Compound(label="stack", children=[plate, cover])

    # the fourth wave: drive parts, whose one asymmetry is what a fixture must find
    with BuildPart() as p:  # a stepped shaft: its keyway the only break of its revolution
        with BuildSketch(Plane.XZ):
            Polygon(*SHAFT, align=None)
        revolve(axis=Axis.Z)
        with BuildSketch(Plane.YZ.offset(15 - 4)):
            with Locations((0, 40)):
                SlotCenterToCenter(32, 8, rotation=90)
        extrude(amount=10, mode=Mode.SUBTRACT)
    out["keyed_shaft"] = p.part

    with BuildPart() as p:  # a spur gear: involute flanks (B-splines), a keyed bore
        with BuildSketch():
            with BuildLine():
                for k in range(GEAR_TEETH):
                    _gear_tooth(k)
            make_face()
            Circle(GEAR_BORE / 2, mode=Mode.SUBTRACT)
            with Locations((GEAR_BORE / 2, 0)):
                Rectangle(2 * GEAR_KEY_DEPTH, GEAR_KEY_WIDTH, mode=Mode.SUBTRACT)
        extrude(amount=GEAR_THICKNESS)
    out["spur_gear"] = p.part

    with BuildPart() as p:  # a drafted casting: draft on every wall, a machined base
        with BuildSketch():
            RectangleRounded(100, 70, 8)
        extrude(amount=10, taper=2)
        with BuildSketch(Plane.XY.offset(10)):
            RectangleRounded(60, 46, 6)
        extrude(amount=35, taper=3)
        fillet(p.faces().sort_by(Axis.Z)[-1].edges(), radius=3)
        with Locations(Plane.XY.offset(45)):
            Hole(radius=11, depth=25)
        with Locations(*[(x, y, 10) for x in (-40, 40) for y in (-25, 25)]):
            Hole(radius=4.5, depth=10)
    out["cast_housing"] = p.part

    with BuildPart() as p:  # an angle bracket with two gussets, bolt holes in both legs
        Box(80, 60, 8, align=(Align.CENTER, Align.MIN, Align.MIN))
        Box(80, 8, 60, align=(Align.CENTER, Align.MIN, Align.MIN))
        for x in (-30, 30):
            with BuildSketch(Plane.YZ.offset(x - 3)):
                Polygon((8, 8), (50, 8), (8, 50), align=None)
            extrude(amount=6)
        with Locations(*[(x, 40, 8) for x in (-20, 20)]):
            Hole(radius=4.5, depth=8)
        with Locations(Plane.XZ.offset(-8) * Pos(0, 40)):
            Hole(radius=6, depth=8)
    out["gusset_bracket"] = p.part

    with BuildPart() as p:  # an injection-moulded cover: every wall drafted, shelled
        with BuildSketch():
            RectangleRounded(90, 60, 8)
        extrude(amount=25, taper=1.5)
        fillet(p.edges().group_by(Axis.Z)[-1], radius=3)
        offset(amount=-2.5, openings=p.faces().sort_by(Axis.Z)[0])
        with BuildSketch():  # two screw bosses, drafted, up to the inside of the top
            with Locations((-32, 0), (32, 0)):
                Circle(4.5)
        extrude(amount=22.5, taper=1)
        with BuildSketch(Plane.XZ):  # a rib across the middle, drafted
            with Locations((0, 11.25)):
                Rectangle(1.6, 22.5)
        extrude(amount=27, both=True)
        with Locations(*[(x, 0, 0) for x in (-32, 32)]):
            Hole(radius=1.25, depth=18)
    out["moulded_cover"] = p.part

    with BuildPart() as p:  # a forged connecting rod: drafted 5 deg each side of its parting line
        with BuildSketch():
            with Locations((-55, 0)):
                Circle(17)
            with Locations((55, 0)):
                Circle(12)
            Rectangle(110, 14)
        extrude(amount=8, taper=5, both=True)
        for z in (8, -8):  # the I-beam's pockets in both faces, drafted 8 deg
            with BuildSketch(Plane.XY.offset(z)):
                SlotCenterToCenter(56, 7)
            extrude(amount=-4 if z > 0 else 4, taper=8, mode=Mode.SUBTRACT)
        with Locations((-55, 0, 8)):
            Hole(radius=10.5)
        with Locations((55, 0, 8)):
            Hole(radius=6)
    out["forged_rod"] = p.part
    return out


def _gear_tooth(k: int) -> None:
    """Tooth ``k`` of the spur gear, inside a BuildLine: its two involute flanks as
    B-splines through GEAR_FLANK_POINTS points each, the tip's arc, and the root's arc on
    to the next tooth."""
    import math

    from build123d import Line, Spline, ThreePointArc

    m, z = GEAR_MODULE, GEAR_TEETH
    rb = m * z / 2 * math.cos(math.radians(20.0))  # base circle, 20 deg pressure angle
    ra, rf = m * z / 2 + m, m * z / 2 - 1.25 * m  # tip and root
    pitch = 2 * math.pi / z
    # half the tooth's angular width at the base circle: s / (2 r) + inv(alpha) at the pitch
    alpha = math.radians(20.0)
    half = pitch / 4 + (math.tan(alpha) - alpha)
    t_tip = math.sqrt((ra / rb) ** 2 - 1)
    c = k * pitch

    def flank(side):
        pts = []
        for i in range(GEAR_FLANK_POINTS):
            t = t_tip * i / (GEAR_FLANK_POINTS - 1)
            r = rb * math.hypot(1, t)
            a = c + side * (half - (t - math.atan(t)))
            pts.append((r * math.cos(a), r * math.sin(a)))
        return pts

    right, left = flank(-1), flank(+1)
    root = max(rf, 0.0)
    r0 = (root * math.cos(c - half), root * math.sin(c - half))
    Line(r0, right[0])
    Spline(*right)
    tip_mid = (ra * math.cos(c), ra * math.sin(c))
    ThreePointArc(right[-1], tip_mid, left[-1])
    Spline(*reversed(left))
    nxt = c + pitch
    r1 = (root * math.cos(c + half), root * math.sin(c + half))
    Line(left[0], r1)
    mid = (root * math.cos(c + pitch / 2), root * math.sin(c + pitch / 2))
    ThreePointArc(r1, mid, (root * math.cos(nxt - half), root * math.sin(nxt - half)))


#: block_placed's placements: the sub-assembly's (offset, Euler angles in degrees) and the
#: top assembly's offset, in mm (tests/geometry/test_intake.py applies them).
PLACED_SUB, PLACED_TOP = ((100, 0, 0), (0, 0, 90)), (0, 50, 0)
#: The link plate's work plane: XY turned by these Euler angles (degrees).
LINK_TILT = (25, 40, 10)
#: The cam's outline (x, y) in mm: a base circle of radius 30 rising to a lobe at 52 mm.
CAM = [(30, 0), (27, 24), (0, 32), (-30, 30), (-52, 0), (-30, -30), (0, -32), (27, -24)]
#: The keyed shaft's half section (r, z) in mm: 30 mm for 80, a 20 mm journal for 40, 1 mm
#: chamfers at both ends and at the shoulder; its keyway 8 wide, 4 deep, 40 long (z 20-60).
SHAFT = [(0, 0), (14, 0), (15, 1), (15, 80), (10, 80), (10, 119), (9, 120), (0, 120)]
#: The spur gear: module 2, 20 teeth (pitch circle 40 mm), 10 thick, a 10 mm bore with a
#: 3 x 1.4 mm keyway (DIN 6885's for a 10 mm shaft); each flank a B-spline through this
#: many points of its involute.
GEAR_MODULE, GEAR_TEETH, GEAR_THICKNESS = 2.0, 20, 10.0
GEAR_BORE, GEAR_KEY_WIDTH, GEAR_KEY_DEPTH = 10.0, 3.0, 1.4
GEAR_FLANK_POINTS = 6
#: The angle plate's section (x, z) in inches: a 4 in base and a 3 in upright, 0.75 thick.
ANGLE = [(0, 0), (4, 0), (4, 0.75), (0.75, 0.75), (0.75, 3), (0, 3)]
#: The hat section (x, z) in mm: flanges 20 wide, walls 30 high, 2 thick, a 40 mm top.
HAT = [(-40, 0), (-20, 0), (-20, 28), (20, 28), (20, 0), (40, 0), (40, 2), (22, 2), (22, 30),
       (-22, 30), (-22, 2), (-40, 2)]
#: The bent sheet's section (x, z) in mm: 0.06 in thick, a 19 in web, flanges of 3 in and
#: 2 in, each bend an inner radius of 0.06 in (one thickness, a common press-brake die).
_T, _IN = 0.06 * 25.4, 25.4
SHEET_PATH = [(0, 0), (19 * _IN, 0), (19 * _IN, 2 * _IN), (19 * _IN - _T, 2 * _IN),
              (19 * _IN - _T, _T), (_T, _T), (_T, 3 * _IN), (0, 3 * _IN), (0, 0)]
#: The bend edges (x, z) and their radii: outer = inner + thickness.
SHEET_BENDS = [((0, 0), 2 * _T), ((_T, _T), _T), ((19 * _IN, 0), 2 * _T),
               ((19 * _IN - _T, _T), _T)]


#: Face colours of the *_colour parts (RGB): machined faces blue, cast faces grey.
MACHINED, CAST = (0.25, 0.45, 0.85), (0.6, 0.6, 0.6)


def _machined(face) -> bool:
    """The bearing block's machined faces: the base's underside, the two end faces, the bore
    and the bolt holes (every cylinder but the boss's outside, radius 25)."""
    from build123d import GeomType

    n = face.normal_at() if face.geom_type == GeomType.PLANE else None
    if n is not None:
        return abs(n.Y) > 0.99 or (n.Z < -0.99 and abs(face.center().Z) < 1e-6)
    return face.geom_type == GeomType.CYLINDER and face.radius < 20


def _export_coloured(shape, path: str, machined) -> None:
    """Write ``shape`` as an AP214 STEP (mm) with a colour on every face, MACHINED where
    ``machined(face)`` and CAST elsewhere, the way CAD systems export a coloured part.
    build123d's export_step colours whole shapes only."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Message import Message, Message_Gravity
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_StepModelType
    from OCP.TCollection import TCollection_ExtendedString, TCollection_HAsciiString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    for printer in Message.DefaultMessenger_s().Printers():  # quiet, as export_step
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    doc = TDocStd_Document(TCollection_ExtendedString("XmlOcaf"))
    app = XCAFApp_Application.GetApplication_s()
    app.NewDocument(TCollection_ExtendedString("MDTV-XCAF"), doc)
    app.InitDocument(doc)
    XCAFDoc_DocumentTool.SetLengthUnit_s(doc, 0.001)
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colours = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    label = shapes.AddShape(shape.wrapped, False)
    TDataStd_Name.Set_s(label, TCollection_ExtendedString(os.path.basename(path)[:-5]))
    rgb = Quantity_TypeOfColor.Quantity_TOC_sRGB
    for face in shape.faces():
        sub = shapes.AddSubShape(label, face.wrapped)
        c = MACHINED if machined(face) else CAST
        colours.SetColor(sub, Quantity_Color(*c, rgb), XCAFDoc_ColorType.XCAFDoc_ColorSurf)
    writer = STEPCAFControl_Writer()
    writer.SetColorMode(True)
    writer.SetNameMode(True)
    writer.Transfer(doc, STEPControl_StepModelType.STEPControl_AsIs)
    header = APIHeaderSection_MakeHeader(writer.Writer().Model())
    header.SetTimeStamp(TCollection_HAsciiString(STAMP))
    if writer.Write(path) != IFSelect_ReturnStatus.IFSelect_RetDone:
        raise SystemExit(f"{path}: OpenCASCADE could not write it")


def _to_inch(path: str) -> None:
    """Relabel a STEP written in mm with inch-valued coordinates as an inch file, the way
    CAD systems write one (CONVERSION_BASED_UNIT 'INCH' = 25.4 mm). build123d's own
    unit=IN scales the coordinates but keeps the mm label."""
    text = open(path, encoding="latin-1").read()
    m = re.search(r"#(\d+) = \( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\(\.MILLI\.,\.METRE\.\) \);", text)
    if m is None:
        raise SystemExit(f"{path}: no mm length unit to relabel")
    uid = m.group(1)
    inch = (f"#{uid} = ( CONVERSION_BASED_UNIT('INCH',#99991) LENGTH_UNIT() NAMED_UNIT(#99992) );\n"
            "#99991 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#99993);\n"
            "#99992 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);\n"
            "#99993 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );")
    with open(path, "w", encoding="latin-1", newline="") as fh:
        fh.write(text[: m.start()] + inch + text[m.end():])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--only", nargs="+", metavar="NAME",
                    help="write these parts only (the others' files stay as committed)")
    a = ap.parse_args(argv)
    from build123d import Unit, export_step, export_stl, scale

    os.makedirs(a.out, exist_ok=True)
    for name, shape in parts().items():
        if a.only and name not in a.only:
            continue
        inch = name.endswith("_inch")
        step = os.path.join(a.out, f"{name}.step")
        if name.endswith("_colour"):
            _export_coloured(shape, step, _machined)
        else:
            export_step(scale(shape, 1 / 25.4) if inch else shape, step, unit=Unit.MM,
                        timestamp=STAMP)
        if inch:
            _to_inch(step)
        if name not in ("two_blocks", "bracket_sheet", "block_placed"):
            stl = os.path.join(a.out, f"{name}.stl")
            export_stl(scale(shape, 1 / 25.4) if inch else shape, stl,
                       tolerance=STL_TOLERANCE / (25.4 if inch else 1), angular_tolerance=STL_ANGLE)
        print(f"{name}: volume {shape.volume:.1f} mm^3", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
