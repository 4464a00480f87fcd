"""The data of ``gpumorph report``: per sampled frame of a Morph, the smallest triangle area
ratio (signed area at t over the source area, min over triangles), the number of degenerate
triangles (signed area <= 0) and the largest rotation of a triangle, measured."""
from __future__ import annotations

import numpy as np

from gpumorph.morph.quality import checked_morph, sample_count

__all__ = ["DEFAULT_SAMPLES", "morph_curves", "sample_times", "summarize"]

DEFAULT_SAMPLES = 65  # t = 0, 1/64, ..., 1


def sample_times(count: int) -> np.ndarray:
    """t = k / (count - 1), k = 0 .. count - 1: count a whole number from 2 (t = 0 and t = 1) to
    gpumorph.morph.MAX_SAMPLED_FRAMES (UsageError otherwise)."""
    return np.linspace(0.0, 1.0, sample_count(count, 2))


def _edges(X: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, ...]:
    """(e1x, e1y, e2x, e2y): the edges v1 - v0 and v2 - v0 of each triangle."""
    v0 = X[F[:, 0]]
    e1, e2 = X[F[:, 1]] - v0, X[F[:, 2]] - v0
    return e1[:, 0], e1[:, 1], e2[:, 0], e2[:, 1]


def _rotations(X: np.ndarray, F: np.ndarray, inverse) -> np.ndarray:
    """The rotation angle, in (-pi, pi], of the polar decomposition of J = E(X) E(P)^-1 per
    triangle (E: the edge columns; ``inverse`` the entries (a, b, c, d) of E(P)^-1 by rows)."""
    e1x, e1y, e2x, e2y = _edges(X, F)
    a, b, c, d = inverse
    j00, j01 = e1x * a + e2x * c, e1x * b + e2x * d
    j10, j11 = e1y * a + e2y * c, e1y * b + e2y * d
    return np.arctan2(j10 - j01, j00 + j11)


def _inverse(X: np.ndarray, F: np.ndarray):
    e1x, e1y, e2x, e2y = _edges(X, F)
    det = e1x * e2y - e2x * e1y
    det = np.where(det != 0, det, 1.0)
    return e2y / det, -e2x / det, -e1y / det, e1x / det


def morph_curves(morph, count: int = DEFAULT_SAMPLES) -> dict:
    """Over ``count`` frames t = k / (count - 1) of ``morph`` (solved by morph.frame_sequence):
    {"t", "smallest_area_ratio" (per frame), "smallest_triangle" (where), "degenerate" (number of
    triangles with signed area <= 0), "largest_rotation" (radians, per frame)}. count: 2 (t = 0
    and t = 1) to gpumorph.morph.MAX_SAMPLED_FRAMES (UsageError otherwise).

    The rotation of a triangle at t is that of the polar decomposition of the linear map taking
    its source edges to its edges at t, unwrapped from frame to frame (each step taken within
    pi), so it counts whole turns; a degenerate triangle's rotation is whatever its map gives."""
    checked_morph(morph)
    times = sample_times(count)
    F = np.asarray(morph.triangles, dtype=np.int64)
    source = np.abs(morph.source_areas)
    source = np.where(source > 0, source, 1.0)
    inverse = _inverse(np.asarray(morph.pair.source, dtype=np.float64), F)
    ratio_min, where, degenerate, rotation = [], [], [], []
    turned, previous = np.zeros(len(F)), None
    for _, V in morph.frame_sequence(times):
        areas = morph.signed_areas(V)
        ratio = areas / source
        worst = int(np.argmin(ratio))
        ratio_min.append(float(ratio[worst]))
        where.append(worst)
        degenerate.append(int(np.count_nonzero(areas <= 0)))
        angle = _rotations(V.numpy().astype(np.float64), F, inverse)
        if previous is None:
            turned = angle.copy()
        else:  # each step taken within pi
            turned += np.remainder(angle - previous + np.pi, 2 * np.pi) - np.pi
        previous = angle
        rotation.append(float(np.max(np.abs(turned))))
    return {"t": times, "smallest_area_ratio": np.array(ratio_min), "smallest_triangle": np.array(where),
            "degenerate": np.array(degenerate), "largest_rotation": np.array(rotation)}


def summarize(curves: dict) -> dict:
    """{"smallest_area_ratio", "t" (its frame's t), "triangle" (its triangle), "degenerate_frames"
    (frames with a degenerate triangle), "frames", "largest_rotation" (over all frames)}."""
    k = int(np.argmin(curves["smallest_area_ratio"]))
    return {
        "smallest_area_ratio": float(curves["smallest_area_ratio"][k]),
        "t": float(curves["t"][k]),
        "triangle": int(curves["smallest_triangle"][k]),
        "degenerate_frames": int(np.count_nonzero(curves["degenerate"])),
        "frames": int(len(curves["t"])),
        "largest_rotation": float(np.max(curves["largest_rotation"])),
    }
