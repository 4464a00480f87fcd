"""Morph: everything that does not depend on t is computed once, on one device; then
`vertices(t)` costs one right-hand-side kernel and one solve."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.kernels import morph_kernels as MK
from gpumorph.kernels import solver_kernels as SK
from gpumorph.mesh import MeshPair
from gpumorph.solve import SOLVERS, DeviceDot, NormalSystem, make_solver

ANGLE_MODES = ("coherent", "naive")
WEIGHT_MODES = ("uniform", "area")
MAX_LOOPS = 10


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


def default_device() -> str:
    wp.init()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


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


class Morph:
    """As-rigid-as-possible interpolation of a MeshPair with coherent (or naive) angles.

    angles: 'coherent' (Choi & Szymczak's BFS) or 'naive' (a0 in (-pi, pi]);
    weights: 'uniform' (w_T = 1, Alexa 2000) or 'area'; anchor: 'centroid' or 'vertex:K';
    device: a Warp device ('cpu', 'cuda:0'; None picks cuda:0 when present);
    solver: 'auto' (direct on CPU, cg on CUDA), 'direct' or 'cg'; root: the BFS root triangle.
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
        self._sums = wp.zeros(len(counts), dtype=wp.vec2d, device=d)
        self._areas = wp.zeros(m, dtype=wp.float64, device=d)
        if self.solver.name != "direct":
            # the iterative solvers start from earlier frames' solutions (gauge space, untranslated)
            self._V = wp.zeros(n, dtype=wp.vec2d, device=d)
            self._guess_buffer = wp.zeros(n, dtype=wp.vec2d, device=d)
            self._spare = [wp.zeros(n, dtype=wp.vec2d, device=d) for _ in range(3)]
            self._history: list[tuple[float, wp.array]] = []
            self._component_dot = DeviceDot(n, d)
            self._ones = wp.array(np.ones((n, 2)), dtype=wp.vec2d, device=d)
        self.report = make_report(pair, self.graph, self.angles, self._bfs_pred, polar.det, angles, weights)

    # --- per frame ----------------------------------------------------------------------
    def rhs_device(self, t: float) -> wp.array:
        """b(t): wp.array (n,) vec2d on this device (the Morph's own buffer)."""
        d = self.device
        wp.launch(MK.frame_affines, dim=len(self.triangles),
                  inputs=[wp.float64(t), self._angles, self._S, self._w], outputs=[self._affines], device=d)
        wp.launch(MK.gather_rhs, dim=self.pair.n_vertices,
                  inputs=[self._corner_offsets, self._corners, self._affines, self._G], outputs=[self._rhs], device=d)
        return self._rhs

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

    def _guess(self, t: float):
        """An initial guess for the iterative solvers: the Lagrange polynomial through the last
        (up to three) solutions, evaluated at t; the last solution where t is far from them."""
        hist = self._history
        if not hist:
            return None
        ts = [h[0] for h in hist]
        if t in ts:
            return hist[ts.index(t)][1]
        gaps = np.abs(np.diff(ts)) if len(ts) > 1 else np.array([np.inf])
        if len(hist) == 1 or abs(t - ts[-1]) > 4.0 * gaps.max():
            return hist[-1][1]
        coeffs = [np.prod([(t - tj) / (ti - tj) for tj in ts if tj != ti]) for ti in ts]
        arrays = [h[1] for h in hist] + [hist[-1][1]] * (3 - len(hist))
        coeffs = coeffs + [0.0] * (3 - len(coeffs))
        wp.launch(SK.combine3, dim=self.pair.n_vertices,
                  inputs=[*(wp.float64(c) for c in coeffs), *arrays, self._guess_buffer], device=self.device)
        return self._guess_buffer

    def _remember(self, t: float, X: wp.array) -> None:
        if any(h[0] == t for h in self._history):
            return
        buffer = self._spare.pop() if len(self._history) < 3 else self._history.pop(0)[1]
        wp.copy(buffer, X)
        self._history.append((t, buffer))

    def vertices_device(self, t: float) -> wp.array:
        """V(t) as wp.array (n,) vec2d on this device. The array is reused by the next call
        for solvers that keep their solution on the device: copy it to keep it."""
        t = float(t)
        rhs = self.rhs_device(t)
        if self.solver.name == "direct":
            V = self._translate_host(t, self.solver.solve(rhs.numpy()))
            return wp.array(V, dtype=wp.vec2d, device=self.device)
        X = self.solver.solve(rhs, guess=self._guess(t))
        self._remember(t, X)
        V = self._V
        wp.copy(V, X)
        if self.system.n_components == 1:
            self._component_dot(V, self._ones, self._sums)  # deterministic
        else:  # several components: atomics, so the last bits may vary between runs on CUDA
            self._sums.zero_()
            wp.launch(SK.component_sums, dim=len(V), inputs=[V, self._labels, self._sums], device=self.device)
        means = self._sums.numpy() / self._counts[:, None]
        anchor_value = None
        if self._anchor_vertex is not None:
            anchor_value = V[self._anchor_vertex : self._anchor_vertex + 1].numpy()[0]
        shifts = wp.array(self._shifts(t, means, anchor_value), dtype=wp.vec2d, device=self.device)
        wp.launch(SK.shift_components, dim=len(V), inputs=[V, self._labels, shifts], device=self.device)
        return V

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

    def frames(self, times) -> np.ndarray:
        """V at each t: (k, n, 2) float64."""
        return np.stack([self.vertices(t) for t in np.asarray(times, dtype=np.float64).ravel()])

    def signed_areas(self, V) -> np.ndarray:
        """Signed area of each triangle for vertex positions V ((n, 2) numpy or wp.array): (m,)."""
        if not isinstance(V, wp.array):
            V = wp.array(np.asarray(V, dtype=np.float64), dtype=wp.vec2d, device=self.device)
        wp.launch(MK.signed_areas, dim=len(self.triangles), inputs=[V, self._F, self._areas], device=self.device)
        return self._areas.numpy().copy()
