"""Read an outline from a file, by suffix: point lists (.csv, .txt, .xy), JSON, SVG, PNG.

Point lists hold one ``x,y`` (or ``x y``, ``x;y``) per line; ``#`` starts a comment, a first
line that is not numbers is a header, and a blank line ends a ring: the first ring is the
outline, the next ones its holes. JSON holds ``[[x, y], ...]``, a list of rings (outline
first), or ``{"outer": [...], "holes": [[...], ...]}``.
"""
from __future__ import annotations

import json
import os
import pathlib
import re
import sys

import numpy as np

from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES, MeshError
from gpumorph.mesh.files import checked_max_bytes, read_bytes
from gpumorph.shapes.outline import Outline, make_outline

POINT_SUFFIXES = (".csv", ".txt", ".xy")
JSON_SUFFIXES = (".json",)
SVG_SUFFIXES = (".svg",)
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif", ".tiff", ".gif")  # silhouettes
SUFFIXES = POINT_SUFFIXES + JSON_SUFFIXES + SVG_SUFFIXES + IMAGE_SUFFIXES

_SEPARATOR = re.compile(r"[,;\s]+")


def read_outline(path: str | os.PathLike, *, path_id: str | None = None, threshold: float | None = None,
                 max_bytes: int = DEFAULT_MAX_INPUT_BYTES) -> Outline:
    """The outline in ``path``: see the module docstring for point lists and JSON,
    :func:`gpumorph.shapes.svg.read_svg` (``path_id``) and
    :func:`gpumorph.shapes.raster.read_png` (``threshold``).

    Raises MeshError naming the file for a missing or unreadable file, one of more than
    ``max_bytes`` (a pipe or a device is read up to that limit, never past it), an unknown
    suffix, or an outline that is not a simple polygon with at least 3 points within the
    supported coordinates (gpumorph.mesh.MAX_COORDINATE, MIN_EXTENT).
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        kind = f"'{path.suffix}'" if path.suffix else "(none)"
        raise MeshError(f"{path}: unknown outline file type {kind}; expected {', '.join(SUFFIXES)}")
    # `gpumorph pair` has no --max-input: the limit's message names no option
    data = read_bytes(path, checked_max_bytes(max_bytes), hint=None)
    if suffix in IMAGE_SUFFIXES:
        from gpumorph.shapes.raster import read_png

        return read_png(path, threshold=threshold, data=data)
    text = _decoded(path, data)
    if suffix in SVG_SUFFIXES:
        from gpumorph.shapes.svg import read_svg

        return read_svg(path, text, path_id=path_id)
    if suffix in JSON_SUFFIXES:
        rings = _json_rings(path, text)
        kind = "json"
    else:
        rings = _point_rings(path, text)
        kind = "points"
    return make_outline(rings[0], rings[1:], name=str(path), kind=kind)


def _decoded(path: pathlib.Path, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")  # a spreadsheet's "CSV UTF-8" starts with a byte-order mark
    except UnicodeDecodeError:
        raise MeshError(f"{path}: not a text file (cannot decode it as UTF-8)") from None


def _number(part: str) -> float | None:
    try:
        return float(part.strip("\"'"))  # spreadsheets may quote every cell
    except ValueError:
        return None


def _point_rings(path: pathlib.Path, text: str) -> list[np.ndarray]:
    rings, current, lines = [], [], []  # lines: each ring's first and last line numbers
    header_allowed = True
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            if current and not line.strip().startswith("#"):
                rings.append(current)
                current = []
            continue
        parts = [p for p in _SEPARATOR.split(body) if p]
        values = [_number(p) for p in parts]
        if any(v is None for v in values):
            if header_allowed and all(v is None for v in values):  # a header such as "x,y"
                header_allowed = False
                continue
            raise MeshError(f"{path} line {number}: cannot read {body!r} as x,y numbers") from None
        header_allowed = False
        if len(values) != 2:
            raise MeshError(f"{path} line {number}: expected 2 numbers (x, y), got {len(values)}")
        if not current:
            lines.append([number, number])
        lines[-1][1] = number
        current.append(values)
    if current:
        rings.append(current)
    if not rings:
        raise MeshError(f"{path}: no points (one x,y pair per line expected)")
    for k, (ring, (first, last)) in enumerate(zip(rings, lines)):
        distinct = len({tuple(p) for p in ring})
        if len(rings) > 1 and distinct < 3:
            what = "the outline" if k == 0 else f"hole {k - 1}"
            raise MeshError(f"{path} lines {first}-{last}: {what} has {distinct} distinct "
                            f"point(s), and a ring needs at least 3; a blank line ends a ring (the next is a "
                            f"hole), so keep an outline's points together")
    return [np.array(r, dtype=np.float64) for r in rings]


def _json_rings(path: pathlib.Path, text: str) -> list[np.ndarray]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise MeshError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None
    except ValueError:  # an integer of more digits than Python converts (4300 by default)
        raise MeshError(f"{path}: cannot read it as JSON: a number in it has more digits than Python "
                        f"converts ({sys.get_int_max_str_digits()})") from None
    except RecursionError:  # the parser recurses once per level of nesting
        raise MeshError(f"{path}: the JSON nests lists or objects too deeply to read; an outline is "
                        f"[[x, y], ...], a list of such rings, or {{\"outer\": ..., \"holes\": [...]}}") from None
    if isinstance(data, dict):
        if "outer" not in data:
            raise MeshError(f"{path}: a JSON object outline needs an 'outer' list of [x, y] points")
        holes = data.get("holes", [])
        if not isinstance(holes, list):
            raise MeshError(f"{path}: 'holes' must be a list of rings of [x, y] points")
        raw = [data["outer"], *holes]
    elif isinstance(data, list) and data and _is_ring_list(data):
        raw = data
    else:
        raw = [data]
    rings = []
    for k, ring in enumerate(raw):
        what = "the outline" if k == 0 else f"hole {k - 1}"
        try:
            X = np.array(ring, dtype=np.float64)
        except (TypeError, ValueError):
            X = None
        except OverflowError:
            raise MeshError(f"{path}: {what} holds an integer beyond the float64 range") from None
        if X is None or X.ndim != 2 or X.shape[1] != 2:
            raise MeshError(f"{path}: {what} must be a list of [x, y] number pairs")
        rings.append(X)
    return rings


def _is_ring_list(data: list) -> bool:
    """[[[x, y], ...], ...] (rings) rather than [[x, y], ...] (one ring)."""
    first = data[0]
    return isinstance(first, list) and bool(first) and isinstance(first[0], list)
