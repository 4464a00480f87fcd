"""What a morph does to its triangles, measured on sampled frames: the facts behind `check`'s
statements about degeneration."""
from __future__ import annotations

import numpy as np
import warp as wp

from gpumorph import topology
from gpumorph.devices import checked_device, init_quiet
from gpumorph.arguments import whole_number
from gpumorph.errors import UsageError
from gpumorph.mesh import MeshPair
from gpumorph.morph.chain import MorphChain
from gpumorph.morph.checks import checked_pair, checked_root
from gpumorph.morph.morph import Morph
from gpumorph.morph.polar import ANGLE_MODES, Polar, check_mode, make_report

SAMPLED_FRAMES = 33  # t = 0, 1/32, ..., 1
LISTED = 10  # triangles named per finding
# The most frames `check --sample-frames`, `report --samples`, degenerate_frames and
# morph_curves solve: each is a solve (about 1 ms a morph of 300 triangles on 2 CPU cores) and
# report --plot draws about 5 KB a sample (490 MB peak at 50,000 samples, 230 MB without the
# plot); t steps of 10^-5 resolve any curve.
MAX_SAMPLED_FRAMES = 100_000
SAMPLED_FRAMES_WHY = " (each sampled frame is a solve; t steps of 10^-5 resolve any curve)"


def sample_count(count, least: int, name: str = "count") -> int:
    """``count`` sampled frames as an int: a whole number (not a bool or a float) from ``least``
    to MAX_SAMPLED_FRAMES; a UsageError (a ValueError) naming ``name`` otherwise."""
    return whole_number(count, name, least, MAX_SAMPLED_FRAMES, SAMPLED_FRAMES_WHY, error=UsageError)


def checked_morph(morph) -> None:
    """TypeError unless ``morph`` is a Morph: what is measured is one pair's triangles (a
    MorphChain's keyframes each have their own source areas)."""
    if not isinstance(morph, Morph):
        raise TypeError(f"morph must be a gpumorph.Morph, got {type(morph).__name__}"
                        + (" (measure each Morph in its .segments)" if isinstance(morph, MorphChain) else ""))


def degenerate_frames(morph, count: int = SAMPLED_FRAMES) -> dict:
    """Signed areas <= 0 over `count` evenly spaced frames t = k / (count - 1) of `morph`:
    {"frames": count, "triangle_frames": how many (triangle, frame) pairs degenerate,
    "frames_with_degenerate": how many frames have one, "first_t": the first such t or None,
    "first_triangles": up to LISTED of that frame's degenerate triangles, "smallest_area_ratio":
    the smallest signed area over its source area, over all sampled frames}. count: 1 (t = 0
    alone) to MAX_SAMPLED_FRAMES (UsageError otherwise)."""
    checked_morph(morph)
    count = sample_count(count, 1)
    times = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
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
    (report["sampled"], see degenerate_frames; at most MAX_SAMPLED_FRAMES)."""
    check_mode("angles", angles, ANGLE_MODES)
    checked_pair(pair)
    root = checked_root(root, pair.n_triangles)
    frames = sample_count(frames, 0, "frames")
    init_quiet()
    device = checked_device(device)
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
