"""The MuJoCo scene: the part as a free body of convex pieces held by seven point fixtures.

Conventions:

* the part body's frame is at its centre of mass, axes of the mesh; an explicit inertial
  from the mesh (the pieces overlap, so geom-derived mass would be wrong);
* one mesh geom per CoACD piece, frictionless contacts (``condim="1"``);
* fixtures are small spheres: fixed world geoms (rigid mode) or plungers, bodies on a slide
  joint along the contact normal driven by a position actuator whose force is capped at
  ``F`` and can only push (capped mode);
* each fixture is placed against the *collision* surface (a ray along the normal, then the
  gap from ``mj_geomDistance``), since MuJoCo collides with the convex pieces, not the
  original triangles; Q is recomputed from MuJoCo's own contact points and normals.

Everything is made dimensionless by the part's size L (bounding-box diagonal) and the
acceleration a0 = F / m: the time scale is T = sqrt(L / a0), the timestep T / 300 and the
contact time constant 4 timesteps, so a 20 mm part and a 2 m part behave alike.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import OptionError
from ..geometry.mesh import Part
from ..geometry.wrench import assess

__all__ = [
    "Scene", "SimSettings", "assemble_scene", "build_scene", "quality_sim", "sim_settings",
    "write_scene",
]

#: Steps per time scale T; T / 300 keeps the contact time constant well above 2 dt.
STEPS_PER_T = 300
#: Contact time constant in timesteps (MuJoCo asks for >= 2).
SOLREF_STEPS = 4
#: solimp (dmin, dmax, width / L): stiff contacts, impedance 0.99 -> 0.999.
SOLIMP = (0.99, 0.999, 1e-3)
#: Fixture sphere radius / L.
FIXTURE_RADIUS = 0.01
#: Contacts are detected within this distance / L and act at zero distance (MuJoCo >= 4:
#: margin 0, gap this; forces start at `margin`, detection at `margin + gap`).
MARGIN = 2e-3
#: A fixture left farther from or deeper into the collision surface than this / L is a
#: placement failure.
GAP_BOUND = 1e-5
#: Plunger position gain: deflects by 1e-4 L at the force cap.
PLUNGER_DEFLECTION = 1e-4
#: Plunger mass / part mass.
PLUNGER_MASS = 0.01
#: Ray start distance outside the planned point / L (beyond any CoACD hull deviation).
RAY_BACKOFF = 0.1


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

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def sim_settings(part: Part, mass: float, force: float, capped: bool = False) -> SimSettings:
    """Settings that scale with the part's size and mass (see module doc)."""
    if not (mass > 0 and np.isfinite(mass)):
        raise OptionError(f"mass={mass}: give a positive number of kilograms")
    if not (force > 0 and np.isfinite(force)):
        raise OptionError(f"force={force}: give a positive number of newtons")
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
        solimp=(SOLIMP[0], SOLIMP[1], SOLIMP[2] * size),
        fixture_radius=FIXTURE_RADIUS * size,
        margin=MARGIN * size,
        plunger_kp=force / (PLUNGER_DEFLECTION * size),
    )


def _stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    tri = vertices[faces].astype("<f4")
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tri
    return b"fixverify convex piece".ljust(80, b" ") + struct.pack("<I", len(faces)) + rec.tobytes()


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in v)


@dataclass
class Scene:
    """A compiled scene and what placing the fixtures found."""

    xml: str
    assets: dict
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


def _xml(part: Part, pieces, settings: SimSettings, centres, normals, capped: bool,
         gravity: bool, inertia: np.ndarray, clamps=(), clamp_mass: float | None = None
         ) -> tuple[str, dict]:
    s = settings
    c = part.center_mass
    assets = {}
    mesh_xml = []
    geom_xml = []
    for i, (pv, pf) in enumerate(pieces):
        name = f"piece{i}.stl"
        assets[name] = _stl(pv - c, pf)
        mesh_xml.append(f'    <mesh name="piece{i}" file="{name}"/>')
        geom_xml.append(
            f'      <geom name="part_piece{i}" type="mesh" mesh="piece{i}" group="0" '
            f'contype="1" conaffinity="0" rgba="0.7 0.72 0.75 1"/>'
        )
    i3 = inertia
    full = f"{i3[0, 0]:.17g} {i3[1, 1]:.17g} {i3[2, 2]:.17g} {i3[0, 1]:.17g} {i3[0, 2]:.17g} {i3[1, 2]:.17g}"
    fx = []
    acts = []
    r = s.fixture_radius
    fixture_geom = (
        f'type="sphere" size="{r:.17g}" group="1" contype="0" conaffinity="1" '
        f'margin="0" gap="{s.margin:.17g}" rgba="0.85 0.2 0.15 1"'
    )
    for k, (pc, n) in enumerate(zip(centres, normals)):
        if k in clamps:  # a clamp: a plunger on a slide, pushed by a preload (qfrc_applied)
            mp = PLUNGER_MASS * s.mass if clamp_mass is None else clamp_mass
            fx.append(
                f'    <body name="clamp{k}" pos="{_vec(pc)}">\n'
                f'      <joint name="slide{k}" type="slide" axis="{_vec(n)}" damping="{2 * np.sqrt(s.plunger_kp * mp):.17g}"/>\n'
                f'      <inertial pos="0 0 0" mass="{mp:.17g}" diaginertia="{mp * r * r:.17g} {mp * r * r:.17g} {mp * r * r:.17g}"/>\n'
                f'      <geom name="fixture{k}" {fixture_geom}/>\n'
                f"    </body>"
            )
        elif capped:
            mp = PLUNGER_MASS * s.mass
            fx.append(
                f'    <body name="plunger{k}" pos="{_vec(pc)}">\n'
                f'      <joint name="slide{k}" type="slide" axis="{_vec(n)}" damping="{2 * np.sqrt(s.plunger_kp * mp):.17g}"/>\n'
                f'      <inertial pos="0 0 0" mass="{mp:.17g}" diaginertia="{mp * r * r:.17g} {mp * r * r:.17g} {mp * r * r:.17g}"/>\n'
                f'      <geom name="fixture{k}" {fixture_geom}/>\n'
                f"    </body>"
            )
            acts.append(
                f'    <position name="push{k}" joint="slide{k}" kp="{s.plunger_kp:.17g}" '
                f'forcelimited="true" forcerange="0 {s.force:.17g}"/>'
            )
        else:
            fx.append(f'    <geom name="fixture{k}" pos="{_vec(pc)}" {fixture_geom}/>')
    grav = "0 0 -9.81" if gravity else "0 0 0"
    xml = f"""<mujoco model="fixverify">
  <compiler angle="radian" balanceinertia="false"/>
  <option timestep="{s.timestep:.17g}" integrator="{s.integrator}" solver="Newton"
          iterations="100" tolerance="1e-12" gravity="{grav}" cone="pyramidal"/>
  <default>
    <geom condim="1" solref="{s.solref[0]:.17g} {s.solref[1]:.17g}"
          solimp="{s.solimp[0]:.17g} {s.solimp[1]:.17g} {s.solimp[2]:.17g}"/>
  </default>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
{chr(10).join(mesh_xml)}
  </asset>
  <worldbody>
    <light pos="0 0 {3 * s.size:.6g}" dir="0 0 -1" directional="true"/>
    <body name="part" pos="{_vec(c)}">
      <freejoint name="part"/>
      <inertial pos="0 0 0" mass="{s.mass:.17g}" fullinertia="{full}"/>
{chr(10).join(geom_xml)}
    </body>
{chr(10).join(fx)}
  </worldbody>
  <actuator>
{chr(10).join(acts)}
  </actuator>
</mujoco>
"""
    return xml, assets


def _compile(xml: str, assets: dict) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_string(xml, assets)
    except ValueError as exc:  # MuJoCo compile errors are ValueError
        raise OptionError(f"MuJoCo rejected the scene: {str(exc).splitlines()[0]}") from None


def _place(part: Part, pieces, settings, points, normals, inertia):
    """Fixture centres touching the collision surface; returns (centres, gaps)."""
    s = settings
    r = s.fixture_radius
    provisional = points - normals * (r + s.margin)
    xml, assets = _xml(part, pieces, s, provisional, normals, False, False, inertia)
    m = _compile(xml, assets)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    part_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 1]
    fixture = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"fixture{k}") for k in range(len(points))]
    group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    centres = np.empty_like(points)
    gaps = np.empty(len(points))
    gid = np.array([-1], dtype=np.int32)
    for k, (p, n) in enumerate(zip(points, normals)):
        start = p - n * RAY_BACKOFF * s.size
        x = mujoco.mj_ray(m, d, start, n.astype(np.float64), group, 1, -1, gid)
        surface = start + n * x if x >= 0 else p
        centre = surface - n * r
        # correct along the normal with the exact signed distance to the nearest piece
        for _ in range(4):
            d.geom_xpos[fixture[k]] = centre
            dist = min(
                mujoco.mj_geomDistance(m, d, fixture[k], g, s.size, None)
                for g in part_geoms
            )
            if abs(dist) <= 1e-9 * s.size:
                break
            centre = centre + n * dist
        centres[k] = centre
        d.geom_xpos[fixture[k]] = centre
        gaps[k] = min(
            mujoco.mj_geomDistance(m, d, fixture[k], g, s.size, None)
            for g in part_geoms
        )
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
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    s = sim_settings(part, mass, force, capped)
    inertia = part.inertia * (mass / part.volume)
    if centres is None:
        centres, gaps = _place(part, pieces, s, points, normals, inertia)
    else:
        gaps = np.zeros(len(points))
    xml, assets = _xml(part, pieces, s, centres, normals, capped, gravity, inertia,
                       clamps=tuple(int(k) for k in clamps), clamp_mass=clamp_mass)
    m = _compile(xml, assets)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    fixture_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"fixture{k}") for k in range(len(points))]
    scene = Scene(xml, assets, m, d, s, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "part"),
                  fixture_geoms, centres, normals, capped, gaps=gaps)
    sp, sn, sk = sim_contacts(scene)
    scene.sim_points, scene.sim_normals, scene.sim_fixture = sp, sn, sk
    if len(sk):
        cosines = np.einsum("ij,ij->i", sn, normals[sk])
        scene.normal_deviation_deg = float(np.degrees(np.arccos(np.clip(cosines.min(), -1, 1))))
    return scene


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
    decomposed with CoACD (cached), and seven fixtures placed on the collision surface.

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
        force = 9.81 * mass
    return assemble_scene(part, pieces, plan.points, plan.normals, mass=mass, force=force,
                          capped=capped, gravity=gravity)


def quality_sim(scene: Scene, lam: float, reference):
    """Q, Q_capped and directions from MuJoCo's own contacts (WrenchQuality)."""
    if len(scene.sim_points) == 0:
        return None
    return assess(scene.sim_points, scene.sim_normals, lam, reference)


def write_scene(scene: Scene, folder: str) -> str:
    """Write ``folder/scene.xml`` and its mesh files; returns the XML path.

    Files go to temporary names first and are renamed, so the folder never holds a
    scene.xml whose meshes are missing.
    """
    os.makedirs(folder, exist_ok=True)
    for name, data in scene.assets.items():
        tmp = os.path.join(folder, f".{name}.tmp")
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, os.path.join(folder, name))
    path = os.path.join(folder, "scene.xml")
    tmp = path + ".tmp"
    with io.open(tmp, "w", encoding="utf-8") as fh:
        fh.write(scene.xml)
    os.replace(tmp, path)
    return path
