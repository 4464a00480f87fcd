"""Issue 13, trust: work and memory bounded by the frames asked for, one line and exit 2 for bad
input before any work, outputs that never surprise, and logs that are what they say."""
import json
import os
import subprocess
import sys

import pytest
import warp as wp

from gpumorph import gallery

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


@pytest.fixture(scope="module")
def pair_npz(tmp_path_factory):
    path = tmp_path_factory.mktemp("pair") / "spiral.npz"
    gallery.example("spiral", 300).save(path)
    return path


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
