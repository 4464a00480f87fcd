"""What a morph does to its triangles, measured on sampled frames: the facts behind `check`'s
statements about degeneration."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.devices import default_device, init_quiet
from gpumorph.mesh import MeshPair
from gpumorph.morph.morph import Morph
from gpumorph.morph.polar import ANGLE_MODES, Polar, check_mode, make_report

SAMPLED_FRAMES = 33  # t = 0, 1/32, ..., 1
LISTED = 10  # triangles named per finding


def degenerate_frames(morph, count: int = SAMPLED_FRAMES) -> dict:
    """Signed areas <= 0 over `count` evenly spaced frames t = k / (count - 1) of `morph`:
    {"frames": count, "triangle_frames": how many (triangle, frame) pairs degenerate,
    "frames_with_degenerate": how many frames have one, "first_t": the first such t or None,
    "first_triangles": up to LISTED of that frame's degenerate triangles, "smallest_area_ratio":
    the smallest signed area over its source area, over all sampled frames}."""
    count = int(count)
    times = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(max(count, 0))
    source = np.abs(morph.source_areas)
    total, frames_with, first_t, first, smallest = 0, 0, None, [], np.inf
    for k, V in morph.frame_sequence(times):
        areas = morph.signed_areas(V)
        bad = np.flatnonzero(areas <= 0)
        smallest = min(smallest, float(np.min(areas / np.where(source > 0, source, 1.0)))) if len(areas) else smallest
        if len(bad):
            total += len(bad)
            frames_with += 1
            if first_t is None:
                first_t, first = float(times[k]), bad[:LISTED].tolist()
    return {
        "frames": count,
        "triangle_frames": int(total),
        "frames_with_degenerate": int(frames_with),
        "first_t": first_t,
        "first_triangles": first,
        "smallest_area_ratio": float(smallest) if np.isfinite(smallest) else None,
    }


def check(pair: MeshPair, angles: str = "coherent", device: wp.DeviceLike = None, root: int = 0, *,
          frames: int = 0, weights: str = "uniform", solver: str = "auto", solver_options: dict | None = None) -> dict:
    """The report of `gpumorph check`. frames = 0: the pair alone (polar decompositions,
    angles, violations and their loops, inverted target triangles), without building or
    factoring the morph's system (cheap at any size). frames > 0: also the Morph of these
    weights and solver, and its degenerate triangle-frames over that many sampled frames
    (report["sampled"], see degenerate_frames)."""
    check_mode("angles", angles, ANGLE_MODES)
    init_quiet()
    device = str(wp.get_device(device if device is not None else default_device()))
    if frames > 0:
        morph = Morph(pair, angles=angles, weights=weights, device=device, solver=solver, root=root,
                      solver_options=solver_options)
        report = dict(morph.report)
        report["sampled"] = degenerate_frames(morph, frames)
        report["solver"] = morph.solver.name
        return report
    polar = Polar(pair, device)
    graph = topology.dual_graph(pair.triangles)
    a, pred = topology.assign_angles(polar.angle0, graph, angles, root)
    return make_report(pair, graph, a, pred, polar.det, angles)
