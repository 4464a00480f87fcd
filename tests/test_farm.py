"""Render farms: frame specs, atomic and resumable frames, kills and signals, exit codes, JSON
logs, dry runs, and Dask workers that give the same files as one process (also when one dies)."""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpumorph import SolverWarning, export, farm
from gpumorph.cli import main
from gpumorph.errors import UsageError
from gpumorph.export import animation, format_frames, parse_frames, remove_stale_temporaries, write_png

COUNT = 12
SIZE = "64x48"


# --- frame specs -------------------------------------------------------------------------------


@st.composite
def frame_specs(draw):
    """(count, spec text, the frames it names) with every part inside [0, count)."""
    count = draw(st.integers(1, 300))
    parts, expected = [], set()
    for _ in range(draw(st.integers(1, 6))):
        first = draw(st.integers(0, count - 1))
        kind = draw(st.sampled_from(["single", "range", "step"]))
        if kind == "single":
            parts.append(str(first))
            expected.add(first)
            continue
        last = draw(st.integers(first, count - 1))
        separator = draw(st.sampled_from(["-", "..", " - ", " .. "]))
        text = f"{first}{separator}{last}"
        step = 1
        if kind == "step":
            step = draw(st.integers(1, count + 2))
            text += draw(st.sampled_from([":", " : "])) + str(step)
        parts.append(text)
        expected.update(range(first, last + 1, step))
    joiner = draw(st.sampled_from([",", ", ", " ,"]))
    return count, joiner.join(parts), sorted(expected)


@settings(max_examples=200, deadline=None)
@given(frame_specs())
def test_frame_specs_name_exactly_their_frames(case):
    count, text, expected = case
    frames = parse_frames(text, count)
    assert frames == expected
    assert all(0 <= k < count for k in frames)
    # The canonical spec names the same frames.
    assert parse_frames(format_frames(frames), count) == frames


@settings(max_examples=200, deadline=None)
@given(st.sets(st.integers(0, 499), min_size=1))
def test_format_then_parse_round_trips(indices):
    text = format_frames(indices)
    assert parse_frames(text, 500) == sorted(indices)
    assert len(text.split(",")) == 1 + sum(b != a + 1 for a, b in zip(sorted(indices), sorted(indices)[1:]))


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 100), st.integers(0, 100), st.integers(0, 50))
def test_a_frame_past_the_last_is_an_error(count, first, extra):
    last = count + extra  # always past the last frame, count - 1
    first = min(first, last)
    for text in (str(last), f"{first}-{last}", f"{first}..{last}:3", f"0,{first}-{last}"):
        with pytest.raises(UsageError, match=f"past the last frame, {count - 1} \\(count {count}\\)"):
            parse_frames(text, count)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from("0123456789-.:, x#١"), max_size=12))
def test_any_text_parses_or_is_a_usage_error(text):
    try:
        frames = parse_frames(text, 50)
    except UsageError:
        return
    assert frames == sorted(set(frames)) and all(0 <= k < 50 for k in frames)


def test_frame_spec_forms_and_errors():
    assert parse_frames("0-10:5", 11) == [0, 5, 10]  # inclusive: the end is a frame
    assert parse_frames("1..9:4", 10) == [1, 5, 9]
    assert parse_frames("0-9:4", 10) == [0, 4, 8]
    assert parse_frames("3-3,3,2..3", 4) == [2, 3]
    assert parse_frames(" 7 ", 8) == [7]
    for text, message in [
        ("", "empty"),
        ("1,,2", "is not a frame"),
        ("-3", "is not a frame"),
        ("3-", "is not a frame"),
        ("1:2", "is not a frame"),
        ("1-2-3", "is not a frame"),
        ("0x10", "is not a frame"),
        ("١", "is not a frame"),  # only ASCII digits
        ("5-2", "runs backwards"),
        ("1-5:0", "step must be at least 1"),
    ]:
        with pytest.raises(UsageError, match=message):
            parse_frames(text, 10)
    assert format_frames([5, 0, 1, 2, 9, 8]) == "0-2,5,8-9" and format_frames([]) == ""


def test_chunks():
    assert farm.chunk_frames([0, 1, 2, 5, 6], 2) == [[0, 1], [2, 5], [6]]
    assert farm.chunk_frames([], 8) == []
    with pytest.raises(UsageError, match="chunk size 0"):
        farm.chunk_frames([1], 0)


# --- PNG files ---------------------------------------------------------------------------------


def _png_chunks(data: bytes) -> list[bytes]:
    chunks, offset = [], 8
    while offset < len(data):
        length = int.from_bytes(data[offset : offset + 4], "big")
        chunks.append(data[offset + 4 : offset + 8])
        offset += 12 + length
    return chunks


def test_png_bytes_depend_only_on_the_image(tmp_path):
    image = np.random.default_rng(5).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    write_png(tmp_path / "a.png", image)
    write_png(tmp_path / "b.png", image)
    a, b = (tmp_path / "a.png").read_bytes(), (tmp_path / "b.png").read_bytes()
    assert a == b
    assert _png_chunks(a) == [b"IHDR", b"IDAT", b"IEND"]  # no tIME, tEXt, ...
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(tmp_path / "a.png").st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temporaries_of_dead_processes_go(tmp_path):
    host = export.host_tag()
    dead = _dead_pid()
    names = {
        "dead": f".f_0001.png.{host}.{dead}.abc123.tmp",
        "live": f".f_0001.png.{host}.{os.getpid()}.abc123.tmp",
        "other host": f".f_0001.png.elsewhere.{dead}.abc123.tmp",
        "other frame": f".f_0002.png.{host}.{dead}.abc123.tmp",
        "not ours": ".f_0001.png.tmp",
    }
    for name in names.values():
        (tmp_path / name).write_bytes(b"partial")
    removed = remove_stale_temporaries([tmp_path / "f_0001.png", tmp_path / "missing" / "f_0001.png"])
    assert removed == [str(tmp_path / names["dead"])]
    assert sorted(os.listdir(tmp_path)) == sorted(name for key, name in names.items() if key != "dead")


# --- the command line: plans, exit codes, logs -------------------------------------------------


def render_args(pair_npz, output, *extra):
    return ["render", str(pair_npz), "-o", str(output), "--count", str(COUNT), "--size", SIZE,
            "--device", "cpu", "--gl-backend", "egl", *map(str, extra)]


@pytest.fixture(scope="module")
def reference(pair_npz, tmp_path_factory):
    """The frames of one uninterrupted one-process run: {name: bytes}."""
    folder = tmp_path_factory.mktemp("reference")
    assert main(render_args(pair_npz, folder / "f_####.png")) == 0
    frames = {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder))}
    assert len(frames) == COUNT
    return frames


def frames_in(folder) -> dict:
    return {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder)) if not name.startswith(".")}


def temporaries_in(folder) -> list:
    return sorted(name for name in os.listdir(folder) if name.endswith(".tmp"))


def test_dry_run_prints_the_plan_and_renders_nothing(pair_npz, tmp_path, capsys, monkeypatch):
    out = tmp_path / "frames" / "f_####.png"
    out.parent.mkdir()
    write_png(out.parent / "f_0002.png", np.zeros((48, 64, 3), np.uint8))

    def no_context(*args, **kwargs):
        raise AssertionError("a dry run makes no OpenGL context")

    monkeypatch.setattr(animation, "create_context", no_context)
    assert main(render_args(pair_npz, out, "--frames", "0-4:2,7", "--dry-run")) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["requested"] == 4 and plan["render"] == 3 and plan["skip"] == 1 and plan["count"] == COUNT
    assert [(f["frame"], f["action"]) for f in plan["frames"]] == [(0, "render"), (2, "skip"), (4, "render"),
                                                                   (7, "render")]
    assert plan["frames"][1]["path"] == str(out.parent / "f_0002.png")
    assert plan["frames"][3]["t"] == pytest.approx(7 / (COUNT - 1))
    assert os.listdir(out.parent) == ["f_0002.png"]
    assert main(render_args(pair_npz, out, "--dry-run", "--overwrite", "--workers", "2", "--chunk-size", "5")) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["render"] == COUNT and plan["chunks"] == [[0, 1, 2, 3, 4], [5, 6, 7, 8, 9], [10, 11]]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--frames", "3-12"], "frame 12 in '3-12' is past the last frame, 11"),
        (["--frames", "x"], "is not a frame"),
        (["--frames", "9-3", "--dry-run"], "runs backwards"),
        (["--size", "big"], "size 'big'"),
    ],
)
def test_bad_usage_is_exit_2_with_the_reason(pair_npz, tmp_path, capsys, extra, message):
    assert main(render_args(pair_npz, tmp_path / "f_####.png", *extra)) == 2
    assert message in capsys.readouterr().err
    assert not os.listdir(tmp_path)


def test_frames_of_a_video_are_a_usage_error(pair_npz, tmp_path, capsys):
    assert main(render_args(pair_npz, tmp_path / "out.mp4", "--frames", "0-3")) == 2
    assert "PNG sequence" in capsys.readouterr().err


def test_exit_codes_and_json_log(pair_npz, tmp_path, capsys, reference):
    out = tmp_path / "f_####.png"
    (tmp_path / "f_0005.png").mkdir()  # frame 5 cannot be written
    assert main(render_args(pair_npz, out, "--frames", "0-7", "--log-format", "json")) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = [json.loads(line) for line in captured.err.splitlines() if line.startswith("{")]
    frames, summary = lines[:-1], lines[-1]
    assert sorted(f["frame"] for f in frames) == list(range(8))
    for record in frames:
        assert {"frame", "t", "path", "seconds", "skipped"} <= set(record) and record["event"] == "frame"
        assert record["t"] == pytest.approx(record["frame"] / (COUNT - 1))
    failed = [f for f in frames if f["status"] == "failed"]
    assert [f["frame"] for f in failed] == [5] and "f_0005.png" in failed[0]["error"]
    assert summary["event"] == "summary" and summary["failed"] == [5] and summary["exit_code"] == 1
    assert summary["rendered"] == 7 and summary["requested"] == 8
    assert temporaries_in(tmp_path) == []

    # Re-running skips what is there and fails the same frame again (listed, exit 1).
    os.rmdir(tmp_path / "f_0005.png")
    assert main(render_args(pair_npz, out, "--log-format", "json")) == 0
    lines = [json.loads(line) for line in capsys.readouterr().err.splitlines() if line.startswith("{")]
    skipped = sorted(f["frame"] for f in lines[:-1] if f["skipped"])
    assert skipped == [0, 1, 2, 3, 4, 6, 7] and all(f["seconds"] == 0 for f in lines[:-1] if f["skipped"])
    assert lines[-1]["rendered"] == 5 and lines[-1]["skipped"] == 7 and lines[-1]["exit_code"] == 0
    assert frames_in(tmp_path) == reference

    # Human format: the failed frames are listed on stderr.
    (tmp_path / "g_0003.png").mkdir()
    assert main(render_args(pair_npz, tmp_path / "g_####.png", "--frames", "2-3")) == 1
    captured = capsys.readouterr()
    assert "1 FAILED" in captured.out and "frame 3" in captured.err and "1 of 2 frames (3)" in captured.err


# --- interruptions: SIGKILL, SIGTERM, SIGINT ----------------------------------------------------

# The CLI with slow renames: a kill lands while a frame's temporary file exists.
SLOW_CLI = """
import os, sys, time
replace = os.replace
def slow_replace(src, dst, **kwargs):
    if str(src).endswith(".tmp"):
        time.sleep(float(os.environ["DELAY"]))
    return replace(src, dst, **kwargs)
os.replace = slow_replace
from gpumorph.cli import main
sys.exit(main(sys.argv[1:]))
"""


def start_slow_cli(args, delay=0.4):
    # one frame in flight at a time, however many cores
    env = dict(os.environ, DELAY=str(delay), GPUMORPH_PNG_WORKERS="1")
    return subprocess.Popen([sys.executable, "-c", SLOW_CLI, *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(condition, process=None, timeout=120):
    deadline = time.monotonic() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(f"the process ended early: {process.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.01)


def assert_frames_decode(folder):
    for name, data in frames_in(folder).items():
        image = iio.imread(data, extension=".png")
        assert image.shape == (48, 64, 3), name


def test_sigkill_mid_frame_leaves_no_partial_frame_and_a_rerun_finishes(pair_npz, tmp_path, reference):
    args = render_args(pair_npz, tmp_path / "f_####.png")
    process = start_slow_cli(args)
    wait_for(lambda: frames_in(tmp_path) and temporaries_in(tmp_path), process)
    process.kill()
    process.communicate()
    stale = temporaries_in(tmp_path)
    done = frames_in(tmp_path)
    assert stale and 0 < len(done) < COUNT
    assert_frames_decode(tmp_path)
    assert all(reference[name] == data for name, data in done.items())

    # The same command again: the dead run's temporary files go, the missing frames come.
    result = subprocess.run([sys.executable, "-m", "gpumorph", *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"{len(done)} already there" in result.stdout
    assert temporaries_in(tmp_path) == []
    assert frames_in(tmp_path) == reference


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_cleanly(pair_npz, tmp_path, reference, signum, code):
    args = render_args(pair_npz, tmp_path / "f_####.png")
    process = start_slow_cli(args)
    wait_for(lambda: frames_in(tmp_path) and temporaries_in(tmp_path), process)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code, err
    assert f"interrupted by {signal.Signals(signum).name}" in err and "Traceback" not in err
    assert temporaries_in(tmp_path) == []
    done = frames_in(tmp_path)
    assert 0 < len(done) < COUNT and all(reference[name] == data for name, data in done.items())


# --- Dask workers ------------------------------------------------------------------------------


def test_workers_need_the_farm_extra(pair_npz, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    assert main(render_args(pair_npz, tmp_path / "f_####.png", "--workers", "2")) == 2
    assert "pip install 'gpumorph[farm]'" in capsys.readouterr().err
    assert main(render_args(pair_npz, tmp_path / "out.gif", "--workers", "2")) == 2
    assert "PNG frame sequences" in capsys.readouterr().err


def test_one_gpu_per_worker(monkeypatch):
    import warp as wp

    job = {"device": "auto", "gl_device": None, "pin_by_slot": True}
    monkeypatch.delenv(farm.DEVICE_VARIABLE, raising=False)
    monkeypatch.delenv(farm.GL_DEVICE_VARIABLE, raising=False)
    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 3)
    for slot, expected in [(0, ("cuda:0", 0)), (1, ("cuda:1", 1)), (4, ("cuda:1", 1)), (5, ("cuda:2", 2))]:
        assert farm.worker_devices(job, slot=slot) == expected
    assert farm.worker_devices(dict(job, pin_by_slot=False), slot=5) == ("cuda:0", None)
    assert farm.worker_devices(dict(job, device="cuda:2", gl_device=2), slot=5) == ("cuda:2", 2)
    monkeypatch.setenv(farm.DEVICE_VARIABLE, "cuda:1")
    monkeypatch.setenv(farm.GL_DEVICE_VARIABLE, "1")
    assert farm.worker_devices(job, slot=5) == ("cuda:1", 1)
    monkeypatch.delenv(farm.DEVICE_VARIABLE)
    monkeypatch.delenv(farm.GL_DEVICE_VARIABLE)
    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 0)
    assert farm.worker_devices(job, slot=5) == ("cpu", None)  # CPU machines: cpu and llvmpipe everywhere


def test_cli_workers_render_the_same_files(pair_npz, tmp_path, reference):
    pytest.importorskip("distributed")
    args = render_args(pair_npz, tmp_path / "f_####.png", "--workers", "2", "--chunk-size", "3",
                       "--log-format", "json")
    result = subprocess.run([sys.executable, "-m", "gpumorph", *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stderr.splitlines()]  # JSON only: no Dask, Warp or tqdm lines
    assert sorted(f["frame"] for f in lines[:-1]) == list(range(COUNT))
    assert lines[-1]["chunks"] == 4 and lines[-1]["workers"] == 2 and lines[-1]["exit_code"] == 0
    assert frames_in(tmp_path) == reference
    # Nothing left to do: a re-run skips every frame and starts no cluster.
    result = subprocess.run([sys.executable, "-m", "gpumorph", *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and json.loads(result.stderr.splitlines()[-1])["skipped"] == COUNT


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, memory_limit=0,
                                  scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}) as cluster:
        with distributed.Client(cluster) as client:
            yield client


def _builds(dask_worker=None):
    return farm.worker_state().builds


def _slow_renames(delay, dask_worker=None):
    # In a worker process: frames take `delay` seconds to be renamed into place.
    import os
    import time

    original = getattr(os, "_gpumorph_replace", os.replace)
    os._gpumorph_replace = original

    def slow_replace(src, dst, **kwargs):
        if str(src).endswith(".tmp"):
            time.sleep(delay)
        return original(src, dst, **kwargs)

    os.replace = slow_replace if delay else original


FARM_OPTIONS = {"count": COUNT, "size": (64, 48), "device": "cpu", "gl_backend": "egl"}


def test_a_client_renders_the_same_files_with_one_morph_per_worker(client, pair_npz, tmp_path, reference):
    from gpumorph.mesh import MeshPair

    before = client.run(_builds)
    seen = []
    summary = farm.render_farm(MeshPair.load(pair_npz), tmp_path / "f_####.png", client=client, chunk_size=2,
                               on_frame=seen.append, **FARM_OPTIONS)
    assert summary["failed"] == [] and summary["frames"] == COUNT and summary["chunks"] == 6
    assert frames_in(tmp_path) == reference
    assert sorted(r["frame"] for r in seen) == list(range(COUNT)) and {r["worker"] for r in seen} <= {"0", "1"}
    after = client.run(_builds)
    # Twelve chunks (6 to measure the view, 6 to render), one Morph per worker process.
    assert all(after[address] - before[address] <= 1 for address in after)
    assert sum(after.values()) - sum(before.values()) >= 1


def test_a_farm_summary_gives_the_msaa_samples_its_workers_drew_with(client, pair_npz, tmp_path, gl_context,
                                                                     capsys):
    from gpumorph.render import msaa_samples

    most = msaa_samples(gl_context("egl"), 1 << 20)
    options = dict(FARM_OPTIONS, samples=4 * most)
    summary = farm.render_farm({"paths": [str(pair_npz)]}, tmp_path / "f_####.png", client=client, chunk_size=4,
                               **options)
    assert summary["frames"] == COUNT and summary["samples"] == most  # not the count asked
    again = farm.render_farm({"paths": [str(pair_npz)]}, tmp_path / "f_####.png", client=client, chunk_size=4,
                             **options)
    assert again["skipped"] == COUNT and again["samples"] == 0  # none drew, as in one process
    # the command line says so, as for one process
    out = tmp_path / "cli" / "f_####.png"
    assert main(render_args(pair_npz, out, "--scheduler", client.scheduler.address, "--samples", 4 * most)) == 0
    assert (f"gpumorph: note: the frames drew with {most} MSAA samples, not the {4 * most} asked ({most} is the "
            "most a worker's GL device offers)") in capsys.readouterr().err


def test_a_killed_worker_does_not_change_the_result(client, pair_npz, tmp_path, reference):
    client.run(_slow_renames, 0.25)
    outcome = []
    job = threading.Thread(target=lambda: outcome.append(farm.render_farm(
        {"paths": [str(pair_npz)]}, tmp_path / "f_####.png", client=client, chunk_size=2, **FARM_OPTIONS)))
    try:
        job.start()
        wait_for(lambda: frames_in(tmp_path) and temporaries_in(tmp_path))
        busy = [address for address, keys in client.processing().items() if keys]
        pids = client.run(os.getpid)
        os.kill(pids[busy[0]], signal.SIGKILL)
        job.join(timeout=240)
    finally:
        client.run(_slow_renames, 0)
    assert not job.is_alive() and outcome, "the job did not finish"
    summary = outcome[0]
    assert summary["failed"] == [], summary["failed"]
    assert frames_in(tmp_path) == reference
    assert temporaries_in(tmp_path) == []


def test_cli_on_a_running_scheduler(client, pair_npz, tmp_path, reference):
    address = client.scheduler.address
    args = render_args(pair_npz, tmp_path / "f_####.png", "--scheduler", address, "--chunk-size", "5")
    result = subprocess.run([sys.executable, "-m", "gpumorph", *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"rendered {COUNT} frames (64x48)")
    assert frames_in(tmp_path) == reference


def _slow_bounds(delay, dask_worker=None):
    # In a worker process: measuring the frames' boxes takes `delay` seconds more.
    import time

    from gpumorph.farm import worker

    original = getattr(worker, "_gpumorph_frame_bounds", worker.frame_bounds)
    worker._gpumorph_frame_bounds = original

    def slow_bounds(*args, **kwargs):
        time.sleep(delay)
        return original(*args, **kwargs)

    worker.frame_bounds = slow_bounds if delay else original


@pytest.mark.parametrize("phase", ["measuring the view", "rendering"])
def test_a_signal_stops_a_farm_client_cleanly(client, pair_npz, tmp_path, phase):
    # The client waits on Dask's futures: a signal there is one line and 143, not the tracebacks
    # of Dask's own tasks left failing on its event loop.
    slow = (_slow_bounds, 1.0) if phase == "measuring the view" else (_slow_renames, 0.3)
    client.run(*slow)
    try:
        args = render_args(pair_npz, tmp_path / "f_####.png", "--scheduler", client.scheduler.address,
                           "--chunk-size", "2")
        process = subprocess.Popen([sys.executable, "-m", "gpumorph", *args], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        task = "bounds_task" if phase == "measuring the view" else "render_task"
        wait_for(lambda: any(task in str(key) for keys in client.processing().values() for key in keys), process)
        time.sleep(0.3)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        client.run(slow[0], 0)
    assert process.returncode == 143, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err and "never retrieved" not in err, err
    assert "chunks already running on the workers still write theirs" in err
    # The client cancelled its chunks: the scheduler is soon left with nothing to do, a chunk
    # already running finishes its frames (its temporary files renamed into place; the
    # scheduler may forget it first), and the frames on disk are at least those it counted.
    wait_for(lambda: not any(client.processing().values()) and temporaries_in(tmp_path) == [], timeout=30)
    done = int(re.search(r"\((\d+) frames finished", err).group(1))
    assert len(frames_in(tmp_path)) >= done


def _descendants(pid):
    children = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(child) for child in children] + [grand for child in children for grand in _descendants(child)]


def _running(pid):
    # A zombie is gone too: in a container, nothing may reap the orphans.
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_signal_closes_the_local_cluster(pair_npz, tmp_path):
    pytest.importorskip("distributed")
    args = render_args(pair_npz, tmp_path / "f_####.png", "--workers", "1", "--chunk-size", "2", "--count", "5000")
    process = subprocess.Popen([sys.executable, "-m", "gpumorph", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    wait_for(lambda: len(frames_in(tmp_path)) >= 2, process)
    cluster = _descendants(process.pid)
    assert cluster, "no worker processes"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143 and "interrupted by SIGTERM" in err and "Traceback" not in err, err
    wait_for(lambda: not any(map(_running, cluster)), timeout=30)


def test_unconverged_frames_on_workers_fail_and_their_warnings_reach_the_client(client, pair_npz, tmp_path):
    options = {"solver": "cg", "solver_options": {"max_iter": 1}}
    with pytest.warns(SolverWarning) as caught:
        summary = farm.render_farm({"paths": [str(pair_npz)]}, tmp_path / "f_####.png", client=client, chunk_size=2,
                                   frames="0-3", morph_options=options, **FARM_OPTIONS)
    assert any("did not converge" in str(warning.message) for warning in caught)
    assert [r["frame"] for r in summary["failed"]] == [0, 1, 2, 3] and summary["unconverged"] == [0, 1, 2, 3]
    assert all(r["converged"] is False for r in summary["failed"]) and frames_in(tmp_path) == {}
    summary = farm.render_farm({"paths": [str(pair_npz)]}, tmp_path / "f_####.png", client=client, chunk_size=2,
                               frames="0-3", morph_options=options, allow_unconverged=True, **FARM_OPTIONS)
    assert summary["failed"] == [] and summary["unconverged"] == [0, 1, 2, 3] and len(frames_in(tmp_path)) == 4


def test_a_long_jobs_view_on_workers_is_the_one_process_view(client, pair_npz, tmp_path, capsys):
    # 300 frames: the view fits the 257 frames of export.view_frames, on the workers as in one process
    summary = farm.render_farm({"paths": [str(pair_npz)]}, tmp_path / "farm" / "f_####.png", client=client,
                               chunk_size=64, frames="0-1,299", **dict(FARM_OPTIONS, count=300))
    assert summary["failed"] == [] and summary["frames"] == 3
    args = ["render", str(pair_npz), "-o", str(tmp_path / "one" / "f_####.png"), "--count", "300", "--frames",
            "0-1,299", "--size", SIZE, "--device", "cpu", "--gl-backend", "egl", "--log-format", "json"]
    assert main(args) == 0
    assert json.loads(capsys.readouterr().err.splitlines()[-1])["view"] == list(summary["view"])
    assert frames_in(tmp_path / "farm") == frames_in(tmp_path / "one")
