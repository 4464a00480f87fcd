"""The ``.npz`` pair file: keys ``source`` (n, 2), ``target`` (n, 2), ``triangles`` (m, 3).

Read member by member with zipfile and numpy's .npy header parser, so that each array's size
is known, and checked against the input limit, before a byte of it is inflated; arrays of
Python objects are refused, never unpickled.
"""
from __future__ import annotations

import lzma
import math
import pathlib
import stat
import struct
import zipfile
import zlib

import numpy as np
from numpy.lib import format as npy_format

from gpumorph.errors import MeshError
from gpumorph.mesh.files import DEFAULT_MAX_INPUT_BYTES, check_file, file_kind, one_line, over_limit, size_text

PAIR_KEYS = ("source", "target", "triangles")

# What zipfile and the .npy header parser raise on damaged or hostile bytes.
_READ_ERRORS = (
    OSError, ValueError, TypeError, EOFError, KeyError, IndexError, OverflowError, RuntimeError,
    NotImplementedError, SyntaxError, struct.error, zlib.error, lzma.LZMAError, zipfile.BadZipFile,
)  # fmt: skip


def read_npz(path: pathlib.Path, max_bytes: int = DEFAULT_MAX_INPUT_BYTES) -> tuple[np.ndarray, ...]:
    """(source, target, triangles) as stored (validation is MeshPair's).

    Raises MeshError: no such file, not a regular file (a zip is read by seeking: a pipe or a
    device such as /dev/zero cannot be one), not a zip of .npy arrays, a key missing, an array
    of objects, or a file or an array over ``max_bytes`` (also all three arrays together).
    """
    info = check_file(path, max_bytes)
    if not stat.S_ISREG(info.st_mode):
        raise MeshError(f"{path}: cannot read it as a .npz pair: it is {file_kind(info)}, and a .npz pair "
                        f"must be a regular file (its zip directory is read from the end)")
    try:
        with zipfile.ZipFile(path) as archive:
            members = _members(path, archive)
            for key, info in members.items():
                if info.file_size > max_bytes:
                    raise over_limit(path, f"{key!r} would inflate to {{}}", info.file_size, max_bytes)
            declared = sum(info.file_size for info in members.values())
            if declared > max_bytes:
                raise over_limit(path, "its arrays would inflate to {} in all", declared, max_bytes)
            arrays, budget = [], max_bytes
            for key in PAIR_KEYS:
                arrays.append(_read_member(path, archive, members[key], key, max_bytes, budget))
                budget -= arrays[-1].nbytes
            return tuple(arrays)
    except MeshError:
        raise
    except _READ_ERRORS as error:
        raise MeshError(f"{path}: cannot read it as a .npz pair ({one_line(error)})") from None


def _members(path, archive: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    names = {info.filename: info for info in archive.infolist()}
    # np.savez stores key.npy; np.load also finds a member named key alone.
    found = {k: names.get(f"{k}.npy", names.get(k)) for k in PAIR_KEYS}
    missing = [k for k in PAIR_KEYS if found[k] is None]
    if missing:
        raise MeshError(
            f"{path}: missing key(s) {', '.join(missing)}; a pair file holds source (n, 2), "
            f"target (n, 2) and triangles (m, 3)"
        )
    return found


def _read_member(path, archive: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, max_bytes: int,
                 budget: int) -> np.ndarray:
    """One array, its .npy header checked before its data is inflated: at most ``max_bytes``
    for it alone and ``budget`` for what is left of the limit."""
    with archive.open(info) as stream:
        version = npy_format.read_magic(stream)
        if version == (1, 0):
            shape, fortran_order, dtype = npy_format.read_array_header_1_0(stream)
        elif version == (2, 0):
            shape, fortran_order, dtype = npy_format.read_array_header_2_0(stream)
        else:
            raise MeshError(f"{path}: {key!r} is a .npy array of version {version}, which is not supported")
        if dtype.hasobject:
            raise MeshError(
                f"{path}: {key!r} holds Python objects (dtype {dtype}); a pair file holds numbers, "
                f"and objects are never unpickled"
            )
        if dtype.itemsize == 0:
            raise MeshError(f"{path}: {key!r} has dtype {dtype}, which holds no values")
        if any(d < 0 for d in shape):
            raise MeshError(f"{path}: {key!r} declares the shape {shape}, with a negative length")
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        if nbytes > max_bytes:
            raise over_limit(path, f"{key!r} would inflate to {{}}", nbytes, max_bytes)
        if nbytes > budget:
            total = max_bytes - budget + nbytes
            raise over_limit(path, "its arrays would inflate to {} or more in all", total, max_bytes)
        data = stream.read(nbytes)
    if len(data) < nbytes:
        raise MeshError(
            f"{path}: {key!r} ends early: {size_text(len(data))} of the {size_text(nbytes)} "
            f"that its shape {shape} announces"
        )
    array = np.frombuffer(data, dtype=dtype, count=count)
    return array.reshape(shape, order="F" if fortran_order else "C")


def write_npz(path: pathlib.Path, source: np.ndarray, target: np.ndarray, triangles: np.ndarray) -> None:
    """The pair's three arrays, uncompressed, under their keys."""
    # Through a file object: np.savez appends ".npz" to names that lack it in lower case.
    with open(path, "wb") as f:
        np.savez(f, source=source, target=target, triangles=triangles)
