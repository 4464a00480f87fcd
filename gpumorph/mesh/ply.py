"""Stanford PLY: ASCII and binary (little- or big-endian), any extra elements and properties."""
from __future__ import annotations

import math
import struct

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import TRIANGLES_ONLY, quoted, write_text_mesh

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}


def read_ply(path, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 2 or 3) float64, triangles (m, 3) int64), in file order."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise MeshError(f"{path}: not a PLY file (no 'ply' ... 'end_header' header)")
    body_start = data.find(b"\n", end)
    body_start = len(data) if body_start < 0 else body_start + 1
    fmt, elements = _header(path, data[:end].decode("ascii", errors="replace").splitlines())
    orders = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
    if fmt not in orders:
        raise MeshError(f"{path}: unknown PLY format {'(none given)' if fmt is None else quoted(fmt)}")
    body = data[body_start:]
    if fmt == "ascii":
        try:
            values = np.array(body.split(), dtype=np.float64)
        except ValueError:
            raise MeshError(f"{path}: the PLY body holds something that is not a number") from None
        parsed = _ascii_elements(path, values, elements)
    else:
        parsed = _binary_elements(path, body, elements, orders[fmt])
    kinds = {(elem, name): list_type is not None for elem, _, props in elements for name, _, list_type in props}
    if "vertex" not in parsed:
        raise MeshError(f"{path}: no vertex element")
    vertex = parsed["vertex"]
    if "x" not in vertex or "y" not in vertex:
        raise MeshError(f"{path}: the vertex element has no x and y properties")
    names = ["x", "y"] + (["z"] if "z" in vertex else [])
    for name in names:
        if kinds["vertex", name]:
            raise MeshError(f"{path}: the vertex property {name} is a list, not one number")
    X = np.stack([np.asarray(vertex[name], dtype=np.float64) for name in names], axis=1)
    face = parsed.get("face")
    if face is None:
        raise MeshError(f"{path}: no face element")
    key = "vertex_indices" if "vertex_indices" in face else "vertex_index" if "vertex_index" in face else None
    if key is None or not kinds["face", key]:
        raise MeshError(f"{path}: the face element has no vertex_indices list")
    return X, _face_indices(path, face[key])


def _header(path, lines: list[str]) -> tuple[str | None, list]:
    """The format and [(element, count, [(property, type, list count type or None)])]."""
    fmt = None
    elements: list[tuple[str, int, list]] = []
    for line in lines[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        try:
            if parts[0] == "format":
                fmt = parts[1]
            elif parts[0] == "element":
                elements.append((parts[1], int(parts[2]), []))
            elif parts[0] == "property" and parts[1] == "list":
                elements[-1][2].append((parts[4], _PLY_TYPES[parts[3]], _PLY_TYPES[parts[2]]))
            elif parts[0] == "property":
                elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]], None))
            else:
                raise ValueError
        except (IndexError, KeyError, ValueError):
            raise MeshError(f"{path}: cannot read the PLY header line {quoted(line, 60)}") from None
    for elem, count, props in elements:
        if count < 0:
            raise MeshError(f"{path}: the PLY header gives element {elem} the negative count {count}")
        names = [name for name, _, _ in props]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise MeshError(f"{path}: the PLY element {elem} has property {twice[0]} twice")
    return fmt, elements


def _face_indices(path, indices) -> np.ndarray:
    """The faces' vertex index lists (m, 3) (any number type) as int64, each an integer."""
    indices = np.asarray(indices)
    if indices.dtype.kind == "f":
        with np.errstate(invalid="ignore"):
            fractional = ~(indices == np.round(indices)).all(axis=1)  # NaN too; inf is huge
        if fractional.any():
            t = int(np.argmax(fractional))
            raise MeshError(f"{path}: face {t} has a vertex index that is not an integer: {indices[t].tolist()}")
        huge = (np.abs(indices) >= 2.0**63).any(axis=1)
        if huge.any():
            t = int(np.argmax(huge))
            raise MeshError(f"{path}: face {t} has a vertex index beyond the 64-bit range: {indices[t].tolist()}")
    return indices.astype(np.int64)


def _ends_early(path, elem: str, count: int, need: int, have: int) -> MeshError | None:
    """The MeshError for records that cannot fit: ``count`` of at least ``need`` values (or
    bytes) each, where ``have`` are left."""
    if count * need <= have:
        return None
    return MeshError(f"{path}: the file ends early, in the {elem} element ({count} announced)")


def _list_length(path, elem: str, k: int, c) -> int:
    """A list's length as read (a number of any type): a MeshError unless a count >= 0."""
    if not (math.isfinite(c) and c >= 0 and c == int(c)):
        raise MeshError(f"{path}: {elem} {k} has the list length {c:g}, which is no count")
    return int(c)


def _ascii_elements(path, values: np.ndarray, elements):
    parsed, pos = {}, 0
    for elem, count, props in elements:
        if not props:
            parsed[elem] = {}
            continue
        # Each record holds at least one value per property (a list, its length).
        error = _ends_early(path, elem, count, len(props), len(values) - pos)
        if error:
            raise error
        has_list = any(p[2] for p in props)
        # Fast path: every list of three items (triangles); checked below, else walk one by one.
        width = sum(4 if p[2] else 1 for p in props)
        block = values[pos : pos + count * width]
        fast = len(block) == count * width
        if fast and has_list:
            block = block.reshape(count, width)
            col = 0
            for name, _, list_type in props:
                if list_type and not (block[:, col] == 3).all():
                    fast = False
                col += 4 if list_type else 1
        if fast:
            block = block.reshape(count, width)
            out, col = {}, 0
            for name, _, list_type in props:
                if list_type:
                    out[name] = block[:, col + 1 : col + 4]
                    col += 4
                else:
                    out[name] = block[:, col]
                    col += 1
            parsed[elem] = out
            pos += count * width
            continue
        out = {name: [] for name, _, _ in props}
        for k in range(count):
            for name, _, list_type in props:
                if pos >= len(values):
                    raise MeshError(f"{path}: the file ends early, in {elem} {k}")
                if list_type:
                    c = _list_length(path, elem, k, float(values[pos]))
                    if elem == "face" and name in ("vertex_indices", "vertex_index") and c != 3:
                        raise MeshError(f"{path}: face {k} has {c} vertices; {TRIANGLES_ONLY}")
                    if pos + 1 + c > len(values):
                        raise MeshError(f"{path}: the file ends early, in {elem} {k}")
                    out[name].append(values[pos + 1 : pos + 1 + c])
                    pos += 1 + c
                else:
                    out[name].append(values[pos])
                    pos += 1
        parsed[elem] = {name: _column(out[name], list_type) for name, _, list_type in props}
    return parsed


def _binary_elements(path, body: bytes, elements, byte_order: str):
    parsed, pos = {}, 0
    for elem, count, props in elements:
        if not props:
            parsed[elem] = {}
            continue
        fields = []
        for name, item, list_type in props:
            if list_type:
                fields.append((name + "\0count", byte_order + list_type))
                fields.append((name, byte_order + item, (3,)))
            else:
                fields.append((name, byte_order + item))
        try:
            dtype = np.dtype(fields)
        except (ValueError, TypeError) as error:
            raise MeshError(f"{path}: cannot lay out the PLY element {elem} ({error})") from None
        has_list = any(p[2] for p in props)
        records = None
        if pos + count * dtype.itemsize <= len(body):
            records = np.frombuffer(body, dtype=dtype, count=count, offset=pos)
            if has_list and not all((records[p[0] + "\0count"] == 3).all() for p in props if p[2]):
                records = None
        if records is not None:
            parsed[elem] = {name: records[name] for name, _, _ in props}
            pos += count * dtype.itemsize
            continue
        if not has_list:
            raise MeshError(f"{path}: the file ends early, in the {elem} element")
        # Each record holds at least its numbers and its lists' lengths.
        least = sum(np.dtype(list_type or item).itemsize for _, item, list_type in props)
        error = _ends_early(path, elem, count, least, len(body) - pos)
        if error:
            raise error
        # Slow path: lists of other lengths; walk the records one by one.
        out = {name: [] for name, _, _ in props}
        for k in range(count):
            for name, item, list_type in props:
                try:
                    if list_type:
                        fmt = byte_order + _STRUCT_CODES[list_type]
                        (c,) = struct.unpack_from(fmt, body, pos)
                        c = _list_length(path, elem, k, c)
                        pos += struct.calcsize(fmt)
                        if elem == "face" and name in ("vertex_indices", "vertex_index") and c != 3:
                            raise MeshError(
                                f"{path}: face {k} has {c} vertices; {TRIANGLES_ONLY}"
                            )
                        if pos + c * np.dtype(item).itemsize > len(body):
                            raise struct.error
                        fmt = f"{byte_order}{c}{_STRUCT_CODES[item]}"
                    else:
                        fmt = byte_order + _STRUCT_CODES[item]
                    values = struct.unpack_from(fmt, body, pos)
                    out[name].append(values if list_type else values[0])
                    pos += struct.calcsize(fmt)
                except struct.error:
                    raise MeshError(f"{path}: the file ends early, in {elem} {k}") from None
        parsed[elem] = {name: _column(out[name], list_type) for name, _, list_type in props}
    return parsed


def _column(values: list, list_type):
    """Scalars -> (count,) array; equal-length lists -> (count, k) array; ragged lists stay lists."""
    if not list_type:
        return np.array(values)
    if not values:
        return np.zeros((0, 3))
    if len({len(v) for v in values}) <= 1:
        return np.array(values).reshape(len(values), -1)
    return values


def write_ply(path, X: np.ndarray, F: np.ndarray, *, binary: bool) -> None:
    """Vertices (n, 2) with z = 0 (double) and triangles (m, 3) (uchar-int lists): ASCII, or
    binary little-endian."""
    n, m = len(X), len(F)
    fmt = "binary_little_endian" if binary else "ascii"
    header = (
        f"ply\nformat {fmt} 1.0\ncomment written by gpumorph\n"
        f"element vertex {n}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {m}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    if not binary:
        write_text_mesh(path, header, "{!r} {!r} 0", "3 {} {} {}", X, F)
        return
    vertices = np.zeros(n, dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    vertices["x"], vertices["y"] = X[:, 0], X[:, 1]
    faces = np.empty(m, dtype=[("count", "u1"), ("index", "<i4", (3,))])
    faces["count"] = 3
    faces["index"] = F
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(vertices.tobytes())
        f.write(faces.tobytes())
