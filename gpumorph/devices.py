"""Warp start-up and the default device, in one place: quiet (no greeting on stdout, which
`check --json` owns)."""
from __future__ import annotations

import warp as wp


def init_quiet() -> None:
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    else:  # Warp releases before log levels
        wp.config.quiet = True
    wp.init()


def default_device() -> str:
    """cuda:0 where Warp finds a CUDA device, else cpu."""
    init_quiet()
    return "cuda:0" if wp.is_cuda_available() else "cpu"
