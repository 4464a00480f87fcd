"""SIGINT and SIGTERM as an exception in the main thread, held back through sections that
wait on other threads.

Python runs a signal handler between two bytecodes of the main thread, so an exception it
raises can land anywhere, also half-way through a lock's bookkeeping inside a thread pool's
future or queue. The lock is then left in a state that its release refuses ("cannot release
un-acquired lock"), and that error, not the interruption, reaches the user. Code that waits on
threads runs inside :func:`held_signals`; an interruption arriving there is raised when the
section ends.

An exception raised while a finalizer (``__del__``) runs is printed by Python as "Exception
ignored" and dropped, and the run would go on as if no signal had come: :func:`in_finalizer`
tells a handler so, and the handler tries again a moment later.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import signal
import threading

__all__ = ["Interrupted", "held_signals", "in_finalizer", "interrupt", "result_of"]


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived: the run stops, cleans up its temporary files, exits 128 + signal."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


_held = {"depth": 0, "signum": None}  # the main thread's open held sections, and a signal they hold


def interrupt(signum: int) -> None:
    """A signal handler's step (main thread): raise Interrupted now, or, inside a held section,
    once the outermost one ends."""
    if _held["depth"]:
        _held["signum"] = int(signum)
        return
    raise Interrupted(signum)


def in_finalizer(frame) -> bool:
    """Whether ``frame`` (a signal handler's second argument) runs inside a ``__del__``, where
    Python drops any exception raised (the interrupted code's callers are its f_back chain)."""
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


@contextlib.contextmanager
def held_signals():
    """Inside, in the main thread, an interruption (:func:`interrupt`) waits for the section to
    end and is raised then. Elsewhere a no-op: signals reach the main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _held["depth"] += 1
    try:
        yield
    finally:
        _held["depth"] -= 1
        if not _held["depth"] and _held["signum"] is not None:
            signum, _held["signum"] = _held["signum"], None
            raise Interrupted(signum)


def result_of(future: concurrent.futures.Future, step: float = 0.5):
    """``future.result()``, waited for in held sections of at most ``step`` seconds, so that an
    interruption is raised between them even while the thread it waits on hangs."""
    while True:
        with held_signals():
            try:
                return future.result(timeout=step)
            except concurrent.futures.TimeoutError:
                pass
