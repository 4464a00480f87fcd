"""The frames of a keyframe animation: every keyframe on a frame of its own, easing within each
segment, held keyframes and a ping-pong return, as the t of each frame (a sequence that
render_animation takes in place of FrameTimes)."""
from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np

from gpumorph.easing import Ease
from gpumorph.errors import UsageError
from gpumorph.export.frames import check_count

__all__ = ["FrameTimeline", "timeline_length"]


def timeline_length(count: int, keyframes: int, hold: int = 0, pingpong: bool = False) -> int:
    """How many frames a :class:`FrameTimeline` has: ``count`` frames through the keyframes,
    ``count - 1`` more back with ``pingpong``, and ``hold`` more at each keyframe passed (K of
    them forward, K - 1 more back: the turning keyframe is passed once)."""
    passes = 2 * count - 1 if pingpong else count
    stops = 2 * keyframes - 1 if pingpong else keyframes
    return passes + hold * stops


class FrameTimeline(Sequence):
    """The global t of each frame of an animation through keyframes at ``key_times``.

    count: the frames of one pass from the first keyframe to the last. Keyframe j is frame
    F_j = round(key_times[j] (count - 1)) of the pass (each segment at least one frame step:
    UsageError otherwise), so every keyframe is drawn exactly; frame i of segment j is at
    t = T_j + ease(s) (T_(j+1) - T_j) with s = (i - F_j) / (F_(j+1) - F_j) (for two keyframes,
    the values of FrameTimes(count, ease), bit for bit).
    pingpong: after the last keyframe the pass runs back to the first, without repeating the
    last frame (2 count - 1 frames). hold: each frame at a keyframe is followed by ``hold``
    copies of itself, at both ends too (see :func:`timeline_length`).
    A sequence of floats: len, indexing, slices and np.asarray (float64).
    """

    def __init__(self, count: int, key_times=(0.0, 1.0), ease="linear", hold: int = 0, pingpong: bool = False):
        count, hold = int(count), int(hold)
        T = np.asarray(key_times, dtype=np.float64)
        K = len(T)
        if K < 2:
            raise UsageError(f"a timeline needs at least 2 keyframes, got {K}")
        if count < K:
            raise UsageError(f"count {count} is too few frames for {K} keyframes: give at least {K}")
        if hold < 0:
            raise UsageError(f"hold {hold} must be at least 0")
        check_count(count)
        check_count(timeline_length(count, K, hold, pingpong),
                    f"count {count} with hold {hold}" + (" and pingpong" if pingpong else ""))
        self._ease = Ease(ease)
        self.count, self.key_times, self.ease, self.hold, self.pingpong = count, T, ease, hold, bool(pingpong)
        stops = np.rint(T * (count - 1)).astype(np.int64)
        stops[0], stops[-1] = 0, count - 1
        if np.any(np.diff(stops) < 1):
            j = int(np.flatnonzero(np.diff(stops) < 1)[0])
            raise UsageError(f"count {count}: the segment from keyframe {j} to {j + 1} is too short to get a frame "
                             "step; give more frames or longer durations")
        self.key_positions = stops  # frame of the pass at each keyframe
        # Nothing here is sized by the frame count (a farm task of a long job pays for its own
        # frames): a frame's place in the pass and its t are computed when asked for.
        self._forward = count + hold * K  # frames of the pass forward, holds included
        self._length = self._forward + ((count - 1) + hold * (K - 1) if self.pingpong else 0)

    def _positions(self, frames: np.ndarray) -> np.ndarray:
        """The place in the pass (0..count-1) of each frame index (0 <= k < len)."""
        frames = np.asarray(frames, dtype=np.int64)
        back = frames >= self._forward
        # the way back is the way forward to the last but one position, run backwards
        index = np.where(back, self._length - 1 - frames, frames)
        stops = self.key_positions
        positions = np.empty_like(index)
        for leg, count_stops in ((~back, len(stops)), (back, len(stops) - 1)):
            k = index[leg]
            starts = stops[:count_stops] + self.hold * np.arange(count_stops)  # a keyframe's first frame
            j = np.searchsorted(starts + self.hold, k, side="left")  # keyframes whose copies all lie before k
            inside = (j < count_stops) & (k >= starts[np.minimum(j, count_stops - 1)])
            positions[leg] = np.where(inside, stops[np.minimum(j, count_stops - 1)], k - self.hold * j)
        return positions

    def _pass_times(self, positions: np.ndarray) -> np.ndarray:
        """The t of each place in the pass."""
        T, stops = self.key_times, self.key_positions
        j = np.clip(np.searchsorted(stops, positions, side="right") - 1, 0, len(T) - 2)
        first, last = stops[j], stops[j + 1]
        s = (positions - first).astype(np.float64) * (1.0 / (last - first))
        s[positions == last] = 1.0
        s = s if self.ease == "linear" else self._ease(s)
        times = T[j] + s * (T[j + 1] - T[j])  # 0 + s * 1.0 is s: a pair's FrameTimes
        at_key = np.searchsorted(stops, positions)
        exact = (at_key < len(stops)) & (stops[np.minimum(at_key, len(stops) - 1)] == positions)
        times[exact] = T[at_key[exact]]
        return times

    def job(self) -> dict:
        """What a farm's workers make this timeline again from (JSON), less the ease:
        ``FrameTimeline(**timeline.job(), ease=ease)``."""
        return {"count": self.count, "key_times": [float(t) for t in self.key_times], "hold": self.hold,
                "pingpong": self.pingpong}

    @property
    def keyframe_frames(self) -> list[int]:
        """The frames drawn at a keyframe, holds included, in order."""
        first = self.key_positions + self.hold * np.arange(len(self.key_positions))
        frames = [int(f) + c for f in first for c in range(self.hold + 1)]
        if self.pingpong:  # the way back: the same frames mirrored, less the turning keyframe's
            frames += [self._length - 1 - f for f in reversed(frames[: -(self.hold + 1)])]
        return frames

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, index):
        if isinstance(index, slice):
            return self._pass_times(self._positions(np.arange(*index.indices(len(self)), dtype=np.int64)))
        k = operator.index(index)
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(f"frame {index} is outside 0-{len(self) - 1}")
        return float(self._pass_times(self._positions(np.array([k])))[0])

    def __array__(self, dtype=None, copy=None):
        values = self[:]
        return values if dtype is None else values.astype(dtype)

    def __repr__(self) -> str:
        return (f"FrameTimeline({self.count}, {list(self.key_times)}, {self.ease!r}, hold={self.hold}, "
                f"pingpong={self.pingpong})")
