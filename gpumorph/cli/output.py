"""What the command line prints: the check report, the plan of a dry run, the end of a render
(a summary line and the failed frames, or JSON lines on stderr), and warnings, one line each."""
from __future__ import annotations

import contextlib
import json
import signal
import sys
import warnings

import numpy as np

from gpumorph.export import (
    Interrupted,
    format_frames,
    frame_template,
    output_kind,
    plan_frames,
    summary_line,
    summary_record,
)

__all__ = [
    "emit_json",
    "format_check",
    "incoherence_warning",
    "print_plan",
    "report_interrupted",
    "report_outcome",
    "warnings_to_stderr",
]


def emit_json(record: dict) -> None:
    """One JSON log line on stderr, flushed at once (farm managers read logs as they grow)."""
    sys.stderr.write(json.dumps(record) + "\n")
    sys.stderr.flush()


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


def format_check(report: dict) -> str:
    """The text of ``gpumorph check``: sizes, angles, coherence, winding numbers, inversions."""
    lines = [f"{report['vertices']} vertices, {report['triangles']} triangles, "
             f"{len(report['components'])} component(s)"]
    lo, hi = report["angle_range"]
    lines.append(f"angles ({report['angles']}): {lo:.4f} .. {hi:.4f} rad "
                 f"(spread {(hi - lo) / (2 * np.pi):.2f} turns)")
    if report["coherent"]:
        lines.append("every dual edge is coherent (|a(T) - a(T')| < pi): the morph keeps triangles from degenerating")
    else:
        lines.append(f"NOT coherent: {report['violations']} dual edge(s) with |a(T) - a(T')| >= pi")
        for loop in report["loops"][:3]:
            lines.append(
                f"  dual loop through edge {tuple(loop['edge'])} ({len(loop['triangles'])} triangles): "
                f"winding number {loop['winding_source']:g} in the source, {loop['winding_target']:g} in the target"
            )
        if report["angles"] == "coherent":
            lines.append("  the winding numbers differ: no morph without degenerate triangles exists for this pair")
    if report["inverted"]:
        lines.append(f"{len(report['inverted'])} target triangle(s) inverted relative to the source, "
                     f"e.g. {report['inverted'][:5]}")
    lines.extend(f"note: {note}" for note in report["notes"])
    return "\n".join(lines)


def incoherence_warning(report: dict) -> str | None:
    """The warning of a render whose angles are not coherent (None where they are)."""
    if report["coherent"]:
        return None
    loop = report["loops"][0] if report["loops"] else None
    winding = (f" (a dual loop has winding number {abs(loop['winding_source']):g} in the source and "
               f"{abs(loop['winding_target']):g} in the target)") if loop else ""
    return (f"{report['violations']} dual edge(s) are not coherent{winding}: some triangles will degenerate; "
            "`gpumorph check` shows where")


def print_plan(args, extra: dict | None = None) -> int:
    """Print the plan of ``gpumorph render ... --dry-run`` as JSON on stdout; return 0."""
    plan = plan_frames(args.output, args.count, args.frames, ease=args.ease, overwrite=args.overwrite)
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
    for record in summary["failed"]:
        print(f"gpumorph: failed: frame {record['frame']} ({record['path']}): {record['error']}", file=sys.stderr)
    if summary["failed"]:
        frames = format_frames(record["frame"] for record in summary["failed"])
        print(f"gpumorph: failed: {len(summary['failed'])} of {summary['requested']} frames ({frames}); "
              "re-run the same command to retry them", file=sys.stderr)
    return exit_code


def report_interrupted(args, error: Interrupted, done: int) -> int:
    """Print how a run was stopped (``done`` frames finished); the exit code, 128 + the signal's number."""
    name = signal.Signals(error.signum).name
    if args.log_format == "json":
        emit_json({"event": "summary", "interrupted": name, "finished": done, "exit_code": error.exit_code})
    else:
        print(f"gpumorph: interrupted by {name} ({done} frames finished); re-run the same command to finish",
              file=sys.stderr)
    return error.exit_code
