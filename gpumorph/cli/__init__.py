"""The `gpumorph` command: check, interpolate, example, pair, report, render.

Exit codes: 0 ok, 1 failed work, 2 bad usage or bad input (one line, no traceback).
``arguments`` holds the options and what they mean, ``commands`` the commands, ``output``
what they print, ``values`` the parsers of the options' value forms.
"""
from __future__ import annotations

import argparse
import sys

from gpumorph.cli.arguments import (
    add_farm_arguments,
    add_morph_arguments,
    add_pair_arguments,
    add_render_arguments,
    add_verbose_argument,
    attach_number_lists,
    example_names,
)
from gpumorph.cli.memory import add_memory_argument
from gpumorph.cli.commands import cmd_check, cmd_example, cmd_interpolate, cmd_render, run_dry_run, run_farm, run_render
from gpumorph.cli.pair import add_pair_command
from gpumorph.cli.plots import add_check_plot_arguments, add_contact_sheet_argument
from gpumorph.cli.report import add_report_command
from gpumorph.cli.output import report_error, show_startup_messages, warnings_to_stderr
from gpumorph.cli.values import (
    MAX_EXAMPLE_TRIANGLES,
    MAX_SAMPLED_FRAMES,
    SAMPLED_FRAMES_WHY,
    bounded_int,
    example_triangles,
)
from gpumorph.errors import RenderError, UsageError
from gpumorph.export import describe_error, stop_on_signals
from gpumorph.mesh import MeshError
from gpumorph.morph import SAMPLED_FRAMES

__all__ = ["add_farm_arguments", "add_render_arguments", "build_parser", "main", "run_dry_run", "run_farm",
           "run_render"]


class _Parser(argparse.ArgumentParser):
    """argparse exits 2 with a usage block; we want the same code with one line."""

    def error(self, message):
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; each sets ``run``, the function that carries it out."""
    from gpumorph import __version__

    parser = _Parser(prog="gpumorph", description="As-rigid-as-possible morphs of planar triangle meshes "
                     "with coherent rotation angles, on the GPU, rendered headless.")
    parser.add_argument("--version", action="version", version=f"gpumorph {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    check = sub.add_parser("check", help="validate a pair; report components, coherence, winding numbers, "
                           "inverted triangles and degenerate triangles in sampled frames")
    add_pair_arguments(check)
    add_morph_arguments(check)
    check.add_argument("--sample-frames", type=bounded_int(0, MAX_SAMPLED_FRAMES, "", SAMPLED_FRAMES_WHY),
                       default=SAMPLED_FRAMES, metavar="N",
                       help=f"build the morph (--weights, --solver) and count its degenerate triangles in N "
                            f"evenly spaced frames (default {SAMPLED_FRAMES}, at most {MAX_SAMPLED_FRAMES:,}); 0: "
                            "the pair alone, no morph built")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument("--strict", action="store_true",
                       help="exit 1 when there is a finding: angles not coherent, inverted target triangles, "
                            "degenerate triangles in a sampled frame")
    add_check_plot_arguments(check)
    add_verbose_argument(check)
    check.set_defaults(run=cmd_check)

    interp = sub.add_parser("interpolate", help="write the vertices at given times to a .npz")
    add_pair_arguments(interp)
    add_morph_arguments(interp)
    interp.add_argument("--times", default="0,0.5,1",
                        help="comma-separated t values, outside [0, 1] too: --times -1,0.5,2 (default 0,0.5,1)")
    interp.add_argument("-o", "--output", required=True, help="output .npz: t (k,), V (k,n,2), angles (m,)")
    interp.add_argument("--overwrite", action="store_true", help="replace -o if it exists (default: refuse, exit 2)")
    interp.add_argument("--strict", action="store_true", help="exit 1, writing nothing, when check has a finding "
                        "about the pair (angles not coherent, inverted target triangles)")
    interp.add_argument("--allow-unconverged", action="store_true",
                        help="write frames whose solve missed its tolerance (default: exit 1, writing nothing); "
                             "frames with non-finite vertices are never written")
    add_verbose_argument(interp)
    interp.set_defaults(run=cmd_interpolate)

    example = sub.add_parser("example", help="write a built-in pair to a .npz or two mesh files")
    example.add_argument("name", nargs="?", help=example_names())
    example.add_argument("--triangles", type=example_triangles, default=None,
                         help=f"approximate triangle count (at most {MAX_EXAMPLE_TRIANGLES:,})")
    example.add_argument("-o", "--output", nargs="+", metavar="PATH", help="out.npz, or SRC DST mesh files")
    example.add_argument("--overwrite", action="store_true",
                         help="replace the -o files that exist (default: refuse, exit 2)")
    example.add_argument("--list", action="store_true", help="list the examples")
    add_memory_argument(example)
    add_verbose_argument(example)
    example.set_defaults(run=cmd_example)

    add_pair_command(sub)
    add_report_command(sub)

    render = sub.add_parser("render", help="render the morph to PNG frames, MP4 or GIF")
    add_pair_arguments(render)
    add_morph_arguments(render)
    add_render_arguments(render)
    add_farm_arguments(render)
    add_contact_sheet_argument(render)
    add_verbose_argument(render)
    render.set_defaults(run=cmd_render)
    return parser


def _log_format(argv) -> str:
    """The --log-format that ``argv`` asks for, read before parsing: a usage error of a JSON log
    is a JSON line too."""
    for position, token in enumerate(argv):
        if token == "--log-format" and position + 1 < len(argv):
            return argv[position + 1]
        if token.startswith("--log-format="):
            return token.split("=", 1)[1]
    return "human"


def main(argv=None) -> int:
    """Run the command of ``argv`` (default: sys.argv[1:]); the exit code."""
    argv = attach_number_lists(sys.argv[1:] if argv is None else argv)
    log_format = _log_format(argv)
    try:
        args = build_parser().parse_args(argv)
        log_format = getattr(args, "log_format", "human")
        if getattr(args, "verbose", False):
            show_startup_messages(log_format)
        # warnings (a solve that did not converge) as one line each, or JSON log lines; SIGTERM
        # as SIGINT is, so that temporary files go (render reports its frames itself)
        with warnings_to_stderr(log_format), stop_on_signals():
            return int(args.run(args) or 0)
    except (UsageError, MeshError) as error:
        return report_error(log_format, "usage", str(error), 2)
    except RenderError as error:
        return report_error(log_format, "failed", str(error), 1)
    except BrokenPipeError:  # e.g. `gpumorph check --json | head`
        sys.stderr.close()
        return 0
    except OSError as error:  # the system refused work that was well asked for (a full disk)
        return report_error(log_format, "failed", describe_error(error), 1)
    except MemoryError as error:  # past the estimates that refuse a job before it starts
        detail = f" ({error})" if str(error) else ""
        return report_error(log_format, "failed", f"out of memory{detail}: give the job less to do", 1)
    except KeyboardInterrupt as error:  # Interrupted by SIGINT or SIGTERM: 128 + its number
        return report_error(log_format, "interrupted", "", getattr(error, "exit_code", 130))


if __name__ == "__main__":
    sys.exit(main())
