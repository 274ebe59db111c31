"""Verification defaults, importable without MuJoCo (the command line's help reads them)."""

from __future__ import annotations

__all__ = ["DEFAULT_DENSITY", "DEFAULT_TRIALS"]

#: Part density when no mass is given, kg/m^3: water, about a plastic part's; the
#: verdict does not depend on it (everything scales with F / m), only the reported forces.
DEFAULT_DENSITY = 1000.0
#: Random perturbation trials per mode (rigid and capped): the first at full Q, the rest
#: at U(0.5, 1] Q, each in a random direction; with the threshold pushes along the weakest
#: direction and the controls, 12 have caught every fault seen so far in seconds.
DEFAULT_TRIALS = 12
