"""A run of an animation's frames, the one API of the one-process export and the render farm:
what to render and what to skip, the records of the frames as they finish, the summary at
the end, and stopping cleanly on SIGINT / SIGTERM."""
from __future__ import annotations

import contextlib
import os
import signal
import threading
import time

import numpy as np

from gpumorph.export.frames import FrameTimes, frame_record, frame_template, is_complete, output_kind, plan_frames
from gpumorph.signals import Interrupted, in_finalizer, interrupt

__all__ = ["LOG_FORMATS", "Interrupted", "Run", "start_run", "stop_on_signals", "summary_line", "summary_record"]

# human: a progress bar and a summary line; json: one JSON object per finished frame, then
# summary_record, on stderr
LOG_FORMATS = ("human", "json")

# how long after a signal that landed in a finalizer it is raised again
RETRY_SECONDS = 0.02
# stop_on_signals sections open in this process, and whether one of them has fired: a nested
# section's interruption is being handled by the code around it, and a second signal then must
# not start a second stop (a second line) through the outer section's handler
_SECTIONS = {"depth": 0, "stopping": False}


class Run:
    """The frames of one run, in one process or on a farm.

    times: every frame's t (:class:`FrameTimes`, computed when asked for); plan: :func:`plan_frames` of the requested frames; todo:
    the plan entries to render; records: the :func:`frame_record` of each finished frame, in
    the order they finished (the frames to skip are recorded at the start); template: the PNG
    frame template, or the video's path.
    """

    def __init__(self, output, count: int, frames=None, *, ease: str = "linear", overwrite: bool = False,
                 on_frame=None, times=None):
        self.started = time.perf_counter()
        self.kind = output_kind(output)
        self.times = FrameTimes(count, ease) if times is None else times  # or a keyframe FrameTimeline
        self.count = len(self.times)
        self.template = frame_template(output, self.count) if self.kind == "png" else os.fspath(output)
        self.plan = plan_frames(output, self.count, frames, ease=ease, overwrite=overwrite, times=self.times)
        self.records: list[dict] = []
        self._on_frame = on_frame
        for item in self.plan:
            if item["action"] == "skip":
                self.report(frame_record(item, "skipped"))
        self.todo = [item for item in self.plan if item["action"] == "render"]

    def report(self, record: dict) -> None:
        """Collect a finished frame's record (and pass it to ``on_frame``)."""
        self.records.append(record)
        if self._on_frame is not None:
            self._on_frame(record)

    def summary(self, settings: dict, view, samples: int, renderer: str | None) -> dict:
        """The result of the run: {"frames" (rendered), "requested", "skipped", "failed" (records
        of the frames that failed or are missing after the run), "unconverged" (frames whose
        solve missed its tolerance), "seconds", "frames_per_second", "output", "size", "view",
        "samples", "renderer" (the GL renderer's name, None where none drew here)}."""
        seconds = time.perf_counter() - self.started
        records = self.records
        by_frame = {record["frame"]: record for record in records}
        failed = [record for record in records if record["status"] == "failed"]
        if self.kind == "png":
            # Exit 0 means every requested frame exists: check that, not only what was reported.
            for item in self.plan:
                if item["frame"] not in by_frame or by_frame[item["frame"]]["status"] != "failed":
                    if not is_complete(item["path"]):
                        failed.append(frame_record(item, "failed", error="the frame file is missing after the run"))
        failed.sort(key=lambda record: record["frame"])
        rendered = sum(record["status"] == "rendered" for record in records)
        return {
            "frames": rendered,
            "requested": len(self.plan),
            "skipped": sum(record["status"] == "skipped" for record in records),
            "failed": failed,
            "unconverged": sorted(record["frame"] for record in records if record.get("converged") is False),
            "seconds": seconds,
            "frames_per_second": rendered / seconds if seconds > 0 else float("inf"),
            "output": self.template,
            "size": settings["size"],
            "view": tuple(view) if view is not None else None,
            "samples": samples,
            "renderer": renderer,
        }


def start_run(output, count: int, frames=None, *, ease: str = "linear", overwrite: bool = False,
              on_frame=None, times=None) -> Run:
    """The start of a run, one process or a farm (see :class:`Run`): the plan is made and the
    frames to skip are reported already. times: every frame's t in place of FrameTimes(count, ease)."""
    return Run(output, count, frames, ease=ease, overwrite=overwrite, on_frame=on_frame, times=times)


def summary_line(summary: dict) -> str:
    """One line for people: frames, seconds, frames per second, output."""
    width, height = summary["size"]
    skipped = f", {summary['skipped']} already there" if summary.get("skipped") else ""
    failed = f", {len(summary['failed'])} FAILED" if summary.get("failed") else ""
    unconverged = f", {len(summary['unconverged'])} not converged" if summary.get("unconverged") else ""
    return (
        f"rendered {summary['frames']} frame{'' if summary['frames'] == 1 else 's'}{skipped}{failed}{unconverged} "
        f"({width}x{height}) in "
        f"{summary['seconds']:.2f} s ({summary['frames_per_second']:.1f} frames/s) -> {summary['output']}"
    )


def summary_record(summary: dict, exit_code: int, **extra) -> dict:
    """The final JSON log line of a run: counts, the failed and unconverged frames, exit code."""
    rate = summary["frames_per_second"]
    record = {
        "event": "summary",
        "requested": summary["requested"],
        "rendered": summary["frames"],
        "skipped": summary["skipped"],
        "failed": [record["frame"] for record in summary["failed"]],
        "unconverged": list(summary.get("unconverged", [])),
        "output": summary["output"],
        "seconds": round(summary["seconds"], 6),
        "frames_per_second": round(rate, 3) if np.isfinite(rate) else None,
        "size": list(summary["size"]),
        "view": list(summary["view"]) if summary["view"] is not None else None,
        "samples": summary["samples"],
        "exit_code": exit_code,
    }
    record.update(extra)
    return record


@contextlib.contextmanager
def stop_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (once), so
    that ``finally`` blocks run: frames being written finish, temporary files go away. Inside
    :func:`~gpumorph.signals.held_signals` sections it waits for their end.

    A farm manager stops a task with SIGTERM; Python's default for it ends the process at once.
    Later signals are ignored while the run cleans up, also by the sections around this one. A
    signal that lands in a finalizer (``__del__``, where Python would print the exception and
    drop it) is raised again ``RETRY_SECONDS`` later, through SIGALRM; and should an
    interruption still be lost (caught by code that catches everything), the section raises it
    when it ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired = []  # the signal, once it has been raised (or handed to a held section)
    waiting = []  # a signal that landed in a finalizer, to raise at the next SIGALRM
    retry = hasattr(signal, "setitimer")

    def handler(signum, frame):
        if fired or _SECTIONS["stopping"]:
            return
        if retry and in_finalizer(frame):
            waiting[:] = [signum]
            signal.setitimer(signal.ITIMER_REAL, RETRY_SECONDS)
            return
        fired.append(signum)
        _SECTIONS["stopping"] = True
        interrupt(signum)  # at once, or where the main thread waits on threads, once it is done

    def again(_signum, frame):
        if waiting:
            handler(waiting[0], frame)

    previous = {number: signal.signal(number, handler) for number in signals}
    if retry:
        previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, again)
    _SECTIONS["depth"] += 1
    try:
        yield
    except Interrupted:
        raise
    except BaseException:
        if not (fired or waiting):
            raise
        lost = True
    else:
        lost = bool(fired or waiting)
    finally:
        if retry:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for number, old in previous.items():
            signal.signal(number, old)
        _SECTIONS["depth"] -= 1
        if not _SECTIONS["depth"]:
            _SECTIONS["stopping"] = False  # the process's stop is over: a later run stops afresh
    if lost:  # the interruption was dropped on its way (a finalizer, a catch-all): raise it now
        raise Interrupted((fired or waiting)[0])
