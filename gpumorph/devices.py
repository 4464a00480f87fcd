"""Warp start-up and the default device, in one place: quiet (no greeting on stdout, which
`check --json` owns, and no driver notes on stderr, which JSON logs own)."""
from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

VERBOSE_VARIABLE = "GPUMORPH_VERBOSE"
_startup: list[str] = []  # what Warp printed while starting, for `startup_messages`
_started = False


def init_quiet() -> None:
    """wp.init() without its output: the greeting is off, and what the native library writes to
    stderr while it loads (e.g. "could not find the CUDA driver" on CPU machines) is kept for
    `startup_messages()`, or passed through when GPUMORPH_VERBOSE=1."""
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    else:  # Warp releases before log levels
        wp.config.quiet = True
    global _started
    if _started:
        return
    _started = True
    if os.environ.get(VERBOSE_VARIABLE) == "1":
        wp.init()
        return
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to redirect (a closed descriptor): nothing to keep quiet
        wp.init()
        return
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        text = captured.read().decode(errors="replace").strip()
    if text:
        _startup.append(text)


def startup_messages() -> list[str]:
    """What Warp wrote to stderr while init_quiet started it (empty when nothing, or verbose)."""
    return list(_startup)


def default_device() -> str:
    """cuda:0 where Warp finds a CUDA device, else cpu."""
    init_quiet()
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def host_device() -> str:
    """For small work beside the GPU's (the farm client's checks): Warp's CPU device where it
    can compile kernels (its warp-clang library is there), else default_device()."""
    init_quiet()
    return "cpu" if wp.is_cpu_available() else default_device()


def checked_device(device) -> str:
    """The Warp device of a constructor's ``device`` argument, as a string: None picks
    default_device(); otherwise a device name ('cpu', 'cuda:0') or a wp.Device that Warp has
    here. ValueError naming what came and what Warp found, not Warp's bare "Invalid device
    identifier" (a CUDA name is refused without asking Warp where it has no CUDA: asked, its
    native library prints its own errors on stderr)."""
    init_quiet()
    if device is None:
        return default_device()
    if not isinstance(device, (str, wp.Device)):
        raise TypeError(f"device must be a Warp device name such as 'cpu' or 'cuda:0', or a wp.Device, "
                        f"got {device!r} ({type(device).__name__})")
    try:
        if str(device).startswith("cuda") and not wp.is_cuda_available():
            raise ValueError("no CUDA")
        return str(wp.get_device(device))
    except (RuntimeError, ValueError):
        found = ", ".join(str(d) for d in wp.get_devices())
        raise ValueError(f"device {str(device)!r} is not available (Warp found: {found})") from None
