"""Warp start-up in one place: quiet (no greeting on stdout, which `check --json` owns)."""
from __future__ import annotations

import warp as wp


def init_quiet() -> None:
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    else:  # Warp releases before log levels
        wp.config.quiet = True
    wp.init()
