"""The CI quality gate: ``fixverify check BASELINE`` re-plans parts and compares Q.

Baseline file (TOML)::

    # paths are relative to this file
    [defaults]
    tolerance = 0.002        # allowed drop of Q below the baseline (absolute)
    verify = false           # run `verify` too, and require PASS

    [[part]]
    name = "cube"
    mesh = "cube.stl"
    quality = 0.147031
    tolerance = 0.001        # optional, overrides the default
    verify = true            # optional
    [part.plan]              # optional: any option of fixverify.plan
    mode = "refined"
    catalogue = "kit.toml"   # the kit a buildable plan is made for (relative to this file)
    lam = "auto"
    seed = 0
    max_visits = 5000

A part fails when its Q falls below ``quality - tolerance`` or when a required verify does
not PASS. ``--update`` rewrites every ``quality`` with today's value (atomically).
"""

from __future__ import annotations

import json
import os
import re
import sys
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..atomic import write_atomic
from ..errors import BaselineError

__all__ = ["BaselinePart", "CheckResult", "check_part", "read_baseline", "run_check",
           "write_junit"]

PLAN_KEYS = {"mode": str, "lam": (str, float, int), "seed": int, "target_q": (float, int),
             "patience": int, "max_visits": int, "time_budget": (float, int), "accept": str,
             "sequence": str, "sampling": str, "units": str, "remesh": str, "kicks": int, "slide": bool, "body": int,
             "pin_radius": (float, int), "allow": list, "forbid": list, "objective": str,
             "max_displacement": (float, int), "contacts": int, "layout": str,
             "buildable_from": str, "catalogue": str}


@dataclass(frozen=True)
class BaselinePart:
    name: str
    mesh: str  # absolute path
    quality: float
    tolerance: float
    verify: bool
    plan: dict
    #: where this part's HTML report will be written (``check --html``): the check makes
    #: the page's text and returns it; the caller writes it
    page: str | None = None


@dataclass(frozen=True)
class CheckResult:
    part: BaselinePart
    quality: float | None
    verdict: str | None  # verify verdict, when asked
    ok: bool
    message: str
    seconds: float
    error: bool = False  # the check itself raised: a JUnit error, exit code 2
    page: str | None = None  # the part's HTML report, when its baseline entry asked for it

    @property
    def delta(self) -> float | None:
        return None if self.quality is None else self.quality - self.part.quality


_REQUIRED = object()


def _typed(d: dict, key: str, kinds, where: str, default=_REQUIRED):
    """``d[key]`` checked against ``kinds`` (TOML booleans are not numbers here)."""
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    if key not in d:
        if default is _REQUIRED:
            raise BaselineError(f"{where}: missing '{key}'")
        return default
    v = d[key]
    if (isinstance(v, bool) and bool not in kinds) or not isinstance(v, kinds):
        name = " or ".join(k.__name__ for k in kinds)
        raise BaselineError(f"{where}: '{key}' must be {name}, got {v!r}")
    return v


def read_baseline(path: str) -> list[BaselinePart]:
    """Parse and check a baseline; BaselineError with a one-line reason on any defect."""
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise BaselineError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise BaselineError(f"{path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BaselineError(f"{path}: cannot read it ({exc.__class__.__name__})") from None
    base = os.path.dirname(os.path.abspath(path))
    defaults = doc.get("defaults", {})
    if not isinstance(defaults, dict):
        raise BaselineError(f"{path}: [defaults] must be a table")
    d_tol = _typed(defaults, "tolerance", (float, int), f"{path}: [defaults]", 0.002)
    d_ver = _typed(defaults, "verify", bool, f"{path}: [defaults]", False)
    parts = doc.get("part")
    if not isinstance(parts, list) or not parts:
        raise BaselineError(f"{path}: needs at least one [[part]] table")
    out = []
    names = set()
    for i, p in enumerate(parts):
        where = f"{path}: part {i + 1}"
        if not isinstance(p, dict):
            raise BaselineError(f"{where}: must be a table")
        name = _typed(p, "name", str, where)
        if name in names:
            raise BaselineError(f"{where}: duplicate name {name!r}")
        names.add(name)
        mesh = _typed(p, "mesh", str, where)
        q = float(_typed(p, "quality", (float, int), where))
        tol = float(_typed(p, "tolerance", (float, int), where, d_tol))
        if tol < 0:
            raise BaselineError(f"{where}: 'tolerance' must be >= 0, got {tol}")
        ver = _typed(p, "verify", bool, where, d_ver)
        opts = p.get("plan", {})
        if not isinstance(opts, dict):
            raise BaselineError(f"{where}: [part.plan] must be a table")
        for k in opts:
            if k not in PLAN_KEYS:
                raise BaselineError(f"{where}: unknown plan option {k!r}; valid: {', '.join(PLAN_KEYS)}")
            _typed(opts, k, PLAN_KEYS[k], f"{where}: [part.plan]")
        opts = dict(opts)
        if "catalogue" in opts:
            opts["catalogue"] = os.path.join(base, opts["catalogue"])
            if not os.path.isfile(opts["catalogue"]):
                raise BaselineError(f"{where}: [part.plan] catalogue {opts['catalogue']}: no "
                                    "such file; give a fixverify.catalogue/1 TOML's path, "
                                    "relative to the baseline")
        out.append(BaselinePart(name, os.path.join(base, mesh), q, tol, ver, opts))
    return out


def errored(bp: BaselinePart, message: str, seconds: float = 0.0) -> CheckResult:
    """The result of a part whose check raised (or whose worker died)."""
    return CheckResult(bp, None, None, False, "error: " + " ".join(message.split()), seconds,
                       error=True)


def check_part(bp: BaselinePart) -> CheckResult:
    """Plan (and verify where asked) one part; any exception becomes that part's error, so
    one bad part never stops the gate (one task on a cluster)."""
    import warnings

    t = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a worker's warnings would interleave
            return _check_one(bp)
    except Exception as exc:  # noqa: BLE001 - reported as the part's error
        return errored(bp, f"{exc.__class__.__name__}: {exc}", time.perf_counter() - t)


def _check_one(bp: BaselinePart) -> CheckResult:
    from ..errors import FixverifyError
    from ..planning.search import plan

    t = time.perf_counter()
    check = None
    if bp.verify:  # planned as fixverify run plans: clear of the collision model's objections
        from ..sim.verify import scene_check

        check = scene_check()
    try:
        p = plan(bp.mesh, layout_check=check, **bp.plan)
    except FixverifyError as exc:
        return CheckResult(bp, None, None, False, f"cannot plan: {exc}", time.perf_counter() - t)
    verdict = r = None
    ok = p.quality >= bp.quality - bp.tolerance
    msg = "ok" if ok else f"Q {p.quality:.6g} < baseline {bp.quality:.6g} - {bp.tolerance:g}"
    if bp.verify:
        from ..sim.verify import verify

        r = verify(p)
        verdict = r.verdict.name
        if not r.passed:
            ok = False
            msg = (msg + "; " if msg != "ok" else "") + f"verify {verdict}: {r.reason.message}"
    page = None
    if bp.page:
        from ..report.page import page_html

        page = page_html(bp.page, p, r)
    return CheckResult(bp, p.quality, verdict, ok, msg, time.perf_counter() - t, page=page)


def run_check(parts: list[BaselinePart], jobs: int = 1, progress=None) -> list[CheckResult]:
    """Plan (and verify where asked) every part, ``jobs`` at a time in processes; results
    in the order of ``parts`` (on a Dask cluster: :mod:`fixverify.gate.cluster`)."""
    if jobs <= 1 or len(parts) == 1:
        out = []
        for p in parts:
            out.append(check_part(p))
            if progress is not None:
                progress(len(out), len(parts))
        return out
    with ProcessPoolExecutor(max_workers=min(jobs, len(parts))) as ex:
        out = []
        for r in ex.map(check_part, parts):
            out.append(r)
            if progress is not None:
                progress(len(out), len(parts))
        return out


def write_junit(path: str, results: list[CheckResult]) -> None:
    suite = ET.Element("testsuite", name="fixverify.check", tests=str(len(results)),
                       failures=str(sum(not r.ok and not r.error for r in results)),
                       errors=str(sum(r.error for r in results)),
                       time=f"{sum(r.seconds for r in results):.3f}")
    for r in results:
        case = ET.SubElement(suite, "testcase", classname="fixverify", name=r.part.name,
                             time=f"{r.seconds:.3f}")
        if r.error:
            e = ET.SubElement(case, "error", message=r.message)
            e.text = f"part {r.part.name}: the check did not complete; {r.message}"
        elif not r.ok:
            f = ET.SubElement(case, "failure", message=r.message)
            f.text = (f"part {r.part.name}: baseline Q {r.part.quality:.6g}, "
                      f"now {r.quality if r.quality is None else format(r.quality, '.6g')}; {r.message}")
    write_atomic(path, ET.tostring(suite, encoding="unicode", xml_declaration=True) + "\n")


def update_baseline(path: str, results: list[CheckResult]) -> None:
    """Rewrite each part's ``quality = ...`` line with today's value, keeping the rest."""
    text = open(path, encoding="utf-8").read()
    by_name = {r.part.name: r.quality for r in results if r.quality is not None}
    out, current = [], None
    for line in text.splitlines(keepends=True):
        m = re.match(r'\s*name\s*=\s*"([^"]*)"', line)
        if m:
            current = m.group(1)
        if current in by_name and re.match(r"\s*quality\s*=", line):
            indent = line[: len(line) - len(line.lstrip())]
            line = f"{indent}quality = {by_name[current]!r}\n"
        out.append(line)
    write_atomic(path, "".join(out))


#: File types ``--init`` collects from a folder.
PART_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".step", ".stp")


def parts_in_folder(folder: str, verify: bool = True, units: str | None = None) -> list[BaselinePart]:
    """A baseline entry for every mesh or STEP file under ``folder`` (sorted by path), with
    a placeholder quality; ``units`` applies to meshes (STEP files carry their own)."""
    if not os.path.isdir(folder):
        raise BaselineError(f"{folder}: not a folder; give the folder of parts for --init")
    found = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for name in sorted(files):
            if name.lower().endswith(PART_SUFFIXES) and not name.startswith("."):
                found.append(os.path.join(root, name))
    if not found:
        raise BaselineError(f"{folder}: holds no part files ({', '.join(PART_SUFFIXES)})")
    out = []
    for path in found:
        opts = {}
        if units and not path.lower().endswith((".step", ".stp")):
            opts["units"] = units
        name = os.path.relpath(path, folder).replace(os.sep, "/")
        out.append(BaselinePart(name, os.path.abspath(path), 0.0, 0.002, verify, opts))
    return out


def baseline_text(results: list[CheckResult], output: str, verify: bool) -> tuple[str, list[str]]:
    """The baseline TOML for the parts that planned, and the one-line reasons of those left
    out."""
    base = os.path.dirname(os.path.abspath(output))
    lines = ["# fixverify check baseline, written by `fixverify check --init`.",
             "# Paths are relative to this file; `fixverify check --update` rewrites the qualities.",
             "[defaults]", "tolerance = 0.002   # a drop of Q larger than this fails the build",
             f"verify = {'true' if verify else 'false'}"]
    left_out = []
    for r in results:
        if r.quality is None:
            left_out.append(f"{r.part.name}: {r.message}")
            continue
        mesh = _relative(r.part.mesh, base)
        lines += ["", "[[part]]", f"name = {json.dumps(r.part.name)}", f"mesh = {json.dumps(mesh)}",
                  f"quality = {r.quality!r}"]
        if verify and r.verdict != "PASS":
            lines.append(f"verify = false   # {' '.join(r.message.split())[:240]}")
        if r.part.plan:
            lines.append("[part.plan]")
            lines += [f"{k} = {_toml_value(_relative(v, base) if k == 'catalogue' else v)}"
                      for k, v in r.part.plan.items()]
    return "\n".join(lines) + "\n", left_out


def _relative(path: str, base: str) -> str:
    """``path`` as the baseline file in ``base`` names it."""
    return os.path.relpath(path, base).replace(os.sep, "/")


def _toml_value(v) -> str:
    """A TOML value: a JSON string is a TOML basic string (the same escapes)."""
    return json.dumps(v) if isinstance(v, str) else repr(v)
