"""The planner's options: four frozen groups in one :class:`PlanOptions`.

``plan(part, PlanOptions(search=SearchOptions(seed=3)))`` and ``plan(part, seed=3)`` are the
same call: :meth:`PlanOptions.from_flat` maps the flat keyword names (the CLI's flags, the
gate's ``[part.plan]`` tables) onto the groups. Every group checks its values when it is
made, with an :class:`~fixverify.errors.OptionError` that names the option and what to give.

>>> from fixverify.planning.options import PlanOptions
>>> opts = PlanOptions.from_flat(seed=3, kicks=5, contacts=9)
>>> opts.search.seed, opts.search.kicks, opts.contacts.count, opts.search.sampling
(3, 5, 9, 'fps')
>>> PlanOptions.from_flat(mode="fast")
Traceback (most recent call last):
...
fixverify.errors.OptionError: mode='fast': choose one of refined, paper
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields

import numpy as np

from ..errors import OptionError
from ..geometry.sampling import ORDERS

__all__ = ["ContactOptions", "ObjectiveOptions", "PlanOptions", "SearchOptions",
           "StopOptions", "ACCEPT", "BUILDABLE_FROM", "DEFAULT_SAMPLING", "LAYOUTS", "MAX_CONTACTS", "MODES", "OBJECTIVES",
           "SEQUENCES"]

MODES = ("refined", "paper")
ACCEPT = ("equal", "strict")
SEQUENCES = ("surface", "random")
OBJECTIVES = ("quality", "accuracy", "bounded")
LAYOUTS = ("auto", "faces", "holes")
#: What ``buildable_from`` takes: "base", a base plate and the 3-2-1
#: (:mod:`fixverify.planning.buildable`).
BUILDABLE_FROM = ("base",)

#: Most contacts a plan may have (N-contact Q is tested against LPs up to 20).
MAX_CONTACTS = 20

#: Sampling order by mode. The paper mode takes the order that reproduces the paper's
#: published results (cube, lam = 100, 30 seeds: 0.286 +/- 0.011 farthest against the
#: paper's 0.282 +/- 0.020; literal 0.242). The refined mode's 1-swap passes and kicks make
#: the order matter little (30 kicks, 10 seeds: cube 0.3301 farthest, 0.3296 fps, 0.3304
#: literal; sausage 0.3063, 0.3068, 0.2992), so it takes fps, whose pruned search costs
#: milliseconds where the exact orders cost a full BFS a visit, and spends the time saved
#: on kicks (DEFAULT_KICKS in :mod:`fixverify.planning.search`).
DEFAULT_SAMPLING = {"paper": "farthest", "refined": "fps"}


def _choice(name: str, value, choices) -> None:
    if value not in choices:
        raise OptionError(f"{name}={value!r}: choose one of {', '.join(choices)}")


def _positive(name: str, value, integer: bool = True):
    """``value`` as a positive int (or finite float), None kept; OptionError otherwise."""
    if value is None:
        return None
    try:
        v = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name}={value!r}: give a positive number") from None
    if (integer and v != value) or not (v > 0) or (not integer and not math.isfinite(v)):
        raise OptionError(f"{name}={value!r}: give a positive {'integer' if integer else 'number'}")
    return v


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)  # normalising a frozen dataclass in __post_init__


@dataclass(frozen=True)
class SearchOptions:
    """How the surface is searched (paper Steps 1-6 and our refinement).

    Attributes
    ----------
    mode : {"refined", "paper"}
        "paper" is the paper's method exactly; "refined" (default) ours.
    seed : int
        First sample and tie-breaks of the sampling; the kicks' draws.
    accept : {"equal", "strict"}
        Replace when Q does not drop (the paper's counts), or only when it rises.
    sequence : {"surface", "random"}
        The paper's uniform surface sequence, or a random order (the paper's baseline).
    sampling : {"farthest", "literal", "fps"}
        Order of the surface sequence; None takes ``DEFAULT_SAMPLING[mode]``.
    kicks : int or None
        Refined mode: iterated-local-search kicks after the 1-swap optimum; None takes the
        part's default (:func:`fixverify.planning.search.default_kicks`), 0 none.
    slide : bool
        Refined mode: slide the contacts together on their flat faces to the optimum of Q
        after the search (:mod:`fixverify.planning.slide`); False keeps barycentres.
    """

    mode: str = "refined"
    seed: int = 0
    accept: str = "equal"
    sequence: str = "surface"
    sampling: str | None = None
    kicks: int | None = None
    slide: bool = True

    def __post_init__(self):
        _choice("mode", self.mode, MODES)
        if not isinstance(self.slide, (bool, np.bool_)):
            raise OptionError(f"slide={self.slide!r}: give true or false")
        _set(self, "slide", bool(self.slide))
        _choice("accept", self.accept, ACCEPT)
        _choice("sequence", self.sequence, SEQUENCES)
        if self.sampling is None:
            _set(self, "sampling", DEFAULT_SAMPLING[self.mode])
        _choice("sampling", self.sampling, ORDERS)
        try:
            _set(self, "seed", int(self.seed))
        except (TypeError, ValueError):
            raise OptionError(f"seed={self.seed!r}: give an integer") from None
        if self.kicks is not None:
            _set(self, "kicks", int(self.kicks))
            if self.kicks < 0:
                raise OptionError(f"kicks={self.kicks}: give 0 or a positive count")

    @property
    def best_of_all(self) -> bool:
        """Refined mode: each sample is tried in place of every contact."""
        return self.mode == "refined"


@dataclass(frozen=True)
class StopOptions:
    """When the sweep stops, any combination; by default every triangle is visited.

    Attributes
    ----------
    target_q : float or None
        Stop once Q reaches this.
    patience : int or None
        Stop after this many visits without a gain.
    max_visits : int or None
        Stop after this many visits.
    time_budget : float or None
        Stop after this many seconds (the best plan so far, marked incomplete).
    """

    target_q: float | None = None
    patience: int | None = None
    max_visits: int | None = None
    time_budget: float | None = None

    def __post_init__(self):
        _set(self, "patience", _positive("patience", self.patience))
        _set(self, "max_visits", _positive("max_visits", self.max_visits))
        _set(self, "time_budget", _positive("time_budget", self.time_budget, integer=False))
        if self.target_q is not None:
            _set(self, "target_q", float(self.target_q))
            if not math.isfinite(self.target_q):
                raise OptionError(f"target_q={self.target_q!r}: give a finite number")

    @property
    def target(self) -> float:
        """The target as a number (inf when none)."""
        return np.inf if self.target_q is None else self.target_q


@dataclass(frozen=True)
class ContactOptions:
    """What the contacts are and where they may go.

    Attributes
    ----------
    count : int
        Contacts in the plan, 7 (the paper) to MAX_CONTACTS.
    pin_radius : float or None
        Locator pin radius in the part's unit; None: the default, halved for thin parts;
        0: point contacts.
    allow, forbid : list of dict or None
        Regions where contacts may (only) go, and where they may not
        (:func:`fixverify.planning.pins.region_mask`).
    allowed : (f,) bool or None
        Triangles the user permits as contacts (default all).
    layout : {"auto", "faces", "holes"}
        "faces": pins on the faces only (the paper); "holes": the face-and-two-holes
        fixture, a round and a diamond pin in two of the part's holes and face contacts
        (a part with one hole: a round pin in it and stops on its profile;
        :mod:`fixverify.planning.layout`); "auto" (default): faces, and the holes when no
        face fixture holds the part.
    buildable_from : {None, "base"}
        "base": a fixture a base plate builds, the 3-2-1 (three rests, two side locators,
        one end locator) and clamps, its hardware built and loaded
        (:mod:`fixverify.planning.buildable`); None (default): the contacts Q likes.
    catalogue : path or Catalogue or None
        The kit (a ``fixverify.catalogue/1`` TOML or a
        :class:`~fixverify.planning.hardware.Catalogue`) that ``buildable_from`` and a hole
        layout build from and check their clearances with, as ``fixverify build
        --catalogue`` builds the plan; None (default): the bundled kit. A path is read when
        the planner first asks the kit.
    """

    count: int = 7
    pin_radius: float | None = None
    allow: list | None = None
    forbid: list | None = None
    allowed: np.ndarray | None = field(default=None, compare=False, repr=False)
    layout: str = "auto"
    buildable_from: str | None = None
    catalogue: object = None

    def __post_init__(self):
        _choice("layout", self.layout, LAYOUTS)
        if self.buildable_from is not None:
            _choice("buildable_from", self.buildable_from, BUILDABLE_FROM)
        c = self.count
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not (
                7 <= c <= MAX_CONTACTS):
            raise OptionError(f"contacts={c!r}: give a whole number from 7 to {MAX_CONTACTS}")
        if self.pin_radius is not None:
            r = float(self.pin_radius)
            if not (math.isfinite(r) and r >= 0):
                raise OptionError(f"pin_radius={self.pin_radius!r}: give 0 (point contacts) "
                                  "or a positive radius in the part's unit")
            _set(self, "pin_radius", r)
        if isinstance(self.catalogue, os.PathLike):
            _set(self, "catalogue", os.fspath(self.catalogue))
        if self.catalogue is not None and not isinstance(self.catalogue, str):
            from .hardware import Catalogue  # loaded already: the caller made one

            if not isinstance(self.catalogue, Catalogue):
                raise OptionError(f"catalogue={self.catalogue!r}: give the path of a "
                                  "fixverify.catalogue/1 TOML file or a Catalogue")


@dataclass(frozen=True)
class ObjectiveOptions:
    """What is optimised, in which metric.

    Attributes
    ----------
    objective : {"quality", "accuracy", "bounded"}
        Q (the paper), the locating accuracy, or Q among sets whose worst displacement per
        unit of locator error is at most ``max_displacement``
        (:mod:`fixverify.planning.objective`).
    max_displacement : float or None
        The bound of the "bounded" objective.
    lam : "auto" or float
        Torque weight of the wrenches; "auto" = 1 / rho makes Q unit- and pose-invariant.
    """

    objective: str = "quality"
    max_displacement: float | None = None
    lam: str | float = "auto"

    def __post_init__(self):
        _choice("objective", self.objective, OBJECTIVES)
        if self.objective == "bounded":
            if self.max_displacement is None:
                raise OptionError("objective='bounded' needs max_displacement (worst part "
                                  "displacement per unit of locator error, e.g. 5)")
            if not (math.isfinite(float(self.max_displacement))
                    and float(self.max_displacement) > 0):
                raise OptionError(f"max_displacement={self.max_displacement!r}: give a "
                                  "positive number")

    @property
    def lam_option(self) -> str:
        """"auto" or "number", as the plan file records it."""
        return "auto" if isinstance(self.lam, str) and self.lam == "auto" else "number"


#: flat keyword -> (group, field): the names of plan()'s keywords, the CLI and the gate
FLAT = {
    "mode": ("search", "mode"), "seed": ("search", "seed"), "accept": ("search", "accept"),
    "sequence": ("search", "sequence"), "sampling": ("search", "sampling"),
    "kicks": ("search", "kicks"), "slide": ("search", "slide"),
    "target_q": ("stopping", "target_q"), "patience": ("stopping", "patience"),
    "max_visits": ("stopping", "max_visits"), "time_budget": ("stopping", "time_budget"),
    "contacts": ("contacts", "count"), "pin_radius": ("contacts", "pin_radius"),
    "allow": ("contacts", "allow"), "forbid": ("contacts", "forbid"),
    "allowed": ("contacts", "allowed"), "layout": ("contacts", "layout"),
    "buildable_from": ("contacts", "buildable_from"), "catalogue": ("contacts", "catalogue"),
    "objective": ("objective", "objective"), "max_displacement": ("objective", "max_displacement"),
    "lam": ("objective", "lam"),
}

_GROUPS = {"search": SearchOptions, "stopping": StopOptions, "contacts": ContactOptions,
           "objective": ObjectiveOptions}


@dataclass(frozen=True)
class PlanOptions:
    """Every option of :func:`fixverify.plan`, in four groups.

    Attributes
    ----------
    search : SearchOptions
    stopping : StopOptions
    contacts : ContactOptions
    objective : ObjectiveOptions
    """

    search: SearchOptions = field(default_factory=SearchOptions)
    stopping: StopOptions = field(default_factory=StopOptions)
    contacts: ContactOptions = field(default_factory=ContactOptions)
    objective: ObjectiveOptions = field(default_factory=ObjectiveOptions)

    @classmethod
    def from_flat(cls, base: PlanOptions | None = None, **kw) -> PlanOptions:
        """The options of ``base`` (default: the defaults) with the flat keywords ``kw``
        (``seed=3``, ``contacts=9``, ... as in :data:`FLAT`) set; TypeError for a name that
        is no option."""
        base = base or cls()
        unknown = sorted(set(kw) - set(FLAT))
        if unknown:
            raise TypeError(f"unknown plan option {unknown[0]!r}; valid: {', '.join(FLAT)}")
        groups = {}
        for name, kind in _GROUPS.items():
            old = getattr(base, name)
            values = {f.name: getattr(old, f.name) for f in fields(kind)}
            given = {FLAT[k][1]: v for k, v in kw.items() if FLAT[k][0] == name}
            if name == "search" and "mode" in given and "sampling" not in given:
                values["sampling"] = None  # the new mode's default order
            groups[name] = kind(**{**values, **given}) if given else old
        return cls(**groups)
