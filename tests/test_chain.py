"""Keyframe chains: MorphChain (cumulative angles, keyframes passed exactly, durations, ease),
the frame timeline (--hold, --pingpong), the per-frame colours and the command line."""
import json
import subprocess
import sys

import numpy as np
import pytest

from gpumorph import Morph, MorphChain, gallery
from gpumorph.cli import main
from gpumorph.devices import host_device
from gpumorph.errors import MeshError, UsageError
from gpumorph.export import FrameTimes
from gpumorph.export.timeline import FrameTimeline, timeline_length
from gpumorph.morph import key_times
from gpumorph.render import Renderer

# the CLI tests' device: Warp's CPU device, or cuda:0 where the CPU cannot compile kernels
HOST = host_device()

TWO_PI = 2.0 * np.pi


@pytest.fixture(scope="module")
def turn():
    """The vortex square and the same square twisted a full turn at its centre (boundary fixed)."""
    return gallery.vortex(400, twist=TWO_PI)


@pytest.fixture(scope="module")
def there_and_back(turn, host_device_name):
    """K0 = the square, K1 = its centre turned a full turn, K2 = the square again."""
    return MorphChain([turn.source, turn.target, turn.source], turn.triangles, device=host_device_name,
                      solver="direct")


@pytest.fixture(scope="module")
def host_device_name():
    from gpumorph.devices import host_device

    return host_device()


def diameter(*arrays):
    X = np.vstack(arrays)
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


def test_a_full_turn_is_kept_across_the_keyframe(there_and_back, turn):
    chain = there_and_back
    A = chain.keyframe_angles
    assert A.shape == (3, turn.n_triangles) and np.all(A[0] == 0.0)
    # at the middle keyframe the centre has turned a whole turn and the fixed rim has not
    assert A[1].max() == pytest.approx(TWO_PI, abs=0.1)
    assert A[1].max() - A[1].min() > TWO_PI - 0.1
    # the second segment turns it back: the cumulative angle returns to 0, nothing "unwinds"
    # a turn at the keyframe (its own angles start from 0 where the first segment ended)
    np.testing.assert_allclose(A[2], 0.0, atol=1e-9)
    np.testing.assert_allclose(chain.segments[1].angles, -chain.segments[0].angles, atol=1e-9)
    before, at, after = (chain.angles_at(t) for t in (0.5 - 1e-9, 0.5, 0.5 + 1e-9))
    np.testing.assert_array_equal(at, A[1])
    assert np.abs(before - at).max() < 1e-6 and np.abs(after - at).max() < 1e-6
    # the colour scale of sequential maps: each triangle's largest turn, the centre's full turn
    assert chain.angles.max() == pytest.approx(TWO_PI, abs=0.1)


def test_the_chain_passes_through_each_keyframe_and_folds_nothing(there_and_back, turn):
    chain = there_and_back
    d = diameter(turn.source, turn.target)
    for t, K in zip(chain.key_times, (turn.source, turn.target, turn.source)):
        assert np.abs(chain.vertices(t) - K).max() <= 1e-9 * d
    frames = chain.frames(np.linspace(0.0, 1.0, 21))
    assert min(float(chain.signed_areas(V).min()) for V in frames) > 0.0
    # frames mid-segment are not the keyframes: it moves
    assert np.abs(frames[5] - turn.source).max() > 0.05 * d


def test_durations_place_the_keyframes(turn, host_device_name):
    np.testing.assert_array_equal(key_times(None, 3), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(key_times([1, 3], 3), [0.0, 0.25, 1.0])
    np.testing.assert_allclose(key_times([2, 1, 1], 4), [0.0, 0.5, 0.75, 1.0])
    for bad in ([1], [1, 0], [1, -2], [1, float("nan")]):
        with pytest.raises(UsageError):
            key_times(bad, 3)
    chain = MorphChain([turn.source, turn.target, turn.source], turn.triangles, durations=[1, 3],
                       device=host_device_name, solver="direct")
    d = diameter(turn.source, turn.target)
    assert np.abs(chain.vertices(0.25) - turn.target).max() <= 1e-9 * d
    assert np.abs(chain.vertices(0.5) - turn.target).max() > 0.01 * d
    assert chain.locate(0.25) == (1, 0.0) and chain.locate(0.625) == (1, 0.5)


def test_a_chain_of_two_is_the_morph_of_the_pair(turn, host_device_name):
    morph = Morph(turn, device=host_device_name, solver="direct")
    chain = MorphChain([turn.source, turn.target], turn.triangles, device=host_device_name, solver="direct")
    np.testing.assert_array_equal(chain.keyframe_angles[1], morph.angles)
    for t in (0.0, 0.3, 0.5, 1.0):
        np.testing.assert_array_equal(chain.vertices(t), morph.vertices(t))
    times = np.linspace(0.0, 1.0, 7)
    np.testing.assert_array_equal(chain.frames(times, batch=3), morph.frames(times, batch=3))


def test_smoothstep_comes_to_rest_at_every_keyframe(turn, host_device_name):
    keys = [turn.source, turn.target, turn.source]
    smooth = MorphChain(keys, turn.triangles, ease="smoothstep", device=host_device_name, solver="direct")
    linear = MorphChain(keys, turn.triangles, device=host_device_name, solver="direct")
    h = 1e-4
    for t in (0.0, 0.5, 1.0):
        for side in (-1.0, 1.0):
            if not 0.0 <= t + side * h <= 1.0:
                continue
            speed = {name: np.abs(c.vertices(t + side * h) - c.vertices(t)).max() / h
                     for name, c in (("smooth", smooth), ("linear", linear))}
            assert speed["linear"] > 0.1  # the linear chain moves at its segments' own pace
            assert speed["smooth"] < 1e-2 * speed["linear"]
    # mid-segment the ease moves faster than linear (it makes up for the rest at the ends)
    mid = {name: np.abs(c.vertices(0.25 + h) - c.vertices(0.25)).max() / h
           for name, c in (("smooth", smooth), ("linear", linear))}
    assert mid["smooth"] > 1.3 * mid["linear"]


def test_frames_depend_only_on_their_block(there_and_back):
    """A farm chunk's frames equal those of a one-process run, bit for bit."""
    chain = there_and_back
    timeline = FrameTimeline(9, chain.key_times, "smoothstep", hold=1, pingpong=True)
    whole = {k: V.numpy().copy() for k, V in chain.frame_sequence(timeline, batch=4)}
    assert len(whole) == len(timeline)
    chunk = {k: V.numpy().copy() for k, V in chain.frame_sequence(timeline, indices=[6, 7, 13], batch=4)}
    for k, V in chunk.items():
        np.testing.assert_array_equal(V, whole[k])
    assert chain.info is not None and chain.info["converged"]


def test_multigrid_segments_start_from_their_key_frames_and_chunks_match(turn, host_device_name):
    """The CUDA default (amg, key frames within each segment), here on the host device."""
    chain = MorphChain([turn.source, turn.target, turn.source], turn.triangles, device=host_device_name,
                       solver="amg")
    assert chain.key_frames and chain.key_seconds == 0.0
    timeline = FrameTimeline(41, chain.key_times, "smoothstep", hold=1)
    whole = {k: V.numpy().copy() for k, V in chain.frame_sequence(timeline, batch=4)}
    assert chain.key_seconds > 0.0  # each segment solved its key frames once, for this sequence
    part = {k: V.numpy().copy() for k, V in chain.frame_sequence(timeline, indices=[9, 10, 21, 30], batch=4)}
    for k, V in part.items():
        np.testing.assert_array_equal(V, whole[k])
    d = diameter(turn.source, turn.target)
    keys = [k for k in timeline.keyframe_frames]
    for k, K in zip(keys[::2], (turn.source, turn.target, turn.source)):
        assert np.abs(whole[k] - K).max() <= 1e-6 * d
    assert chain.info["converged"]


def test_keyframe_errors_name_the_keyframe(turn):
    folded = turn.target.copy()
    folded[[1, 2]] = folded[[2, 1]]
    with pytest.raises(MeshError, match="keyframe 1 -> keyframe 2"):
        MorphChain([turn.source, folded, turn.source], turn.triangles, device="cpu")
    with pytest.raises(UsageError):
        MorphChain([turn.source], turn.triangles)


def test_timeline_frames_holds_and_pingpong():
    T = [0.0, 0.5, 1.0]
    plain = FrameTimeline(10, T)
    assert len(plain) == 10 and plain[0] == 0.0 and plain[9] == 1.0
    held = FrameTimeline(10, T, hold=2)
    assert len(held) == 16 == timeline_length(10, 3, hold=2)
    # every keyframe is a frame of its own, held for 2 more
    assert [held[k] for k in held.keyframe_frames] == [0.0] * 3 + [0.5] * 3 + [1.0] * 3
    assert np.all(np.diff(held[:]) >= 0.0)
    back = FrameTimeline(10, T, hold=2, pingpong=True)
    assert len(back) == 29 == timeline_length(10, 3, hold=2, pingpong=True)
    values = back[:]
    turning = int(np.argmax(values))
    # the last keyframe: once plus its 2 holds, not repeated by the return; the run ends at 0
    assert list(values[turning : turning + 4]) == [1.0, 1.0, 1.0, values[turning + 3]] and values[turning + 3] < 1
    assert values[-1] == 0.0 and values[-3:].tolist() == [0.0, 0.0, 0.0]
    # without the holds, the way back is the way there reversed
    path = values[np.concatenate([[True], np.diff(values) != 0])]
    np.testing.assert_array_equal(path, path[::-1])
    assert len(path) == 2 * 10 - 1
    # two keyframes: a pair's FrameTimes, bit for bit, eased or not
    for ease in ("linear", "smoothstep", "ease-in-out"):
        np.testing.assert_array_equal(FrameTimeline(13, [0.0, 1.0], ease)[:], FrameTimes(13, ease)[:])
    # smoothstep within segments: frame steps shrink toward each keyframe
    eased = FrameTimeline(21, T, "smoothstep")[:]
    steps = np.diff(eased)
    assert steps[9] < steps[5] and steps[10] < steps[15]
    with pytest.raises(UsageError):
        FrameTimeline(2, T)
    with pytest.raises(UsageError, match="too short"):
        FrameTimeline(4, [0.0, 0.01, 1.0])


def test_renderer_draws_a_frames_own_angles(gl_context, turn):
    ctx = gl_context("egl")
    V = turn.target
    angles = np.linspace(-3.0, 9.0, turn.n_triangles)
    for colormap in ("cyclic", "sequential-frame"):
        with Renderer(ctx, turn.triangles, angles, size=(96, 96), colormap=colormap) as usual, \
                Renderer(ctx, turn.triangles, np.zeros_like(angles), size=(96, 96), colormap=colormap) as given:
            expected = usual.render(V, 0.7)
            given.submit(V, 0.2, angles=0.7 * angles)
            got = given.collect()
            given.submit(V, 0.7)  # back to t * a_T (all zero: one colour)
            flat = given.collect()
        assert np.abs(got.astype(int) - expected.astype(int)).max() <= 1
        assert not np.array_equal(flat, expected)


@pytest.fixture(scope="module")
def keyframe_files(tmp_path_factory, turn):
    folder = tmp_path_factory.mktemp("keys")
    paths = [folder / name for name in ("k0.obj", "k1.obj", "k2.obj")]
    turn.save(paths[0], paths[1])
    paths[2].write_bytes(paths[0].read_bytes())
    return paths


def render_args(*args):
    return ["render", *map(str, args), "--size", "64x48", "--gl-backend", "egl", "--device", HOST,
            "--samples", "0"]


def test_cli_chain_frame_counts(tmp_path, keyframe_files, gl_context):
    gl_context("egl")  # skips where EGL is missing
    out = tmp_path / "a" / "f.png"
    assert main(render_args(*keyframe_files, "-o", out, "--count", "10", "--hold", "2")) == 0
    assert len(list(out.parent.glob("f_*.png"))) == 16
    out = tmp_path / "b" / "f.png"
    assert main(render_args(*keyframe_files, "-o", out, "--count", "5", "--hold", "1", "--pingpong",
                            "--durations", "1,3", "--ease", "smoothstep")) == 0
    assert len(list(out.parent.glob("f_*.png"))) == 9 + 1 * 5
    # a pair takes --pingpong too: 5 frames there, 4 back
    out = tmp_path / "c" / "f.png"
    assert main(render_args(*keyframe_files[:2], "-o", out, "--count", "5", "--pingpong")) == 0
    frames = sorted(out.parent.glob("f_*.png"))
    assert len(frames) == 9
    assert frames[0].read_bytes() == frames[8].read_bytes() and frames[3].read_bytes() == frames[5].read_bytes()


@pytest.mark.parametrize("durations", ["1,2,3", "1,-2", "1,0", "1,x", ""])
def test_cli_bad_durations_exit_2_in_one_line(tmp_path, keyframe_files, capsys, durations):
    code = main(render_args(*keyframe_files, "-o", tmp_path / "f.png", f"--durations={durations}"))
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "--durations" in err
    assert not list(tmp_path.glob("f_*.png"))


def test_a_chain_on_farm_workers_writes_the_one_process_files(tmp_path, keyframe_files, gl_context):
    pytest.importorskip("distributed")
    gl_context("egl")
    timing = ["--count", "7", "--hold", "1", "--pingpong", "--ease", "smoothstep", "--durations", "1,2"]
    alone, farmed = tmp_path / "alone", tmp_path / "farm"
    assert main(render_args(*keyframe_files, "-o", alone / "f.png", *timing)) == 0
    args = render_args(*keyframe_files, "-o", farmed / "f.png", *timing, "--workers", "2", "--chunk-size", "3")
    result = subprocess.run([sys.executable, "-m", "gpumorph", *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    frames = {path.name: path.read_bytes() for path in sorted(alone.glob("f_*.png"))}
    assert len(frames) == timeline_length(7, 3, hold=1, pingpong=True) == 18
    assert {path.name: path.read_bytes() for path in sorted(farmed.glob("f_*.png"))} == frames


def test_cli_help_says_how_many_frames_and_bad_holds_are_one_line(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--count 10 --hold 2 with 3 keyframes writes 10 + 2*3 = 16 frames" in text
    assert main(["render", "a.obj", "b.obj", "c.obj", "-o", "f.png", "--hold=-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--hold" in err and "at least 0" in err


def test_cli_dry_run_plans_the_timeline(tmp_path, keyframe_files, capsys):
    import json

    assert main(render_args(*keyframe_files, "-o", tmp_path / "f.png", "--count", "5", "--hold", "1",
                            "--dry-run")) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["count"] == 8 and [item["t"] for item in plan["frames"]] == [0, 0, 0.25, 0.5, 0.5, 0.75, 1, 1]


def test_texture_takes_a_timed_pair_and_refuses_a_chain(tmp_path, keyframe_files, capsys, gl_context):
    import imageio.v3 as iio

    gl_context("egl")
    picture = tmp_path / "pic.png"
    iio.imwrite(picture, np.full((16, 16, 3), (200, 30, 30), dtype=np.uint8))
    out = tmp_path / "pair" / "f.png"
    assert main(render_args(*keyframe_files[:2], "-o", out, "--count", "3", "--hold", "1", "--texture", picture)) == 0
    frames = sorted(out.parent.glob("f_*.png"))
    assert len(frames) == 5
    first = iio.imread(frames[0])
    assert (np.abs(first[..., :3].astype(int) - (200, 30, 30)).max(axis=-1) < 8).mean() > 0.05  # the picture drawn
    capsys.readouterr()
    code = main(render_args(*keyframe_files, "-o", tmp_path / "chain" / "f.png", "--texture", picture))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not a keyframe chain" in err
    assert not (tmp_path / "chain").exists() or not list((tmp_path / "chain").iterdir())


def test_a_long_timeline_holds_no_array_of_its_frames():
    """As FrameTimes: a farm task of a long keyframe job pays for its own frames only."""
    huge = FrameTimeline(10**15, [0.0, 0.5, 1.0], "smoothstep", hold=2, pingpong=True)
    assert len(huge) == timeline_length(10**15, 3, 2, True)
    assert huge[0] == huge[2] == 0.0 and huge[-1] == 0.0 and huge[-3] == 0.0
    assert huge[(10**15 - 1) // 2 + 2 + 1] == 0.5  # keyframe 1 (after keyframe 0's two copies)
    assert huge[10**15 + 2 * 3 - 1] == 1.0  # the last keyframe's last copy, where the way back starts
    assert 0.0 < huge[10**15 // 4] < 0.5


def test_a_timeline_longer_than_the_longest_animation_is_refused():
    from gpumorph.export.frames import MAX_COUNT

    with pytest.raises(UsageError, match="count 6 with hold 10000000000000000 makes 30,000,000,000,000,006 frames, "
                                         "more than the longest animation"):
        FrameTimeline(6, [0.0, 0.5, 1.0], hold=10**16)
    with pytest.raises(UsageError, match="with hold 0 and pingpong makes .* more than the longest animation"):
        FrameTimeline(MAX_COUNT, [0.0, 1.0], pingpong=True)
    assert len(FrameTimeline(MAX_COUNT, [0.0, 1.0])) == MAX_COUNT


def test_a_chain_of_too_many_frames_is_refused_before_any_work(tmp_path, capsys):
    pair = gallery.example("spiral", 50)
    pair.save(tmp_path / "k0.obj", tmp_path / "k1.obj")
    (tmp_path / "k2.obj").write_bytes((tmp_path / "k0.obj").read_bytes())
    keys = [str(tmp_path / f"k{k}.obj") for k in range(3)]
    out = tmp_path / "ch" / "f_####.png"
    for extra in (["--dry-run"], ["--pingpong"]):
        assert main(["render", "--device", HOST, "--count", "6", *keys, "-o", str(out), "--hold", "1000000000",
                     *extra]) == 2
        timing = "--hold 1000000000" + (" and --pingpong" if extra == ["--pingpong"] else "")
        err = capsys.readouterr().err
        assert err.startswith(f"gpumorph: error: --count 6 with {timing} asks for ") and err.count("\n") == 1, err
        assert "one run renders at most 1,000,000" in err
    assert not (tmp_path / "ch").exists()
    # some of those frames, picked with --frames, are a run's worth
    assert main(["render", "--device", HOST, "--count", "6", *keys, "-o", str(out), "--hold", "1000000000",
                 "--frames", "0-2", "--dry-run"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["count"] == 3_000_000_006 and plan["requested"] == 3
