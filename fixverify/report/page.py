"""The self-contained HTML report: the verdict and every check line, an interactive 3-D view
of the part and its pins, the pictures, the contacts, trials and settings.

The 3-D view is three.js (MIT, its licence beside it in ``assets/``) with its orbit
controls and GLB loader, bundled into ``assets/viewer.min.js`` from ``viewer/entry.js``
(``cd viewer && npm install && npm run build``; the built file is committed, so neither
the page nor a user's machine needs npm or a network). The page embeds that script and
the scene as a GLB (base64): nothing it shows is fetched. The scene's nodes are named
``part`` and ``c1``..``ck``, the names of the contact table, the pictures, a fixture file
written from the plan and the JSON report.

Weight (``scripts/page_weight.py``, docs/report.md): the script is 0.59 MB on every page,
the GLB about 18 bytes a triangle before base64 (4/3 of that after).
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
from dataclasses import dataclass
from functools import cached_property, lru_cache
from importlib import resources

import numpy as np

from ..atomic import write_atomic
from ..geometry.decompose import pieces_said
from ..geometry.mesh import Part
from .pictures import (
    _CLAMP_RGBA,
    _HOLE_RGBA,
    _LOCATOR_RGBA,
    _PART_RGBA,
    _pin_geometry,
    _roles,
    drawn_pins,
    fixture_names,
    part_of,
    plot_trace,
    render_plan,
)

__all__ = ["SETTING_UNITS", "FixtureView", "contact_roles", "gate_html", "page_html",
           "scene_glb", "write_html"]

#: The report's settings as the page shows them: (label, unit); unlisted keys are shown
#: under their own name, without a unit.
SETTING_UNITS = {
    "size": ("part size L (bounding-box diagonal)", "m"), "mass": ("part mass m", "kg"),
    "force": ("force budget F", "N"), "density": ("density", "kg/m^3"),
    "time_scale": ("time unit T", "s"), "timestep": ("MuJoCo timestep", "s"),
    "integrator": ("integrator", ""), "solref": ("contact solref (time constant, damping)", "s, -"),
    "solimp": ("contact solimp", "-, -, m"), "fixture_radius": ("fixture tip radius", "m"),
    "margin": ("contact margin", "m"), "plunger_kp": ("plunger stiffness", "N/m"),
    "plunger_mass": ("plunger mass", "kg"), "stiffening": ("stiffening of contacts", "x"),
    "gravity": ("gravity", ""), "ramp_T": ("push ramp", "T"), "hold_T": ("push hold", "T"),
    "threshold_hold_T": ("threshold hold", "T"), "lam": ("lam (torque weight)", "1/m"),
    "simulate_always": ("trials whatever the analytic checks say", ""),
}
#: The 3-D view shows the contact forces of at most this many trials of each mode.
VIEW_TRIALS = 5


@dataclass(frozen=True)
class FixtureView:
    """A designer's fixture (:class:`fixverify.planning.fixture.Fixture`) as the page and
    the pictures read a plan: its own names and roles, its Q, no search."""

    fixture: object

    @cached_property
    def contacts(self) -> tuple:
        from ..planning.search import Contact

        f = self.fixture
        return tuple(Contact(int(t), tuple(map(float, p)), tuple(map(float, n)))
                     for t, p, n in zip(f.triangles, f.points, f.normals))

    def __getattr__(self, name):  # points, normals, pin_radii, names, lam, reference_point...
        if name == "fixture":  # not set yet (a copy being made)
            raise AttributeError(name)
        return getattr(self.fixture, name)

    @property
    def quality(self) -> float:
        return self.fixture.wrench_quality.quality

    @property
    def quality_capped(self) -> float:
        return self.fixture.wrench_quality.quality_capped

    @property
    def form_closure(self) -> bool:
        return self.fixture.wrench_quality.form_closure

    @property
    def rho(self) -> float:
        return self.fixture.part.rho

    @property
    def mesh(self) -> dict:
        return dict(self.fixture.mesh, triangles=self.fixture.part.triangle_count)

    search = None


def _hex(rgba) -> str:
    return "#" + "".join(f"{int(round(255 * c)):02x}" for c in rgba[:3])


def contact_roles(plan, rd: dict) -> list[str]:
    """Each contact's role as the page names it: the fixture file's role where it gives
    one, else the accuracy check's choice ("locator (chosen)", "clamp (chosen)"), else the
    pictures' choice by conditioning."""
    names = rd["contacts"]["names"] or fixture_names(plan)
    roles = list(rd["contacts"].get("roles") or [None] * len(names))
    acc = next((c.get("accuracy") for c in rd["checks"] if c["name"] == "accuracy"), None) or {}
    for kind, label in (("locators", "locator"), ("clamps", "clamp")):  # chosen by conditioning
        for n in acc.get(kind, ()):
            if n in names and roles[names.index(n)] is None:
                roles[names.index(n)] = f"{label} (chosen)"
    loc, _ = _roles(plan)
    return [r or ("locator" if k in loc else "clamp") for k, r in enumerate(roles)]


def _colour(role: str) -> tuple:
    return _CLAMP_RGBA if role.startswith("clamp") else _LOCATOR_RGBA


def node_name(name: str) -> str:
    """``name`` as three.js keeps a glTF node's name (PropertyBinding.sanitizeNodeName:
    white space becomes _, and . : / [ ] go), so that the page finds the node it named."""
    return re.sub(r"[\[\]\.:/]", "", re.sub(r"\s", "_", name))


def scene_glb(part: Part, plan, names: list[str], roles: list[str]) -> bytes:
    """The part and its pins as one GLB (metres, the part's centre of mass at the origin):
    node ``part`` and one cylinder node per contact, named ``names[k]``, from the contact
    out along its outward normal, in its role's colour (a pin in a hole: its stretch of
    the pin along the hole's axis, :func:`fixverify.report.pictures.drawn_pins`)."""
    import trimesh

    c = part.center_mass
    scene = trimesh.Scene()
    body = trimesh.Trimesh(part.vertices - c, part.faces, process=False)
    body.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(baseColorFactor=_PART_RGBA))
    scene.add_geometry(body, node_name="part", geom_name="part")
    _, radii, _ = _pin_geometry(part, plan)
    starts, ends, _ = drawn_pins(part, plan)
    holes = getattr(plan, "hole_of", ()) or ()
    for k, (a, b) in enumerate(zip(starts - c, ends - c)):
        pin = trimesh.creation.cylinder(radius=float(radii[k]), segment=np.stack([a, b]),
                                        sections=24)
        colour = _HOLE_RGBA if holes and holes[k] is not None else _colour(roles[k])
        pin.visual = trimesh.visual.TextureVisuals(
            material=trimesh.visual.material.PBRMaterial(baseColorFactor=colour))
        scene.add_geometry(pin, node_name=node_name(names[k]), geom_name=node_name(names[k]))
    return scene.export(file_type="glb", include_normals=False)


def _trial_forces(report, k: int) -> list[dict]:
    """The trials the 3-D view can show: label and the force on each of the k contacts."""
    out = []
    if report is None:
        return out
    for mode in ("rigid", "capped"):
        c = next((c for c in report.checks if c.name == mode), None)
        if c is None or c.status == "skip":
            continue
        for i, t in enumerate(c.trials[:VIEW_TRIALS]):
            if len(t.fixture_forces) == k:
                out.append({"label": f"{mode} trial {i + 1} ({'held' if t.held else 'moved'}, "
                                     f"{t.magnitude:.3g} F)",
                            "forces": list(t.fixture_forces)})
    return out


@lru_cache(maxsize=1)
def _viewer_script() -> str:
    return resources.files(__package__).joinpath("assets/viewer.min.js").read_text("utf-8")


def _viewer(part: Part, plan, report, names: list[str], roles: list[str]) -> str:
    """The 3-D view's HTML: a container, the bundled script, the GLB and its metadata."""
    c = part.center_mass
    _, radii, length = _pin_geometry(part, plan)
    holes = getattr(plan, "hole_of", ()) or ()
    _, ends, labels = drawn_pins(part, plan)
    contacts = []
    for k, (n, r, p, nn, rad) in enumerate(zip(names, roles, plan.points, plan.normals, plan.pin_radii)):
        row = {"name": n, "role": r, "point": (p - c).tolist(), "normal": nn.tolist(),
               "radius": float(rad), "colour": _hex(_colour(r)), "node": node_name(n)}
        if holes and holes[k] is not None:
            row.update(colour=_hex(_HOLE_RGBA), end=(ends[k] - c).tolist(), label=labels[k] or "")
        contacts.append(row)
    meta = {
        "size": float(part.size), "unit": "m", "pin_length": float(length),
        "colours": {"locator": _hex(_LOCATOR_RGBA), "clamp": _hex(_CLAMP_RGBA),
                    "hole": _hex(_HOLE_RGBA)},
        "contacts": contacts,
        "trials": _trial_forces(report, len(names)),
    }
    glb = base64.b64encode(scene_glb(part, plan, names, roles)).decode("ascii")
    data = json.dumps(meta).replace("</", "<\\/")
    return (f'<div id="fv-view"></div>\n<script>{_viewer_script()}</script>\n'
            f'<script>FV.start(document.getElementById("fv-view"), "{glb}", {data});</script>')


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_cell(x) for x in v)
    return html.escape(str(v))


def _html_tables(plan, rd: dict, names: list[str], roles: list[str]) -> dict:
    """The page's tables (HTML rows): contacts by their names and roles, every check with
    its status, the trials, the controls, the settings with their units."""
    radii = plan.pin_radii
    contacts = "".join(
        f"<tr><td>{html.escape(n)}</td><td>{html.escape(r)}</td><td>{c.triangle}</td>"
        f"<td>{' '.join(f'{v:+.4f}' for v in c.point)}</td>"
        f"<td>{' '.join(f'{v + 0.0:+.3f}' for v in c.normal)}</td><td>{rad:.4g}</td></tr>"
        for n, r, c, rad in zip(names, roles, plan.contacts, radii))
    mark = {"pass": "pass", "fail": "FAIL", "skip": "skip"}
    checks = "".join(
        f'<tr class="{c["status"]}"><td>{html.escape(c["name"])}</td><td>{mark[c["status"]]}</td>'
        f"<td>{html.escape(c['line'])}</td></tr>" for c in rd["checks"])
    modes = ""
    for m in ("rigid", "capped"):
        if rd[m]:
            x = rd[m]
            modes += (f"<tr><td>{m}</td><td>{x['held']}/{x['trials']}</td>"
                      f"<td>{x['max_translation_fraction']:.2g} L</td><td>{x['max_rotation']:.2g} rad</td>"
                      f"<td>{x['drift_bound_fraction']:.2g} L</td><td>{x['max_fixture_force']:.3g} N</td></tr>")
    ctrl = "".join(f"<tr><td>{html.escape(c['kind'])}</td><td>{'moved' if not c['held'] else 'HELD'}</td>"
                   f"<td>{c['max_translation']:.3g} m</td></tr>" for c in rd["controls"] + rd["threshold"])
    settings = "".join(
        f"<tr><td>{html.escape(SETTING_UNITS.get(k, (k, ''))[0])}</td><td>{_cell(v)}</td>"
        f"<td>{html.escape(SETTING_UNITS.get(k, (k, ''))[1])}</td></tr>"
        for k, v in rd["settings"].items() if k != "coacd")
    coacd = rd["settings"].get("coacd") or {}
    said = html.escape(pieces_said(coacd)) if coacd.get("pieces") is not None else _cell(None)
    settings += f"<tr><td>convex pieces</td><td>{said}</td><td></td></tr>"
    return {"contacts": contacts, "checks": checks, "modes": modes, "controls": ctrl,
            "settings": settings}


def _relative(target, page_path: str) -> str:
    """``target`` relative to the page's folder (the page is kept and moved with its part)."""
    if not target:
        return "(in memory)"
    try:
        return os.path.relpath(os.path.abspath(str(target)), os.path.dirname(os.path.abspath(page_path)))
    except ValueError:  # another drive
        return os.path.basename(str(target))


_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}
tr.fail td{background:#ffebe9}tr.skip td{color:#888}
img{max-width:100%}.v{font-size:150%;font-weight:bold}.pass{color:#1a7f37}.FAIL,.INCONCLUSIVE{color:#cf222e}
.fv-bar button{margin:0 3px 0 0;border:2px solid #888;background:#fff;border-radius:3px;cursor:pointer}
#fv-view canvas{border:1px solid #ccc}"""


def page_html(path: str, plan, report=None, part: Part | None = None, view: bool = True) -> str:
    """The page :func:`write_html` writes, as text (``path`` is where it will live: paths on
    it are relative to it). Without a ``report`` the page shows the plan alone."""
    part = part_of(plan, part)
    verdict = report.verdict.name if report is not None else None
    picture, backend = render_plan(plan, part=part, verdict=verdict)
    rd = report.as_dict() if report is not None else _plan_only(plan)
    e = html.escape
    names = list(rd["contacts"]["names"] or fixture_names(plan))
    roles = contact_roles(plan, rd)
    t = _html_tables(plan, rd, names, roles)

    def img(data):
        return f'<img alt="" src="data:image/png;base64,{base64.b64encode(data).decode()}">'

    name = _relative(plan.mesh.get("path"), path)
    q_sim = rd.get("quality_sim")
    if report is None:
        head = '<p class="v">planned, not verified (fixverify verify PLAN proves it in MuJoCo)</p>'
        sim_q = ""
    else:
        head = (f'<p class="v {"pass" if report.passed else rd["verdict"]}">{e(rd["verdict"])}: '
                f'{e(rd["reason_message"])}</p>')
        sim_q = f", Q from MuJoCo's contacts = {'none' if q_sim is None else format(q_sim, '.6g')}"
    if plan.search is None:  # a designer's fixture
        src = plan.fixture.source
        search_line = f"the fixture file {e(_relative(src, path) if src else '(in memory)')}."
        search = ""
    else:
        s = plan.search
        search_line = f"search {e(s.mode)}, seed {s.seed}, {s.visits} visits, {s.changes} changes."
        search = f"<h2>Search</h2>{img(plot_trace(plan))}"
    view_html = (f"<h2>3-D view</h2><p>Drag to orbit, wheel to zoom, right-drag to pan; a "
                 f"button frames its pin; hover a pin for its name.</p>"
                 f"{_viewer(part, plan, report, names, roles)}") if view else ""
    checks = (f"<h2>Checks</h2><table><tr><th>check</th><th>status</th><th>what it found</th></tr>"
              f"{t['checks']}</table>" + "".join(f"<p>note: {e(n)}</p>" for n in rd["notes"])
              ) if report is not None else ""
    trials = (f"<h2>Trials</h2><table><tr><th>mode</th><th>held</th><th>max drift</th><th>max rotation</th>"
              f"<th>bound</th><th>max fixture force</th></tr>{t['modes']}</table>"
              f"<table><tr><th>control / threshold</th><th>outcome</th><th>max translation</th></tr>"
              f"{t['controls']}</table>") if report is not None else ""
    settings = (f"<h2>Settings</h2><table><tr><th>setting</th><th>value</th><th>unit</th></tr>"
                f"{t['settings']}</table><p>MuJoCo {e(rd['mujoco_version'])}</p>"
                ) if report is not None else ""
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>fixverify: {e(os.path.basename(name))}</title>
<style>{_STYLE}</style></head><body>
<h1>fixverify: {e(name)}</h1>
{head}
<p>Q = {plan.quality:.6g}, Q_capped = {plan.quality_capped:.6g}{sim_q};
lam = {plan.lam:.6g} ({e(plan.lam_option)}); {plan.mesh.get('triangles')} triangles;
{search_line}</p>
{checks}
{view_html}
<h2>Fixtures</h2>{img(picture)}<p>rendered with {e(backend)}</p>
<table><tr><th>name</th><th>role</th><th>triangle</th><th>point (m)</th><th>inward normal</th><th>pin radius (m)</th></tr>{t['contacts']}</table>
{trials}
{search}
{settings}
</body></html>
"""


def _plan_only(plan) -> dict:
    """The parts of a report's dict the page reads, for a plan that was not verified."""
    return {"contacts": {"names": fixture_names(plan), "roles": None}, "checks": [],
            "notes": [], "rigid": None, "capped": None, "controls": [], "threshold": [],
            "settings": {}}


def write_html(path: str, plan, report=None, part: Part | None = None, view: bool = True) -> None:
    """One self-contained page: the verdict and its reason, every check line and note,
    the 3-D view (``view``), the contacts by name, the trials, the pictures and the settings
    with their units (no network; the part's path relative to the page). Without a
    ``report``, the plan alone."""
    write_atomic(path, page_html(path, plan, report, part, view).encode("utf-8"))


def gate_html(path: str, results, pages: dict[str, str], title: str) -> str:
    """One page for a gate run (``fixverify check --html``): a row per part with its
    baseline, today's Q, the delta and tolerance, the verdict and message, and a link to
    the part's own page (``pages``: part name -> path of its page)."""
    e = html.escape
    rows = []
    for r in results:
        state = "ERROR" if r.error else ("ok" if r.ok else "FAIL")
        q = "-" if r.quality is None else f"{r.quality:.6g}"
        dq = "-" if r.delta is None else f"{r.delta:+.3g}"
        link = pages.get(r.part.name)
        name = (f'<a href="{e(_relative(link, path))}">{e(r.part.name)}</a>' if link
                else e(r.part.name))
        rows.append(f'<tr class="{"ok" if r.ok else "fail"}"><td>{name}</td>'
                    f"<td>{e(_relative(r.part.mesh, path))}</td><td>{r.part.quality:.6g}</td>"
                    f"<td>{q}</td><td>{dq}</td><td>{r.part.tolerance:g}</td>"
                    f"<td>{e(r.verdict or 'not verified')}</td><td>{state}</td>"
                    f"<td>{e(r.message)}</td><td>{r.seconds:.1f}</td></tr>")
    bad = sum(not r.ok for r in results)
    errors = sum(r.error for r in results)
    verdict = ("every part passed" if not bad else
               f"{bad} of {len(results)} parts failed" + (f" ({errors} errored)" if errors else ""))
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>fixverify check: {e(title)}</title>
<style>{_STYLE}</style></head><body>
<h1>fixverify check: {e(title)}</h1>
<p class="v {'pass' if not bad else 'FAIL'}">{e(verdict)}</p>
<table><tr><th>part</th><th>mesh</th><th>baseline Q</th><th>Q now</th><th>delta</th><th>tolerance</th>
<th>verify</th><th>gate</th><th>message</th><th>seconds</th></tr>
{''.join(rows)}</table>
<p>A part fails the gate when its Q falls below baseline Q minus its tolerance, or when its
verification does not PASS. Each part's name links to its own report.</p>
</body></html>
"""
