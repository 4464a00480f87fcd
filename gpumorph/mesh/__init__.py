"""Compatible triangle mesh pairs: validation at the boundary, readers and writers.

A :class:`MeshPair` is two planar vertex sets over one triangulation. It is validated once, on
construction, with vectorised numpy; every failure is a :class:`MeshError` whose message names
the culprit (file, triangle, edge, vertex).

Files: one ``.npz`` pair (keys ``source`` (n, 2), ``target`` (n, 2), ``triangles`` (m, 3)
integer) or two mesh files, source then target, in OBJ, OFF or PLY (ASCII, binary little- or
big-endian). Vertex order is kept exactly as in the files.

Modules: ``pair`` (MeshPair, load/save), ``validate`` and ``halfedges`` (the checks),
``arrays`` (input arrays), ``files`` (what every format shares), ``formats`` (one mesh file by
suffix), ``npz``, ``obj``, ``off``, ``ply`` (one format each).
"""
from gpumorph.errors import MeshError
from gpumorph.mesh.files import DEFAULT_MAX_INPUT_BYTES, MESH_SUFFIXES, PAIR_SUFFIXES
from gpumorph.mesh.halfedges import edge_triangle_adjacency
from gpumorph.mesh.pair import MeshPair

__all__ = [
    "DEFAULT_MAX_INPUT_BYTES",
    "MESH_SUFFIXES",
    "PAIR_SUFFIXES",
    "MeshError",
    "MeshPair",
    "edge_triangle_adjacency",
]
