"""Object File Format: OFF and its colour/normal variants; faces of more than 3 corners are split
into fans (files.fan_triangles)."""
from __future__ import annotations

import re

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import fan_triangles, floats, numbers, quoted, write_text_mesh

_OFF_HEADERS = ("OFF", "COFF", "NOFF", "CNOFF", "STOFF", "STCOFF", "STNOFF")


def read_off(path, data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices (n, 3) float64, triangles (m, 3) int64, the face of each triangle or None
    where all faces are triangles), in file order."""
    text = data.decode("utf-8-sig", errors="replace")
    if "#" in text:
        text = re.sub(r"#[^\n\r]*", "", text)
    lines = [line for line in text.splitlines() if line and not line.isspace()]
    first = lines[0].split() if lines else []
    if not first or not first[0].endswith("OFF"):
        raise MeshError(f"{path}: not an OFF file (the first line must be OFF)")
    if first[0] not in _OFF_HEADERS:
        raise MeshError(f"{path}: unsupported OFF variant {quoted(first[0])}")
    counts, body = first[1:], 1
    if not counts:
        if len(lines) < 2:
            raise MeshError(f"{path}: the vertex and face counts are missing")
        counts, body = lines[1].split(), 2
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (ValueError, IndexError):
        raise MeshError(f"{path}: cannot read the vertex and face counts from {quoted(' '.join(counts))}") from None
    if nv < 0:
        raise MeshError(f"{path}: the vertex count {nv} is negative")
    if nf <= 0:
        raise MeshError(f"{path}: no faces")
    if len(lines) < body + nv + nf:
        raise MeshError(f"{path}: the file ends early: {nv} vertices and {nf} faces announced")
    v_rows = lines[body : body + nv]
    f_rows = lines[body + nv : body + nv + nf]
    # Plain OFF (x y z vertices, "3 a b c" faces, nothing more) as one token stream; anything
    # else (colours, 2D vertices, polygons, junk) is read and reported line by line.
    tokens = "\n".join(lines[body:]).split()
    if len(tokens) == 3 * nv + 4 * nf:
        try:
            values = np.array(tokens, dtype=np.float64)
        except ValueError:
            values = None
        if values is not None:
            X = values[: 3 * nv].reshape(nv, 3)
            faces = values[3 * nv :].reshape(nf, 4)
            # Indices that are no int64 (NaN, 2.5, 1e300) fail the comparison and are reported below.
            with np.errstate(invalid="ignore"):
                F = faces[:, 1:].astype(np.int64)
            if (faces[:, 0] == 3).all() and (F == faces[:, 1:]).all():
                return X, F, None
    return (_off_vertices(path, v_rows), *_off_faces(path, f_rows))


def _off_vertices(path, rows: list[str]) -> np.ndarray:
    coords = []
    for k, row in enumerate(rows):
        parts = row.split()
        if len(parts) < 2:
            raise MeshError(f"{path}: vertex {k} has fewer than 2 coordinates")
        coords.extend(parts[:3] if len(parts) >= 3 else parts[:2] + ["0"])
    return floats(path, coords, lambda i: f"vertex {i // 3}").reshape(-1, 3)


def _off_faces(path, rows: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    corners, counts, face_of_corner = [], [], []
    for t, row in enumerate(rows):
        parts = row.split()
        try:
            count = int(parts[0])
        except ValueError:
            count = None
        if count is None or count < 3:
            shown = parts[0] if len(parts[0]) <= 12 else quoted(parts[0])
            raise MeshError(f"{path}: face {t} has {shown} vertices; a face needs at least 3")
        if len(parts) < 1 + count:
            raise MeshError(f"{path}: face {t} lists fewer than {count} vertex indices")
        corners.extend(parts[1 : 1 + count])
        counts.append(count)
        face_of_corner.extend([t] * count)

    def describe(k, c):
        return f"{path}: face {face_of_corner[k]}: cannot read vertex index {c}"

    return fan_triangles(path, numbers(corners, np.int64, describe), np.array(counts, dtype=np.int64))


def write_off(path, X: np.ndarray, F: np.ndarray, *, what: str) -> None:
    """Vertices (n, 2) with z = 0 and triangles (m, 3); ``what`` goes in the comment."""
    head = f"OFF\n# gpumorph {what} mesh\n{len(X)} {len(F)} 0\n"
    write_text_mesh(path, head, "{!r} {!r} 0", "3 {} {} {}", X, F)
