"""The Python API's boundary: bad arguments to MeshPair, Morph, MorphChain, compatible_pair,
degenerate_frames, morph_curves and the export helpers are clear exceptions that name the
culprit, never a traceback from inside numpy or Warp, a silently wrong result or a hang."""
import numpy as np
import pytest

from gpumorph import MeshPair, Morph, MorphChain
from gpumorph.errors import MeshError, UsageError

P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
F = np.array([[0, 1, 2], [1, 3, 2]])
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
ANGLES = np.linspace(0, 2 * np.pi, 40, endpoint=False)
CIRCLE = np.c_[np.cos(ANGLES), np.sin(ANGLES)]


@pytest.fixture(scope="module")
def pair():
    return MeshPair(P, 2 * P, F)


@pytest.fixture(scope="module")
def morph(pair):
    return Morph(pair, device="cpu")


@pytest.fixture(scope="module")
def chain():
    return MorphChain([P, 2 * P, 3 * P], F, device="cpu")


# --- Morph -----------------------------------------------------------------------------------

def test_morph_takes_a_mesh_pair_only():
    with pytest.raises(TypeError, match="pair must be a gpumorph.MeshPair, got tuple"):
        Morph((P, 2 * P, F), device="cpu")


@pytest.mark.parametrize("device, error, message", [
    ("gpu", ValueError, r"device 'gpu' is not available \(Warp found: .*cpu"),
    ("cuda:7", ValueError, "device 'cuda:7' is not available"),
    (0, TypeError, "device must be a Warp device name"),
])
def test_morph_names_a_device_it_cannot_have(pair, device, error, message):
    with pytest.raises(error, match=message):
        Morph(pair, device=device)


@pytest.mark.parametrize("root, error, message", [
    (1.5, TypeError, "root must be a whole number"),
    (True, TypeError, "root must be a whole number"),
    ("0", TypeError, "root must be a whole number"),
    (2, ValueError, r"root triangle 2 is out of range \(0..1\)"),
])
def test_morph_root_is_a_triangle_index(pair, root, error, message):
    with pytest.raises(error, match=message):
        Morph(pair, device="cpu", root=root)


@pytest.mark.parametrize("options, error, message", [
    ([1], TypeError, "solver_options must be a dict"),
    ({"tol": -1}, ValueError, "solver option tol must be a finite number > 0, got -1"),
    ({"tol": float("nan")}, ValueError, "solver option tol must be a finite number > 0"),
    ({"max_iter": 0}, ValueError, "solver option max_iter must be a whole number >= 1, got 0"),
    ({"max_iter": 1.5}, ValueError, "solver option max_iter must be a whole number"),
    ({"check_every": True}, ValueError, "solver option check_every must be a whole number"),
])
def test_iterative_solver_options_are_checked(pair, options, error, message):
    with pytest.raises(error, match=message):
        Morph(pair, device="cpu", solver="cg", solver_options=options)


@pytest.mark.parametrize("t, error, message", [
    (float("nan"), ValueError, "t must be a finite number, got nan"),
    (float("inf"), ValueError, "t must be a finite number, got inf"),
    (True, TypeError, "t must be a real number, got True"),
    ("0.5", TypeError, "t must be a real number, got '0.5'"),
    (None, TypeError, "t must be a real number, got None"),
    (np.array([0.5]), TypeError, r"t must be a real number, got an array of shape \(1,\)"),
])
def test_vertices_refuses_a_t_that_is_not_a_finite_number(morph, chain, t, error, message):
    for sequence in (morph, chain):
        with pytest.raises(error, match=message):
            sequence.vertices(t)


def test_vertices_takes_numpy_scalars_and_extrapolates(morph):
    np.testing.assert_allclose(morph.vertices(np.float32(0.5)), 1.5 * P, atol=1e-9)
    np.testing.assert_allclose(morph.vertices(np.array(0.5)), 1.5 * P, atol=1e-9)
    np.testing.assert_allclose(morph.vertices(2), 3 * P, atol=1e-9)  # outside [0, 1]: extrapolates


def test_frames_of_no_times_is_an_empty_array(morph, chain):
    assert morph.frames([]).shape == (0, 4, 2)
    assert chain.frames([]).shape == (0, 4, 2)


def test_frames_name_the_time_that_is_not_finite(morph, chain):
    for sequence in (morph, chain):
        with pytest.raises(ValueError, match=r"times\[1\] must be a finite number, got nan"):
            sequence.frames([0.0, np.nan])
        with pytest.raises(TypeError, match="times must be real numbers"):
            sequence.frames(["a"])
        # a lazy sequence is checked as it is read
        with pytest.raises(ValueError, match=r"times\[2\] must be a finite number, got inf"):
            list(sequence.frame_sequence([0.0, 0.5, np.inf]))


@pytest.mark.parametrize("batch, error, message", [
    (0, ValueError, "batch must be at least 1, got 0"),
    (-1, ValueError, "batch must be at least 1, got -1"),
    (1.5, TypeError, "batch must be a whole number"),
    (True, TypeError, "batch must be a whole number"),
])
def test_batch_is_a_whole_number_of_frames(morph, chain, batch, error, message):
    for sequence in (morph, chain):
        with pytest.raises(error, match=message):
            sequence.frames([0.0, 1.0], batch=batch)


def test_a_batch_larger_than_the_sequence_is_one_block_of_it(morph, chain):
    """frame_sequence(batch=10**9) allocated a billion frames' buffers for two frames; the block
    is the sequence's length at most, and the frames are the same."""
    for sequence in (morph, chain):
        expected = sequence.frames([0.0, 0.5, 1.0], batch=3)
        np.testing.assert_array_equal(sequence.frames([0.0, 0.5, 1.0], batch=10**9), expected)


@pytest.mark.parametrize("index", [-1, 2, 5])
def test_frame_indices_lie_in_the_sequence(morph, chain, index):
    for sequence in (morph, chain):
        with pytest.raises(ValueError, match=f"frame index {index} is out of range for 2 times"):
            list(sequence.frame_sequence([0.0, 1.0], indices=[0, index]))


@pytest.mark.parametrize("V", [np.zeros((3, 2)), np.zeros((4, 3)), np.zeros((4, 2), dtype=complex)])
def test_signed_areas_refuses_vertices_of_another_shape(morph, chain, V):
    # (3, 2) was read past its end by the kernel and gave areas of whatever lay there
    for sequence in (morph, chain):
        with pytest.raises(ValueError, match=r"V must be \(n, 2\) real numbers with n = 4"):
            sequence.signed_areas(V)


def test_signed_areas_checks_a_warp_array(morph):
    import warp as wp

    with pytest.raises(ValueError, match=r"V must be a wp.array of shape \(4,\) and dtype vec2d"):
        morph.signed_areas(wp.zeros(3, dtype=wp.vec2d, device="cpu"))
    np.testing.assert_allclose(morph.signed_areas(wp.array(P, dtype=wp.vec2d, device="cpu")), [0.5, 0.5])


# --- MorphChain ------------------------------------------------------------------------------

def test_chain_durations_must_be_numbers():
    with pytest.raises(UsageError, match="durations must be numbers, got '1,2'"):
        MorphChain([P, 2 * P, 3 * P], F, durations="1,2", device="cpu")
    with pytest.raises(UsageError, match="durations must be numbers"):
        MorphChain([P, 2 * P, 3 * P], F, durations=[True, True], device="cpu")


def test_chain_huge_durations_keep_their_ratios():
    from gpumorph.morph import key_times

    # their sum overflowed: the key times were [0, 0, 1] (1e308 / inf)
    np.testing.assert_allclose(key_times([1e308, 1e308], 3), [0.0, 0.5, 1.0])


def test_chain_needs_a_name_per_keyframe():
    with pytest.raises(UsageError, match="names: 3 keyframes need 3 names, got 1"):
        MorphChain([P, 2 * P, 3 * P], F, names=["a"], device="cpu")


# --- degenerate_frames, morph_curves, check --------------------------------------------------

@pytest.mark.parametrize("count, message", [
    (0, "count must be at least 1, got 0"),
    (-1, "count must be at least 1, got -1"),
    (2.5, "count must be a whole number"),
    (3.0, "count must be a whole number"),
    (True, "count must be a whole number"),
    ("5", "count must be a whole number"),
    (100_001, r"count must be at most 100,000 \(each sampled frame is a solve"),
])
def test_degenerate_frames_count_is_checked(morph, count, message):
    from gpumorph.morph.quality import degenerate_frames

    with pytest.raises(UsageError, match=message):
        degenerate_frames(morph, count)


def test_degenerate_frames_of_one_frame_is_t_0(morph):
    from gpumorph.morph.quality import degenerate_frames

    assert degenerate_frames(morph, 1)["frames"] == 1


@pytest.mark.parametrize("count, message", [
    (1, "count must be at least 2, got 1"),
    (2.0, "count must be a whole number"),
    (False, "count must be a whole number"),
    (10**6, "count must be at most 100,000"),
])
def test_morph_curves_count_is_checked(morph, count, message):
    from gpumorph.plots.curves import morph_curves

    with pytest.raises(UsageError, match=message):
        morph_curves(morph, count)


def test_the_sampling_cap_is_the_command_lines():
    from gpumorph.cli.values import MAX_SAMPLED_FRAMES as CLI_MAX
    from gpumorph.morph import MAX_SAMPLED_FRAMES

    assert MAX_SAMPLED_FRAMES == CLI_MAX == 100_000


def test_check_refuses_what_morph_refuses(pair):
    from gpumorph.morph import check

    with pytest.raises(TypeError, match="root must be a whole number"):
        check(pair, device="cpu", root=0.5)
    with pytest.raises(UsageError, match="frames must be at most 100,000"):
        check(pair, device="cpu", frames=10**6)
    with pytest.raises(ValueError, match="device 'gpu' is not available"):
        check(pair, device="gpu")


# --- compatible_pair -------------------------------------------------------------------------

@pytest.mark.parametrize("options, message", [
    ({"triangles": 10**9}, "triangles 1,000,000,000 is more than the largest pair, 100,000,000 triangles"),
    ({"triangles": 2.5}, "triangles must be a whole number, got 2.5"),
    ({"triangles": True}, "triangles must be a whole number, got True"),
    ({"triangles": float("inf")}, "triangles must be a whole number"),
    ({"points": 20_001}, r"points 20,001 must be at most 20,000 \(points past what the triangles need"),
    ({"points": 2.5}, "points must be a whole number, got 2.5"),
    ({"points": "20"}, "points must be a whole number"),
    ({"max_area": 1e-12}, r"max_area 1e-12: the source's area, 1, makes that about 1,000,000,000,000 triangles, "
                          r"more than the largest pair, 100,000,000: give max_area 1.01e-08 or more"),
    ({"max_area": float("inf")}, "max_area must be a finite number > 0, got inf"),
    ({"max_area": "0.1"}, "max_area must be a number, got '0.1'"),
    ({"threshold": 2.0}, r"threshold must lie in \[0, 1\], got 2.0"),
    ({"match": [[0.5, 1]]}, "landmarks must be integer pairs .*got dtype float64"),
    ({"match": [[True, False]]}, "landmarks must be integer pairs .*got dtype bool"),
])
def test_compatible_pair_refuses_what_the_command_line_refuses(options, message):
    from gpumorph.shapes import compatible_pair

    # each before any work: 10**9 triangles used to run out of memory, a float node was truncated
    with pytest.raises(UsageError, match=message):
        compatible_pair(SQUARE, CIRCLE, **options)


def test_compatible_pair_limits_are_the_command_lines():
    from gpumorph.cli import pair as cli_pair
    from gpumorph.cli.values import MAX_EXAMPLE_TRIANGLES
    from gpumorph.mesh import MAX_OUTLINE_POINTS

    assert cli_pair.MAX_OUTLINE_POINTS == MAX_OUTLINE_POINTS == 20_000
    assert MAX_EXAMPLE_TRIANGLES == 100_000_000


def test_compatible_pair_checks_max_bytes_and_outline_keys():
    from gpumorph.shapes import compatible_pair

    with pytest.raises(ValueError, match="max_bytes must be a positive integer, got 0"):
        compatible_pair(SQUARE, CIRCLE, max_bytes=0)
    # a misspelt "holes" dropped every hole without a word
    with pytest.raises(MeshError, match="a dict outline has the keys 'outer' and 'holes' only, got holez"):
        compatible_pair({"outer": SQUARE, "holez": []}, CIRCLE)


def test_compatible_pair_takes_numpy_numbers():
    from gpumorph.shapes import compatible_pair

    made = compatible_pair(SQUARE, CIRCLE, triangles=np.int64(50), points=np.int32(16))
    assert made.n_triangles > 0


def test_example_triangles_are_capped():
    from gpumorph.gallery import example

    with pytest.raises(ValueError, match="triangles 100,000,001 is more than the largest example, 100,000,000"):
        example("spiral", triangles=100_000_001)


# --- export ----------------------------------------------------------------------------------

def test_export_names_its_frame_limits():
    import gpumorph.export as export
    from gpumorph.export import frames

    assert set(frames.__all__) <= set(export.__all__)
    assert export.MAX_FRAMES == 1_000_000 and export.MAX_COUNT == 2**53
    assert export.frame_index("f_####.png", "f_0007.png", 10) == 7


@pytest.mark.parametrize("count, message", [
    (2.5, "count must be a whole number, got 2.5"),
    (True, "count must be a whole number, got True"),
    ("5", "count must be a whole number"),
    (float("nan"), "count must be a whole number"),
])
def test_frame_counts_are_whole_numbers(count, message):
    from gpumorph.export import FrameTimes, check_count

    with pytest.raises(UsageError, match=message):
        FrameTimes(count)
    with pytest.raises(UsageError, match=message):
        check_count(count)


def test_frame_paths_and_indices_are_checked():
    from gpumorph.export import frame_path, parse_frames

    assert frame_path("f_####.png", 7) == "f_0007.png"
    with pytest.raises(UsageError, match=r"frame index -1 is out of range for 10 frames \(valid: 0 to 9\)"):
        frame_path("f_####.png", -1, 10)  # was f_-001.png
    with pytest.raises(UsageError, match="frame index must be a whole number, got 2.5"):
        frame_path("f_####.png", 2.5, 10)
    with pytest.raises(UsageError, match="a frame index must be a whole number, got 1.5"):
        parse_frames([1.5], 10)  # was frame 1


@pytest.mark.parametrize("options, message", [
    ({"size": (10.5, 10)}, r"size \(10\.5, 10\) must be two whole numbers"),
    ({"size": (True, 10)}, r"size \(True, 10\) must be two whole numbers"),
    ({"samples": 2.5}, r"samples 2\.5 must be a whole number >= 0"),
    ({"samples": True}, r"samples True must be a whole number >= 0"),
    ({"samples": -1}, r"samples -1 must be a whole number >= 0"),
    ({"quality": 2.5}, r"quality 2\.5 must be a whole number from 0 to 10"),
    ({"quality": 11}, r"quality 11 must be a whole number from 0 to 10"),
    ({"wireframe": "yes"}, r"wireframe must be True or False, got 'yes'"),
    ({"highlight_degenerate": 1}, r"highlight_degenerate must be True or False, got 1"),
    ({"colormap": ["cyclic"]}, r"colormap \['cyclic'\] is not one of cyclic, sequential, sequential-frame \(or a Colormap\)"),
])
def test_render_settings_refuse_what_int_and_bool_would_bend(options, message):
    """int() cut 2.5 samples to 2 and took True as 1; bool() took "yes" (and "no") as True."""
    from gpumorph.errors import UsageError
    from gpumorph.export import render_settings

    with pytest.raises(UsageError, match=rf"^{message}$"):
        render_settings("out.mp4", **options)
    settings = render_settings("out.mp4", size=(np.int64(64), 48.0), samples=np.int32(2), quality=5,
                               wireframe=np.bool_(True))
    assert settings["size"] == (64, 48) and settings["samples"] == 2 and settings["wireframe"] is True


def test_a_solid_colormap_is_three_numbers_in_0_1():
    from gpumorph.export import render_settings
    from gpumorph.render import solid_colormap

    assert render_settings("out.mp4", colormap=solid_colormap((1, 0.5, 0)))["colormap"].name == "solid"
    for bad in ((1, 2, 0), (1, 0), "red", None, (np.nan, 0, 0)):
        with pytest.raises(UsageError, match="fill colour .* must be three numbers in"):
            solid_colormap(bad)


def test_the_sampled_measures_take_a_morph_and_say_so():
    from gpumorph.morph.quality import degenerate_frames
    from gpumorph.plots.curves import morph_curves

    from gpumorph.gallery import example

    pair = example("rigid", 60)
    chain = MorphChain([pair.source, pair.target, pair.source], pair.triangles, device="cpu")
    for measure in (degenerate_frames, morph_curves):
        with pytest.raises(TypeError, match=r"^morph must be a gpumorph\.Morph, got MorphChain \(measure each Morph "
                                            r"in its \.segments\)$"):
            measure(chain, 3)
        with pytest.raises(TypeError, match=r"^morph must be a gpumorph\.Morph, got str$"):
            measure("morph", 3)
    assert degenerate_frames(chain.segments[0], 3)["frames"] == 3


def test_meshpair_load_names_an_argument_that_is_no_file_name(tmp_path):
    from gpumorph import MeshPair

    for args, name, kind in (((5,), "path", "int"), ((None,), "path", "NoneType"),
                             ((tmp_path / "a.obj", 3.5), "target_path", "float")):
        with pytest.raises(TypeError, match=rf"^MeshPair.load: {name} must be a file name \(str or os.PathLike\), "
                                            rf"got {kind}$"):
            MeshPair.load(*args)
