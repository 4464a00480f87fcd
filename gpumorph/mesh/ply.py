"""Stanford PLY: ASCII and binary (little- or big-endian), any extra elements and properties."""
from __future__ import annotations

import math
import struct

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.files import fan_triangles, quoted, write_text_mesh

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}


def read_ply(path, data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices (n, 2 or 3) float64, triangles (m, 3) int64, the face of each triangle or None
    where all faces are triangles; larger faces are split into fans), in file order."""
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
    corners, counts = _face_lists(face[key])
    return (X, *fan_triangles(path, _face_indices(path, corners, counts), counts))


def _face_lists(faces) -> tuple[np.ndarray, np.ndarray]:
    """(every corner, flat; each face's count) of the faces' vertex index lists: an (m, k) array,
    or a list of lists of different lengths."""
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        return faces.ravel(), np.full(len(faces), faces.shape[1], dtype=np.int64)
    counts = np.array([len(f) for f in faces], dtype=np.int64)
    corners = np.concatenate([np.asarray(f) for f in faces]) if len(faces) else np.zeros(0)
    return corners, counts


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


def _face_indices(path, corners, counts) -> np.ndarray:
    """The faces' corners (flat, any number type; ``counts`` per face) as int64, each an integer."""
    corners = np.asarray(corners)
    if corners.dtype.kind == "f":
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

        def listed(k):  # the vertex list of the face of corner k
            t = int(np.searchsorted(starts, k, side="right")) - 1
            return t, corners[starts[t] : starts[t + 1]].tolist()

        with np.errstate(invalid="ignore"):
            fractional = ~(corners == np.round(corners))  # NaN too; inf is huge
        if fractional.any():
            t, values = listed(int(np.argmax(fractional)))
            raise MeshError(f"{path}: face {t} has a vertex index that is not an integer: {values}")
        huge = np.abs(corners) >= 2.0**63
        if huge.any():
            t, values = listed(int(np.argmax(huge)))
            raise MeshError(f"{path}: face {t} has a vertex index beyond the 64-bit range: {values}")
    return corners.astype(np.int64)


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


def _first_lengths(values: np.ndarray, pos: int, props) -> dict | None:
    """The list lengths of the ASCII record at ``pos`` ({name: length}), or None where it
    cannot be read so (too short, or a length that is no count)."""
    lengths = {}
    for name, _, list_type in props:
        if pos >= len(values):
            return None
        if list_type:
            c = values[pos]
            if not (math.isfinite(c) and 0 <= c <= len(values) and c == int(c)):
                return None
            lengths[name] = int(c)
            pos += 1 + int(c)
        else:
            pos += 1
    return lengths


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
        # Fast path: each list as long in every record as in the first (triangles, quads);
        # checked below, else walk one by one.
        lengths = _first_lengths(values, pos, props) or {}
        width = sum(1 + lengths.get(name, -1) if list_type else 1 for name, _, list_type in props)
        block = values[pos : pos + count * width]
        fast = bool(lengths) == has_list and width > 0 and len(block) == count * width
        if fast and has_list:
            block = block.reshape(count, width)
            col = 0
            for name, _, list_type in props:
                if list_type and not (block[:, col] == lengths[name]).all():
                    fast = False
                col += 1 + lengths[name] if list_type else 1
        if fast:
            block = block.reshape(count, width)
            out, col = {}, 0
            for name, _, list_type in props:
                if list_type:
                    out[name] = block[:, col + 1 : col + 1 + lengths[name]]
                    col += 1 + lengths[name]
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
                    if pos + 1 + c > len(values):
                        raise MeshError(f"{path}: the file ends early, in {elem} {k}")
                    out[name].append(values[pos + 1 : pos + 1 + c])
                    pos += 1 + c
                else:
                    out[name].append(values[pos])
                    pos += 1
        parsed[elem] = {name: _column(out[name], list_type) for name, _, list_type in props}
    return parsed


def _first_binary_lengths(body: bytes, pos: int, props, byte_order: str) -> dict:
    """The list lengths of the binary record at ``pos`` ({name: length}, each at least 1 and
    within the body); {} where it cannot be read so."""
    lengths = {}
    try:
        for name, item, list_type in props:
            if list_type:
                fmt = byte_order + _STRUCT_CODES[list_type]
                (c,) = struct.unpack_from(fmt, body, pos)
                if not (isinstance(c, int) or float(c).is_integer()) or not 1 <= c <= len(body):
                    return {}
                lengths[name] = int(c)
                pos += struct.calcsize(fmt) + int(c) * np.dtype(item).itemsize
            else:
                pos += np.dtype(item).itemsize
    except (struct.error, ValueError, OverflowError):
        return {}
    return lengths


def _binary_elements(path, body: bytes, elements, byte_order: str):
    parsed, pos = {}, 0
    for elem, count, props in elements:
        if not props:
            parsed[elem] = {}
            continue
        # Fast path: each list as long in every record as in the first (triangles, quads)
        lengths = _first_binary_lengths(body, pos, props, byte_order)
        fields = []
        for name, item, list_type in props:
            if list_type:
                fields.append((name + "\0count", byte_order + list_type))
                fields.append((name, byte_order + item, (lengths.get(name, 3),)))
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
            if has_list and not all((records[p[0] + "\0count"] == lengths.get(p[0], 3)).all() for p in props if p[2]):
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
