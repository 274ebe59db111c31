"""The fixture's hardware: a base plate, a support under every pin, clamps that retract,
and the direction the part loads in.

A plan or a designer's fixture is pins that touch the part. A toolmaker needs what holds
them: here each is built from a small kit (:class:`Catalogue`, a TOML file of sizes; the
default is ``fixverify/scenes/catalogue.toml``):

* **The pose** (:func:`build_fixture`): the part stands on a base plate whose normal is
  one of the part's six datum directions ("up": along the world's axes for a part
  modelled on the CAD system's planes, along its own largest faces for one modelled on a
  tilted work plane, :attr:`fixverify.geometry.mesh.Part.datum_axes`); each is laid out
  and the one with the fewest faults, then the most pins carried by a plain post from the
  plate, then the fewest arms reaching over the part, is kept.
* **A support for every pin** (:func:`_supports`), by the pin's axis (out of the part,
  along the contact's outward normal, or a pin in a hole's along the hole's axis):
  pointing down, a round *post* from the plate to the pin's end (its height a multiple of
  the kit's step, the pin lengthened to meet it); sideways, a square *tower* from the
  plate behind the pin's end; pointing up, a tower beside the part and an *arm* over it to
  the pin. A pin is at least the kit's pin length and 3 of its radii long.
* **Clamps** are the fixture's clamp contacts (a designer's roles, else conditioning's):
  their pins are plungers that retract along their axis by the kit's stroke (into their
  support, for loading); a clamp on an arm over the part is a swing clamp, whose arm
  swings clear. Its tower or post stays where it stands.
* **Checks** (:func:`_interferences`, :func:`_loading`): no piece comes nearer the part
  than the kit's clearance but where a pin meets its contact (hardware sampled at a
  spacing of SAMPLE_SPACING of the part's size, against the part's exact signed distance;
  the part's own points tested inside each piece), no two pieces of different pins
  overlap (MuJoCo's exact convex distance), every support stands on the plate; and a
  *loading direction*: with the clamps retracted, the part lifts out along it touching
  nothing (every locator's contact normal has a non-negative share along it: the part
  moves off or along each pin, never into one; and the part swept along it, the length
  of the whole fixture, meets no piece: the part's points against the pieces, the
  pieces' sample points against the part). Up is tried first, then the part's other axis
  directions, then the direction most away from every locator (a 3-2-1 lifts off its
  three faces at once). A seven-pin form closure whose six locators face each other (a
  plan made for Q alone) has none: every way out runs into a locator, and the build says
  which.

Lengths in metres, in the part's frame (the plate's axes are the part's).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields, replace

import numba
import numpy as np

from ..errors import OptionError, PlanFileError
from ..geometry.mesh import UNITS, Part, RayCaster
from ..memo import KeptByIdentity

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["CATALOGUE_FORMAT", "Build", "Catalogue", "Piece", "axis_name", "build_fixture", "pins_clear",
           "plate_frame", "supports_clear"]

CATALOGUE_FORMAT = "fixverify.catalogue/1"
#: A pin pointing within this angle of straight down stands on a post; within it of
#: straight up, it hangs from an arm; else a tower holds it from the side.
POST_DEG = 45.0
#: Hardware surfaces are sampled at this fraction of the part's size for the clearance.
SAMPLE_SPACING = 0.01
#: Fewest samples along a piece's edge, and most (a kit's plate under a part read in
#: the wrong unit, 0.1 mm across, would be sampled every micrometre).
MIN_SAMPLES = 4
MAX_SAMPLES = 150
#: A support stands on the plate when its foot is within this fraction of the size of it.
STAND_RTOL = 1e-9
#: The pin of a point contact (radius 0) is drawn and checked at this share of a support's
#: width.
POINT_PIN_SHARE = 0.25


@dataclass(frozen=True)
class Catalogue:
    """The kit's sizes, metres (module doc)."""

    plate_thickness: float = 0.020
    plate_margin: float = 0.025
    support_width: float = 0.020
    height_step: float = 0.005
    min_height: float = 0.015
    pin_length: float = 0.012
    clamp_stroke: float = 0.008
    clearance: float = 0.0005
    source: str = "default"

    @classmethod
    def read(cls, path: str | os.PathLike | None = None) -> Catalogue:
        """The catalogue of ``path`` (``fixverify.catalogue/1`` TOML), or the bundled one;
        PlanFileError naming the entry on any defect."""
        from ..bundled import bundled

        path = os.fspath(path) if path is not None else bundled("catalogue.toml")
        try:
            with open(path, "rb") as fh:
                d = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise PlanFileError(f"{path}: cannot read the catalogue ({exc})") from None
        if d.get("format") != CATALOGUE_FORMAT:
            raise PlanFileError(f'{path}: not a catalogue; the first line must be format = "{CATALOGUE_FORMAT}"')
        unit = d.get("units", "mm")
        if unit not in UNITS:
            raise PlanFileError(f"{path}: units = {unit!r}; give one of {', '.join(UNITS)}")
        keys = {"plate_thickness": ("plate", "thickness"), "plate_margin": ("plate", "margin"),
                "support_width": ("support", "width"), "height_step": ("support", "height_step"),
                "min_height": ("support", "min_height"), "pin_length": ("pin", "length"),
                "clamp_stroke": ("clamp", "stroke"), "clearance": ("check", "clearance")}
        values = {}
        for name, (table, key) in keys.items():
            v = (d.get(table) or {}).get(key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise PlanFileError(f"{path}: [{table}] {key} = {v!r}; give a positive number of {unit}")
            values[name] = float(v) * UNITS[unit]
        return cls(**values, source=path)

    def sizes(self) -> dict[str, float]:
        """Every size of the kit, metres, by field name."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "source"}

    def record(self) -> dict:
        """What a plan made for this kit records of it (``pins["kit"]``): where it was read
        ("bundled" for the bundled kit) and its sizes, metres."""
        from ..bundled import bundled

        source = "bundled" if self.source in ("default", bundled("catalogue.toml")) else self.source
        return {"source": source, **self.sizes()}

    def differs_from(self, record: dict) -> list[str]:
        """The sizes in which this kit differs from a plan's ``pins["kit"]`` record, as
        "clearance 0.5 mm, here 6 mm" (empty: the same kit, wherever it was read)."""
        said = []
        for name, v in self.sizes().items():
            was = record.get(name)
            if not isinstance(was, (int, float)) or not math.isclose(v, was, rel_tol=1e-9):
                old = "none" if not isinstance(was, (int, float)) else f"{was * 1e3:.4g} mm"
                said.append(f"{name} {old}, here {v * 1e3:.4g} mm")
        return said


@dataclass(frozen=True)
class Piece:
    """One piece of hardware: a box (``half`` its half sizes along ``axes``' columns) or a
    cylinder (``half`` = (radius, radius, half length), its axis ``axes``' third column),
    centred at ``centre``; the locator it carries (``carries``) and, for a clamp's pin,
    the way it retracts (``retract``, metres)."""

    name: str
    kind: str  # plate, pin, post, tower, arm, hanger
    shape: str  # box or cylinder
    centre: tuple[float, float, float]
    axes: tuple  # (3, 3): columns are the piece's x, y, z
    half: tuple[float, float, float]
    carries: str | None = None
    retract: tuple[float, float, float] | None = None

    @property
    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.asarray(self.centre), np.asarray(self.axes), np.asarray(self.half)

    def moved(self, by) -> Piece:
        return replace(self, centre=tuple(float(x) for x in np.asarray(self.centre) + by))

    def contains(self, points: np.ndarray, grow: float = 0.0) -> np.ndarray:
        """(n,) bool: the points lie inside the piece grown by ``grow``."""
        c, ax, h = self.frame
        local = (np.asarray(points) - c) @ ax
        if self.shape == "box":
            return np.all(np.abs(local) < h + grow, axis=1)
        return (np.hypot(local[:, 0], local[:, 1]) < h[0] + grow) & (np.abs(local[:, 2]) < h[2] + grow)

    def swept(self, points: np.ndarray, u, travel: float) -> np.ndarray:
        """(n,) bool: each point, moved along the unit ``u`` by up to ``travel``, enters
        the piece (exact: the segment against the box's slabs, or the cylinder's slab and
        its circle)."""
        c, ax, h = self.frame
        q = (np.asarray(points) - c) @ ax
        du = np.asarray(u) @ ax
        lo = np.zeros(len(q))
        hi = np.full(len(q), float(travel))
        axes = range(3) if self.shape == "box" else (2,)
        for i in axes:
            if abs(du[i]) < 1e-12:
                out = np.abs(q[:, i]) >= h[i]
                hi[out] = -1.0
                continue
            t1, t2 = (-h[i] - q[:, i]) / du[i], (h[i] - q[:, i]) / du[i]
            lo = np.maximum(lo, np.minimum(t1, t2))
            hi = np.minimum(hi, np.maximum(t1, t2))
        if self.shape == "cylinder":
            a = du[0] ** 2 + du[1] ** 2
            b = 2 * (q[:, 0] * du[0] + q[:, 1] * du[1])
            cc = q[:, 0] ** 2 + q[:, 1] ** 2 - h[0] ** 2
            if a < 1e-24:
                hi[cc >= 0] = -1.0
            else:
                disc = b * b - 4 * a * cc
                root = np.sqrt(np.maximum(disc, 0.0))
                lo = np.maximum(lo, (-b - root) / (2 * a))
                hi = np.where(disc > 0, np.minimum(hi, (-b + root) / (2 * a)), -1.0)
        return lo < hi

    def samples(self, spacing: float) -> np.ndarray:
        """(n, 3) points on the piece's surface, ``spacing`` apart at most."""
        c, ax, h = self.frame
        if self.shape == "box":
            g = [np.linspace(-x, x, _count(2 * x, spacing)) for x in h]
            out = []
            for k in range(3):
                a, b = [g[j] for j in range(3) if j != k]
                u, v = np.meshgrid(a, b, indexing="ij")
                for s in (-h[k], h[k]):
                    p = np.empty((u.size, 3))
                    p[:, k] = s
                    p[:, [j for j in range(3) if j != k]] = np.column_stack([u.ravel(), v.ravel()])
                    out.append(p)
            local = np.vstack(out)
        else:
            r, hz = h[0], h[2]
            n_around = max(8, _count(2 * math.pi * r, spacing) - 1)
            phi = 2 * math.pi * np.arange(n_around) / n_around
            z = np.linspace(-hz, hz, _count(2 * hz, spacing))
            side = np.column_stack([np.repeat(np.cos(phi) * r, len(z)), np.repeat(np.sin(phi) * r, len(z)),
                                    np.tile(z, n_around)])
            rings = [np.column_stack([np.cos(phi) * rr, np.sin(phi) * rr, np.full(n_around, s)])
                     for rr in np.linspace(0, r, max(2, _count(r, spacing))) for s in (-hz, hz)]
            local = np.vstack([side] + rings)
        return c + local @ ax.T

    def as_dict(self, scale: float = 1.0) -> dict:
        d = {"name": self.name, "kind": self.kind, "shape": self.shape,
             "centre": [x / scale + 0.0 for x in self.centre],
             "axes": [list(map(float, row)) for row in np.asarray(self.axes).T],
             "size": [2 * x / scale for x in self.half] if self.shape == "box"
             else {"diameter": 2 * self.half[0] / scale, "length": 2 * self.half[2] / scale},
             "carries": self.carries}
        if self.retract is not None:
            d["stroke"] = float(np.linalg.norm(self.retract)) / scale
        return d


@dataclass(frozen=True)
class Build:
    """A fixture's hardware (module doc): the plate's ``up``, the pieces, the loading
    direction (None when the part cannot be loaded along any axis direction) and what
    each direction tried said, the clearance of every piece to the part (metres), the
    interferences found (empty: none)."""

    up: tuple[float, float, float]
    pieces: tuple[Piece, ...]
    loading: tuple[float, float, float] | None
    loading_tried: tuple[tuple[tuple[float, float, float], str], ...]
    clearances: dict = field(default_factory=dict)
    interferences: tuple[str, ...] = ()
    catalogue: Catalogue = field(default_factory=Catalogue)
    #: the roles the build gave a fixture that had none (a plan's): the contacts that
    #: must retract for the loading direction are its clamps; empty: the fixture's own
    roles: tuple = ()
    #: the contacts (names) whose pieces the interferences name
    culprits: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.interferences and self.loading is not None

    def fixture_of(self, fixture):
        """``fixture`` with the roles the build chose for it (unchanged when none)."""
        return replace(fixture, roles=tuple(self.roles)) if self.roles else fixture

    def as_dict(self, scale: float = 1.0, unit: str = "m") -> dict:
        return {"format": "fixverify.build/1", "unit": unit, "up": list(self.up),
                "loading_direction": None if self.loading is None else list(self.loading),
                "loading_tried": [{"direction": list(d), "result": why} for d, why in self.loading_tried],
                "interferences": list(self.interferences),
                "clearance_to_part": {k: v / scale for k, v in self.clearances.items()},
                "catalogue": self.catalogue.source,
                "pieces": [p.as_dict(scale) for p in self.pieces]}


def _count(length: float, spacing: float) -> int:
    """Samples along ``length`` at most ``spacing`` apart, MIN_SAMPLES to MAX_SAMPLES."""
    return min(MAX_SAMPLES, max(MIN_SAMPLES, int(math.ceil(length / spacing)) + 1))


def _axis_frame(axis) -> np.ndarray:
    """(3, 3) columns: two unit vectors across ``axis`` and ``axis`` itself."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = np.cross(a, e)
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(a, u), a])


def _cylinder(name, kind, a, b, radius, carries=None, retract=None) -> Piece:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Piece(name, kind, "cylinder", tuple(map(float, (a + b) / 2)), _axis_frame(b - a),
                 (float(radius), float(radius), float(np.linalg.norm(b - a) / 2)), carries,
                 None if retract is None else tuple(map(float, retract)))


def _box(name, kind, lo, hi, frame: np.ndarray, carries=None) -> Piece:
    """A box spanning ``lo``..``hi`` (3,) in the plate frame's coordinates."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Piece(name, kind, "box", tuple(map(float, frame @ ((lo + hi) / 2))), frame,
                 tuple(map(float, (hi - lo) / 2)), carries)


@dataclass(frozen=True)
class _Pin:
    """One pin to hold: its name, its tip, its axis out of the part, radius, role."""

    name: str
    tip: np.ndarray
    axis: np.ndarray
    radius: float
    clamp: bool
    start: np.ndarray  # where the pin's body leaves the part (a hole's entry, or the tip)
    in_hole: bool = False


def _pins(fixture) -> list[_Pin]:
    loc, clamps = fixture.locators_and_clamps()
    out, done = [], set()
    for k in range(fixture.count):
        hp = fixture.hole_pin(k)
        if hp is None:
            out.append(_Pin(fixture.names[k], fixture.points[k], -fixture.normals[k],
                            float(fixture.pin_radii[k]), k in clamps, fixture.points[k]))
        elif hp.name not in done:
            done.add(hp.name)
            out.append(_Pin(hp.name, hp.tip, -np.asarray(hp.hole.direction), hp.pin_radius, False,
                            np.asarray(hp.hole.entry), in_hole=True))
    return out


def axis_name(v) -> str:
    """A unit axis direction as "+x", "-z", ...; any other direction as its three
    components."""
    k = max(range(3), key=lambda i: abs(v[i]))
    if abs(abs(v[k]) - 1.0) < 1e-9:
        return ("+" if v[k] > 0 else "-") + "xyz"[k]
    return ",".join(f"{x:+.2f}" for x in v)


def plate_frame(up: np.ndarray, axes: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) orthonormal columns: the plate's two in-plane axes and ``up``, a direction
    along one of the part's datum ``axes`` (columns: the part's ``datum_axes``; the
    world's without them): its in-plane axes are the first datum axis other than the one
    along ``up`` and the cross product (any other ``up``, a designer's, makes it square)."""
    up = np.asarray(up, dtype=np.float64)
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=np.float64)
    i = int(np.argmax(np.abs(axes.T @ up)))
    u = axes[:, 0 if i else 1]
    if abs(u @ up) > 1e-12:
        u = (u - (u @ up) * up) / np.linalg.norm(u - (u @ up) * up)
    v = np.cross(up, u)
    return np.column_stack([u, v, up])


def _plate_top(part: Part, pins: list[_Pin], up: np.ndarray, cat: Catalogue,
               low: float | None = None) -> float:
    """Height (along ``up``) of the plate's top: the part's lowest point (``low``, when
    the caller has it) the kit's least height above it, and room for a post of one step
    under every downward pin; on the kit's step."""
    cos_post = math.cos(math.radians(POST_DEG))
    low = float(np.min(part.vertices @ up)) if low is None else low
    down = [(p.start + p.axis * _length(p, cat)) @ up for p in pins if p.axis @ up < -cos_post]
    top = min([low - cat.min_height] + [h - cat.height_step for h in down])
    return math.floor(top / cat.height_step) * cat.height_step


def _length(pin: _Pin, cat: Catalogue) -> float:
    return max(cat.pin_length, 3 * pin.radius)


def _ways(part: Part, pin: _Pin, up, frame, top: float, cat: Catalogue,
          arms: bool = True) -> list[list[Piece]]:
    """The ways to hold one pin, best first: a post under a pin pointing down, a tower
    behind a pin pointing sideways, a tower beside the part with an arm over it (module
    doc; not with ``arms`` False). Each is [the pin, its support pieces]."""
    cos_post = math.cos(math.radians(POST_DEG))
    w = cat.support_width
    r = pin.radius if pin.radius > 0 else POINT_PIN_SHARE * w
    L = _length(pin, cat)
    vertical = float(pin.axis @ up)
    retract = pin.axis * cat.clamp_stroke if pin.clamp else None
    ways = []
    if vertical < -cos_post:  # a post from the plate up to the pin
        end = pin.start + pin.axis * L
        height = math.floor((end @ up - top) / cat.height_step) * cat.height_step
        end = pin.start + pin.axis * (L + (end @ up - top - height) / -vertical)
        foot = end - up * (end @ up - top)
        ways.append([_cylinder(f"pin {pin.name}", "pin", pin.tip, end, r, pin.name, retract),
                     _cylinder(f"post {pin.name}", "post", foot, end, w / 2, pin.name)])
    end = pin.start + pin.axis * L
    stem = _cylinder(f"pin {pin.name}", "pin", pin.tip, end, r, pin.name, retract)
    e = frame.T @ end
    if abs(vertical) <= cos_post:  # a tower behind the pin's end
        out = frame.T @ pin.axis
        out[2] = 0.0
        out /= np.linalg.norm(out)
        c = e + out * (w / 2)
        height = math.ceil((e[2] + w / 2 - top) / cat.height_step) * cat.height_step
        ways.append([stem, _box(f"tower {pin.name}", "tower", [c[0] - w / 2, c[1] - w / 2, top],
                                [c[0] + w / 2, c[1] + w / 2, top + height], frame, pin.name)])
    if vertical > -cos_post and arms:  # a tower beside the part, an arm over it to the pin
        stems = [(stem, e)]
        if vertical > cos_post:  # a pin pointing up: its hanger above whatever rises under it
            verts = part.vertices @ frame
            under = np.all(np.abs(verts[:, :2] - e[:2]) < w / 2 + cat.clearance, axis=1)
            rise = float(verts[under, 2].max()) + 2 * cat.clearance if under.any() else e[2]
            if rise > e[2]:  # lengthen the pin (a swing clamp's longer spindle) to clear it
                longer = L + (rise - e[2]) / vertical
                end = pin.start + pin.axis * longer
                stems.append((_cylinder(f"pin {pin.name}", "pin", pin.tip, end, r, pin.name, retract),
                              frame.T @ end))
        for s, at in stems:
            ways += [[s] + _arm(part, pin, at, frame, top, cat, away) for away in _arm_ways(part, at, frame)]
    return ways


def _arm_ways(part: Part, e: np.ndarray, frame) -> list[np.ndarray]:
    """The plate directions (plate coordinates) an arm to the pin's end ``e`` may come
    from: from the part's centre through ``e`` first, then the plate's four axis
    directions, the one with the least of the part to reach over first."""
    away = frame.T @ (frame @ e - part.center_mass)
    away[2] = 0.0
    n = np.linalg.norm(away)
    first = [away / n] if n > 1e-9 * part.size else []
    verts = part.vertices @ frame
    axes = [s * np.eye(3)[k] for k in (0, 1) for s in (1.0, -1.0)]
    axes.sort(key=lambda a: float(np.max((verts[:, :2] - e[:2]) @ a[:2])))
    return first + [a for a in axes if not first or abs(a @ first[0]) < 1 - 1e-9]


def _arm(part: Part, pin: _Pin, e: np.ndarray, frame, top: float, cat: Catalogue,
         away: np.ndarray) -> list[Piece]:
    """A tower outside the part's footprint, along the plate from the pin's end ``e``
    (plate coordinates) in the plate direction ``away``, and an arm from it to above
    ``e``."""
    w = cat.support_width
    verts = part.vertices @ frame
    reach = max(float(np.max((verts[:, :2] - e[:2]) @ away[:2])) + cat.clearance + w / 2, w)
    col = e[:2] + away[:2] * (reach + w / 2)
    height = math.ceil((max(e[2], float(verts[:, 2].max())) + w + cat.clearance - top)
                       / cat.height_step) * cat.height_step
    tower = _box(f"tower {pin.name}", "tower", [col[0] - w / 2, col[1] - w / 2, top],
                 [col[0] + w / 2, col[1] + w / 2, top + height], frame, pin.name)
    a0, a1 = e[:2] - away[:2] * (w / 2), col[:2]
    side = (w / 2) * (1 - np.abs(away[:2]))
    lo, hi = np.minimum(a0, a1) - side, np.maximum(a0, a1) + side
    arm = _box(f"arm {pin.name}", "arm", [lo[0], lo[1], top + height - w], [hi[0], hi[1], top + height],
               frame, pin.name)
    drop = max(0.0, (top + height - w) - e[2])
    if drop <= 0:
        return [tower, arm]
    hanger = _box(f"hanger {pin.name}", "hanger", [e[0] - w / 2, e[1] - w / 2, e[2]],
                  [e[0] + w / 2, e[1] + w / 2, top + height - w], frame, pin.name)
    return [tower, arm, hanger]


class _Surface:
    """The part as the clearance tests query it: its points (vertices and barycentres),
    igl's AABB tree and winding-number hierarchy of its triangles. Built once per part
    (:func:`_surface_of`): a buildable plan asks about the same part from some ten layouts
    and poses, and the AABB tree alone took 0.22 s of a call on cam_spline.step."""

    def __init__(self, part: Part):
        import igl

        self.points = _part_points(part)
        self.v = np.ascontiguousarray(part.vertices)
        self.f = np.ascontiguousarray(part.faces, dtype=np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.v, self.f)
        self.box = (self.v.min(axis=0), self.v.max(axis=0))
        self._winding = None  # built at first use

    def winding_numbers(self, q: np.ndarray) -> np.ndarray:
        """igl's fast winding numbers at ``q``, from its hierarchy of the part built once:
        the same numbers as ``igl.fast_winding_number``, which builds it again at every
        call (23 ms of a 25 ms call on bearing_block_colour.step's 22,312 triangles)."""
        import igl

        if self._winding is None:
            self._winding = igl.FastWindingNumberBVH()
            self._winding.init(self.v, self.f)
        return self._winding.winding_number(q)

    def box_gap(self, s: np.ndarray) -> np.ndarray:
        """(n,) distance of points ``s`` to the part's bounding box (0 inside it): a lower
        bound of their distance to the part."""
        lo, hi = self.box
        return np.linalg.norm(np.maximum(np.maximum(lo - s, s - hi), 0.0), axis=1)


#: the :class:`_Surface` of the last two parts, by identity (parts are immutable)
_SURFACES = KeptByIdentity(2)


def _surface_of(part: Part) -> _Surface:
    return _SURFACES.get(part, lambda: _Surface(part))


#: points of a piece first asked their distance by :meth:`_Clearance.least` (its nearest to
#: the part's box), the bound for the rest
_LEAST_FIRST = 64


class _Clearance:
    """How near a set of pieces comes to the part (module doc): the part's points and
    exact signed distance (its :class:`_Surface`, built once per part)."""

    def __init__(self, part: Part, pins: list[_Pin], cat: Catalogue):
        self.part, self.cat = part, cat
        self.surface = _surface_of(part)
        self.points = self.surface.points
        self.pins = {p.name: p for p in pins}
        self.spacing = SAMPLE_SPACING * part.size
        self._seen: dict = {}  # id -> (piece, its measure): the piece kept, so its id stays its

    def signed(self, s: np.ndarray) -> np.ndarray:
        """(n,) signed distance of points ``s`` to the part's surface, negative inside:
        the distance from the AABB tree; the side from the closest triangle's normal, and
        from the winding number wherever that says inside or the point is within twice
        the clearance of the surface (beside an edge the closest triangle's side can be
        wrong; the winding number is exact)."""
        surface = self.surface
        d2, tri, closest = surface.tree.squared_distance(surface.v, surface.f, np.ascontiguousarray(s))
        d = np.sqrt(np.asarray(d2))
        outward = -self.part.normals[np.asarray(tri, dtype=np.int64)]
        inside = np.einsum("ij,ij->i", s - np.asarray(closest), outward) < 0
        check = inside | (d < 2 * self.cat.clearance)
        if check.any():
            inside[check] = surface.winding_numbers(np.ascontiguousarray(s[check])) > 0.5
        return np.where(inside, -d, d)

    def of(self, piece: Piece) -> tuple[float, int]:
        """(least signed distance of its samples to the part, part points inside it);
        once a piece (the layout's choice of ways asks first, the interference check
        again)."""
        seen = self._seen.get(id(piece))
        if seen is not None and seen[0] is piece:
            return seen[1]
        self._seen[id(piece)] = (piece, self._measure(piece))
        return self._seen[id(piece)][1]

    def _measure(self, piece: Piece) -> tuple[float, int]:
        s = piece.samples(self.spacing)
        keep = np.ones(len(self.points), bool)
        if piece.kind == "pin":  # it meets its contact: judge its body beyond the part
            pin = self.pins[piece.carries]
            start = self.cat.clearance + 0.05 * pin.radius
            s = s[(s - pin.start) @ pin.axis > start]
            keep = (self.points - pin.start) @ pin.axis > start
        d = self.least(s) if len(s) else np.inf
        return d, int(piece.contains(self.points[keep]).sum())

    def least(self, s: np.ndarray) -> float:
        """The least signed distance of points ``s`` (n >= 1) to the part, exactly, without
        asking it of every point: a point's distance to the part's bounding box is a lower
        bound of its distance to the part, so once some points give a least distance m,
        only those nearer the box than m (all inside the box, when m <= 0) can give less.
        A post's or a tower's samples lie mostly far below or beside the part."""
        gap = self.surface.box_gap(s)
        first = np.argsort(gap, kind="stable")[:_LEAST_FIRST]
        m = float(np.min(self.signed(s[first])))
        rest = np.ones(len(s), bool)
        rest[first] = False
        rest &= gap <= max(m, 0.0)
        return min(m, float(np.min(self.signed(s[rest])))) if rest.any() else m

    def clear(self, pieces) -> bool:
        for p in pieces:
            d, inside = self.of(p)
            if inside or d < self.cat.clearance:
                return False
        return True


def pins_clear(part: Part, tips: np.ndarray, normals: np.ndarray, radii: np.ndarray,
               catalogue: Catalogue | None = None) -> np.ndarray:
    """(n,) bool: the kit's pin at each contact (``tips`` (n, 3) metres, inward
    ``normals``, ``radii`` metres; its length as a build makes it) keeps the kit's
    clearance from the part beyond its contact, as :func:`build_fixture` checks it: the
    planner's test for buildable plans. One signed-distance query for all of them."""
    cat = catalogue or Catalogue.read()
    pins = _contact_pins(tips, normals, radii)
    if not pins:
        return np.zeros(0, bool)
    gauge = _Clearance(part, pins, cat)
    chunks = []
    for p in pins:
        piece = _cylinder(p.name, "pin", p.tip, p.tip + p.axis * _length(p, cat),
                          p.radius if p.radius > 0 else POINT_PIN_SHARE * cat.support_width)
        x = piece.samples(gauge.spacing)
        chunks.append(x[(x - p.start) @ p.axis > cat.clearance + 0.05 * p.radius])
    return _keeps_clearance(gauge, chunks)


def supports_clear(part: Part, tips: np.ndarray, normals: np.ndarray, radii: np.ndarray,
                   up, catalogue: Catalogue | None = None) -> np.ndarray:
    """(n,) bool: each contact's first support in the pose ``up`` (a post under a pin
    pointing down, a tower behind one pointing sideways, :func:`_ways`) keeps the kit's
    clearance from the part, on a plate under the part's lowest point; a pin pointing up
    (held by an arm, whose way is chosen in the build) counts as clear. The planner's test
    of where a buildable plan's locators can stand, sampled at 3 times the build's
    spacing; the build checks the fixture exactly."""
    cat = catalogue or Catalogue.read()
    up = np.asarray(up, dtype=np.float64)
    frame = plate_frame(up, part.datum_axes)
    pins = _contact_pins(tips, normals, radii)
    ok = np.ones(len(pins), bool)
    if not pins:
        return ok
    low = float(np.min(part.vertices @ up))
    gauge = _Clearance(part, pins, cat)
    cos_post = math.cos(math.radians(POST_DEG))
    owners, pieces = [], []
    for i, pin in enumerate(pins):
        if pin.axis @ up > cos_post:
            continue
        top = _plate_top(part, [pin], up, cat, low)
        for piece in _ways(part, pin, up, frame, top, cat, arms=False)[0][1:]:
            owners.append(i)
            pieces.append(piece)
    if not pieces:
        return ok
    keeps = _keeps_clearance(gauge, [p.samples(3 * gauge.spacing) for p in pieces])
    inside = _any_inside(gauge.points, *_piece_arrays(pieces))
    for i, keep, meets in zip(owners, keeps, inside):
        if not keep or meets:
            ok[i] = False
    return ok


def _piece_arrays(pieces) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(centres (m, 3), axes (m, 3, 3), half sizes (m, 3), is a cylinder (m,)) of
    ``pieces``, for :func:`_any_inside`."""
    return (np.array([p.centre for p in pieces], dtype=np.float64),
            np.array([p.axes for p in pieces], dtype=np.float64),
            np.array([p.half for p in pieces], dtype=np.float64),
            np.array([p.shape == "cylinder" for p in pieces]))


@numba.njit(cache=True, nogil=True)
def _any_inside(points, centres, axes, halves, cylinder):  # pragma: no cover - compiled
    """(m,) bool: some of the ``points`` (n, 3) lie inside each piece, as
    :meth:`Piece.contains` says (strictly inside its box, or its cylinder: radius
    ``half[0]``, half length ``half[2]``). Compiled: a buildable plan asks it of some 2,400
    supports against the part's 35,000 points, which a k-d tree's ball around each took
    3.4 s to answer (bracket_boss.step); the ball's test, a point within the half
    diagonal of the centre, screens here too."""
    m, n = centres.shape[0], points.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    for k in range(m):
        c, ax, h = centres[k], axes[k], halves[k]
        reach = h[0] * h[0] + h[1] * h[1] + h[2] * h[2]
        for j in range(n):
            d0 = points[j, 0] - c[0]
            d1 = points[j, 1] - c[1]
            d2 = points[j, 2] - c[2]
            if d0 * d0 + d1 * d1 + d2 * d2 > reach:
                continue
            x = d0 * ax[0, 0] + d1 * ax[1, 0] + d2 * ax[2, 0]
            y = d0 * ax[0, 1] + d1 * ax[1, 1] + d2 * ax[2, 1]
            z = d0 * ax[0, 2] + d1 * ax[1, 2] + d2 * ax[2, 2]
            if cylinder[k]:
                hit = math.hypot(x, y) < h[0] and abs(z) < h[2]
            else:
                hit = abs(x) < h[0] and abs(y) < h[1] and abs(z) < h[2]
            if hit:
                out[k] = True
                break
    return out


def _contact_pins(tips, normals, radii) -> list[_Pin]:
    """The pins a planner asks about: one at each contact, along its outward normal."""
    return [_Pin(str(i), np.asarray(t, float), -np.asarray(nv, float), float(r), False, np.asarray(t, float))
            for i, (t, nv, r) in enumerate(zip(tips, normals, radii))]


def _keeps_clearance(gauge: _Clearance, chunks: list[np.ndarray]) -> np.ndarray:
    """(len(chunks),) bool: every point of the chunk is at least the kit's clearance from
    the part (outside it), from one signed-distance query for them all. Points farther
    than the clearance from the part's bounding box are left out of the query: they are
    farther than that from the part too (the posts under a part: 1.7 million points, 3.3 s
    of the queries, in a buildable plan of cam_spline.step)."""
    clearance = gauge.cat.clearance
    x = np.vstack(chunks) if chunks else np.zeros((0, 3))
    near = gauge.surface.box_gap(x) < clearance
    d = np.full(len(x), np.inf)
    if near.any():
        d[near] = gauge.signed(x[near])
    ends = np.cumsum([len(c) for c in chunks])
    return np.array([not (len(c) and float(np.min(d[e - len(c):e])) < clearance)
                     for c, e in zip(chunks, ends)], dtype=bool)


def _supports(part: Part, pins: list[_Pin], up: np.ndarray, cat: Catalogue, gauge: _Clearance):
    """(pieces, plate top, posts, arms, plate frame) for the pose ``up``: each pin held
    the first way that keeps clear of the part (:func:`_ways`; the last way when none
    does), posts thinned where neighbours crowd them, overlapping towers merged."""
    frame = plate_frame(up, part.datum_axes)
    top = _plate_top(part, pins, up, cat)
    ways = [_ways(part, pin, up, frame, top, cat) for pin in pins]
    chosen: list = [None] * len(pins)
    # pins on posts first, then on towers, then those held over the part by an arm: each
    # takes the first way clear of the part and of the pieces already placed
    def rank(i: int) -> int:
        kinds = {p.kind for p in ways[i][0]}
        return 0 if "post" in kinds else 2 if "arm" in kinds else 1

    for i in sorted(range(len(pins)), key=rank):
        chosen[i] = _first_way(ways[i], [p for w in chosen if w is not None for p in w],
                               frame, cat, gauge)
    pieces = _thin_posts([p for w in chosen for p in w], frame, cat)
    pieces = _merge_towers(pieces, frame, gauge)
    posts = sum(p.kind == "post" for p in pieces)
    arms = sum(p.kind == "arm" for p in pieces)
    return pieces, top, posts, arms, frame


def _first_way(ways: list[list[Piece]], placed: list[Piece], frame, cat: Catalogue,
               gauge: _Clearance) -> list[Piece]:
    """The first of a pin's ``ways`` whose supports keep clear of the part and cross no
    piece ``placed``; else the first of them with its arm raised over what it crosses;
    else the first clear of the part (its overlap is reported); else the last."""
    spacing = SAMPLE_SPACING * gauge.part.size
    clear = []
    for w in ways:
        if gauge.clear(w[1:]):
            if not _crosses(w, placed, spacing, cat.clearance):
                return w
            clear.append(w)
    for w in clear:
        up = _raised(w, placed, frame, cat)
        if up is not w and gauge.clear(up[1:]) and not _crosses(up, placed, spacing, cat.clearance):
            return up
    return clear[0] if clear else ways[-1]


def _raised(way: list[Piece], placed: list[Piece], frame, cat: Catalogue) -> list[Piece]:
    """``way`` with its arm (and its tower's top, its hanger) raised, on the kit's step,
    over the top of every placed piece under the arm's footprint; ``way`` when it has no
    arm or nothing stands under it."""
    arm = next((p for p in way if p.kind == "arm"), None)
    if arm is None:
        return way
    lo, hi = _span(arm, frame)
    tops = [_span(p, frame)[1][2] for p in placed
            if np.all(_span(p, frame)[0][:2] < hi[:2]) and np.all(lo[:2] < _span(p, frame)[1][:2])]
    if not tops or max(tops) + cat.clearance <= lo[2]:
        return way
    by = math.ceil((max(tops) + cat.clearance - lo[2]) / cat.height_step) * cat.height_step
    out = []
    for p in way:
        if p.kind in ("arm", "tower", "hanger"):
            a, b = _span(p, frame)
            b = b + np.array([0.0, 0.0, by])
            a = a + np.array([0.0, 0.0, by]) if p.kind == "arm" else a
            p = _box(p.name, p.kind, a, b, frame, p.carries)
        out.append(p)
    return out


def _crosses(way: list[Piece], placed: list[Piece], spacing: float, grow: float) -> bool:
    """Some piece of ``way`` and one ``placed`` overlap (the samples of either inside the
    other grown by ``grow``; two towers may: they merge). A quick test to choose among the
    ways; the built fixture is checked exactly (:func:`_overlaps`)."""
    for a in way:
        sa = a.samples(spacing)
        for b in placed:
            if a.kind == b.kind == "tower":
                continue
            if b.contains(sa, grow).any() or a.contains(b.samples(spacing), grow).any():
                return True
    return False


def _thin_posts(pieces, frame, cat: Catalogue):
    """Posts no thicker than half the gap to the nearest other post's axis allows (at
    least their pin's radius): two rests beside a hole pin share the plate's room."""
    posts = [p for p in pieces if p.kind == "post"]
    pins = {p.carries: p for p in pieces if p.kind == "pin"}
    out = []
    for p in pieces:
        if p.kind != "post":
            out.append(p)
            continue
        xy = (frame.T @ np.asarray(p.centre))[:2]
        gaps = [np.linalg.norm(xy - (frame.T @ np.asarray(q.centre))[:2]) for q in posts if q is not p]
        r = p.half[0] if not gaps else min(p.half[0], min(gaps) / 2 - cat.clearance)
        r = max(r, pins[p.carries].half[0])
        out.append(replace(p, half=(r, r, p.half[2])))
    return out


def _merge_towers(pieces, frame, gauge: _Clearance):
    """Towers of different pins that overlap become one tower spanning both, where the
    union keeps clear of the part (a kit's wider block carrying two pins)."""
    towers = [p for p in pieces if p.kind == "tower"]
    rest = [p for p in pieces if p.kind != "tower"]
    merged = True
    while merged:
        merged = False
        for i in range(len(towers)):
            for j in range(i + 1, len(towers)):
                a, b = towers[i], towers[j]
                lo_a, hi_a = _span(a, frame)
                lo_b, hi_b = _span(b, frame)
                if np.all(lo_a < hi_b) and np.all(lo_b < hi_a):
                    both = _box(f"{a.name} + {b.name.removeprefix('tower ')}", "tower",
                                np.minimum(lo_a, lo_b), np.maximum(hi_a, hi_b), frame,
                                f"{a.carries}+{b.carries}")
                    if gauge.clear([both]):
                        towers = [t for k, t in enumerate(towers) if k not in (i, j)] + [both]
                        merged = True
                        break
            if merged:
                break
    return rest + towers


def _span(p: Piece, frame) -> tuple[np.ndarray, np.ndarray]:
    c = frame.T @ np.asarray(p.centre)
    return c - np.asarray(p.half), c + np.asarray(p.half)


def _plate(part: Part, pieces, top: float, frame: np.ndarray, cat: Catalogue) -> Piece:
    pts = [part.vertices @ frame] + [p.samples(max(p.half)) @ frame for p in pieces]
    xy = np.vstack(pts)[:, :2]
    lo, hi = xy.min(axis=0) - cat.plate_margin, xy.max(axis=0) + cat.plate_margin
    return _box("base plate", "plate", [lo[0], lo[1], top - cat.plate_thickness], [hi[0], hi[1], top],
                frame)


def _swept_points(part: Part, hole_pins) -> np.ndarray:
    """(n, 3) the part's points the loading sweep moves: its vertices and barycentres, a
    pin's hole's wall put on the hole's own cylinder (the CAD's bore is round: its facets'
    centres, and the vertices remeshing put on their chords, stand inside it)."""
    walls = np.zeros(part.triangle_count, bool)
    for hp in hole_pins:
        walls[list(hp.hole.triangles)] = True
    on_wall = np.zeros(len(part.vertices), bool)
    on_wall[np.unique(part.faces[walls])] = True
    keep = np.ones(part.triangle_count, bool)
    keep[walls] = False
    pts = [part.vertices[~on_wall], part.vertices[part.faces[keep]].mean(axis=1)]
    for hp in hole_pins:
        v = part.vertices[np.unique(part.faces[list(hp.hole.triangles)])]
        e, a = np.asarray(hp.hole.entry), np.asarray(hp.hole.direction)
        rel = v - e
        axial = np.outer(rel @ a, a)
        radial = rel - axial
        pts.append(e + axial + radial * (hp.hole.radius / np.maximum(
            np.linalg.norm(radial, axis=1, keepdims=True), 1e-300)))
    return np.vstack(pts)


def _part_points(part: Part) -> np.ndarray:
    """(n, 3) the part's vertices and the barycentres of its triangles."""
    return np.vstack([part.vertices, part.centroids])


def _interferences(part: Part, pieces, gauge: _Clearance):
    """(clearance per piece to the part, faults, the contacts whose pieces the faults name):
    module doc. The plate stands below the part's lowest point by construction and is
    tested with the part's points only."""
    clear, faults, named = {}, [], []
    unit = part.source.get("units") or "m"
    for piece in pieces:
        if piece.kind == "plate":
            inside = int(piece.contains(gauge.points).sum())
            d = float(np.min(gauge.points @ np.asarray(piece.axes)[:, 2])
                      - (np.asarray(piece.centre) @ np.asarray(piece.axes)[:, 2] + piece.half[2]))
        else:
            d, inside = gauge.of(piece)
        clear[piece.name] = d
        if d < gauge.cat.clearance or inside:
            faults.append(f"{piece.name} comes within {max(d, 0.0) / part.scale:.3g} {unit} of the part"
                          + (f" ({inside} of its points inside it)" if inside else ""))
            named.append(piece)
    more, also = _overlaps(part, pieces)
    culprits = sorted({c for p in named + also if p.carries for c in p.carries.split("+")})
    return clear, faults + more, tuple(culprits)


def _overlaps(part: Part, pieces) -> tuple[list[str], list]:
    """(faults, the pieces they name): pieces of different pins that overlap, and supports
    that do not stand on the plate (MuJoCo's convex distance between the pieces)."""
    import mujoco

    spec = mujoco.MjSpec()
    for p in pieces:
        g = spec.worldbody.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX if p.shape == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = list(p.half) if p.shape == "box" else [p.half[0], p.half[2], 0.0]
        g.pos = list(p.centre)
        ax = np.asarray(p.axes)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, ax.reshape(-1))
        g.quat = q
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    faults, named = [], []
    plate = next(i for i, p in enumerate(pieces) if p.kind == "plate")
    for i, a in enumerate(pieces):
        for j in range(i + 1, len(pieces)):
            b = pieces[j]
            if a.carries is not None and b.carries is not None and (
                    set(a.carries.split("+")) & set(b.carries.split("+"))):
                continue  # a pin and its own support
            if plate in (i, j):
                other = b if i == plate else a
                if other.kind == "pin":
                    dist = mujoco.mj_geomDistance(m, d, i, j, part.size, None)
                    if dist < 0:
                        faults.append(f"{other.name} runs into the base plate")
                        named.append(other)
                continue
            dist = mujoco.mj_geomDistance(m, d, i, j, part.size, None)
            if dist < 0:
                faults.append(f"{a.name} and {b.name} overlap by {-dist / part.scale:.3g} "
                              f"{part.source.get('units') or 'm'}")
                named += [a, b]
    for p in pieces:
        if p.kind in ("post", "tower"):
            h = np.asarray(p.half)
            foot = float(np.min(p.samples(max(h)) @ np.asarray(pieces[plate].axes)[:, 2]))
            top = float(np.asarray(pieces[plate].centre) @ np.asarray(pieces[plate].axes)[:, 2]
                        + pieces[plate].half[2])
            if abs(foot - top) > STAND_RTOL * part.size + 1e-12:
                faults.append(f"{p.name} does not stand on the base plate")
                named.append(p)
    return faults, named


def _loading(part: Part, fixture, pieces, pins: list[_Pin], up: np.ndarray, cat: Catalogue):
    """(loading direction or None, what each direction tried said): module doc."""
    loc, _ = fixture.locators_and_clamps()
    frame = plate_frame(up, part.datum_axes)
    dirs = [up] + [s * frame[:, k] for k in (0, 1) for s in (1, -1)] + [-up]
    away = _away_from(fixture.normals[list(loc)])
    if away is not None and max(abs(away @ d) for d in dirs) < 1 - 1e-9:
        dirs.append(away)  # an oblique way out: e.g. off a 3-2-1's three faces at once
    pts = _swept_points(part, fixture.hole_pins)
    rays = RayCaster(part)
    clamps = {p.name for p in pins if p.clamp}
    # a clamp's pin retracts into its support and an arm over the part swings clear; its
    # tower or post stays where it stands
    moved = [p for p in pieces if not (p.carries in clamps and p.kind in ("arm", "hanger", "pin"))]
    extent = np.ptp(np.vstack([pts] + [p.samples(max(p.half)) for p in pieces]), axis=0)
    travel = float(np.linalg.norm(extent)) + cat.clearance
    tried = []
    by_name = {p.name: p for p in pins}
    for u in dirs:
        blocked = [fixture.names[k] for k in loc if fixture.hole_pin(k) is None
                   and fixture.normals[k] @ u < -1e-6]
        if blocked:
            tried.append((tuple(map(float, u)), f"locators {', '.join(blocked)} stand in the way"))
            continue
        hit = _swept_hits(part, rays, pts, moved, by_name, u, travel, cat)
        tried.append((tuple(map(float, u)), "clear" if hit is None else f"the part meets {hit}"))
        if hit is None:
            return tuple(map(float, u)), tuple(tried)
    return None, tuple(tried)


def _away_from(normals: np.ndarray):
    """The unit direction u with the largest least share ``min n_k . u`` along the
    locators' inward normals (a small LP over the cube of directions), when that share is
    not negative: the part moves off or along every locator. None when every direction
    runs into one."""
    from scipy.optimize import linprog

    n = np.asarray(normals, dtype=np.float64)
    res = linprog(c=[0, 0, 0, -1.0], A_ub=np.hstack([-n, np.ones((len(n), 1))]), b_ub=np.zeros(len(n)),
                  bounds=[(-1, 1)] * 3 + [(None, None)], method="highs")
    if res.status != 0 or res.x[3] < -1e-9 or np.linalg.norm(res.x[:3]) < 1e-9:
        return None
    u = res.x[:3] / np.linalg.norm(res.x[:3])
    return u if np.min(n @ u) >= -1e-9 else None


def _swept_hits(part, rays, pts, pieces, by_name, u, travel, cat) -> str | None:
    """The first piece the part meets when it moves ``travel`` along ``u``, or None."""
    spacing = SAMPLE_SPACING * part.size
    for piece in pieces:
        if piece.kind == "plate" and u @ np.asarray(piece.axes)[:, 2] > 0:
            continue  # lifting off the plate
        keep = np.ones(len(pts), bool)
        s = piece.samples(spacing)
        if piece.kind == "pin":
            pin = by_name[piece.carries]
            start = cat.clearance + 0.05 * pin.radius
            s = s[(s - pin.start) @ pin.axis > start]  # its samples out of the part
            if not pin.in_hole:  # its end at its contact moves off it, or along it
                keep = (pts - pin.start) @ pin.axis > start
            # (a pin in a hole stands clear of its wall, whose vertices are on the bore's
            # circle: they all count, and meet the pin in any move but along its axis)
        if piece.swept(pts[keep], u, travel).any():
            return piece.name
        if len(s):
            d = rays.first_hits(np.ascontiguousarray(s), np.ascontiguousarray(np.broadcast_to(-u, s.shape)))
            if np.any(d < travel):
                return piece.name
    return None


def _roles_for_loading(fixture, u: np.ndarray):
    """Roles that let the part load along ``u`` (a fixture with none given, a plan's):
    the face contacts whose inward normal points against ``u`` become clamps (they
    retract), and the six best-conditioned of the rest locate; None when a pin in a hole
    stands against ``u`` or the rest cannot locate the part."""
    from ..geometry.locating import choose_locators

    against = [k for k in range(fixture.count) if fixture.normals[k] @ u < -1e-6]
    if any(fixture.hole_pin(k) is not None for k in against) or fixture.count - len(against) < 6:
        return None
    try:
        loc = choose_locators(fixture.points, fixture.normals, fixture.reference_point,
                              fixture.part.rho, clamps=against)
    except ValueError:
        return None
    g = np.linalg.svd(np.hstack([fixture.normals[list(loc)],
                                 np.cross(fixture.points[list(loc)] - fixture.reference_point,
                                          fixture.normals[list(loc)]) / fixture.part.rho]),
                      compute_uv=False)
    if g[-1] < 1e-9 * g[0]:
        return None  # the rest leave a motion free: they do not locate
    return tuple("locator" if k in loc else "clamp" for k in range(fixture.count))


def build_fixture(fixture, catalogue: Catalogue | None = None) -> Build:
    """The hardware of ``fixture`` (a :class:`~fixverify.planning.fixture.Fixture`: a
    designer's, or a plan's through ``fixture_from_plan``): module doc. A fixture without
    roles (a plan's) gets the roles that let it load along the pose's up, where some do:
    the contacts that push against that direction become the clamps. A fixture with its
    plate's up (a buildable plan's, a designer's ``up``) is built in that pose only (its
    roles, or those that let it load along that up)."""
    cat = catalogue or Catalogue.read()
    part = fixture.part
    if part.size < cat.support_width:
        unit = part.source.get("units") or "m"
        raise OptionError(
            f"{part.source.get('path') or 'the part'}: the part is {part.size / part.scale:.3g} {unit} "
            f"across, smaller than the kit's supports ({cat.support_width / part.scale:.3g} {unit} "
            "wide): check the part's unit (--units), or give a kit of its size (--catalogue)")
    if fixture.up is not None:  # a 3-2-1 (a designer's up) stands as it was laid out
        up = np.asarray(fixture.up, dtype=np.float64)
        roles = fixture.roles if any(fixture.roles) else _roles_for_loading(fixture, up)
        if roles is not None:
            built = _build(replace(fixture, roles=tuple(roles)), cat, first_up=up, only=True)
            return built if any(fixture.roles) else replace(built, roles=tuple(roles))
    if not any(fixture.roles):
        for up in part.datum_directions:
            roles = _roles_for_loading(fixture, up)
            if roles is None:
                continue
            built = _build(replace(fixture, roles=roles), cat, first_up=up)
            if built.ok:
                return replace(built, roles=roles)
    return _build(fixture, cat)


def _build(fixture, cat: Catalogue, first_up=None, only: bool = False) -> Build:
    """:func:`build_fixture` with the fixture's roles as they are; ``first_up`` tried first
    (``only``: alone)."""
    part = fixture.part
    pins = _pins(fixture)
    gauge = _Clearance(part, pins, cat)
    best = None
    ups = part.datum_directions  # (the world's axes for a part on the CAD's planes), +z first
    if first_up is not None:
        ups = [first_up] + ([] if only else [u for u in ups if not np.allclose(u, first_up)])
    for up in ups:
        pieces, top, posts, arms, frame = _supports(part, pins, up, cat, gauge)
        pieces = [_plate(part, pieces, top, frame, cat)] + pieces
        clear, faults, culprits = _interferences(part, pieces, gauge)
        score = (len(faults), -posts, arms)
        if best is None or score < best[0]:
            best = (score, up, pieces, clear, faults, culprits)
        if not faults and (first_up is not None or (
                arms == 0 and posts == sum(p.axis @ up < 0 for p in pins))):
            break  # nothing better to find (or the pose the roles were chosen for)
    _, up, pieces, clear, faults, culprits = best
    loading, tried = _loading(part, fixture, pieces, pins, up, cat)
    return Build(tuple(map(float, up)), tuple(pieces), loading, tried, clear, tuple(faults), cat,
                 culprits=culprits)
