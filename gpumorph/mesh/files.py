"""What the readers and writers of every format share: suffixes, reading a file's bytes,
numbers from text tokens, and writing a text mesh."""
from __future__ import annotations

import pathlib

import numpy as np

from gpumorph.errors import MeshError

MESH_SUFFIXES = (".obj", ".off", ".ply")
PAIR_SUFFIXES = (".npz",)


def unknown_suffix(path: pathlib.Path, allowed=PAIR_SUFFIXES + MESH_SUFFIXES) -> MeshError:
    """The MeshError for a file whose suffix is none of ``allowed``."""
    kind = f"'{path.suffix}'" if path.suffix else "(none)"
    return MeshError(f"{path}: unknown file type {kind}; expected {', '.join(allowed)}")


def read_bytes(path: pathlib.Path) -> bytes:
    """The whole file; a missing or unreadable file is a MeshError naming it."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise MeshError(f"{path}: no such file") from None
    except OSError as error:
        raise MeshError(f"{path}: cannot read it ({error.strerror or error})") from None


def numbers(tokens: list, dtype, describe) -> np.ndarray:
    """The tokens as a float64 or int64 array; the first token that is no such number gives a
    MeshError with the message ``describe(k, token)``."""
    try:
        return np.array(tokens, dtype=dtype)
    except ValueError:
        convert = float if dtype is np.float64 else int
        for k, tok in enumerate(tokens):
            try:
                convert(tok)
            except ValueError:
                raise MeshError(describe(k, tok)) from None
        raise


def floats(path, tokens: list, what) -> np.ndarray:
    """The tokens as float64; ``what(k)`` names token k's place in an error."""
    return numbers(tokens, np.float64, lambda k, tok: f"{path}: {what(k)}: cannot read {tok!r} as a number")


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
