"""Holes in a part: bores a locating pin can go into (issue 22's first step).

A hole is a concave cylindrical wall that runs all the way round its axis: the part's
outward normals point at the axis (material outside the cylinder, air inside), and its
triangles cover the whole circle. A boss, a shaft or a fillet is convex or covers an arc
only, and is not a hole.

Where the walls come from:

* **STEP**: the CAD faces. Every cylindrical face carries its axis and radius; faces that
  share an axis and a radius are one hole (OpenCASCADE splits a bore at its seam, and a
  cross hole splits it again). Axis and radius are the CAD's, exact.
* **Meshes**: the surface is cut into smooth regions (neighbouring triangles whose normals
  differ by less than SMOOTH_DEG), and a cylinder is fitted to each: its axis is the
  direction the region's normals are all perpendicular to (the least eigenvector of their
  area-weighted scatter), its centre and radius a least-squares circle through the
  vertices projected across the axis (Kasa's algebraic fit). A region is a cylinder when
  every normal is within CYLINDER_NORMAL_DEG of perpendicular to the axis and the radial
  residual is within CYLINDER_RESIDUAL of the radius.

Depth is the wall's extent along the axis. An end is *open* when rays along the axis from
the hole's middle, on the axis and at OPEN_RAY_SHARE of the radius from it all round
(OPEN_RAYS of them), leave the part's surface alone for the half depth plus one radius: a
pin as wide as the hole gets out there. A drill point's cone or a flat floor closes it,
and so does a counterbore's step: the axis ray runs on down the smaller bore, but the
step stands in the way of a pin of the counterbore's size (link_tilted's 7 mm counterbore
was taken for a through hole, and its pin entered from the step, through the material).
A hole is *through* when both ends are open and *blind* when one is. Both closed is a
cavity, not a hole, and is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .mesh import Part, RayCaster, smooth_components

__all__ = ["PIN_CONTACTS", "Hole", "HolePin", "distinct_pins", "find_holes", "hole_at",
           "hole_pin", "seated", "wall_margins"]

#: Neighbouring triangles whose normals differ by less than this belong to one smooth
#: region of a mesh (a CAD export facets a bore at 10-30 degrees a facet; the rim between
#: a bore and its face, 90 degrees, or a 45-degree chamfer, separates them).
SMOOTH_DEG = 35.0
#: A region is a cylinder when every normal is this close to perpendicular to its axis.
CYLINDER_NORMAL_DEG = 5.0
#: ... and its vertices lie within this share of the radius from the fitted circle (a bore
#: faceted at 30 degrees has its facets' midpoints 3.4 % inside its vertices' circle).
CYLINDER_RESIDUAL = 0.02
#: A wall is a whole bore when the largest angular gap between its vertices about the
#: axis is below this (a bore faceted at 30 degrees leaves 30-degree gaps).
MAX_GAP_DEG = 60.0
#: An end is open when these rays clear it (module doc): the axis and OPEN_RAYS round it
#: at OPEN_RAY_SHARE of the radius (inside a 30-degree faceting's chords, at 0.966 of it).
OPEN_RAYS = 8
OPEN_RAY_SHARE = 0.9
#: Smallest region (triangles) a mesh hole is fitted to.
MIN_TRIANGLES = 6
#: Coaxial CAD faces: axes parallel within this (radians), lines and radii within this
#: share of the radius.
COAXIAL_RTOL = 1e-3
#: Wall contacts of a pin in a hole (module doc of :class:`HolePin`): a round pin holds the
#: two directions across the axis, four contacts 90 degrees apart (two opposing pairs); a
#: diamond pin's relieved lands hold one, an opposing pair.
PIN_CONTACTS = {"round": 4, "diamond": 2}
#: Default pin radius in a hole, as a share of the hole's: a sliding fit (a 10 mm bore
#: takes a 9.99 mm pin; an H7/g6 fit leaves 5 to 29 um on that diameter).
HOLE_FIT = 0.999
#: Default length a pin engages its hole, in hole diameters (at most the hole's depth).
ENGAGE_DIAMETERS = 1.0
#: A pin's wall contact must stand this many degrees inside the arcs the hole's wall covers
#: (:func:`wall_margins`): a keyed bore's keyway leaves a gap of 35 deg in a 10 mm bore, and
#: a contact at its very edge would rest on the keyway's corner.
WALL_MARGIN_DEG = 2.0
#: Where one does not, a round pin's contacts are turned about the axis in steps of this
#: many degrees to where they stand farthest inside the wall (:func:`seated`).
WALL_TURN_DEG = 5.0
#: ... and in a blind hole at most this share of its depth: a pin stops short of the floor
#: (or a counterbore's step), or it bottoms out there and the part cannot be loaded onto
#: it (link_tilted's 4 mm deep counterbores took pins 4 mm long, whose tips sat on the step).
BLIND_ENGAGE = 0.9


@dataclass(frozen=True)
class Hole:
    """A bore in the part: lengths in metres, in the part's frame.

    ``entry`` is the axis point where a pin goes in (for a through hole, the end a
    positive ``direction`` enters from), ``direction`` the unit axis from the entry into
    the part, ``triangles`` the wall's triangles, ``faces`` its CAD faces (STEP) and
    ``source`` "cad" or "fit" (with the fit's radial residual over the radius).
    """

    entry: tuple[float, float, float]
    direction: tuple[float, float, float]
    radius: float
    depth: float
    through: bool
    triangles: tuple[int, ...]
    faces: tuple[int, ...] = ()
    source: str = "fit"
    residual: float = 0.0

    def as_dict(self, scale: float = 1.0) -> dict:
        """In the part's own unit (``scale`` metres per unit)."""
        return {"entry": [x / scale + 0.0 for x in self.entry], "direction": list(self.direction),
                "radius": self.radius / scale, "diameter": 2 * self.radius / scale,
                "depth": self.depth / scale, "kind": "through" if self.through else "blind",
                "triangles": len(self.triangles), "cad_faces": list(self.faces),
                "source": self.source, "residual": self.residual}


def find_holes(part: Part) -> list[Hole]:
    """Every hole of ``part`` (module doc), largest radius first, then by position."""
    if part.face_ids is not None and part.cad_faces is not None:
        walls = _cad_walls(part)
    else:
        walls = _fitted_walls(part)
    rays = RayCaster(part)
    holes = [h for h in (_classify(part, rays, *w) for w in walls) if h is not None]
    return sorted(holes, key=lambda h: (-round(h.radius / part.size, 9), h.entry))


# --------------------------------------------------------------------------------------
# Candidate walls: (triangles, axis point, unit axis, radius, faces, source, residual)
# --------------------------------------------------------------------------------------


def _cad_walls(part: Part) -> list:
    groups: list[list] = []  # [point, axis, radius, [face indices]]
    for d in part.cad_faces:
        if d.get("type") != "cylinder":
            continue
        c, a, r = np.array(d["origin"], float), np.array(d["axis"], float), float(d["radius"])
        a /= np.linalg.norm(a)
        for g in groups:
            off = (c - g[0]) - ((c - g[0]) @ g[1]) * g[1]
            if (abs(abs(a @ g[1]) - 1.0) < COAXIAL_RTOL and abs(r - g[2]) < COAXIAL_RTOL * r
                    and np.linalg.norm(off) < COAXIAL_RTOL * r):
                g[3].append(int(d["index"]))
                break
        else:
            groups.append([c, a, r, [int(d["index"])]])
    out = []
    for c, a, r, faces in groups:
        tri = np.flatnonzero(np.isin(part.face_ids, faces))
        if len(tri):
            out.append((tri, c, a, r, tuple(faces), "cad", 0.0))
    return out


def _smooth_regions(part: Part) -> list[np.ndarray]:
    """Triangles grouped by connected smooth neighbourhoods (normals within SMOOTH_DEG):
    the edge-connected components once every sharp edge's neighbour is cut (made the
    triangle itself)."""
    n, labels = smooth_components(part, SMOOTH_DEG)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n + 1))
    return [order[bounds[k]:bounds[k + 1]] for k in range(n)
            if bounds[k + 1] - bounds[k] >= MIN_TRIANGLES]


def _fitted_walls(part: Part) -> list:
    out = []
    for tri in _smooth_regions(part):
        fit = _fit_cylinder(part, tri)
        if fit is not None:
            c, a, r, residual = fit
            out.append((tri, c, a, r, (), "fit", residual))
    return out


def _tessellation_vertices(part: Part, tri: np.ndarray) -> np.ndarray:
    """The region's vertices that the input itself had: a CAD export puts those on the
    bore, while remeshing adds chord midpoints inside it (which would shrink the fitted
    radius by up to 1 - cos(pi / facets)). All of them when too few are the input's."""
    return part.vertices[tessellation_vertex_ids(part, tri)]


def tessellation_vertex_ids(part: Part, tri: np.ndarray) -> np.ndarray:
    """The indices of :func:`_tessellation_vertices`' vertices."""
    ids = np.unique(part.faces[tri])
    if part.original_vertices is None or len(part.original_vertices) == len(part.vertices):
        return ids
    own = np.ascontiguousarray(part.original_vertices)
    view = np.dtype((np.void, own.dtype.itemsize * 3))
    pts = np.ascontiguousarray(part.vertices[ids])
    mine = np.isin(pts.view(view).ravel(), own.view(view).ravel())
    return ids[mine] if mine.sum() >= 6 else ids


def _fit_cylinder(part: Part, tri: np.ndarray):
    """(point on axis, unit axis, radius, residual / radius) of the region, or None."""
    n, w = part.normals[tri], part.areas[tri]
    scatter = (n * w[:, None]).T @ n
    _, vecs = np.linalg.eigh(scatter)
    a = vecs[:, 0]
    if np.max(np.abs(n @ a)) > np.sin(np.radians(CYLINDER_NORMAL_DEG)):
        return None  # a plane, a cone, a sphere: not every normal is across one axis
    pts = _tessellation_vertices(part, tri)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    x, y = pts @ u, pts @ v
    # Kasa: x^2 + y^2 = 2 cx x + 2 cy y + k, in least squares
    m = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (cx, cy, k), *_ = np.linalg.lstsq(m, x * x + y * y, rcond=None)
    r2 = k + cx * cx + cy * cy
    if r2 <= 0:
        return None
    r = float(np.sqrt(r2))
    residual = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2))) / r
    if residual > CYLINDER_RESIDUAL or r > part.size:
        return None
    return cx * u + cy * v, a, r, residual


# --------------------------------------------------------------------------------------
# Is a candidate wall a hole, and which kind
# --------------------------------------------------------------------------------------


def _classify(part: Part, rays: RayCaster, tri, c, a, r, faces, source,
              residual) -> Hole | None:
    pts = part.vertices[np.unique(part.faces[tri])]
    t = (pts - c) @ a
    radial = (pts - c) - np.outer(t, a)
    # concave: at the wall's centroids the outward normal points at the axis (the part's
    # normals are inward, into the material: away from the axis)
    cen = part.centroids[tri]
    tc = (cen - c) @ a
    away = (cen - c) - np.outer(tc, a)
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-300)
    if np.average(np.einsum("ij,ij->i", part.normals[tri], away), weights=part.areas[tri]) < 0.9:
        return None  # a boss, a shaft, a convex fillet
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    ang = np.sort(np.arctan2(radial @ np.cross(a, u), radial @ u))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
    if gaps.max() > np.radians(MAX_GAP_DEG):
        return None  # an arc: a fillet or a slot's end, not a whole bore
    t0, t1 = float(t.min()), float(t.max())
    depth = t1 - t0
    mid = c + a * (0.5 * (t0 + t1))
    reach = 0.5 * depth + r
    turn = np.linspace(0.0, 2 * np.pi, OPEN_RAYS, endpoint=False)[:, None]
    round_axis = np.cos(turn) * u + np.sin(turn) * np.cross(a, u)
    starts = np.vstack([mid, mid + OPEN_RAY_SHARE * r * round_axis])
    open_plus = bool(np.all(rays.first_hits(starts, np.broadcast_to(a, starts.shape)) > reach))
    open_minus = bool(np.all(rays.first_hits(starts, np.broadcast_to(-a, starts.shape)) > reach))
    if not (open_plus or open_minus):
        return None  # closed at both ends: a cavity
    # a canonical axis sign (largest component positive) so that a through hole's entry
    # does not depend on the CAD's face orientation
    sign = 1.0 if a[np.argmax(np.abs(a))] > 0 else -1.0
    if open_plus and open_minus:
        d = a * sign
    else:
        d = -a if open_plus else a  # from the open end into the part
    entry = mid - d * (0.5 * depth)
    entry = np.where(np.abs(entry) < 1e-12 * part.size, 0.0, entry)  # no -0.0, no 5e-15
    return Hole(tuple(float(x) + 0.0 for x in entry), tuple(float(x) + 0.0 for x in d), float(r),
                float(depth), bool(open_plus and open_minus), tuple(int(k) for k in tri),
                tuple(faces), source, float(residual))


# --------------------------------------------------------------------------------------
# Pins in holes: the locator model
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HolePin:
    """A locating pin in a hole, and its model as frictionless contacts.

    A cylindrical pin of radius ``pin_radius`` goes into ``hole`` along its axis, ``engaged``
    deep from the entry. Pressed against the wall it touches it on a line along the axis,
    with the wall's radial normal. The model puts that touch at one point, the middle of the
    engaged length (a locating pin has a short land, so that it does not also hold the
    axis's tilt, which the rests on the face hold): a **round** pin has four wall contacts
    90 degrees apart, ``across`` and its quarter turns, so it holds both directions across
    the axis both ways; a **diamond** pin (relieved, two narrow lands) has the opposing pair
    along ``across`` only. The contacts lie on the hole's own cylinder (the CAD's radius, or
    the fit's), pushing the part radially outward: four points resist a push across the
    axis at 45 degrees to them with two contacts at 1/sqrt(2) each, a conservative
    discretisation of the pin's ring (its Q is at most 1/sqrt(2) below the continuous ring's
    in that direction, and exact along the contacts). The pin's clearance in the hole
    (``hole.radius - pin_radius``) is a locating error, not a motion the model lets free.

    Lengths in metres, in the part's frame; ``across`` a unit vector across the axis.
    """

    name: str
    kind: str  # "round" or "diamond"
    hole: Hole
    pin_radius: float
    engaged: float
    across: tuple[float, float, float]

    @property
    def tip(self) -> np.ndarray:
        """(3,) the pin's end on the axis, ``engaged`` into the hole."""
        return np.asarray(self.hole.entry) + np.asarray(self.hole.direction) * self.engaged

    @property
    def ring(self) -> np.ndarray:
        """(3,) the axis point of the contacts: the middle of the engaged length."""
        return np.asarray(self.hole.entry) + np.asarray(self.hole.direction) * (0.5 * self.engaged)

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """(points (k, 3), inward normals (k, 3)): the wall contacts, k = PIN_CONTACTS."""
        a = np.asarray(self.hole.direction, dtype=np.float64)
        u = np.asarray(self.across, dtype=np.float64)
        v = np.cross(a, u)
        dirs = [u, v, -u, -v] if self.kind == "round" else [u, -u]
        normals = np.array(dirs)
        return self.ring + self.hole.radius * normals, normals

    def as_dict(self, scale: float = 1.0) -> dict:
        """In the part's own unit (``scale`` metres per unit)."""
        return {"name": self.name, "pin": self.kind, "entry": [x / scale + 0.0 for x in self.hole.entry],
                "direction": list(self.hole.direction), "hole_radius": self.hole.radius / scale,
                "depth": self.hole.depth / scale, "through": self.hole.through,
                "pin_radius": self.pin_radius / scale, "engaged": self.engaged / scale,
                "across": list(self.across)}

    @classmethod
    def from_dict(cls, d: dict, holes: list[Hole] | None = None) -> HolePin:
        """The pin of :meth:`as_dict` (metres); its hole's wall from ``holes`` (the part's,
        :func:`find_holes`) when one has its axis through the entry, else without one.
        KeyError, TypeError or ValueError on a malformed record."""
        entry = tuple(float(x) for x in d["entry"])
        found = hole_at(holes, entry) if holes else None
        if found is not None and abs(found.radius - float(d["hole_radius"])) <= COAXIAL_RTOL * found.radius:
            tri, faces, source, residual = found.triangles, found.faces, found.source, found.residual
        else:
            tri, faces, source, residual = (), (), "plan", 0.0
        hole = Hole(entry, tuple(float(x) for x in d["direction"]), float(d["hole_radius"]),
                    float(d["depth"]), bool(d["through"]), tri, faces, source, residual)
        if d["pin"] not in PIN_CONTACTS or len(d["across"]) != 3:
            raise ValueError(f"not a pin in a hole: {d!r}")
        return cls(str(d["name"]), d["pin"], hole, float(d["pin_radius"]), float(d["engaged"]),
                   tuple(float(x) for x in d["across"]))


def wall_margins(part: Part, pin: HolePin) -> np.ndarray:
    """(k,) how far (radians about the axis) each wall contact of ``pin`` stands inside the
    arcs the hole's wall covers at the pin's ring (the angular spans of its triangles that
    reach that depth, merged): negative where the contact falls in a gap (a keyway or a
    slot cut into the bore), +inf where the wall is whole or not known."""
    tri = np.asarray(pin.hole.triangles, dtype=np.int64)
    points, _ = pin.contacts()
    if not len(tri):
        return np.full(len(points), np.inf)
    a = np.asarray(pin.hole.direction, dtype=np.float64)
    u = np.asarray(pin.across, dtype=np.float64)
    v = np.cross(a, u)
    corners = part.vertices[part.faces[tri]] - pin.ring  # (t, 3, 3)
    depth = corners @ a
    reach = 1e-6 * pin.hole.radius
    at = (depth.min(axis=1) <= reach) & (depth.max(axis=1) >= -reach)  # the ring's depth
    ang = np.arctan2(corners[at] @ v, corners[at] @ u)  # (t, 3)
    lo = ang.min(axis=1)
    hi = ang.max(axis=1)
    wraps = hi - lo > math.pi  # straddles -pi: unwrap to (lo, hi + 2 pi)
    lo[wraps], hi[wraps] = ang[wraps].max(axis=1) - 2 * math.pi, ang[wraps].min(axis=1)
    arcs = _merged(np.concatenate([lo, lo + 2 * math.pi]), np.concatenate([hi, hi + 2 * math.pi]))
    if any(end - start >= 2 * math.pi for start, end in arcs):
        return np.full(len(points), np.inf)
    theta = np.arctan2((points - pin.ring) @ v, (points - pin.ring) @ u) % (2 * math.pi)
    out = np.full(len(points), -np.inf)
    for k, t in enumerate(theta):
        for start, end in arcs:
            for c in (t, t + 2 * math.pi):
                if start <= c <= end:
                    out[k] = max(out[k], min(c - start, end - c))
        if out[k] == -np.inf:  # in a gap: how far from its nearer edge, negative
            out[k] = -min(abs(c - e) for arc in arcs for e in arc for c in (t, t + 2 * math.pi))
    return out


def _merged(lo: np.ndarray, hi: np.ndarray) -> list[tuple[float, float]]:
    """The union of the intervals [lo, hi] (touching within 1e-9 rad), as sorted arcs."""
    order = np.argsort(lo, kind="stable")
    arcs: list[list[float]] = []
    for start, end in zip(lo[order], hi[order]):
        if arcs and start <= arcs[-1][1] + 1e-9:
            arcs[-1][1] = max(arcs[-1][1], float(end))
        else:
            arcs.append([float(start), float(end)])
    return [(start, end) for start, end in arcs]


def seated(part: Part, pin: HolePin) -> HolePin:
    """``pin`` with its contacts on the hole's wall: where a contact falls within
    WALL_MARGIN_DEG of a gap in the wall (a keyed bore's keyway), a round pin's ``across``
    turned about the axis by the multiple of WALL_TURN_DEG (below a quarter turn) that
    stands its four contacts farthest inside the wall; the pin as it is when they stand
    there already, when it is a diamond pin (its lands locate across the line to the round
    pin), or when no turn does (its build check then names the contact,
    :func:`fixverify.planning.pins.hole_pin_fault`)."""
    need = math.radians(WALL_MARGIN_DEG)
    if pin.kind != "round" or wall_margins(part, pin).min() >= need:
        return pin
    a = np.asarray(pin.hole.direction, dtype=np.float64)
    u = np.asarray(pin.across, dtype=np.float64)
    v = np.cross(a, u)
    best, best_margin = pin, need
    for k in range(1, int(round(90.0 / WALL_TURN_DEG))):
        t = math.radians(k * WALL_TURN_DEG)
        turned = replace(pin, across=tuple(float(x) + 0.0 for x in math.cos(t) * u + math.sin(t) * v))
        margin = float(wall_margins(part, turned).min())
        if margin > best_margin:
            best, best_margin = turned, margin
    return best


def distinct_pins(hole_of) -> list[HolePin]:
    """The distinct pins of a per-contact list (each contact's pin in a hole, or None for a
    face contact), in order of their first contact."""
    return list({id(h): h for h in hole_of or () if h is not None}.values())


def hole_at(holes: list[Hole], point) -> Hole | None:
    """The hole whose axis passes within its radius of ``point`` (3,) and whose length,
    one radius beyond either end, holds it; the nearest axis of those, or None."""
    p = np.asarray(point, dtype=np.float64)
    best, best_d = None, np.inf
    for h in holes:
        e, a = np.asarray(h.entry), np.asarray(h.direction)
        t = float((p - e) @ a)
        d = float(np.linalg.norm((p - e) - t * a))
        if d < h.radius and -h.radius <= t <= h.depth + h.radius and d < best_d:
            best, best_d = h, d
    return best


def default_across(direction, toward=None) -> np.ndarray:
    """(3,) unit across the axis ``direction``: across the line ``toward`` (3,) when given
    (a diamond pin locates across the line to the round pin), else the world axis most
    across the hole's axis, made perpendicular."""
    a = np.asarray(direction, dtype=np.float64)
    if toward is not None:
        c = np.cross(a, np.asarray(toward, dtype=np.float64))
        if np.linalg.norm(c) > 1e-9 * max(np.linalg.norm(toward), 1e-300):
            return c / np.linalg.norm(c)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = e - (e @ a) * a
    return u / np.linalg.norm(u)


def hole_pin(hole: Hole, kind: str, name: str = "pin", pin_radius: float | None = None,
             engaged: float | None = None, across=None) -> HolePin:
    """A :class:`HolePin` with the defaults filled in: the pin HOLE_FIT of the hole's
    radius, engaged ENGAGE_DIAMETERS hole diameters (at most the hole's depth, BLIND_ENGAGE
    of it in a blind hole), ``across`` from :func:`default_across` (or the given
    direction, made perpendicular to the axis).
    ValueError when the pin does not fit or the direction lies along the axis."""
    if kind not in PIN_CONTACTS:
        raise ValueError(f"pin = {kind!r}; give one of {', '.join(PIN_CONTACTS)}")
    r = HOLE_FIT * hole.radius if pin_radius is None else float(pin_radius)
    if not 0 < r <= hole.radius:
        raise ValueError(f"the pin's radius {r:.6g} m does not fit the hole's {hole.radius:.6g} m")
    most = hole.depth if hole.through else BLIND_ENGAGE * hole.depth
    depth = min(ENGAGE_DIAMETERS * 2 * hole.radius, most) if engaged is None else float(engaged)
    if not 0 < depth <= hole.depth * (1 + 1e-9):
        raise ValueError(f"engaged {depth:.6g} m: give a length in (0, {hole.depth:.6g}] m, the "
                         "hole's depth")
    a = np.asarray(hole.direction, dtype=np.float64)
    if across is None:
        u = default_across(a)
    else:
        u = np.asarray(across, dtype=np.float64)
        u = u - (u @ a) * a
        if np.linalg.norm(u) < 1e-6 * max(np.linalg.norm(across), 1e-300):
            raise ValueError("across lies along the hole's axis; give a direction across it")
        u = u / np.linalg.norm(u)
    return HolePin(name, kind, hole, r, depth, tuple(float(x) + 0.0 for x in u))
