"""Atomic output files: a file is written under a temporary name in its own folder and renamed
into place, so a file under its final name is complete. Temporary names say which host and
process wrote them, so that a later run can remove those of processes that died. An output's
place is checked before any work (:func:`check_output_path`)."""
from __future__ import annotations

import contextlib
import os
import re
import socket
import tempfile

from gpumorph.errors import UsageError
from gpumorph.signals import held_signals

__all__ = [
    "TEMPORARY_SUFFIX",
    "check_output_path",
    "host_tag",
    "mark_written",
    "open_temporary",
    "remove_quietly",
    "remove_stale_temporaries",
    "replaced_atomically",
    "temporary_prefix",
    "write_atomically",
    "written_whole",
]

# A temporary file ends in .tmp, or .tmp.<kind> for videos (ffmpeg picks the format by it).
TEMPORARY_SUFFIX = ".tmp"
_VIDEO_KINDS = ("mp4", "gif")
# mkstemp makes 0600 files; outputs get the mode that open() would give them.
_UMASK = os.umask(0)
os.umask(_UMASK)


def host_tag() -> str:
    """This host's name as temporary file names carry it (letters, digits and dashes)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host"


def temporary_prefix(path) -> str:
    """``.<file name>.<host>.<pid>.``: the start of this process's temporary names for ``path``.

    A later run can tell whose a temporary file was, and whether that process still lives.
    """
    return f".{os.path.basename(os.fspath(path))}.{host_tag()}.{os.getpid()}."


def open_temporary(path, kind: str | None = None):
    """(handle, temporary path): a new temporary file for ``path`` beside it, open for binary
    writing (``<prefix><random>.tmp``, or ``.tmp.<kind>`` for a video kind), with the mode
    open() would give a new file."""
    path = os.fspath(path)
    suffix = TEMPORARY_SUFFIX if kind is None else f"{TEMPORARY_SUFFIX}.{kind}"
    made = []  # (descriptor, name, file) as far as they exist
    try:
        # an interruption between the file's creation and the return of its name left it behind:
        # it is held to the section's end, where the file is removed again
        with held_signals():
            made += tempfile.mkstemp(prefix=temporary_prefix(path), suffix=suffix, dir=os.path.dirname(path) or ".")
            os.fchmod(made[0], 0o666 & ~_UMASK)
            made.append(os.fdopen(made[0], "wb"))
    except BaseException:
        if len(made) == 3:
            made[2].close()
        elif made:
            os.close(made[0])
        if made:
            remove_quietly(made[1])
        raise
    return made[2], made[1]


def check_output_path(path, *, make_folders: bool = False, touch: bool = True) -> None:
    """A UsageError that says what is wrong unless a file can be written at ``path``: it is not
    a folder, and its folder exists (with ``make_folders``: or can be made) and takes a new file.

    Nothing is left behind: the test is one of our temporary files made and removed in the
    folder, or in the nearest folder that exists where the folder is still to be made
    (permissions alone do not tell, e.g. on read-only or special file systems); with
    ``touch=False`` (a dry run) the folder's permissions stand for the test."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise UsageError(f"output {path!r} is a folder: give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    existing = folder
    while not os.path.exists(existing) and os.path.dirname(existing) != existing:
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise UsageError(f"output {path!r}: {existing} is a file, not a folder")
    if existing != folder and not make_folders:
        raise UsageError(f"output {path!r}: folder {folder} does not exist")
    if not touch:
        if not os.access(existing, os.W_OK | os.X_OK):
            raise UsageError(f"output {path!r}: folder {existing} is not writable")
        return
    with held_signals():  # the probe is made and removed whole, or not at all
        try:
            descriptor, probe = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=TEMPORARY_SUFFIX, dir=existing)
        except OSError as error:
            raise UsageError(f"output {path!r}: cannot write in folder {existing}: {error.strerror or error}") from None
        os.close(descriptor)
        remove_quietly(probe)


# The outputs this process has put in place whole (a video renamed to its final name): a signal
# that arrives after that stops nothing that is left to do, and the run says so. A run clears
# its output's entry as it starts (cli/commands.py), so an earlier run's does not answer for it.
_WRITTEN: set[str] = set()


def mark_written(path, whole: bool = True) -> None:
    """Record that ``path`` is in place, whole (call in the held section of its os.replace), or
    with ``whole=False`` that a new writing of it has begun (it is not, yet)."""
    name = os.path.abspath(os.fspath(path))
    if whole:
        _WRITTEN.add(name)
    else:
        _WRITTEN.discard(name)


def written_whole(path) -> bool:
    """Whether this process put ``path`` in place whole (:func:`mark_written`)."""
    return os.path.abspath(os.fspath(path)) in _WRITTEN


def remove_quietly(path) -> None:
    """Remove ``path`` if it is there (cleanup after a failure: its own error is the one to report)."""
    try:
        os.unlink(path)
    except OSError:
        pass


def write_atomically(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``:
    a crash or a kill mid-write never leaves a truncated file under the final name."""
    path = os.fspath(path)
    handle, temporary = open_temporary(path)
    try:
        with handle:
            handle.write(data)
        os.replace(temporary, path)
    except BaseException:
        remove_quietly(temporary)
        raise


@contextlib.contextmanager
def replaced_atomically(path, kind: str | None = None):
    """Yield a new temporary path beside ``path`` (ending in ``.tmp``, or ``.tmp.<kind>`` for a
    writer that picks its format by the name) for the block to write; renamed to ``path`` when
    the block ends, removed when it raises."""
    path = os.fspath(path)
    handle, temporary = open_temporary(path, kind)
    try:
        handle.close()  # inside: a signal raised once close returns must not leave the file
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        remove_quietly(temporary)
        raise


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(paths) -> list[str]:
    """Remove the temporary files that dead processes of this host left for these paths.

    A run killed with SIGKILL cannot clean up; the next run that renders the same frames does.
    Temporary files of live processes (another farm task writing the same frame) and of other
    hosts are left alone. Returns the removed paths.
    """
    wanted: dict[str, set[str]] = {}
    for path in paths:
        path = os.fspath(path)
        wanted.setdefault(os.path.dirname(path) or ".", set()).add(os.path.basename(path))
    host = host_tag()
    suffixes = (TEMPORARY_SUFFIX, *(f"{TEMPORARY_SUFFIX}.{kind}" for kind in _VIDEO_KINDS))
    removed = []
    for folder, names in wanted.items():
        try:
            entries = os.listdir(folder)
        except OSError:
            continue
        for entry in entries:
            suffix = next((end for end in suffixes if entry.endswith(end)), None)
            if not entry.startswith(".") or suffix is None:
                continue
            parts = entry[1 : -len(suffix)].rsplit(".", 3)
            if len(parts) != 4 or parts[0] not in names or parts[1] != host or not parts[2].isdigit():
                continue
            if _process_alive(int(parts[2])):
                continue
            try:
                os.unlink(os.path.join(folder, entry))
            except OSError:
                continue
            removed.append(os.path.join(folder, entry))
    return removed
