"""The designer's fixture: a part and its locators and clamps, read from a TOML file.

Format ``fixverify.fixture/1`` (README, "Verify your own fixture")::

    format = "fixverify.fixture/1"
    mesh = "block.stl"        # the part, relative to this file
    units = "mm"              # unit of the mesh's numbers and of every length below
                          # (default: m for meshes, the file's own for STEP)
    pin_radius = 0            # default locator radius (0: a point or crowned tip)
    lam = "auto"              # torque weight: auto (1/rho) or a number in 1/unit
    up = [0, 0, 1]            # optional: the base plate's normal, a part axis (fixverify build)

    [[locator]]
    name = "A1"
    point = [10.0, 5.0, 0.0]  # part coordinates
    normal = [0, 0, 1]        # optional: the pin's push direction, into the part
    pin_radius = 3.0          # optional
    role = "locator"          # or "clamp"; optional (then chosen by conditioning)

    [[locator]]               # a pin in a hole (docs/formats.md, "Hole locators")
    name = "P1"
    kind = "hole"
    point = [20.0, 30.0, 0.0] # on or near the hole's axis: the hole is found from it
    pin = "round"             # or "diamond"
    pin_radius = 4.99         # optional (default 0.999 of the hole's)
    engaged = 10.0            # optional: how deep the pin goes in (default one diameter)
    across = [1, 0, 0]        # optional: the direction a diamond pin locates in

Seven or more contacts. Each point is snapped to the closest point of the part's surface;
the contact pushes along the surface's inward normal there (frictionless). A point farther
from the surface than its pin radius (or than 1e-3 of the part's size for a point contact)
is an error naming the locator. A hole locator is the contacts of its pin's model
(:class:`fixverify.geometry.holes.HolePin`: four for a round pin, two for a diamond),
named ``P1.1`` .. ``P1.4`` after it; its hole comes from
:func:`fixverify.geometry.holes.find_holes` (``fixverify plan --holes`` lists them).
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..atomic import write_atomic
from ..errors import PlanFileError
from ..geometry.holes import (
    PIN_CONTACTS,
    HolePin,
    default_across,
    distinct_pins,
    find_holes,
    hole_at,
    hole_pin,
)
from ..geometry.locating import choose_locators
from ..geometry.mesh import UNITS, Part, load_part
from ..geometry.remesh import closest_points
from ..geometry.wrench import assess

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["FORMAT", "Fixture", "Objection", "fixture_from_plan", "plan_hole_pins", "read_fixture", "write_fixture"]

FORMAT = "fixverify.fixture/1"
ROLES = ("locator", "clamp")
KINDS = ("face", "hole")
FACE_KEYS = ("name", "kind", "point", "normal", "pin_radius", "role")
HOLE_KEYS = ("name", "kind", "point", "pin", "pin_radius", "engaged", "across")
#: A point contact may sit this fraction of the part's size off the surface (CAD rounding).
POINT_SNAP_RTOL = 1e-3
#: A given normal more than this many degrees from the surface normal is reported.
NORMAL_WARN_DEG = 5.0
MIN_CONTACTS = 7
#: A point within this fraction of the size of the surface is on it (rounding of the
#: closest-point computation); it is kept exactly, so a file read and written is unchanged.
SNAP_EXACT_RTOL = 1e-12


@dataclass(frozen=True)
class Objection:
    """What a layout check (``plan(..., layout_check=...)``) says against a fixture: the
    reason, one line, and the contacts (indices into the fixture's) it names; none when it
    objects to the hardware, not to a pin (:func:`fixverify.sim.verify.scene_objection`)."""

    reason: str
    contacts: tuple[int, ...] = ()

    def __str__(self) -> str:
        return self.reason


@dataclass(frozen=True)
class Fixture:
    """Contacts on a part, snapped to its surface; lengths in metres, in the part's frame."""

    mesh: dict  # path, units, body, remesh: what load_part needs (a plan's mesh block)
    names: tuple[str, ...]
    roles: tuple[str | None, ...]  # "locator", "clamp" or None (chosen by conditioning)
    points: np.ndarray  # (k, 3) snapped
    normals: np.ndarray  # (k, 3) unit inward, the surface's
    triangles: np.ndarray  # (k,) int
    pin_radii: np.ndarray  # (k,) m; 0 = point contact
    offsets: np.ndarray  # (k,) m, from the given point to the surface
    normal_errors_deg: tuple[float | None, ...]  # given normal against the surface's
    lam: float
    lam_option: str
    reference_point: tuple[float, float, float]
    part: Part = field(repr=False)
    source: str | None = None  # the fixture file
    claimed_quality: float | None = None  # a plan's Q, checked against the contacts
    coacd: dict | None = None  # a plan's CoACD options (its contacts were chosen on them)
    hole_of: tuple[HolePin | None, ...] = ()  # per contact: its pin in a hole, or None (face)
    up: tuple[float, float, float] | None = None  # a plan's base plate up (buildable_from)

    @property
    def count(self) -> int:
        return len(self.names)

    def hole_pin(self, k: int) -> HolePin | None:
        """The pin in a hole that contact ``k`` belongs to, or None (a face pin)."""
        return self.hole_of[k] if self.hole_of else None

    @property
    def hole_pins(self) -> tuple[HolePin, ...]:
        """The fixture's pins in holes, each once, in file order."""
        return tuple(distinct_pins(self.hole_of))

    @cached_property
    def wrench_quality(self):
        """Q, Q_capped and friends of the contacts (computed once: every check reads it)."""
        return assess(self.points, self.normals, self.lam, self.reference_point)

    @property
    def unit(self) -> str:
        return self.mesh.get("units") or "m"

    def locators_and_clamps(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """The six locators (by role; the rest by conditioning) and the clamps."""
        fixed = tuple(i for i, r in enumerate(self.roles) if r == "locator")
        clamps = tuple(i for i, r in enumerate(self.roles) if r == "clamp")
        if len(fixed) > 6:
            raise PlanFileError(
                f"{self.source or 'fixture'}: {len(fixed)} contacts have role = \"locator\"; six "
                "locators fix a pose, give the others role = \"clamp\""
            )
        loc = choose_locators(self.points, self.normals, self.reference_point, self.part.rho,
                              fixed_locators=fixed, clamps=clamps)
        return loc, tuple(i for i in range(self.count) if i not in loc)


def _vec3(v, what: str) -> np.ndarray:
    if not (isinstance(v, list) and len(v) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise PlanFileError(f"{what}: give three numbers, like [1.0, 2.0, 3.0]")
    a = np.array(v, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise PlanFileError(f"{what}: the numbers must be finite")
    return a


def _number(v, what: str, minimum: float = 0.0) -> float:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < minimum:
        raise PlanFileError(f"{what}: give a number >= {minimum:g}")
    return float(v)


def read_fixture(path: str | os.PathLike, part: Part | str | None = None) -> Fixture:
    """Read a fixture file and snap its contacts to the part (PlanFileError on any defect).

    ``part`` overrides the mesh the file names (a Part, or a mesh path read in the file's
    units).

    Examples
    --------
    >>> import fixverify
    >>> f = fixverify.read_fixture(fixverify.bundled("block_fixture.toml"))
    >>> f.count, f.names[:3], f.unit
    (7, ('A1', 'A2', 'A3'), 'mm')
    """
    path = os.fspath(path)
    d = _read_toml(path)
    part = _fixture_part(d, path, part)
    units = part.source.get("units") or "m"  # given, or the file's own (STEP) or m
    entries = _locator_entries(d, path, part.scale)
    lam_opt = d.get("lam", "auto")
    if lam_opt == "auto":
        lam = 1.0 / part.rho
    else:
        lam = _number(lam_opt, f"{path}: lam (auto or a number in 1/{units})", 1e-300) / part.scale
    c = _contacts(part, entries, path, units)
    up = _up(d.get("up"), path, part) if "up" in d else None
    m = {"path": os.path.abspath(part.source.get("path", "")) if part.source.get("path") else None,
         "units": units, "body": d.get("body"), "remesh": part.source.get("remesh") or "auto",
         "triangles": part.triangle_count, "sha256": part.source.get("sha256")}
    return Fixture(mesh=m, names=tuple(c.names), roles=tuple(c.roles), points=c.points,
                   normals=c.normals, triangles=c.triangles, pin_radii=c.radii,
                   offsets=c.offsets, normal_errors_deg=tuple(c.errors), lam=float(lam),
                   lam_option="auto" if lam_opt == "auto" else "number",
                   reference_point=tuple(map(float, part.center_mass)), part=part, source=path,
                   hole_of=tuple(c.holes) if any(h is not None for h in c.holes) else (), up=up)


def _up(v, path: str, part: Part) -> tuple[float, float, float]:
    """A fixture file's ``up``: the base plate's normal, one of the part's six datum
    directions (``fixverify build`` stands the fixture there): its axes, or its own for a
    part modelled on a tilted work plane (:attr:`Part.datum_axes`); a direction within
    1e-9 of one (a tilted one written to a file's digits) is taken as that one."""
    a = _vec3(v, f"{path}: up")
    ways = part.datum_directions
    n = float(np.linalg.norm(a))
    for w in ways:
        if n > 0 and float(np.linalg.norm(a / n - w)) < 1e-9:
            return tuple(float(x) + 0.0 for x in w)
    listed = ", ".join("[" + ", ".join(f"{x + 0.0:.4g}" for x in w) + "]" for w in ways[:2])
    raise PlanFileError(f"{path}: up = {v}; give one of the part's axis directions, like "
                        f"{listed} (the base plate's normal)")


def _read_toml(path: str) -> dict:
    """The fixture file's table, with its format and units checked."""
    try:
        with open(path, "rb") as fh:
            d = tomllib.load(fh)
    except FileNotFoundError:
        raise PlanFileError(f"{path}: no such file; write one with fixverify plan --fixture-out") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path}: cannot read it ({exc.__class__.__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise PlanFileError(f"{path}: not valid TOML ({exc})") from None
    if d.get("format") != FORMAT:
        raise PlanFileError(f'{path}: not a fixture file; the first line must be format = "{FORMAT}"')
    units = d.get("units")
    if units is not None and units not in UNITS:
        raise PlanFileError(f"{path}: units = {units!r}; give one of {', '.join(UNITS)}")
    return d


def _fixture_part(d: dict, path: str, part: Part | str | None) -> Part:
    """The part: ``part`` when given (a Part or a mesh path), else the file's mesh (relative
    to the file), read in the file's units."""
    units = d.get("units")
    if isinstance(part, Part):
        return part
    if part is not None:
        return load_part(os.fspath(part), units=units, body=d.get("body"))
    mesh = d.get("mesh")
    if not isinstance(mesh, str) or not mesh:
        raise PlanFileError(f'{path}: name the part, mesh = "part.stl" (relative to the file)')
    mesh_path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), mesh))
    return load_part(mesh_path, units=units, body=d.get("body"))


@dataclass(frozen=True)
class _Entry:
    """One [[locator]] table as given: lengths in metres; ``kind`` "face" or "hole"."""

    name: str
    kind: str
    point: np.ndarray  # (3,)
    radius: float | None  # None: a hole pin's default
    role: str | None = None
    normal: np.ndarray | None = None  # unit, where given (face)
    pin: str | None = None  # "round" or "diamond" (hole)
    engaged: float | None = None  # hole
    across: np.ndarray | None = None  # hole


def _locator_entries(d: dict, path: str, scale: float) -> list[_Entry]:
    """Every [[locator]] checked: names unique, a known kind and keys, a point, a role, a
    normal or a pin."""
    entries = d.get("locator")
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise PlanFileError(f"{path}: give the contacts as [[locator]] tables")
    default_r = _number(d.get("pin_radius", 0.0), f"{path}: pin_radius")
    out: list[_Entry] = []
    for k, e in enumerate(entries):
        name = e.get("name", f"L{k + 1}")
        if not isinstance(name, str) or not name:
            raise PlanFileError(f"{path}: locator {k + 1}: name must be a non-empty string")
        if any(name == x.name for x in out):
            raise PlanFileError(f"{path}: two locators are named {name!r}; names must differ")
        where = f"{path}: locator {name!r}"
        kind = e.get("kind", "face")
        if kind not in KINDS:
            raise PlanFileError(f'{where}: kind = {kind!r}; give "face" (a pin on a face) or '
                                '"hole" (a pin in a hole)')
        keys = FACE_KEYS if kind == "face" else HOLE_KEYS
        unknown = set(e) - set(keys)
        if unknown:
            raise PlanFileError(f"{where}: unknown keys {sorted(unknown)} for kind = \"{kind}\" "
                                f"({', '.join(keys)})")
        if "point" not in e:
            raise PlanFileError(f"{where}: give its point = [x, y, z]")
        point = _vec3(e["point"], f"{where}: point") * scale
        out.append(_face_entry(e, name, where, point, default_r, scale) if kind == "face"
                   else _hole_entry(e, name, where, point, scale))
    count = sum(_contact_count(x) for x in out)
    if count < MIN_CONTACTS:
        raise PlanFileError(f"{path}: {count} contacts; frictionless form closure needs "
                            f"at least {MIN_CONTACTS}")
    return out


def _contact_count(e: _Entry) -> int:
    """Contacts an entry stands for: 1 for a face pin, its pin's model's for a hole."""
    return 1 if e.kind == "face" else PIN_CONTACTS[e.pin]


def _face_entry(e: dict, name: str, where: str, point, default_r: float, scale: float) -> _Entry:
    role = e.get("role")
    if role is not None and role not in ROLES:
        raise PlanFileError(f'{where}: role = {role!r}; give "locator" or "clamp"')
    nv = None
    if "normal" in e:
        nv = _vec3(e["normal"], f"{where}: normal")
        if np.linalg.norm(nv) == 0:
            raise PlanFileError(f"{where}: normal is zero; give the pin's push direction")
        nv = nv / np.linalg.norm(nv)
    radius = _number(e.get("pin_radius", default_r), f"{where}: pin_radius") * scale
    return _Entry(name, "face", point, radius, role=role, normal=nv)


def _hole_entry(e: dict, name: str, where: str, point, scale: float) -> _Entry:
    pin = e.get("pin")
    if pin not in PIN_CONTACTS:
        raise PlanFileError(f'{where}: pin = {pin!r}; give pin = "round" (holds both directions '
                            'across the hole) or "diamond" (holds one)')
    radius = (None if "pin_radius" not in e else
              _number(e["pin_radius"], f"{where}: pin_radius", 1e-300) * scale)
    engaged = (None if "engaged" not in e else
               _number(e["engaged"], f"{where}: engaged (how deep the pin goes in)", 1e-300) * scale)
    across = None
    if "across" in e:
        across = _vec3(e["across"], f"{where}: across")
        if np.linalg.norm(across) == 0:
            raise PlanFileError(f"{where}: across is zero; give the direction the pin locates in")
    return _Entry(name, "hole", point, radius, pin=pin, engaged=engaged, across=across)


@dataclass
class _Contacts:
    """The fixture's contacts, in file order (a hole locator's pin in place of its entry)."""

    names: list
    roles: list
    points: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    radii: np.ndarray
    offsets: np.ndarray
    errors: list
    holes: list


def _contacts(part: Part, entries: list[_Entry], path: str, units: str) -> _Contacts:
    """Face entries snapped to the surface (:func:`_snap`), hole entries made their pins'
    contacts (:func:`_hole_pins`), all in file order."""
    faces = [e for e in entries if e.kind == "face"]
    pins = _hole_pins(part, [e for e in entries if e.kind == "hole"], path, units)
    snapped, tri, off = _snap(part, faces, path, units) if faces else (
        np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0))
    rows = []  # (name, role, point, normal, triangle, radius, offset, normal error, pin)
    face_k = 0
    for e in entries:
        if e.kind == "face":
            n = part.normals[tri[face_k]]
            err = (None if e.normal is None else
                   float(np.degrees(np.arccos(np.clip(e.normal @ n, -1, 1)))))
            rows.append((e.name, e.role, snapped[face_k], n, int(tri[face_k]), e.radius,
                         float(off[face_k]), err, None))
            face_k += 1
        else:
            hp = pins[e.name]
            pts, nrm = hp.contacts()
            _, wall, _ = closest_points(pts, part.vertices, part.faces)
            rows += [(f"{e.name}.{j + 1}", None, pts[j], nrm[j], int(wall[j]), hp.pin_radius, 0.0,
                      None, hp) for j in range(len(pts))]
    names, roles, points, normals, triangles, radii, offsets, errors, holes = map(list, zip(*rows))
    twice = next((n for k, n in enumerate(names) if n in names[:k]), None)
    if twice is not None:
        raise PlanFileError(f"{path}: two contacts are named {twice!r} (a hole locator's contacts "
                            "are named after it, .1 to .4); rename one locator")
    return _Contacts(names, roles, np.array(points).reshape(-1, 3), np.array(normals).reshape(-1, 3),
                     np.array(triangles, np.int64), np.array(radii, np.float64),
                     np.array(offsets, np.float64), errors, holes)


def _hole_pins(part: Part, entries: list[_Entry], path: str, units: str) -> dict[str, HolePin]:
    """Each hole entry's pin: its hole found from its point, the defaults filled in; a
    diamond pin without ``across`` locates across the line to the fixture's one round pin."""
    if not entries:
        return {}
    holes = find_holes(part)
    found = {}
    for e in entries:
        h = hole_at(holes, e.point)
        if h is None:
            p = ", ".join(f"{x / part.scale:.6g}" for x in e.point)
            raise PlanFileError(
                f"{path}: locator {e.name!r}: no hole of the part has its axis through ({p}) "
                f"{units} ({len(holes)} holes found; fixverify plan PART --holes lists them)")
        found[e.name] = h
    rounds = [e for e in entries if e.pin == "round"]
    out = {}
    for e in entries:
        h, across = found[e.name], e.across
        if across is None and e.pin == "diamond":
            if len(rounds) != 1:
                raise PlanFileError(
                    f"{path}: locator {e.name!r}: give across = [x, y, z], the direction the "
                    f"diamond pin locates in ({len(rounds)} round pins: none to locate across)")
            other = found[rounds[0].name]
            across = default_across(h.direction, np.asarray(h.entry) - np.asarray(other.entry))
        try:
            out[e.name] = hole_pin(h, e.pin, e.name, e.radius, e.engaged, across)
        except ValueError as exc:
            raise PlanFileError(f"{path}: locator {e.name!r}: {_in_units(str(exc), part.scale, units)}"
                                ) from None
    return out


def _in_units(message: str, scale: float, units: str) -> str:
    """``message``'s lengths "<number> m" in the part's unit."""
    return re.sub(r"([-+0-9.e]+) m\b", lambda m: f"{float(m.group(1)) / scale:.6g} {units}", message)


def _snap(part: Part, entries: list[_Entry], path: str, units: str):
    """(points (k, 3), triangles (k,), offsets (k,)): each given point moved to the closest
    point of the surface; an error naming the locator that lies farther than its pin radius
    (a point contact: POINT_SNAP_RTOL of the size)."""
    given = np.array([e.point for e in entries])
    snapped, tri, off = closest_points(given, part.vertices, part.faces)
    on = off <= SNAP_EXACT_RTOL * part.size
    snapped[on], off[on] = given[on], 0.0  # on the surface already: keep the numbers as given
    for k, e in enumerate(entries):
        r = e.radius
        allowed = r if r > 0 else POINT_SNAP_RTOL * part.size
        if not off[k] <= allowed:
            raise PlanFileError(
                f"{path}: locator {e.name!r} is {off[k] / part.scale:.4g} {units} from the part's "
                f"surface, more than {'its pin radius' if r > 0 else 'a point contact allows'} "
                f"({allowed / part.scale:.4g} {units}); move it onto the surface"
            )
    return snapped, tri, off


def plan_hole_pins(plan, part: Part) -> tuple:
    """Per contact, its pin in a hole with the hole's wall found on ``part``
    (:meth:`HolePin.from_dict`), or None; empty when the plan has none."""
    rows = (plan.pins or {}).get("hole_pins") or []
    if not rows:
        return ()
    holes = find_holes(part)
    by_name = {r["name"]: HolePin.from_dict(r, holes) for r in rows}
    return tuple(by_name.get(c.hole) if c.hole else None for c in plan.contacts)


def fixture_from_plan(plan, part: Part) -> Fixture:
    """A plan's contacts as a fixture (names c1..c7, a pin in a hole's P1.1..; roles left
    to conditioning unless the plan laid them out: a buildable plan's locators and clamps,
    and its base plate's up)."""
    k = len(plan.contacts)
    roles = plan.pins.get("roles")
    roles = tuple(roles) if isinstance(roles, list) and len(roles) == k and all(
        r in ("locator", "clamp") for r in roles) else (None,) * k
    up = plan.pins.get("up")
    up = tuple(map(float, up)) if isinstance(up, list) and len(up) == 3 else None
    return Fixture(mesh=dict(plan.mesh), names=tuple(plan.contact_names),
                   roles=roles, up=up, points=plan.points, normals=plan.normals,
                   triangles=np.array([c.triangle for c in plan.contacts]),
                   pin_radii=plan.pin_radii, offsets=np.zeros(k), normal_errors_deg=(None,) * k,
                   lam=plan.lam, lam_option=plan.lam_option,
                   reference_point=tuple(plan.reference_point), part=part,
                   claimed_quality=float(plan.quality),
                   coacd=plan.pins.get("coacd") if isinstance(plan.pins.get("coacd"), dict) else None,
                   hole_of=plan_hole_pins(plan, part))


def _num(x: float) -> str:
    return repr(float(x) + 0.0)


def write_fixture(fixture: Fixture, path: str | os.PathLike) -> None:
    """Write ``fixture`` as a fixverify.fixture/1 file (atomically): points in the part's
    unit, the mesh path relative to the file, roles from conditioning when not given; a pin
    in a hole as its one hole locator (its hole's entry, pin, radius, engagement, across)."""
    path = os.fspath(path)
    units = fixture.unit
    scale = fixture.part.scale
    mesh_path = fixture.mesh.get("path")
    if not mesh_path:
        raise PlanFileError("the fixture names no mesh path; cannot write a fixture file")
    rel = os.path.relpath(os.path.abspath(mesh_path), os.path.dirname(os.path.abspath(path)))
    loc, _ = fixture.locators_and_clamps()
    lines = [f'format = "{FORMAT}"', f"mesh = {json.dumps(rel)}", f'units = "{units}"']
    if fixture.mesh.get("body") is not None:
        lines.append(f"body = {int(fixture.mesh['body'])}")
    if fixture.up is not None:  # a buildable plan's base plate
        lines.append(f"up = [{', '.join(_num(x) for x in fixture.up)}]")
    lines.append('lam = "auto"' if fixture.lam_option == "auto" else f"lam = {_num(fixture.lam * scale)}")
    written: list = []
    for k, name in enumerate(fixture.names):
        hp = fixture.hole_pin(k)
        if hp is not None:
            if all(hp is not o for o in written):
                written.append(hp)
                lines += ["", "[[locator]]", f"name = {json.dumps(hp.name)}", 'kind = "hole"',
                          f"point = [{', '.join(_num(x / scale) for x in hp.hole.entry)}]",
                          f'pin = "{hp.kind}"', f"pin_radius = {_num(hp.pin_radius / scale)}",
                          f"engaged = {_num(hp.engaged / scale)}",
                          f"across = [{', '.join(_num(x) for x in hp.across)}]"]
            continue
        role = fixture.roles[k] or ("locator" if k in loc else "clamp")
        p = ", ".join(_num(x / scale) for x in fixture.points[k])
        n = ", ".join(_num(x) for x in fixture.normals[k])
        lines += ["", "[[locator]]", f"name = {json.dumps(name)}", f"point = [{p}]",
                  f"normal = [{n}]", f"pin_radius = {_num(fixture.pin_radii[k] / scale)}",
                  f'role = "{role}"']
    write_atomic(path, "\n".join(lines) + "\n")

