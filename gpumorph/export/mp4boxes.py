"""The H.264 decoder configuration (the avcC box: profile, level, SPS and PPS) of an MP4 file,
read from its boxes (ISO/IEC 14496-12 and -15) without decoding anything: what chunked
encoding compares before it joins segments without re-encoding."""
from __future__ import annotations

import struct

# the boxes on the way from the top level to the sample description, in order
PATH = (b"moov", b"trak", b"mdia", b"minf", b"stbl", b"stsd")
# a visual sample entry's fixed fields before its child boxes (ISO/IEC 14496-12, 12.1.3)
VISUAL_ENTRY_FIELDS = 78


def _boxes(data: bytes, start: int, end: int):
    """(type, payload start, box end) of each box in data[start:end]."""
    at = start
    while at + 8 <= end:
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        header = 8
        if size == 1 and at + 16 <= end:
            size, header = struct.unpack(">Q", data[at + 8:at + 16])[0], 16
        elif size == 0:
            size = end - at
        if size < header or at + size > end:
            return
        yield kind, at + header, at + size
        at += size


def top_level_box(path, wanted: bytes) -> bytes | None:
    """The whole of the first top-level box `wanted` of a file (seeking past the others)."""
    with open(path, "rb") as f:
        while True:
            header = f.read(8)
            if len(header) < 8:
                return None
            size, kind = struct.unpack(">I4s", header)
            skip = size - 8
            if size == 1:  # a 64-bit size follows: part of the box's header
                header += f.read(8)
                size = struct.unpack(">Q", header[8:16])[0] if len(header) == 16 else 0
                skip = size - 16
            elif size == 0:
                return header + f.read() if kind == wanted else None  # the box runs to the end
            if size < 8 or skip < 0:
                return None
            if kind == wanted:
                return header + f.read(skip)
            f.seek(skip, 1)


def avc_configuration(path) -> bytes | None:
    """The first video track's avcC payload, or None (no H.264 track, or a file not read)."""
    data = top_level_box(path, b"moov")
    if data is None:
        return None
    spans = [(0, len(data))]
    for kind in PATH:
        found = [(start, end) for start0, end0 in spans for k, start, end in _boxes(data, start0, end0) if k == kind]
        if not found:
            return None
        spans = found
    for start, end in spans:  # each track's stsd: version and flags, entry count, entries
        for kind, entry_start, entry_end in _boxes(data, start + 8, end):
            if kind in (b"avc1", b"avc3"):
                for child, child_start, child_end in _boxes(data, entry_start + VISUAL_ENTRY_FIELDS, entry_end):
                    if child == b"avcC":
                        return data[child_start:child_end]
    return None
