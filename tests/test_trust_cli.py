"""Issue 13, trust: work and memory bounded by the frames asked for, one line and exit 2 for bad
input before any work, outputs that never surprise, and logs that are what they say."""
import json
import os
import subprocess
import sys

import pytest
import warp as wp

from gpumorph import gallery
from gpumorph.cli import main

# The child reports its own peak memory: the parent's view of its children mixes them all.
MEASURED_CLI = """
import resource, sys
limit = int(sys.argv[1])
if limit:
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
from gpumorph.cli import main
code = main(sys.argv[2:])
print("peak", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, file=sys.stderr)
sys.exit(code)
"""


def run_cli(*args, cwd=None, timeout=300, env=None):
    """The command line in a subprocess: what a user or a farm sees."""
    return subprocess.run([sys.executable, "-m", "gpumorph", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=dict(os.environ, **(env or {})))


def error_lines(result) -> list[str]:
    """stderr's lines, less Warp's note on machines without a CUDA driver."""
    return [line for line in result.stderr.splitlines() if line.strip() and "CUDA" not in line]


def render(pair_npz, output, *extra):
    return ["render", pair_npz, "-o", output, "--size", "32x24", "--device", "cpu", *extra]


# --- 1. work and memory bounded by the frames asked for ----------------------------------------


def test_a_task_of_a_billion_frame_job_renders_its_frames_in_bounded_memory(pair_npz, tmp_path):
    # An address-space limit turns an array of a billion floats into a quick MemoryError. CUDA
    # reserves address space far beyond it, so on GPU machines the peak memory alone is checked.
    limit = 0 if wp.is_cuda_available() else 4 * 2**30
    args = render(pair_npz, tmp_path / "out" / "f_####.png", "--count", 1_000_000_000, "--frames", "0-2",
                  "--log-format", "json")
    result = subprocess.run([sys.executable, "-c", MEASURED_CLI, str(limit), *map(str, args)], capture_output=True,
                            text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    assert sorted(os.listdir(tmp_path / "out")) == ["f_0000.png", "f_0001.png", "f_0002.png"]
    peak = int(result.stderr.split("peak ")[1])
    assert peak < 2 * 2**30, peak
    summary = json.loads([line for line in result.stderr.splitlines() if '"summary"' in line][0])
    assert summary["rendered"] == 3 and summary["requested"] == 3


def test_tasks_of_one_long_job_fit_the_same_sampled_view(pair_npz, tmp_path):
    views = []
    for frames in ("0-1", "700-701"):
        result = run_cli(*render(pair_npz, tmp_path / "f_####.png", "--count", 1000, "--frames", frames,
                                 "--log-format", "json"))
        assert result.returncode == 0, result.stderr
        views.append(json.loads(result.stderr.splitlines()[-1])["view"])
    assert views[0] == views[1]
    assert sorted(os.listdir(tmp_path)) == ["f_0000.png", "f_0001.png", "f_0700.png", "f_0701.png"]


# --- 2. one line and exit 2 for what cannot work, before any work; one line and exit 1 for failures


@pytest.fixture
def no_work(monkeypatch):
    """Building a Morph or an example pair fails the test: the command had to stop before."""
    from gpumorph.cli import commands

    def no_morph(*args, **kwargs):
        raise AssertionError("a Morph was built")

    def no_pair(*args, **kwargs):
        raise AssertionError("an example pair was made")

    monkeypatch.setattr(commands, "Morph", no_morph)
    monkeypatch.setattr(commands.gallery, "example", no_pair)


def one_line(capsys, prefix: str) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(prefix) and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize(
    "command, message",
    [
        (["render", "PAIR", "-o", "folder.mp4"], "is a folder"),
        (["render", "PAIR", "-o", "folder.gif"], "is a folder"),
        (["render", "PAIR", "-o", "file/x.mp4"], "is a file, not a folder"),
        (["render", "PAIR", "-o", "file/x.gif"], "is a file, not a folder"),
        (["render", "PAIR", "-o", "file/f_####.png"], "is a file, not a folder"),
        (["render", "PAIR", "-o", "file/deeper/f.png"], "is a file, not a folder"),
        (["render", "PAIR", "-o", "file/f.png", "--dry-run"], "is a file, not a folder"),
        (["render", "PAIR", "-o", "old.gif"], "exists: --overwrite replaces it"),
        (["render", "PAIR", "-o", "old.gif", "--dry-run"], "exists: --overwrite replaces it"),
        (["render", "PAIR", "-o", "x.gif", "--fps", "0.001"], "frame rates a GIF can hold"),
        (["render", "PAIR", "-o", "x.mp4", "--fps", "inf"], "finite"),
        (["interpolate", "PAIR", "-o", "folder.npz"], "is a folder"),
        (["interpolate", "PAIR", "-o", "file/x.npz"], "is a file, not a folder"),
        (["interpolate", "PAIR", "-o", "missing/x.npz"], "does not exist"),
        (["interpolate", "PAIR", "-o", "old.npz"], "exists: --overwrite replaces it"),
        (["interpolate", "PAIR", "-o", "PAIR"], "exists: --overwrite replaces it"),  # not even the input
        (["example", "spiral", "-o", "old.npz"], "exists: --overwrite replaces it"),
        (["example", "spiral", "-o", "a.obj", "old.npz"], "exists: --overwrite replaces it"),
        (["example", "spiral", "-o", "folder.npz"], "is a folder"),
        (["example", "spiral", "-o", "file/a.obj", "b.obj"], "is a file, not a folder"),
        (["example", "spiral", "-o", "a.obj", "missing/b.obj"], "does not exist"),
        (["example", "spiral", "--triangles", "1000000000000", "-o", "x.npz"], "more than the largest example"),
        (["check", "--example", "spiral", "--example-size", "1000000000000"], "more than the largest example"),
    ],
)
def test_what_cannot_be_done_is_one_line_exit_2_before_any_work(pair_npz, tmp_path, monkeypatch, capsys, no_work,
                                                                 command, message):
    from gpumorph.cli import main

    monkeypatch.chdir(tmp_path)
    for name in ("folder.mp4", "folder.gif", "folder.npz"):
        (tmp_path / name).mkdir()
    (tmp_path / "file").write_text("not a folder")
    (tmp_path / "old.gif").write_bytes(b"someone's GIF")
    (tmp_path / "old.npz").write_bytes(b"someone's pair")
    before = sorted(os.listdir(tmp_path))
    args = [str(pair_npz) if part == "PAIR" else part for part in command]
    assert main([*args, *(["--device", "cpu"] if command[0] in ("render", "interpolate") else [])]) == 2
    assert message in one_line(capsys, "gpumorph: error: ")
    assert sorted(os.listdir(tmp_path)) == before and (tmp_path / "old.gif").read_bytes() == b"someone's GIF"
    assert (tmp_path / "old.npz").read_bytes() == b"someone's pair"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc, where no file can be made")
@pytest.mark.parametrize("output", ["/proc/gpumorph-test/f_####.png", "/proc/gpumorph-test.mp4"])
def test_a_folder_that_takes_no_file_is_exit_2_before_any_work(pair_npz, capsys, no_work, output):
    from gpumorph.cli import main

    assert main(["render", str(pair_npz), "-o", output, "--device", "cpu"]) == 2
    assert "cannot write in folder /proc" in one_line(capsys, "gpumorph: error: ")


def test_an_existing_video_is_replaced_only_with_overwrite(pair_npz, tmp_path, capsys):
    from gpumorph.cli import main

    out = tmp_path / "out.gif"
    args = render(str(pair_npz), str(out), "--count", "2")
    assert main(args) == 0
    first = out.read_bytes()
    assert main(args) == 2 and "--overwrite" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--background", "black"]) == 0
    assert out.read_bytes() != first and os.listdir(tmp_path) == ["out.gif"]


def full_disk():
    import errno

    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_video_on_a_full_disk_fails_in_one_line_and_leaves_no_file(pair_npz, tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg
    from PIL import Image

    from gpumorph.cli import main

    def write_frames(*args, **kwargs):  # ffmpeg takes one frame, then the disk is full
        yield
        yield
        raise full_disk()

    def save(self, *args, **kwargs):
        raise full_disk()

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", write_frames)
    monkeypatch.setattr(Image.Image, "save", save)
    for name in ("out.mp4", "out.gif"):
        assert main(render(str(pair_npz), str(tmp_path / name), "--count", "4")) == 1
        line = one_line(capsys, "gpumorph: failed: ")
        assert line == f"gpumorph: failed: writing {tmp_path / name}: No space left on device"
        assert os.listdir(tmp_path) == []


def test_ffmpeg_failing_fails_the_video(pair_npz, tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    from gpumorph.cli import main

    real = imageio_ffmpeg.write_frames

    def bad_option(*args, **kwargs):  # ffmpeg refuses to start the encoder, and exits with an error
        return real(*args, **dict(kwargs, output_params=["-preset", "no-such-preset"]))

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", bad_option)
    assert main(render(str(pair_npz), str(tmp_path / "out.mp4"), "--count", "3")) == 1
    assert f"writing {tmp_path / 'out.mp4'}: " in one_line(capsys, "gpumorph: failed: ")
    assert os.listdir(tmp_path) == []


def test_interpolate_and_example_on_a_full_disk_fail_in_one_line_and_leave_no_file(pair_npz, tmp_path, monkeypatch,
                                                                                    capsys):
    from gpumorph.cli import commands, main

    def savez(*args, **kwargs):
        raise full_disk()

    monkeypatch.setattr(commands.np, "savez", savez)
    monkeypatch.setattr(type(gallery.example("rigid", 50)), "save", lambda self, *paths: savez())
    assert main(["interpolate", str(pair_npz), "-o", str(tmp_path / "v.npz"), "--device", "cpu"]) == 1
    line = one_line(capsys, "gpumorph: failed: ")
    assert line == f"gpumorph: failed: writing {tmp_path / 'v.npz'}: No space left on device"
    assert main(["example", "rigid", "--triangles", "50", "-o", str(tmp_path / "a.obj"), str(tmp_path / "b.obj")]) == 1
    assert "No space left on device" in one_line(capsys, "gpumorph: failed: ")
    assert os.listdir(tmp_path) == []


# --- 3. outputs: only where asked, never over someone's file, no encoder left behind ------------


def test_a_hash_in_a_folder_name_is_literal(pair_npz, tmp_path, capsys):
    from gpumorph.cli import main

    assert main(render(str(pair_npz), str(tmp_path / "h##" / "f.png"), "--count", "2")) == 0
    assert os.listdir(tmp_path) == ["h##"]  # nothing written outside the output's folder
    assert sorted(os.listdir(tmp_path / "h##")) == ["f_0000.png", "f_0001.png"]
    assert main(render(str(pair_npz), str(tmp_path / "h##" / "g_##.png"), "--count", "2")) == 0
    assert sorted(os.listdir(tmp_path / "h##")) == ["f_0000.png", "f_0001.png", "g_00.png", "g_01.png"]
    assert os.listdir(tmp_path) == ["h##"]


# The CLI with slow video frames: a signal lands mid-video, after frame 2 (MARK says when).
SLOW_VIDEO_CLI = """
import os, sys, time
from gpumorph.export import video
write = video.VideoWriter.write
def slow_write(self, index, image):
    write(self, index, image)
    if index == 2:
        open(os.environ["MARK"], "w").close()
    time.sleep(0.1)
video.VideoWriter.write = slow_write
from gpumorph.cli import main
sys.exit(main(sys.argv[1:]))
"""


def processes_naming(text: str) -> list[int]:
    """The ids of the live processes whose command line contains ``text``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as handle:
                    if text.encode() in handle.read():
                        found.append(int(entry))
            except OSError:
                continue
    return found


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="looks for ffmpeg in Linux's /proc")
@pytest.mark.parametrize("name", ["out.mp4", "out.gif"])
@pytest.mark.parametrize("signum, code", [(15, 143), (2, 130)])
def test_a_video_stopped_by_a_signal_leaves_no_file_and_no_encoder(pair_npz, tmp_path, name, signum, code):
    import signal
    import time

    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_bytes(b"the older video")
    mark = tmp_path / "mark"
    args = render(str(pair_npz), str(out / name), "--count", "200", "--overwrite")
    process = subprocess.Popen([sys.executable, "-c", SLOW_VIDEO_CLI, *map(str, args)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ, MARK=str(mark)))
    deadline = time.monotonic() + 120
    while not mark.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the video did not start"
        time.sleep(0.02)
    temporary = f"{out}{os.sep}.{name}."  # ffmpeg writes the video's temporary file
    encoders = processes_naming(temporary)
    assert (name == "out.mp4") == bool(encoders), encoders
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code, err
    assert "Traceback" not in err
    assert f"interrupted by {signal.Signals(signum).name}: {out / name} was not written" in err
    assert "frames finished" not in err
    assert processes_naming(temporary) == []  # no encoder stays behind
    assert os.listdir(out) == [name] and (out / name).read_bytes() == b"the older video"


# --- 4. negative numbers as option values ------------------------------------------------------


def test_number_lists_may_start_with_a_minus_sign():
    from gpumorph.cli.arguments import attach_number_lists

    assert attach_number_lists(["interpolate", "p.npz", "--times", "-1,2", "-o", "o.npz"]) == [
        "interpolate", "p.npz", "--times=-1,2", "-o", "o.npz"]
    assert attach_number_lists(["render", "--view", "-2, 2,-1.5e0,1"]) == ["render", "--view=-2, 2,-1.5e0,1"]
    for argv in (["--times", "-o", "x"], ["--times", "--view", "1"], ["-o", "-1,2"], ["--", "--times", "-1"],
                 ["--times=-1,2"], ["--times"]):
        assert attach_number_lists(argv) == argv


def test_times_and_view_take_negative_numbers_without_an_equals_sign(pair_npz, tmp_path, capsys):
    import numpy as np

    from gpumorph.cli import main

    out = tmp_path / "v.npz"
    assert main(["interpolate", str(pair_npz), "--times", "-1,0.5,2", "-o", str(out), "--device", "cpu"]) == 0
    assert np.load(out)["t"].tolist() == [-1.0, 0.5, 2.0]
    assert main([*render(str(pair_npz), str(tmp_path / "f.png"), "--count", "1", "--view", "-16,16,-12,12"),
                 "--log-format", "json"]) == 0
    assert json.loads(capsys.readouterr().err.splitlines()[-1])["view"] == [-16, 16, -12, 12]


# --- 5. logs: JSON lines from the first line; --verbose shows Warp's start-up ------------------


def json_lines(text: str) -> list[dict]:
    """Every line of ``text`` as JSON (a line that is not fails the test)."""
    return [json.loads(line) for line in text.splitlines()]


def test_a_json_log_is_json_lines_only_from_the_first_line(pair_npz, tmp_path):
    ok = run_cli(*render(pair_npz, tmp_path / "f_####.png", "--count", 2, "--log-format", "json"))
    assert ok.returncode == 0 and ok.stdout == ""
    events = [record["event"] for record in json_lines(ok.stderr)]  # Warp's notes stay out
    assert events == ["frame", "frame", "summary"]
    for args, code, kind in [
        (["--fps", "0"], 2, "usage"),
        (["--bogus"], 2, "usage"),  # argparse's own errors too
        (["--frames", "5"], 2, "usage"),
    ]:
        result = run_cli(*render(pair_npz, tmp_path / "g_####.png", "--count", 2, "--log-format", "json", *args))
        assert result.returncode == code and result.stdout == ""
        (record,) = json_lines(result.stderr)
        assert record["event"] == "error" and record["error"] == kind and record["exit_code"] == code
    (tmp_path / "file").write_text("")
    result = run_cli(*render(pair_npz, tmp_path / "file" / "v.gif", "--log-format=json"))
    assert result.returncode == 2 and "is a file" in json_lines(result.stderr)[0]["message"]


def test_a_failed_video_in_a_json_log_is_a_json_line(pair_npz, tmp_path, monkeypatch, capsys):
    from PIL import Image

    from gpumorph.cli import main

    def save(self, *args, **kwargs):
        raise full_disk()

    monkeypatch.setattr(Image.Image, "save", save)
    assert main(render(str(pair_npz), str(tmp_path / "v.gif"), "--count", "2", "--log-format", "json")) == 1
    records = json_lines(capsys.readouterr().err)
    assert records[-1] == {"event": "error", "error": "failed", "exit_code": 1,
                           "message": f"writing {tmp_path / 'v.gif'}: No space left on device"}


def test_verbose_shows_warps_start_up_messages(monkeypatch, capsys):
    from gpumorph import devices
    from gpumorph.cli import main, output

    monkeypatch.setenv(devices.VERBOSE_VARIABLE, "0")  # quiet; put back as it was at the end
    # Warp started already in this process (conftest): what it printed then is printed now
    monkeypatch.setattr(output, "startup_messages", lambda: ["Warp said this at start-up"])
    for command in (["check", "--example", "rigid", "--example-size", "50", "--device", "cpu", "--sample-frames", "0"],
                    ["example", "--list"]):
        assert main(command) == 0
        assert "Warp said this at start-up" not in capsys.readouterr().err
        assert main([*command, "--verbose"]) == 0
        assert capsys.readouterr().err.splitlines()[0] == "Warp said this at start-up"
        assert os.environ[devices.VERBOSE_VARIABLE] == "1"  # and what Warp prints from here on passes
        os.environ[devices.VERBOSE_VARIABLE] = "0"
    # in a JSON log, as JSON lines
    assert main(["render", "--example", "rigid", "--example-size", "50", "-o", "x.gif", "--fps", "0",
                 "--log-format", "json", "--verbose"]) == 2
    assert json_lines(capsys.readouterr().err)[0] == {"event": "startup", "message": "Warp said this at start-up"}


@pytest.mark.skipif(wp.is_cuda_available(), reason="Warp says nothing at start-up where it finds CUDA")
def test_verbose_lets_warp_speak_in_a_new_process():
    quiet = run_cli("check", "--example", "rigid", "--example-size", "50", "--device", "cpu", "--sample-frames", 0)
    loud = run_cli("check", "--example", "rigid", "--example-size", "50", "--device", "cpu", "--sample-frames", 0,
                   "--verbose")
    assert quiet.returncode == loud.returncode == 0
    assert quiet.stderr == "" and "CUDA" in loud.stderr and quiet.stdout == loud.stdout


def test_max_input_caps_what_a_pair_file_may_hold(tmp_path, capsys):
    path = tmp_path / "pair.npz"
    gallery.example("spiral", 600).save(path)
    assert main(["check", str(path), "--device", "cpu", "--sample-frames", "0", "--max-input", "1K"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "limit" in err and "--max-input" in err
    assert main(["check", str(path), "--device", "cpu", "--sample-frames", "0", "--max-input", "64M"]) == 0
    assert main(["check", str(path), "--device", "cpu", "--max-input", "lots"]) == 2


def test_unconverged_frames_are_not_sent_back_for_a_plain_retry(tmp_path, capsys):
    args = ["render", "--example", "spiral", "--example-size", "600", "-o", str(tmp_path / "f.png"), "--count", "2",
            "--size", "48x32", "--solver", "cg", "--max-iter", "1", "--device", "cpu"]
    assert main(args) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--allow-unconverged" in last and "re-run the same command" not in last


# --- 4. huge values are refused in one line, exit 2, before any work (not a MemoryError) --------


@pytest.fixture
def keyframes(tmp_path):
    """Three keyframe OBJ files of the spiral's triangles: k0 (source), k1 (target), k2 (source)."""
    pair = gallery.example("spiral", 50)
    pair.save(tmp_path / "k0.obj", tmp_path / "k1.obj")
    (tmp_path / "k2.obj").write_bytes((tmp_path / "k0.obj").read_bytes())
    return [str(tmp_path / f"k{k}.obj") for k in range(3)]


@pytest.fixture
def outlines(tmp_path, monkeypatch):
    """Two outline files (a circle, an ellipse) for `gpumorph pair`; building a pair fails the test."""
    import numpy as np

    import gpumorph.shapes

    angle = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    np.savetxt(tmp_path / "A.csv", np.c_[np.cos(angle), np.sin(angle)], delimiter=",")
    np.savetxt(tmp_path / "B.csv", np.c_[2 * np.cos(angle), 0.5 * np.sin(angle)], delimiter=",")

    def no_pair(*args, **kwargs):
        raise AssertionError("a pair was built")

    monkeypatch.setattr(gpumorph.shapes, "compatible_pair", no_pair)
    return [str(tmp_path / "A.csv"), str(tmp_path / "B.csv")]


@pytest.mark.parametrize(
    "command, message",
    [
        (["render", "PAIR", "--count", "99999999999", "-o", "c/f_####.png"],
         "--count 99999999999 asks for 99,999,999,999 frames; one run renders at most 1,000,000"),
        (["render", "PAIR", "--count", "99999999999", "-o", "c.mp4"], "one run renders at most 1,000,000"),
        (["render", "PAIR", "--count", "99999999999", "--frames", "0-99999999998", "-o", "c/f_####.png"],
         "frames '0-99999999998' asks for 99,999,999,999 frames; one run renders at most 1,000,000"),
        (["render", "PAIR", "--count", "99999999999", "--frames", "0-999999,0-999999,1000000", "-o", "c/f_####.png",
          "--dry-run"], "asks for 1,000,001 frames"),
        (["render", "PAIR", "--count", "100000000000000000000", "--frames", "0-2", "-o", "c/f_####.png"],
         "more than the longest animation"),
        (["render", "KEYS", "--count", "6", "--hold", "1000000000", "-o", "ch/f_####.png", "--dry-run"],
         "--count 6 with --hold 1000000000 asks for 3,000,000,006 frames"),
        (["render", "KEYS", "--count", "6", "--hold", "10000000000000000", "--frames", "0-2", "-o", "ch/f_####.png"],
         "more than the longest animation"),
        (["report", "PAIR", "--samples", "100000000000"], "must be at most 100,000"),
        (["check", "PAIR", "--sample-frames", "100000000000"], "must be at most 100,000"),
        (["report", "PAIR", "--samples", "3", "--plot", "r.png", "--plot-size", "100000x100000"],
         "at most 16384x16384"),
        (["check", "PAIR", "--plot", "c3.png", "--plot-size", "100000x100000"], "at most 16384x16384"),
        (["check", "PAIR", "--plot", "c3.png", "--plot-size", "400x16385"], "at most 16384x16384"),
        (["pair", "A", "B", "-o", "pr.npz", "--points", "100000000"], "must be at most 20,000"),
        (["pair", "A", "B", "-o", "pr.npz", "--triangles", "100000000000"],
         "more than the largest pair, 100,000,000 triangles"),
        (["pair", "A", "B", "-o", "pr.npz", "--triangles", "100000000", "--max-memory", "4G"],
         "needs about 46.7 GiB of host memory, mostly building the pair"),
        (["pair", "A", "B", "-o", "pr.npz", "--points", "20000", "--triangles", "10000000", "--max-memory", "4G"],
         "mostly building the pair"),
        (["pair", "A", "B", "-o", "pr.npz", "--max-area", "1e-12"], "more than the largest pair, 100,000,000"),
        (["example", "spiral", "--triangles", "100000000", "--max-memory", "4G", "-o", "x.npz"],
         "mostly building the example"),
    ],
)
def test_huge_values_are_one_line_exit_2_before_any_work(pair_npz, keyframes, outlines, tmp_path, monkeypatch,
                                                         capsys, no_work, command, message):
    monkeypatch.chdir(tmp_path)
    before = sorted(os.listdir(tmp_path))
    args = []
    for part in command:
        args += {"PAIR": [str(pair_npz)], "KEYS": keyframes, "A": outlines[:1], "B": outlines[1:]}.get(part, [part])
    device = ["--device", "cpu"] if command[0] in ("render", "report", "check") else []
    assert main([*args, *device]) == 2
    line = one_line(capsys, "gpumorph: error: ")
    assert message in line, line
    assert sorted(os.listdir(tmp_path)) == before


def test_a_max_area_the_cap_allows_is_suggested(outlines, capsys, tmp_path):
    # the circle's area is 3.13: 1e-12 makes 3e12 triangles; the area suggested makes at most the cap
    assert main(["pair", *outlines, "-o", str(tmp_path / "pr.npz"), "--max-area", "1e-12"]) == 2
    suggested = float(one_line(capsys, "gpumorph: error: ").split("give --max-area ")[1].split()[0])
    assert 3.12 / suggested <= 100_000_000


def test_the_library_refuses_too_many_frames_before_any_work(tmp_path):
    from gpumorph.errors import UsageError
    from gpumorph.export import FrameTimes, parse_frames, render_animation
    from gpumorph.export.frames import MAX_COUNT, MAX_FRAMES, requested_frames

    with pytest.raises(UsageError, match="count 99999999999 asks for 99,999,999,999 frames; one run renders at most"):
        render_animation(None, str(tmp_path / "f_####.png"), count=99_999_999_999, size=(8, 8))
    with pytest.raises(UsageError, match="one run renders at most"):
        render_animation(None, str(tmp_path / "f_####.png"), count=99_999_999_999, size=(8, 8),
                         frames=range(MAX_FRAMES + 1))
    with pytest.raises(UsageError, match="'0-99999999999' asks for 100,000,000,000 frames"):
        parse_frames("0-99999999999", 10**11)
    assert parse_frames("0-999999,0-999999", 10**11) == list(range(MAX_FRAMES))  # overlaps count once
    assert requested_frames(None, MAX_FRAMES) == MAX_FRAMES and requested_frames("5-9", 10**11) == 5
    with pytest.raises(UsageError, match="--count 1000001 asks for 1,000,001 frames"):
        requested_frames(None, MAX_FRAMES + 1, "--count 1000001")
    assert len(FrameTimes(MAX_COUNT)) == MAX_COUNT and FrameTimes(MAX_COUNT)[-1] == 1.0
    with pytest.raises(UsageError, match="more than the longest animation"):
        FrameTimes(MAX_COUNT + 1)
    assert not os.listdir(tmp_path)


def test_an_out_of_memory_error_is_one_line_exit_1(monkeypatch, capsys, tmp_path):
    from gpumorph.cli import commands

    def exhausted(*args, **kwargs):
        raise MemoryError("Unable to allocate 1.49 GiB for an array")

    monkeypatch.setattr(commands.gallery, "example", exhausted)
    assert main(["example", "spiral", "-o", str(tmp_path / "x.npz")]) == 1
    assert "out of memory (Unable to allocate 1.49 GiB" in one_line(capsys, "gpumorph: failed: ")


# --- 5. outputs that never replace one another ------------------------------------------------


@pytest.mark.parametrize("second", ["same.obj", "./same.obj", "link/same.obj"])
def test_example_refuses_one_path_for_both_meshes(tmp_path, monkeypatch, capsys, no_work, second):
    monkeypatch.chdir(tmp_path)
    os.symlink(tmp_path, tmp_path / "link")
    for overwrite in ([], ["--overwrite"]):
        assert main(["example", "spiral", "--triangles", "50", "-o", "same.obj", second, *overwrite]) == 2
        assert "SRC and DST are the same file" in one_line(capsys, "gpumorph: error: ")
    assert sorted(os.listdir(tmp_path)) == ["link"]


def test_example_names_the_users_path_not_a_temporary_file(tmp_path, monkeypatch, capsys, no_work):
    monkeypatch.chdir(tmp_path)
    assert main(["example", "spiral", "-o", "w1.obj", "w2.npz"]) == 2
    line = one_line(capsys, "gpumorph: error: ")
    assert "-o 'w2.npz': SRC and DST are mesh files" in line and ".tmp" not in line
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("sheet", ["m3/f_0001.png", "m3/../m3/f_0003.png", "link/f_0000.png"])
def test_a_contact_sheet_that_is_a_frame_is_refused_before_any_work(pair_npz, tmp_path, monkeypatch, capsys,
                                                                   no_work, sheet):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m3").mkdir()
    os.symlink(tmp_path / "m3", tmp_path / "link")
    for dry_run in ([], ["--dry-run"]):
        assert main(render(str(pair_npz), "m3/f_####.png", "--count", "4", "--contact-sheet", sheet, *dry_run)) == 2
        line = one_line(capsys, "gpumorph: error: ")
        assert f"--contact-sheet {sheet}: that is the path of frame" in line and "another name" in line
    assert os.listdir(tmp_path / "m3") == []


def test_frame_index_finds_the_frame_a_path_is():
    from gpumorph.export.frames import frame_index

    assert frame_index("m3/f_####.png", "m3/f_0001.png", 4) == 1
    assert frame_index("m3/f_####.png", "./m3/f_0003.png", 4) == 3
    assert frame_index("m3/f_####.png", "m3/f_0004.png", 4) is None  # past the last frame
    assert frame_index("m3/f_####.png", "m3/f_1.png", 4) is None  # not how frame 1 is named
    assert frame_index("m3/f_####.png", "f_0001.png", 4) is None  # another folder
    assert frame_index("m3/f_####.png", "m3/cs.png", 4) is None
    assert frame_index("m3/f.png", "m3/f_0002.png", 4) == 2  # the _#### a name without # gets
    assert frame_index("m3/a##_b##.png", "m3/a07_b07.png", 10) == 7
    assert frame_index("m3/a##_b##.png", "m3/a07_b08.png", 10) is None
    assert frame_index("f_##.png", "f_123.png", 200) == 123  # wider than its run of #
