"""Frames of an animation: their times, the frame-spec grammar, output paths with ``####``,
the frames the default view fits, the plan of a run and the log record of a finished frame.

Nothing here is sized by the frame count: times are computed when asked for
(:class:`FrameTimes`), and a plan holds the requested frames only, at most :data:`MAX_FRAMES`
of them (an animation may have up to :data:`MAX_COUNT`)."""
from __future__ import annotations

import operator
import os
import re
from collections.abc import Sequence

import numpy as np

from gpumorph.arguments import whole_number
from gpumorph.easing import EASE_NAMES, Ease
from gpumorph.errors import RenderError, UsageError

__all__ = [
    "EASES",
    "MAX_COUNT",
    "MAX_FRAMES",
    "OUTPUT_KINDS",
    "VIEW_FIT_LIMIT",
    "FrameTimes",
    "check_count",
    "describe_error",
    "format_frames",
    "frame_index",
    "frame_path",
    "frame_record",
    "frame_template",
    "frame_times",
    "is_complete",
    "output_kind",
    "parse_frames",
    "plan_frames",
    "requested_frames",
    "unconverged_error",
    "view_frames",
]

EASES = EASE_NAMES  # and cubic:x1,y1,x2,y2; see gpumorph.easing
OUTPUT_KINDS = {".png": "png", ".mp4": "mp4", ".gif": "gif"}
_HASH_RUN = re.compile(r"#+")
_FRAME_PART = re.compile(r"([0-9]+)(?:\s*(?:-|\.\.)\s*([0-9]+)(?:\s*:\s*([0-9]+))?)?")
_FRAMES_FORMS = "a frame (7), a range (0-59 or 0..59, inclusive) or a range with a step (0-59:10)"

# The most frames one run plans (and renders): each holds a plan entry and then its frame
# record until the run ends, about 650 bytes together (645 MiB and 11 s for 1,000,000 frames);
# 1,000,000 frames are 11.5 hours at 24 fps. A longer animation renders in parts (--frames).
MAX_FRAMES = 1_000_000
# The longest animation: up to 2^53 frames every frame number is exact in float64, so each
# t = k / (N - 1) is computed from its own k.
MAX_COUNT = 2**53


def check_count(count: int, what: str | None = None) -> int:
    """``count`` frames of an animation, checked to be 1 to MAX_COUNT (UsageError otherwise);
    ``what`` says where the count came from in the message (default "count N"). A count that
    is not a whole number (a float, a bool, a string) is a UsageError too, not truncated."""
    count = whole_number(count, what or "count", error=UsageError)
    what = what or f"count {count}"
    if count < 1:
        raise UsageError(f"{what} must be at least 1")
    if count > MAX_COUNT:
        raise UsageError(f"{what} makes {count:,} frames, more than the longest animation, {MAX_COUNT:,} "
                         "(2^53; beyond it frame numbers are not exact in float64)")
    return count


def _too_many(requested: int, what: str) -> UsageError:
    return UsageError(f"{what} asks for {requested:,} frames; one run renders at most {MAX_FRAMES:,} (its plan "
                      f"holds about 650 bytes a frame): render a PNG sequence in parts with --frames "
                      f"(e.g. 0-{MAX_FRAMES - 1}, then {MAX_FRAMES}-{2 * MAX_FRAMES - 1}, ...)")


class FrameTimes(Sequence):
    """The t of each frame of an animation, computed when asked for: frame k of N is at
    s = k / (N - 1) (0 for a single frame), eased by ``ease`` (see gpumorph.easing: a name,
    ``cubic:x1,y1,x2,y2`` or a callable; ``smoothstep``, 3 s^2 - 2 s^3, starts and ends at rest).

    A sequence of ``count`` floats that holds no array of them, so a farm task of a long job
    pays for its own frames only. The values are those of ``np.linspace(0, 1, count)`` (then
    eased), bit for bit; ``times[a:b]`` and ``np.asarray(times)`` are float64 arrays.
    """

    def __init__(self, count: int, ease="linear"):
        count = check_count(count)
        self._ease = Ease(ease)  # UsageError for an unknown ease
        self.count, self.ease = count, ease
        # np.linspace's step: its values are k * step, and exactly 1.0 at the end
        self._step = 1.0 / (count - 1) if count > 1 else 0.0

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, index):
        if isinstance(index, slice):
            return self._values(np.arange(*index.indices(self.count), dtype=np.int64))
        k = operator.index(index)
        if k < 0:
            k += self.count
        if not 0 <= k < self.count:
            raise IndexError(f"frame {index} is outside 0-{self.count - 1}")
        return float(self._values(np.array([k], dtype=np.int64))[0])

    def _values(self, frames: np.ndarray) -> np.ndarray:
        s = frames.astype(np.float64) * self._step
        if self.count > 1:
            s[frames == self.count - 1] = 1.0
        return s if self.ease == "linear" else self._ease(s)

    def __array__(self, dtype=None, copy=None):
        values = self[:]
        return values if dtype is None else values.astype(dtype)

    def __eq__(self, other) -> bool:
        if isinstance(other, FrameTimes):
            return (self.count, self.ease) == (other.count, other.ease)
        return NotImplemented

    def __hash__(self) -> int:
        return hash((self.count, self.ease))

    def __repr__(self) -> str:
        return f"FrameTimes({self.count}, {self.ease!r})"


def frame_times(count: int, ease="linear") -> np.ndarray:
    """(count,) float64: every frame's t, as :class:`FrameTimes` computes them."""
    return FrameTimes(count, ease)[:]


# Up to 256 frames (10 s at 25 fps) the default view fits every frame, as exactly as ever, for
# at most the solves of rendering them all; a longer job fits 257 samples, whatever it renders.
VIEW_FIT_LIMIT = 256


def view_frames(count: int):
    """The frames whose boxes the default view (fit every frame) fits: all of them up to
    :data:`VIEW_FIT_LIMIT` frames, else ``VIEW_FIT_LIMIT + 1`` evenly spaced ones, the first
    and the last among them. They depend on ``count`` alone, so every task of a job fits the
    same view and farm chunks fit together."""
    count = int(count)
    if count <= VIEW_FIT_LIMIT:
        return range(count)
    return [i * (count - 1) // VIEW_FIT_LIMIT for i in range(VIEW_FIT_LIMIT + 1)]


def output_kind(output) -> str:
    """``"png"`` (a frame sequence), ``"mp4"`` or ``"gif"``, from the output's extension."""
    extension = os.path.splitext(os.fspath(output))[1].lower()
    if extension not in OUTPUT_KINDS:
        raise UsageError(f"output {os.fspath(output)!r} must end in .png (frames), .mp4 or .gif")
    return OUTPUT_KINDS[extension]


def frame_template(output, count: int) -> str:
    """The frame path template of a PNG output: ``output`` itself where its file name has a run
    of ``#``, else ``_####`` (wider where ``count`` frames need it) inserted before the file
    name's extension. A ``#`` in a folder name is literal: every frame goes to one folder, the
    one named."""
    output = os.fspath(output)
    folder, name = os.path.split(output)
    if _HASH_RUN.search(name):
        return output
    stem, extension = os.path.splitext(name)
    return os.path.join(folder, f"{stem}_{'#' * max(4, len(str(count - 1)))}{extension}")


def frame_path(template, index: int, count: int | None = None) -> str:
    """The path of frame ``index``: each run of ``#`` in the file name becomes the zero-padded
    number (a ``#`` in a folder name stays as it is).

    ``frame_path("frames/frame_####.png", 7) == "frames/frame_0007.png"``; a ``.png`` path
    whose file name has no ``#`` gets ``_####`` (wider where ``count`` needs it) before its
    extension.
    """
    index = whole_number(index, "frame index", error=UsageError)
    if index < 0 or (count is not None and index >= count):
        raise UsageError(f"frame index {index} is out of range"
                         + (f" for {count} frames (valid: 0 to {count - 1})" if count is not None else ""))
    folder, name = os.path.split(frame_template(template, count if count is not None else 1))
    return os.path.join(folder, _HASH_RUN.sub(lambda match: f"{index:0{len(match.group(0))}d}", name))


def frame_index(template, path, count: int) -> int | None:
    """The frame of ``count`` whose path :func:`frame_path` gives ``path`` (the folders compared
    as real paths), or None where ``path`` is no frame of the ``template``."""
    folder, name = os.path.split(frame_template(template, count))
    other_folder, other_name = os.path.split(os.fspath(path))
    if os.path.realpath(folder or os.curdir) != os.path.realpath(other_folder or os.curdir):
        return None
    pieces = _HASH_RUN.split(name)
    match = re.fullmatch("([0-9]+)".join(re.escape(piece) for piece in pieces), other_name)
    if not match:
        return None
    index = int(match.group(1))
    if index < count and os.path.basename(frame_path(template, index, count)) == other_name:
        return index
    return None


def parse_frames(text, count: int, what: str | None = None) -> list[int]:
    """A frame spec -> the sorted, distinct frame indices it names, each in [0, count).

    text: comma-separated parts, each a frame ``7``, an inclusive range ``0-59`` or ``0..59``,
    or an inclusive range with a step ``0-59:10`` (0, 10, ..., 50); e.g. ``"0-9,20..29:3,40"``.
    An iterable of indices is checked against ``count``; None means every frame. More than
    MAX_FRAMES frames is a UsageError before they are listed (``what``, e.g. "--count 5000000",
    says in it where the frames came from).
    """
    count = int(count)
    if text is None:
        if count > MAX_FRAMES:
            raise _too_many(count, what or f"count {count}")
        return list(range(count))
    if not isinstance(text, str):
        indices = set()
        for index in text:
            indices.add(whole_number(index, "a frame index", error=UsageError))
            if len(indices) > MAX_FRAMES:
                raise _too_many(len(indices), what or "frames")
        indices = sorted(indices)
        if indices and (indices[0] < 0 or indices[-1] >= count):
            raise UsageError(f"frame indices must be in 0-{count - 1} (count {count})")
        return indices
    if not text.strip():
        raise UsageError(f"frames {text!r} is empty: give {_FRAMES_FORMS}, comma-separated")
    indices = set()
    for part in text.split(","):
        part = part.strip()
        match = _FRAME_PART.fullmatch(part)
        if not match:
            raise UsageError(f"frames {text!r}: {part!r} is not {_FRAMES_FORMS}")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        step = int(match.group(3)) if match.group(3) is not None else 1
        if step < 1:
            raise UsageError(f"frame range {part!r}: the step must be at least 1")
        if last < first:
            raise UsageError(f"frame range {part!r} runs backwards")
        if last >= count:
            raise UsageError(f"frame {last} in {part!r} is past the last frame, {count - 1} (count {count})")
        frames = range(first, last + 1, step)
        # counted before they are listed: a range of 10^11 frames is refused, not built
        if len(frames) > MAX_FRAMES:
            raise _too_many(len(frames), f"frames {part!r}")
        indices.update(frames)
        if len(indices) > MAX_FRAMES:
            raise _too_many(len(indices), f"frames {text!r}")
    return sorted(indices)


def requested_frames(frames, count: int, what: str | None = None) -> int:
    """How many frames a run of ``count`` frames with the frame spec ``frames`` (see
    :func:`parse_frames`; None: all) renders: a UsageError (``what`` in its message) when over
    MAX_FRAMES, so that a command line refuses them before any work."""
    return count if frames is None and count <= MAX_FRAMES else len(parse_frames(frames, count, what))


def format_frames(indices) -> str:
    """Frame indices -> the shortest spec of single frames and ranges: [0, 1, 2, 5] -> "0-2,5"."""
    indices = sorted({int(index) for index in indices})
    parts = []
    start = 0
    for position in range(1, len(indices) + 1):
        if position == len(indices) or indices[position] != indices[position - 1] + 1:
            first, last = indices[start], indices[position - 1]
            parts.append(str(first) if first == last else f"{first}-{last}")
            start = position
    return ",".join(parts)


def is_complete(path) -> bool:
    """A frame file that exists is complete (frames are renamed into place when written)."""
    try:
        return os.path.isfile(path) and os.path.getsize(path) > 0
    except OSError:
        return False


def plan_frames(output, count: int, frames=None, *, ease: str = "linear", overwrite: bool = False,
                times=None) -> list[dict]:
    """What a run writes: one ``{"frame", "t", "path", "action"}`` per requested frame, in order.
    times: every frame's t (a sequence, e.g. a keyframe FrameTimeline) in place of
    ``FrameTimes(count, ease)``; count is then its length.

    action is ``"skip"`` for a PNG frame that is already there (unless ``overwrite``), else
    ``"render"``. Video outputs (MP4, GIF) hold every frame: ``frames`` must be None, and each
    entry's path is the video. Nothing is rendered or written.
    """
    kind = output_kind(output)
    times = FrameTimes(count, ease) if times is None else times
    count = len(times)
    if kind != "png" and frames is not None:
        raise UsageError(
            f"--frames picks frames of a PNG sequence; an {kind.upper()} holds every frame: "
            "drop --frames, or write frames/frame_####.png"
        )
    indices = parse_frames(frames, count)
    template = frame_template(output, count) if kind == "png" else os.fspath(output)
    plan = []
    for k in indices:
        path = frame_path(template, k, count) if kind == "png" else template
        skip = kind == "png" and not overwrite and is_complete(path)
        plan.append({"frame": k, "t": float(times[k]), "path": path, "action": "skip" if skip else "render"})
    return plan


def frame_record(item: dict, status: str, seconds: float = 0.0, error=None, info: dict | None = None) -> dict:
    """The log entry of a finished frame: frame, t, path, seconds, skipped, status, and where
    known whether its solve converged (``info``: the solve's ``morph.info``) and the error."""
    record = {
        "frame": item["frame"],
        "t": item["t"],
        "path": item["path"],
        "seconds": round(float(seconds), 6),
        "skipped": status == "skipped",
        "status": status,
    }
    if info is not None:
        record["converged"] = bool(info["converged"])
    if error is not None:
        record["error"] = describe_error(error)
    return record


def unconverged_error(info: dict) -> str:
    """The error of a frame whose solve missed its tolerance (``info``: the solve's morph.info)."""
    return (f"the solver did not converge: residual {info['residual']:.3g} after {info['iterations']} iterations, "
            f"tolerance {info['tolerance']:.3g}; --allow-unconverged accepts it")


def describe_error(error) -> str:
    """An error as one line for a frame's log record: an OSError names the frame's own path,
    a UsageError or RenderError is its message, anything else its type and message."""
    if isinstance(error, str):
        return error
    if isinstance(error, OSError) and error.strerror:
        # os.replace names the temporary file first; the frame's own path is the one to show.
        target = error.filename2 if error.filename2 is not None else error.filename
        where = f": {target}" if target is not None else ""
        return f"{error.strerror}{where}"
    text = str(error) or type(error).__name__
    return text if isinstance(error, (RenderError, UsageError)) else f"{type(error).__name__}: {text}"
