"""Morph: everything that does not depend on t is computed once, on one device; then
`vertices(t)` costs one right-hand-side kernel and one solve."""
from __future__ import annotations

import time

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.devices import default_device
from gpumorph.kernels import morph_kernels as MK
from gpumorph.kernels import solver_kernels as SK
from gpumorph.mesh import MeshPair
from gpumorph.solve import SOLVERS, DeviceDot, NormalSystem, make_solver

ANGLE_MODES = ("coherent", "naive")
WEIGHT_MODES = ("uniform", "area")
MAX_LOOPS = 10
MASKED_COMPONENTS = 16  # up to this many components, a weighted sum each; beyond, pieces (component_pieces)
# Key frames (multigrid sequences): at most this rotation (radians, the largest |a_T|) between
# neighbouring keys; cubic interpolation of the keys then starts each frame's solve with a
# residual ~2e-4 of a zero start's (3 pi vortex, 16 keys), 4-5 CG iterations instead of 11.
KEY_ROTATION = 0.6
MIN_KEY_INTERVALS, MAX_KEY_INTERVALS = 4, 64
KEY_FIRST_CHECK = 2  # iterations before the first convergence check of a solve from the keys


def lagrange_weights(t: float, ts) -> list[float]:
    """The weights at t of the Lagrange polynomial through the distinct times ts."""
    return [float(np.prod([(t - tj) / (ti - tj) for tj in ts if tj != ti])) for ti in ts]


class _KeyFrames:
    """Solutions (gauge space, untranslated) at the evenly spaced times ts = j / K, j = 0..K,
    and the cubic Lagrange interpolation of the four nearest as an initial guess."""

    def __init__(self, ts: np.ndarray, arrays: list):
        self.ts, self.arrays = ts, arrays

    def weights(self, t: float):
        """(coefficients, the four arrays) of the guess at t; coefficients zero (a zero start)
        more than one key interval outside [0, 1]."""
        K = len(self.ts) - 1
        h = 1.0 / K
        lo = int(np.clip(np.floor(t / h) - 1, 0, K - 3))
        idx = range(lo, lo + 4)
        arrays = tuple(self.arrays[i] for i in idx)
        if not -h <= t <= 1.0 + h:
            return (0.0, 0.0, 0.0, 0.0), arrays
        ts = self.ts[lo : lo + 4]
        return tuple(lagrange_weights(t, ts)), arrays


def parse_anchor(anchor: str, n_vertices: int) -> int | None:
    """'centroid' -> None; 'vertex:K' -> K (checked against the vertex count)."""
    if anchor == "centroid":
        return None
    if isinstance(anchor, str) and anchor.startswith("vertex:"):
        try:
            k = int(anchor.split(":", 1)[1])
        except ValueError:
            k = -1
        if not 0 <= k < n_vertices:
            raise ValueError(f"anchor {anchor!r}: vertex index must be in 0..{n_vertices - 1}")
        return k
    raise ValueError(f"unknown anchor {anchor!r}: expected 'centroid' or 'vertex:K'")


class _Polar:
    """Per-triangle data that depends on P and Q only, computed by one Warp launch."""

    def __init__(self, pair: MeshPair, device: str):
        m = pair.n_triangles
        self.P = wp.array(pair.source, dtype=wp.vec2d, device=device)
        self.Q = wp.array(pair.target, dtype=wp.vec2d, device=device)
        self.F = wp.array(pair.triangles.astype(np.int32), dtype=wp.vec3i, device=device)
        angle0 = wp.zeros(m, dtype=wp.float64, device=device)
        self.S = wp.zeros(m, dtype=wp.mat22d, device=device)
        self.G = wp.zeros((m, 3), dtype=wp.vec2d, device=device)
        det = wp.zeros(m, dtype=wp.float64, device=device)
        area = wp.zeros(m, dtype=wp.float64, device=device)
        wp.launch(MK.polar_decomposition, dim=m, inputs=[self.P, self.Q, self.F],
                  outputs=[angle0, self.S, self.G, det, area], device=device)
        self.angle0 = angle0.numpy().copy()
        self.source_areas = area.numpy().copy()
        self.det = det.numpy().copy()


def make_report(pair, graph, angles, bfs_pred, det, angle_mode, weight_mode=None) -> dict:
    """What `gpumorph check` prints: components, violations with their dual loops and
    winding numbers, inverted target triangles, notes."""
    violations = topology.find_violations(angles, graph)
    loops = [
        topology.loop_report(pair.source, pair.target, graph, bfs_pred, int(e)) for e in violations[:MAX_LOOPS]
    ]
    sizes = np.bincount(graph.labels, minlength=graph.n_components)
    report = {
        "vertices": int(pair.n_vertices),
        "triangles": int(pair.n_triangles),
        "angles": angle_mode,
        "components": [{"root": int(r), "triangles": int(s)} for r, s in zip(graph.roots, sizes)],
        "angle_range": [float(angles.min()), float(angles.max())],
        "coherent": bool(len(violations) == 0),
        "violations": int(len(violations)),
        "violating_edges": graph.pairs[violations[:1000]].tolist(),
        "loops": loops,
        "inverted": np.flatnonzero(det <= 0).tolist(),
        "notes": list(getattr(pair, "notes", [])),
    }
    if weight_mode is not None:
        report["weights"] = weight_mode
    return report


def check(pair: MeshPair, angles: str = "coherent", device: wp.DeviceLike = None, root: int = 0) -> dict:
    """The report of a Morph without building or factoring its system (cheap at any size)."""
    if angles not in ANGLE_MODES:
        raise ValueError(f"unknown angles {angles!r}: expected one of {', '.join(ANGLE_MODES)}")
    wp.init()
    device = str(wp.get_device(device if device is not None else default_device()))
    polar = _Polar(pair, device)
    graph = topology.dual_graph(pair.triangles)
    a, pred = topology.assign_angles(polar.angle0, graph, angles, root)
    return make_report(pair, graph, a, pred, polar.det, angles)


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


class _Batch:
    """The per-batch-size state of an iterative Morph: a solver for `size` frames at once
    (sharing the matrices and multigrid hierarchy), its right-hand side, guess and output
    buffers."""

    def __init__(self, morph: "Morph", size: int):
        d, n = morph.device, morph.pair.n_vertices
        self.morph, self.size = morph, size
        self.solver = morph.solver if size == 1 else morph.solver.with_batch(size)
        self.rhs = wp.zeros(n * size, dtype=wp.vec2d, device=d)
        self.guess = wp.zeros(n * size, dtype=wp.vec2d, device=d)
        self.outputs = [wp.zeros(n, dtype=wp.vec2d, device=d) for _ in range(size)]
        self.sums = wp.zeros(size * morph.system.n_components, dtype=wp.vec2d, device=d)
        if not morph._component_masks:
            self.pieces = wp.zeros((len(morph._piece_offsets) - 1) * size, dtype=wp.vec2d, device=d)
        self.component_sums = [wp.zeros(size, dtype=wp.vec2d, device=d) for _ in morph._component_masks]
        self.dot = DeviceDot(n, d, size)

    def solve_gauge(self, times: list[float], cold: bool = False, keys: "_KeyFrames | None" = None) -> wp.array:
        """The interleaved untranslated solutions at `times`. cold: ignore and keep no history,
        fixed convergence checks, start from zero or from `keys`: the result is a function of
        `times` (and the keys) alone."""
        m, k, d = self.morph, self.size, self.morph.device
        n = m.pair.n_vertices
        for f, t in enumerate(times):
            m.rhs_device(t, self.rhs, f, k)
        guess, first_check = None, None
        if cold and keys is None:
            self.guess.zero_()
            guess = self.guess
        else:
            guesses = [keys.weights(t) for t in times] if cold else [m._extrapolation(t) for t in times]
            if all(g is not None for g in guesses):
                for f, (coeffs, arrays) in enumerate(guesses):
                    wp.launch(SK.combine4, dim=n, inputs=[wp.vec4d(*coeffs), *arrays, f, k, self.guess], device=d)
                guess = self.guess
            if cold:
                first_check = KEY_FIRST_CHECK
        X = self.solver.solve(self.rhs, guess=guess, adaptive=not cold, first_check=first_check)
        if not cold:
            for f in range(max(0, k - 3), k):
                m._remember(times[f], X, f, k)
        return X

    def solve(self, times: list[float], cold: bool = False, keys: "_KeyFrames | None" = None) -> list[wp.array]:
        """V at `times` (see solve_gauge): the batch's own output buffers."""
        m, k, d = self.morph, self.size, self.morph.device
        n = m.pair.n_vertices
        X = self.solve_gauge(times, cold, keys)
        n_comp = m.system.n_components
        if m._component_masks:  # deterministic: one ordered weighted sum per component
            for mask, sums in zip(m._component_masks, self.component_sums):
                self.dot.weighted_sum(X, mask, sums)
            totals = np.stack([sums.numpy() for sums in self.component_sums], axis=1)  # (k, n_comp, 2)
        else:  # many components: ordered sums over pieces, then over each component's pieces
            wp.launch(SK.piece_sums, dim=len(self.pieces), inputs=[X, m._order, m._piece_offsets, k, self.pieces],
                      device=d)
            wp.launch(SK.component_totals, dim=n_comp * k,
                      inputs=[self.pieces, m._component_pieces, n_comp, k, self.sums], device=d)
            totals = self.sums.numpy().reshape(k, n_comp, 2)
        means = totals / m._counts[None, :, None]
        anchor = None
        if m._anchor_vertex is not None:
            a = m._anchor_vertex
            anchor = X[a * k : (a + 1) * k].numpy()
        for f, t in enumerate(times):
            shifts = wp.array(m._shifts(t, means[f], None if anchor is None else anchor[f]), dtype=wp.vec2d, device=d)
            wp.launch(SK.extract_frame, dim=n, inputs=[X, f, k, m._labels, shifts, self.outputs[f]], device=d)
        return self.outputs


class Morph:
    """As-rigid-as-possible interpolation of a MeshPair with coherent (or naive) angles.

    angles: 'coherent' (Choi & Szymczak's BFS) or 'naive' (a0 in (-pi, pi]);
    weights: 'uniform' (w_T = 1, Alexa 2000) or 'area'; anchor: 'centroid' or 'vertex:K';
    device: a Warp device ('cpu', 'cuda:0'; None picks cuda:0 when present);
    solver: 'auto' (direct on the CPU, amg on CUDA), 'direct', 'cg' or 'amg'; root: the BFS
    root triangle; solver_options: keyword arguments of the iterative solvers (tol, max_iter,
    check_every, graph; sweeps, strength and drop for amg, see
    gpumorph.solve.AMGPreconditioner).
    key_frames (attribute, multigrid only, default True): long sequences start from key frames
    (see frame_sequence).
    """

    def __init__(
        self,
        pair: MeshPair,
        angles: str = "coherent",
        weights: str = "uniform",
        anchor: str = "centroid",
        device: wp.DeviceLike = None,
        solver: str = "auto",
        root: int = 0,
        solver_options: dict | None = None,
    ):
        if angles not in ANGLE_MODES:
            raise ValueError(f"unknown angles {angles!r}: expected one of {', '.join(ANGLE_MODES)}")
        if weights not in WEIGHT_MODES:
            raise ValueError(f"unknown weights {weights!r}: expected one of {', '.join(WEIGHT_MODES)}")
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}: expected one of {', '.join(SOLVERS)}")
        wp.init()
        self.pair = pair
        self.angle_mode, self.weight_mode, self.anchor = angles, weights, anchor
        self._anchor_vertex = parse_anchor(anchor, pair.n_vertices)
        self.device = str(wp.get_device(device if device is not None else default_device()))
        d = self.device
        P, Q, F = pair.source, pair.target, pair.triangles
        n, m = len(P), len(F)
        self.triangles = F
        polar = _Polar(pair, d)
        self._P, self._Q, self._F, self._S, self._G = polar.P, polar.Q, polar.F, polar.S, polar.G
        self.angle0, self.source_areas = polar.angle0, polar.source_areas
        self.graph = topology.dual_graph(F)
        self.angles, self._bfs_pred = topology.assign_angles(self.angle0, self.graph, angles, root)
        self._angles = wp.array(self.angles, dtype=wp.float64, device=d)
        weight = np.ones(m) if weights == "uniform" else self.source_areas
        self._w = wp.array(weight, dtype=wp.float64, device=d)

        self.system = NormalSystem(F, self._G.numpy(), weight, n)
        self.solver = make_solver(solver, self.system, d, **(solver_options or {}))
        labels = self.system.labels
        counts = np.bincount(labels, minlength=self.system.n_components).astype(np.float64)
        self._counts = counts
        self._mean_P = np.stack([np.bincount(labels, P[:, c], len(counts)) for c in range(2)], 1) / counts[:, None]
        self._mean_Q = np.stack([np.bincount(labels, Q[:, c], len(counts)) for c in range(2)], 1) / counts[:, None]
        self._labels = wp.array(labels.astype(np.int32), dtype=wp.int32, device=d)
        self._rhs = wp.zeros(n, dtype=wp.vec2d, device=d)
        self._affines = wp.zeros(m, dtype=wp.mat22d, device=d)
        # the corners (3 T + l) at each vertex, grouped by vertex, for the RHS gather
        corners = np.argsort(F.ravel(), kind="stable").astype(np.int32)
        offsets = np.concatenate([[0], np.cumsum(np.bincount(F.ravel(), minlength=n))]).astype(np.int32)
        self._corners = wp.array(corners, dtype=wp.int32, device=d)
        self._corner_offsets = wp.array(offsets, dtype=wp.int32, device=d)
        self._areas = wp.zeros(m, dtype=wp.float64, device=d)
        if self.solver.name != "direct":
            # the iterative solvers start from earlier frames' solutions (gauge space, untranslated)
            self._history: list[tuple[float, wp.array]] = []
            self._spare = [wp.zeros(n, dtype=wp.vec2d, device=d) for _ in range(3)]
            self._batches: dict[int, _Batch] = {}
            self._keys: dict[int, _KeyFrames] = {}  # by the batch size that solved them
            self.key_seconds = 0.0  # time spent solving key frames (part of the setup)
            self._zero_shifts = wp.zeros(len(counts), dtype=wp.vec2d, device=d)
            # component means without atomics: up to MASKED_COMPONENTS, one ordered weighted sum
            # per component over 0/1 vertex weights; beyond, sums over pieces of the vertices
            # sorted by component, then over each component's pieces, in order
            self._component_masks = (
                [wp.array((labels == c).astype(np.float64), dtype=wp.float64, device=d) for c in range(len(counts))]
                if len(counts) <= MASKED_COMPONENTS else []
            )
            if not self._component_masks:
                self._order, self._piece_offsets, self._component_pieces = (
                    wp.array(a, dtype=wp.int32, device=d) for a in component_pieces(labels, len(counts)))
        # long multigrid sequences start each frame from key frames (see frame_sequence)
        self.key_frames = self.solver.name == "amg"
        self.report = make_report(pair, self.graph, self.angles, self._bfs_pred, polar.det, angles, weights)

    # --- per frame ----------------------------------------------------------------------
    def rhs_device(self, t: float, out: wp.array | None = None, frame: int = 0, batch: int = 1) -> wp.array:
        """b(t): wp.array (n,) vec2d on this device (the Morph's own buffer), or into entries
        v * batch + frame of `out` (an interleaved batch)."""
        d = self.device
        out = self._rhs if out is None else out
        wp.launch(MK.frame_affines, dim=len(self.triangles),
                  inputs=[wp.float64(t), self._angles, self._S, self._w], outputs=[self._affines], device=d)
        wp.launch(MK.gather_rhs, dim=self.pair.n_vertices,
                  inputs=[self._corner_offsets, self._corners, self._affines, self._G, frame, batch],
                  outputs=[out], device=d)
        return out

    def _shifts(self, t: float, comp_means: np.ndarray, anchor_value: np.ndarray | None) -> np.ndarray:
        """Per-component translation that puts each component's centroid on its straight
        path (or the anchor vertex on its own)."""
        shifts = (1.0 - t) * self._mean_P + t * self._mean_Q - comp_means
        k = self._anchor_vertex
        if k is not None:
            c = self.system.labels[k]
            goal = (1.0 - t) * self.pair.source[k] + t * self.pair.target[k]
            shifts[c] = goal - anchor_value
        return shifts

    def _extrapolation(self, t: float):
        """The Lagrange polynomial through the last (up to three) solutions, evaluated at t,
        as (coefficients, arrays); the last solution alone where t is far from them; None
        before the first solve."""
        hist = self._history
        if not hist:
            return None
        ts = [h[0] for h in hist]
        if t in ts:
            x = hist[ts.index(t)][1]
            return (1.0, 0.0, 0.0, 0.0), (x,) * 4
        gaps = np.abs(np.diff(ts)) if len(ts) > 1 else np.array([np.inf])
        if len(hist) == 1 or abs(t - ts[-1]) > 4.0 * gaps.max():
            x = hist[-1][1]
            return (1.0, 0.0, 0.0, 0.0), (x,) * 4
        coeffs = lagrange_weights(t, ts)
        arrays = [h[1] for h in hist] + [hist[-1][1]] * (4 - len(hist))
        return tuple(coeffs + [0.0] * (4 - len(coeffs))), tuple(arrays)

    def _remember(self, t: float, X: wp.array, frame: int, batch: int) -> None:
        if any(h[0] == t for h in self._history):
            return
        buffer = self._spare.pop() if len(self._history) < 3 else self._history.pop(0)[1]
        wp.launch(SK.extract_frame, dim=self.pair.n_vertices,
                  inputs=[X, frame, batch, self._labels, self._zero_shifts, buffer], device=self.device)
        self._history.append((t, buffer))

    def _batch(self, size: int) -> "_Batch":
        if size not in self._batches:
            self._batches[size] = _Batch(self, size)
        return self._batches[size]

    def _solve_batch(self, times, cold: bool = False, keys: _KeyFrames | None = None) -> list[wp.array]:
        """V at each of `times` (one batch), solved together: the Morph's own output buffers."""
        batch = self._batch(len(times))
        return batch.solve([float(t) for t in times], cold, keys)

    def key_intervals(self) -> int:
        """K, the number of intervals between key frames: the largest rotation |a_T| in steps
        of at most KEY_ROTATION radians, within [MIN_KEY_INTERVALS, MAX_KEY_INTERVALS]."""
        turn = float(np.max(np.abs(self.angles))) if len(self.angles) else 0.0
        return int(np.clip(np.ceil(turn / KEY_ROTATION), MIN_KEY_INTERVALS, MAX_KEY_INTERVALS))

    def _key_frames_for(self, count: int, size: int) -> _KeyFrames | None:
        """The key frames that a sequence of `count` frames solved `size` at a time starts from,
        or None: key frames off, a direct solver, or a sequence too short to repay their K - 1
        solves (fewer than 2 (K - 1) frames) or whose keys would take more than an eighth of
        the GPU's free memory."""
        if self.solver.name == "direct" or not self.key_frames:
            return None
        K = self.key_intervals()
        if count < 2 * (K - 1):
            return None
        if size not in self._keys:
            device = wp.get_device(self.device)
            if device.is_cuda and (K + 1) * self.pair.n_vertices * 16 > device.free_memory / 8:
                return None
            self._keys[size] = self._solve_keys(K, size)
        return self._keys[size]

    def _solve_keys(self, K: int, size: int) -> _KeyFrames:
        """Key frames at t = j / K: t = 0 and 1 exactly (the source and the target, each
        component's gauge vertex at 0), the others solved `size` at a time from zero."""
        start = time.perf_counter()
        d, n = self.device, self.pair.n_vertices
        ts = np.linspace(0.0, 1.0, K + 1)
        gauge = self.system.gauge[self.system.labels]
        arrays = [None] * (K + 1)
        for j, X in ((0, self.pair.source), (K, self.pair.target)):
            arrays[j] = wp.array(X - X[gauge], dtype=wp.vec2d, device=d)
        batch = self._batch(size)
        interior = list(range(1, K))
        for first in range(0, len(interior), size):
            js = interior[first : first + size]
            times = [float(ts[j]) for j in js]
            X = batch.solve_gauge(times + [times[-1]] * (size - len(js)), cold=True)
            for f, j in enumerate(js):
                arrays[j] = wp.zeros(n, dtype=wp.vec2d, device=d)
                wp.launch(SK.extract_frame, dim=n, inputs=[X, f, size, self._labels, self._zero_shifts, arrays[j]],
                          device=d)
        wp.synchronize_device(d)
        self.key_seconds += time.perf_counter() - start
        return _KeyFrames(ts, arrays)

    def frame_sequence(self, times, indices=None, batch: int | None = None):
        """Yield (k, V) for each frame index k in `indices` (default: all, in order) of the
        sequence `times`; V is a wp.array (n,) vec2d on this device, valid until the next item.

        Iterative solvers solve aligned blocks of `batch` consecutive frames (block k // batch;
        default 8 on CUDA, 1 on the CPU) together, so every bit of a frame depends only on its
        block and on len(times): a farm chunk and a one-process run give identical frames.
        A block starts from zero, or, with multigrid in a sequence of at least 2 (K - 1)
        frames (K = key_intervals()), from the cubic interpolation of K + 1 key frames at
        t = j / K, solved once (`key_frames = False` turns them off).
        """
        times = [float(t) for t in np.asarray(times, dtype=np.float64).ravel()]
        indices = range(len(times)) if indices is None else sorted(int(k) for k in indices)
        if self.solver.name == "direct":
            for k in indices:
                yield k, self.vertices_device(times[k])
            return
        size = batch or (8 if wp.get_device(self.device).is_cuda else 1)
        keys = self._key_frames_for(len(times), size)
        block, solved = None, None
        for k in indices:
            if k // size != block:
                block = k // size
                chunk = times[block * size : (block + 1) * size]
                # a short last block is padded with its last t: one batched solver serves all
                solved = self._solve_batch(chunk + [chunk[-1]] * (size - len(chunk)), cold=True, keys=keys)
            yield k, solved[k - block * size]

    def vertices_device(self, t: float) -> wp.array:
        """V(t) as wp.array (n,) vec2d on this device. The array is reused by the next call
        for solvers that keep their solution on the device: copy it to keep it."""
        t = float(t)
        if self.solver.name == "direct":
            V = self._translate_host(t, self.solver.solve(self.rhs_device(t).numpy()))
            return wp.array(V, dtype=wp.vec2d, device=self.device)
        return self._solve_batch([t])[0]

    def _translate_host(self, t: float, X: np.ndarray) -> np.ndarray:
        labels = self.system.labels
        means = np.stack([np.bincount(labels, X[:, c], len(self._counts)) for c in range(2)], 1)
        means /= self._counts[:, None]
        anchor_value = X[self._anchor_vertex] if self._anchor_vertex is not None else None
        return X + self._shifts(t, means, anchor_value)[labels]

    def vertices(self, t: float) -> np.ndarray:
        """V(t): (n, 2) float64 numpy. Any real t; outside [0, 1] extrapolates."""
        t = float(t)
        if self.solver.name == "direct":
            return self._translate_host(t, self.solver.solve(self.rhs_device(t).numpy()))
        # on the CPU .numpy() is a view of the solver's buffer, which the next frame overwrites
        return self.vertices_device(t).numpy().copy()

    def frames(self, times, batch: int | None = None) -> np.ndarray:
        """V at each t: (k, n, 2) float64 (iterative solvers solve aligned blocks of `batch`
        frames together, as in `frame_sequence`)."""
        return np.stack([V.numpy().copy() for _, V in self.frame_sequence(times, batch=batch)])

    def signed_areas(self, V) -> np.ndarray:
        """Signed area of each triangle for vertex positions V ((n, 2) numpy or wp.array): (m,)."""
        if not isinstance(V, wp.array):
            V = wp.array(np.asarray(V, dtype=np.float64), dtype=wp.vec2d, device=self.device)
        wp.launch(MK.signed_areas, dim=len(self.triangles), inputs=[V, self._F, self._areas], device=self.device)
        return self._areas.numpy().copy()
