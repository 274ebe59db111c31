"""Fuzz the three readers of user files with hypothesis for a given time.

    python scripts/fuzz.py --minutes 10

Targets: the mesh loader (random and mutated STL/OBJ/PLY/OFF bytes), the plan reader
(mutations of a valid plan's JSON: deleted keys, wrong types, truncation), and the baseline
reader (random and mutated TOML). Any exception other than fixverify's own error types is a
bug: it is printed with the input that raised it, and the exit code is 1.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import traceback

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fixverify.errors import FixverifyError  # noqa: E402
from fixverify.gate.check import read_baseline  # noqa: E402
from fixverify.geometry.mesh import load_part  # noqa: E402
from fixverify.planning.files import plan_from_dict, plan_to_dict  # noqa: E402
from fixverify.shapes import cube, stl_bytes  # noqa: E402

FOUND: list[str] = []
TMP = tempfile.mkdtemp(prefix="fixverify-fuzz-")
SEED_STL = stl_bytes(*cube(3))
SEED_OBJ = ("".join(f"v {x} {y} {z}\n" for x, y, z in cube(2)[0])
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in cube(2)[1])).encode()
SEED_TOML = b'[defaults]\ntolerance = 0.01\n[[part]]\nname = "a"\nmesh = "a.stl"\nquality = 0.1\n[part.plan]\nseed = 1\n'


def _attempt(kind: str, data, read, arg) -> None:
    """Call ``read(arg)``; our own errors are fine, anything else is a finding."""
    try:
        read(arg)
    except FixverifyError:
        pass
    except Exception as exc:  # noqa: BLE001 - this is what we hunt for
        _record(kind, data, exc)
    _tick()


def _record(kind: str, data, exc: BaseException) -> None:
    FOUND.append(f"{kind}: {type(exc).__name__}: {exc}\n  input: {data!r:.300}\n"
                 + "".join(traceback.format_exception(exc)[-3:]))


def _mutate(seed: bytes):
    return st.tuples(st.integers(0, len(seed)), st.integers(0, 64), st.binary(max_size=64)).map(
        lambda t: seed[: t[0]] + t[2] + seed[t[0] + t[1]:])


SETTINGS = settings(max_examples=10**9, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=2000), _mutate(SEED_STL), _mutate(SEED_OBJ)),
       ext=st.sampled_from([".stl", ".obj", ".ply", ".off"]))
def fuzz_mesh(data, ext):
    path = os.path.join(TMP, "m" + ext)
    with open(path, "wb") as fh:
        fh.write(data)
    _attempt("mesh" + ext, data, lambda p: load_part(p, remesh="never"), path)


def _valid_plan_dict():
    from fixverify import plan
    from fixverify.geometry.mesh import part_from_arrays

    return plan_to_dict(plan(part_from_arrays(*cube(6), remesh="never"), max_visits=50))


VALID_PLAN = None

_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
                     lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
                     max_leaves=10)


@SETTINGS
@given(path=st.lists(st.sampled_from(["mesh", "contacts", 0, 3, "point", "normal", "triangle",
                                      "lam", "quality", "search", "trace", "visit", "stop",
                                      "format", "reference_point", "form_closure"]), max_size=3),
       value=_json, delete=st.booleans())
def fuzz_plan(path, value, delete):
    d = json.loads(json.dumps(VALID_PLAN))
    node = d
    try:
        for key in path[:-1]:
            node = node[key]
        if path:
            if delete and isinstance(node, dict):
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        pass
    _attempt("plan", d, plan_from_dict, d)


@SETTINGS
@given(data=st.one_of(_mutate(SEED_TOML), st.binary(max_size=300)))
def fuzz_baseline(data):
    path = os.path.join(TMP, "b.toml")
    with open(path, "wb") as fh:
        fh.write(data)
    _attempt("baseline", data, read_baseline, path)


class _TimeUp(Exception):
    pass


DEADLINE = [0.0]
COUNT = [0]


def _tick():
    COUNT[0] += 1
    if time.monotonic() > DEADLINE[0]:
        raise _TimeUp


def main(argv=None) -> int:
    global VALID_PLAN
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    a = ap.parse_args(argv)
    VALID_PLAN = _valid_plan_dict()
    share = a.minutes * 60 / 3
    for fn in (fuzz_mesh, fuzz_plan, fuzz_baseline):
        DEADLINE[0] = time.monotonic() + share
        start = COUNT[0]
        try:
            fn()
        except _TimeUp:
            pass
        except Exception as exc:  # hypothesis re-raises a failing example
            if "_TimeUp" not in "".join(traceback.format_exception(exc)):
                _record(fn.__name__, "(hypothesis)", exc)
        print(f"{fn.__name__}: {COUNT[0] - start} inputs in {share:.0f} s", file=sys.stderr)
    for f in FOUND[:20]:
        print(f)
    print(f"{len(FOUND)} unexpected exceptions", file=sys.stderr)
    return 1 if FOUND else 0


if __name__ == "__main__":
    raise SystemExit(main())
