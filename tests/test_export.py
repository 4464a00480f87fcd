"""Export tests: frame paths and times, PNG / MP4 / GIF outputs read back, the CLI glue."""
import argparse
import math
import os
import re
import time

import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph import export
from gpumorph.cli import add_render_arguments, run_render
from gpumorph.errors import RenderError, UsageError
from gpumorph.export import (
    VIEW_FIT_LIMIT,
    FrameTimes,
    fit_frames,
    frame_path,
    frame_times,
    output_kind,
    parse_frames,
    render_animation,
    summary_line,
    view_frames,
    write_png,
)
from gpumorph.morph import sequence

@pytest.fixture
def ctx(egl_ctx):
    return egl_ctx


class LinearMorph:
    """Stands in for Morph: vertices move on straight lines; one angle per triangle."""

    def __init__(self, P, Q, triangles, angles):
        self.P, self.Q = np.asarray(P, float), np.asarray(Q, float)
        self.triangles = np.asarray(triangles, np.int64)
        self.angles = np.asarray(angles, float)
        self.device = "cpu"
        self.calls = 0

    def vertices(self, t):
        self.calls += 1
        return (1.0 - t) * self.P + t * self.Q


def disk(k=12):
    """A fan of k triangles around the origin, radius 1."""
    theta = np.linspace(0.0, 2 * math.pi, k, endpoint=False)
    V = np.concatenate([[[0.0, 0.0]], np.stack([np.cos(theta), np.sin(theta)], axis=1)])
    F = np.array([(0, 1 + i, 1 + (i + 1) % k) for i in range(k)])
    return V, F


@pytest.fixture
def morph():
    V, F = disk()
    return LinearMorph(V, 0.5 * V + [3.0, 1.0], F, np.linspace(0.0, 2.0, len(F)))


# --- paths and times ---------------------------------------------------------------------------


def test_frame_paths():
    assert frame_path("frames/frame_####.png", 7) == "frames/frame_0007.png"
    assert frame_path("f_##.png", 123) == "f_123.png"
    assert frame_path("out.png", 7) == "out_0007.png"
    assert frame_path("out.png", 7, count=20000) == "out_00007.png"
    # only the file name's # runs number frames: a # in a folder is literal, one folder for all
    assert frame_path("a#/b_###.png", 5) == "a#/b_005.png"
    assert frame_path("h##/f.png", 5) == "h##/f_0005.png"
    assert export.frame_template("h##/f.png", 10) == "h##/f_####.png"
    assert frame_path("/x#y/z##/f##.png", 12) == "/x#y/z##/f12.png"


def test_frame_times():
    np.testing.assert_allclose(frame_times(5), [0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(frame_times(3, "smoothstep"), [0.0, 0.5, 1.0])
    assert frame_times(5, "smoothstep")[1] == pytest.approx(0.15625)
    np.testing.assert_allclose(frame_times(1), [0.0])
    with pytest.raises(UsageError, match="count 0"):
        frame_times(0)
    with pytest.raises(UsageError, match="ease 'bounce'"):
        frame_times(3, "bounce")


def _linspace_times(count, ease):
    """The frame times as they were computed before FrameTimes: one array of count floats."""
    s = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
    if ease == "smoothstep":
        s = s * s * (3.0 - 2.0 * s)
    return s


@pytest.mark.parametrize("ease", ["linear", "smoothstep"])
def test_frame_times_are_the_old_values_bit_for_bit_without_an_array(ease):
    for count in [1, 2, 3, 7, 60, 255, 256, 257, 1001, 12345]:
        expected = _linspace_times(count, ease)
        times = FrameTimes(count, ease)
        assert len(times) == count
        np.testing.assert_array_equal(times[:], expected)  # exact, not allclose
        assert [times[k] for k in range(count)] == expected.tolist()
        assert times[-1] == expected[-1] and times[1:3].tolist() == expected[1:3].tolist()
        np.testing.assert_array_equal(np.asarray(times), expected)
        np.testing.assert_array_equal(frame_times(count, ease), expected)
    huge = FrameTimes(10**15, ease)  # no array: 8 PB of floats would not fit
    assert len(huge) == 10**15 and huge[0] == 0.0 and huge[-1] == 1.0
    assert huge[10**15 // 2] == pytest.approx(0.5)
    with pytest.raises(IndexError):
        huge[10**15]
    assert FrameTimes(5, ease) == FrameTimes(5, ease) != FrameTimes(6, ease)


def test_view_frames_are_every_frame_up_to_the_limit_then_a_fixed_sample():
    assert VIEW_FIT_LIMIT == 256
    assert list(view_frames(1)) == [0] and list(view_frames(256)) == list(range(256))
    for count in (257, 258, 1000, 10**5, 10**9, 10**15):
        frames = view_frames(count)
        assert len(frames) == 257 and frames[0] == 0 and frames[-1] == count - 1
        assert frames == sorted(set(frames))
    assert view_frames(257) == list(range(257))


def test_a_plan_holds_the_requested_frames_only(tmp_path):
    # A plan or a run sized by the count would not fit in memory: a quick MemoryError.
    count = 10**15
    plan = export.plan_frames(tmp_path / "f.png", count, "0-2,999999999999999")
    assert [item["frame"] for item in plan] == [0, 1, 2, count - 1] and plan[-1]["t"] == 1.0
    assert plan[0]["path"] == str(tmp_path / f"f_{0:015d}.png")
    run = export.start_run(tmp_path / "f_####.png", count, "5-6")
    assert [item["frame"] for item in run.todo] == [5, 6] and len(run.times) == count


def test_output_kinds_and_frame_ranges():
    assert output_kind("a/b.PNG") == "png" and output_kind("x.mp4") == "mp4" and output_kind("x.gif") == "gif"
    with pytest.raises(UsageError, match=r"must end in \.png"):
        output_kind("movie.avi")
    assert parse_frames("0-2,5", 8) == [0, 1, 2, 5]
    assert parse_frames(None, 3) == [0, 1, 2]
    assert parse_frames(range(2, 4), 8) == [2, 3]
    with pytest.raises(UsageError, match="past the last frame, 7"):
        parse_frames("5-9", 8)
    with pytest.raises(UsageError, match="is not a frame"):
        parse_frames("a-b", 8)


def test_png_writes_are_atomic(tmp_path, monkeypatch):
    image = np.zeros((4, 5, 3), np.uint8)
    write_png(tmp_path / "a.png", image)
    assert os.listdir(tmp_path) == ["a.png"]
    np.testing.assert_array_equal(iio.imread(tmp_path / "a.png"), image)

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_png(tmp_path / "b.png", image)
    assert os.listdir(tmp_path) == ["a.png"]  # neither b.png nor a temporary file


@pytest.mark.parametrize("shape", [(7, 5), (7, 5, 1), (6, 9, 2), (1, 3, 3), (33, 17, 4)])
@pytest.mark.parametrize("level", [None, 0, 9])
def test_encode_png_decodes_to_the_same_pixels(shape, level):
    image = np.random.default_rng(sum(shape)).integers(0, 256, shape, dtype=np.uint8)
    data = export.encode_png(image, level)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    decoded = iio.imread(data, extension=".png")
    np.testing.assert_array_equal(decoded.reshape(image.shape), image)
    assert export.encode_png(image, level) == data  # the bytes depend on the pixels alone


def test_encode_png_compresses_flat_frames_and_rejects_bad_input():
    image = np.zeros((256, 256, 3), np.uint8)
    image[64:192, 32:224] = (200, 30, 90)
    assert len(export.encode_png(image)) < image.nbytes / 50
    with pytest.raises(UsageError, match="uint8"):
        export.encode_png(image.astype(np.float32))
    with pytest.raises(UsageError, match="shape"):
        export.encode_png(np.zeros((4, 4, 5), np.uint8))
    with pytest.raises(UsageError, match="0-9"):
        export.encode_png(image, 12)


def test_frame_bounds_keeps_the_earliest_frames_that_fit(morph):
    times = export.frame_times(6)
    frame_bytes = len(morph.vertices(0.0)) * 16
    box, cache = sequence.frame_bounds(morph, times, keep=[1, 2, 4, 5], keep_bytes=int(2.5 * frame_bytes))
    assert sorted(cache) == [1, 2]
    V, info = cache[2]
    np.testing.assert_array_equal(V, morph.vertices(times[2]))
    assert info is None  # a morph-like object without solver info
    everything = np.concatenate([morph.vertices(t) for t in times])
    assert box == (everything[:, 0].min(), everything[:, 0].max(), everything[:, 1].min(), everything[:, 1].max())
    assert sequence.frame_bounds(morph, times, keep=[1], keep_bytes=0)[1] == {}
    assert export.frame_cache_bytes(morph) == sequence.FRAME_CACHE_BYTES  # host frames


# --- outputs -----------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_png_sequence(tmp_path, morph, backend, gl_context):
    gl_context(backend)  # skips where the backend is missing
    summary = render_animation(morph, tmp_path / "frames" / "frame_####.png", count=4, size=(64, 48), gl_backend=backend)
    names = sorted(os.listdir(tmp_path / "frames"))
    assert names == [f"frame_{k:04d}.png" for k in range(4)]
    for name in names:
        image = iio.imread(tmp_path / "frames" / name)
        assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert summary["frames"] == 4 and summary["size"] == (64, 48)
    assert isinstance(summary["renderer"], str) and summary["renderer"]
    line = summary_line(summary)
    assert line.startswith("rendered 4 frames (64x48) in ") and "frames/s" in line and "frame_####.png" in line
    assert summary_line({**summary, "frames": 1}).startswith("rendered 1 frame (64x48) in ")


def test_png_without_hashes_and_transparent(tmp_path, morph, ctx):
    render_animation(morph, tmp_path / "still.png", count=2, size=(40, 40), background=None, ctx=ctx)
    assert sorted(os.listdir(tmp_path)) == ["still_0000.png", "still_0001.png"]
    image = iio.imread(tmp_path / "still_0000.png")
    assert image.shape == (40, 40, 4)
    assert image[0, 0, 3] == 0 and image[..., 3].max() == 255


def test_mp4_with_an_odd_size(tmp_path, morph, ctx):
    path = tmp_path / "out.mp4"
    summary = render_animation(morph, path, count=5, size=(65, 47), fps=12, ctx=ctx)
    frames = iio.imread(path, index=None, plugin="pyav") if _has_pyav() else _read_ffmpeg(path)
    assert frames.shape == (5, 48, 66, 3)  # padded to even sizes for yuv420p
    assert summary["output"] == str(path)
    meta = iio.immeta(path, plugin="FFMPEG")
    assert meta["fps"] == pytest.approx(12) and meta["codec"] == "h264"


class FailingMorph(LinearMorph):
    """A LinearMorph whose solve fails past t = 0.5."""

    def vertices(self, t):
        if t > 0.5:
            raise FloatingPointError("the solve diverged (simulated)")
        return super().vertices(t)


@pytest.mark.parametrize("name", ["out.mp4", "out.gif"])
def test_videos_are_written_atomically(tmp_path, morph, ctx, name):
    path = tmp_path / name
    render_animation(morph, path, count=4, size=(64, 48), ctx=ctx)
    assert os.listdir(tmp_path) == [name]
    before = path.read_bytes()
    failing = FailingMorph(morph.P, morph.Q, morph.triangles, morph.angles)
    with pytest.raises(FloatingPointError, match="diverged"):
        render_animation(failing, path, count=6, size=(32, 24), view=(-2, 2, -1.5, 1.5), ctx=ctx)
    # the failed run left neither a partial video nor a temporary file; the old video stands
    assert os.listdir(tmp_path) == [name]
    assert path.read_bytes() == before


def test_a_dead_runs_video_temporary_is_removed_by_the_next_run(tmp_path, morph, ctx):
    stale = tmp_path / f".out.mp4.{export.host_tag()}.999999999.abcd1234.tmp.mp4"
    stale.write_bytes(b"partial")
    render_animation(morph, tmp_path / "out.mp4", count=3, size=(64, 48), ctx=ctx)
    assert os.listdir(tmp_path) == ["out.mp4"]


def _has_pyav():
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _read_ffmpeg(path):
    return np.stack(list(iio.imiter(path, plugin="FFMPEG")))


def test_gif_loops(tmp_path, morph, ctx):
    path = tmp_path / "out.gif"
    render_animation(morph, path, count=3, size=(50, 30), fps=10, ctx=ctx)
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (3, 30, 50)
    meta = iio.immeta(path)
    assert meta["loop"] == 0 and meta["duration"] == pytest.approx(100)


def test_gif_with_a_transparent_background(tmp_path, morph, ctx):
    path = tmp_path / "clear.gif"
    render_animation(morph, path, count=3, size=(50, 30), background=None, ctx=ctx)
    frames = iio.imread(path, index=None, mode="RGBA")
    assert frames.shape == (3, 30, 50, 4)
    assert np.all(frames[:, 0, 0, 3] == 0) and np.all(frames[..., 3].max(axis=(1, 2)) == 255)
    # Each frame is cleared (GIF disposal 2): the moving shape leaves no trail.
    assert frames[2, ..., 3].astype(bool).sum() < frames[0, ..., 3].astype(bool).sum()


def test_mp4_cannot_be_transparent(tmp_path, morph, ctx):
    with pytest.raises(UsageError, match="no transparency"):
        render_animation(morph, tmp_path / "x.mp4", count=2, background=None, ctx=ctx)


def test_the_view_fits_every_frame_and_stays_still(tmp_path, morph, ctx):
    summary = render_animation(morph, tmp_path / "f_#.png", count=3, size=(80, 40), samples=0, ctx=ctx)
    x0, x1, y0, y1 = summary["view"]
    assert (x1 - x0) / (y1 - y0) == pytest.approx(2.0)
    assert x0 < -1 and x1 > 3.5 and y0 < -1 and y1 > 1.5  # source and target boxes both inside
    assert morph.calls == 3  # frames kept from the bounds pass, not recomputed
    # The morph moves right and shrinks: in a still view the last frame's shape lies right of the first's.
    first, last = (iio.imread(tmp_path / f"f_{k}.png") for k in (0, 2))
    cols = [np.flatnonzero(np.any(img != 255, axis=(0, 2))) for img in (first, last)]
    assert cols[1].mean() > cols[0].mean() + 10


class BumpMorph(LinearMorph):
    """Moves right and back: its box is widest mid-way, in no end frame."""

    def vertices(self, t):
        self.calls += 1
        return self.P + [20.0 * t * (1.0 - t), 0.0]


def _view_of(morph, count, frames, size):
    """The view that fits the union of these frames' boxes."""
    times = FrameTimes(count)
    return fit_frames(sequence.union_bounds(sequence.vertex_bounds(morph.vertices(times[k])) for k in frames), size)


def test_the_default_view_of_a_long_job_fits_a_fixed_sample_of_its_frames(tmp_path, ctx):
    V, F = disk()
    angles = np.linspace(0.0, 2.0, len(F))
    for count in (3, 256):  # up to the limit: the union over every frame, bit for bit as before
        morph = BumpMorph(V, V, F, angles)
        summary = render_animation(morph, tmp_path / f"a{count}_####.png", count=count, size=(32, 32), frames="0-1",
                                   ctx=ctx)
        assert summary["view"] == _view_of(morph, count, range(count), (32, 32))
    count = 10**6
    morph = BumpMorph(V, V, F, angles)
    first = render_animation(morph, tmp_path / "b_####.png", count=count, size=(32, 32), frames="0-2", ctx=ctx)
    # the 257 sampled frames (frame 0 among them, kept for rendering), then frames 1 and 2
    assert morph.calls == 257 + 2
    second = render_animation(BumpMorph(V, V, F, angles), tmp_path / "b_####.png", count=count, size=(32, 32),
                              frames="500000-500001", ctx=ctx)
    # another task of the same job: the same view, whatever frames it renders
    assert first["view"] == second["view"] == _view_of(morph, count, view_frames(count), (32, 32))
    assert sorted(name for name in os.listdir(tmp_path) if name.startswith("b_")) == [
        "b_0000.png", "b_0001.png", "b_0002.png", "b_500000.png", "b_500001.png"]


def test_explicit_view_with_the_wrong_aspect_is_a_usage_error(tmp_path, morph):
    with pytest.raises(UsageError, match="aspect"):
        render_animation(morph, tmp_path / "f.png", count=2, size=(100, 100), view=(-2, 2, -1, 1))
    assert not os.listdir(tmp_path)  # refused before any work


def test_frames_subset_skip_and_overwrite(tmp_path, morph, ctx):
    out = tmp_path / "f_###.png"
    summary = render_animation(morph, out, count=6, size=(32, 32), frames="1-2", ctx=ctx)
    assert sorted(os.listdir(tmp_path)) == ["f_001.png", "f_002.png"] and summary["frames"] == 2
    seen = []
    summary = render_animation(morph, out, count=6, size=(32, 32), frames=[0, 1, 2], ctx=ctx, on_frame=seen.append)
    assert summary["frames"] == 1 and summary["skipped"] == 2 and summary["failed"] == []
    assert [(r["frame"], r["status"], r["skipped"]) for r in seen] == [
        (1, "skipped", True), (2, "skipped", True), (0, "rendered", False)]
    assert sorted(os.listdir(tmp_path)) == ["f_000.png", "f_001.png", "f_002.png"]
    summary = render_animation(morph, out, count=6, size=(32, 32), frames="0-2", overwrite=True, ctx=ctx)
    assert summary["frames"] == 3 and summary["skipped"] == 0
    with pytest.raises(UsageError, match="PNG sequence"):
        render_animation(morph, tmp_path / "a.mp4", count=6, frames="1-2", ctx=ctx)


def test_nothing_to_render_needs_no_morph_and_no_context(tmp_path, morph, ctx):
    out = tmp_path / "f_#.png"
    render_animation(morph, out, count=3, size=(16, 16), ctx=ctx)

    def no_morph():
        raise AssertionError("the Morph is built only when a frame needs it")

    summary = render_animation(no_morph, out, count=3, size=(16, 16), gl_backend="osmesa", gl_device=None)
    assert summary["frames"] == 0 and summary["skipped"] == 3 and summary["renderer"] is None


def test_a_frame_that_cannot_be_written_fails_alone(tmp_path, morph, ctx):
    (tmp_path / "f_1.png").mkdir()
    summary = render_animation(morph, tmp_path / "f_#.png", count=3, size=(16, 16), ctx=ctx)
    assert summary["frames"] == 2 and [r["frame"] for r in summary["failed"]] == [1]
    assert "f_1.png" in summary["failed"][0]["error"]
    assert sorted(os.listdir(tmp_path)) == ["f_0.png", "f_1.png", "f_2.png"]  # no temporary file stays
    assert "1 FAILED" in summary_line(summary)


def test_bad_values_are_usage_errors(tmp_path, morph):
    for kwargs, message in [
        ({"count": 0}, "count 0"),
        ({"fps": 0}, "fps 0"),
        ({"quality": 11}, "quality 11"),
        ({"colormap": "jet"}, "colormap 'jet'"),
        ({"size": "huge"}, "size 'huge'"),
        ({"background": "nope"}, "colour 'nope'"),
        ({"gl_backend": "glx"}, "GL backend 'glx'"),
    ]:
        with pytest.raises(UsageError, match=message):
            render_animation(morph, tmp_path / "f.png", **kwargs)


def test_video_frame_rates_are_those_the_format_can_hold(tmp_path):
    from gpumorph.export import FPS_RANGES, render_settings

    for kind, (lowest, highest) in FPS_RANGES.items():
        for fps in (lowest, 1.0, 30.0, highest):
            assert render_settings(tmp_path / f"x.{kind}", fps=fps)["fps"] == fps
        for fps in (lowest / 2, highest * 2, float("inf"), float("nan")):
            with pytest.raises(UsageError, match="fps"):
                render_settings(tmp_path / f"x.{kind}", fps=fps)
    assert FPS_RANGES["gif"] == (100 / 65535, 100.0)  # GIF delays: 1 to 65535 hundredths of a second
    with pytest.raises(UsageError, match="frame rates a GIF can hold"):
        render_settings(tmp_path / "x.gif", fps=0.001)


class SolvedMorph(LinearMorph):
    """A LinearMorph that reports its solves as Morph does (``info``): past t = 0.5 they miss
    their tolerance."""

    def vertices(self, t):
        converged = t <= 0.5
        self.info = {"iterations": 3 if converged else 50, "residual": 1e-9 if converged else 2.5e-3,
                     "tolerance": 1e-6, "converged": converged}
        return super().vertices(t)


def test_unconverged_frames_fail_unless_allowed(tmp_path, ctx):
    V, F = disk()
    morph = SolvedMorph(V, 0.5 * V + [3.0, 1.0], F, np.linspace(0.0, 2.0, len(F)))
    seen = []
    summary = render_animation(morph, tmp_path / "f_#.png", count=4, size=(16, 16), ctx=ctx, on_frame=seen.append)
    assert [r["frame"] for r in summary["failed"]] == [2, 3] and summary["unconverged"] == [2, 3]
    error = summary["failed"][0]["error"]
    assert error == ("the solver did not converge: residual 0.0025 after 50 iterations, tolerance 1e-06; "
                     "--allow-unconverged accepts it")
    assert sorted((r["frame"], r["status"], r["converged"]) for r in seen) == [
        (0, "rendered", True), (1, "rendered", True), (2, "failed", False), (3, "failed", False)]
    assert sorted(os.listdir(tmp_path)) == ["f_0.png", "f_1.png"]  # not written
    assert "2 FAILED, 2 not converged" in summary_line(summary)

    # Accepted: written, and still marked; with a given view the frames are solved once, in order.
    seen = []
    summary = render_animation(morph, tmp_path / "f_#.png", count=4, size=(16, 16), view=(-2, 4, -2, 4), ctx=ctx,
                               on_frame=seen.append, allow_unconverged=True)
    assert summary["failed"] == [] and summary["unconverged"] == [2, 3] and summary["frames"] == 2
    assert sorted((r["frame"], r["status"], r["converged"]) for r in seen if not r["skipped"]) == [
        (2, "rendered", False), (3, "rendered", False)]
    assert sorted(os.listdir(tmp_path)) == ["f_0.png", "f_1.png", "f_2.png", "f_3.png"]
    assert export.summary_record(summary, 0)["unconverged"] == [2, 3]


def test_frame_records_say_converged_only_where_the_morph_reports_its_solves(tmp_path, morph, ctx):
    seen = []
    render_animation(morph, tmp_path / "f_#.png", count=2, size=(16, 16), ctx=ctx, on_frame=seen.append)
    assert len(seen) == 2 and not any("converged" in record for record in seen)


def test_a_video_with_an_unconverged_frame_fails_and_is_not_written(tmp_path, ctx):
    V, F = disk()
    morph = SolvedMorph(V, 0.5 * V + [3.0, 1.0], F, np.linspace(0.0, 2.0, len(F)))
    with pytest.raises(RenderError, match="frame 2: the solver did not converge"):
        render_animation(morph, tmp_path / "out.gif", count=3, size=(16, 16), ctx=ctx)
    assert os.listdir(tmp_path) == []
    render_animation(morph, tmp_path / "out.gif", count=3, size=(16, 16), ctx=ctx, allow_unconverged=True)
    assert os.listdir(tmp_path) == ["out.gif"]


def test_a_morph_whose_solves_do_not_converge_warns_and_its_frames_fail(tmp_path, ctx):
    from gpumorph import Morph, SolverWarning, gallery

    pair = gallery.example("spiral", 300)
    seen = []
    with pytest.warns(SolverWarning) as caught:
        # a function that builds the Morph: render_animation calls it, so its warnings come from here
        summary = render_animation(lambda: Morph(pair, device="cpu", solver="cg", solver_options={"max_iter": 1}),
                                   tmp_path / "f_#.png", count=3, size=(32, 24), ctx=ctx, on_frame=seen.append)
    assert any("did not converge" in str(warning.message) for warning in caught)
    assert [r["frame"] for r in summary["failed"]] == [0, 1, 2] and summary["unconverged"] == [0, 1, 2]
    assert all(r["converged"] is False and "did not converge" in r["error"] for r in seen)
    assert os.listdir(tmp_path) == []

    morph = Morph(pair, device="cpu", solver="direct")
    summary = render_animation(morph, tmp_path / "f_#.png", count=3, size=(32, 24), ctx=ctx, on_frame=seen.append)
    assert summary["failed"] == [] and summary["unconverged"] == [] and all(r["converged"] for r in seen[3:])


# --- command-line glue -------------------------------------------------------------------------


def _parser():
    parser = argparse.ArgumentParser(prog="gpumorph render")
    add_render_arguments(parser)
    return parser


def test_render_arguments_defaults_and_forms():
    args = _parser().parse_args(["-o", "out.mp4"])
    assert (args.output, args.count, args.size, args.samples, args.fps) == ("out.mp4", 60, "1280x720", 4, 30.0)
    assert args.view is None and args.highlight_degenerate is True and args.wireframe is False
    assert (args.gl_backend, args.gl_device, args.ease, args.colormap) == ("auto", None, "linear", "cyclic")
    args = _parser().parse_args(
        ["--output", "f.png", "--view=-2,2,-1,1", "--no-highlight-degenerate", "--background", "none",
         "--gl-backend", "osmesa", "--wireframe", "--count", "3", "--ease", "smoothstep"]
    )  # fmt: skip
    assert args.view == "-2,2,-1,1" and args.highlight_degenerate is False and args.background == "none"
    assert args.gl_backend == "osmesa" and args.wireframe and args.count == 3 and args.ease == "smoothstep"
    with pytest.raises(SystemExit):
        _parser().parse_args([])  # -o is required


def test_run_render(tmp_path, morph, capsys, gl_context):
    gl_context("egl")
    args = _parser().parse_args(["-o", str(tmp_path / "f_##.png"), "--count", "2", "--size", "48x32", "--gl-backend", "egl"])
    assert run_render(args, morph) == 0
    assert sorted(os.listdir(tmp_path)) == ["f_00.png", "f_01.png"]
    assert capsys.readouterr().out.startswith("rendered 2 frames (48x32)")


def test_run_render_with_a_view_of_the_wrong_aspect(tmp_path, morph):
    args = _parser().parse_args(["-o", str(tmp_path / "f.png"), "--view=-2,2,-1,1", "--size", "64x64"])
    with pytest.raises(UsageError, match="aspect"):
        run_render(args, morph)


# --- real morphs -------------------------------------------------------------------------------


def test_a_real_morph_renders_without_flipped_triangles(tmp_path, ctx):
    gallery = pytest.importorskip("gpumorph.gallery")
    morph_module = pytest.importorskip("gpumorph.morph")
    try:
        pair = gallery.example("spiral", triangles=2000)
        morph = morph_module.Morph(pair, device="cpu")
    except (AttributeError, NotImplementedError, TypeError) as error:
        pytest.skip(f"Morph is not ready yet: {error}")
    summary = render_animation(morph, tmp_path / "m_#.png", count=3, size=(160, 120), samples=0, ctx=ctx)
    assert summary["frames"] == 3
    for k in range(3):
        image = iio.imread(tmp_path / f"m_{k}.png")
        assert image.shape == (120, 160, 3)
        assert not np.any(np.all(image == 0, axis=-1)), "coherent angles: no triangle flips"
        assert np.any(image != 255)


def test_mp4_preset(tmp_path, morph, ctx):
    from gpumorph.export import render_settings

    out = tmp_path / "fast.mp4"
    render_animation(morph, out, count=4, size=(64, 48), samples=0, ctx=ctx, preset="ultrafast", progress=False)
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (4, 48, 64)
    with pytest.raises(UsageError, match="preset"):
        render_settings(out, preset="slowest")


def test_mp4_frames_converted_to_yuv_on_the_gpu_match_the_rgb_frames(tmp_path, morph, ctx):
    """Even-sized opaque MP4s take the GPU YUV 4:2:0 route; the decoded video matches the RGB
    frames as closely as the RGB route (the odd-size test) does."""
    from gpumorph.render import Renderer

    out = tmp_path / "yuv.mp4"
    summary = render_animation(morph, out, count=3, size=(96, 64), samples=0, ctx=ctx, quality=10, progress=False)
    decoded = iio.imread(out, index=None).astype(float)
    assert decoded.shape == (3, 64, 96, 3)
    renderer = Renderer(ctx, morph.triangles, morph.angles, size=(96, 64), samples=0, view=summary["view"])
    assert renderer.supports_yuv420
    for k, t in enumerate([0.0, 0.5, 1.0]):
        expected = renderer.render(morph.vertices(t), t).astype(float)
        assert np.abs(decoded[k] - expected).mean() < 4.0
    renderer.release()


def test_mp4_falls_back_to_rgb_when_the_yuv_pass_cannot_be_built(tmp_path, morph, ctx, monkeypatch):
    from gpumorph.render import programs

    compile_program = programs.compile_program

    def no_yuv(context, name):
        if name == "yuv420":
            raise RenderError("shaders/yuv420_fragment.glsl failed to compile (simulated)")
        return compile_program(context, name)

    monkeypatch.setattr(programs, "compile_program", no_yuv)
    out = tmp_path / "rgb.mp4"
    with pytest.warns(RuntimeWarning, match="no GPU YUV conversion"):
        render_animation(morph, out, count=3, size=(96, 64), samples=0, ctx=ctx, progress=False)
    assert iio.imread(out, index=None).shape == (3, 64, 96, 3)


def test_an_interruption_waits_for_the_end_of_a_held_section():
    """Inside held_signals an interruption is held, and raised when the outermost section
    ends; outside it is raised at once."""
    import signal

    from gpumorph.signals import Interrupted, held_signals, interrupt

    with pytest.raises(Interrupted) as raised:
        with held_signals():
            with held_signals():
                interrupt(signal.SIGTERM)
                reached = "inner"
            reached = "outer"  # the inner section's end does not raise
    assert reached == "outer" and raised.value.signum == signal.SIGTERM and raised.value.exit_code == 143
    with held_signals():
        pass  # nothing held any more
    with pytest.raises(Interrupted):
        interrupt(signal.SIGINT)


def test_a_signal_while_waiting_on_a_thread_is_an_interruption():
    """SIGTERM while the main thread waits on a future that never finishes (a hung encoder):
    Interrupted within a wait step, and never a lock's RuntimeError."""
    import concurrent.futures
    import os
    import signal
    import threading
    import time

    from gpumorph.export import Interrupted, stop_on_signals
    from gpumorph.signals import result_of

    never = concurrent.futures.Future()
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGTERM))
    started = time.perf_counter()
    with pytest.raises(Interrupted) as raised:
        with stop_on_signals():
            timer.start()
            result_of(never, step=0.1)
    assert raised.value.signum == signal.SIGTERM and time.perf_counter() - started < 5


def test_a_signal_that_lands_in_a_finalizer_is_raised_again():
    """A signal handled while a __del__ runs (Warp frees its arrays there) raised an exception
    that Python printed as "Exception ignored" and dropped: `gpumorph report` then ran to the
    end and exited 0. The handler now raises it again a moment later, outside the finalizer."""
    import os
    import signal
    import time

    from gpumorph.export import Interrupted, stop_on_signals

    class Dying:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs between these bytecodes, in __del__
                pass

    alarm = signal.getsignal(signal.SIGALRM)
    started = time.perf_counter()
    with pytest.raises(Interrupted) as raised:
        with stop_on_signals():
            Dying()
            while time.perf_counter() - started < 5:
                pass
    assert raised.value.signum == signal.SIGTERM and time.perf_counter() - started < 2
    assert signal.getsignal(signal.SIGALRM) is alarm  # put back, and no alarm left running
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_second_signal_while_a_nested_stop_is_reported_starts_no_second_stop():
    """render's own section sits inside the command line's: its interruption is reported by
    the code between the two, and a second signal then reached the outer section's handler,
    which raised again (a second line). Later signals are ignored until the outermost section
    ends; the next run stops afresh."""
    import os
    import signal
    import time

    from gpumorph.export import Interrupted, stop_on_signals

    reported = []
    with stop_on_signals():
        try:
            with stop_on_signals():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1.0)
        except Interrupted:
            os.kill(os.getpid(), signal.SIGINT)  # while the first stop is being reported
            time.sleep(0.2)
            reported.append("once")
    assert reported == ["once"]
    with pytest.raises(Interrupted):
        with stop_on_signals():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)


def test_an_interruption_while_a_temporary_file_is_made_leaves_none(tmp_path, monkeypatch):
    """A signal between mkstemp and the return of the name (stress sweep: a .tmp left in the
    output folder after exit 143) is held to the end of the file's making, which removes it;
    the probe of check_output_path likewise."""
    import signal

    from gpumorph.export import Interrupted
    from gpumorph.export import files
    from gpumorph.signals import interrupt

    real = files.os.fchmod

    def signal_arrives(descriptor, mode):
        real(descriptor, mode)
        interrupt(signal.SIGTERM)  # as the handler would, here inside the held section

    monkeypatch.setattr(files.os, "fchmod", signal_arrives)
    with pytest.raises(Interrupted):
        files.open_temporary(tmp_path / "out.png")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    real_close = files.os.close

    def close_then_signal(descriptor):
        real_close(descriptor)
        interrupt(signal.SIGINT)

    monkeypatch.setattr(files.os, "close", close_then_signal)
    with pytest.raises(Interrupted):
        files.check_output_path(tmp_path / "out.mp4")
    assert list(tmp_path.iterdir()) == []


def test_an_interruption_as_a_temporary_file_is_closed_leaves_none(tmp_path, monkeypatch):
    """A signal raised once the temporary file's close() returns (Python runs handlers after
    the next C call) came before its name was registered for removal (review)."""
    import signal

    from gpumorph.export import Interrupted, files
    from gpumorph.signals import Interrupted as Stop

    real = files.open_temporary

    class Closing:
        def __init__(self, handle):
            self.handle = handle

        def close(self):
            self.handle.close()
            raise Stop(signal.SIGTERM)

    monkeypatch.setattr(files, "open_temporary", lambda *a, **k: (lambda h, n: (Closing(h), n))(*real(*a, **k)))
    with pytest.raises(Interrupted):
        with files.replaced_atomically(tmp_path / "sheet.png"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_an_interruption_caught_on_its_way_is_raised_when_the_section_ends():
    """Code that catches everything (BaseException) swallows the Interrupted the handler
    raised; the section raises it again when it ends, so the run does not pass for finished."""
    import os
    import signal
    import time

    from gpumorph.export import Interrupted, stop_on_signals

    reached = []
    with pytest.raises(Interrupted) as raised:
        with stop_on_signals():
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
            except BaseException:
                pass
            reached.append("after")
    assert reached == ["after"] and raised.value.signum == signal.SIGINT
    with stop_on_signals():
        reached.append("quiet")  # no signal: nothing raised
    assert reached == ["after", "quiet"]


@pytest.mark.parametrize("extra", [0, 3])
def test_a_png_sequence_holds_a_frame_per_thread_and_pending_extra_more(tmp_path, monkeypatch, extra):
    import threading

    from gpumorph.export import PngSequence, plan_frames, png

    release = threading.Event()
    monkeypatch.setattr(png, "write_png", lambda path, image, on_read=None: release.wait(30))
    monkeypatch.setattr(png, "PENDING_EXTRA", extra)
    done = []
    writer = PngSequence(2, done.append)
    items = plan_frames(str(tmp_path / "f_####.png"), 12, overwrite=True)
    handed = []

    def feed():
        for item in items:
            writer.write(item, np.zeros((2, 2, 3), np.uint8), 0.0)
            handed.append(item["frame"])

    feeder = threading.Thread(target=feed)
    feeder.start()
    deadline = time.monotonic() + 10
    while len(handed) < 2 + extra and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    assert len(handed) == 2 + extra and done == []  # the next write waits for the oldest frame
    release.set()
    feeder.join(30)
    writer.close()
    assert handed == list(range(12)) and [record["frame"] for record in done] == list(range(12))


@pytest.mark.parametrize("quality, crf", [(0, 51), (8, 10), (10, 0)])
def test_every_documented_mp4_quality_encodes_with_its_crf(tmp_path, morph, ctx, quality, crf):
    # quality 0 once failed in the one-process route: imageio-ffmpeg's own map refuses it
    from gpumorph.export.encoders import crf_of

    out = tmp_path / f"q{quality}.mp4"
    render_animation(morph, out, count=2, size=(64, 48), samples=0, ctx=ctx, quality=quality, progress=False)
    assert crf_of(quality) == crf and iio.imread(out, index=None).shape[0] == 2
    # x264 writes its settings into the stream; lossless crf 0 runs as qp=0
    settings = out.read_bytes()
    expected = rb"\bqp=0\b" if crf == 0 else rf"\bcrf={crf}\.0\b".encode()
    assert re.search(expected, settings)


def test_a_frame_written_while_an_interruption_waits_is_counted(tmp_path, monkeypatch):
    # The wait for the oldest frame is held; its frame is written while the signal waits, so
    # the interrupted run must still report it (it once said one frame fewer than it wrote).
    import signal
    import threading

    from gpumorph.export import Interrupted, PngSequence, plan_frames, png, stop_on_signals

    written = []

    def slow_write(path, image, on_read=None):
        time.sleep(0.3)
        open(path, "wb").close()
        written.append(path)

    monkeypatch.setattr(png, "write_png", slow_write)
    monkeypatch.setattr(png, "PENDING_EXTRA", 0)
    done = []
    writer = PngSequence(1, done.append)
    timer = threading.Timer(0.15, os.kill, (os.getpid(), signal.SIGTERM))
    with pytest.raises(Interrupted):
        with stop_on_signals():
            timer.start()
            try:
                for item in plan_frames(str(tmp_path / "f_####.png"), 6, overwrite=True):
                    writer.write(item, np.zeros((2, 2, 3), np.uint8), 0.0)
            finally:
                writer.close(cancel=True)
    assert written and sorted(r["path"] for r in done if r["status"] == "rendered") == sorted(written)


def _live_ffmpeg_children() -> list:
    """This process's children that run ffmpeg and have not ended (zombies are not running)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{pid}/cmdline", "rb") as handle:
                command = handle.read()
        except OSError:
            continue
        if int(fields[1]) == os.getpid() and fields[0] != "Z" and b"ffmpeg" in command:
            found.append(int(pid))
    return found


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
@pytest.mark.parametrize("writer_kind, where, nth", [
    # nth: which Popen (in_popen: 1 is `ffmpeg -version`, imageio-ffmpeg's check of its binary;
    # chunked: 2 and 3 the segments' encoders, 4 their join) or which one that runs at-fork callbacks
    ("one", "after_fork", 1), ("one", "in_popen", 1), ("one", "in_popen", 2),
    ("chunked", "in_popen", 1), ("chunked", "in_popen", 2), ("chunked", "in_popen", 4),
])
def test_a_signal_while_ffmpeg_starts_stops_it_and_leaves_no_file(tmp_path, monkeypatch, writer_kind, where, nth):
    """A SIGTERM that landed while ffmpeg was being started: inside subprocess.Popen, after the
    fork, it left ffmpeg running, unknown to the writer (which had not got hold of its process
    yet), and ffmpeg wrote the temporary video again after the writer had removed it (seen in a
    stress sweep of `render -o out.mp4`: exit 130 and a .out.mp4...tmp.mp4 left); inside the
    at-fork callbacks that imageio-ffmpeg's Popen runs (logging registers some) Python printed
    it as 'Exception ignored' into ffmpeg's log and dropped it: the video was written, and the
    run then said it was not. Now ffmpeg starts in held sections: the interruption is raised
    once ffmpeg is the writer's to stop."""
    import signal
    import subprocess

    from gpumorph.export import Interrupted, stop_on_signals
    from gpumorph.export.chunked import ChunkedVideoWriter
    from gpumorph.export.video import VideoWriter

    import imageio_ffmpeg._utils

    armed = []  # the Popen calls still to go before the signal (armed[0] == 1: this one)
    imageio_ffmpeg._utils._get_ffmpeg_exe.cache_clear()  # its check of the binary runs again
    popens = []

    def signal_now():
        if armed:
            armed[0] -= 1
            if not armed[0]:
                armed.clear()
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):  # the handler runs between these bytecodes
                    pass

    if where == "after_fork":
        os.register_at_fork(after_in_parent=signal_now)  # cannot be unregistered: harmless unarmed
    else:
        execute_child = subprocess.Popen._execute_child

        def signalled_after_the_fork(self, *args, **kwargs):
            execute_child(self, *args, **kwargs)
            popens.append(args[0])
            signal_now()

        monkeypatch.setattr(subprocess.Popen, "_execute_child", signalled_after_the_fork)
    output = tmp_path / "out.mp4"
    with pytest.raises(Interrupted):
        with stop_on_signals():
            if writer_kind == "one":
                writer = VideoWriter(output, "mp4", 24, None, False)
            else:
                writer = ChunkedVideoWriter(output, 24, None, frames=2, jobs=2)
            try:
                armed.append(nth)
                for index in range(2):
                    writer.write(index, np.zeros((16, 16, 3), np.uint8))  # starts ffmpeg
                writer.close()
            except BaseException:
                writer.close(discard=True)
                raise
    assert not armed and not _live_ffmpeg_children(), popens
    time.sleep(0.5)  # an ffmpeg left running would have written its file by now
    assert sorted(os.listdir(tmp_path)) == []
