"""A block of frames solved together, and the translation that puts each mesh component of a
gauge-space solution in its place."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph.kernels import frame_kernels as FK
from gpumorph.morph.guesses import HISTORY_POINTS, KEY_FIRST_CHECK, History, KeyFrames
from gpumorph.solve import DeviceDot, SolveInfo

MASKED_COMPONENTS = 16  # up to this many components, a weighted sum each; beyond, pieces (component_pieces)


def component_pieces(labels: np.ndarray, n_components: int):
    """The vertices sorted by component (stable), cut into pieces of at most ~sqrt(n) that
    never straddle two components: (order, piece_offsets into order, each component's first
    piece and, last, the piece count) as int32 arrays, for the ordered two-stage sums of
    kernels piece_sums and component_totals."""
    labels = np.asarray(labels, dtype=np.int64)
    n = len(labels)
    order = np.argsort(labels, kind="stable")
    sizes = np.bincount(labels, minlength=n_components)
    piece = max(64, int(np.sqrt(n)))
    per_component = np.maximum(1, -(-sizes // piece))
    first = np.concatenate([[0], np.cumsum(per_component)])
    owner = np.repeat(np.arange(n_components), per_component)
    starts = np.concatenate([[0], np.cumsum(sizes)])[:-1][owner] + (np.arange(first[-1]) - first[owner]) * piece
    offsets = np.concatenate([starts, [n]])
    return order.astype(np.int32), offsets.astype(np.int32), first.astype(np.int32)


class Translation:
    """Each component's vertex mean on the straight line from source to target (`centroid`),
    or the anchor vertex on its own (`vertex:K`), for solutions with the gauge vertices at 0.

    source and target are at unit scale, the pair's own coordinates being
    frame = (center, scale) times them plus center: shifts() are at unit scale, placed() in
    the pair's coordinates.

    The component means are summed without float atomics (the same bits in every run): up to
    MASKED_COMPONENTS, one ordered weighted sum per component over 0/1 vertex weights; beyond,
    sums over pieces of the vertices sorted by component, then over each component's pieces."""

    def __init__(self, source: np.ndarray, target: np.ndarray, labels: np.ndarray, n_components: int,
                 anchor_vertex: int | None, device, frame: tuple[np.ndarray, float] = (np.zeros(2), 1.0)):
        self.source, self.target, self.device = source, target, device
        self.center, self.scale = np.asarray(frame[0], dtype=np.float64), float(frame[1])
        self.labels = labels
        self.n_components = n_components
        self.anchor_vertex = anchor_vertex
        counts = np.bincount(labels, minlength=n_components).astype(np.float64)
        self.counts = counts
        self.mean_P = np.stack([np.bincount(labels, source[:, c], n_components) for c in range(2)], 1) / counts[:, None]
        self.mean_Q = np.stack([np.bincount(labels, target[:, c], n_components) for c in range(2)], 1) / counts[:, None]
        self.labels_device = wp.array(labels.astype(np.int32), dtype=wp.int32, device=device)
        self.zero_shifts = wp.zeros(n_components, dtype=wp.vec2d, device=device)
        self.masks = (
            [wp.array((labels == c).astype(np.float64), dtype=wp.float64, device=device) for c in range(n_components)]
            if n_components <= MASKED_COMPONENTS else []
        )
        if not self.masks:
            self.order, self.piece_offsets, self.first_pieces = (
                wp.array(a, dtype=wp.int32, device=device) for a in component_pieces(labels, n_components))

    def shifts(self, t: float, comp_means: np.ndarray, anchor_value: np.ndarray | None) -> np.ndarray:
        """(components, 2): what to add to each component of a solution whose component means
        are comp_means (and anchor vertex anchor_value) to put it in its place at t."""
        shifts = (1.0 - t) * self.mean_P + t * self.mean_Q - comp_means
        k = self.anchor_vertex
        if k is not None:
            goal = (1.0 - t) * self.source[k] + t * self.target[k]
            shifts[self.labels[k]] = goal - anchor_value
        return shifts

    def placed(self, t: float, comp_means: np.ndarray, anchor_value: np.ndarray | None) -> np.ndarray:
        """(components, 2): what to add to scale times a unit-scale solution (see shifts) to put
        it in its place at t, in the pair's own coordinates."""
        return self.scale * self.shifts(t, comp_means, anchor_value) + self.center


class FrameBatch:
    """The state of `size` frames solved at once: a solver for them (sharing the morph's
    matrices, factorization or hierarchy), right-hand side, guess and output buffers.

    rhs(t, out, frame, batch) fills entries v * batch + frame of `out` with b(t)."""

    def __init__(self, size: int, solver, rhs, translation: Translation, history: History | None, n: int, device):
        self.size, self.n, self.device = size, n, device
        self.solver = solver if size == 1 else solver.with_batch(size)
        self._rhs_into, self.translation, self.history = rhs, translation, history
        self.rhs = wp.zeros(n * size, dtype=wp.vec2d, device=device)
        # an iterative solver's guess is written straight into its own iterate (no copy, and
        # n * size vectors fewer); the direct solver takes none
        self.guess = self.solver.x if self.solver.iterative else None
        self.outputs = [wp.zeros(n, dtype=wp.vec2d, device=device) for _ in range(size)]
        tr = translation
        self.sums = wp.zeros(size * tr.n_components, dtype=wp.vec2d, device=device)
        if not tr.masks:
            self.pieces = wp.zeros((len(tr.piece_offsets) - 1) * size, dtype=wp.vec2d, device=device)
        self.component_sums = [wp.zeros(size, dtype=wp.vec2d, device=device) for _ in tr.masks]
        self.dot = DeviceDot(n, device, size)

    def solve_gauge(self, times: list[float], cold: bool = False,
                    keys: KeyFrames | None = None) -> tuple[wp.array, SolveInfo]:
        """The interleaved untranslated solutions at `times`, and the solve's info. cold: keep
        no history, fixed convergence checks, start from zero or from `keys`: the result is a
        function of `times` (and the keys) alone."""
        k = self.size
        for f, t in enumerate(times):
            self._rhs_into(t, self.rhs, f, k)
        guess, first_check = None, None
        if self.solver.iterative:
            if cold and keys is None:
                self.guess.zero_()
                guess = self.guess
            elif cold:
                for f, t in enumerate(times):
                    keys.guess_into(t, self.guess, f, k)
                guess, first_check = self.guess, KEY_FIRST_CHECK
            elif len(self.history):  # extrapolated from the last solutions (after the first)
                for f, t in enumerate(times):
                    self.history.guess_into(t, self.guess, f, k)
                guess = self.guess
        X, info = self.solver.solve(self.rhs, guess=guess, adaptive=not cold, first_check=first_check)
        if self.solver.iterative and not cold:
            for f in range(max(0, k - HISTORY_POINTS), k):
                self.history.remember(times[f], X, f, k)
        return X, info

    def solve(self, times: list[float], cold: bool = False,
              keys: KeyFrames | None = None) -> tuple[list[wp.array], SolveInfo]:
        """V at `times` (see solve_gauge), translated: the batch's own output buffers, and the
        solve's info."""
        k, d, n = self.size, self.device, self.n
        tr = self.translation
        X, info = self.solve_gauge(times, cold, keys)
        n_comp = tr.n_components
        if tr.masks:  # deterministic: one ordered weighted sum per component
            for mask, sums in zip(tr.masks, self.component_sums):
                self.dot.weighted_sum(X, mask, sums)
            totals = np.stack([sums.numpy() for sums in self.component_sums], axis=1)  # (k, n_comp, 2)
        else:  # many components: ordered sums over pieces, then over each component's pieces
            wp.launch(FK.piece_sums, dim=len(self.pieces), inputs=[X, tr.order, tr.piece_offsets, k, self.pieces],
                      device=d)
            wp.launch(FK.component_totals, dim=n_comp * k,
                      inputs=[self.pieces, tr.first_pieces, n_comp, k, self.sums], device=d)
            totals = self.sums.numpy().reshape(k, n_comp, 2)
        means = totals / tr.counts[None, :, None]
        anchor = None
        if tr.anchor_vertex is not None:
            a = tr.anchor_vertex
            anchor = X[a * k : (a + 1) * k].numpy()
        for f, t in enumerate(times):
            shifts = wp.array(tr.placed(t, means[f], None if anchor is None else anchor[f]), dtype=wp.vec2d, device=d)
            wp.launch(FK.place_frame, dim=n, inputs=[X, f, k, tr.labels_device, wp.float64(tr.scale), shifts,
                                                     self.outputs[f]], device=d)
        return self.outputs, info
