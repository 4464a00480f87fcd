"""Initial guesses of the iterative solves: key frames (long sequences) and the extrapolation
of the last solutions (frame after frame)."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph.kernels import frame_kernels as FK

# Key frames: at most this rotation (radians, the largest |a_T|) between neighbouring keys, so
# that the interpolation of the keys starts each solve close to its solution.
KEY_ROTATION = 0.6
MIN_KEY_INTERVALS, MAX_KEY_INTERVALS = 4, 64
# The keys each guess interpolates (the nearest, all K + 1 if fewer): V(t) is analytic in t,
# and on the polar vortex (200k triangles, K = 16) the guesses' largest relative residuals are
# 3.8e-3 from 4 keys (cubic), 7.7e-4 from 6 and 1.8e-4 from 8 (benchmarks/bench_guesses.py).
KEY_POINTS = 8  # at most FK.MAX_KEYS
KEY_FIRST_CHECK = 2  # iterations before the first convergence check of a solve from the keys
# Earlier solutions a frame-by-frame guess extrapolates from (History): on the polar vortex
# (200k triangles, 40 frames one at a time, bench_morph.py on the CPU machine) 3 took 11.1 CG
# iterations a frame, 6 take 8.0.
HISTORY_POINTS = 6  # at most FK.MAX_KEYS


def lagrange_weights(t: float, ts) -> list[float]:
    """The weights at t of the Lagrange polynomial through the distinct times ts."""
    return [float(np.prod([(t - tj) / (ti - tj) for tj in ts if tj != ti])) for ti in ts]


def key_weights(t: float, ts: np.ndarray, points: int | None = None) -> tuple[tuple[float, ...], int]:
    """(coefficients, the first key's index) of the guess at t from keys at the evenly spaced
    times ts: the Lagrange weights of the `points` (default KEY_POINTS, at most len(ts)) keys
    nearest t, centred on t's interval where the ends allow; zeros (a zero start) more than one
    key interval outside [0, 1]."""
    K = len(ts) - 1
    h = 1.0 / K
    points = min(KEY_POINTS if points is None else points, K + 1)
    first = int(np.clip(np.floor(t / h) - (points // 2 - 1), 0, K + 1 - points))
    if not -h <= t <= 1.0 + h:
        return (0.0,) * points, first
    return tuple(lagrange_weights(t, ts[first : first + points])), first


def combine_into(rows: wp.array, first: int, coefficients, out: wp.array, frame: int, batch: int) -> None:
    """Frame `frame` of the interleaved float64 array `out` = the sum of coefficient q times
    row first + q of `rows` (at most FK.MAX_KEYS of them)."""
    padded = list(coefficients) + [0.0] * (FK.MAX_KEYS - len(coefficients))
    wp.launch(FK.combine_rows, dim=rows.shape[1],
              inputs=[rows, first, len(coefficients), FK.vec8d(*padded), frame, batch, out], device=out.device)


def key_intervals(angles: np.ndarray) -> int:
    """K, the number of intervals between key frames: the largest rotation |a_T| in steps of at
    most KEY_ROTATION radians, within [MIN_KEY_INTERVALS, MAX_KEY_INTERVALS]."""
    turn = float(np.max(np.abs(angles))) if len(angles) else 0.0
    return int(np.clip(np.ceil(turn / KEY_ROTATION), MIN_KEY_INTERVALS, MAX_KEY_INTERVALS))


class KeyFrames:
    """Solutions (gauge space, untranslated) at the evenly spaced times ts = j / K, j = 0..K,
    the rows of one (K + 1, n) float32 array, and the Lagrange interpolation of the KEY_POINTS
    nearest as an initial guess."""

    def __init__(self, ts: np.ndarray, keys: wp.array):
        if keys.shape[0] != len(ts):
            raise ValueError(f"{len(ts)} key times for {keys.shape[0]} key frames")
        self.ts, self.keys = ts, keys

    def guess_into(self, t: float, out: wp.array, frame: int, batch: int) -> None:
        """Write the guess at t (key_weights) into frame `frame` of the interleaved float64
        array `out`."""
        coefficients, first = key_weights(t, self.ts)
        combine_into(self.keys, first, coefficients, out, frame, batch)


class History:
    """The last (up to HISTORY_POINTS) solutions of frame-by-frame solves (gauge space,
    untranslated), rows of one (HISTORY_POINTS, n) float64 array allocated on first use, for
    the extrapolated guess of the next frame."""

    def __init__(self, n: int, labels: wp.array, zero_shifts: wp.array, device):
        self.n, self.labels, self.zero_shifts, self.device = n, labels, zero_shifts, device
        self._entries: list[tuple[float, int]] = []  # (t, row), oldest first
        self._rows: wp.array | None = None

    def __len__(self) -> int:
        """How many solutions are remembered."""
        return len(self._entries)

    def extrapolation(self, t: float) -> tuple[float, ...] | None:
        """The coefficients of the guess at t, coefficient q for row q: the Lagrange polynomial
        through the most recent m solutions for the largest m whose weights sum to at most 2^m
        in magnitude (an even step ahead of m evenly spaced frames sums to 2^m - 1, which bounds
        how much the solutions' own errors grow), else the nearest solution alone (a remembered
        t: its own solution); None before the first solve."""
        hist = self._entries
        if not hist:
            return None
        c = [0.0] * len(hist)
        ts = [h[0] for h in hist]
        if t not in ts:
            for m in range(len(hist), 1, -1):
                weights = lagrange_weights(t, ts[-m:])
                if sum(abs(w) for w in weights) <= 2.0 ** m:
                    for (_, row), w in zip(hist[-m:], weights):
                        c[row] = w
                    return tuple(c)
        nearest = min(hist, key=lambda h: abs(h[0] - t))  # t itself where remembered
        c[nearest[1]] = 1.0
        return tuple(c)

    def guess_into(self, t: float, out: wp.array, frame: int, batch: int) -> None:
        """Write the guess at t into frame `frame` of the interleaved float64 array `out` (after
        the first solve)."""
        combine_into(self._rows, 0, self.extrapolation(t), out, frame, batch)

    def remember(self, t: float, X: wp.array, frame: int, batch: int) -> None:
        """Keep frame `frame` of the interleaved batch solution X as the solution at t (in the
        oldest solution's row once HISTORY_POINTS are kept)."""
        if any(h[0] == t for h in self._entries):
            return
        if self._rows is None:
            self._rows = wp.zeros((HISTORY_POINTS, self.n), dtype=wp.vec2d, device=self.device)
        row = len(self._entries) if len(self._entries) < HISTORY_POINTS else self._entries.pop(0)[1]
        wp.launch(FK.extract_frame, dim=self.n,
                  inputs=[X, frame, batch, self.labels, self.zero_shifts, self._rows[row]], device=self.device)
        self._entries.append((t, row))
