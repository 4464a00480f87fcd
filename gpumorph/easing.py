"""Easing curves: monotone maps of [0, 1] onto itself with 0 -> 0 and 1 -> 1, by name, as a CSS
cubic Bézier ``cubic:x1,y1,x2,y2``, or a Python callable.

``ease-in``, ``ease-out`` and ``ease-in-out`` are CSS's ``cubic-bezier(0.42, 0, 1, 1)``,
``(0, 0, 0.58, 1)`` and ``(0.42, 0, 0.58, 1)``; ``smoothstep`` is 3 s^2 - 2 s^3. A Bézier's
control values must lie in [0, 1]: then x(u) and y(u) are both monotone, so the curve is a
monotone function of s (CSS allows y outside [0, 1], an overshoot, which is refused here).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gpumorph.errors import UsageError

__all__ = ["EASE_NAMES", "Ease", "check_ease", "ease"]

EASE_NAMES = ("linear", "smoothstep", "ease-in", "ease-out", "ease-in-out")
_CSS = {"ease-in": (0.42, 0.0, 1.0, 1.0), "ease-out": (0.0, 0.0, 0.58, 1.0), "ease-in-out": (0.42, 0.0, 0.58, 1.0)}
_FORMS = f"{', '.join(EASE_NAMES)} or cubic:x1,y1,x2,y2 (each in [0, 1])"
_BISECTIONS = 60  # halvings of u's bracket: to within 1e-18, past float64 resolution


def _bezier(u: np.ndarray, a: float, b: float) -> np.ndarray:
    """The cubic Bézier with control values 0, a, b, 1 at parameter u."""
    v = 1.0 - u
    return 3.0 * v * v * u * a + 3.0 * v * u * u * b + u * u * u


class Ease:
    """One easing curve: ``Ease(spec)(s)`` maps an array (or float) s in [0, 1], with 0 -> 0
    and 1 -> 1 exactly. spec: a name of EASE_NAMES, ``cubic:x1,y1,x2,y2``, or a callable
    (checked at 0 and 1). ``spec`` is kept as given: two Eases are equal when their specs are."""

    def __init__(self, spec: str | Callable = "linear"):
        self.spec = spec
        self._points = None
        if callable(spec):
            ends = np.asarray(spec(np.array([0.0, 1.0])), dtype=np.float64)
            if ends.shape != (2,) or abs(ends[0]) > 1e-12 or abs(ends[1] - 1.0) > 1e-12:
                raise UsageError("an ease function must map 0 to 0 and 1 to 1 (and arrays to arrays)")
            return
        if not isinstance(spec, str):
            raise UsageError(f"ease {spec!r} is not {_FORMS}, or a function")
        if spec in _CSS:
            self._points = _CSS[spec]
        elif spec.startswith("cubic:"):
            self._points = _parse_cubic(spec)
        elif spec not in EASE_NAMES:
            raise UsageError(f"ease {spec!r} is not {_FORMS}")

    def __call__(self, s):
        scalar = np.ndim(s) == 0
        s = np.asarray(s, dtype=np.float64)
        if callable(self.spec):
            out = np.asarray(self.spec(s), dtype=np.float64)
        elif self.spec == "linear":
            out = s.copy()
        elif self.spec == "smoothstep":
            out = s * s * (3.0 - 2.0 * s)
        else:
            out = self._cubic(s)
        if not callable(self.spec):  # exactly the ends, whatever the rounding
            out = np.where(s == 0.0, 0.0, np.where(s == 1.0, 1.0, out))
        return float(out) if scalar else out

    def _cubic(self, s: np.ndarray) -> np.ndarray:
        x1, y1, x2, y2 = self._points
        lo, hi = np.zeros_like(s), np.ones_like(s)
        target = np.clip(s, 0.0, 1.0)
        for _ in range(_BISECTIONS):  # x(u) is monotone: bisect for x(u) = s
            mid = 0.5 * (lo + hi)
            below = _bezier(mid, x1, x2) < target
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        return _bezier(0.5 * (lo + hi), y1, y2)

    def __eq__(self, other) -> bool:
        return isinstance(other, Ease) and self.spec == other.spec

    def __hash__(self) -> int:
        return hash(self.spec)

    def __repr__(self) -> str:
        return f"Ease({self.spec!r})"


def _parse_cubic(spec: str) -> tuple[float, float, float, float]:
    parts = spec[len("cubic:"):].split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4 or not all(np.isfinite(values)):
        raise UsageError(f"ease {spec!r}: expected cubic:x1,y1,x2,y2, four numbers")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise UsageError(f"ease {spec!r}: x1, y1, x2, y2 must each be in [0, 1] (a monotone ease)")
    return values


def check_ease(spec: str | Callable) -> str | Callable:
    """spec itself, or UsageError naming the accepted forms."""
    Ease(spec)
    return spec


def ease(spec: str | Callable, s):
    """Ease(spec)(s)."""
    return Ease(spec)(s)
