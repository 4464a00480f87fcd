"""MorphChain: a morph through K >= 2 keyframes of one triangulation, one ARAP Morph per segment
between consecutive keyframes, on one global time t in [0, 1], with rotation angles that add up
across the keyframes."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph.easing import Ease
from gpumorph.errors import MeshError, UsageError
from gpumorph.mesh import MeshPair
from gpumorph.morph.checks import checked_batch, checked_indices, checked_time, checked_times
from gpumorph.morph.morph import Morph

__all__ = ["MorphChain", "key_times", "load_keyframes"]


def load_keyframes(paths, max_bytes: int | None = None):
    """(keyframes, triangles, pairs) of two or more mesh files (OBJ, OFF, PLY) of one
    triangulation: each consecutive two read and checked as a pair (MeshPair.load, so a
    MeshError names the files); keyframes [(n, 2)], triangles (m, 3), pairs [MeshPair]."""
    paths = [str(path) for path in paths]
    if len(paths) < 2:
        raise UsageError(f"a chain needs at least 2 keyframe files, got {len(paths)}")
    limit = {} if max_bytes is None else {"max_bytes": max_bytes}
    pairs = [MeshPair.load(paths[k], paths[k + 1], **limit) for k in range(len(paths) - 1)]
    return [pairs[0].source] + [pair.target for pair in pairs], pairs[0].triangles, pairs


def key_times(durations, count: int) -> np.ndarray:
    """The global time of each of ``count`` keyframes: (count,) float64 from 0 to 1 exactly.

    durations: None (equal shares: keyframe k at k / (count - 1)) or count - 1 positive finite
    numbers, each segment's share of the whole (any unit: only their ratios count). UsageError
    for a wrong count or a value that is not positive."""
    segments = int(count) - 1
    if segments < 1:
        raise UsageError(f"a chain needs at least 2 keyframes, got {count}")
    if durations is None:
        durations = np.ones(segments)
    durations = np.asarray(durations)
    if durations.dtype.kind not in "iuf":
        raise UsageError(f"durations must be numbers, got {durations.tolist()!r}")
    durations = durations.astype(np.float64).ravel()
    if len(durations) != segments:
        raise UsageError(f"durations: {segments} keyframe interval(s) need {segments} value(s), got {len(durations)}")
    if not np.all(np.isfinite(durations) & (durations > 0)):
        bad = durations[~(np.isfinite(durations) & (durations > 0))][0]
        raise UsageError(f"durations must be positive finite numbers, got {bad:g}")
    # only the ratios count: scaled to at most 1 first, so that huge shares cannot overflow the sum
    ends = np.cumsum(durations / durations.max())
    times = np.concatenate([[0.0], ends / ends[-1]])
    times[-1] = 1.0
    return times


class MorphChain:
    """As-rigid-as-possible motion through K >= 2 keyframes: segment k is the ``Morph`` of
    ``MeshPair(keyframes[k], keyframes[k + 1], triangles)``, all with the same options.

    keyframes: K (n, 2) vertex arrays over ``triangles`` ((m, 3), counter-clockwise in the
    first keyframe; every keyframe but the last is a segment's source, so it must be a valid
    embedding: MeshError naming the keyframe otherwise). durations: None (equal: keyframe k at
    t = k / (K - 1)) or K - 1 positive time shares. ease: a gpumorph.easing spec applied within
    each segment (local time s -> ease(s)); an ease with zero slope at both ends (smoothstep,
    ease-in-out) comes to rest at every keyframe, so the motion passes through a keyframe without
    a jump in velocity (linear keeps each segment's own constant pace, and velocity jumps there).
    morph_options: Morph's keyword arguments (angles, weights, anchor, device, solver, root,
    solver_options), the same for every segment. names: what errors call the keyframes
    (default "keyframe k"; the command line gives their file names).

    Attributes: segments (the Morphs), key_times (K,), triangles, device, keyframe_angles
    (K, m): each triangle's cumulative rotation at each keyframe (0 at the first, then the sum
    of the segments' coherent angles so far, so the chain never unwinds a turn at a keyframe),
    angles (m,): each triangle's largest cumulative turn over the keyframes (the scale of a
    sequential colormap), info (the last solve), endpoint_error (the largest over the segments).

    vertices(t) for t in [0, 1] passes through keyframe k at t = key_times[k] (to the solver's
    accuracy); angles_at(t) is the cumulative angle of each triangle at t, continuous in t.
    """

    def __init__(self, keyframes, triangles, durations=None, ease="linear", *, names=None, **morph_options):
        keyframes = list(keyframes)
        if len(keyframes) < 2:
            raise UsageError(f"a chain needs at least 2 keyframes, got {len(keyframes)}")
        self.key_times = key_times(durations, len(keyframes))
        self.ease = ease
        self._ease = Ease(ease)
        self.names = [str(name) for name in names] if names else [f"keyframe {k}" for k in range(len(keyframes))]
        if len(self.names) != len(keyframes):
            raise UsageError(f"names: {len(keyframes)} keyframes need {len(keyframes)} names, got {len(self.names)}")
        pairs = []
        for k in range(len(keyframes) - 1):
            try:
                pair = MeshPair(keyframes[k], keyframes[k + 1], triangles)
            except MeshError as error:
                raise MeshError(f"{self.names[k]} -> {self.names[k + 1]}: {error}") from None
            if pairs and not np.array_equal(pair.triangles, pairs[0].triangles):
                raise MeshError(f"{self.names[k]} is oriented clockwise where {self.names[0]} is counter-clockwise")
            pairs.append(pair)
        self.pairs = pairs
        self.segments = [Morph(pair, **morph_options) for pair in pairs]
        first = self.segments[0]
        self.triangles, self.device = first.triangles, first.device
        self.n_vertices = first.pair.n_vertices
        turns = np.cumsum([np.zeros(len(self.triangles))] + [s.angles for s in self.segments], axis=0)
        self.keyframe_angles = turns
        self.angles = turns[np.argmax(np.abs(turns), axis=0), np.arange(turns.shape[1])]
        self.endpoint_error = max(s.endpoint_error for s in self.segments)
        self.info: dict | None = None

    # --- time ---------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return len(self.segments)

    def locate(self, t: float) -> tuple[int, float]:
        """(segment, its local time) of global time t: eased within [0, 1], linear beyond the
        chain's ends (extrapolated from the first and the last segment). A keyframe's own time
        starts the segment after it (local time 0; the last keyframe ends the last segment)."""
        t = checked_time(t)
        T = self.key_times
        k = int(np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2))
        s = (t - T[k]) / (T[k + 1] - T[k])
        if t == T[k]:
            s = 0.0
        elif t == T[k + 1]:
            s = 1.0
        if 0.0 <= s <= 1.0:
            s = float(self._ease(s))
        return k, s

    def angles_at(self, t: float) -> np.ndarray:
        """(m,) float64: each triangle's cumulative rotation angle at global time t (what the
        renderer colours by): keyframe_angles[k] + s a_k in segment k at local time s."""
        k, s = self.locate(t)
        return self.keyframe_angles[k] + s * self.segments[k].angles

    # --- frames -------------------------------------------------------------------------
    def vertices_device(self, t: float) -> wp.array:
        """V(t) as wp.array (n,) vec2d on this device (a segment's buffer, reused by its next
        solve: copy it to keep it)."""
        k, s = self.locate(t)
        V = self.segments[k].vertices_device(s)
        self.info = self.segments[k].info
        return V

    def vertices(self, t: float) -> np.ndarray:
        """V(t): (n, 2) float64 numpy."""
        return self.vertices_device(t).numpy().copy()

    def frame_sequence(self, times, indices=None, batch: int | None = None):
        """Yield (k, V) for each frame index k in ``indices`` (default all, ascending) of the
        sequence ``times`` of global times, as Morph.frame_sequence does: frames are taken in
        aligned blocks of ``batch`` consecutive frames (default 8 on CUDA, 1 on the CPU); within
        a block each segment solves its distinct local times together (one batched solve,
        padded to ``batch``, from zero or from its key frames), so a frame's bits depend only on
        its block and on the sequence: a farm chunk equals a one-process run. ``info`` is the
        solve of the segment that gave V. Frames at one time in a block (held frames) share
        one solution."""
        count = len(times)
        indices = checked_indices(indices, count)
        size = min(checked_batch(batch) or (8 if wp.get_device(self.device).is_cuda else 1), max(count, 1))
        block, solved = None, None
        for k in indices:
            if k // size != block:
                block = k // size
                solved = self._solve_chain_block([checked_time(times[j], f"times[{j}]")
                                                  for j in range(block * size, min((block + 1) * size, count))],
                                                 size, count)
            V, info = solved[k - block * size]
            self.info = info
            yield k, V

    def _solve_chain_block(self, chunk, size: int, count: int):
        """[(V, info)] for the global times of one block: each segment's distinct local times
        solved as one cold block of ``size``."""
        located = [self.locate(t) for t in chunk]
        out = [None] * len(chunk)
        for k in sorted({segment for segment, _ in located}):
            morph = self.segments[k]
            local = sorted({s for segment, s in located if segment == k})
            keys = morph.key_frames_for(count, size)
            # at most `size` distinct times (a block has `size` frames), padded with the last
            arrays = morph.solve_block(local + [local[-1]] * (size - len(local)), cold=True, keys=keys)
            info = dict(morph.info) if morph.info is not None else None
            where = {s: arrays[i] for i, s in enumerate(local)}
            for position, (segment, s) in enumerate(located):
                if segment == k:
                    out[position] = (where[s], info)
        return out

    def frames(self, times, batch: int | None = None) -> np.ndarray:
        """V at each global t: (k, n, 2) float64, solved as frame_sequence does."""
        times = checked_times(times)
        if len(times) == 0:
            return np.empty((0, self.n_vertices, 2))
        return np.stack([V.numpy().copy() for _, V in self.frame_sequence(times, batch=batch)])

    def signed_areas(self, V) -> np.ndarray:
        """Signed area of each triangle for vertex positions V ((n, 2) numpy or wp.array): (m,)."""
        return self.segments[0].signed_areas(V)

    # --- what the export and the command line read ----------------------------------------
    @property
    def solver(self):
        return self.segments[0].solver

    @property
    def key_frames(self) -> bool:
        """Whether the segments' iterative solves start long sequences from key frames."""
        return all(s.key_frames for s in self.segments)

    @key_frames.setter
    def key_frames(self, value: bool) -> None:
        for s in self.segments:
            s.key_frames = bool(value)

    @property
    def key_seconds(self) -> float:
        return sum(s.key_seconds for s in self.segments)

    @property
    def reports(self) -> list[dict]:
        """Each segment's Morph.report (the check of its pair of keyframes)."""
        return [s.report for s in self.segments]
