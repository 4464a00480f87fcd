"""The largest meshes gpumorph builds, in one place: the builders (gpumorph.gallery,
gpumorph.shapes.compatible_pair) refuse more themselves, and the command line checks the same
numbers before it starts (this module is light, so its start stays quick)."""

__all__ = ["MAX_EXAMPLE_TRIANGLES", "MAX_OUTLINE_POINTS", "POINTS_WHY"]

# The largest built-in example and the largest pair built from outlines: a pair of 100M
# triangles takes 4 GB and more (float64 vertices, int64 triangles), so one of 10^12 would
# exhaust any machine before it said a word.
MAX_EXAMPLE_TRIANGLES = 100_000_000

# The most points on a resampled outline: 80 times the most a default picks (256). Points past
# what the triangles need refine the mesh near the outline: 16,000 points and the default 2000
# triangles made 289,420 triangles, with slivers, in 221 s and 2.2 GB on 2 CPU cores (a
# 200-point circle onto a star; 1.7M triangles in 10 minutes and 2.6 GB on other outlines
# before the build dropped subdivision levels for them).
MAX_OUTLINE_POINTS = 20_000
POINTS_WHY = " (points past what the triangles need refine the mesh along the outline, slowly)"
