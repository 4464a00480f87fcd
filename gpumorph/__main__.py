"""``python -m gpumorph`` and the ``gpumorph`` command: gpumorph.cli.main, loaded here so that a
Ctrl-C while its imports run (Warp, numpy: a second or more) is one line and exit 130.

SIGINT and SIGTERM raise :class:`gpumorph.signals.Interrupted` from before those imports: with
Python's defaults, SIGTERM ended the process at once, with no line (most of a short command's
run is its imports), and a Ctrl-C that landed in an ``eval`` (``collections.namedtuple`` builds
its classes with one) made Python end by SIGINT after the line, not exit 130. The commands
install their own handlers inside (stop_on_signals). Once the exit code is decided, the signals
are ignored: the interpreter's exit (finalizers, Warp's and the GL driver's clean-up) takes a
while, and a signal then killed a command that had finished, or had stopped already.
"""
import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_pending = []  # a signal that landed in a finalizer while the imports ran (Python drops what it raises there)
_raised = []  # a signal this handler raised while the imports ran


def _stop(signum, frame):
    """SIGINT / SIGTERM where no command handles them: raise Interrupted, unless one is under way."""
    from gpumorph.signals import Interrupted, in_finalizer  # imported before this handler is set

    if isinstance(sys.exc_info()[1], KeyboardInterrupt):
        return  # a second signal while the first one's stop is being reported
    if in_finalizer(frame):
        _pending[:] = [signum]
        return
    _raised[:] = [signum]
    raise Interrupted(signum)


def _interrupted(error: KeyboardInterrupt) -> int:
    """The one line of a run stopped outside the commands' own handling; its exit code."""
    code = getattr(error, "exit_code", 130)
    argv = sys.argv[1:]
    if "--log-format=json" in argv or any(a == "--log-format" and b == "json" for a, b in zip(argv, argv[1:])):
        print('{"event": "error", "error": "interrupted", "message": "", "exit_code": %d}' % code, file=sys.stderr)
    else:
        print("gpumorph: interrupted", file=sys.stderr)
    return code


def _ignore_signals() -> None:
    for number in _SIGNALS:
        signal.signal(number, signal.SIG_IGN)


def _run() -> int:
    try:
        from gpumorph.signals import Interrupted

        for number in _SIGNALS:
            signal.signal(number, _stop)
        from gpumorph.cli import main

        if _pending:
            raise Interrupted(_pending[0])
    except KeyboardInterrupt as error:
        return _interrupted(error)
    except Exception:
        # an extension module's import that the interruption cut short may raise its own error
        # instead (numpy's C import of datetime: "ImportError: PyCapsule_Import could not
        # import module"): that is the interruption, not a broken install
        if not _raised:
            raise
        return _interrupted(Interrupted(_raised[0]))
    return main()


def entry() -> int:
    code = None
    try:
        code = _run()
        _ignore_signals()
    except KeyboardInterrupt as error:  # landed outside main's handling, or just after it returned
        _ignore_signals()
        if code is None:
            code = _interrupted(error)
    return code


if __name__ == "__main__":
    sys.exit(entry())
