"""MeshPair validation, edge adjacency, and the npz / OBJ / OFF / PLY readers and writers."""
from __future__ import annotations

import io
import pickle
import re
import struct
import zipfile

import numpy as np
import pytest

from gpumorph import gallery, topology
from gpumorph.mesh import MeshError, MeshPair, edge_triangle_adjacency


def grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit-spaced (nx x ny)-cell grid: vertices (n, 2) float64, triangles (2 nx ny, 3) CCW."""
    x, y = np.meshgrid(np.arange(nx + 1, dtype=np.float64), np.arange(ny + 1, dtype=np.float64))
    V = np.stack([x.ravel(), y.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (j * (nx + 1) + i).ravel()
    b, c = a + 1, a + nx + 1
    d = c + 1
    F = np.concatenate([np.stack([a, b, d], axis=1), np.stack([a, d, c], axis=1)])
    return V, F


def shuffled_grid(nx: int, ny: int, seed: int = 0):
    """A jittered grid with vertices and triangles in random order (still a valid CCW mesh)."""
    rng = np.random.default_rng(seed)
    V, F = grid(nx, ny)
    V = V + rng.uniform(-0.2, 0.2, V.shape)
    new_of_old = rng.permutation(len(V))
    V2 = np.empty_like(V)
    V2[new_of_old] = V
    F2 = new_of_old[F][rng.permutation(len(F))]
    return V2, F2


def twisted(V: np.ndarray, angle: float = 1.0) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return V @ np.array([[c, s], [-s, c]]) * 1.5 + [0.25, -3.0]


def esc(path) -> str:
    return re.escape(str(path))


# ----------------------------------------------------------------------------------------------
# Construction and validation


def test_valid_pair_attributes():
    V, F = grid(3, 2)
    Q = twisted(V)
    pair = MeshPair(V.astype(np.float32), Q, F.astype(np.int32), name="g")
    assert pair.source.dtype == np.float64 and pair.source.flags.c_contiguous
    assert pair.target.dtype == np.float64 and pair.target.flags.c_contiguous
    assert pair.triangles.dtype == np.int64 and pair.triangles.flags.c_contiguous
    assert pair.source.shape == (12, 2) and pair.target.shape == (12, 2) and pair.triangles.shape == (12, 3)
    assert pair.n_vertices == 12 and pair.n_triangles == 12
    assert pair.name == "g" and pair.notes == []
    assert pair.inverted.dtype == np.int64 and pair.inverted.shape == (0,)
    np.testing.assert_array_equal(pair.triangles, F)
    np.testing.assert_allclose(pair.diameter, max(np.hypot(3, 2), np.hypot(*np.ptp(Q, axis=0))))
    assert "n_triangles=12" in repr(pair)


def test_pair_copies_its_inputs():
    V, F = grid(2, 2)
    pair = MeshPair(V, V, F)
    V[0] = 100.0
    F[0] = 0
    assert pair.source[0, 0] == 0.0 and pair.target[0, 0] == 0.0
    assert pair.triangles[0].tolist() == [0, 1, 4]


@pytest.mark.parametrize(
    "which, bad, match",
    [
        ("source", np.zeros((9, 3)), r"source must have shape \(n, 2\), got \(9, 3\)"),
        ("target", np.zeros(18), r"target must have shape \(n, 2\), got \(18,\)"),
        ("triangles", np.zeros((8, 4), dtype=np.int64), r"triangles must have shape \(m, 3\), got \(8, 4\)"),
        ("triangles", np.zeros((2, 4, 3), dtype=np.int64), r"triangles must have shape \(m, 3\)"),
    ],
)
def test_wrong_shapes(which, bad, match):
    V, F = grid(2, 2)
    arrays = {"source": V, "target": V, "triangles": F}
    arrays[which] = bad
    with pytest.raises(MeshError, match=match):
        MeshPair(**arrays)


@pytest.mark.parametrize(
    "which, bad, match",
    [
        ("triangles", "float", r"triangles must have an integer dtype, got float64"),
        ("triangles", "bool", r"triangles must have an integer dtype, got bool"),
        ("source", "str", r"source must hold real numbers, got dtype <U"),
        ("target", "complex", r"target must hold real numbers, got dtype complex128"),
        ("source", "object", r"source must hold real numbers, got dtype object"),
    ],
)
def test_wrong_dtypes(which, bad, match):
    V, F = grid(2, 2)
    arrays = {"source": V, "target": V, "triangles": F}
    converted = {
        "float": lambda x: x.astype(np.float64) + 0.5,
        "bool": lambda x: x > 2,
        "str": lambda x: x.astype(str),
        "complex": lambda x: x.astype(np.complex128),
        "object": lambda x: x.astype(object),
    }[bad]
    arrays[which] = converted(arrays[which])
    with pytest.raises(MeshError, match=match):
        MeshPair(**arrays)


def test_ragged_source_is_a_mesh_error():
    with pytest.raises(MeshError, match=r"source must be an \(n, 2\) array"):
        MeshPair([[0, 0], [1]], np.zeros((3, 2)), [[0, 1, 2]])


@pytest.mark.parametrize("which", ["source", "target"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates(which, value):
    V, F = grid(2, 2)
    arrays = {"source": V.copy(), "target": V.copy(), "triangles": F}
    arrays[which][5, 1] = value
    arrays[which][7, 0] = value
    with pytest.raises(MeshError, match=rf"{which} vertex 5 is not finite.*2 such vertices in the {which}"):
        MeshPair(**arrays)


@pytest.mark.parametrize("index", [99, -1])
def test_index_out_of_range(index):
    V, F = grid(2, 2)
    F[3, 2] = index
    with pytest.raises(MeshError, match=rf"triangle 3 has vertex index {index}, out of range for 9 vertices"):
        MeshPair(V, V, F)


def test_huge_unsigned_index_does_not_wrap():
    V, F = grid(2, 2)
    F = F.astype(np.uint64)
    F[2, 0] = np.iinfo(np.uint64).max
    with pytest.raises(MeshError, match=r"triangle 2 has vertex index 18446744073709551615"):
        MeshPair(V, V, F)


def test_vertex_counts_differ():
    V, F = grid(2, 2)
    with pytest.raises(MeshError, match=r"the source has 9 vertices but the target has 8"):
        MeshPair(V, V[:8], F)


@pytest.mark.parametrize("triangles", [np.zeros((0, 3), dtype=np.int64), [], np.zeros((0, 3))])
def test_no_triangles(triangles):
    with pytest.raises(MeshError, match=r"no triangles"):
        MeshPair(np.zeros((3, 2)), np.zeros((3, 2)), triangles)


def test_repeated_vertex_in_a_triangle():
    V, F = grid(2, 2)
    F[6] = [4, 5, 4]
    with pytest.raises(MeshError, match=r"triangle 6 is degenerate: it repeats a vertex \(4, 5, 4\)"):
        MeshPair(V, V, F)


def test_repeated_triangles_name_both():
    V, F = grid(2, 2)
    F = np.concatenate([F, F[[2]][:, [1, 2, 0]]])  # triangle 8 is triangle 2, rotated
    with pytest.raises(MeshError, match=r"triangles 2 and 8 are the same triangle"):
        MeshPair(V, V, F)


def test_repeated_triangle_reversed():
    V, F = grid(2, 2)
    F = np.concatenate([F[:5], F[[1]][:, ::-1], F[5:]])  # triangle 5 is triangle 1, reversed
    with pytest.raises(MeshError, match=r"triangles 1 and 5 are the same triangle"):
        MeshPair(V, V, F)


def test_zero_area_source_triangle():
    # Vertex 4 (the centre) moved onto the diagonal of triangle 0 = (0, 1, 4)'s edge 0-1.
    V, F = grid(2, 2)
    V[4] = [0.5, 0.0]
    with pytest.raises(MeshError, match=r"triangle 0 has zero area in the source \(vertices \(0, 1, 4\)\)"):
        MeshPair(V, V, F)


def test_coincident_vertices_give_zero_area():
    V, F = grid(2, 2)
    V[4] = V[0]
    with pytest.raises(MeshError, match=r"triangle 0 has zero area in the source"):
        MeshPair(V, V, F)


def test_tiny_but_well_shaped_triangles_are_fine():
    V, F = grid(3, 3)
    MeshPair(V * 1e-9, V * 1e9, F)


def test_edge_shared_by_three_triangles():
    V = np.array([[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.5, 2]], dtype=np.float64)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(MeshError, match=r"edge \(0, 1\) is shared by 3 triangles \(0, 1, 2\)"):
        MeshPair(V, V, F)


def test_mixed_orientation_names_the_odd_triangle():
    V, F = grid(3, 3)
    F[5] = F[5, ::-1]
    match = r"inconsistent orientation.*17 triangles are counter-clockwise and 1 clockwise.*triangle 5 is clockwise"
    with pytest.raises(MeshError, match=match):
        MeshPair(V, V, F)


def test_mostly_clockwise_names_a_counter_clockwise_triangle():
    V, F = grid(3, 3)
    F = F[:, ::-1].copy()
    F[7] = F[7, ::-1]
    with pytest.raises(MeshError, match=r"inconsistent orientation.*triangle 7 is counter-clockwise"):
        MeshPair(V, V, F)


def test_shared_edge_traversed_in_the_same_direction():
    # Both triangles counter-clockwise, both on the left of 0 -> 1: they overlap.
    V = np.array([[0, 0], [1, 0], [0, 1], [0.6, 0.8]], dtype=np.float64)
    F = np.array([[0, 1, 2], [0, 1, 3]])
    with pytest.raises(MeshError, match=r"triangles 0 and 1 both traverse edge \(0, 1\) from 0 to 1"):
        MeshPair(V, V, F)


def test_same_direction_is_reported_after_the_clockwise_flip():
    V = np.array([[0, 0], [1, 0], [0, 1], [0.6, 0.8]], dtype=np.float64)
    F = np.array([[0, 2, 1], [0, 3, 1]])  # all clockwise: flipped to the mesh above
    with pytest.raises(MeshError, match=r"triangles 0 and 1 both traverse edge \(0, 1\) from 0 to 1"):
        MeshPair(V, V, F)


def test_unused_vertices():
    V, F = grid(2, 2)
    V = np.concatenate([V[:3], [[7.0, 7.0], [8.0, 8.0]], V[3:]])
    F = np.where(F >= 3, F + 2, F)
    with pytest.raises(MeshError, match=r"vertex 3 is used by no triangle \(2 unused vertices of 11\)"):
        MeshPair(V, V, F)


def test_inverted_target_triangles_are_reported_not_rejected():
    V, F = grid(2, 2)
    Q = V.copy()
    Q[4] = [1.0, -0.5]  # the centre pushed below the bottom edge
    pair = MeshPair(V, Q, F)
    u, w = Q[F[:, 1]] - Q[F[:, 0]], Q[F[:, 2]] - Q[F[:, 0]]
    areas = 0.5 * (u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
    np.testing.assert_array_equal(pair.inverted, np.flatnonzero(areas <= 0))
    assert len(pair.inverted) > 0
    assert any("inverted" in note and f"triangle {pair.inverted[0]}" in note for note in pair.notes)


def test_degenerate_target_triangle_counts_as_inverted():
    V, F = grid(2, 2)
    Q = V.copy()
    Q[4] = [0.5, 0.0]
    pair = MeshPair(V, Q, F)
    assert 0 in pair.inverted


def test_all_clockwise_source_is_flipped_with_a_note():
    V, F = grid(3, 2)
    clockwise = F[:, [0, 2, 1]]
    pair = MeshPair(V, twisted(V), clockwise)
    np.testing.assert_array_equal(pair.triangles, F)
    assert len(pair.inverted) == 0
    assert any("clockwise" in note and "flipped" in note for note in pair.notes)


def test_several_components_are_allowed():
    V, F = grid(2, 2)
    V2 = np.concatenate([V, V + [10.0, 0.0]])
    F2 = np.concatenate([F, F + len(V)])
    pair = MeshPair(V2, V2, F2)
    assert pair.n_triangles == 16 and pair.notes == []


def test_shuffled_valid_mesh():
    V, F = shuffled_grid(6, 5, seed=3)
    pair = MeshPair(V, twisted(V), F)
    np.testing.assert_array_equal(pair.triangles, F)


def test_one_million_triangles_validate():
    V, F = grid(500, 1000)
    assert len(F) == 1_000_000
    pair = MeshPair(V, twisted(V, 0.3), F)
    assert pair.n_triangles == 1_000_000 and len(pair.inverted) == 0
    edges, tri_a, tri_b = edge_triangle_adjacency(pair.triangles)
    assert int((tri_b < 0).sum()) == 2 * (500 + 1000)


# ----------------------------------------------------------------------------------------------
# edge_triangle_adjacency


def brute_force_adjacency(F):
    on_edge: dict[tuple[int, int], list[int]] = {}
    for t, tri in enumerate(F.tolist()):
        for k in range(3):
            i, j = tri[k], tri[(k + 1) % 3]
            on_edge.setdefault((min(i, j), max(i, j)), []).append(t)
    return on_edge


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_edge_triangle_adjacency_matches_brute_force(seed):
    _, F = shuffled_grid(5, 4, seed=seed)
    edges, tri_a, tri_b = edge_triangle_adjacency(F)
    assert edges.dtype == tri_a.dtype == tri_b.dtype == np.int64
    assert edges.shape == (len(tri_a), 2) and tri_b.shape == tri_a.shape
    assert (edges[:, 0] < edges[:, 1]).all()
    keys = edges[:, 0] * (F.max() + 1) + edges[:, 1]
    assert (np.diff(keys) > 0).all()  # sorted, no repeats
    expected = brute_force_adjacency(F)
    got = {
        (i, j): [a] if b < 0 else [a, b]
        for (i, j), a, b in zip(edges.tolist(), tri_a.tolist(), tri_b.tolist())
    }
    assert got == {edge: sorted(tris) for edge, tris in expected.items()}
    assert int((tri_b < 0).sum()) == 2 * (5 + 4)  # the grid's boundary edges
    assert len(edges) == 3 * len(F) // 2 + 9  # e = (3m + boundary) / 2


def test_edge_triangle_adjacency_of_one_triangle():
    edges, tri_a, tri_b = edge_triangle_adjacency([[2, 0, 1]])
    np.testing.assert_array_equal(edges, [[0, 1], [0, 2], [1, 2]])
    np.testing.assert_array_equal(tri_a, [0, 0, 0])
    np.testing.assert_array_equal(tri_b, [-1, -1, -1])


def test_edge_triangle_adjacency_rejects_crowded_edges():
    with pytest.raises(MeshError, match=r"edge \(1, 2\) is shared by 3 triangles \(0, 2, 3\)"):
        edge_triangle_adjacency([[0, 1, 2], [0, 3, 4], [2, 1, 5], [1, 2, 6]])


def test_edge_triangle_adjacency_rejects_bad_input():
    with pytest.raises(MeshError, match=r"triangles must have shape"):
        edge_triangle_adjacency(np.zeros((3, 2), dtype=np.int64))
    with pytest.raises(MeshError, match=r"triangle 1 has vertex index -2"):
        edge_triangle_adjacency([[0, 1, 2], [0, -2, 1]])


# ----------------------------------------------------------------------------------------------
# Files: round trips


@pytest.fixture
def pair():
    V, F = shuffled_grid(4, 3, seed=7)
    Q = twisted(V)
    Q[0] += 1e-3 / 3.0  # digits that a short float format would lose
    return MeshPair(V, Q, F, name="p")


def assert_same_pair(a: MeshPair, b: MeshPair):
    np.testing.assert_array_equal(a.source, b.source)
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    np.testing.assert_array_equal(a.inverted, b.inverted)


def test_npz_round_trip(pair, tmp_path):
    path = tmp_path / "shape.npz"
    pair.save(path)
    loaded = MeshPair.load(path)
    assert_same_pair(pair, loaded)
    assert loaded.name == "shape"
    with np.load(path) as data:
        assert sorted(data.files) == ["source", "target", "triangles"]


def test_npz_with_an_upper_case_suffix(pair, tmp_path):
    path = tmp_path / "SHAPE.NPZ"
    pair.save(path)
    assert path.exists()
    assert_same_pair(pair, MeshPair.load(path))


def test_small_integer_dtypes_are_accepted():
    V, F = grid(2, 2)
    pair = MeshPair(V.astype(np.int16), V.astype(np.int16), F.astype(np.uint8))
    assert pair.triangles.dtype == np.int64 and pair.source.dtype == np.float64


@pytest.mark.parametrize(
    "src_name, dst_name, binary",
    [
        ("a.obj", "b.obj", False),
        ("a.off", "b.off", False),
        ("a.ply", "b.ply", False),
        ("a.ply", "b.ply", True),
        ("a.OBJ", "b.ply", False),
        ("a.off", "b.ply", True),
    ],
)
def test_mesh_file_round_trip(pair, tmp_path, src_name, dst_name, binary):
    src, dst = tmp_path / src_name, tmp_path / dst_name
    pair.save(src, dst, binary=binary)
    loaded = MeshPair.load(src, dst)
    assert_same_pair(pair, loaded)  # vertex order and triangle order kept exactly
    assert loaded.name == "a_to_b"
    assert loaded.notes == pair.notes


def test_clockwise_files_load_flipped(tmp_path):
    V, F = grid(2, 2)
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    write_obj(src, V, F[:, ::-1])
    write_obj(dst, V + 1.0, F[:, ::-1])
    loaded = MeshPair.load(src, dst)
    np.testing.assert_array_equal(loaded.triangles, F[:, ::-1][:, [0, 2, 1]])
    assert any("clockwise" in note for note in loaded.notes)


def write_obj(path, V, F):
    lines = [f"v {x!r} {y!r} 0" for x, y in V.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
    path.write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# Files: OBJ / OFF / PLY details

OBJ_SQUARE = """\
# a unit square, two triangles, in OBJ's many spellings
mtllib square.mtl
o square
v 0 0
v 1.0 0.0 0.0
v 1 1 0
vt 0 0
vt 1 0
vt 1 1
vn 0 0 1
g first
s off
usemtl none
f 1/1/1 2/2/1 3/3/1
v 0.0 1.0 -0.0
f -4//1 -2//1 -1//1
l 1 3
"""


def test_obj_forms(tmp_path):
    src, dst = tmp_path / "s.obj", tmp_path / "d.obj"
    src.write_text(OBJ_SQUARE)
    dst.write_text(OBJ_SQUARE.replace("v 1 1 0", "v 2 2 0"))
    pair = MeshPair.load(src, dst)
    np.testing.assert_array_equal(pair.source, [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(pair.target[2], [2, 2])
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2], [0, 2, 3]])


def test_obj_indented_lines_and_uneven_vertex_records(tmp_path):
    # A homogeneous w after z, then a 2D vertex: the coordinates must not slide between lines.
    src = tmp_path / "s.obj"
    src.write_text("v 0 0 0 1\nv 1 0\n  v 0 1 0\n\tf 1 2 3\n")
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.source, [[0, 0], [1, 0], [0, 1]])
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2]])


# (file name, its text, the error after "FILE" or "FILE line L")
BAD_TEXT_FILES = [
    ("s.obj", "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\nf 1 2 9\n", " line 5: face 1 refers to vertex 9, but the file has 3 vert"),
    ("s.obj", "v 0 0\nv 1 0\nv 0 1\nf 0 1 2\n", " line 4: face 0 refers to vertex 0, but OBJ indices start at 1"),
    ("s.obj", "v 0 0\nv 1 0\nf -3 1 2\n", " line 3: face 0 refers to vertex -3"),
    ("s.obj", "v 0 0\nv 1 0\nv 0 1\nf 1 2 x\n", " line 4: face 0: cannot read vertex index 'x'"),
    ("s.obj", "v 0 0\nv 1 zero\nv 0 1\nf 1 2 3\n", ": line 2, vertex 1: cannot read 'zero' as a number"),
    ("s.off", "OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", ": vertex 1: cannot read 'x' as a number"),
    ("s.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2.5\n", ": face 0: cannot read vertex index '2.5'"),
    ("s.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n", ": the file ends early"),
]


@pytest.mark.parametrize("name, text, error", BAD_TEXT_FILES)
def test_bad_mesh_files_name_the_file_and_the_place(tmp_path, name, text, error):
    src = tmp_path / name
    src.write_text(text)
    with pytest.raises(MeshError, match=esc(str(src)) + re.escape(error)):
        MeshPair.load(src, src)


PLY_ASCII_SQUARE = """\
ply
format ascii 1.0
comment with extra properties that must be skipped
element vertex 4
property float x
property float y
property float z
property uchar red
element face 2
property list uchar int vertex_indices
property uchar flags
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 255
1 0 0 0
1 1 {z} 0
0 1 0 9
3 0 1 2 7
{face}
0 2
"""


def ply_binary(vertices, faces, *, byte_order="<", texcoord=False):
    """A binary PLY with float32 x y z, a uint8 colour, faces as uchar-int lists (+ an optional
    6-float texcoord list per face, as Meshlab writes)."""
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[byte_order]
    head = [
        "ply", f"format {fmt} 1.0", f"element vertex {len(vertices)}",
        "property float x", "property float y", "property float z", "property uchar red",
        f"element face {len(faces)}", "property list uchar int vertex_indices",
    ]  # fmt: skip
    if texcoord:
        head.append("property list uchar float texcoord")
    head.append("end_header")
    body = b"".join(struct.pack(byte_order + "fffB", *v, 1) for v in vertices)
    for face in faces:
        body += struct.pack(f"{byte_order}B{len(face)}i", len(face), *face)
        if texcoord:
            body += struct.pack(f"{byte_order}B6f", 6, *range(6))
    return ("\n".join(head) + "\n").encode("ascii") + body


SQUARE3 = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]


@pytest.mark.parametrize("byte_order", ["<", ">"])
@pytest.mark.parametrize("texcoord", [False, True])
def test_ply_binary_foreign_layouts(tmp_path, byte_order, texcoord):
    src = tmp_path / "s.ply"
    src.write_bytes(ply_binary(SQUARE3, [(0, 1, 2), (0, 2, 3)], byte_order=byte_order, texcoord=texcoord))
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.source, [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2], [0, 2, 3]])


def test_ply_ascii_int_coordinates_and_vertex_index_name(tmp_path):
    src = tmp_path / "s.ply"
    src.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty int x\nproperty short y\n"
        "element face 1\nproperty list uint8 uint vertex_index\nend_header\n0 0\n2 0\n0 2\n3 0 1 2\n"
    )
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.source, [[0, 0], [2, 0], [0, 2]])


def test_ply_ascii_face_lists_of_other_lengths(tmp_path):
    src = tmp_path / "s.ply"
    src.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
        "element face 2\nproperty list uchar int vertex_indices\nproperty list uchar float texcoord\n"
        "end_header\n0 0\n1 0\n1 1\n0 1\n3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 2 0.5 0.5\n"
    )
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2], [0, 2, 3]])
    src.write_text(src.read_text().replace("3 0 2 3 2", "3 0 2.5 3 2"))
    with pytest.raises(MeshError, match=rf"{esc(src)}: face 1 has a vertex index that is not an integer"):
        MeshPair.load(src, src)


def test_ply_ascii_with_extra_properties(tmp_path):
    src = tmp_path / "s.ply"
    src.write_text(PLY_ASCII_SQUARE.format(z=0, face="3 0 2 3 1"))
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.source, [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2], [0, 2, 3]])


def bad_files(tmp_path, kind):
    """One mesh per format (OBJ, OFF, ASCII and binary PLY): a square whose vertex 2 has
    z = 0.5 ("z"), or a mesh whose face 1 is a quad ("quad")."""
    if kind == "z":
        contents = ["v 0 0 0\nv 1 0 0\nv 1 1 0.5\nv 0 1 0\nf 1 2 3\nf 1 3 4\n",
                    "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0.5\n0 1 0\n3 0 1 2\n3 0 2 3\n",
                    PLY_ASCII_SQUARE.format(z=0.5, face="3 0 2 3 1"),
                    ply_binary([(0, 0, 0), (1, 0, 0), (1, 1, 0.5), (0, 1, 0)], [(0, 1, 2), (0, 2, 3)])]
    else:
        contents = ["v 0 0\nv 1 0\nv 1 1\nv 0 1\nv 2 0\nf 2 5 3\nf 1 2 3 4\n",
                    "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n3 1 4 2\n4 0 1 2 3\n",
                    PLY_ASCII_SQUARE.format(z=0, face="4 0 1 2 3 0"),
                    ply_binary(SQUARE3 + [(2, 0, 0)], [(1, 4, 2), (0, 1, 2, 3), (0, 1, 2)])]
    paths = []
    for name, content in zip((f"{kind}.obj", f"{kind}.off", f"{kind}.ply", f"{kind}b.ply"), contents):
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        paths.append(path)
    return paths


@pytest.mark.parametrize("k", range(4))
def test_nonzero_z_is_rejected_in_every_format(tmp_path, k):
    path = bad_files(tmp_path, "z")[k]
    with pytest.raises(MeshError, match=esc(path) + r": vertex 2 has z = 0\.5"):
        MeshPair.load(path, path)


STRIP = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0)]  # two unit squares side by side


def polygon_files(tmp_path, faces, name="strip", vertices=STRIP):
    """The mesh of ``faces`` (lists of any length) as OBJ, OFF, ASCII and binary PLY."""
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in vertices) + "".join(
        "f " + " ".join(str(i + 1) for i in face) + "\n" for face in faces)
    off = f"OFF\n{len(vertices)} {len(faces)} 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in vertices) + "".join(
        f"{len(face)} " + " ".join(map(str, face)) + "\n" for face in faces)
    ply = (f"ply\nformat ascii 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
           f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
           + "".join(f"{x} {y} {z}\n" for x, y, z in vertices)
           + "".join(f"{len(face)} " + " ".join(map(str, face)) + "\n" for face in faces))
    paths = []
    for suffix, content in ((".obj", obj), (".off", off), (".ply", ply), ("b.ply", ply_binary(vertices, faces))):
        path = tmp_path / f"{name}{suffix}"
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        paths.append(path)
    return paths


HEXAGON = [(np.cos(a).round(6), np.sin(a).round(6), 0) for a in np.arange(6) * np.pi / 3]


@pytest.mark.parametrize("faces, triangles, vertices", [
    ([(0, 1, 4, 3), (1, 2, 5, 4)], [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]], STRIP),  # quads: the fast paths
    ([(0, 1, 4, 3), (1, 2, 5), (1, 5, 4)], [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]], STRIP),  # mixed
    ([tuple(range(6))], [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]], HEXAGON),
])
@pytest.mark.parametrize("k", range(4))
def test_faces_of_more_corners_are_split_into_fans_in_every_format(tmp_path, faces, triangles, vertices, k):
    """Blender exports quads unless told otherwise: each face of k corners becomes the fan of
    k - 2 triangles from its first corner, in every format, and the pair says so."""
    path = polygon_files(tmp_path, faces, vertices=vertices)[k]
    pair = MeshPair.load(path, path)
    np.testing.assert_array_equal(pair.triangles, triangles)
    split = sum(len(face) > 3 for face in faces)
    assert any(f"{split} face(s) of more than 3 corners split into" in note for note in pair.notes)


def test_a_face_that_folds_as_a_fan_is_refused_and_the_two_files_must_list_faces_alike(tmp_path):
    dart = [(0, 0, 0), (2, 0, 0), (0.5, 0.5, 0), (0, 2, 0)]  # not convex at vertex 2
    folds = polygon_files(tmp_path, [(1, 2, 3, 0)], "folds", dart)[0]
    with pytest.raises(MeshError, match=esc(folds) + r": face 0 \(4 corners\) is not convex seen from its first "
                                                       r"corner: .* it folds; triangulate the mesh"):
        MeshPair.load(folds, folds)
    convex_from_2 = polygon_files(tmp_path, [(2, 3, 0, 1)], "fine", dart)[0]  # from the reflex corner: no fold
    assert MeshPair.load(convex_from_2, convex_from_2).n_triangles == 2
    quads = polygon_files(tmp_path, [(0, 1, 4, 3), (1, 2, 5, 4)], "quads")[0]
    rotated = polygon_files(tmp_path, [(1, 4, 3, 0), (1, 2, 5, 4)], "rotated")[0]
    with pytest.raises(MeshError, match="list each from the same corner in both files"):
        MeshPair.load(quads, rotated)
    triangles = polygon_files(tmp_path, [(0, 1, 4), (0, 4, 3), (1, 2, 5)], "fewer")[0]
    with pytest.raises(MeshError, match=r"only .*quads.obj has faces of more than 3 corners; triangulate the mesh"):
        MeshPair.load(quads, triangles)
    with pytest.raises(MeshError, match=r"line 7: face 0 has 2 vertices; a face needs at least 3"):
        MeshPair.load(*[polygon_files(tmp_path, [(0, 1)], "two")[0]] * 2)


@pytest.mark.parametrize("name, text", [("bom.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"),
                                        ("bom.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n")])
def test_a_byte_order_mark_is_not_part_of_the_first_line(tmp_path, name, text):
    """Windows editors start UTF-8 files with a byte-order mark: the OBJ reader took its first
    vertex line for an unknown one and lost the vertex ("face 1 refers to vertex 4")."""
    path = tmp_path / name
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    pair = MeshPair.load(path, path)
    assert pair.source.shape == (4, 2) and pair.triangles.shape == (2, 3)


def test_off_with_comments_colours_and_counts_on_the_header_line(tmp_path):
    src = tmp_path / "s.off"
    src.write_text(
        "OFF 4 2 0 # counts here\n# a comment\n0 0 0\n1 0 0 \n1 1 0\n0 1 0\n3 0 1 2 255 0 0\n3 0 2 3\n"
    )
    pair = MeshPair.load(src, src)
    np.testing.assert_array_equal(pair.triangles, [[0, 1, 2], [0, 2, 3]])


@pytest.mark.parametrize(
    "vertex_suffix, face_suffix",
    [("", ""), (" 0.5 0.5 0.5 1", ""), ("", " 255 0 0"), (" 1", " 7")],
)
def test_off_variants_read_the_same(tmp_path, pair, vertex_suffix, face_suffix):
    # Plain OFF goes through the token stream; colours per vertex or face through the lines.
    src, dst = tmp_path / "a.off", tmp_path / "b.off"
    for path, X in ((src, pair.source), (dst, pair.target)):
        lines = ["COFF" if vertex_suffix else "OFF", f"{pair.n_vertices} {pair.n_triangles} 0"]
        lines += [f"{x!r} {y!r} 0{vertex_suffix}" for x, y in X.tolist()]
        lines += [f"3 {a} {b} {c}{face_suffix}" for a, b, c in pair.triangles.tolist()]
        path.write_text("\n".join(lines) + "\n")
    assert_same_pair(pair, MeshPair.load(src, dst))


def test_off_2d_vertices(tmp_path):
    src = tmp_path / "s.off"
    src.write_text("OFF\n3 1 0\n0 0\n1 0\n0 1\n3 0 1 2\n")
    np.testing.assert_array_equal(MeshPair.load(src, src).source, [[0, 0], [1, 0], [0, 1]])


def test_ply_binary_that_ends_early(tmp_path):
    src = tmp_path / "s.ply"
    src.write_bytes(ply_binary(SQUARE3, [(0, 1, 2), (0, 2, 3)])[:-5])
    with pytest.raises(MeshError, match=rf"{esc(src)}: the file ends early, in face 1"):
        MeshPair.load(src, src)


# ----------------------------------------------------------------------------------------------
# Files: the pair of mesh files must agree


def test_mesh_files_with_different_triangles(tmp_path):
    V, F = grid(2, 2)
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    write_obj(src, V, F)
    G = F.copy()
    G[[3, 4]] = G[[4, 3]]
    write_obj(dst, V, G)
    match = rf"{esc(src)} and {esc(dst)} have different triangles: triangle 3 is"
    with pytest.raises(MeshError, match=match):
        MeshPair.load(src, dst)


def test_mesh_files_with_different_counts(tmp_path):
    V, F = grid(2, 2)
    src, dst = tmp_path / "a.obj", tmp_path / "b.off"
    write_obj(src, V, F)
    dst.write_text(
        "OFF\n9 7 0\n"
        + "".join(f"{x} {y} 0\n" for x, y in V)
        + "".join(f"3 {a} {b} {c}\n" for a, b, c in F[:7])
    )
    with pytest.raises(MeshError, match=rf"{esc(src)} has 8 triangles but {esc(dst)} has 7"):
        MeshPair.load(src, dst)
    write_obj(dst.with_suffix(".obj"), np.concatenate([V, [[5.0, 5.0]]]), F)
    with pytest.raises(MeshError, match=rf"{esc(src)} has 9 vertices but .*b\.obj has 10"):
        MeshPair.load(src, dst.with_suffix(".obj"))


def test_reordered_corners_in_the_target_file_are_accepted_with_a_note(tmp_path):
    V, F = grid(2, 2)
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    write_obj(src, V, F)
    write_obj(dst, V, F[:, [1, 2, 0]])
    pair = MeshPair.load(src, dst)
    np.testing.assert_array_equal(pair.triangles, F)
    assert any("another order" in note for note in pair.notes)


def test_validation_errors_from_files_name_the_file(tmp_path):
    V, F = grid(2, 2)
    V[4] = [0.5, 0.0]
    path = tmp_path / "flat.npz"
    np.savez(path, source=V, target=V, triangles=F)
    with pytest.raises(MeshError, match=rf"^{esc(path)}: triangle 0 has zero area in the source"):
        MeshPair.load(path)
    src, dst = tmp_path / "a.ply", tmp_path / "b.ply"
    np.savez(path, source=V, target=V, triangles=F.astype(float))
    with pytest.raises(MeshError, match=rf"^{esc(path)}: triangles must have an integer dtype"):
        MeshPair.load(path)
    V, F = grid(2, 2)
    MeshPair(V, V, F).save(src, dst)
    dst.write_text(dst.read_text().replace("\n1.0 1.0 0\n", "\nnan 1.0 0\n"))
    with pytest.raises(MeshError, match=rf"^{esc(src)}, {esc(dst)}: target vertex 4 is not finite"):
        MeshPair.load(src, dst)


# ----------------------------------------------------------------------------------------------
# Files: what cannot be read


def test_missing_file(tmp_path):
    for path in (tmp_path / "nope.npz", tmp_path / "nope.obj"):
        with pytest.raises(MeshError, match=rf"{esc(path)}: no such file"):
            MeshPair.load(path, None if path.suffix == ".npz" else path)


def test_unreadable_file(tmp_path):
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    with pytest.raises(MeshError, match=rf"{esc(folder)}: cannot read it"):
        MeshPair.load(folder, folder)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04 not really a zip archive")
    with pytest.raises(MeshError, match=rf"{esc(garbage)}: cannot read it as a \.npz pair"):
        MeshPair.load(garbage)
    ply = tmp_path / "garbage.ply"
    ply.write_bytes(b"\x00\x01binary noise")
    with pytest.raises(MeshError, match=rf"{esc(ply)}: not a PLY file"):
        MeshPair.load(ply, ply)
    off = tmp_path / "garbage.off"
    off.write_text("hello\n")
    with pytest.raises(MeshError, match=rf"{esc(off)}: not an OFF file"):
        MeshPair.load(off, off)


def test_npz_missing_keys(tmp_path):
    path = tmp_path / "partial.npz"
    np.savez(path, source=np.zeros((3, 2)), faces=np.zeros((1, 3), dtype=int))
    with pytest.raises(MeshError, match=rf"{esc(path)}: missing key\(s\) target, triangles"):
        MeshPair.load(path)


def test_unknown_extensions(tmp_path, pair):
    stl = tmp_path / "shape.stl"
    stl.write_text("solid")
    with pytest.raises(MeshError, match=rf"{esc(stl)}: unknown file type '\.stl'"):
        MeshPair.load(stl)
    with pytest.raises(MeshError, match=rf"{esc(stl)}: unknown file type '\.stl'"):
        MeshPair.load(tmp_path / "a.obj", stl)
    with pytest.raises(MeshError, match=r"unknown file type"):
        pair.save(stl)
    with pytest.raises(MeshError, match=r"unknown file type"):
        pair.save(tmp_path / "a.obj", stl)


def test_one_mesh_file_is_not_a_pair(tmp_path, pair):
    src = tmp_path / "a.obj"
    with pytest.raises(MeshError, match=r"give a target path too"):
        pair.save(src)
    pair.save(src, tmp_path / "b.obj")
    with pytest.raises(MeshError, match=rf"{esc(src)}: a \.obj file holds one mesh; give the target mesh"):
        MeshPair.load(src)
    pair.save(tmp_path / "p.npz")
    with pytest.raises(MeshError, match=r"a \.npz file is a whole pair"):
        MeshPair.load(tmp_path / "p.npz", src)


# ----------------------------------------------------------------------------------------------
# Hostile files: each of these once gave a traceback, a hang risk or a huge allocation


def test_obj_index_beyond_int64(tmp_path):
    src = tmp_path / "s.obj"
    src.write_text("v 0 0\nv 1 0\nv 0 1\nf 1 2 99999999999999999999\n")
    with pytest.raises(MeshError, match=rf"{esc(src)} line 4: face 0: .*'99999999999999999999' \(beyond the 64-bit"):
        MeshPair.load(src, src)
    src.write_text("v 0 0\nv 1 0\nv 0 1\nf 1/1 2/2 -99999999999999999999/3\n")
    with pytest.raises(MeshError, match=r"beyond the 64-bit integer range"):
        MeshPair.load(src, src)


def test_numbers_python_reads_but_numpy_does_not(tmp_path):
    src = tmp_path / "s.obj"
    src.write_text("v 0 0\nv 1_0 0\nv 0 1\nf 1 2 3\n")  # float('1_0') == 10.0
    np.testing.assert_array_equal(MeshPair.load(src, src).source[1], [10.0, 0.0])


PLY_HEAD = "ply\nformat ascii 1.0\n{elements}end_header\n{body}"
PLY_TRIANGLE = ("element vertex 3\nproperty float x\nproperty float y\n"
                "element face 1\nproperty list uchar int vertex_indices\n")


@pytest.mark.parametrize(
    "elements, body, match",
    [
        (PLY_TRIANGLE.replace("vertex 3", "vertex -3"), "0 0\n1 0\n0 1\n3 0 1 2\n",
         r"gives element vertex the negative count -3"),
        (PLY_TRIANGLE.replace("face 1", "face 100000000000000000000"), "0 0\n1 0\n0 1\n3 0 1 2\n",
         r"the file ends early, in the face element \(100000000000000000000 announced\)"),
        (PLY_TRIANGLE + "property list char int other\n", "0 0\n1 0\n0 1\n3 0 1 2 -1 5\n",
         r"face 0 has the list length -1, which is no count"),
        (PLY_TRIANGLE, "0 0\n1 0\n0 1\nnan 0 1 2\n", r"face 0 has the list length nan, which is no count"),
        (PLY_TRIANGLE, "0 0\n1 0\n0 1\n3 0 1 1e30\n", r"face 0 has a vertex index beyond the 64-bit range"),
        (PLY_TRIANGLE.replace("property float x", "property list uchar float x"),
         "3 0 0 0 0\n3 0 0 0 0\n3 0 0 0 1\n3 0 1 2\n",
         r"the vertex property x is a list"),
        (PLY_TRIANGLE.replace("property float y", "property float x"), "", r"element vertex has property x twice"),
        (PLY_TRIANGLE.replace("face 1", "face 0"), "0 0\n1 0\n0 1\n", r"the mesh has no triangles"),
        (PLY_TRIANGLE.replace("list uchar int vertex_indices", "int vertex_indices"), "0 0\n1 0\n0 1\n0\n",
         r"the face element has no vertex_indices list"),
    ],
)
def test_ply_header_and_list_lies(tmp_path, elements, body, match):
    src = tmp_path / "s.ply"
    src.write_text(PLY_HEAD.format(elements=elements, body=body))
    with pytest.raises(MeshError, match=rf"^{esc(src)}.*{match}"):
        MeshPair.load(src, src)


def test_ply_element_without_properties_and_a_huge_count(tmp_path):
    # Once "Maximum allowed dimension exceeded"; such an element holds no values, so it is skipped.
    src = tmp_path / "s.ply"
    src.write_text(PLY_HEAD.format(elements="element junk 100000000000000000000\n" + PLY_TRIANGLE,
                                   body="0 0\n1 0\n0 1\n3 0 1 2\n"))
    assert MeshPair.load(src, src).n_triangles == 1
    src.write_bytes(src.read_bytes().replace(b"ascii", b"binary_little_endian").split(b"end_header\n")[0]
                    + b"end_header\n" + struct.pack("<6f", 0, 0, 1, 0, 0, 1) + struct.pack("<B3i", 3, 0, 1, 2))
    assert MeshPair.load(src, src).n_triangles == 1


def test_ply_binary_list_longer_than_the_file(tmp_path):
    src = tmp_path / "s.ply"
    data = ply_binary(SQUARE3, [(0, 1, 2), (0, 2, 3)], texcoord=True)
    src.write_bytes(data.replace(struct.pack("<B6f", 6, *range(6)), struct.pack("<B", 250), 1))
    with pytest.raises(MeshError, match=rf"{esc(src)}: the file ends early, in face"):
        MeshPair.load(src, src)


def test_off_negative_vertex_count(tmp_path):
    src = tmp_path / "s.off"
    src.write_text("OFF\n-3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(MeshError, match=rf"{esc(src)}: the vertex count -3 is negative"):
        MeshPair.load(src, src)


def npy_header(descr: str, shape) -> bytes:
    """A version 1.0 .npy header (no data) declaring ``shape`` of ``descr``."""
    text = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}"
    text += " " * (63 - (10 + len(text)) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text.encode()


def zip_members(path, members: dict[str, bytes], compression=zipfile.ZIP_STORED) -> None:
    with zipfile.ZipFile(path, "w", compression=compression) as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def test_npz_header_declaring_a_huge_shape_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.npz"
    head = npy_header("<i8", (2**41, 3))
    zip_members(path, {"source.npy": head, "target.npy": head, "triangles.npy": head})
    with pytest.raises(MeshError, match=rf"^{esc(path)}: 'source' would inflate to 48\.0 TiB, over the 2\.0 GiB input "
                                        r"limit \(--max-input to raise it\)$"):
        MeshPair.load(path)


def test_npz_that_inflates_past_the_limit_is_refused_from_the_zip_sizes(tmp_path):
    path = tmp_path / "bomb.npz"
    members = {}
    for key, array in (("source", np.zeros((10**6, 2))), ("target", np.zeros((10**6, 2))),
                       ("triangles", np.zeros((1, 3), dtype=np.int64))):
        buffer = io.BytesIO()
        np.save(buffer, array)  # 15.3 MiB of zeros deflate to about 15 kB
        members[f"{key}.npy"] = buffer.getvalue()
    zip_members(path, members, zipfile.ZIP_DEFLATED)
    assert path.stat().st_size < 100_000
    with pytest.raises(MeshError, match=r"'source' would inflate to 15\.3 MiB, over the 1\.0 MiB input limit"):
        MeshPair.load(path, max_bytes=2**20)
    with pytest.raises(MeshError, match=r"its arrays would inflate to 30\.5 MiB in all, over the 20\.0 MiB"):
        MeshPair.load(path, max_bytes=20 * 2**20)


def test_npz_header_larger_than_the_zip_says(tmp_path):
    # The zip's sizes may lie: the header's shape is checked too, and reading stops at the data.
    path = tmp_path / "lying.npz"
    head = npy_header("<f8", (10**6, 2))
    zip_members(path, {"source.npy": head, "target.npy": head, "triangles.npy": head})
    with pytest.raises(MeshError, match=r"'source' would inflate to 15\.3 MiB, over the 1\.0 MiB input limit"):
        MeshPair.load(path, max_bytes=2**20)
    with pytest.raises(MeshError, match=r"'source' ends early: 0 bytes of the 15\.3 MiB that its shape \(1000000, 2\)"):
        MeshPair.load(path)


@pytest.mark.parametrize(
    "member, match",
    [
        (npy_header("<f8", (-1, 2)), r"'source' declares the shape \(-1, 2\), with a negative length"),
        (npy_header("V0", (10**12,)), r"'source' has dtype \|?V0, which holds no values"),
        (b"\x93NUMPY\x03\x00" + b"\x00" * 20, r"'source' is a \.npy array of version \(3, 0\)"),
        (b"not an npy", r"cannot read it as a \.npz pair"),
        (npy_header("<x9", (3, 2)), r"cannot read it as a \.npz pair"),
    ],
)
def test_npz_bad_members(tmp_path, member, match):
    path = tmp_path / "bad.npz"
    good = io.BytesIO()
    np.save(good, np.zeros((3, 2)))
    zip_members(path, {"source.npy": member, "target.npy": good.getvalue(), "triangles.npy": good.getvalue()})
    with pytest.raises(MeshError, match=rf"^{esc(path)}: {match}"):
        MeshPair.load(path)


def test_npz_object_arrays_are_refused(tmp_path):
    path = tmp_path / "objects.npz"
    np.savez(path, source=np.array([[0, 0], [1, 0], [0, 1]], dtype=object), target=np.zeros((3, 2)),
             triangles=np.array([[0, 1, 2]]))
    with pytest.raises(MeshError, match=r"'source' holds Python objects \(dtype object\).*never unpickled"):
        MeshPair.load(path)


def test_npy_file_named_npz(tmp_path):
    path = tmp_path / "plain.npz"
    with open(path, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(MeshError, match=rf"{esc(path)}: cannot read it as a \.npz pair \(File is not a zip file\)"):
        MeshPair.load(path)


def test_npz_member_without_npy_suffix_and_extra_keys(tmp_path, pair):
    path = tmp_path / "plain_names.npz"
    arrays = {"source": pair.source, "target": pair.target, "triangles": pair.triangles}
    members = {}
    for key, value in arrays.items():
        buffer = io.BytesIO()
        np.save(buffer, value)
        members[key] = buffer.getvalue()
    members["extra.npy"] = members["source"]
    zip_members(path, members)
    assert_same_pair(pair, MeshPair.load(path))


def test_fortran_order_npz(tmp_path, pair):
    path = tmp_path / "fortran.npz"
    np.savez(path, source=np.asfortranarray(pair.source), target=np.asfortranarray(pair.target),
             triangles=np.asfortranarray(pair.triangles))
    assert_same_pair(pair, MeshPair.load(path))


def test_input_limit_on_mesh_files(tmp_path, pair):
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    pair.save(src, dst)
    size = src.stat().st_size
    assert MeshPair.load(src, dst, max_bytes=max(size, dst.stat().st_size)).n_triangles == pair.n_triangles
    with pytest.raises(MeshError, match=rf"^{esc(src)}: the file is {size / 1024:.1f} KiB, over the 100 bytes input "
                                        r"limit \(--max-input to raise it\)$"):
        MeshPair.load(src, dst, max_bytes=100)
    npz = tmp_path / "p.npz"
    pair.save(npz)
    with pytest.raises(MeshError, match=rf"^{esc(npz)}: the file is .* over the 100 bytes input limit"):
        MeshPair.load(npz, max_bytes=100)


def test_input_limit_on_endless_files(tmp_path):
    """A pipe that goes on is read up to the limit, never past it."""
    import os
    import threading

    if not hasattr(os, "mkfifo"):
        pytest.skip("no named pipes here")
    for suffix, line in ((".obj", b"v 0 0 0\n"), (".off", b"0 0 0\n"), (".ply", b"ply\n")):
        fifo = tmp_path / f"endless{suffix}"
        os.mkfifo(fifo)
        writer = threading.Thread(target=_write_until_closed, args=(fifo, line * 4096), daemon=True)
        writer.start()
        try:
            with pytest.raises(MeshError, match=rf"^{esc(fifo)}: the file holds more than the 1\.0 KiB input limit "
                                                r"\(--max-input to raise it\)$"):
                MeshPair.load(fifo, fifo, max_bytes=1024)
        finally:
            writer.join(10)


def _write_until_closed(path, block: bytes) -> None:
    try:
        with open(path, "wb") as f:
            while True:
                f.write(block)
    except (BrokenPipeError, OSError):
        pass


def test_a_device_named_as_a_mesh_is_refused_from_its_first_bytes(tmp_path):
    """/dev/zero and /dev/urandom hold no mesh: they are refused from the first piece read, not
    after the 2 GiB limit (which took 2.5 s and 2 GiB of memory)."""
    import os

    from gpumorph.mesh import load_obj_uv

    for device in ("/dev/zero", "/dev/urandom"):
        if not os.path.exists(device):
            continue
        for suffix, reason in ((".obj", r"not an OBJ file \(it holds a NUL byte, and OBJ is text\)"),
                               (".off", r"not an OFF file \(it holds a NUL byte, and OFF is text\)"),
                               (".ply", r"not a PLY file \(it does not start with 'ply'\)")):
            endless = tmp_path / f"{os.path.basename(device)}{suffix}"
            endless.symlink_to(device)
            with pytest.raises(MeshError, match=rf"^{esc(endless)}: {reason}$"):
                MeshPair.load(endless, endless)
        with pytest.raises(MeshError, match=r"not an OBJ file \(it holds a NUL byte"):
            load_obj_uv(tmp_path / f"{os.path.basename(device)}.obj")


def test_a_npz_pair_must_be_a_regular_file(tmp_path):
    """A zip is read from its end: /dev/zero has none (zipfile once read it until memory ran
    out), a pipe cannot seek. Both are refused before a byte is read."""
    import os

    folder = tmp_path / "folder.npz"
    folder.mkdir()
    with pytest.raises(MeshError, match=rf"^{esc(folder)}: cannot read it as a \.npz pair: it is a directory, "
                                        r"and a \.npz pair must be a regular file"):
        MeshPair.load(folder)
    if os.path.exists("/dev/zero"):
        endless = tmp_path / "zero.npz"
        endless.symlink_to("/dev/zero")
        with pytest.raises(MeshError, match=rf"^{esc(endless)}: cannot read it as a \.npz pair: it is a character device"):
            MeshPair.load(endless)
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "fifo.npz"
        os.mkfifo(fifo)  # nobody writes to it: opening it would wait for ever
        with pytest.raises(MeshError, match=rf"^{esc(fifo)}: cannot read it as a \.npz pair: it is a pipe \(FIFO\)"):
            MeshPair.load(fifo)


def test_a_mesh_file_may_be_a_pipe(tmp_path, pair):
    import os
    import threading

    if not hasattr(os, "mkfifo"):
        pytest.skip("no named pipes here")
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    pair.save(src, dst)
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_bytes(src.read_bytes()), daemon=True)
    writer.start()
    try:
        assert_same_pair(pair, MeshPair.load(fifo, dst))
    finally:
        writer.join(10)


def test_default_input_limit_is_2_gib_and_checked():
    from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES

    assert DEFAULT_MAX_INPUT_BYTES == 2 * 1024**3
    for bad in (0, -5, 1.5, "1G", True, None):
        with pytest.raises(ValueError, match=r"max_bytes must be a positive integer"):
            MeshPair.load("x.npz", max_bytes=bad)


# ----------------------------------------------------------------------------------------------
# Validation: scale, and a source that is not a valid triangulation


@pytest.mark.parametrize("scale", [1e98, 1e-40, 2.0**-320, 1e-98, -1e98])
def test_validation_does_not_depend_on_the_scale(scale):
    """Across the supported range (MAX_COORDINATE, MIN_EXTENT: both ends are in the list)."""
    from gpumorph import gallery

    for name in ("ring", "vortex"):
        base = gallery.example(name, 600)
        pair = MeshPair(base.source * scale, base.target * scale, base.triangles)
        np.testing.assert_array_equal(pair.triangles, base.triangles)  # a negative scale is a half turn
        np.testing.assert_array_equal(pair.inverted, base.inverted)
    V, F = grid(2, 2)
    Q = V.copy()
    Q[4] = [1.0, -0.5]
    inverted = MeshPair(V, Q, F).inverted
    np.testing.assert_array_equal(MeshPair(V * abs(scale), Q * abs(scale), F).inverted, inverted)


def test_extreme_scales_give_no_warnings():
    import warnings

    V, F = grid(3, 3)  # 3 across
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        MeshPair(V * 3e99, V * 1e-100, F)
        for source, target in ((V * 1e300, V), (V, V * 1e-300), (V * 1e-300, V * 1e300)):
            with pytest.raises(MeshError, match="rescale the mesh"):
                MeshPair(source, target, F)


def test_the_supported_range_is_documented_and_exported():
    from gpumorph.mesh import MAX_COORDINATE, MIN_EXTENT

    assert (MAX_COORDINATE, MIN_EXTENT) == (1e100, 1e-100)


RULE = r"; gpumorph works with coordinates between -1e\+100 and 1e\+100, on shapes at least 1e-100 across: rescale the mesh$"


def moved(V, x):
    """V with x added to every x coordinate."""
    return V + [x, 0.0]


@pytest.mark.parametrize("source, target, message", [
    (lambda V: V * 4e99, lambda V: V, r"^the source reaches the coordinate 1\.2e\+100 at vertex 3"),
    (lambda V: moved(V, -2e100), lambda V: V, r"^the source reaches the coordinate -2e\+100 at vertex 0"),
    (lambda V: V, lambda V: V * -1e100, r"^the target reaches the coordinate -3e\+100 at vertex 3"),
    (lambda V: V * 1e-101, lambda V: V, r"^the source is only 3e-101 across \(the larger side of its bounding box\)"),
    (lambda V: V, lambda V: moved(V * 3e-101, 5.0), r"^the target is only 9e-101 across"),
    (lambda V: V * 1e-300, lambda V: V * 1e300, r"^the source is only 3e-300 across"),
])
def test_coordinates_beyond_the_supported_range_are_refused(source, target, message):
    V, F = grid(3, 3)  # coordinates 0 to 3: vertex 1 is (1, 0), vertex 3 is (3, 0)
    with pytest.raises(MeshError, match=message + ".*" + RULE):
        MeshPair(source(V), target(V), F)


def test_the_range_ends_are_accepted_and_a_collapsed_target_too():
    V, F = grid(3, 3)
    at_ends = MeshPair(V / 3 * 1e100, V / 3 * 1e-100, F)  # coordinates up to 1e100; 1e-100 across
    assert len(at_ends.inverted) == 0
    point = MeshPair(V, np.full_like(V, 2.5), F)  # no size: nothing to overflow or underflow
    assert len(point.inverted) == len(F)
    with pytest.raises(MeshError, match=r"^triangle 0 has zero area in the source"):
        MeshPair(np.full_like(V, 1e-200), V, F)  # a source at one point is degenerate, not out of range


def test_a_pair_file_beyond_the_range_is_refused_naming_it(tmp_path):
    V, F = grid(2, 2)
    path = tmp_path / "huge.npz"
    np.savez(path, source=V * 1e155, target=V * 1e155, triangles=F)
    with pytest.raises(MeshError, match=rf"^{esc(path)}: the source reaches the coordinate 2e\+155 at vertex 2"):
        MeshPair.load(path)
    src, dst = tmp_path / "a.obj", tmp_path / "b.obj"
    MeshPair(V, V, F).save(src, dst)
    dst.write_text(dst.read_text().replace("v 2.0 0.0", "v 2e-300 0.0"))
    pair = MeshPair.load(src, dst)  # still 2 across: in range
    assert pair.target[2, 0] == 2e-300
    np.savez(path, source=V * 1e-160, target=V, triangles=F)
    with pytest.raises(MeshError, match=rf"^{esc(path)}: the source is only 2e-160 across"):
        MeshPair.load(path)


def test_no_vertices():
    with pytest.raises(MeshError, match=r"^the mesh has no vertices$"):
        MeshPair(np.zeros((0, 2)), np.zeros((0, 2)), [[0, 1, 2]])


def test_bowtie_vertex():
    V = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.float64)
    with pytest.raises(MeshError, match=r"^vertex 0 is a bowtie: its triangles form 2 fans that meet only at it "
                                        r"\(e\.g\. triangles 0 and 1\)"):
        MeshPair(V, V, [[0, 1, 2], [0, 3, 4]])


def fan(turns: int, k: int, closed: bool = True):
    """k triangles around vertex 0 whose rim turns ``turns`` times around it."""
    angle = 2 * np.pi * turns * np.arange(k) / k
    radius = 1.0 + 0.1 * np.arange(k)
    V = np.concatenate([[[0.0, 0.0]], np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)])
    F = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k if closed else k - 1)]
    return V, np.array(F)


def test_fan_that_turns_twice():
    V, F = fan(2, 7)
    with pytest.raises(MeshError, match=r"^the source overlaps itself at vertex 0: its triangles wind 2 times "
                                        r"around it"):
        MeshPair(V, V, F)


def test_open_fan_over_more_than_a_turn():
    V, F = fan(2, 7, closed=False)
    with pytest.raises(MeshError, match=r"^the source overlaps itself at boundary vertex 0: the angles of its "
                                        r"triangles there sum to 3\.42857 pi, more than 2 pi"):
        MeshPair(V, V, F)


def test_two_closed_fans_at_one_vertex_are_a_bowtie():
    V1, F1 = fan(1, 4)
    V = np.concatenate([V1, V1[1:] * 2.5])  # a second ring of four, joined only at vertex 0
    F = np.concatenate([F1, np.where(F1 > 0, F1 + 4, 0)])
    with pytest.raises(MeshError, match=r"^vertex 0 is a bowtie: its triangles form 2 fans"):
        MeshPair(V, V, F)


def test_boundary_that_crosses_itself():
    from gpumorph import gallery

    curl = gallery.curl(1000)  # the target, a band along a curve with a loop, as a source
    with pytest.raises(MeshError, match=r"^the source overlaps itself: its boundary edges \(\d+, \d+\) and "
                                        r"\(\d+, \d+\) cross$"):
        MeshPair(curl.target, curl.source, curl.triangles)


def two_parts(offset, inner=(2, 2)):
    V, F = grid(2, 2)
    W, G = grid(*inner)
    return np.concatenate([V, W + offset]), np.concatenate([F, G + len(V)])


def test_parts_that_overlap_at_vertices():
    V, F = two_parts([1.0, 1.0])  # vertices of one on vertices of the other
    with pytest.raises(MeshError, match=r"^the source overlaps itself at boundary vertex \d+: its triangles "
                                        r"overlap those at boundary vertex \d+, at the same point$"):
        MeshPair(V, V, F)
    V, F = two_parts([1.0, 0.5])  # a vertex of one on an edge of the other
    with pytest.raises(MeshError, match=r"its triangles overlap those at boundary edge \(\d+, \d+\), which "
                                        r"passes through it"):
        MeshPair(V, V, F)


def test_part_inside_another():
    V, F = two_parts([0.5, 0.5], inner=(1, 1))
    with pytest.raises(MeshError, match=r"^the source overlaps itself: triangle 8 lies on triangle \d+ of another "
                                        r"connected part$"):
        MeshPair(V, V, F)


@pytest.mark.parametrize("offset", [[2.0, 0.0], [2.0, 2.0], [2.0, 0.5], [3.0, 0.0]])
def test_parts_that_touch_or_lie_apart_are_valid(offset):
    V, F = two_parts(offset)
    MeshPair(V, V, F)


def test_part_inside_a_hole_and_a_slit_are_valid():
    V, F = grid(4, 4)
    centre = V[F].mean(axis=1)
    F = F[~((centre > 1) & (centre < 3)).all(axis=1)]  # a square hole (1, 3)^2
    inner, G = grid(1, 1)
    used = np.unique(F)
    renumber = np.full(len(V), -1)
    renumber[used] = np.arange(len(used))
    V = np.concatenate([V[used], inner + 1.5])
    F = np.concatenate([renumber[F], G + len(used)])
    assert MeshPair(V, V, F).n_triangles == len(F)
    # A slit: the square cut from the middle of its left side to its centre.
    V, F = grid(2, 2)
    below = (V[F].mean(axis=1)[:, 1] < 1)[:, None] & (F == 3)
    V, F = np.concatenate([V, V[[3]]]), np.where(below, 9, F)
    MeshPair(V, V, F)


def test_huge_indices_in_edge_adjacency_group_correctly():
    big = 2**40
    edges, tri_a, tri_b = edge_triangle_adjacency([[0, 1, big], [1, big + 1, big]])
    np.testing.assert_array_equal(edges, [[0, 1], [0, big], [1, big], [1, big + 1], [big, big + 1]])
    np.testing.assert_array_equal(tri_b, [-1, -1, 1, -1, -1])


def test_parts_that_touch_up_to_rounding_are_valid():
    # The second part's left side at 0.1 + 0.2, or one ulp left of the first part's right side.
    A, F = np.array([[0, 0], [0.3, 0], [0.3, 0.3], [0, 0.3]]), np.array([[0, 1, 2], [0, 2, 3]])
    for x in (0.1 + 0.2, np.nextafter(0.3, 0)):
        B = np.array([[x, 0.05], [0.6, 0.05], [0.6, 0.25], [x, 0.25]])
        V = np.concatenate([A, B])
        MeshPair(V, V, np.concatenate([F, F + 4]))
    B[[0, 3], 0] = 0.3 - 1e-9  # an overlap well beyond rounding
    V = np.concatenate([A, B])
    with pytest.raises(MeshError, match=r"boundary edges \(1, 2\) and \(4, 5\) cross"):
        MeshPair(V, V, np.concatenate([F, F + 4]))


def test_long_tokens_are_cut_in_messages(tmp_path):
    src = tmp_path / "s.obj"
    src.write_text("v 0 0\nv 1 0\nv 0 1\nf 1 2 %s\n" % ("7" * 5000))
    with pytest.raises(MeshError, match=r"cannot read vertex index '7{40}'\.\.\. \(5000 characters\)$"):
        MeshPair.load(src, src)


def star(spikes: int, inner: float = 0.01):
    """A star of thin spikes around vertex 0: long boundary edges that converge on the centre."""
    angle = np.arange(2 * spikes) * np.pi / spikes
    radius = np.where(np.arange(2 * spikes) % 2 == 0, 1.0, inner)
    V = np.concatenate([[[0.0, 0.0]], np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)])
    F = np.array([[0, 1 + i, 1 + (i + 1) % (2 * spikes)] for i in range(2 * spikes)])
    return V, F


def test_star_of_thin_spikes_validates_without_quadratic_work():
    # Its edges' boxes crowd the centre (pairs of boxes grow as the square of the spikes): the sweep.
    V, F = star(2000)
    MeshPair(V, V, F)
    V, F = np.concatenate([V, V + [0.3, 0.0]]), np.concatenate([F, F + len(V)])  # two, overlapping
    with pytest.raises(MeshError, match=r"the source overlaps itself: its boundary edges .* cross"):
        MeshPair(V, V, F)


@pytest.mark.parametrize("budget", [None, 0])
def test_crossings_and_contacts_by_grid_and_by_sweep(budget):
    from unittest import mock

    from gpumorph import gallery
    from gpumorph.mesh import spatial

    with mock.patch.object(spatial, "GRID_BUDGET", spatial.GRID_BUDGET if budget is None else budget):
        curl = gallery.curl(1000)
        with pytest.raises(MeshError, match=r"boundary edges \(\d+, \d+\) and \(\d+, \d+\) cross"):
            MeshPair(curl.target, curl.source, curl.triangles)
        V, F = two_parts([1.0, 0.5])
        with pytest.raises(MeshError, match=r"which passes through it"):
            MeshPair(V, V, F)
        for offset in ([2.0, 0.0], [2.0, 2.0], [2.0, 0.5]):
            V, F = two_parts(offset)
            MeshPair(V, V, F)
        ring = gallery.ring(3000)
        MeshPair(ring.source, ring.target, ring.triangles)


def test_sizes_that_round_alike_are_given_in_bytes(tmp_path):
    path = tmp_path / "just_over.npz"
    head = npy_header("<f8", (2**27, 2))  # 2 GiB of data and the header: just over the default
    zip_members(path, {"source.npy": head, "target.npy": head, "triangles.npy": head})
    with pytest.raises(MeshError, match=r"'source' would inflate to 2147483648 bytes, over the 2147483647 bytes"):
        MeshPair.load(path, max_bytes=2**31 - 1)


def test_the_dual_graph_reuses_validations_half_edges_only_while_they_describe_the_triangles():
    pair = gallery.example("ring", 3000)
    assert not pair.triangles.flags.writeable  # the sorted half-edges describe these triangles
    halves = pair.take_halfedges()
    assert halves is not None and pair.take_halfedges() is None  # given once
    reused, fresh = topology.dual_graph(pair.triangles, halves), topology.dual_graph(pair.triangles)
    for name in ("pairs", "shared", "labels", "roots", "edges", "edge_of"):
        np.testing.assert_array_equal(getattr(reused, name), getattr(fresh, name))
    clockwise = MeshPair(pair.source, pair.target, pair.triangles[:, [0, 2, 1]])
    assert clockwise.take_halfedges() is None  # flipped by validation: sorted before the flip
    replaced = MeshPair(pair.source, pair.target, pair.triangles)
    replaced.triangles = replaced.triangles.copy()
    assert replaced.take_halfedges() is None
    assert pickle.loads(pickle.dumps(replaced))._halves == (None, None)


def test_column_bounds_are_numpys_bounds_along_the_first_axis():
    from gpumorph.mesh.arrays import column_bounds

    rng = np.random.default_rng(5)
    X = rng.normal(size=(1001, 2)) * [1e-3, 1e6]
    for points in (X, X[::3], np.asfortranarray(X), X[:1]):
        lo, hi = column_bounds(points)
        assert np.array_equal(lo, points.min(axis=0)) and np.array_equal(hi, points.max(axis=0))
    lo, hi = column_bounds(X[:400], X[400:], X[:0])  # over several arrays (an empty one among them)
    assert np.array_equal(lo, X.min(axis=0)) and np.array_equal(hi, X.max(axis=0))
    Y = X.copy()
    Y[7, 1] = np.nan
    lo, hi = column_bounds(Y)
    assert lo[0] == X[:, 0].min() and np.isnan(lo[1]) and np.isnan(hi[1])


@pytest.mark.parametrize("shuffle", ["none", "triangles", "vertices"])
def test_halfedge_sort_routes_give_the_same_stable_edge_order(shuffle):
    from gpumorph.mesh.halfedges import HalfEdges, is_local, stable_edge_order

    pair = gallery.vortex(20000, layout="polar")
    F, n = pair.triangles, pair.n_vertices
    rng = np.random.default_rng(3)
    if shuffle == "triangles":
        F = F[rng.permutation(len(F))]
    elif shuffle == "vertices":
        F = rng.permutation(n)[F]
    halves = HalfEdges(F, n)
    lo, hi = np.minimum(halves.tail, halves.head), np.maximum(halves.tail, halves.head)
    key = lo * n + hi
    assert is_local(lo, n) == (shuffle == "none")
    expected = np.lexsort((np.arange(len(key)), key))  # by key, then by half-edge: stable
    for local in (True, False):
        order, sorted_key = stable_edge_order(key, n, local)
        assert np.array_equal(order, expected) and np.array_equal(sorted_key, key[expected])
    assert np.array_equal(halves.order, expected)
    assert (halves.counts == 2).sum() > 0  # ties: inner edges, each with two half-edges
