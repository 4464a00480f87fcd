"""Compatible triangle mesh pairs: validation at the boundary, readers and writers.

A :class:`MeshPair` is two planar vertex sets over one triangulation. It is validated once, on
construction, with vectorised numpy; every failure is a :class:`MeshError` whose message names
the culprit (file, triangle, edge, vertex).

Files: one ``.npz`` pair (keys ``source`` (n, 2), ``target`` (n, 2), ``triangles`` (m, 3)
integer) or two mesh files, source then target, in OBJ, OFF or PLY (ASCII, binary little- or
big-endian). Vertex order is kept exactly as in the files.

Every input file is read only up to a size limit (:data:`DEFAULT_MAX_INPUT_BYTES`, 2 GiB, or
``MeshPair.load(..., max_bytes=)``), a ``.npz``'s arrays included, whose sizes are checked from
their headers before they are inflated; arrays of Python objects are never unpickled. A pipe or
a device is read as a mesh file up to the limit, never past it, and stops at the first bytes
that its format cannot hold (a NUL byte in OBJ or OFF, a PLY that does not start with 'ply');
a ``.npz`` must be a regular file.

Coordinates must lie within :data:`MAX_COORDINATE` (1e100) in magnitude, and the source and
the target each be at least :data:`MIN_EXTENT` (1e-100) across, the larger side of its bounding
box, unless all its vertices are one point (a collapsed target): within this range every step
in float64 keeps areas finite and normal, far from overflow and underflow.

Modules: ``pair`` (MeshPair, load/save), ``validate`` (the validator), ``halfedges``
(manifold and orientation checks, edge adjacency), ``embedding`` (no bowtie, no overlap) with
``spatial`` (its grids), ``arrays`` (input arrays), ``sizes`` (the largest meshes the package
builds), ``files`` (what every format shares, the size limit), ``formats`` (one mesh file by
suffix), ``npz``, ``obj``, ``off``, ``ply`` (one format each; ``obj`` also reads per-vertex
texture coordinates, :func:`load_obj_uv`).
"""
from gpumorph.errors import MeshError
from gpumorph.mesh.arrays import MAX_COORDINATE, MIN_EXTENT
from gpumorph.mesh.files import DEFAULT_MAX_INPUT_BYTES, MESH_SUFFIXES, PAIR_SUFFIXES
from gpumorph.mesh.halfedges import edge_structure, edge_triangle_adjacency
from gpumorph.mesh.obj import load_obj_uv, read_obj_uv
from gpumorph.mesh.pair import MeshPair
from gpumorph.mesh.sizes import MAX_EXAMPLE_TRIANGLES, MAX_OUTLINE_POINTS

__all__ = [
    "DEFAULT_MAX_INPUT_BYTES",
    "MAX_COORDINATE",
    "MAX_EXAMPLE_TRIANGLES",
    "MAX_OUTLINE_POINTS",
    "MESH_SUFFIXES",
    "MIN_EXTENT",
    "PAIR_SUFFIXES",
    "MeshError",
    "MeshPair",
    "edge_structure",
    "edge_triangle_adjacency",
    "load_obj_uv",
    "read_obj_uv",
]
