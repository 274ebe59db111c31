"""What was made for the last few objects, found again by their identity.

A verification builds a dozen scenes of one part, and ``fixverify run`` checks its plan and
then verifies it: the part's surface index, its prisms and its pieces as MuJoCo takes them
are each made once for that part, not once a scene. :class:`KeptByIdentity` keeps the last
``size`` of them, each under the identity of its object (the entry holds the object, so
its ``id`` is never reused while kept), safe across threads (plans made in threads), and
makes a missing one outside the lock, so another part's work need not wait.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

__all__ = ["KeptByIdentity"]


class KeptByIdentity:
    """The values made for the last ``size`` (object, extra) pairs (module doc).

    >>> kept = KeptByIdentity(size=2)
    >>> a = [1, 2]
    >>> kept.get(a, lambda: sum(a))
    3
    >>> a.append(3)  # the same object: the value made for it, not made again
    >>> kept.get(a, lambda: sum(a))
    3
    """

    def __init__(self, size: int = 2):
        self._size = size
        self._entries: list[tuple[Any, Any, Any]] = []
        self._lock = threading.Lock()

    def get(self, obj, make: Callable[[], Any], extra=None):
        """The value kept for ``obj`` (and an equal ``extra``), else ``make()``'s, kept."""
        with self._lock:
            for held, held_extra, value in self._entries:
                if held is obj and held_extra == extra:
                    return value
        value = make()
        with self._lock:
            self._entries.insert(0, (obj, extra, value))
            del self._entries[self._size:]
        return value
