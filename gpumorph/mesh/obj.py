"""Wavefront OBJ: ``v x y [z [w]]`` and ``f a b c ...`` lines (1-based or negative indices,
``a/b/c`` forms; faces of more corners split into fans, see files.fan_triangles); everything
else is skipped by the mesh reader. :func:`read_obj_uv` reads the
``vt u v`` texture coordinates the faces refer to (``a/b``, ``a/b/c``), one per vertex."""
from __future__ import annotations

import pathlib

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import (DEFAULT_MAX_INPUT_BYTES, fan_triangles, floats, numbers, read_bytes, text_sniff,
                                  write_text_mesh)


def read_obj(path, data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices (n, 3) float64, triangles (m, 3) int64, 0-based, the face of each triangle or
    None where all faces are triangles), in file order."""
    text = data.decode("utf-8-sig", errors="replace").replace("\\\n", " ")
    xs, ys, zs, v_lines = [], [], [], []
    corners: list[str] = []
    counts: list[int] = []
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
            if len(parts) < 4:
                raise MeshError(f"{path} line {lineno}: face {len(f_lines)} has {len(parts) - 1} vertices; "
                                f"a face needs at least 3")
            corners.extend(parts[1:])
            counts.append(len(parts) - 1)
            f_lines.append(lineno)
            f_seen.append(len(xs))
    n = len(xs)
    if not f_lines:
        raise MeshError(f"{path}: no faces (f lines)")

    def where(k):
        return f"line {v_lines[k]}, vertex {k}"

    X = np.stack([floats(path, xs, where), floats(path, ys, where), floats(path, zs, where)], axis=1)
    counts = np.array(counts, dtype=np.int64)
    face_of_corner = np.repeat(np.arange(len(counts)), counts)
    try:
        idx = np.array(corners, dtype=np.int64)
    except (ValueError, OverflowError):
        # 'a/b/c', 'a//c', 'a/b': the vertex index is the part before the first slash.
        idx = _obj_indices(path, [c.partition("/")[0] for c in corners], f_lines, face_of_corner)
    seen = np.array(f_seen, dtype=np.int64)[face_of_corner]
    corner_vertices = np.where(idx < 0, seen + idx, idx - 1)
    bad = (idx == 0) | (corner_vertices < 0) | (corner_vertices >= n)
    if bad.any():
        k = int(np.argmax(bad))
        t = int(face_of_corner[k])
        raise MeshError(
            f"{path} line {f_lines[t]}: face {t} refers to vertex {int(idx[k])}, "
            f"but {'OBJ indices start at 1' if idx[k] == 0 else f'the file has {n} vertices'}"
        )
    F, face_of = fan_triangles(path, corner_vertices, counts, lambda t: f"line {f_lines[t]}: face {t}")
    return X, F, face_of


def _obj_indices(path, corners: list, f_lines: list, face_of_corner: np.ndarray) -> np.ndarray:
    def describe(k, c):
        t = int(face_of_corner[k])
        return f"{path} line {f_lines[t]}: face {t}: cannot read vertex index {c}"

    return numbers(corners, np.int64, describe)


def read_obj_uv(path, data: bytes) -> np.ndarray | None:
    """The texture coordinates of an OBJ file's vertices: (n, 2) float64 ``(u, v)`` as the file
    has them (v up: v = 0 is the bottom of the image), or None where no face corner names a
    ``vt``. Only per-vertex coordinates are kept: a MeshError where some vertex has corners with
    different (u, v) (a texture seam), a corner without one while others have one, or a ``vt``
    index out of range. Vertices are in file order, as :func:`read_obj` gives them."""
    text = data.decode("utf-8-sig", errors="replace").replace("\\\n", " ")
    us, vs, vt_lines = [], [], []
    n_vertices = 0
    vertex_tokens, uv_tokens, f_lines, f_seen, face_of_corner = [], [], [], [], []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        if tag == "v":
            n_vertices += 1
        elif tag == "vt":
            if len(parts) < 3:  # u alone: v = 0, as the format allows
                parts = [*parts, "0"]
            us.append(parts[1])
            vs.append(parts[2])
            vt_lines.append(lineno)
        elif tag == "f" and len(parts) >= 4:
            for corner in parts[1:]:
                vertex, _, rest = corner.partition("/")
                vertex_tokens.append(vertex)
                uv_tokens.append(rest.partition("/")[0])
                face_of_corner.append(len(f_lines))
            f_lines.append(lineno)
            f_seen.append((n_vertices, len(us)))
    named = [bool(token) for token in uv_tokens]
    if not any(named):
        return None
    face_of_corner = np.array(face_of_corner, dtype=np.int64)

    def face(k):  # "line L: face t" of corner k
        t = int(face_of_corner[k])
        return f"line {f_lines[t]}: face {t}"

    if not all(named):
        k = named.index(False)
        raise MeshError(f"{path} {face(k)} has a corner without a texture coordinate (vt) while other faces "
                        "have them")

    def where(k):
        return f"line {vt_lines[k]}, texture coordinate {k}"

    UV = np.stack([floats(path, us, where), floats(path, vs, where)], axis=1)
    if not np.isfinite(UV).all():
        k = int(np.argmax(~np.isfinite(UV).all(axis=1)))
        raise MeshError(f"{path}: {where(k)} is not finite")
    seen = np.array(f_seen, dtype=np.int64)[face_of_corner]
    corners = _obj_indices(path, vertex_tokens, f_lines, face_of_corner)
    uv_index = _obj_indices(path, uv_tokens, f_lines, face_of_corner)
    vertex = np.where(corners < 0, seen[:, 0] + corners, corners - 1)
    uv = np.where(uv_index < 0, seen[:, 1] + uv_index, uv_index - 1)
    bad = (uv_index == 0) | (uv < 0) | (uv >= len(UV))
    if bad.any():
        k = int(np.argmax(bad))
        why = "OBJ indices start at 1" if uv_index[k] == 0 else f"the file has {len(UV)} texture coordinates"
        raise MeshError(f"{path} {face(k)} refers to texture coordinate {int(uv_index[k])}, but {why}")
    bad = (corners == 0) | (vertex < 0) | (vertex >= n_vertices)
    if bad.any():
        k = int(np.argmax(bad))
        raise MeshError(f"{path} {face(k)} refers to vertex {int(corners[k])}, "
                        f"but {'OBJ indices start at 1' if corners[k] == 0 else f'the file has {n_vertices} vertices'}")
    per_vertex = np.full((n_vertices, 2), np.nan)
    per_vertex[vertex] = UV[uv]
    differ = (per_vertex[vertex] != UV[uv]).any(axis=1)
    if differ.any():
        k = int(np.argmax(differ))
        raise MeshError(f"{path} line {f_lines[int(face_of_corner[k])]}: vertex {int(vertex[k])} has more than one "
                        f"texture coordinate (a seam): only one (u, v) per vertex can be morphed")
    if np.isnan(per_vertex).any():  # a vertex on no face: the pair's validation rejects it
        per_vertex[np.isnan(per_vertex)] = 0.0
    return per_vertex


def load_obj_uv(path, max_bytes: int = DEFAULT_MAX_INPUT_BYTES) -> np.ndarray | None:
    """:func:`read_obj_uv` of the OBJ file at ``path`` (at most ``max_bytes``; MeshError naming
    the file where it is missing, unreadable or bigger)."""
    return read_obj_uv(path, read_bytes(pathlib.Path(path), max_bytes, sniff=text_sniff("OBJ")))


def write_obj(path, X: np.ndarray, F: np.ndarray, *, what: str) -> None:
    """Vertices (n, 2) with z = 0 and triangles (m, 3), 1-based; ``what`` goes in the comment."""
    head = f"# gpumorph {what} mesh: {len(X)} vertices, {len(F)} triangles\n"
    write_text_mesh(path, head, "v {!r} {!r} 0", "f {} {} {}", X, F + 1)
