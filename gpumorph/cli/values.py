"""The command line's value forms ("1080p", "-2,2,-1,1", "#ff8000", "0,0.5,1", "3"), parsed
into the checked values that the library takes (a UsageError, one line, for a bad one)."""
from __future__ import annotations

import argparse
import re

import numpy as np

from gpumorph.easing import check_ease
from gpumorph.errors import UsageError
from gpumorph.export.frames import MAX_COUNT
from gpumorph.mesh.sizes import MAX_EXAMPLE_TRIANGLES  # the gallery refuses more itself
from gpumorph.morph.quality import MAX_SAMPLED_FRAMES, SAMPLED_FRAMES_WHY  # noqa: F401 (the CLI's import)
from gpumorph.render import as_color, as_size, as_view

NAMED_SIZES = {
    "480p": (854, 480),
    "720p": (1280, 720),
    "1080p": (1920, 1080),
    "1440p": (2560, 1440),
    "2160p": (3840, 2160),
    "4k": (3840, 2160),
    "4320p": (7680, 4320),
    "8k": (7680, 4320),
}

NAMED_COLORS = {
    "white": (1.0, 1.0, 1.0),
    "black": (0.0, 0.0, 0.0),
    "gray": (0.5, 0.5, 0.5),
    "grey": (0.5, 0.5, 0.5),
    "lightgray": (0.83, 0.83, 0.83),
    "lightgrey": (0.83, 0.83, 0.83),
    "darkgray": (0.25, 0.25, 0.25),
    "darkgrey": (0.25, 0.25, 0.25),
    "red": (1.0, 0.0, 0.0),
    "green": (0.0, 0.5, 0.0),
    "lime": (0.0, 1.0, 0.0),
    "blue": (0.0, 0.0, 1.0),
    "yellow": (1.0, 1.0, 0.0),
    "cyan": (0.0, 1.0, 1.0),
    "magenta": (1.0, 0.0, 1.0),
    "orange": (1.0, 0.647, 0.0),
}


def parse_size(text) -> tuple[int, int]:
    """``"3840x2160"``, ``"1080p"``, ``"4k"``, ``"8k"`` (or a (w, h) pair) -> (width, height)."""
    if not isinstance(text, str):
        return as_size(text)
    key = text.strip().lower()
    if key in NAMED_SIZES:
        return NAMED_SIZES[key]
    match = re.fullmatch(r"(\d+)\s*[x×]\s*(\d+)", key)
    if not match:
        names = ", ".join(NAMED_SIZES)
        raise UsageError(f"size {text!r} is not WIDTHxHEIGHT (e.g. 1280x720) or one of {names}")
    return as_size(match.groups())


def parse_view(text) -> tuple[float, float, float, float]:
    """``"x0,x1,y0,y1"`` (or a 4-sequence) -> the world rectangle, with x0 < x1 and y0 < y1."""
    if not isinstance(text, str):
        return as_view(text)
    parts = [part for part in re.split(r"[,\s]+", text.strip()) if part]
    try:
        return as_view(parts)
    except UsageError as error:
        raise UsageError(str(error).replace(repr(parts), repr(text), 1)) from None


def parse_color(text):
    """A colour -> (r, g, b) floats in [0, 1], or None for ``"none"`` / ``"transparent"``.

    Accepts a name (white, black, gray, red, ...), ``#rgb``, ``#rrggbb``, ``r,g,b`` floats in
    [0, 1], or an (r, g, b) sequence.
    """
    if text is None or not isinstance(text, str):
        return as_color(text)
    key = text.strip().lower()
    if key in ("none", "transparent"):
        return None
    if key in NAMED_COLORS:
        return NAMED_COLORS[key]
    # A bare rrggbb is accepted too: an unquoted "#" starts a comment in the shell.
    match = re.fullmatch(r"#([0-9a-f]{3}|[0-9a-f]{6})|([0-9a-f]{6})", key)
    if match:
        digits = match.group(1) or match.group(2)
        if len(digits) == 3:
            digits = "".join(c * 2 for c in digits)
        return tuple(int(digits[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    parts = [part for part in re.split(r"[,\s]+", key) if part]
    if len(parts) == 3:
        try:
            values = tuple(float(part) for part in parts)
        except ValueError:
            values = ()
        if values and all(0.0 <= v <= 1.0 for v in values):
            return values
    names = ", ".join(sorted(NAMED_COLORS))
    raise UsageError(f"colour {text!r} is not a name ({names}), #rrggbb, r,g,b in [0, 1], or none")


def parse_times(text: str) -> np.ndarray:
    """``"0,0.5,1"`` -> (k,) float64 of finite t values; an empty item ("0,,1") is an error."""
    items = [item.strip() for item in text.split(",")]
    if "" in items and any(items):
        raise UsageError(f"--times {text!r} has an empty item: expected comma-separated numbers like 0,0.5,1")
    try:
        times = np.array([float(item) for item in items if item], dtype=np.float64)
    except ValueError:
        raise UsageError(f"--times {text!r}: expected comma-separated numbers like 0,0.5,1") from None
    if times.size == 0 or not np.all(np.isfinite(times)):
        raise UsageError(f"--times {text!r}: expected comma-separated finite numbers like 0,0.5,1")
    return times




def _whole_number(text: str, what: str = "") -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number{what}") from None


def triangle_count(what: str):
    """An argparse type: an approximate triangle count, a whole number of 1 to
    MAX_EXAMPLE_TRIANGLES (``what`` the largest of: "example", "pair"); an example's says
    itself what is too small."""

    def parse(text: str) -> int:
        value = _whole_number(text, " of triangles")
        if value > MAX_EXAMPLE_TRIANGLES:
            raise argparse.ArgumentTypeError(f"{value} triangles is more than the largest {what}, "
                                             f"{MAX_EXAMPLE_TRIANGLES:,} triangles")
        if what != "example" and value < 1:
            raise argparse.ArgumentTypeError(f"{value} must be at least 1")
        return value

    return parse


example_triangles = triangle_count("example")
example_triangles.__doc__ = """An argparse type: an example's approximate triangle count, a whole number
of at most MAX_EXAMPLE_TRIANGLES (the gallery says what is too small)."""


def bounded_int(low: int, high: int, why_low: str = "", why_high: str = ""):
    """An argparse type: a whole number from ``low`` to ``high``; ``why_low`` and ``why_high``
    follow "at least low" and "at most high" in the messages (e.g. " (t = 0 and t = 1)")."""

    def parse(text: str) -> int:
        value = _whole_number(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} must be at least {low}{why_low}")
        if value > high:
            raise argparse.ArgumentTypeError(f"{value} must be at most {high:,}{why_high}")
        return value

    return parse


# MAX_SAMPLED_FRAMES (`check --sample-frames`, `report --samples`) lives with the functions
# that sample, gpumorph.morph.quality, which refuse more themselves.


def frame_count(text: str) -> int:
    """An argparse type: an animation's frame count, a whole number of 1 to MAX_COUNT."""
    value = positive_int(text)
    if value > MAX_COUNT:
        raise argparse.ArgumentTypeError(f"{value:,} frames is more than the longest animation, {MAX_COUNT:,} "
                                         "(2^53; beyond it frame numbers are not exact in float64)")
    return value


def positive_int(text: str) -> int:
    """An argparse type: a whole number of at least 1."""
    value = _whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def non_negative_int(text: str) -> int:
    """An argparse type: a whole number of at least 0."""
    value = _whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be at least 0")
    return value


def size_argument(text: str) -> tuple[int, int]:
    """An argparse type for scripts: parse_size's forms, its message kept."""
    try:
        return parse_size(text)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def ease_argument(text: str) -> str:
    """An argparse type: an ease name or cubic:x1,y1,x2,y2 (see gpumorph.easing)."""
    try:
        return check_ease(text)
    except UsageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def positive_float(text: str) -> float:
    """An argparse type: a finite number greater than 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


_BYTE_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse_bytes(text: str) -> int:
    """An argparse type: a size in bytes, plain or with a binary unit: ``4G``, ``512M``, ``1.5T``."""
    match = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kmgt]?)(?:i?b)?\s*", str(text).lower())
    if not match:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size like 4G, 512M or 1000000")
    value = int(float(match.group(1)) * _BYTE_UNITS[match.group(2)])
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least one byte")
    return value


def unit_float(text: str) -> float:
    """An argparse type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} must lie in [0, 1]")
    return value
