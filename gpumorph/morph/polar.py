"""What depends on the pair alone: the per-triangle polar decompositions, the rotation angles,
and the report of `gpumorph check`."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.kernels import morph_kernels as MK
from gpumorph.mesh import MeshPair
from gpumorph.mesh.arrays import column_bounds

ANGLE_MODES = ("coherent", "naive")
WEIGHT_MODES = ("uniform", "area")
MAX_LOOPS = 10  # dual loops reported, one per violating dual edge


def check_mode(kind: str, value: str, choices) -> None:
    """ValueError naming the option unless value is one of choices."""
    if value not in choices:
        raise ValueError(f"unknown {kind} {value!r}: expected one of {', '.join(choices)}")


def unit_frame(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """(center, scale) with (X - center) / scale of unit size for both meshes: the middle of
    their common bounding box and its largest side (1 where that is 0)."""
    lo, hi = column_bounds(source, target)
    half = hi / 2 - lo / 2  # no overflow near the largest floats
    scale = 2 * float(half.max())
    return lo / 2 + hi / 2, scale if scale > 0 else 1.0


class Polar:
    """Per-triangle data that depends on P and Q only, computed by one Warp launch: device
    arrays P, Q, F, S (stretch), G (gradient rows); host arrays angle0 (m,) in (-pi, pi],
    source_areas (m,), det (m,) of A_T.

    frame: (center, scale) from unit_frame, or None: P, Q, G and source_areas are then those of
    the pair moved by -center and shrunk by scale (angle0, S and det do not change)."""

    def __init__(self, pair: MeshPair, device: str, frame: tuple[np.ndarray, float] | None = None):
        m = pair.n_triangles
        P, Q = pair.source, pair.target
        if frame is not None:
            center, scale = frame
            P, Q = (P - center) / scale, (Q - center) / scale
        self.P = wp.array(P, dtype=wp.vec2d, device=device)
        self.Q = wp.array(Q, dtype=wp.vec2d, device=device)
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


def thinnest_triangle(X: np.ndarray, F: np.ndarray) -> tuple[int, float]:
    """(index, height / longest edge) of the thinnest triangle of positions X: the one that
    limits what a solve can bear."""
    e = [X[F[:, (c + 1) % 3]] - X[F[:, c]] for c in range(3)]
    longest = np.max([np.einsum("ij,ij->i", v, v) for v in e], axis=0)
    twice_area = np.abs(e[0][:, 0] * e[1][:, 1] - e[0][:, 1] * e[1][:, 0])
    ratio = twice_area / np.where(longest > 0, longest, np.inf)
    worst = int(np.argmin(ratio))
    return worst, float(ratio[worst])


def make_report(pair, graph, angles, bfs_pred, det, angle_mode, weight_mode=None) -> dict:
    """What `gpumorph check` prints: components, violations with their dual loops and
    winding numbers, inverted target triangles, notes."""
    violations = topology.find_violations(angles, graph)
    # naive angles jump by 2 pi wherever a0 wraps: a loop through such an edge says nothing
    loops = [] if angle_mode == "naive" else [
        topology.loop_report(pair.source, pair.target, graph, bfs_pred, int(e)) for e in violations[:MAX_LOOPS]
    ]
    for loop in loops:
        loop["winding_differs"] = bool(abs(loop["winding_source"] - loop["winding_target"]) > 0.5)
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
        # a loop that winds differently in source and target: no morph keeps every triangle
        "winding_differs": any(loop["winding_differs"] for loop in loops),
        "inverted": np.flatnonzero(det <= 0).tolist(),
        "notes": list(getattr(pair, "notes", [])),
    }
    if weight_mode is not None:
        report["weights"] = weight_mode
    return report
