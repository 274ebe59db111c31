"""The MuJoCo scene: the part as a free body of convex pieces held by seven point fixtures.

Conventions:

* the part body's frame is at its centre of mass, axes of the mesh; an explicit inertial
  from the mesh (the pieces overlap, so geom-derived mass would be wrong);
* one mesh geom per convex piece (the hull of a convex part, the exact prisms of a
  prismatic one, the exact lofted slabs of a layered one, CoACD's pieces of any other:
  ``decompose_part``), frictionless contacts
  (``condim="1"``);
* a fixture is its locator pin: a ball-nosed pin of the plan's pin radius r (a sphere of
  radius r whose lowest point is the contact, and the pin's body, a cylinder of radius r
  from the sphere's centre to PIN_LENGTH r above the surface, along the outward normal);
  point-contact plans (r = 0) get spheres of FIXTURE_RADIUS L and no body. Fixed world
  geoms (rigid mode) or plungers, bodies on a slide joint along the contact normal driven
  by a position actuator whose force is capped at ``F`` and can only push (capped mode);
* each tip collides with its contact's *patch* only (an explicit contact pair): the
  part's own surface under the contact, a convex geom on the part body
  (:mod:`fixverify.sim.patches`). The convex pieces approximate the part; a tip resting on
  them where they depart from the surface would test the approximation, not the fixture.
  The pins' bodies collide with the pieces, so a pin that touches another feature of the
  part (a wall beside it, the far side of a slot) touches it in MuJoCo too:
  ``Scene.stray`` lists those contacts and the report names the pin;
* each fixture is placed against its patch (``mj_geomDistance``) and Q is recomputed from
  MuJoCo's own contact points and normals.

Everything is made dimensionless by the part's size L (bounding-box diagonal) and the
acceleration a0 = F / m: the time scale is T = sqrt(L / a0), the timestep T / 300 and the
contact time constant 4 timesteps, so a 20 mm part and a 2 m part behave alike.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..atomic import write_atomic
from ..errors import OptionError
from ..geometry.holes import distinct_pins
from ..geometry.mesh import Part
from ..geometry.wrench import assess
from ..memo import KeptByIdentity
from ..planning.pins import PIN_LENGTH
from .model import INTEGRATORS, add_meshes, add_pin, compile_spec, float32_mesh, new_spec
from .patches import contact_patches

__all__ = [
    "Scene", "SimSettings", "assemble_scene", "build_scene", "fixture_scene", "hardware_contacts",
    "hardware_touched",
    "quality_sim",
    "sim_settings",
    "write_scene",
]

#: Steps per time scale T; T / 300 keeps the contact time constant well above 2 dt.
STEPS_PER_T = 300
#: Contact time constant in timesteps (MuJoCo asks for >= 2).
SOLREF_STEPS = 4
#: solimp (dmin, dmax, width / L): stiff contacts, impedance 0.99 -> 0.999.
SOLIMP = (0.99, 0.999, 1e-3)
#: Fixture sphere radius / L for point contacts (a plan without pins).
FIXTURE_RADIUS = 0.01
#: A drift bound above this fraction of the part's size cannot tell held from moved: the
#: verdict says the settings cannot judge the part instead of counting such trials as held
#: (:mod:`fixverify.sim.checks`).
BOUND_LIMIT = 0.01
#: A pin's body that touches only the convex pieces at rest (they bridge the pocket it
#: stands in: colliding with them would judge CoACD, not the fixture) is left out of
#: MuJoCo's collisions when the part's own surface clears it by b (1 + D / rho), D the
#: distance of its farthest point from the centre of mass: a trial with a drift bound of
#: at most b moves the part's centre by at most b and turns it by at most b / rho before it
#: counts as moved, so it cannot reach the body before its verdict is made (a held trial
#: needs no such care: one more contact only holds the part better). b is the largest of
#: BOUND_LIMIT L / 2^j, j = 0 .. FREE_HALVINGS, that the surface clears (``Scene.freed``);
#: a trial whose bound exceeds it and that the part fails is not judged (the verdict is
#: INCONCLUSIVE). 2^-4 of 1 % is 6.3e-4 L, above the 5e-4 L the scenes are stiffened to,
#: and the planner keeps its pins' bodies that far off the part's walls
#: (``fixverify.planning.pins.BODY_MARGIN``).
FREE_HALVINGS = 4
#: A pin touches the part "elsewhere" when MuJoCo has a contact of its body, or of its tip
#: farther than this many pin radii from the planned contact point.
STRAY_RADII = 0.5
#: Contacts are detected within this distance / L and act at zero distance (MuJoCo >= 4:
#: margin 0, gap this; forces start at `margin`, detection at `margin + gap`).
MARGIN = 2e-3
#: A fixture left farther from or deeper into the collision surface than this / L is a
#: placement failure.
GAP_BOUND = 1e-5
#: Plunger position gain: deflects by this / L at the force cap. The capped drift bound is
#: 5 deflections over Q_capped, so the deflection sets how far a part may move before a
#: capped trial fails: at 1e-4 the bound on ring_bracket.stl was 4.9e-3 L, and under
#: 1.05 Q_capped F the part rotated 9.3e-3 rad, re-seated its contacts (second order:
#: normals turn on the curved ring) and stopped inside the bound: "does not slip". At 1e-5
#: (bound 4.9e-4 L) it slips past the bound first and holds at 0.95 (1.9e-4 L); no other
#: part's verdict changed, and the plungers stay stable at the timestep T / 300.
PLUNGER_DEFLECTION = 1e-5
#: Plunger mass / part mass. Plungers and clamps are gravity-compensated (``gravcomp``):
#: under --gravity their own weight would otherwise take part of the force cap F (1 % of
#: it at the default mass, all of it in a scene made 100 times stiffer).
PLUNGER_MASS = 0.01
#: A scene may be made stiffer (``sim_settings(stiffening=s)``): every contact's softness
#: 1 - d divided by s, the plungers' gain and mass multiplied by s (their natural
#: frequency, and so their stability at the timestep, unchanged). Penetrations and
#: deflections shrink by s, and with them the drift bounds; ``fixverify.sim.checks``
#: chooses s for fixtures whose bounds would otherwise be too loose to judge (a tiny Q, a
#: large amplification). MuJoCo clamps the impedance at 0.9999, so with d_min = 0.99 the
#: contacts can be made at most 100 times stiffer.
MAX_STIFFENING = 100.0
MAX_IMPEDANCE = 0.9999
#: Fixtures are placed this deep (/ L) into the collision surface, so that every contact
#: is active from the first step: placed at a distance of +-1e-17 by rounding, a contact
#: on the + side let the part fall freely for one step under gravity, a transient of
#: 1e-5 L (0.6 of the rigid drift bound) that the sign of a rounding error decided.
PLACE_DEPTH = 1e-8
#: Standard gravity, m/s^2: the default fixture force F is the part's weight m g.
GRAVITY = 9.81
#: Newton solver tolerance: far below any drift bound, so the solver's residual is never
#: what a check measures.
SOLVER_TOLERANCE = 1e-12
#: Colour of a fixture's pin in the scene.
PIN_RGBA = (0.85, 0.2, 0.15, 1.0)
#: A built fixture's plate and supports (fixverify build), in the viewer's group 4.
HARDWARE_RGBA = (0.65, 0.67, 0.7, 1.0)
HARDWARE_GROUP = 4
#: Colour of the contacts' patches (hidden in MuJoCo's viewer unless group 3 is shown).
PATCH_RGBA = (0.2, 0.6, 0.3, 1.0)
PATCH_GROUP = 3


@dataclass(frozen=True)
class SimSettings:
    """Solver and scale settings, all derived from the part (see module doc)."""

    size: float  # L, m
    mass: float  # kg
    force: float  # F, N
    time_scale: float  # T, s
    timestep: float
    integrator: str
    solref: tuple[float, float]
    solimp: tuple[float, float, float]
    fixture_radius: float
    margin: float
    plunger_kp: float
    plunger_mass: float  # kg, of each capped plunger
    stiffening: float = 1.0

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def sim_settings(part: Part, mass: float, force: float, capped: bool = False,
                 stiffening: float = 1.0) -> SimSettings:
    """Settings that scale with the part's size and mass (see module doc), made
    ``stiffening`` times stiffer (MAX_STIFFENING)."""
    if not (mass > 0 and np.isfinite(mass)):
        raise OptionError(f"mass={mass}: give a positive number of kilograms")
    if not (force > 0 and np.isfinite(force)):
        raise OptionError(f"force={force}: give a positive number of newtons")
    if not 1.0 <= stiffening <= MAX_STIFFENING:
        raise OptionError(f"stiffening={stiffening}: give 1 to {MAX_STIFFENING:g}")
    size = part.size
    t_scale = float(np.sqrt(size / (force / mass)))
    dt = t_scale / STEPS_PER_T
    return SimSettings(
        size=size,
        mass=float(mass),
        force=float(force),
        time_scale=t_scale,
        timestep=dt,
        integrator="discrete" if capped else "implicitfast",
        solref=(SOLREF_STEPS * dt, 1.0),
        solimp=(min(1.0 - (1.0 - SOLIMP[0]) / stiffening, MAX_IMPEDANCE),
                min(1.0 - (1.0 - SOLIMP[1]) / stiffening, MAX_IMPEDANCE), SOLIMP[2] * size),
        fixture_radius=FIXTURE_RADIUS * size,
        margin=MARGIN * size,
        plunger_kp=stiffening * force / (PLUNGER_DEFLECTION * size),
        plunger_mass=stiffening * PLUNGER_MASS * float(mass),
        stiffening=float(stiffening),
    )


@dataclass
class Scene:
    """A compiled scene and what placing the fixtures found."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    settings: SimSettings
    part_body: int
    fixture_geoms: list[int]
    fixture_centres: np.ndarray  # (k, 3)
    fixture_normals: np.ndarray  # (k, 3) push directions (planned inward normals)
    capped: bool
    gaps: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (k,) signed, m
    sim_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sim_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sim_fixture: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    normal_deviation_deg: float = 0.0
    #: contacts of a pin with the part other than its planned one, at rest: (fixture
    #: index, "body" or "tip", world point (3,), distance), see the module doc
    stray: tuple = ()
    #: pins whose bodies collide with nothing (FREE_HALVINGS): (fixture index, b m, the
    #: clearance the part's own surface was shown to leave the body m), each touched only
    #: the convex pieces; a trial with a drift bound up to b is judged
    freed: tuple = ()
    #: each contact's patch of the part's surface, the one its tip collides with
    patches: tuple = ()
    #: a built fixture's plate and supports in the scene (fixverify build): geom id -> the
    #: piece's name; they collide with the part's convex pieces
    hardware: dict = field(default_factory=dict)
    #: pieces of hardware touching the part at rest: (name, world point (3,), distance)
    hardware_touching: tuple = ()
    #: (ngeom,) bool, the geoms of ``hardware``: the lookup the trials make after every step
    hardware_mask: np.ndarray | None = field(default=None, repr=False)

    @property
    def freed_bound(self) -> float:
        """The largest drift bound a trial that the part fails may have and be judged:
        the least b of the freed pins' bodies (inf when none is freed)."""
        return min((b for _, b, _ in self.freed), default=np.inf)

    @property
    def xml(self) -> str:
        """The scene as MJCF, its meshes inline (``fixverify scene`` writes it)."""
        return self.spec.to_xml()  # after compile_spec: MuJoCo writes the compiled values


def _radii(settings: SimSettings, k: int, pin_radii) -> np.ndarray:
    """(k,) tip radii, m: the pins' own, FIXTURE_RADIUS L for point contacts."""
    out = np.full(k, settings.fixture_radius)
    if pin_radii is not None:
        given = np.asarray(pin_radii, dtype=np.float64)
        out = np.where(given > 0, given, out)
    return out


#: The last two piece lists as MuJoCo takes them, by identity and centre of mass.
_PIECE_MESHES = KeptByIdentity(2)


def _piece_meshes(part: Part, pieces) -> list:
    """The convex pieces in the part body's frame as MuJoCo takes them
    (:func:`~fixverify.sim.model.float32_mesh`), made once for the dozen scenes of one
    verification: with the 2,731 prisms of a fine export, 5.6 s of a 13.9 s verification
    went to making them again for each scene."""
    centre = np.asarray(part.center_mass, dtype=np.float64)
    return _PIECE_MESHES.get(pieces, lambda: [float32_mesh(pv - centre, pf) for pv, pf in pieces],
                             extra=tuple(centre.tolist()))


def _spec(part: Part, pieces, settings: SimSettings, centres, normals, capped: bool,
          gravity: bool, inertia: np.ndarray, patches, clamps=(),
          clamp_mass: float | None = None, pin_radii=None, hole_pins=(),
          hardware=()) -> mujoco.MjSpec:
    """The scene's MjSpec (module doc): options and contact defaults, the part body with
    its pieces and the contacts' patches, a fixed pin or a plunger per contact, each tip
    paired with its patch, the plungers' actuators; each pin in a hole drawn along the
    hole's axis (it collides with nothing: its contacts' tips do)."""
    s = settings
    spec = new_spec()
    _options(spec, s, gravity)
    light = spec.worldbody.add_light()
    light.pos = [0.0, 0.0, float(f"{3 * s.size:.6g}")]
    light.dir = [0.0, 0.0, -1.0]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    body = spec.worldbody.add_body()
    body.name = "part"
    body.pos = part.center_mass
    body.add_freejoint().name = "part"
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, 0.0]  # unset (NaN), MuJoCo would take the body's own position
    body.mass = s.mass
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                        inertia[0, 2], inertia[1, 2]]
    add_meshes(spec, body, _piece_meshes(part, pieces), "piece", contype=1, conaffinity=0,
               prepared=True)
    add_meshes(spec, body, [(pt.vertices - part.center_mass, pt.faces) for pt in patches],
               "patch", rgba=PATCH_RGBA, group=PATCH_GROUP)
    radii = _radii(settings, len(centres), pin_radii)
    for k, (pc, n) in enumerate(zip(centres, normals)):
        shaft = pin_radii is not None and pin_radii[k] > 0 and not (hole_pins and hole_pins[k])
        if k in clamps or capped:
            _plunger(spec, k, pc, n, radii[k], s, shaft, k in clamps, clamp_mass)
        else:
            _pin(spec.worldbody, k, pc, n, radii[k], s, shaft)
        _pair(spec, k, s)
    for j, hp in enumerate(distinct_pins(hole_pins)):
        out = np.asarray(hp.hole.entry) - np.asarray(hp.hole.direction) * (PIN_LENGTH * hp.pin_radius)
        add_pin(spec.worldbody, hp.tip, out, radius=hp.pin_radius, rgba=PIN_RGBA,
                shaft=f"hole_pin{j}")
    for j, piece in enumerate(p for p in hardware if p.kind != "pin"):
        _hardware_geom(spec.worldbody, f"hw{j}", piece, s)
    return spec


def _hardware_geom(body, name: str, piece, s: SimSettings) -> None:
    """A built fixture's plate or support as a fixed geom that the part's convex pieces
    collide with (the pins are the scene's own fixtures)."""
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX if piece.shape == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
    g.size = list(piece.half) if piece.shape == "box" else [piece.half[0], piece.half[2], 0.0]
    g.pos = list(piece.centre)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(piece.axes, dtype=np.float64).reshape(-1))
    g.quat = q
    g.rgba = HARDWARE_RGBA
    g.group = HARDWARE_GROUP
    g.contype, g.conaffinity, g.margin, g.gap = 0, 1, 0.0, s.margin



def _pair(spec: mujoco.MjSpec, k: int, s: SimSettings) -> None:
    """Fixture k's tip collides with its own patch (an explicit pair, which takes none of
    the geoms' defaults: every contact setting is given)."""
    pair = spec.add_pair()
    pair.name = f"contact{k}"
    pair.geomname1 = f"fixture{k}"
    pair.geomname2 = f"part_patch{k}"
    pair.condim = 1
    pair.solref = list(s.solref)
    pair.solimp = list(s.solimp) + [0.5, 2.0]
    pair.margin = 0.0
    pair.gap = s.margin


def _options(spec: mujoco.MjSpec, s: SimSettings, gravity: bool) -> None:
    """Solver options, and every geom's defaults: frictionless, stiff (module doc)."""
    o = spec.option
    o.timestep = s.timestep
    o.integrator = INTEGRATORS[s.integrator]
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.iterations = 100
    o.tolerance = SOLVER_TOLERANCE
    o.gravity = [0.0, 0.0, -GRAVITY] if gravity else [0.0, 0.0, 0.0]
    o.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    g = spec.default.geom
    g.condim = 1
    g.solref = list(s.solref)
    g.solimp = list(s.solimp) + [0.5, 2.0]  # MuJoCo's default midpoint and power


def _pin(body, k: int, origin, n, r: float, s: SimSettings, shaft: bool) -> None:
    """Fixture k's pin on ``body``: the ball tip ``fixture{k}`` at ``origin`` and, with a
    ``shaft`` (a pin of the plan's radius on a face), its shaft ``pin{k}`` up to PIN_LENGTH
    r above the surface."""
    end = origin - n * (PIN_LENGTH - 1.0) * r if shaft else None
    collide = {"contype": 0, "conaffinity": 1, "margin": 0.0, "gap": s.margin}
    add_pin(body, origin, None, radius=r, rgba=PIN_RGBA, tip=f"fixture{k}",
            collide=dict(collide, conaffinity=0))  # its patch only (_pair)
    if end is not None:
        add_pin(body, origin, end, radius=r, rgba=PIN_RGBA, shaft=f"pin{k}", collide=collide)


def _plunger(spec: mujoco.MjSpec, k: int, centre, n, r: float, s: SimSettings, shaft: bool,
             clamp: bool, clamp_mass: float | None) -> None:
    """Fixture k as a plunger: a body on a slide along the normal carrying the pin, driven
    by a position actuator capped at F that can only push; a clamp has no actuator (its
    preload comes through ``qfrc_applied``)."""
    if clamp:
        mp = PLUNGER_MASS * s.mass if clamp_mass is None else clamp_mass
    else:
        mp = s.plunger_mass
    body = spec.worldbody.add_body()
    body.name = f"{'clamp' if clamp else 'plunger'}{k}"
    body.pos = centre
    body.gravcomp = 1.0
    joint = body.add_joint()
    joint.name = f"slide{k}"
    joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = n
    joint.damping = [2 * np.sqrt(s.plunger_kp * mp), 0.0, 0.0]
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, 0.0]
    body.mass = mp
    body.inertia = [mp * r * r] * 3
    _pin(body, k, np.zeros(3), n, r, s, shaft)
    if not clamp:
        act = spec.add_actuator()
        act.name = f"push{k}"
        act.target = f"slide{k}"
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=s.plunger_kp)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [0.0, s.force]


def _place(part: Part, pieces, settings, points, normals, inertia, patches, pin_radii=None,
           hole_pins=()):
    """Fixture centres touching their patches; returns (centres, gaps). A patch is the
    part's surface at its contact (:mod:`fixverify.sim.patches`), so each tip starts
    touching it; the exact signed distance from ``mj_geomDistance`` then corrects it along
    the normal to a preload of PLACE_DEPTH L."""
    s = settings
    radii = _radii(s, len(points), pin_radii)
    centres = points - normals * radii[:, None]
    m = compile_spec(_spec(part, pieces, s, centres, normals, False, False, inertia, patches,
                           pin_radii=radii, hole_pins=hole_pins))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    gaps = np.empty(len(points))
    target = -PLACE_DEPTH * s.size
    for k, n in enumerate(normals):
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"fixture{k}")
        patch = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"part_patch{k}")
        centre = centres[k]
        for _ in range(6):
            d.geom_xpos[tip] = centre
            dist = mujoco.mj_geomDistance(m, d, tip, patch, s.size, None)
            if abs(dist - target) <= 1e-3 * PLACE_DEPTH * s.size:
                break
            centre = centre + n * (dist - target)
        centres[k] = centre
        d.geom_xpos[tip] = centre
        gaps[k] = mujoco.mj_geomDistance(m, d, tip, patch, s.size, None)
    return centres, gaps


def sim_contacts(scene: Scene):
    """MuJoCo's fixture-part contacts: points (m,3), inward normals (m,3), fixture (m,)."""
    m, d = scene.model, scene.data
    fix = {g: k for k, g in enumerate(scene.fixture_geoms)}
    pts, nrm, who = [], [], []
    for i in range(d.ncon):
        con = d.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        if g1 in fix and m.geom_bodyid[g2] == scene.part_body:
            k, sign = fix[g1], 1.0
        elif g2 in fix and m.geom_bodyid[g1] == scene.part_body:
            k, sign = fix[g2], -1.0
        else:
            continue
        if con.dist > GAP_BOUND * scene.settings.size:
            continue  # detected within the gap zone but not touching
        pts.append(np.array(con.pos))
        nrm.append(sign * np.array(con.frame[:3]))  # frame normal points geom1 -> geom2
        who.append(k)
    return np.array(pts).reshape(-1, 3), np.array(nrm).reshape(-1, 3), np.array(who, dtype=int)


def hardware_contacts(scene: Scene) -> list:
    """(geom, world point (3,), distance) of every contact of the part with a piece of a
    built fixture's hardware now."""
    con = scene.data.contact
    piece, rows = _hardware_rows(scene)
    return [(int(piece[i]), np.array(con.pos[i]), float(con.dist[i])) for i in rows]


def hardware_touched(scene: Scene) -> np.ndarray:
    """The geoms of the hardware pieces that touch the part now (sorted, unique)."""
    piece, rows = _hardware_rows(scene)
    return np.unique(piece[rows])


def _hardware_rows(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(each contact's hardware geom, the rows of the contacts of the part with the
    hardware, within GAP_BOUND): read from MuJoCo's contact arrays at once. Asked after
    every step of a trial, a loop over ``d.contact[i]`` took 1.3 ms a step, three times the
    step's own time (the plate with a block under a rest)."""
    m, d = scene.model, scene.data
    if d.ncon == 0 or not scene.hardware:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    con = d.contact
    g1, g2 = con.geom[:, 0], con.geom[:, 1]
    is_piece = scene.hardware_mask
    in1, in2 = is_piece[g1], is_piece[g2]
    piece = np.where(in1, g1, g2)
    other = np.where(in1, g2, g1)
    keep = ((in1 | in2) & (m.geom_bodyid[other] == scene.part_body)
            & (con.dist <= GAP_BOUND * scene.settings.size))
    return piece, np.flatnonzero(keep)


def stray_contacts(scene: Scene, points, radii) -> tuple:
    """Contacts of a fixture with the part other than its planned one (module doc):
    every contact of a pin's body, and tip contacts farther than STRAY_RADII r from the
    planned point ``points[k]``; each (k, "body" | "tip", point, distance)."""
    m, d = scene.model, scene.data
    tips = {g: k for k, g in enumerate(scene.fixture_geoms)}
    bodies = {}
    for k in range(len(scene.fixture_geoms)):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pin{k}")
        if g >= 0:
            bodies[g] = k
    touch = GAP_BOUND * scene.settings.size
    out = []
    for i in range(d.ncon):
        con = d.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        other = g2 if m.geom_bodyid[g2] == scene.part_body else g1
        mine = g1 if other == g2 else g2
        if m.geom_bodyid[other] != scene.part_body or con.dist > touch:
            continue
        pos = np.array(con.pos)
        if mine in bodies:
            out.append((bodies[mine], "body", pos, float(con.dist)))
        elif mine in tips:
            k = tips[mine]
            if np.linalg.norm(pos - points[k]) > STRAY_RADII * radii[k]:
                out.append((k, "tip", pos, float(con.dist)))
    return tuple(sorted(out, key=lambda c: (c[0], c[1], c[3])))


def assemble_scene(
    part: Part,
    pieces,
    points,
    normals,
    *,
    mass: float,
    force: float,
    capped: bool = False,
    gravity: bool = False,
    centres: np.ndarray | None = None,
    clamps=(),
    clamp_mass: float | None = None,
    pin_radii=None,
    stiffening: float = 1.0,
    triangles=None,
    patches=None,
    hole_pins=None,
    hardware=None,
) -> Scene:
    """Compile the scene for a part, its convex pieces and a contact set (low level).

    Parameters
    ----------
    part : Part
    pieces : list of ((n, 3) float, (m, 3) int)
        Convex pieces (``fixverify.decompose``), in the part's frame.
    points : (k, 3) float
    normals : (k, 3) float, unit inward
    mass, force : float
        Part mass (kg) and fixture force budget F (N).
    capped : bool
        Plungers with force capped at F instead of fixed fixtures.
    centres : (k, 3) float, optional
        Fixture centres already placed (skips placement).
    clamps : sequence of int
        Fixtures that are clamps: plungers on a slide along their normal with no actuator,
        for a preload through ``data.qfrc_applied`` (the others stay fixed).
    clamp_mass : float, optional
        Mass of each clamp's plunger (default PLUNGER_MASS of the part's).
    pin_radii : (k,) float, optional
        Each fixture's pin radius, m: a ball-nosed pin with its body (module doc); 0 or
        None, a sphere of FIXTURE_RADIUS L (point contacts).
    stiffening : float
        Contacts and plungers this many times stiffer than the default (>= 1; module
        constant MAX_STIFFENING).
    triangles : (k,) int, optional
        The triangles the points lie on (found when not given).
    patches : list of Patch, optional
        The contacts' patches (:func:`fixverify.sim.patches.contact_patches`), when the
        caller has them already.
    hole_pins : sequence of HolePin or None, optional
        Per contact, the pin in a hole it is a contact of
        (:class:`fixverify.geometry.holes.HolePin`), or None for a pin on a face. A hole
        contact's patch is the plane of the hole's cylinder at it, its tip has no shaft of
        its own, and the pin is drawn along the hole's axis.
    hardware : sequence of Piece, optional
        A built fixture's pieces (:mod:`fixverify.planning.hardware`): its plate and
        supports collide with the part's convex pieces (its pins are the fixtures).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    s = sim_settings(part, mass, force, capped, stiffening)
    inertia = part.inertia * (mass / part.volume)
    if pin_radii is not None:
        pin_radii = np.asarray(pin_radii, dtype=np.float64).reshape(-1)
    holes = tuple(hole_pins) if hole_pins is not None and any(h is not None for h in hole_pins) else ()
    if patches is None:
        patches = contact_patches(part, points, normals, _radii(s, len(points), pin_radii),
                                  triangles, tangent=[h is not None for h in holes] or None)
    if centres is None:
        centres, gaps = _place(part, pieces, s, points, normals, inertia, patches, pin_radii,
                               holes)
    else:
        gaps = np.zeros(len(points))
    spec = _spec(part, pieces, s, centres, normals, capped, gravity, inertia, patches,
                 clamps=tuple(int(k) for k in clamps), clamp_mass=clamp_mass,
                 pin_radii=pin_radii, hole_pins=holes, hardware=tuple(hardware or ()))
    m = compile_spec(spec)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    fixture_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"fixture{k}") for k in range(len(points))]
    scene = Scene(spec, m, d, s, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "part"),
                  fixture_geoms, centres, normals, capped, gaps=gaps, patches=tuple(patches))
    named = [p for p in (hardware or ()) if p.kind != "pin"]
    scene.hardware = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"hw{j}"): p.name
                      for j, p in enumerate(named)}
    scene.hardware_mask = np.zeros(m.ngeom, bool)
    scene.hardware_mask[list(scene.hardware)] = True
    scene.hardware_touching = tuple(
        (scene.hardware[g], pos, dist) for g, pos, dist in hardware_contacts(scene))
    sp, sn, sk = sim_contacts(scene)
    scene.sim_points, scene.sim_normals, scene.sim_fixture = sp, sn, sk
    if len(sk):
        cosines = np.einsum("ij,ij->i", sn, normals[sk])
        scene.normal_deviation_deg = float(np.degrees(np.arccos(np.clip(cosines.min(), -1, 1))))
    radii = _radii(s, len(points), pin_radii)
    scene.stray = stray_contacts(scene, points, radii)
    scene.freed = _free_bridged_bodies(scene, part, points, normals, radii)
    if scene.freed:
        mujoco.mj_forward(m, d)
        scene.stray = stray_contacts(scene, points, radii)
    return scene


_APPROACH = KeptByIdentity(2)


def _free_bridged_bodies(scene: Scene, part: Part, points, normals, radii) -> tuple:
    """The pins whose bodies touch the part's convex pieces at rest where the part's own
    surface clears them by more than a trial moves it (FREE_HALVINGS), each (k, b m,
    clearance m), with their bodies' collisions turned off in the model and its spec."""
    touched = sorted({k for k, what, *_ in scene.stray if what == "body"})
    if not touched:
        return ()
    from ..planning.pins import ApproachTest

    approach = _APPROACH.get(part, lambda: ApproachTest(part))
    size, scale, rho = scene.settings.size, part.scale, part.rho
    freed = []
    for k in touched:
        p, n, r = np.asarray(points[k]), np.asarray(normals[k]), float(radii[k])
        reach = max(np.linalg.norm(p - part.center_mass),
                    np.linalg.norm(p - n * PIN_LENGTH * r - part.center_mass)) + r
        for j in range(FREE_HALVINGS + 1):
            b = BOUND_LIMIT * size * 0.5 ** j
            clearance = b * (1.0 + reach / rho)
            if approach.body_clear(r / scale, (p / scale)[None], (-n)[None], clearance)[0]:
                g = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, f"pin{k}")
                scene.model.geom_conaffinity[g] = 0
                scene.spec.geom(f"pin{k}").conaffinity = 0
                freed.append((k, b, clearance))
                break
    return tuple(freed)


def build_scene(
    plan,
    *,
    part: Part | None = None,
    mass: float | None = None,
    density: float = 1000.0,
    force: float | None = None,
    capped: bool = False,
    gravity: bool = False,
    coacd=None,
    use_cache: bool = True,
) -> Scene:
    """The MuJoCo scene of a plan: its part (loaded from the plan when not given),
    in convex pieces (``decompose_part``: hull, prisms, lofts or CoACD, cached), and seven fixtures
    placed on the collision surface.

    Parameters
    ----------
    plan : Plan
    mass, density : float
        Part mass in kg, or density in kg/m^3 (default 1000) when mass is not given.
    force : float
        Fixture force budget F in newtons (default: the part's weight m g).
    capped : bool
        Force-capped plungers instead of fixed fixtures.
    """
    from ..geometry.decompose import decompose_part
    from ..planning.files import part_for_plan

    part = part_for_plan(plan, part)
    if coacd is None and isinstance(plan.pins.get("coacd"), dict):  # the plan's own pieces
        from ..geometry.decompose import CoacdOptions

        coacd = CoacdOptions.from_dict(plan.pins["coacd"])
    pieces, _ = decompose_part(part, coacd, use_cache=use_cache)
    if mass is None:
        mass = density * part.volume
    if force is None:
        force = GRAVITY * mass
    return assemble_scene(part, pieces, plan.points, plan.normals, mass=mass, force=force,
                          capped=capped, gravity=gravity, pin_radii=plan.pin_radii,
                          hole_pins=plan.hole_of or None)


def fixture_scene(fixture, *, hardware=(), mass: float | None = None, density: float = 1000.0,
                  force: float | None = None, coacd=None, use_cache: bool = True,
                  pieces=None) -> Scene:
    """The rigid scene of a fixture (a designer's, or a plan's through
    ``fixture_from_plan``) with a built fixture's ``hardware`` standing in it (the
    :class:`~fixverify.planning.hardware.Build`'s pieces): what ``fixverify build`` writes
    as DIR/scene.xml. ``pieces``: the part's convex pieces when already made (else the
    decomposition of ``coacd``, or of the fixture's own options)."""
    from ..geometry.decompose import CoacdOptions, decompose_part

    part = fixture.part
    if coacd is None and fixture.coacd:
        coacd = CoacdOptions.from_dict(fixture.coacd)
    if pieces is None:
        pieces, _ = decompose_part(part, coacd, use_cache=use_cache)
    mass = density * part.volume if mass is None else mass
    return assemble_scene(part, pieces, fixture.points, fixture.normals, mass=mass,
                          force=GRAVITY * mass if force is None else force,
                          pin_radii=fixture.pin_radii, triangles=fixture.triangles,
                          hole_pins=fixture.hole_of or None,
                          hardware=tuple(getattr(hardware, "pieces", hardware) or ()))


def quality_sim(scene: Scene, lam: float, reference):
    """Q, Q_capped and directions from MuJoCo's own contacts (WrenchQuality)."""
    if len(scene.sim_points) == 0:
        return None
    return assess(scene.sim_points, scene.sim_normals, lam, reference)


def write_scene(scene: Scene, folder: str) -> str:
    """Write ``folder/scene.xml`` (MJCF, meshes inline, for ``python -m mujoco.viewer
    --mjcf``; MuJoCo's writer keeps 6 significant digits of each number) and
    ``folder/scene.mjb`` (the compiled model, bit for bit the one the trials ran:
    ``mujoco.MjModel.from_binary_path``). Each is written to a temporary name and renamed.
    Returns the XML's path."""
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "scene.xml")
    buffer = np.zeros(mujoco.mj_sizeModel(scene.model), dtype=np.uint8)
    mujoco.mj_saveModel(scene.model, None, buffer)
    write_atomic(os.path.join(folder, "scene.mjb"), buffer.tobytes())
    write_atomic(path, scene.xml)
    return path
