"""Warp's start-up stays off stdout and stderr unless asked for."""
import os
import subprocess
import sys

from gpumorph.devices import VERBOSE_VARIABLE, default_device, startup_messages

START = "from gpumorph.devices import init_quiet; init_quiet(); import warp as wp; print(len(wp.get_devices()))"


def _run(env_extra):
    env = {k: v for k, v in os.environ.items() if k != VERBOSE_VARIABLE}
    env.update(env_extra)
    return subprocess.run([sys.executable, "-c", START], capture_output=True, text=True, env=env, timeout=120)


def test_warp_start_up_prints_nothing_but_keeps_what_it_said():
    quiet = _run({})
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout.strip().isdigit() and quiet.stderr == ""
    verbose = _run({VERBOSE_VARIABLE: "1"})
    assert verbose.returncode == 0
    # what this process's own start-up kept is what a verbose start shows
    for message in startup_messages():
        assert message in verbose.stderr


def test_default_device_is_a_warp_device():
    import warp as wp

    assert default_device() == ("cuda:0" if wp.is_cuda_available() else "cpu")
