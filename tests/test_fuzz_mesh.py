"""Fuzzing MeshPair and its readers: every input ends in a valid MeshPair or a MeshError with a
one-line message (naming the file, for files), never another exception or a warning.

Deterministic (derandomize, no example database) and bounded: small max_examples per
strategy. Cases that once failed are kept below as explicit examples and tests.
"""
from __future__ import annotations

import functools
import io
import itertools
import os
import pathlib
import struct
import tempfile
import warnings
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gpumorph import gallery
from gpumorph.mesh import MeshError, MeshPair, spatial


# GPUMORPH_FUZZ_SCALE=N: N times the examples, from random seeds (a longer hunt, off CI).
FUZZ_SCALE = int(os.environ.get("GPUMORPH_FUZZ_SCALE", "1"))


def fuzz_settings(max_examples: int):
    return settings(
        max_examples=max_examples * FUZZ_SCALE,
        derandomize=FUZZ_SCALE == 1,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


def grid(nx: int, ny: int):
    x, y = np.meshgrid(np.arange(nx + 1, dtype=np.float64), np.arange(ny + 1, dtype=np.float64))
    V = np.stack([x.ravel(), y.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (j * (nx + 1) + i).ravel()
    b, c = a + 1, a + nx + 1
    return V, np.concatenate([np.stack([a, b, c + 1], axis=1), np.stack([a, c + 1, c], axis=1)])


def check_pair(pair: MeshPair) -> None:
    """What every MeshPair promises."""
    P, Q, F = pair.source, pair.target, pair.triangles
    n, m = len(P), len(F)
    assert P.dtype == Q.dtype == np.float64 and P.shape == Q.shape == (n, 2) and n > 0
    assert F.dtype == np.int64 and F.shape == (m, 3) and m > 0
    assert np.isfinite(P).all() and np.isfinite(Q).all()
    assert F.min() >= 0 and F.max() < n and np.array_equal(np.unique(F), np.arange(n))
    scaled = np.ldexp(P, -int(np.frexp(np.abs(P).max())[1]))
    a, b, c = scaled[F[:, 0]], scaled[F[:, 1]], scaled[F[:, 2]]
    assert ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] > 0).all()
    assert pair.inverted.dtype == np.int64 and (np.diff(pair.inverted) > 0).all()


def outcome(call, shown, prefix: str | None = None):
    """call() -> the MeshPair, or None after a MeshError; anything else fails showing the input."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            result = call()
    except MeshError as error:
        message = str(error)
        assert message and "\n" not in message, (message, shown)
        if prefix is not None:
            assert message.startswith(prefix), (message, shown)
        return None
    except Exception as error:  # noqa: BLE001 - the property under test: nothing but MeshError
        pytest.fail(f"{type(error).__name__}: {error}\ninput: {shown!r}")
    check_pair(result)
    return result


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def load_bytes(folder, suffix: str, data: bytes, target: bytes | None = None):
    """Write the bytes to a file (twice over for a mesh pair: SRC DST) and load it."""
    src = folder / f"src{suffix}"
    src.write_bytes(data)
    if suffix == ".npz":
        return outcome(lambda: MeshPair.load(src), data, prefix=str(src))
    dst = folder / f"dst{suffix}"
    dst.write_bytes(data if target is None else target)
    return outcome(lambda: MeshPair.load(src, dst), data, prefix=str(src))


# ----------------------------------------------------------------------------------------------
# Files: random bytes and damaged valid files

SUFFIXES = [".obj", ".off", ".ply", ".npz"]


@fuzz_settings(60)
@given(suffix=st.sampled_from(SUFFIXES), data=st.binary(max_size=600))
@example(suffix=".obj", data=b"v 0 0\nv 1 0\nv 0 1\nf 1 2 99999999999999999999\n")
@example(suffix=".ply", data=b"ply\nformat ascii 1.0\nelement junk 100000000000000000000\nend_header\n")
@example(suffix=".npz", data=b"PK\x03\x04 not really a zip archive")
@example(suffix=".npz", data=np.lib.format.magic(1, 0) + b"\x10\x00{'descr': '<f8'}")  # an .npy, no zip
def test_random_bytes(folder, suffix, data):
    load_bytes(folder, suffix, data)


@fuzz_settings(80)
@given(suffix=st.sampled_from([".obj", ".off", ".ply"]), lines=st.lists(st.sampled_from([
    b"v 0 0", b"v 1 0 0", b"v 0 1", b"v nan 0", b"v 1e999 0", b"v 1 2 3", b"f 1 2 3", b"f -1 -2 -3",
    b"f 1 2 99999999999999999999", b"f 0 1 2", b"f 1/1 2/2 3/3", b"f 1 2 3 4", b"3 0 1 2", b"3 0 1 -5",
    b"4 0 1 2 3", b"OFF", b"OFF 3 1 0", b"-3 1 0", b"3 -1 0", b"0 0 0", b"1 0 0", b"0 1 0",
    b"ply", b"format ascii 1.0", b"format binary_little_endian 1.0", b"element vertex 3",
    b"element vertex -3", b"element face 1", b"element face 99999999999999999999",
    b"element junk 99999999999999999999", b"property float x", b"property float y",
    b"property list uchar int vertex_indices", b"property list char int vertex_indices",
    b"property list float float vertex_indices", b"property list uchar float x", b"end_header",
    b"3 0 1 2", b"-1 0 1 2", b"nan 0 1 2", b"3 0 1 1e30", b"#", b"", b"\xff\xfe",
]), max_size=14))
@example(suffix=".ply", lines=[b"ply", b"format ascii 1.0", b"element vertex 3", b"property float x",
                               b"property float y", b"element face 1", b"property list char int other",
                               b"end_header", b"0 0", b"1 0", b"0 1", b"-1 0 1 2"])
def test_lines_of_known_forms(folder, suffix, lines):
    load_bytes(folder, suffix, b"\n".join(lines) + b"\n")


def ply_binary(P, F, byte_order="<"):
    head = (f"ply\nformat {'binary_little_endian' if byte_order == '<' else 'binary_big_endian'} 1.0\n"
            f"element vertex {len(P)}\nproperty double x\nproperty double y\n"
            f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    body = b"".join(struct.pack(byte_order + "dd", *p) for p in P.tolist())
    body += b"".join(struct.pack(byte_order + "B3i", 3, *f) for f in F.tolist())
    return head + body


@functools.cache
def valid_files() -> dict[str, tuple[str, bytes]]:
    """A small valid pair's source in each format (name -> (suffix, bytes)); npz: the pair."""
    pair = gallery.rigid(triangles=24)
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, suffix, binary in (("obj", ".obj", False), ("off", ".off", False), ("ply", ".ply", False),
                                     ("ply-le", ".ply", True)):
            src, dst = pathlib.Path(folder) / f"src{suffix}", pathlib.Path(folder) / f"dst{suffix}"
            pair.save(src, dst, binary=binary)
            out[name] = (suffix, src.read_bytes())
    out["ply-be"] = (".ply", ply_binary(pair.source, pair.triangles, ">"))
    buffer = io.BytesIO()
    np.savez(buffer, source=pair.source, target=pair.target, triangles=pair.triangles)
    out["npz"] = (".npz", buffer.getvalue())
    return out


def mutate(data: bytes, how: str, where: float, value: int) -> bytes:
    k = int(where * len(data))
    if how == "cut":
        return data[:k]
    if how == "byte":
        return data[:k] + bytes([value % 256]) + data[k + 1 :]
    if how == "insert":
        return data[:k] + bytes([value % 256]) * (1 + value % 7) + data[k:]
    if how == "shuffle":
        lines = data.split(b"\n")
        rng = np.random.default_rng(abs(value))
        return b"\n".join(lines[i] for i in rng.permutation(len(lines)))
    if how == "counts":  # a PLY / OFF header whose counts lie
        for word in (b"element vertex ", b"element face "):
            i = data.find(word)
            if i >= 0:
                j = data.find(b"\n", i)
                data = data[: i + len(word)] + str(value).encode() + data[j:]
        if data.startswith(b"OFF"):
            lines = data.split(b"\n")
            lines[2] = f"{value} {value // 2} 0".encode()
            data = b"\n".join(lines)
        return data
    if how == "byte order":
        swap = {b"binary_little_endian": b"binary_big_endian", b"binary_big_endian": b"binary_little_endian"}
        for old, new in swap.items():
            if old in data:
                return data.replace(old, new, 1)
        return data
    raise AssertionError(how)


@fuzz_settings(150)
@given(
    name=st.sampled_from(["obj", "off", "ply", "ply-le", "ply-be", "npz"]),
    how=st.sampled_from(["cut", "byte", "insert", "shuffle", "counts", "byte order"]),
    where=st.floats(0, 1),
    value=st.sampled_from([0, 1, 2, 3, 7, 255, -1, -3, 2**31, 2**63, 10**30]) | st.integers(-(2**40), 2**40),
)
def test_damaged_valid_files(folder, name, how, where, value):
    suffix, data = valid_files()[name]
    load_bytes(folder, suffix, mutate(data, how, where, value), target=data)


def test_undamaged_files_load(folder):
    for name, (suffix, data) in valid_files().items():
        assert load_bytes(folder, suffix, data) is not None, name


# ----------------------------------------------------------------------------------------------
# npz: dtypes, shapes, keys, objects

ARRAYS = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint64, np.bool_, np.complex64]),
               hnp.array_shapes(min_dims=0, max_dims=3, max_side=5)),
    hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(2))),
    hnp.arrays(np.int64, st.tuples(st.integers(0, 4), st.just(3)), elements=st.integers(-3, 8)),
    st.just(np.array(["a", "b"])),
    st.just(np.array([[0, 1, 2]], dtype=object)),
)


def npz_bytes(arrays: dict, compress: bool) -> bytes:
    buffer = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buffer, **arrays)
    return buffer.getvalue()


@fuzz_settings(80)
@given(
    arrays=st.dictionaries(st.sampled_from(["source", "target", "triangles", "extra", "faces"]), ARRAYS, max_size=5),
    compress=st.booleans(),
)
def test_npz_arrays(folder, arrays, compress):
    load_bytes(folder, ".npz", npz_bytes(arrays, compress))


def test_npz_object_arrays_are_never_unpickled(folder, monkeypatch):
    import pickle

    def refuse(*args, **kwargs):
        raise AssertionError("unpickled")

    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    V = np.zeros((3, 2))
    data = npz_bytes({"source": np.array([V], dtype=object), "target": V, "triangles": np.array([[0, 1, 2]])}, False)
    with pytest.raises(MeshError, match=r"'source' holds Python objects .* never unpickled"):
        MeshPair.load(write(folder, "objects.npz", data))


def write(folder, name, data: bytes):
    path = folder / name
    path.write_bytes(data)
    return path


# ----------------------------------------------------------------------------------------------
# MeshPair(P, Q, F) directly: random arrays, and damaged valid meshes


@fuzz_settings(150)
@given(
    P=hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.integers(1, 3)),
                 elements=st.floats(allow_nan=True, allow_infinity=True, width=64)),
    Q=hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(2))),
    F=hnp.arrays(st.sampled_from([np.int64, np.uint64, np.int8, np.float64]),
                 st.tuples(st.integers(0, 5), st.integers(2, 4))),
)
def test_random_arrays(P, Q, F):
    outcome(lambda: MeshPair(P, Q, F), (P, Q, F))


def brute_force_valid(V: list, F: list) -> bool:
    """Whether integer vertices V and triangles F form a valid triangulation: every vertex used,
    no repeated vertex or triangle, nonzero areas of one sign, each edge on at most two
    triangles traversed oppositely, one fan per vertex, and no two triangles whose interiors
    overlap (separating axis test, exact in integers)."""
    n = len(V)
    if not F or n == 0 or any(not 0 <= i < n for t in F for i in t):
        return False
    if {i for t in F for i in t} != set(range(n)) or any(len(set(t)) < 3 for t in F):
        return False
    if len({frozenset(t) for t in F}) < len(F):
        return False

    def orient(a, b, c):
        return (V[b][0] - V[a][0]) * (V[c][1] - V[a][1]) - (V[b][1] - V[a][1]) * (V[c][0] - V[a][0])

    signs = {np.sign(orient(*t)) for t in F}
    if 0 in signs or len(signs) > 1:
        return False
    if signs == {-1}:
        F = [(a, c, b) for a, b, c in F]
    directed = [(t[k], t[(k + 1) % 3]) for t in F for k in range(3)]
    if len(set(directed)) < len(directed):
        return False  # an edge traversed twice the same way, or on three triangles
    for v in range(n):
        at = [t for t in F if v in t]
        fans = {id(t): {id(t)} for t in at}
        for s, t in itertools.combinations(at, 2):
            if len(set(s) & set(t)) == 2:
                joined = fans[id(s)] | fans[id(t)]
                for u in joined:
                    fans[u] = joined
        if len({frozenset(f) for f in fans.values()}) > 1:
            return False

    def apart(s, t):
        # Interiors disjoint iff t lies in the closed outer half-plane of an edge of s.
        return any(all(orient(s[k], s[(k + 1) % 3], w) <= 0 for w in t) for k in range(3))

    return not any(not apart(s, t) and not apart(t, s) for s, t in itertools.combinations(F, 2))


def counter_clockwise(V: list, F: list) -> tuple[list, list]:
    """Triangles turned counter-clockwise (flat ones kept), only the vertices they use, renumbered."""
    def orient(a, b, c):
        return (V[b][0] - V[a][0]) * (V[c][1] - V[a][1]) - (V[b][1] - V[a][1]) * (V[c][0] - V[a][0])

    F = [(a, c, b) if orient(a, b, c) < 0 else (a, b, c) for a, b, c in F]
    used = sorted({i for t in F for i in t})
    renumber = {old: new for new, old in enumerate(used)}
    return [V[i] for i in used], [tuple(renumber[i] for i in t) for t in F]


def small_meshes(max_vertices=7, max_triangles=8, span=4):
    """Random counter-clockwise triangles over a few integer points: mostly overlapping."""
    return st.integers(3, max_vertices).flatmap(lambda n: st.tuples(
        st.lists(st.tuples(st.integers(0, span), st.integers(0, span)), min_size=n, max_size=n, unique=True),
        st.lists(st.permutations(range(n)).map(lambda p: tuple(p[:3])), min_size=1, max_size=max_triangles,
                 unique_by=frozenset),
    )).map(lambda mesh: counter_clockwise(*mesh))


def delaunay_meshes():
    """Triangulations of random integer points, less some triangles and with a vertex moved:
    mostly valid, or invalid in one way (bowtie, fold, overlap)."""
    from scipy.spatial import Delaunay

    def build(args):
        points, drop, moved, to = args
        pts = np.unique(np.array(points, dtype=float), axis=0)
        if len(pts) < 3 or np.linalg.matrix_rank(pts - pts[0]) < 2:
            return [(0, 0), (1, 0), (0, 1)], [(0, 1, 2)]
        F = [tuple(int(i) for i in t) for t in Delaunay(pts).simplices]
        F = [t for k, t in enumerate(F) if k not in drop] or F[:1]
        V = [tuple(int(x) for x in p) for p in pts]
        if moved is not None:
            V[moved % len(V)] = to
        return counter_clockwise(V, F)

    return st.tuples(
        st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=3, max_size=12),
        st.sets(st.integers(0, 20), max_size=4),
        st.none() | st.integers(0, 20),
        st.tuples(st.integers(-2, 8), st.integers(-2, 8)),
    ).map(build)


def parts_mesh(parts) -> tuple[list, list]:
    """Small integer grids [(nx, ny, x0, y0, holed, spacing)] side by side in one mesh; a holed
    grid (3 x 3 or more) lacks the triangles away from its rim."""
    V, F = [], []
    for nx, ny, x0, y0, holed, spacing in parts:
        G, T = grid(nx, ny)
        if holed and nx >= 3 and ny >= 3:
            centre = G[T].mean(axis=1)
            T = T[~((centre > 1).all(axis=1) & (centre < [nx - 1, ny - 1]).all(axis=1))]
        used = np.unique(T)
        renumber = np.full(len(G), -1)
        renumber[used] = np.arange(len(used)) + len(V)
        V += [(int(x) * spacing + x0, int(y) * spacing + y0) for x, y in G[used]]
        F += [tuple(int(i) for i in renumber[t]) for t in T]
    return V, F


def grid_parts():
    """Two or three grids placed apart, touching, overlapping or nested: the cases where only
    the checks of the whole boundary and of the parts see the overlap."""
    part = st.tuples(st.integers(1, 4), st.integers(1, 4), st.integers(-1, 5), st.integers(-1, 5), st.booleans(),
                     st.sampled_from([1, 1, 2, 3]))
    return st.lists(part, min_size=2, max_size=3).map(parts_mesh)


def fans():
    """k triangles around vertex 0 whose outer corners turn once or twice around it, closed
    (an interior vertex) or open: only the angle sums see a second turn."""
    def build(args):
        turns, k, radii, jitter, closed = args
        angles = 2 * np.pi * turns * (np.arange(k) + np.array(jitter[:k]) * 0.3) / k
        rim = np.round(np.array(radii[:k])[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1))
        V = [(0, 0)] + [(int(x), int(y)) for x, y in rim]
        F = [(0, 1 + i, 1 + (i + 1) % k) for i in range(k if closed else k - 1)]
        return V, F

    return st.tuples(
        st.sampled_from([1, 2]), st.integers(3, 9),
        st.lists(st.integers(2, 5), min_size=9, max_size=9),
        st.lists(st.floats(-1, 1), min_size=9, max_size=9),
        st.booleans(),
    ).filter(lambda a: a[1] >= 3 * a[0] + 1).map(build)


def agrees_with_brute_force(V, F):
    """MeshPair accepts the mesh exactly when the brute force does, with the boundary's
    candidate pairs from the grid and from the sweep."""
    P = np.array(V, dtype=np.float64).reshape(-1, 2)
    valid = brute_force_valid(V, F)
    for budget in (spatial.GRID_BUDGET, 0):
        with mock.patch.object(spatial, "GRID_BUDGET", budget):
            accepted = outcome(lambda: MeshPair(P, P, np.array(F, dtype=np.int64)), (V, F)) is not None
        assert accepted == valid, (accepted, budget, V, F)


@fuzz_settings(300)
@given(mesh=small_meshes())
@example(mesh=([(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)], [(0, 1, 2), (0, 3, 4)]))  # bowtie
def test_small_meshes_agree_with_brute_force(mesh):
    agrees_with_brute_force(*mesh)


@fuzz_settings(150)
@given(mesh=delaunay_meshes())
def test_near_valid_meshes_agree_with_brute_force(mesh):
    agrees_with_brute_force(*mesh)


@fuzz_settings(100)
@given(mesh=fans())
def test_fans_agree_with_brute_force(mesh):
    agrees_with_brute_force(*mesh)


@fuzz_settings(150)
@given(mesh=grid_parts())
@example(mesh=parts_mesh([(4, 4, 0, 0, False, 1), (1, 1, 1, 1, False, 1)]))  # nested: only the parts check
@example(mesh=parts_mesh([(5, 5, 0, 0, True, 1), (1, 1, 2, 2, False, 1)]))  # inside a hole: valid
@example(mesh=parts_mesh([(2, 2, 0, 0, False, 1), (2, 2, 0, 0, False, 1)]))  # the same part twice
@example(mesh=parts_mesh([(2, 2, 0, 0, False, 1), (2, 2, 2, 0, False, 1)]))  # touching along an edge
@example(mesh=parts_mesh([(1, 1, 0, 0, False, 2), (1, 1, 1, 1, False, 2)]))  # edges crossing
def test_placed_parts_agree_with_brute_force(mesh):
    agrees_with_brute_force(*mesh)


DAMAGE = ["nan", "inf", "huge index", "negative index", "third triangle on an edge", "bowtie", "flip one",
          "isolated vertex", "duplicate", "empty", "no vertices", "scale"]  # "scale" alone keeps it valid


@fuzz_settings(120)
@given(
    size=st.tuples(st.integers(1, 4), st.integers(1, 4)),
    damage=st.sampled_from(DAMAGE),
    where=st.integers(0, 10**6),
    scale=st.sampled_from([1e98, 1e-40, 2.0**-320, 1e-98, -1e98]),
)
def test_damaged_meshes(size, damage, where, scale):
    V, F = grid(*size)
    Q = V * 1.5 + 0.25
    t, v = where % len(F), where % len(V)
    if damage == "nan":
        V[v, where % 2] = np.nan
    elif damage == "inf":
        Q[v, where % 2] = -np.inf
    elif damage == "huge index":
        F = F.astype(np.uint64)
        F[t, where % 3] = np.iinfo(np.uint64).max - where
    elif damage == "negative index":
        F[t, where % 3] = -1 - where
    elif damage == "third triangle on an edge":
        a, b = F[t, 0], F[t, 1]
        V = np.concatenate([V, [V[a] + V[b] - V[F[t, 2]]], [V[a] - V[b] + V[F[t, 2]]]])
        F = np.concatenate([F, [[b, a, len(V) - 2], [a, b, len(V) - 1]]])
    elif damage == "bowtie":  # a triangle beyond the top right corner, joined only there
        corner = int(np.argmax(V.sum(axis=1)))
        V = np.concatenate([V, V[corner] + [[1.0, 0.0], [0.0, 1.0]]])
        F = np.concatenate([F, [[corner, len(V) - 2, len(V) - 1]]])
    elif damage == "flip one":
        F[t] = F[t, ::-1]
    elif damage == "isolated vertex":
        V = np.concatenate([V, [[-5.0, -5.0]]])
    elif damage == "duplicate":
        F = np.concatenate([F, F[[t]][:, [1, 2, 0]]])
    elif damage == "empty":
        F = F[:0]
    elif damage == "no vertices":
        V = V[:0]
    elif damage == "scale":
        V, Q = V * scale, Q * scale
    if len(Q) != len(V):
        Q = V * 1.5 + 0.25
    pair = outcome(lambda: MeshPair(V, Q, F), (V, Q, F, damage))
    # Every damage is refused; a valid mesh at any scale is accepted as it is.
    assert (pair is not None) == (damage == "scale"), (damage, size, where)
