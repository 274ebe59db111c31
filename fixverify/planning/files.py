"""The plan file, ``fixverify.plan/1``: what ``fixverify plan -o`` writes and the verifier reads.

Field names are fixed (the verifier and the CI gate read them). Same input and seed give
the same file except ``search.seconds``. Files are written to a temporary name and renamed,
so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from ..atomic import write_atomic
from ..errors import PlanFileError
from ..geometry.mesh import UNITS, Part, load_part
from ..tolerances import ON_TRIANGLE_RTOL, UNIT_NORMAL_TOL
from .fixture import plan_hole_pins
from .search import Contact, Plan, SearchStats, StopReason

__all__ = [
    "FORMAT", "part_for_plan", "plan_from_dict", "plan_hole_pins", "plan_to_dict", "read_plan",
    "write_json_atomic",
    "write_plan",
]

FORMAT = "fixverify.plan/1"


def _r(x: float) -> float:
    """Floats as written: full precision (repr round-trips), no -0.0."""
    x = float(x)
    return 0.0 if x == 0.0 else x


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    s = plan.search
    return {
        "format": FORMAT,
        "mesh": {
            "path": plan.mesh.get("path"),
            "sha256": plan.mesh.get("sha256"),
            "triangles": plan.mesh.get("triangles"),
            "units": plan.mesh.get("units"),
            "scale": plan.mesh.get("scale"),
            "preprocess": list(plan.mesh.get("preprocess", [])),
            "remesh": plan.mesh.get("remesh", "auto"),
            "free_motion_ratio": plan.mesh.get("free_motion_ratio"),
            "body": plan.mesh.get("body"),
        },
        "lam": _r(plan.lam),
        "lam_option": plan.lam_option,
        "rho": _r(plan.rho),
        "reference_point": [_r(v) for v in plan.reference_point],
        "quality": _r(plan.quality),
        "quality_capped": _r(plan.quality_capped),
        "form_closure": bool(plan.form_closure),
        "contacts": [_contact_dict(c) for c in plan.contacts],
        "search": {
            "mode": s.mode,
            "seed": s.seed,
            "visits": s.visits,
            "changes": s.changes,
            "visits_to_90pct": s.visits_to_90pct,
            "quality_at_10pct": None if s.quality_at_10pct is None else _r(s.quality_at_10pct),
            "seconds": round(s.seconds, 4),
            "stop": s.stop.name.lower(),
            "stop_message": s.stop.message,
            "complete": s.complete,
            "accept": s.accept,
            "sequence": s.sequence,
            "sampling": s.sampling,
            "refine_passes": s.refine_passes,
            "refine_changes": s.refine_changes,
            "quality_after_sweep": None
            if s.quality_after_sweep is None
            else _r(s.quality_after_sweep),
            "kicks": s.kicks,
            "kicks_kept": s.kicks_kept,
            "stalled": s.stalled,
            "joint_steps": s.joint_steps,
            "slide_steps": s.slide_steps,
            "slid": s.slid,
            "quality_before_slide": None
            if s.quality_before_slide is None
            else _r(s.quality_before_slide),
            "slide_held": list(s.slide_held),
        },
        "pins": {k: (_r(v) if isinstance(v, float) else v) for k, v in plan.pins.items()},
        "objective": {k: (_r(v) if isinstance(v, float) else v) for k, v in plan.objective.items()},
        "trace": {
            "note": "step function: quality holds from each listed visit until the next",
            "visit": [int(v) for v in plan.trace_visit],
            "quality": [_r(q) for q in plan.trace_quality],
        },
    }


def _contact_dict(c: Contact) -> dict[str, Any]:
    d = {"triangle": int(c.triangle), "point": [_r(v) for v in c.point],
         "normal": [_r(v) for v in c.normal]}
    if c.face is not None:
        d["face"] = int(c.face)
        d["surface"] = c.surface
    if c.hole is not None:
        d["hole"] = c.hole
    return d


def _need(d: dict, key: str, kind, where: str):
    if not isinstance(d, dict) or key not in d:
        raise PlanFileError(f"{where}: missing field '{key}'; regenerate it with fixverify plan")
    v = d[key]
    if kind is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise PlanFileError(f"{where}: field '{key}' must be a finite number, got {v!r}")
        return float(v)
    if kind is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise PlanFileError(f"{where}: field '{key}' must be an integer, got {v!r}")
        return v
    if not isinstance(v, kind):
        raise PlanFileError(f"{where}: field '{key}' has the wrong type ({type(v).__name__})")
    return v


def _vec3(v, what: str, where: str) -> tuple[float, float, float]:
    if (
        not isinstance(v, list)
        or len(v) != 3
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        or not all(math.isfinite(x) for x in v)
    ):
        raise PlanFileError(f"{where}: {what} must be a list of 3 finite numbers, got {v!r}")
    return tuple(float(x) for x in v)


def plan_from_dict(d: dict, where: str = "plan") -> Plan:
    """Rebuild a Plan from its JSON form, checking every field the verifier uses."""
    if not isinstance(d, dict):
        raise PlanFileError(f"{where}: not a JSON object; give a file written by fixverify plan")
    fmt = d.get("format")
    if fmt != FORMAT:
        raise PlanFileError(
            f"{where}: format is {fmt!r}, this fixverify reads {FORMAT!r}; "
            "re-plan with this version"
        )
    mesh = _need(d, "mesh", dict, where)
    lam = _need(d, "lam", float, where)
    if lam <= 0:
        raise PlanFileError(f"{where}: lam must be positive, got {lam}")
    rho = _need(d, "rho", float, where)
    ref = _vec3(_need(d, "reference_point", list, where), "reference_point", where)
    q = _need(d, "quality", float, where)
    qc = _need(d, "quality_capped", float, where)
    fc = _need(d, "form_closure", bool, where)
    raw = _need(d, "contacts", list, where)
    if len(raw) < 7:
        raise PlanFileError(f"{where}: needs at least 7 contacts, found {len(raw)}")
    contacts = tuple(_contact_from_dict(c, f"{where}: contact {i}") for i, c in enumerate(raw))
    stats = _stats_from_dict(_need(d, "search", dict, where), where)
    tv, tq = _trace_from_dict(d.get("trace"), where)
    return Plan(
        mesh=mesh,
        lam=lam,
        lam_option=str(d.get("lam_option", "number")),
        rho=rho,
        reference_point=ref,
        quality=q,
        quality_capped=qc,
        form_closure=fc,
        contacts=contacts,
        search=stats,
        trace_visit=tv,
        trace_quality=tq,
        pins=dict(d["pins"]) if isinstance(d.get("pins"), dict) else {},
        objective=dict(d["objective"]) if isinstance(d.get("objective"), dict)
        else {"objective": "quality"},
    )


def _contact_from_dict(c: dict, w: str) -> Contact:
    tri = _need(c, "triangle", int, w)
    p = _vec3(_need(c, "point", list, w), "point", w)
    nv = _vec3(_need(c, "normal", list, w), "normal", w)
    norm = float(np.linalg.norm(nv))
    if abs(norm - 1.0) > UNIT_NORMAL_TOL:
        raise PlanFileError(f"{w}: normal must be a unit vector, has length {norm:.6g}")
    face = c.get("face")
    if face is not None and (isinstance(face, bool) or not isinstance(face, int)):
        raise PlanFileError(f"{w}: field 'face' must be an integer, got {face!r}")
    surface = c.get("surface")
    if surface is not None and not isinstance(surface, str):
        raise PlanFileError(f"{w}: field 'surface' must be a string, got {surface!r}")
    hole = c.get("hole")
    if hole is not None and not isinstance(hole, str):
        raise PlanFileError(f"{w}: field 'hole' must be a pin's name, got {hole!r}")
    return Contact(tri, p, nv, face, surface, hole)


def _stats_from_dict(s: dict, where: str) -> SearchStats:
    stop_name = s.get("stop", "all_visited")
    try:
        stop = StopReason[str(stop_name).upper()]
    except KeyError:
        raise PlanFileError(f"{where}: search.stop {stop_name!r} is not a known reason") from None
    return SearchStats(
        mode=str(s.get("mode", "?")),
        seed=int(s.get("seed", 0)),
        visits=int(s.get("visits", 0)),
        changes=int(s.get("changes", 0)),
        visits_to_90pct=s.get("visits_to_90pct"),
        quality_at_10pct=s.get("quality_at_10pct"),
        seconds=float(s.get("seconds", 0.0)),
        stop=stop,
        accept=str(s.get("accept", "equal")),
        sequence=str(s.get("sequence", "surface")),
        sampling=str(s.get("sampling", "literal")),  # files before the choice used literal
        refine_passes=int(s.get("refine_passes", 0)),
        refine_changes=int(s.get("refine_changes", 0)),
        quality_after_sweep=s.get("quality_after_sweep"),
        kicks=int(s.get("kicks", 0)),
        kicks_kept=int(s.get("kicks_kept", 0)),
        stalled=bool(s.get("stalled", False)),
        joint_steps=int(s.get("joint_steps", 0)),
        slide_steps=int(s.get("slide_steps", 0)),
        slid=int(s.get("slid", 0)),
        quality_before_slide=s.get("quality_before_slide"),
        slide_held=tuple(int(k) for k in s.get("slide_held", ())),
    )


def _trace_from_dict(tr, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(visits (m,) int64, Q (m,) float) of the trace; empty when the file has none."""
    tr = tr if isinstance(tr, dict) else {}
    try:
        tv = np.asarray(tr.get("visit", []), dtype=np.int64)
        tq = np.asarray(tr.get("quality", []), dtype=np.float64)
    except (TypeError, ValueError):
        raise PlanFileError(f"{where}: trace must hold lists of numbers") from None
    if tv.shape != tq.shape or tv.ndim != 1:
        raise PlanFileError(f"{where}: trace.visit and trace.quality differ in length")
    return tv, tq


def part_for_plan(plan: Plan, part: Part | None = None) -> Part:
    """The plan's mesh, checked against the plan (same file, triangles, contacts)."""
    mesh = plan.mesh
    if part is None:
        path = mesh.get("path")
        if not path:
            raise PlanFileError("the plan names no mesh path; pass the part explicitly")
        units = mesh.get("units")
        part = load_part(path, units=units if units in UNITS else None,
                         remesh=mesh.get("remesh") or "auto", body=mesh.get("body"))
        if mesh.get("sha256") and part.source.get("sha256") != mesh["sha256"]:
            raise PlanFileError(
                f"{path}: the mesh file changed since it was planned (sha256 differs); re-plan it"
            )
    n = part.triangle_count
    if mesh.get("triangles") not in (None, n):
        raise PlanFileError(
            f"plan says {mesh.get('triangles')} triangles, the mesh has {n}; re-plan it"
        )
    from .pins import _point_triangle_distance

    tol = ON_TRIANGLE_RTOL * part.size
    for i, c in enumerate(plan.contacts):
        if not 0 <= c.triangle < n:
            raise PlanFileError(
                f"contact {i}: triangle {c.triangle} is not in the mesh (0..{n - 1}); re-plan it"
            )
        if c.hole is not None:  # on its hole's cylinder, not its facet: checked with the hole
            continue
        a, b, cc = part.vertices[part.faces[c.triangle]]
        if _point_triangle_distance(np.array(c.point, dtype=np.float64), a, b, cc) > tol:
            raise PlanFileError(
                f"contact {i}: point does not lie on triangle {c.triangle}; the plan "
                "does not belong to this mesh; re-plan it"
            )
    _check_hole_pins(plan, part)
    return part


def _check_hole_pins(plan: Plan, part: Part) -> None:
    """Each pin in a hole names a pin of the plan, and stands in a hole of the part."""
    rows = (plan.pins or {}).get("hole_pins") or []
    names = {r.get("name") for r in rows if isinstance(r, dict)}
    for i, c in enumerate(plan.contacts):
        if c.hole is not None and c.hole not in names:
            raise PlanFileError(f"contact {i}: its pin {c.hole!r} is not in pins.hole_pins; re-plan it")
    if not rows:
        return
    try:
        pins = plan_hole_pins(plan, part)
    except (KeyError, TypeError, ValueError):
        raise PlanFileError("pins.hole_pins: a pin is malformed; re-plan it") from None
    from ..geometry.holes import distinct_pins

    for p in distinct_pins(pins):
        if not p.hole.triangles:
            e = ", ".join(f"{x:.6g}" for x in p.hole.entry)
            raise PlanFileError(f"pin {p.name!r}: the part has no hole of radius {p.hole.radius:.6g} m "
                                f"with its axis through ({e}) m; the plan does not belong to this "
                                "mesh; re-plan it")


def read_plan(path: str | os.PathLike) -> Plan:
    """Read and check a plan file (or the plan in what ``fixverify run -o`` writes, a plan
    and its report); PlanFileError with a one-line reason on any defect."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            d = json.load(fh)
    except FileNotFoundError:
        raise PlanFileError(f"{path}: no such file; write one with fixverify plan -o") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path}: cannot read it ({exc.__class__.__name__})") from None
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            f"{path}: not valid JSON (line {exc.lineno}: {exc.msg}); the file is truncated "
            "or not a plan; regenerate it with fixverify plan"
        ) from None
    if isinstance(d, dict) and "format" not in d and isinstance(d.get("plan"), dict) and "report" in d:
        d = d["plan"]  # what fixverify run -o writes: the plan and its report
    plan = plan_from_dict(d, where=path)
    mesh_path = plan.mesh.get("path")
    if isinstance(mesh_path, str) and mesh_path and not os.path.isabs(mesh_path):
        beside = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), mesh_path))
        if os.path.exists(beside):
            plan.mesh["path"] = beside
    return plan


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Write JSON to ``path`` through a temporary file and a rename."""
    write_atomic(path, json.dumps(obj, indent=1, allow_nan=False) + "\n")


def write_plan(plan: Plan, path: str | os.PathLike) -> None:
    """Write the plan file; the mesh path is stored relative to the plan file's folder, so
    the pair can move together (read_plan resolves it back).

    Examples
    --------
    >>> import os, tempfile
    >>> import fixverify
    >>> p = fixverify.plan(fixverify.bundled("bracket.stl"), kicks=2)
    >>> path = os.path.join(tempfile.mkdtemp(), "plan.json")
    >>> fixverify.write_plan(p, path)
    >>> fixverify.read_plan(path).contacts == p.contacts
    True
    """
    d = plan_to_dict(plan)
    mesh_path = d["mesh"].get("path")
    if mesh_path and os.path.exists(mesh_path):
        folder = os.path.dirname(os.path.abspath(os.fspath(path)))
        d["mesh"]["path"] = os.path.relpath(os.path.abspath(mesh_path), folder)
    write_json_atomic(path, d)
