"""Plain argument values checked at the package's boundaries (the Python API's and the command
line's): whole numbers that int() would bend (2.5 cut to 2, True taken as 1, "5" parsed).
Light: no numpy or Warp, so every boundary can use it."""
from __future__ import annotations

import numbers

__all__ = ["is_whole", "whole_number"]


def is_whole(value) -> bool:
    """An integer (numpy's too), not a bool, not a float however whole, not a string."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def whole_number(value, name: str, low: int | None = None, high: int | None = None, why: str = "",
                 error: type[Exception] | None = None) -> int:
    """``value`` as an int (see is_whole) from ``low`` to ``high`` (None: unbounded), else an
    exception naming ``name``: ``error`` where given, otherwise TypeError for what is no whole
    number and ValueError for one out of range. ``why`` follows "at most high"."""
    if not is_whole(value):
        raise (error or TypeError)(f"{name} must be a whole number, got {value!r} ({type(value).__name__})")
    value = int(value)
    if low is not None and value < low:
        raise (error or ValueError)(f"{name} must be at least {low:,}, got {value:,}")
    if high is not None and value > high:
        raise (error or ValueError)(f"{name} must be at most {high:,}{why}, got {value:,}")
    return value
