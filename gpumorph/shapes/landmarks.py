"""Landmarks: which node of the source outline goes onto which node of the target.

Accepted forms: None; a string "i:j,i:j,..."; a path to a file of pairs (``i j``, ``i:j`` or
``i,j`` per line, ``#`` comments, or JSON ``[[i, j], ...]``); or (k, 2) integers.
"""
from __future__ import annotations

import json
import os
import pathlib
import re

import numpy as np

from gpumorph.errors import UsageError

_PAIR = re.compile(r"^\s*(-?\d+)\s*[:,\s]\s*(-?\d+)\s*$")


def parse_landmarks(match) -> np.ndarray | None:
    """(k, 2) int64 pairs (source node, target node), or None for no landmarks."""
    if match is None:
        return None
    if isinstance(match, (str, os.PathLike)):
        text = str(match)
        path = pathlib.Path(text)
        if isinstance(match, os.PathLike) or (not _looks_like_pairs(text) and path.suffix):
            return _read_file(path)
        return _parse_text(text, "landmarks", sep=",")
    try:
        given = np.asarray(match)
        pairs = given.astype(np.int64)
    except (TypeError, ValueError, OverflowError):
        raise UsageError("landmarks must be integer pairs (source node, target node)") from None
    # a float or a bool node would be truncated into another node without a word
    if given.size and given.dtype.kind not in "iu":
        raise UsageError(f"landmarks must be integer pairs (source node, target node), got dtype {given.dtype}")
    if pairs.size == 0:
        return None
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise UsageError(f"landmarks must be (k, 2) integer pairs, got shape {pairs.shape}")
    return pairs


def _looks_like_pairs(text: str) -> bool:
    return bool(re.fullmatch(r"[\s\d:,\-]*", text))


def _parse_text(text: str, where: str, sep: str) -> np.ndarray | None:
    items = [item for item in (text.split(sep) if sep else text.splitlines()) if item.strip()]
    pairs = []
    for item in items:
        found = _PAIR.match(item.split("#", 1)[0]) if item.split("#", 1)[0].strip() else None
        if found is None:
            if not item.split("#", 1)[0].strip():
                continue
            raise UsageError(f"{where}: cannot read {item.strip()!r} as a landmark i:j (two integers)")
        pairs.append((int(found.group(1)), int(found.group(2))))
    return np.array(pairs, dtype=np.int64) if pairs else None


def _read_file(path: pathlib.Path) -> np.ndarray | None:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UsageError(f"{path}: no such landmark file (landmarks are i:j,... or a file of pairs)") from None
    except (OSError, UnicodeDecodeError) as error:
        raise UsageError(f"{path}: cannot read the landmark file ({error})") from None
    if path.suffix.lower() == ".json":
        try:
            return parse_landmarks(json.loads(text))
        except json.JSONDecodeError as error:
            raise UsageError(f"{path}: not valid JSON ({error.msg})") from None
    return _parse_text(text, str(path), sep="")
