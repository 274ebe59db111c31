"""fixverify: seven frictionless contacts that immobilise a part, proven in MuJoCo.

Library use::

    import fixverify
    plan = fixverify.plan("part.stl")          # Plan: contacts, Q, search trace
    report = fixverify.verify(plan)            # Report: verdict, reason, one result a check
    print(plan.quality, report.verdict)

    fixture = fixverify.read_fixture("fixture.toml")   # your own locators and clamps
    report = fixverify.verify(fixture, locator_tolerance=0.01)
    print(report.accuracy["worst_displacement"])
"""

from __future__ import annotations

import os as _os

# Headless by default: MuJoCo picks its GL backend when first imported, so this must come
# before any submodule imports mujoco. A user's own MUJOCO_GL is respected.
_os.environ.setdefault("MUJOCO_GL", "egl")

from .bundled import bundled
from .errors import BaselineError, FixverifyError, MeshError, OptionError, PlanFileError
from .geometry.holes import Hole, HolePin, find_holes
from .geometry.locating import Accuracy, accuracy
from .geometry.mesh import Part, load_part
from .geometry.sampling import random_sequence, surface_sequence
from .geometry.wrench import (
    FreeMotion,
    assess,
    contact_wrenches,
    escape_wrench,
    free_motion,
    quality,
    quality_capped,
)
from .planning.files import read_plan, write_plan
from .planning.fixture import Fixture, read_fixture, write_fixture
from .planning.options import PlanOptions
from .planning.search import Contact, Plan, SearchStats, StopReason, plan

__version__ = "0.1.0"

#: Imported on first use: they need MuJoCo, which planning alone does not (PEP 562).
_LAZY = {"build_scene": ".sim.scene", "Reason": ".sim.verify", "Report": ".sim.verify",
         "Verdict": ".sim.verify", "verify": ".sim.verify"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "Accuracy",
    "BaselineError",
    "Contact",
    "Fixture",
    "FixverifyError",
    "FreeMotion",
    "Hole",
    "HolePin",
    "MeshError",
    "OptionError",
    "Part",
    "Plan",
    "PlanOptions",
    "PlanFileError",
    "Reason",
    "Report",
    "SearchStats",
    "StopReason",
    "Verdict",
    "__version__",
    "accuracy",
    "assess",
    "build_scene",
    "bundled",
    "contact_wrenches",
    "escape_wrench",
    "find_holes",
    "free_motion",
    "load_part",
    "plan",
    "quality",
    "quality_capped",
    "random_sequence",
    "read_fixture",
    "read_plan",
    "surface_sequence",
    "verify",
    "write_fixture",
    "write_plan",
]
