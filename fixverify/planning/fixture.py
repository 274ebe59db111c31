"""The designer's fixture: a part and its locators and clamps, read from a TOML file.

Format ``fixverify.fixture/1`` (README, "Verify your own fixture")::

    format = "fixverify.fixture/1"
    mesh = "block.stl"        # the part, relative to this file
    units = "mm"              # unit of the mesh's numbers and of every length below
                          # (default: m for meshes, the file's own for STEP)
    pin_radius = 0            # default locator radius (0: a point or crowned tip)
    lam = "auto"              # torque weight: auto (1/rho) or a number in 1/unit

    [[locator]]
    name = "A1"
    point = [10.0, 5.0, 0.0]  # part coordinates
    normal = [0, 0, 1]        # optional: the pin's push direction, into the part
    pin_radius = 3.0          # optional
    role = "locator"          # or "clamp"; optional (then chosen by conditioning)

Seven or more contacts. Each point is snapped to the closest point of the part's surface;
the contact pushes along the surface's inward normal there (frictionless). A point farther
from the surface than its pin radius (or than 1e-3 of the part's size for a point contact)
is an error naming the locator.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..atomic import write_atomic
from ..errors import PlanFileError
from ..geometry.locating import choose_locators
from ..geometry.mesh import UNITS, Part, load_part
from ..geometry.remesh import closest_points
from ..geometry.wrench import assess

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["FORMAT", "Fixture", "fixture_from_plan", "read_fixture", "write_fixture"]

FORMAT = "fixverify.fixture/1"
ROLES = ("locator", "clamp")
#: A point contact may sit this fraction of the part's size off the surface (CAD rounding).
POINT_SNAP_RTOL = 1e-3
#: A given normal more than this many degrees from the surface normal is reported.
NORMAL_WARN_DEG = 5.0
MIN_CONTACTS = 7
#: A point within this fraction of the size of the surface is on it (rounding of the
#: closest-point computation); it is kept exactly, so a file read and written is unchanged.
SNAP_EXACT_RTOL = 1e-12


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

    @property
    def count(self) -> int:
        return len(self.names)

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
    snapped, tri, off = _snap(part, entries, path, units)
    normals = part.normals[tri]
    errs = tuple(None if g is None else float(np.degrees(np.arccos(np.clip(g @ n, -1, 1))))
                 for g, n in zip(entries.normals, normals))
    m = {"path": os.path.abspath(part.source.get("path", "")) if part.source.get("path") else None,
         "units": units, "body": d.get("body"), "remesh": part.source.get("remesh") or "auto",
         "triangles": part.triangle_count, "sha256": part.source.get("sha256")}
    return Fixture(mesh=m, names=tuple(entries.names), roles=tuple(entries.roles),
                   points=snapped, normals=normals, triangles=tri, pin_radii=entries.radii,
                   offsets=off, normal_errors_deg=errs, lam=float(lam),
                   lam_option="auto" if lam_opt == "auto" else "number",
                   reference_point=tuple(map(float, part.center_mass)), part=part, source=path)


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
class _Entries:
    """The [[locator]] tables as given: lengths in metres."""

    names: list[str]
    roles: list[str | None]
    points: np.ndarray  # (k, 3) float
    radii: np.ndarray  # (k,) float
    normals: list[np.ndarray | None]  # unit, where given


def _locator_entries(d: dict, path: str, scale: float) -> _Entries:
    """Every [[locator]] checked: names unique, known keys, a point, a role, a normal."""
    entries = d.get("locator")
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise PlanFileError(f"{path}: give the contacts as [[locator]] tables")
    if len(entries) < MIN_CONTACTS:
        raise PlanFileError(f"{path}: {len(entries)} contacts; frictionless form closure needs "
                            f"at least {MIN_CONTACTS}")
    default_r = _number(d.get("pin_radius", 0.0), f"{path}: pin_radius")
    names, roles, given, radii, given_normals = [], [], [], [], []
    for k, e in enumerate(entries):
        name = e.get("name", f"L{k + 1}")
        if not isinstance(name, str) or not name:
            raise PlanFileError(f"{path}: locator {k + 1}: name must be a non-empty string")
        if name in names:
            raise PlanFileError(f"{path}: two locators are named {name!r}; names must differ")
        where = f"{path}: locator {name!r}"
        unknown = set(e) - {"name", "point", "normal", "pin_radius", "role"}
        if unknown:
            raise PlanFileError(f"{where}: unknown keys {sorted(unknown)} (name, point, normal, "
                                "pin_radius, role)")
        if "point" not in e:
            raise PlanFileError(f"{where}: give its point = [x, y, z]")
        role = e.get("role")
        if role is not None and role not in ROLES:
            raise PlanFileError(f'{where}: role = {role!r}; give "locator" or "clamp"')
        nv = None
        if "normal" in e:
            nv = _vec3(e["normal"], f"{where}: normal")
            if np.linalg.norm(nv) == 0:
                raise PlanFileError(f"{where}: normal is zero; give the pin's push direction")
            nv = nv / np.linalg.norm(nv)
        names.append(name)
        roles.append(role)
        given.append(_vec3(e["point"], f"{where}: point") * scale)
        radii.append(_number(e.get("pin_radius", default_r), f"{where}: pin_radius") * scale)
        given_normals.append(nv)
    return _Entries(names, roles, np.array(given), np.array(radii), given_normals)


def _snap(part: Part, entries: _Entries, path: str, units: str):
    """(points (k, 3), triangles (k,), offsets (k,)): each given point moved to the closest
    point of the surface; an error naming the locator that lies farther than its pin radius
    (a point contact: POINT_SNAP_RTOL of the size)."""
    given = entries.points
    snapped, tri, off = closest_points(given, part.vertices, part.faces)
    on = off <= SNAP_EXACT_RTOL * part.size
    snapped[on], off[on] = given[on], 0.0  # on the surface already: keep the numbers as given
    for k, name in enumerate(entries.names):
        r = entries.radii[k]
        allowed = r if r > 0 else POINT_SNAP_RTOL * part.size
        if not off[k] <= allowed:
            raise PlanFileError(
                f"{path}: locator {name!r} is {off[k] / part.scale:.4g} {units} from the part's "
                f"surface, more than {'its pin radius' if r > 0 else 'a point contact allows'} "
                f"({allowed / part.scale:.4g} {units}); move it onto the surface"
            )
    return snapped, tri, off


def fixture_from_plan(plan, part: Part) -> Fixture:
    """A plan's contacts as a fixture (names c1..c7; roles left to conditioning)."""
    k = len(plan.contacts)
    return Fixture(mesh=dict(plan.mesh), names=tuple(f"c{i + 1}" for i in range(k)),
                   roles=(None,) * k, points=plan.points, normals=plan.normals,
                   triangles=np.array([c.triangle for c in plan.contacts]),
                   pin_radii=plan.pin_radii, offsets=np.zeros(k), normal_errors_deg=(None,) * k,
                   lam=plan.lam, lam_option=plan.lam_option,
                   reference_point=tuple(plan.reference_point), part=part,
                   claimed_quality=float(plan.quality),
                   coacd=plan.pins.get("coacd") if isinstance(plan.pins.get("coacd"), dict) else None)


def _num(x: float) -> str:
    return repr(float(x) + 0.0)


def write_fixture(fixture: Fixture, path: str | os.PathLike) -> None:
    """Write ``fixture`` as a fixverify.fixture/1 file (atomically): points in the part's
    unit, the mesh path relative to the file, roles from conditioning when not given."""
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
    lines.append('lam = "auto"' if fixture.lam_option == "auto" else f"lam = {_num(fixture.lam * scale)}")
    for k, name in enumerate(fixture.names):
        role = fixture.roles[k] or ("locator" if k in loc else "clamp")
        p = ", ".join(_num(x / scale) for x in fixture.points[k])
        n = ", ".join(_num(x) for x in fixture.normals[k])
        lines += ["", "[[locator]]", f"name = {json.dumps(name)}", f"point = [{p}]",
                  f"normal = [{n}]", f"pin_radius = {_num(fixture.pin_radii[k] / scale)}",
                  f'role = "{role}"']
    write_atomic(path, "\n".join(lines) + "\n")

