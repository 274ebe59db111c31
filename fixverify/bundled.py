"""The bundled parts: package data in ``fixverify/scenes/``, found wherever the package is
installed (a wheel, an editable checkout, a zip).

>>> import os
>>> os.path.basename(bundled("cube.stl"))
'cube.stl'
>>> sorted(n for n in names() if n.endswith(".stl"))
['block.stl', 'bracket.stl', 'cube.stl', 'sausage.stl']
"""

from __future__ import annotations

from importlib import resources

from .errors import OptionError

__all__ = ["bundled", "names"]

#: The part ``fixverify run`` plans and verifies when given none.
DEFAULT = "cube.stl"


def _folder():
    return resources.files("fixverify").joinpath("scenes")


def names() -> list[str]:
    """The bundled files: parts, fixture files and the gate's baseline."""
    return sorted(p.name for p in _folder().iterdir() if not p.name.startswith((".", "_")))


def bundled(name: str = DEFAULT) -> str:
    """The path of the bundled file ``name`` (OptionError naming the choices when there is
    none)."""
    path = _folder().joinpath(name)
    if not path.is_file():
        raise OptionError(f"no bundled part {name!r}; choose one of {', '.join(names())}")
    return str(path)
