"""Wavefront OBJ: ``v x y [z [w]]`` and ``f a b c`` lines (1-based or negative indices,
``a/b/c`` forms); everything else is skipped."""
from __future__ import annotations

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import floats, numbers, write_text_mesh


def read_obj(path, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64, triangles (m, 3) int64, 0-based), in file order."""
    text = data.decode("utf-8", errors="replace").replace("\\\n", " ")
    xs, ys, zs, v_lines = [], [], [], []
    corners: list[str] = []
    f_lines: list[int] = []
    f_seen: list[int] = []  # vertices defined before each face, for negative (relative) indices
    for lineno, line in enumerate(text.splitlines(), 1):
        if line[:1] not in ("v", "f"):
            line = line.lstrip()
            if line[:1] not in ("v", "f"):
                continue
        parts = line.split()
        tag = parts[0]
        if tag == "v":
            if len(parts) < 3:
                raise MeshError(f"{path} line {lineno}: vertex {len(xs)} has fewer than 2 coordinates")
            xs.append(parts[1])
            ys.append(parts[2])
            zs.append(parts[3] if len(parts) > 3 else "0")
            v_lines.append(lineno)
        elif tag == "f":
            if len(parts) != 4:
                raise MeshError(
                    f"{path} line {lineno}: face {len(f_lines)} has {len(parts) - 1} vertices; "
                    f"only triangles are supported"
                )
            corners.extend(parts[1:])
            f_lines.append(lineno)
            f_seen.append(len(xs))
    n = len(xs)
    if not f_lines:
        raise MeshError(f"{path}: no faces (f lines)")

    def where(k):
        return f"line {v_lines[k]}, vertex {k}"

    X = np.stack([floats(path, xs, where), floats(path, ys, where), floats(path, zs, where)], axis=1)
    try:
        idx = np.array(corners, dtype=np.int64).reshape(-1, 3)
    except (ValueError, OverflowError):
        # 'a/b/c', 'a//c', 'a/b': the vertex index is the part before the first slash.
        idx = _obj_indices(path, [c.partition("/")[0] for c in corners], f_lines)
    seen = np.array(f_seen, dtype=np.int64)[:, None]
    F = np.where(idx < 0, seen + idx, idx - 1)
    bad = (idx == 0) | (F < 0) | (F >= n)
    if bad.any():
        t, corner = divmod(int(np.argmax(bad)), 3)
        raise MeshError(
            f"{path} line {f_lines[t]}: face {t} refers to vertex {int(idx[t, corner])}, "
            f"but {'OBJ indices start at 1' if idx[t, corner] == 0 else f'the file has {n} vertices'}"
        )
    return X, F


def _obj_indices(path, corners: list, f_lines: list) -> np.ndarray:
    def describe(k, c):
        return f"{path} line {f_lines[k // 3]}: face {k // 3}: cannot read vertex index {c}"

    return numbers(corners, np.int64, describe).reshape(-1, 3)


def write_obj(path, X: np.ndarray, F: np.ndarray, *, what: str) -> None:
    """Vertices (n, 2) with z = 0 and triangles (m, 3), 1-based; ``what`` goes in the comment."""
    head = f"# gpumorph {what} mesh: {len(X)} vertices, {len(F)} triangles\n"
    write_text_mesh(path, head, "v {!r} {!r} 0", "f {} {} {}", X, F + 1)
