"""What the readers and writers of every format share: suffixes, the input size limit,
reading a file's bytes, numbers from text tokens, and writing a text mesh."""
from __future__ import annotations

import math
import os
import pathlib
import stat

import numpy as np

from gpumorph.errors import MeshError

MESH_SUFFIXES = (".obj", ".off", ".ply")
PAIR_SUFFIXES = (".npz",)

DEFAULT_MAX_INPUT_BYTES = 2 * 1024**3
"""The most bytes one input file may hold, and one array of a .npz pair may inflate to: 2 GiB,
room for a pair of 16 million triangles (MeshPair.load's ``max_bytes`` raises it)."""

# Text tokens as int64: indices beyond this range are reported, never wrapped.
_INT64 = np.iinfo(np.int64)

# Pipes and growing files are read in pieces of this many bytes.
_PIECE = 1 << 24

LIMIT_HINT = "--max-input to raise it"
"""What the size-limit messages say to do, by default (the command line's option)."""
# what a polygon that folds when split from its first corner is told
TRIANGULATE_HINT = "triangulate the mesh (Blender: Triangulate Faces in the export)"

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def unknown_suffix(path: pathlib.Path, allowed=PAIR_SUFFIXES + MESH_SUFFIXES) -> MeshError:
    """The MeshError for a file whose suffix is none of ``allowed``."""
    kind = f"'{path.suffix}'" if path.suffix else "(none)"
    return MeshError(f"{path}: unknown file type {kind}; expected {', '.join(allowed)}")


def checked_max_bytes(max_bytes) -> int:
    """``max_bytes`` as a positive int (ValueError otherwise: a caller's mistake, not a file's)."""
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, np.integer)) or max_bytes < 1:
        raise ValueError(f"max_bytes must be a positive integer, got {max_bytes!r}")
    return int(max_bytes)


def size_text(nbytes: int) -> str:
    """A byte count for people: '512 bytes', '3.0 KiB', ..., '2.0 GiB', '48.0 TiB'."""
    if nbytes < 1024:
        return f"{nbytes} bytes"
    power = min(int(math.log(nbytes, 1024)), 6)
    return f"{nbytes / 1024**power:.1f} {'KMGTPE'[power - 1]}iB"


def over_limit(path, what: str, nbytes: int, max_bytes: int, hint: str | None = LIMIT_HINT) -> MeshError:
    """The MeshError for input over the size limit; ``what`` says what is too big, with {} for
    its size; ``hint`` (in parentheses at the end) what to do, or None. Sizes that round alike
    are given in bytes."""
    size, limit = size_text(nbytes), size_text(max_bytes)
    if size == limit:
        size, limit = f"{nbytes} bytes", f"{max_bytes} bytes"
    return MeshError(f"{path}: {what.format(size)}, over the {limit} input limit{_hinted(hint)}")


def _hinted(hint: str | None) -> str:
    return f" ({hint})" if hint else ""


def file_kind(info: os.stat_result) -> str:
    """What a stat describes, for messages: 'a regular file', 'a directory', 'a pipe (FIFO)', ..."""
    if stat.S_ISREG(info.st_mode):
        return "a regular file"
    return next((kind for test, kind in _KINDS if test(info.st_mode)), "not a regular file")


def check_file(path: pathlib.Path, max_bytes: int, hint: str | None = LIMIT_HINT) -> os.stat_result:
    """The file's stat; a MeshError unless it exists and, if a regular file, holds at most
    ``max_bytes`` (``hint``: see over_limit)."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise MeshError(f"{path}: no such file") from None
    except OSError as error:
        raise MeshError(f"{path}: cannot read it ({error.strerror or error})") from None
    if stat.S_ISREG(info.st_mode) and info.st_size > max_bytes:
        raise over_limit(path, "the file is {}", info.st_size, max_bytes, hint)
    return info


def read_bytes(path: pathlib.Path, max_bytes: int = DEFAULT_MAX_INPUT_BYTES, hint: str | None = LIMIT_HINT,
               sniff=None) -> bytes:
    """The whole file, at most ``max_bytes`` of it; a missing, unreadable or larger file is a
    MeshError naming it (``hint``: see over_limit). Pipes and devices are read too, but never
    past the limit; there, ``sniff(head, piece)`` (the first bytes read, up to 64 of them, and
    the latest piece) may return why they cannot be the expected format, which stops the read
    with that reason."""
    info = check_file(path, max_bytes, hint)
    streamed = not stat.S_ISREG(info.st_mode)
    # A regular file in one read of its size; anything else (or a file that grows) in pieces.
    # Never read(max_bytes): CPython allocates the whole request first.
    size = min(0 if streamed else info.st_size, max_bytes) + 1
    chunks, total, head = [], 0, b""
    try:
        with open(path, "rb") as f:
            while chunk := f.read(size):
                chunks.append(chunk)
                total += len(chunk)
                # /dev/zero or /dev/urandom named as a mesh: refused at once, not after gigabytes.
                head = head if len(head) >= 64 else (head + chunk)[:64]
                if streamed and sniff is not None and (reason := sniff(head, chunk)):
                    raise MeshError(f"{path}: {reason}")
                if total > max_bytes:
                    raise MeshError(f"{path}: the file holds more than the {size_text(max_bytes)} input "
                                    f"limit{_hinted(hint)}")
                size = min(_PIECE, max_bytes + 1 - total)
    except FileNotFoundError:
        raise MeshError(f"{path}: no such file") from None
    except OSError as error:
        raise MeshError(f"{path}: cannot read it ({error.strerror or error})") from None
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)


def text_sniff(kind: str):
    """A ``sniff`` for read_bytes: a text format (``kind``, e.g. 'OBJ') never holds a NUL byte."""
    return lambda head, piece: f"not an {kind} file (it holds a NUL byte, and {kind} is text)" if b"\0" in piece else None


def quoted(text: str, limit: int = 40) -> str:
    """repr(text), cut to about ``limit`` characters: file text quoted in a one-line message."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"


def one_line(text: str, limit: int = 200) -> str:
    """An error's text for a one-line message: newlines folded, cut to about ``limit``."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit] + "..."


def numbers(tokens: list, dtype, describe) -> np.ndarray:
    """The tokens as a float64 or int64 array; the first token that is no such number (or an
    integer beyond int64) gives a MeshError with the message ``describe(k, quoted(token))``."""
    try:
        return np.array(tokens, dtype=dtype)
    except (ValueError, OverflowError):
        pass
    # numpy refused some token: convert them one by one, as Python reads numbers.
    values = []
    for k, tok in enumerate(tokens):
        try:
            value = float(tok) if dtype is np.float64 else int(tok)
        except ValueError:
            raise MeshError(describe(k, quoted(tok))) from None
        if dtype is not np.float64 and not _INT64.min <= value <= _INT64.max:
            raise MeshError(f"{describe(k, quoted(tok))} (beyond the 64-bit integer range)")
        values.append(value)
    return np.array(values, dtype=dtype)


def floats(path, tokens: list, what) -> np.ndarray:
    """The tokens as float64; ``what(k)`` names token k's place in an error."""
    return numbers(tokens, np.float64, lambda k, tok: f"{path}: {what(k)}: cannot read {tok} as a number")


def write_text_mesh(path: pathlib.Path, head: str, vertex_format: str, face_format: str,
                    X: np.ndarray, F: np.ndarray) -> None:
    """``head``, then one line per vertex (x, y) and per triangle (a, b, c), ASCII, LF."""
    # repr gives the shortest string that reads back as the same float64.
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(head)
        f.write("\n".join(map(vertex_format.format, *X.T.tolist())))
        f.write("\n")
        f.write("\n".join(map(face_format.format, *F.T.tolist())))
        f.write("\n")


def fan_triangles(path, corners: np.ndarray, counts: np.ndarray, where=None) -> tuple[np.ndarray, np.ndarray | None]:
    """Faces of 3 or more corners (``corners`` flat int64, ``counts`` per face) -> (triangles
    (m, 3) int64, the face of each triangle or None where every face is a triangle). A face of
    k corners c0 ... c(k-1) becomes the fan (c0, cj, cj+1), j = 1 ... k-2: a rule of the file's
    listing alone, so two files that list the same faces split them alike (a pair's source
    then checks that no fan folds: :func:`check_fans`). ``where(t)`` names face t in errors."""
    counts = np.asarray(counts, dtype=np.int64)
    small = counts < 3
    if small.any():
        t = int(np.argmax(small))
        place = where(t) if where else f"face {t}"
        raise MeshError(f"{path}: {place} has {int(counts[t])} vertices; a face needs at least 3")
    corners = np.asarray(corners, dtype=np.int64)
    if (counts == 3).all():
        return corners.reshape(-1, 3), None
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(len(counts)), counts - 2)
    j = np.arange(len(face)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2)
    first = starts[face]
    F = np.stack([corners[first], corners[first + j + 1], corners[first + j + 2]], axis=1)
    return F, face


def check_fans(path, X: np.ndarray, F: np.ndarray, face_of: np.ndarray | None) -> list[str]:
    """The fans of a mesh's polygons (:func:`fan_triangles`) in its positions ``X``: a MeshError
    naming the first face whose fan folds (triangles of both orientations, or of no area: a
    face that is not convex seen from its first corner); else the note on what was split."""
    if face_of is None:
        return []
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    split = np.bincount(face_of) > 1
    faces = int(split.sum())
    positive = np.bincount(face_of, weights=area > 0, minlength=len(split))
    negative = np.bincount(face_of, weights=area < 0, minlength=len(split))
    size = np.bincount(face_of, minlength=len(split))
    folds = split & ~((positive == size) | (negative == size))
    if folds.any():
        t = int(np.argmax(folds))
        raise MeshError(f"{path}: face {t} ({int(size[t]) + 2} corners) is not convex seen from its first corner: "
                        f"split into a fan from there, it folds; {TRIANGULATE_HINT}")
    return [f"{path}: {faces} face(s) of more than 3 corners split into {int(size[split].sum())} triangles "
            f"(a fan from each face's first corner)"] if faces else []
