"""Chunked parallel MP4 encoding (export.chunked): the joined MP4 has every frame once, in
order, at k / fps; it decodes to what a one-process encode decodes to; one job is today's
single process, byte for byte; no temporary file and no encoder outlives a run, a failure, a
discard or a SIGKILL; NVENC that is absent is a one-line usage error."""
import argparse
import math
import os
import re
import signal
import struct
import subprocess
import sys
import textwrap
import time
from fractions import Fraction

import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph.cli import add_render_arguments, main, run_render
from gpumorph.errors import RenderError, UsageError
from gpumorph.export import VideoWriter, host_tag, render_animation
from gpumorph.export import encoders
from gpumorph.export.chunked import (
    ChunkedVideoWriter,
    auto_jobs,
    encode_settings,
    open_video_writer,
    segment_bounds,
    segment_length,
)
from gpumorph.export.encoders import ffmpeg_executable, nvenc_unavailable_reason, require_encoder
from gpumorph.export.mp4boxes import top_level_box, avc_configuration

SIZE = (96, 64)  # width, height


def pattern(k: int) -> np.ndarray:
    """Frame k: the left half a flat grey 10 + 6k (its number, read back from the video), the
    right half a gradient that moves with k (something for the encoder to predict)."""
    width, height = SIZE
    image = np.zeros((height, width, 3), np.uint8)
    image[:, : width // 2] = 10 + 6 * k
    x = np.arange(width // 2)
    image[:, width // 2 :, 0] = ((x * 5 + 7 * k) % 256)[None, :]
    image[:, width // 2 :, 1] = (np.arange(height) * 3)[:, None]
    image[:, width // 2 :, 2] = 200
    return image


def decode(path, size=SIZE) -> np.ndarray:
    """Every decoded frame, once each (no frame rate conversion), as (frames, h, w, 3) floats."""
    raw = subprocess.run([ffmpeg_executable(), "-v", "error", "-i", str(path), "-fps_mode", "passthrough",
                          "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    width, height = size
    return np.frombuffer(raw, np.uint8).reshape(-1, height, width, 3).astype(float)


def frame_numbers(frames: np.ndarray) -> list[int]:
    """The frame numbers that pattern() wrote into the decoded frames."""
    return [int(v) for v in np.round((frames[:, 8:-8, 4 : SIZE[0] // 2 - 4].mean(axis=(1, 2, 3)) - 10) / 6)]


def timestamps(path):
    """(presentation times of the decoded frames in order, as Fractions of a second; the decode
    timestamps of the packets in file order, in ticks) read back with ffmpeg."""
    shown = subprocess.run([ffmpeg_executable(), "-hide_banner", "-i", str(path), "-vf", "showinfo", "-f", "null", "-"],
                           capture_output=True, text=True, check=True).stderr
    base = Fraction(re.search(r"time_base: (\d+/\d+)", shown).group(1))
    pts = [int(value) * base for value in re.findall(r"n:\s*\d+\s+pts:\s*(-?\d+)", shown)]
    packets = subprocess.run([ffmpeg_executable(), "-v", "error", "-i", str(path), "-c", "copy", "-f", "framecrc", "-"],
                             capture_output=True, text=True, check=True).stdout
    dts = [int(line.split(",")[1]) for line in packets.splitlines() if line.startswith("0,")]
    return pts, dts


def encode(path, count, jobs, fps=24.0, **options):
    writer = ChunkedVideoWriter(path, fps, 8, frames=count, jobs=jobs, **options)
    for k in range(count):
        writer.write(k, pattern(k))
    segments = writer.segments
    writer.close()
    return segments


def one_process(path, count, fps=24.0):
    writer = VideoWriter(path, "mp4", fps, 8, transparent=False)
    for k in range(count):
        writer.write(k, pattern(k))
    writer.close()


def ffmpeg_children() -> set[int]:
    """The ffmpeg processes whose parent is this process."""
    found = set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry}/comm") as handle:
                name = handle.read().strip()
        except OSError:
            continue
        if int(fields[1]) == os.getpid() and name.startswith("ffmpeg"):
            found.add(int(entry))
    return found


# --- the plan -----------------------------------------------------------------------------------


def test_segments_are_ceil_frames_over_jobs_and_fit_the_memory():
    assert segment_bounds(20, segment_length(20, 3, 100)) == [(0, 7), (7, 14), (14, 20)]
    assert segment_length(120, 16, 3840 * 2160 * 3 // 2) == 8  # 4K YUV: 120 frames fit in 2 GiB
    assert segment_length(120, 4, 10**6, memory=8 * 10**6) == 2  # 4 segments of 2 frames fit in 8 MB
    assert segment_length(5, 8, 100) == 1 and segment_length(30, 1, 10**9) == 30
    assert segment_bounds(5, 1) == [(k, k + 1) for k in range(5)]
    assert 1 <= auto_jobs() <= 16
    assert encode_settings("x.mp4", "auto")["encode_jobs"] == auto_jobs()
    assert encode_settings("f_####.png", "auto") == {"encode_jobs": 1, "encoder": "x264"}
    for bad in (0, -2, 1.5, True):
        with pytest.raises(UsageError, match="whole number"):
            encode_settings("x.mp4", bad)
    with pytest.raises(UsageError, match="MP4s only"):
        encode_settings("f_####.png", 3)
    with pytest.raises(UsageError, match="MP4s only"):
        encode_settings("x.gif", 2)


# --- the joined MP4 -----------------------------------------------------------------------------


def test_the_chunked_mp4_has_every_frame_once_in_order_at_k_over_fps(tmp_path):
    path = tmp_path / "out.mp4"
    count, fps = 30, 30.0  # without exact segment durations, ffmpeg's concat drifts here
    assert encode(path, count, jobs=3, fps=fps) == [(0, 10), (10, 20), (20, 30)]
    assert os.listdir(tmp_path) == ["out.mp4"]  # no segment, list or joined temporary left
    frames = decode(path)
    assert frames.shape == (count, SIZE[1], SIZE[0], 3)
    assert frame_numbers(frames) == list(range(count))
    pts, dts = timestamps(path)
    assert pts == [Fraction(k) / Fraction(fps) for k in range(count)]
    assert len(dts) == count and all(b > a for a, b in zip(dts, dts[1:]))  # one stream, dts strictly rising
    meta = iio.immeta(path, plugin="FFMPEG")
    assert meta["codec"] == "h264" and meta["fps"] == pytest.approx(fps)
    assert meta["duration"] == pytest.approx(count / fps, abs=0.011)  # ffmpeg prints 1/100 s
    assert avc_configuration(path) is not None  # the check before the join could read it


def test_timestamps_stay_exact_over_many_segments_at_an_awkward_rate(tmp_path):
    path = tmp_path / "ntsc.mp4"
    fps = 30000 / 1001
    encode(path, 26, jobs=9, fps=fps)  # segments of 3 frames, the last of 2
    pts, dts = timestamps(path)
    assert pts == [k * Fraction(1001, 30000) for k in range(26)]
    assert all(b > a for a, b in zip(dts, dts[1:]))
    assert frame_numbers(decode(path)) == list(range(26))


def test_the_chunked_mp4_decodes_to_what_one_process_decodes_to(tmp_path):
    encode(tmp_path / "chunked.mp4", 24, jobs=3)
    one_process(tmp_path / "one.mp4", 24)
    chunked, single = decode(tmp_path / "chunked.mp4"), decode(tmp_path / "one.mp4")
    assert chunked.shape == single.shape == (24, SIZE[1], SIZE[0], 3)
    assert np.abs(chunked - single).mean() < 1.5  # within codec tolerance of each other
    truth = np.stack([pattern(k) for k in range(24)]).astype(float)
    assert np.abs(chunked - truth).mean() < 3.0 and np.abs(single - truth).mean() < 3.0


def test_more_jobs_than_frames_makes_one_frame_segments(tmp_path):
    path = tmp_path / "few.mp4"
    assert encode(path, 4, jobs=8) == [(0, 1), (1, 2), (2, 3), (3, 4)]
    assert frame_numbers(decode(path)) == [0, 1, 2, 3]
    assert timestamps(path)[0] == [Fraction(k, 24) for k in range(4)]
    assert os.listdir(tmp_path) == ["few.mp4"]


def test_one_job_through_the_chunked_writer_is_one_segment_renamed(tmp_path):
    path = tmp_path / "single.mp4"
    assert encode(path, 5, jobs=1) == [(0, 5)]
    assert frame_numbers(decode(path)) == list(range(5))


def test_odd_sized_rgb_frames_are_padded_as_one_process_pads_them(tmp_path):
    path = tmp_path / "odd.mp4"
    writer = ChunkedVideoWriter(path, 12, 8, frames=6, jobs=2)
    for k in range(6):
        writer.write(k, pattern(k)[:-1, :-1])  # 95x63
    writer.close()
    assert decode(path).shape == (6, 64, 96, 3)  # 95x63 padded to 96x64


# --- failures, discards, kills ------------------------------------------------------------------


def test_a_failing_encoder_is_one_render_error_and_leaves_nothing(tmp_path):
    path = tmp_path / "bad.mp4"
    writer = ChunkedVideoWriter(path, 24, 8, frames=20, jobs=3, preset="no-such-preset")
    with pytest.raises(RenderError, match=r"writing .*bad\.mp4: the segment of frames 0-6") as caught:
        for k in range(20):
            writer.write(k, pattern(k))
            time.sleep(0.01)
        writer.close()
    assert "\n" not in str(caught.value)
    writer.close(discard=True)  # what the render loop does after an error
    assert os.listdir(tmp_path) == []
    assert not ffmpeg_children()


def test_the_decoder_configuration_tells_other_encoder_settings_apart(tmp_path):
    def make(name, *options):
        path = tmp_path / name
        subprocess.run([ffmpeg_executable(), "-y", "-v", "error", "-f", "lavfi", "-i",
                        "testsrc=size=64x48:rate=10:duration=0.5", "-c:v", "libx264", "-pix_fmt", "yuv420p",
                        *options, str(path)], check=True)
        return avc_configuration(path)

    same, again = make("a.mp4"), make("b.mp4")
    assert same is not None and same == again
    assert make("c.mp4", "-profile:v", "baseline") != same
    assert make("d.mp4", "-preset", "ultrafast") != same
    (tmp_path / "e.mp4").write_bytes(b"not an mp4")
    assert avc_configuration(tmp_path / "e.mp4") is None
    # the same moov with a 64-bit size, and as a last box of size 0 (to the end of the file)
    moov = top_level_box(tmp_path / "a.mp4", b"moov")
    for header in (struct.pack(">I4sQ", 1, b"moov", len(moov) + 8), struct.pack(">I4s", 0, b"moov")):
        (tmp_path / "f.mp4").write_bytes(struct.pack(">I4s", 16, b"free") + bytes(8) + header + moov[8:])
        assert avc_configuration(tmp_path / "f.mp4") == same


def test_segments_of_other_h264_parameters_are_refused_before_the_join(tmp_path, monkeypatch):
    import gpumorph.export.chunked as chunked

    real = chunked.avc_configuration
    monkeypatch.setattr(chunked, "avc_configuration",
                        lambda path: real(path) + (b"" if path.endswith(chunked_first[0]) else b"x"))
    path = tmp_path / "mixed.mp4"
    writer = ChunkedVideoWriter(path, 24, 8, frames=12, jobs=2)
    chunked_first = []
    for k in range(12):
        writer.write(k, pattern(k))
        if not chunked_first and writer._segments:
            chunked_first.append(os.path.basename(writer._segments[0].path))
    with pytest.raises(RenderError, match=r"mixed\.mp4: the segment of frames 6-11 was encoded with other H\.264 "
                                          r"parameters .*--encode-jobs 1") as caught:
        writer.close()
    assert "\n" not in str(caught.value)
    writer.close(discard=True)
    assert os.listdir(tmp_path) == []
    assert not ffmpeg_children()


def test_a_discarded_video_kills_its_encoders_and_leaves_nothing(tmp_path):
    path = tmp_path / "gone.mp4"
    path.write_bytes(b"an older video")
    writer = ChunkedVideoWriter(path, 24, 8, frames=30, jobs=3)
    for k in range(15):  # two segments started, one of them finished being fed
        writer.write(k, pattern(k))
    assert len(ffmpeg_children()) >= 1
    writer.close(discard=True)
    assert not ffmpeg_children()
    assert os.listdir(tmp_path) == ["gone.mp4"] and path.read_bytes() == b"an older video"


def test_too_few_frames_fail_and_leave_nothing(tmp_path):
    writer = ChunkedVideoWriter(tmp_path / "short.mp4", 24, 8, frames=10, jobs=2)
    for k in range(7):
        writer.write(k, pattern(k))
    with pytest.raises(RenderError, match="7 of its 10 frames"):
        writer.close()
    assert os.listdir(tmp_path) == [] and not ffmpeg_children()


def test_after_a_sigkill_no_encoder_stays_and_the_next_run_removes_the_segments(tmp_path):
    path = tmp_path / "killed.mp4"
    script = textwrap.dedent(f"""
        import os, sys, time
        import numpy as np
        from gpumorph.export.chunked import ChunkedVideoWriter
        writer = ChunkedVideoWriter({str(path)!r}, 24, 8, frames=40, jobs=3)
        for k in range(20):
            writer.write(k, np.full((64, 96, 3), 6 * k, np.uint8))
        print("fed", flush=True)
        time.sleep(60)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert child.stdout.readline().strip() == "fed"
        # the second segment's encoder, its input open; the first's may have finished already
        # (14 small frames), so asking for two here failed now and then
        encoders_of_child = _children_of(child.pid)
        assert len(encoders_of_child) >= 1
        child.send_signal(signal.SIGKILL)
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_running(pid) for pid in encoders_of_child):
        time.sleep(0.1)
    assert not any(_running(pid) for pid in encoders_of_child)  # they ended with their input
    left = os.listdir(tmp_path)
    assert left and all(name.startswith(f".killed.mp4.{host_tag()}.{child.pid}.") for name in left)
    encode(path, 3, jobs=2)  # the next run writing this video removes the dead run's segments
    assert os.listdir(tmp_path) == ["killed.mp4"]


def test_a_sigterm_stops_the_encoders_and_leaves_nothing(tmp_path):
    """SIGTERM (a farm manager's stop) raises Interrupted in the render loop; the discarded
    video kills its encoders and removes its segments, as render_animation's loop does."""
    path = tmp_path / "stopped.mp4"
    script = textwrap.dedent(f"""
        import sys, time
        import numpy as np
        from gpumorph.export import Interrupted, stop_on_signals
        from gpumorph.export.chunked import ChunkedVideoWriter
        writer = ChunkedVideoWriter({str(path)!r}, 24, 8, frames=400, jobs=3)
        try:
            with stop_on_signals():
                for k in range(400):
                    writer.write(k, np.full((64, 96, 3), k % 200, np.uint8))
                    if k == 150:
                        print("fed", flush=True)
                    time.sleep(0.005)
                writer.close()
        except Interrupted as error:
            writer.close(discard=True)
            sys.exit(error.exit_code)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert child.stdout.readline().strip() == "fed"
        encoders_of_child = _children_of(child.pid)
        assert encoders_of_child
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert not any(_running(pid) for pid in encoders_of_child)  # killed and reaped before it exited
    assert os.listdir(tmp_path) == []


def _children_of(parent: int) -> set[int]:
    found = set()
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/stat") as handle:
                if int(handle.read().rsplit(")", 1)[1].split()[1]) == parent:
                    found.add(int(entry))
        except (OSError, ValueError, IndexError):
            continue
    return found


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


# --- through render_animation and the command line ----------------------------------------------


class LinearMorph:
    """Stands in for Morph: a fan of triangles moving on straight lines."""

    def __init__(self, k=12):
        theta = np.linspace(0.0, 2 * math.pi, k, endpoint=False)
        self.P = np.concatenate([[[0.0, 0.0]], np.stack([np.cos(theta), np.sin(theta)], axis=1)])
        self.Q = 0.5 * self.P + [1.0, 0.5]
        self.triangles = np.array([(0, 1 + i, 1 + (i + 1) % k) for i in range(k)])
        self.angles = np.linspace(0.0, 2.0, k)
        self.device = "cpu"

    def vertices(self, t):
        return (1.0 - t) * self.P + t * self.Q


@pytest.fixture
def ctx(gl_context):
    return gl_context("egl")


def test_one_encode_job_is_todays_single_process_byte_for_byte(tmp_path, ctx):
    settings = {"fps": 30.0, "quality": 8, "background": (1.0, 1.0, 1.0), "encode_jobs": 1, "encoder": "x264"}
    writer = open_video_writer(tmp_path / "w.mp4", "mp4", settings, 3)
    assert type(writer) is VideoWriter
    writer.close(discard=True)
    options = {"count": 8, "size": SIZE, "samples": 0, "ctx": ctx, "progress": False}
    render_animation(LinearMorph(), tmp_path / "today.mp4", **options)
    render_animation(LinearMorph(), tmp_path / "one.mp4", encode_jobs=1, **options)
    assert (tmp_path / "today.mp4").read_bytes() == (tmp_path / "one.mp4").read_bytes()


def test_render_animation_with_three_encode_jobs(tmp_path, ctx):
    options = {"count": 20, "size": SIZE, "samples": 0, "ctx": ctx, "progress": False, "fps": 20, "quality": 10}
    summary = render_animation(LinearMorph(), tmp_path / "chunked.mp4", encode_jobs=3, **options)
    assert summary["frames"] == 20
    render_animation(LinearMorph(), tmp_path / "one.mp4", **options)
    chunked, single = decode(tmp_path / "chunked.mp4"), decode(tmp_path / "one.mp4")
    assert chunked.shape == single.shape == (20, SIZE[1], SIZE[0], 3)
    assert np.abs(chunked - single).mean() < 1.0
    pts, _ = timestamps(tmp_path / "chunked.mp4")
    assert pts == [Fraction(k, 20) for k in range(20)]
    assert sorted(os.listdir(tmp_path)) == ["chunked.mp4", "one.mp4"]


def test_a_morph_on_each_device_exports_the_chunked_mp4_of_one_process_egl(tmp_path, ctx, device):
    """A real Morph, on the CPU and on CUDA (its vertices filled into GL by Warp there): three
    encode jobs give every frame once, in order, at k / fps, decoding to the one-process MP4."""
    from gpumorph import Morph, gallery

    morph = Morph(gallery.example("spiral", 300), device=device)
    options = {"count": 16, "size": SIZE, "samples": 0, "ctx": ctx, "progress": False, "fps": 16, "quality": 10}
    assert render_animation(morph, tmp_path / "chunked.mp4", encode_jobs=3, **options)["frames"] == 16
    render_animation(morph, tmp_path / "one.mp4", **options)
    chunked, single = decode(tmp_path / "chunked.mp4"), decode(tmp_path / "one.mp4")
    assert chunked.shape == single.shape == (16, SIZE[1], SIZE[0], 3)
    assert np.abs(chunked - single).mean() < 1.0 and chunked.std() > 5  # a drawn morph, not blank frames
    pts, _ = timestamps(tmp_path / "chunked.mp4")
    assert pts == [Fraction(k, 16) for k in range(16)]


def _parser():
    parser = argparse.ArgumentParser(prog="gpumorph render")
    add_render_arguments(parser)
    return parser


def test_encode_options_on_the_command_line(tmp_path, capsys):
    args = _parser().parse_args(["-o", "x.mp4"])
    assert (args.encode_jobs, args.encoder) == (1, "x264")
    args = _parser().parse_args(["-o", "x.mp4", "--encode-jobs", "auto", "--encoder", "x264"])
    assert args.encode_jobs == "auto"
    assert _parser().parse_args(["-o", "x.mp4", "--encode-jobs", "4"]).encode_jobs == 4
    with pytest.raises(SystemExit):
        _parser().parse_args(["-o", "x.mp4", "--encode-jobs", "0"])
    capsys.readouterr()
    # the usage errors: one line, exit 2, before any work
    png = ["render", "--example", "rigid", "-o", str(tmp_path / "f_####.png"), "--encode-jobs", "3"]
    assert main(png) == 2
    assert main(png + ["--workers", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gpumorph: error: 3 encode jobs: chunked and NVENC encoding write MP4s only, not PNG output",
                   "gpumorph: error: --encode-jobs and --encoder nvenc encode an MP4 in one process; a render "
                   "farm writes PNG frames"]
    assert "starts with a keyframe" in " ".join(_parser().format_help().split())
    assert os.listdir(tmp_path) == []


def test_run_render_refuses_nvenc_where_it_is_absent(tmp_path, capsys):
    if nvenc_unavailable_reason() is None:
        pytest.skip("NVENC works on this machine")
    args = _parser().parse_args(["-o", str(tmp_path / "n.mp4"), "--encoder", "nvenc"])
    with pytest.raises(UsageError, match="^NVENC is not available here: .*h264_nvenc") as caught:
        run_render(args, LinearMorph())
    assert "\n" not in str(caught.value)
    assert main(["render", "--example", "rigid", "-o", str(tmp_path / "n.mp4"), "--encoder", "nvenc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gpumorph: error: NVENC is not available here: ")
    assert os.listdir(tmp_path) == []


def test_nvenc_reasons_name_what_is_missing(tmp_path, monkeypatch):
    fake = tmp_path / "ffmpeg"
    fake.write_text("#!/bin/sh\necho ' V....D libx264  libx264 H.264'\n")
    fake.chmod(0o755)
    monkeypatch.setattr(encoders, "ffmpeg_executable", lambda: str(fake))
    nvenc_unavailable_reason.cache_clear()
    try:
        assert nvenc_unavailable_reason() == "this ffmpeg (ffmpeg) has no h264_nvenc encoder"
        with pytest.raises(UsageError, match="^NVENC is not available here: this ffmpeg"):
            require_encoder("nvenc")
        fake.write_text("#!/bin/sh\ncase \"$*\" in *-encoders*) echo ' V....D h264_nvenc NVIDIA';; "
                        "*) echo '[h264_nvenc @ 0x1] OpenEncodeSessionEx failed: unsupported device (2)' >&2; "
                        "exit 1;; esac\n")
        nvenc_unavailable_reason.cache_clear()
        reason = nvenc_unavailable_reason()
        assert reason.startswith("a test encode with h264_nvenc failed (OpenEncodeSessionEx failed: unsupported "
                                 "device (2)); ") and "H100" in reason
    finally:
        nvenc_unavailable_reason.cache_clear()
    with pytest.raises(UsageError, match="not one of"):
        require_encoder("vp9")
    assert require_encoder("x264") == "x264"
