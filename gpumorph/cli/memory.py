"""``--max-memory``: the memory estimate of a command's job (gpumorph.export.memory), checked
before the pair is built or the Morph set up."""
from __future__ import annotations

import argparse

from gpumorph.cli.values import parse_bytes, parse_times
from gpumorph.export import output_kind
from gpumorph.export.memory import check_memory, estimate_job

__all__ = ["add_memory_argument", "check_job_memory"]


def add_memory_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--max-memory", type=parse_bytes, default=None, metavar="SIZE",
                        help="the memory the job may use, host and GPU each (default: what they have "
                             "available); a job whose estimate exceeds it is refused before any work, "
                             "exit 2 (e.g. --max-memory 64G to try a bigger one anyway)")


def check_job_memory(args, device: str, n_triangles: int, n_vertices: int | None = None,
                     build_example: bool = False, settings: dict | None = None) -> None:
    """UsageError where the job of the parsed ``args`` (check, interpolate, or render with its
    drawing ``settings``; a local
    farm's workers each hold a Morph and a renderer on this host) would not fit; nothing for a
    farm on a remote scheduler, whose workers are elsewhere."""
    if getattr(args, "scheduler", None):
        return
    options = {}
    if getattr(args, "times", None) is not None:  # interpolate: every frame, then their stack
        options["kept_frames"] = 2 * len(parse_times(args.times))
    if settings is not None:  # render: the checked drawing settings of its options
        options.update(output_kind=output_kind(args.output), size=settings["size"], samples=settings["samples"],
                       count=args.count, preset=settings["preset"])
    estimate = estimate_job(n_triangles, device=device, solver=getattr(args, "solver", "auto"),
                            build_example=build_example, n_vertices=n_vertices, **options)
    workers = getattr(args, "workers", None) or 1
    if workers > 1:
        for name, (where, nbytes) in list(estimate.parts.items()):
            if name != "building the example":
                estimate.parts[name] = (where, nbytes * workers)
    check_memory(estimate, device, getattr(args, "max_memory", None))
