"""What the command line prints: the check report, the plan of a dry run, the end of a render
(a summary line and the failed frames, or JSON lines on stderr), and warnings, one line each."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import warnings

import numpy as np

from gpumorph.devices import VERBOSE_VARIABLE, init_quiet, startup_messages
from gpumorph.errors import PairWarning
from gpumorph.export import (
    Interrupted,
    format_frames,
    frame_template,
    output_kind,
    plan_frames,
    summary_line,
    summary_record,
    written_whole,
)

__all__ = [
    "emit_json",
    "format_check",
    "pair_findings",
    "warn_findings",
    "print_plan",
    "report_error",
    "report_interrupted",
    "report_outcome",
    "show_startup_messages",
    "warnings_to_stderr",
]


def emit_json(record: dict) -> None:
    """One JSON log line on stderr, flushed at once (farm managers read logs as they grow)."""
    sys.stderr.write(json.dumps(record) + "\n")
    sys.stderr.flush()


_ERROR_WORDS = {"usage": "error", "failed": "failed", "interrupted": "interrupted"}


def report_error(log_format: str, kind: str, message: str, exit_code: int) -> int:
    """The end of a command that stopped, one line on stderr: ``gpumorph: error: <message>``
    (kind "usage": bad usage or input), ``gpumorph: failed: ...`` or ``gpumorph: interrupted``,
    or in a JSON log ``{"event": "error", "error": kind, "message": ..., "exit_code": ...}``;
    the exit code."""
    if log_format == "json":
        emit_json({"event": "error", "error": kind, "message": message, "exit_code": exit_code})
    else:
        print(f"gpumorph: {_ERROR_WORDS[kind]}" + (f": {message}" if message else ""), file=sys.stderr)
    return exit_code


def show_startup_messages(log_format: str = "human") -> None:
    """--verbose: Warp's start-up messages on stderr. Where Warp has started already, what it
    printed (kept by devices.init_quiet) is printed now; from here on Warp's own output passes
    (GPUMORPH_VERBOSE=1, also for farm workers started here). A JSON log starts Warp now, quietly,
    and gives each message as ``{"event": "startup", "message": ...}``."""
    if log_format == "json":
        init_quiet()
        for message in startup_messages():
            emit_json({"event": "startup", "message": message})
        return
    os.environ[VERBOSE_VARIABLE] = "1"
    for message in startup_messages():
        print(message, file=sys.stderr, flush=True)


@contextlib.contextmanager
def warnings_to_stderr(log_format: str = "human"):
    """While inside, each warning is one line on stderr: ``gpumorph: warning: <message>``, or
    with the json log format ``{"event": "warning", "category": ..., "message": ...}``, so
    that a JSON log stays one JSON object a line."""

    def show(message, category, filename, lineno, file=None, line=None):
        if log_format == "json":
            emit_json({"event": "warning", "category": category.__name__, "message": str(message)})
        else:
            print(f"gpumorph: warning: {' '.join(str(message).split())}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _loop_line(loop: dict) -> str:
    return (f"a dual loop through edge {tuple(loop['edge'])} ({len(loop['triangles'])} triangles) winds "
            f"{loop['winding_source']:g} times in the source and {loop['winding_target']:g} in the target")


def _sampled_line(report: dict) -> str:
    sampled = report["sampled"]
    frames = sampled["frames"]
    spacing = f"{frames} sampled frames (t = k/{frames - 1})" if frames > 1 else "1 sampled frame (t = 0)"
    which = (f"{spacing} of the {report['angles']}-angle, "
             f"{report.get('weights', 'uniform')}-weight morph ({report.get('solver', '?')} solver)")
    if not sampled["triangle_frames"]:
        return f"{which}: no triangle degenerates (smallest area ratio {sampled['smallest_area_ratio']:.3g})"
    return (f"{which}: {sampled['triangle_frames']} degenerate triangle-frame(s) in "
            f"{sampled['frames_with_degenerate']} frame(s), the first at t = {sampled['first_t']:g} "
            f"(triangles {sampled['first_triangles']})")


def pair_findings(report: dict) -> list[str]:
    """One line for each thing about the pair a user must know before trusting its morph, each
    a fact the report checked: incoherent angles (with the loop that proves no morph exists,
    where one winds differently), inverted target triangles, degenerate sampled frames."""
    lines = []
    if not report["coherent"]:
        differing = next((loop for loop in report["loops"] if loop["winding_differs"]), None)
        if differing is not None:
            lines.append(f"{report['violations']} dual edge(s) are not coherent and {_loop_line(differing)}: "
                         "no morph without degenerate triangles exists for this pair")
        else:
            lines.append(f"{report['violations']} dual edge(s) are not coherent (|a(T) - a(T')| >= pi): triangles "
                         "there may degenerate; `gpumorph check` shows where")
    if report["inverted"]:
        lines.append(f"{len(report['inverted'])} target triangle(s) are inverted relative to the source "
                     f"(e.g. {report['inverted'][:5]}): every morph to this target ends with them flipped")
    if report.get("sampled") and report["sampled"]["triangle_frames"]:
        lines.append(_sampled_line(report))
    return lines


def format_check(report: dict) -> str:
    """The text of ``gpumorph check``: sizes, angles, coherence, winding numbers, inversions,
    sampled frames; each statement one the report tested."""
    lines = [f"{report['vertices']} vertices, {report['triangles']} triangles, "
             f"{len(report['components'])} component(s)"]
    lo, hi = report["angle_range"]
    lines.append(f"angles ({report['angles']}): {lo:.4f} .. {hi:.4f} rad "
                 f"(spread {(hi - lo) / (2 * np.pi):.2f} turns)")
    if report["coherent"]:
        lines.append("every dual edge is coherent (|a(T) - a(T')| < pi)")
    else:
        lines.append(f"NOT coherent: {report['violations']} dual edge(s) with |a(T) - a(T')| >= pi")
        for loop in report["loops"][:3]:
            lines.append(f"  {_loop_line(loop)}" + (" (they differ)" if loop["winding_differs"] else ""))
        if report.get("winding_differs"):
            lines.append("  a dual loop winds differently in the source and the target: no morph without "
                         "degenerate triangles exists for this pair")
        elif report["loops"]:
            lines.append("  the loops listed wind the same way in the source and the target")
    if report["inverted"]:
        lines.append(f"{len(report['inverted'])} target triangle(s) inverted relative to the source "
                     f"(every morph to this target ends with them flipped), e.g. {report['inverted'][:5]}")
    if report.get("sampled"):
        lines.append(_sampled_line(report))
    else:
        lines.append("no frames sampled (--sample-frames 0): nothing is said about degenerate triangles")
    lines.extend(f"note: {note}" for note in report["notes"])
    return "\n".join(lines)


def warn_findings(report: dict) -> list[str]:
    """Each of the pair's findings as a gpumorph.errors.PairWarning (one line on stderr, or a
    JSON warning event); the findings."""
    findings = pair_findings(report)
    for line in findings:
        warnings.warn(line, PairWarning, stacklevel=2)
    return findings


def print_plan(args, extra: dict | None = None) -> int:
    """Print the plan of ``gpumorph render ... --dry-run`` as JSON on stdout; return 0."""
    plan = plan_frames(args.output, args.count, args.frames, ease=args.ease, overwrite=args.overwrite,
                       times=getattr(args, "timeline", None))  # a keyframe timeline (cli/chain.py)
    kind = output_kind(args.output)
    document = {
        "output": frame_template(args.output, args.count) if kind == "png" else args.output,
        "kind": kind,
        "count": args.count,
        "requested": len(plan),
        "render": sum(item["action"] == "render" for item in plan),
        "skip": sum(item["action"] == "skip" for item in plan),
        "frames": plan,
    }
    document.update(extra or {})
    print(json.dumps(document))
    return 0


def report_outcome(args, summary: dict, **extra) -> int:
    """Print the end of a run (summary line and failed frames, or the JSON summary); the exit code."""
    exit_code = 1 if summary["failed"] else 0
    if args.log_format == "json":
        emit_json(summary_record(summary, exit_code, **extra))
        return exit_code
    print(summary_line(summary))
    if (note := samples_note(getattr(args, "samples", None), summary)) is not None:
        print(note, file=sys.stderr)
    for record in summary["failed"]:
        print(f"gpumorph: failed: frame {record['frame']} ({record['path']}): {record['error']}", file=sys.stderr)
    if summary["failed"]:
        frames = format_frames(record["frame"] for record in summary["failed"])
        # a solve that missed its tolerance misses it again: a re-run alone does not help there
        unconverged = all(record.get("converged") is False for record in summary["failed"])
        advice = ("raise --max-iter, loosen --tol, or accept them with --allow-unconverged" if unconverged
                  else "re-run the same command to retry them")
        print(f"gpumorph: failed: {len(summary['failed'])} of {summary['requested']} frames ({frames}); {advice}",
              file=sys.stderr)
    return exit_code


def samples_note(asked, summary: dict) -> str | None:
    """The line that says the frames drew with fewer MSAA samples than --samples asked, or None
    (no frame drew, or they drew with what was asked; 1 means none, as 0). On a farm (a summary
    with "workers") the count is the fewest a worker drew with, 0 where none drew."""
    used = summary.get("samples")
    farm = "workers" in summary
    drew = bool(used) if farm else summary.get("renderer") is not None
    if not drew or asked is None or asked <= 1 or used == asked:
        return None
    power = 1 << (int(asked).bit_length() - 1)
    devices = "a worker's GL device" if farm else summary["renderer"]
    why = "MSAA takes powers of two" if used == power else f"{used} is the most {devices} offers"
    return f"gpumorph: note: the frames drew with {used} MSAA samples, not the {asked} asked ({why})"


def report_interrupted(args, error: Interrupted, done: int) -> int:
    """Print how a run was stopped (``done`` frames finished: kept as PNG files, or for a video
    encoded and then discarded with it); the exit code, 128 + the signal's number. A video that
    was already in place, whole, when the signal came is kept and said so: exit 0."""
    name = signal.Signals(error.signum).name
    video = output_kind(args.output) != "png"
    if video and written_whole(args.output):  # it came after the video was finished: nothing is lost
        if args.log_format == "json":
            emit_json({"event": "summary", "interrupted": name, "finished": done, "written": str(args.output),
                       "exit_code": 0})
        else:
            print(f"gpumorph: {name} arrived after {args.output} was written whole ({done} frames); it is kept",
                  file=sys.stderr)
        return 0
    if args.log_format == "json":
        record = {"event": "summary", "interrupted": name, "finished": 0 if video else done}
        if video:
            record["discarded"] = done
        emit_json({**record, "exit_code": error.exit_code})
    elif video:
        print(f"gpumorph: interrupted by {name}: {args.output} was not written (a video is kept only whole; "
              f"{done} frames discarded); re-run the same command to render it", file=sys.stderr)
    else:
        # Dask does not stop a task that has started: the chunks on the workers write their frames.
        farm = getattr(args, "workers", None) is not None or getattr(args, "scheduler", None) is not None
        running = "; chunks already running on the workers still write theirs" if farm else ""
        print(f"gpumorph: interrupted by {name} ({done} frames finished{running}); re-run the same command "
              f"to finish", file=sys.stderr)
    return error.exit_code
