"""Synthetic compatible mesh pairs: the paper's test cases at any size.

Every generator returns a :class:`gpumorph.mesh.MeshPair` whose ``source`` and ``target`` are
``(n, 2) float64`` and whose ``triangles`` are ``(m, 3) int64``, counter-clockwise in the source,
with the same vertex order in both. The meshes are structured (rows x columns of vertices, each
quad split into two triangles), built with vectorised numpy only. ``triangles=`` is the
approximate triangle count; each generator raises it to the smallest mesh that still resolves
its shape.

==========  ===============================================================  ==================
name        pair                                                             what it exercises
==========  ===============================================================  ==================
``spiral``  a straight bar and the same bar rolled into a planar spiral      angles far over 2π
``ring``    an annulus and the same annulus with the inner rim turned        angles vs. radius
``curl``    a circular band and a band along a curve of turning number 2     no morph exists
``vortex``  a square and the same square with its interior twisted           the benchmark case
``rigid``   a rectangular grid and the same grid rotated and translated      exactness
==========  ===============================================================  ==================

Quads are split along whichever diagonal keeps the target triangles better shaped (both are
valid in the source), which is what keeps the strongly sheared pairs free of inverted triangles
at small sizes.
"""
from __future__ import annotations

from typing import Callable

from gpumorph.gallery.grids import DEFAULT_TRIANGLES
from gpumorph.gallery.pairs import curl, rigid, ring, spiral
from gpumorph.gallery.vortex import vortex
from gpumorph.mesh import MAX_EXAMPLE_TRIANGLES, MeshPair

__all__ = ["DEFAULT_TRIANGLES", "EXAMPLES", "MAX_EXAMPLE_TRIANGLES", "UnknownExampleError", "curl", "example",
           "ring", "rigid", "spiral", "vortex"]


class UnknownExampleError(KeyError, ValueError):
    """An example name that is not in :data:`EXAMPLES`; the message lists the valid names."""

    def __str__(self) -> str:
        # KeyError would print the repr of its argument (quotes and escapes).
        return str(self.args[0]) if self.args else ""


EXAMPLES: dict[str, Callable[..., MeshPair]] = {
    "spiral": spiral,
    "ring": ring,
    "curl": curl,
    "vortex": vortex,
    "rigid": rigid,
}
"""The built-in pairs by name; each takes ``triangles=`` (approximate triangle count)."""


def example(name: str, triangles: int | None = None) -> MeshPair:
    """The built-in pair ``name`` (a key of :data:`EXAMPLES`) with its default parameters.

    ``triangles``: approximate triangle count; ``None`` takes the generator's default
    (about 2,000). Raises :class:`UnknownExampleError` (a ``KeyError`` and a ``ValueError``)
    naming the valid names when ``name`` is not one of them.
    """
    try:
        make = EXAMPLES[name]
    except (KeyError, TypeError):
        valid = ", ".join(sorted(EXAMPLES))
        raise UnknownExampleError(f"unknown example {name!r}; valid names: {valid}") from None
    return make() if triangles is None else make(triangles=triangles)
