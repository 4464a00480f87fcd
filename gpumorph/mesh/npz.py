"""The ``.npz`` pair file: keys ``source`` (n, 2), ``target`` (n, 2), ``triangles`` (m, 3)."""
from __future__ import annotations

import pathlib
import zipfile

import numpy as np

from gpumorph.errors import MeshError

PAIR_KEYS = ("source", "target", "triangles")


def read_npz(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three arrays as stored (validation is MeshPair's); never unpickles anything."""
    if not path.exists():
        raise MeshError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in PAIR_KEYS if k not in data.files]
            if missing:
                raise MeshError(
                    f"{path}: missing key(s) {', '.join(missing)}; a pair file holds source (n, 2), "
                    f"target (n, 2) and triangles (m, 3)"
                )
            return data["source"], data["target"], data["triangles"]
    except MeshError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as error:
        raise MeshError(f"{path}: cannot read it as a .npz pair ({error})") from None


def write_npz(path: pathlib.Path, source: np.ndarray, target: np.ndarray, triangles: np.ndarray) -> None:
    """The pair's three arrays, uncompressed, under their keys."""
    # Through a file object: np.savez appends ".npz" to names that lack it in lower case.
    with open(path, "wb") as f:
        np.savez(f, source=source, target=target, triangles=triangles)
