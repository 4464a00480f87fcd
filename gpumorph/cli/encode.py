"""The MP4 encoding options of ``gpumorph render``: --encode-jobs (chunked parallel x264) and
--encoder (x264 or NVENC), and what they mean, checked once (a UsageError, exit 2)."""
from __future__ import annotations

import argparse

from gpumorph.errors import UsageError
from gpumorph.export.chunked import CHUNK_MEMORY_BYTES, auto_jobs, encode_settings, usable_cores
from gpumorph.export.encoders import ENCODERS

__all__ = ["add_encode_arguments", "encode_jobs_argument", "encode_options_from"]


def encode_jobs_argument(text: str):
    """--encode-jobs: a whole number >= 1, or auto."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        jobs = int(text)
    except ValueError:
        jobs = 0
    if jobs < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of at least 1, or auto")
    return jobs


def add_encode_arguments(group) -> None:
    """Add --encode-jobs and --encoder to ``group`` (a parser or an argument group)."""
    group.add_argument("--encode-jobs", type=encode_jobs_argument, default=1, metavar="N",
                       help="MP4: encode in segments of consecutive frames by up to N ffmpeg processes at once, "
                            "joined into one MP4 without re-encoding (default 1: a single ffmpeg process). Each "
                            "segment starts with a keyframe, so the file is slightly larger. Segments are "
                            f"ceil(frames/N) frames long, shorter where N segments of frames would take over "
                            f"{CHUNK_MEMORY_BYTES // 2**30} GiB of memory; auto: half the cores, 1-16 (here "
                            f"{auto_jobs()} of {usable_cores()})")
    group.add_argument("--encoder", choices=ENCODERS, default="x264",
                       help="MP4 H.264 encoder: x264 (default, on the CPU) or nvenc (the GPU's video encoder, "
                            "where it has one, e.g. L4 or A10; H100 and A100 have none: then exit 2 saying so)")


def encode_options_from(args) -> dict:
    """{"encode_jobs", "encoder"} of the parsed options, checked (UsageError): more than one job
    or NVENC for an MP4 written in this process only; NVENC only where it works here."""
    jobs, encoder = getattr(args, "encode_jobs", 1), getattr(args, "encoder", "x264")
    if (getattr(args, "workers", None) or getattr(args, "scheduler", None)) and (jobs not in (1, "auto")
                                                                              or encoder != "x264"):
        raise UsageError("--encode-jobs and --encoder nvenc encode an MP4 in one process; a render farm writes "
                         "PNG frames")
    return encode_settings(args.output, jobs, encoder)
