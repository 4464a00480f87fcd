"""One mesh file in any of the formats, by suffix: read (planar, checked), write, and compare
the source and target files of one pair."""
from __future__ import annotations

import pathlib

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import DEFAULT_MAX_INPUT_BYTES, MESH_SUFFIXES, read_bytes, text_sniff, unknown_suffix
from gpumorph.mesh.obj import read_obj, write_obj
from gpumorph.mesh.off import read_off, write_off
from gpumorph.mesh.ply import read_ply, write_ply

_READERS = {".obj": read_obj, ".off": read_off, ".ply": read_ply}


def _ply_sniff(head: bytes, piece: bytes) -> str | None:
    # Binary PLY holds NUL bytes; its header starts with 'ply' all the same.
    return None if b"ply".startswith(head[:3]) else "not a PLY file (it does not start with 'ply')"


# What a pipe or a device must look like from its first bytes on, by suffix.
_SNIFFS = {".obj": text_sniff("OBJ"), ".off": text_sniff("OFF"), ".ply": _ply_sniff}


def read_mesh(path: pathlib.Path, max_bytes: int = DEFAULT_MAX_INPUT_BYTES
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One mesh file of at most ``max_bytes``: (vertices (n, 2) float64, triangles (m, 3)
    int64, the face of each triangle where some face had more corners, else None), in file
    order. Faces of more corners are split into fans from their first corner
    (files.fan_triangles)."""
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise unknown_suffix(path, MESH_SUFFIXES)
    data = read_bytes(path, max_bytes, sniff=_SNIFFS[path.suffix.lower()])
    X, F, face_of = reader(path, data)
    return planar(path, X), F, face_of


def planar(path: pathlib.Path, X: np.ndarray) -> np.ndarray:
    """(n, 2 or 3) -> (n, 2); a z coordinate must be exactly 0."""
    if X.shape[1] == 3:
        bad = X[:, 2] != 0
        if bad.any():
            v = int(np.argmax(bad))
            raise MeshError(
                f"{path}: vertex {v} has z = {float(X[v, 2])!r}; only planar meshes with z = 0 are supported "
                f"({int(bad.sum())} such vertices)"
            )
    return np.ascontiguousarray(X[:, :2], dtype=np.float64)


def compare_meshes(src, P, F, dst, Q, G, split: bool = False) -> list[str]:
    """Two mesh files of one pair must have the same vertex count and the same triangles;
    returns notes on what differs harmlessly (corner order). ``split``: some faces were split
    into fans (then both files must list each such face from the same corner)."""
    if len(P) != len(Q):
        raise MeshError(f"{src} has {len(P)} vertices but {dst} has {len(Q)}")
    if len(F) != len(G):
        raise MeshError(f"{src} has {len(F)} triangles but {dst} has {len(G)}")
    differ = (np.sort(F, axis=1) != np.sort(G, axis=1)).any(axis=1)
    if differ.any():
        t = int(np.argmax(differ))
        raise MeshError(
            f"{src} and {dst} have different triangles: triangle {t} is {tuple(F[t].tolist())} in {src} "
            f"but {tuple(G[t].tolist())} in {dst} ({int(differ.sum())} triangles differ)"
            + ("; faces of more than 3 corners are split from their first corner, so list each from the same "
               "corner in both files" if split else "")
        )
    reordered = int((F != G).any(axis=1).sum())
    if reordered:
        return [
            f"{reordered} triangles list their vertices in another order in {dst}; "
            f"the order in {src} is kept"
        ]
    return []


def write_mesh(path: pathlib.Path, X: np.ndarray, F: np.ndarray, *, binary: bool, what: str) -> None:
    """Vertices (n, 2) with z = 0 and triangles (m, 3) in the format of ``path``'s suffix;
    ``binary`` applies to PLY only; ``what`` ("source", "target") goes in OBJ/OFF comments."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        write_obj(path, X, F, what=what)
    elif suffix == ".off":
        write_off(path, X, F, what=what)
    else:
        write_ply(path, X, F, binary=binary)
