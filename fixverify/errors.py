"""Error types. Every error fixverify raises on purpose derives from FixverifyError.

The command line turns these into a one-line message and exit code 2; anything else
escaping is a bug.
"""

from __future__ import annotations


class FixverifyError(Exception):
    """Base class: a problem with the user's input that the message explains."""


class MeshError(FixverifyError):
    """The mesh cannot be read, or is not a single closed, oriented body."""


class PlanFileError(FixverifyError):
    """A plan file is unreadable, of the wrong format, or inconsistent with its mesh."""


class OptionError(FixverifyError):
    """An option has a value outside its valid range."""


class BaselineError(FixverifyError):
    """A baseline file for `fixverify check` is malformed."""
