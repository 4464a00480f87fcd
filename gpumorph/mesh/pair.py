"""MeshPair: two planar vertex sets over one triangulation, validated on construction, and
its load/save dispatch by file suffix."""
from __future__ import annotations

import os
import pathlib

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import (
    DEFAULT_MAX_INPUT_BYTES,
    MESH_SUFFIXES,
    PAIR_SUFFIXES,
    TRIANGULATE_HINT,
    check_fans,
    checked_max_bytes,
    unknown_suffix,
)
from gpumorph.mesh.formats import compare_meshes, read_mesh, write_mesh
from gpumorph.mesh.npz import read_npz, write_npz
from gpumorph.mesh.validate import bbox_diagonal, validate_pair


class MeshPair:
    """Two planar vertex sets over one triangulation, validated on construction.

    Attributes:
        source: (n, 2) float64, C-contiguous; the vertices at t = 0.
        target: (n, 2) float64, C-contiguous; the vertices at t = 1 (same vertex order).
        triangles: (m, 3) int64, counter-clockwise in the source.
        name: a label (the file stem for loaded pairs) or None.
        notes: human-readable notes on what validation found or changed (an all-clockwise
            source flipped to counter-clockwise, inverted target triangles).
        inverted: (k,) int64, sorted indices of the triangles whose signed area in the target
            is <= 0. Allowed: they are reported, not rejected.

    Raises:
        MeshError: wrong shapes or dtypes, NaN/Inf coordinates, vertex counts that differ,
            no vertices or no triangles, indices out of range, a vertex repeated in a triangle,
            repeated triangles, zero-area source triangles, edges shared by more than two
            triangles, inconsistent orientation, vertices used by no triangle, bowtie vertices
            (triangles at a vertex that form several fans), and a source that overlaps itself
            (a fan turning twice, crossing or overlapping boundaries, a part lying on another).

    The source must be a valid triangulation of a part of the plane, at any scale; the target
    may fold (its inverted triangles are listed). Several connected components are allowed,
    touching or apart.
    """

    def __init__(self, source, target, triangles, *, name: str | None = None):
        P, Q, F, notes, inverted, halves = validate_pair(source, target, triangles)
        self.source: np.ndarray = P
        self.target: np.ndarray = Q
        # read-only: the half-edges sorted by validation describe these triangles
        F.flags.writeable = False
        self.triangles: np.ndarray = F
        self._halves = (F, halves)
        self.name = name
        self.notes: list[str] = notes
        self.inverted: np.ndarray = inverted

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_halves"] = (None, None)  # not worth pickling (farm workers sort their own)
        return state

    def take_halfedges(self):
        """The triangles' HalfEdges as validation sorted them (mesh.halfedges), once, or None
        (already taken, the triangles replaced since, or flipped by validation)."""
        F, halves = getattr(self, "_halves", (None, None))
        self._halves = (None, None)
        return halves if F is self.triangles else None

    @property
    def n_vertices(self) -> int:
        return len(self.source)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @property
    def diameter(self) -> float:
        """The larger bounding-box diagonal of the source and the target."""
        return float(max(bbox_diagonal(self.source), bbox_diagonal(self.target)))

    def __repr__(self) -> str:
        return (
            f"MeshPair(name={self.name!r}, n_vertices={self.n_vertices}, "
            f"n_triangles={self.n_triangles}, inverted={len(self.inverted)})"
        )

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        target_path: str | os.PathLike | None = None,
        *,
        max_bytes: int = DEFAULT_MAX_INPUT_BYTES,
    ) -> "MeshPair":
        """Read a pair: one ``.npz`` file, or two mesh files (.obj, .off, .ply) SRC and DST.

        The two mesh files must list the same triangles (each the same three vertices, in any
        order within the triangle; the source file's order is kept) and the same number of
        vertices. Faces of more corners (quads) are split into fans from their first corner, so
        both files must list such a face from the same corner, and the source's fans must not
        fold (files.check_fans; pair.notes says what was split). Any problem, in reading or in
        validation, is a MeshError whose message starts with the file name(s).

        ``max_bytes`` caps each file's size and what a .npz's arrays inflate to (checked from
        their headers before they are inflated); a ValueError unless a positive integer.
        """
        max_bytes = checked_max_bytes(max_bytes)
        for name, value in (("path", path), ("target_path", target_path)):
            if not isinstance(value, (str, os.PathLike)) and not (name == "target_path" and value is None):
                raise TypeError(f"MeshPair.load: {name} must be a file name (str or os.PathLike), "
                                f"got {type(value).__name__}")
        path = pathlib.Path(path)
        suffix = path.suffix.lower()
        if target_path is None:
            if suffix in PAIR_SUFFIXES:
                P, Q, F = read_npz(path, max_bytes)
                return _construct(cls, P, Q, F, path.stem, f"{path}")
            if suffix in MESH_SUFFIXES:
                raise MeshError(
                    f"{path}: a {suffix} file holds one mesh; give the target mesh file too "
                    f"(SRC DST), or a .npz pair"
                )
            raise unknown_suffix(path)
        target_path = pathlib.Path(target_path)
        if suffix in PAIR_SUFFIXES:
            raise MeshError(f"{path}: a .npz file is a whole pair; give it alone, without {target_path}")
        for p in (path, target_path):
            if p.suffix.lower() not in MESH_SUFFIXES:
                raise unknown_suffix(p, MESH_SUFFIXES)
        P, F, split = read_mesh(path, max_bytes)
        Q, G, target_split = read_mesh(target_path, max_bytes)
        if len(F) != len(G) and (split is None) != (target_split is None):
            polygons = path if target_split is None else target_path
            raise MeshError(f"{path} and {target_path} have different faces: only {polygons} has faces of more "
                            f"than 3 corners; {TRIANGULATE_HINT}, both files alike")
        notes = compare_meshes(path, P, F, target_path, Q, G, split=split is not None or target_split is not None)
        notes += check_fans(path, P, F, split)
        pair = _construct(cls, P, Q, F, f"{path.stem}_to_{target_path.stem}", f"{path}, {target_path}")
        pair.notes[:0] = notes
        return pair

    def save(
        self,
        path: str | os.PathLike,
        target_path: str | os.PathLike | None = None,
        *,
        binary: bool = False,
    ) -> None:
        """Write the pair: one ``.npz`` path, or two mesh paths (.obj, .off, .ply; by suffix).

        Mesh files get z = 0. Coordinates are written with full float64 precision (shortest
        repr), so a save/load round trip is exact. ``binary`` writes PLY files as binary
        little-endian instead of ASCII; other formats ignore it.
        """
        path = pathlib.Path(path)
        suffix = path.suffix.lower()
        if target_path is None:
            if suffix in PAIR_SUFFIXES:
                write_npz(path, self.source, self.target, self.triangles)
                return
            if suffix in MESH_SUFFIXES:
                raise MeshError(
                    f"{path}: a {suffix} file holds one mesh; give a target path too, or a .npz path"
                )
            raise unknown_suffix(path)
        target_path = pathlib.Path(target_path)
        for p in (path, target_path):
            if p.suffix.lower() not in MESH_SUFFIXES:
                raise unknown_suffix(p, MESH_SUFFIXES)
        write_mesh(path, self.source, self.triangles, binary=binary, what="source")
        write_mesh(target_path, self.target, self.triangles, binary=binary, what="target")


def _construct(cls, P, Q, F, name, where):
    """cls(P, Q, F) with ``where`` (the file names) put before any MeshError's message."""
    try:
        return cls(P, Q, F, name=name)
    except MeshError as error:
        raise MeshError(f"{where}: {error}") from None
