"""Errors that the command line maps to exit codes: 2 for bad usage or input, 1 for failed work."""
from __future__ import annotations


class MeshError(ValueError):
    """A mesh pair that cannot be morphed, or a mesh file that cannot be read (exit 2); the
    message is one line that names the culprit (file, triangle, edge, vertex)."""


class UsageError(ValueError):
    """Bad options or arguments (exit 2); the message is one line for a person."""


class RenderError(RuntimeError):
    """Work that was well asked for but failed (exit 1), e.g. no OpenGL context could be made."""


class SolverWarning(UserWarning):
    """A solve missed its tolerance: the frame's vertices are not the morph's to that accuracy.
    The message contains "did not converge"; `morph.info` has the numbers."""


class PairWarning(UserWarning):
    """What the command line tells before it morphs a pair, each a fact it checked: angles that
    are not coherent (and whether a dual loop winds differently), inverted target triangles,
    degenerate triangles in sampled frames."""
