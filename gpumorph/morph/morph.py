"""Morph: everything that does not depend on t is computed once, on one device; then
`vertices(t)` costs one right-hand-side kernel and one solve."""
from __future__ import annotations

import concurrent.futures
import time
import warnings

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.devices import checked_device, init_quiet
from gpumorph.errors import SolverWarning
from gpumorph.kernels import morph_kernels as MK
from gpumorph.kernels import frame_kernels as FK
from gpumorph.mesh import MeshPair, edge_structure
from gpumorph.mesh.arrays import column_bounds
from gpumorph.morph.batch import FrameBatch, Translation
from gpumorph.morph.checks import (checked_batch, checked_indices, checked_pair, checked_root, checked_time,
                                   checked_times, checked_vertices)
from gpumorph.morph.guesses import History, KeyFrames, key_intervals
from gpumorph.morph.polar import ANGLE_MODES, WEIGHT_MODES, Polar, check_mode, make_report, thinnest_triangle, unit_frame
from gpumorph.signals import held_signals, result_of
from gpumorph.solve import SOLVERS, NormalSystem, make_solver

# V(0) = P and V(1) = Q up to the solver's accuracy (1e-6 of the diameter by default); an error
# over this, visible at 8K (a pixel is 1.3e-4 of the width), means the solve cannot bear the mesh.
ENDPOINT_TOLERANCE = 1e-4


def parse_anchor(anchor: str, n_vertices: int) -> int | None:
    """'centroid' -> None; 'vertex:K' -> K (checked against the vertex count)."""
    if anchor == "centroid":
        return None
    if isinstance(anchor, str) and anchor.startswith("vertex:"):
        try:
            k = int(anchor.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"anchor {anchor!r}: K must be a whole number, a vertex index in "
                             f"0..{n_vertices - 1}") from None
        if not 0 <= k < n_vertices:
            raise ValueError(f"anchor {anchor!r}: vertex index must be in 0..{n_vertices - 1}")
        return k
    raise ValueError(f"unknown anchor {anchor!r}: expected 'centroid' or 'vertex:K'")


def corners_by_vertex(F: np.ndarray, device) -> wp.array:
    """The corners 3 t + l of triangles F (m, 3), grouped by vertex, in increasing order within
    each vertex (a stable sort by F.ravel()): wp.array int32 on `device`, by Warp's stable radix
    sort there, so that on CUDA the host no longer sorts (numpy's stable argsort took 0.06-0.09 s
    at 1M triangles on the CPU machine, and grows with the mesh; not yet timed on a GPU)."""
    flat = F.ravel().astype(np.int32)
    count = len(flat)
    keys = wp.empty(2 * count, dtype=wp.int32, device=device)  # radix_sort_pairs works in the second half
    values = wp.empty(2 * count, dtype=wp.int32, device=device)
    wp.copy(keys, wp.array(flat, dtype=wp.int32, device=device), count=count)
    wp.launch(FK.count_up, dim=count, inputs=[values], device=device)
    wp.utils.radix_sort_pairs(keys, values, count)
    return wp.clone(values[:count])  # not a view: the sort's scratch halves are freed


def _topology(pair, halves, edge_of, angle0, det, angle_mode, weight_mode, root):
    """(graph, angles, report, seconds) of a Morph: the dual graph, its rotation angles, the
    report and the seconds each took (see Morph.__init__, which builds them in a second
    thread)."""
    start = time.perf_counter()
    graph = topology.dual_graph(pair.triangles, halves, edge_of)
    built = time.perf_counter()
    angles, bfs_pred = topology.assign_angles(angle0, graph, angle_mode, root)
    assigned = time.perf_counter()
    report = make_report(pair, graph, angles, bfs_pred, det, angle_mode, weight_mode)
    seconds = {"dual": built - start, "angles": assigned - built, "report": time.perf_counter() - assigned}
    return graph, angles, report, seconds


class Morph:
    """As-rigid-as-possible interpolation of a MeshPair with coherent (or naive) angles.

    angles: 'coherent' (Choi & Szymczak's BFS) or 'naive' (a0 in (-pi, pi]);
    weights: 'uniform' (w_T = 1, Alexa 2000) or 'area'; anchor: 'centroid' or 'vertex:K';
    device: a Warp device ('cpu', 'cuda:0'; None picks cuda:0 when present);
    solver: 'auto' (direct on the CPU, amg on CUDA), 'direct', 'cg' or 'amg'; root: the BFS
    root triangle; solver_options: keyword arguments of the iterative solvers (tol, max_iter,
    check_every, graph; sweeps, strength, drop and hierarchy for amg, see gpumorph.solve.WarpPCG and
    AMGPreconditioner).
    key_frames (attribute, iterative solvers, default True for amg): long sequences start from
    key frames (see frame_sequence).
    info (attribute): the last solve's {"iterations", "residual", "tolerance", "converged"};
    a solve that misses its tolerance also emits gpumorph.SolverWarning, once per Morph.
    endpoint_error (attribute): max |V(0) - P|, |V(1) - Q| over the diameter, checked by two
    solves at construction (a SolverWarning over ENDPOINT_TOLERANCE).
    setup_seconds (attribute): the set-up's pieces in seconds, by the host clock: 'polar',
    'edges', 'L', 'solver' (with the iterative solvers' 'pinned', and for amg 'hier' and
    'upload' within it), 'buffers', 'ends' (the endpoint check); and those built in a second
    thread beside L and the solver, 'dual', 'angles' and 'report', with 'topology_wait', how
    long the set-up then waited for them.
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
        check_mode("angles", angles, ANGLE_MODES)
        check_mode("weights", weights, WEIGHT_MODES)
        check_mode("solver", solver, SOLVERS)
        checked_pair(pair)
        if solver_options is not None and not isinstance(solver_options, dict):
            raise TypeError(f"solver_options must be a dict of keyword arguments, got {type(solver_options).__name__}")
        init_quiet()
        self.pair = pair
        self.angle_mode, self.weight_mode, self.anchor = angles, weights, anchor
        anchor_vertex = parse_anchor(anchor, pair.n_vertices)
        root = checked_root(root, pair.n_triangles)  # assign_angles' check, before any work
        self.device = d = checked_device(device)
        F, n, m = pair.triangles, pair.n_vertices, pair.n_triangles
        self.triangles = F
        # everything below the report works at unit scale (float32 parts of the multigrid
        # would overflow or underflow at 1e+-20); frames are placed back by Translation
        clock = [time.perf_counter()]
        seconds = {}

        def lap(name):  # the host clock's seconds since the last lap (device work may still run)
            clock.append(time.perf_counter())
            seconds[name] = clock[-1] - clock[-2]

        self.center, self.scale = unit_frame(pair.source, pair.target)
        polar = Polar(pair, d, (self.center, self.scale))
        lap("polar")
        self._F, self._S, self._G = polar.F, polar.S, polar.G
        self.angle0, self.source_areas = polar.angle0, polar.source_areas * self.scale**2
        halves = pair.take_halfedges()
        halves = edge_structure(F) if halves is None else halves
        edge_of = halves.edge_ids()
        lap("edges")
        weight = np.ones(m) if weights == "uniform" else self.source_areas
        self._w = wp.array(weight, dtype=wp.float64, device=d)
        # The dual graph, the angles and the report (numpy and scipy on the host) are built in a
        # second thread while this one assembles L and the solver's hierarchy: they share only
        # the half-edges, read by both. A Python loop beside the dual graph's search kept 74 % of
        # its pace on the 2-core CPU machine (BENCHMARKS.md).
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="gpumorph-topology")
        try:
            shape = pool.submit(_topology, pair, halves, edge_of, self.angle0, polar.det, angles, weights, root)
            self.system = NormalSystem(F, self._G.numpy(), weight, n, halves.edges.astype(np.int64, copy=False),
                                       edge_of)
            lap("L")
            self.solver = make_solver(solver, self.system, d, **(solver_options or {}))
            lap("solver")
            self.translation = Translation(polar.P.numpy(), polar.Q.numpy(), self.system.labels,
                                           self.system.n_components, anchor_vertex, d, (self.center, self.scale))
            self._rhs = wp.zeros(n, dtype=wp.vec2d, device=d)
            self._affines = wp.zeros(m, dtype=wp.mat22d, device=d)
            # the corners (3 T + l) at each vertex, grouped by vertex, for the RHS gather
            self._corners = corners_by_vertex(F, d)
            offsets = np.concatenate([[0], np.cumsum(np.bincount(F.ravel(), minlength=n))]).astype(np.int32)
            self._corner_offsets = wp.array(offsets, dtype=wp.int32, device=d)
            self._areas = wp.zeros(m, dtype=wp.float64, device=d)
            lap("buffers")
            self.graph, self.angles, self.report, threaded = result_of(shape)
            lap("topology_wait")
        finally:
            with held_signals():  # joins the second thread: an interruption waits for it
                pool.shutdown(wait=True)
        self._angles = wp.array(self.angles, dtype=wp.float64, device=d)
        # iterative solves of single frames start from the last frames' solutions
        self._history = (History(n, self.translation.labels_device, self.translation.zero_shifts, d)
                         if self.solver.iterative else None)
        self._batches: dict[int, FrameBatch] = {}
        self._keys: dict[int, KeyFrames] = {}  # by the batch size that solved them
        self.key_seconds = 0.0  # time spent solving key frames (part of the setup)
        self.key_frames = self.solver.name == "amg"
        self.info: dict | None = None
        self._warned = False
        self.endpoint_error = self._check_endpoints()
        lap("ends")
        self.setup_seconds = {**seconds, **getattr(self.solver, "setup_seconds", {}), **threaded}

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

    def _batch(self, size: int) -> FrameBatch:
        if size not in self._batches:
            self._batches[size] = FrameBatch(size, self.solver, self.rhs_device, self.translation, self._history,
                                             self.pair.n_vertices, self.device)
        return self._batches[size]

    def _check_endpoints(self) -> float:
        """The largest |V(0) - P| and |V(1) - Q| over the pair's diameter, from two solves; over
        ENDPOINT_TOLERANCE a SolverWarning names the thinnest triangle. No frame counts as
        solved after it (info None, no history)."""
        P, Q = self.pair.source, self.pair.target
        lo, hi = column_bounds(P, Q)
        diameter = max(float(np.linalg.norm(hi - lo)), 1e-300)
        error = 0.0
        for t, goal in ((0.0, P), (1.0, Q)):
            V = self.solve_block([t], cold=True)[0].numpy()
            error = max(error, float(np.abs(V - goal).max()) / diameter)
        if not error <= ENDPOINT_TOLERANCE:
            warnings.warn(f"V(0) and V(1) are {error:.2g} of the mesh diameter off the source and target "
                          f"(the solve cannot bear this mesh){self._thinnest()}", SolverWarning, stacklevel=3)
        self.info = None
        return error

    def _thinnest(self) -> str:
        """Where a failed solve most likely comes from, for its warning: a sliver, if there is one."""
        index, ratio = thinnest_triangle(self.pair.source, self.triangles)
        if ratio >= 1e-6:
            return ""
        return f"; triangle {index} is a sliver, its height {ratio:.1g} of its longest edge in the source"

    def _record(self, info, times) -> None:
        self.info = info.as_dict()
        if not info.converged and not self._warned:
            self._warned = True
            at = f"t = {times[0]:g}" if len(set(times)) == 1 else f"t in [{min(times):g}, {max(times):g}]"
            warnings.warn(
                f"the {self.solver.name} solver did not converge at {at}: relative residual {info.residual:.3g} "
                f"after {info.iterations} iterations, tolerance {info.tolerance:g}{self._thinnest()} "
                "(warned once per Morph; morph.info has each solve's numbers)", SolverWarning, stacklevel=3)

    def solve_block(self, times, cold: bool = False, keys: KeyFrames | None = None) -> list[wp.array]:
        """V at each of `times`, solved together as one block: wp.arrays (n,) vec2d, the Morph's
        own buffers (valid until the next block of the same size). cold: no history, fixed
        convergence checks, from zero or from `keys` (so the bits depend on `times` alone);
        `info` then describes this block's solve."""
        times = [checked_time(t) for t in times]
        outputs, info = self._batch(len(times)).solve(times, cold, keys)
        self._record(info, times)
        return outputs

    def key_intervals(self) -> int:
        """K, the number of intervals between key frames (see gpumorph.morph.guesses)."""
        return key_intervals(self.angles)

    def key_frames_for(self, count: int, size: int) -> KeyFrames | None:
        """The key frames that a sequence of `count` frames solved `size` at a time starts from
        (solved on first use, then kept), or None: key frames off, a direct solver, or a
        sequence too short to repay their K - 1 solves (fewer than 2 (K - 1) frames) or whose
        keys would take more than an eighth of the GPU's free memory."""
        if not (self.solver.iterative and self.key_frames):
            return None
        K = self.key_intervals()
        if count < 2 * (K - 1):
            return None
        if size not in self._keys:
            device = wp.get_device(self.device)
            if device.is_cuda and (K + 1) * self.pair.n_vertices * 8 > device.free_memory / 8:
                return None
            self._keys[size] = self._solve_keys(K, size)
        return self._keys[size]

    def _solve_keys(self, K: int, size: int) -> KeyFrames:
        """Key frames at t = j / K: t = 0 and 1 exactly (the source and the target, each
        component's gauge vertex at 0), the others solved `size` at a time from zero. Kept in
        float32, for half the memory. The rounding dominates a guess's residual on fine even
        meshes (the grid at 1M: 1.7e-3 of ||b|| against 3.3e-6 from float64 keys), but it is
        rough, and the first smoothing sweeps remove it. Float64 keys saved 0.8 iterations a
        block on the grid at 200k and none on the polar mesh (BENCHMARKS.md)."""
        start = time.perf_counter()
        d, n = self.device, self.pair.n_vertices
        ts = np.linspace(0.0, 1.0, K + 1)
        gauge = self.system.gauge[self.system.labels]
        keys = wp.zeros((K + 1, n), dtype=wp.vec2f, device=d)
        for j, X in ((0, self.translation.source), (K, self.translation.target)):
            wp.copy(keys[j], wp.array((X - X[gauge]).astype(np.float32), dtype=wp.vec2f, device=d))
        batch = self._batch(size)
        interior = list(range(1, K))
        tr = self.translation
        for first in range(0, len(interior), size):
            js = interior[first : first + size]
            times = [float(ts[j]) for j in js]
            X, info = batch.solve_gauge(times + [times[-1]] * (size - len(js)), cold=True)
            self._record(info, times)
            for f, j in enumerate(js):
                wp.launch(FK.extract_key, dim=n, inputs=[X, f, size, tr.labels_device, tr.zero_shifts, keys[j]],
                          device=d)
        wp.synchronize_device(d)
        self.key_seconds += time.perf_counter() - start
        return KeyFrames(ts, keys)

    def frame_sequence(self, times, indices=None, batch: int | None = None):
        """Yield (k, V) for each frame index k in `indices` (default: all, in order) of the
        sequence `times`; V is a wp.array (n,) vec2d on this device, valid until the next item,
        and `info` describes the solve of its block.

        Frames are solved in aligned blocks of `batch` consecutive frames (block k // batch;
        default 8 on CUDA, 1 on the CPU), so every bit of a frame depends only on its block and
        on len(times): a farm chunk and a one-process run give identical frames. With an
        iterative solver a block starts from zero, or, with multigrid in a sequence of at least
        2 (K - 1) frames (K = key_intervals()), from the interpolation of the KEY_POINTS (8)
        nearest of K + 1 key frames at t = j / K, solved once (`key_frames = False` turns them
        off).
        `times` is any sequence of floats (len and indexing): only the blocks asked for are read.
        """
        count = len(times)
        indices = checked_indices(indices, count)
        # a block never holds more frames than the sequence: a huge batch allocated its buffers
        size = min(checked_batch(batch) or (8 if wp.get_device(self.device).is_cuda else 1), max(count, 1))
        keys = self.key_frames_for(count, size)
        block, solved = None, None
        for k in indices:
            if k // size != block:
                block = k // size
                chunk = [checked_time(times[j], f"times[{j}]")
                         for j in range(block * size, min((block + 1) * size, count))]
                # a short last block is padded with its last t: one batched solver serves all
                solved = self.solve_block(chunk + [chunk[-1]] * (size - len(chunk)), cold=True, keys=keys)
            yield k, solved[k - block * size]

    def vertices_device(self, t: float) -> wp.array:
        """V(t) as wp.array (n,) vec2d on this device. The array is reused by the next call:
        copy it to keep it."""
        return self.solve_block([checked_time(t)])[0]

    def vertices(self, t: float) -> np.ndarray:
        """V(t): (n, 2) float64 numpy. Any finite real t; outside [0, 1] extrapolates (NaN, inf, a
        bool or a string: an error)."""
        # on the CPU .numpy() is a view of the solver's buffer, which the next frame overwrites
        return self.vertices_device(t).numpy().copy()

    def frames(self, times, batch: int | None = None) -> np.ndarray:
        """V at each t: (k, n, 2) float64 (solved in aligned blocks of `batch` frames, as in
        `frame_sequence`)."""
        times = checked_times(times)
        if len(times) == 0:
            return np.empty((0, self.pair.n_vertices, 2))
        return np.stack([V.numpy().copy() for _, V in self.frame_sequence(times, batch=batch)])

    def signed_areas(self, V) -> np.ndarray:
        """Signed area of each triangle for vertex positions V ((n, 2) numpy or wp.array): (m,)."""
        V = checked_vertices(V, self.pair.n_vertices, self.device)
        wp.launch(MK.signed_areas, dim=len(self.triangles), inputs=[V, self._F, self._areas], device=self.device)
        return self._areas.numpy().copy()
