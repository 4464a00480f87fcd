"""`gpumorph render K0.obj K1.obj K2.obj ...`: keyframe chains and their timing options
(--durations, --pingpong, --hold), what they mean for the frames written, and the chain's build.

Three or more mesh files make a MorphChain; a pair (two mesh files, a .npz, --example) stays a
Morph, and --hold and --pingpong time its frames the same way.
"""
from __future__ import annotations

import os
import re
import warnings

from gpumorph.cli.arguments import morph_options_from, render_settings_from, resolve_device, solver_options_from
from gpumorph.cli.memory import check_job_memory
from gpumorph.cli.output import pair_findings, warn_findings
from gpumorph.cli.values import non_negative_int
from gpumorph.errors import PairWarning, RenderError, UsageError
from gpumorph.export.timeline import FrameTimeline
from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES
from gpumorph.morph import MorphChain, key_times, load_keyframes

__all__ = ["add_chain_arguments", "chain_morph", "chain_source", "chain_timeline", "describe_count", "is_chain",
           "parse_durations", "warn_segments"]

FRAME_COUNT_HELP = (
    "keyframes: three or more mesh files K0 K1 K2 ... (same triangles) make a chain through them; "
    "--count N frames pass through the keyframes once, keyframe k on frame round(T_k (N - 1)) "
    "(T_k its time in [0, 1]); --pingpong adds the N - 1 frames back; --hold H adds H copies of "
    "each frame at a keyframe, both ends included (K forward, K - 1 more back with --pingpong). "
    "So --count 10 --hold 2 with 3 keyframes writes 10 + 2*3 = 16 frames; with --pingpong too, "
    "19 + 2*5 = 29."
)


def parse_durations(text: str) -> list[float]:
    """"1,2,1.5" -> [1.0, 2.0, 1.5]: positive numbers (UsageError otherwise)."""
    parts = [part for part in re.split(r"[,\s]+", str(text).strip()) if part]
    if not parts:
        raise UsageError(f"--durations {text!r} is empty: give one positive number per keyframe interval, e.g. 1,2")
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise UsageError(f"--durations {text!r}: {part!r} is not a number") from None
        if not value > 0 or value == float("inf"):
            raise UsageError(f"--durations {text!r}: {part} is not a positive finite number")
        values.append(value)
    return values


def add_chain_arguments(group) -> None:
    """--durations, --pingpong and --hold of `gpumorph render` (an argparse parser or group)."""
    group.add_argument("--durations", default=None, metavar="D1,D2,...",
                       help="a chain's time share of each keyframe interval, K - 1 positive numbers "
                            "(default: equal, keyframe k at t = k/(K-1)); with --ease, each interval is eased "
                            "on its own (smoothstep or ease-in-out come to rest at every keyframe: no jump "
                            "in velocity there)")
    group.add_argument("--pingpong", action="store_true",
                       help="after the last keyframe, run back to the first (the last frame is not repeated)")
    group.add_argument("--hold", type=non_negative_int, default=0, metavar="H",
                       help=f"H extra copies of the frame at each keyframe (default 0). {FRAME_COUNT_HELP}")


def is_chain(args) -> bool:
    """Whether the render options ask for keyframe timing: three or more inputs, --durations,
    --hold or --pingpong."""
    return (len(getattr(args, "pair", None) or ()) >= 3 or getattr(args, "durations", None) is not None
            or bool(getattr(args, "hold", 0)) or bool(getattr(args, "pingpong", False)))


def chain_source(args) -> dict | None:
    """Where a farm's workers load the keyframes of a chain from (three or more mesh files),
    with its durations; None for a pair (cli.arguments.pair_source)."""
    paths = list(getattr(args, "pair", None) or ())
    if len(paths) < 3:
        return None
    return {"keyframes": [os.path.abspath(path) for path in paths],
            "max_bytes": getattr(args, "max_input", DEFAULT_MAX_INPUT_BYTES),
            "durations": parse_durations(args.durations) if args.durations is not None else None}


def chain_timeline(args) -> FrameTimeline | None:
    """The frames' timeline of parsed render options that ask for keyframe timing
    (:func:`is_chain`), else None; checked before any input is read (UsageError, exit 2):
    --durations must give one positive number per keyframe interval."""
    if not is_chain(args):
        return None
    paths = list(getattr(args, "pair", None) or ())
    keyframes = len(paths) if len(paths) >= 3 else 2
    durations = parse_durations(args.durations) if args.durations is not None else None
    if durations is not None and len(durations) != keyframes - 1:
        raise UsageError(f"--durations {args.durations}: {keyframes} keyframes have {keyframes - 1} interval(s), "
                         f"so give {keyframes - 1} value(s), not {len(durations)}")
    return FrameTimeline(args.count, key_times(durations, keyframes), args.ease, args.hold, args.pingpong)


def describe_count(args, count: int) -> str:
    """Where the number of frames of the parsed render options comes from, for messages:
    "--count 6", or "--count 6 with --hold 1000 and --pingpong" (``count``: --count as given)."""
    timing = [f"--hold {args.hold}"] if getattr(args, "hold", 0) else []
    timing += ["--pingpong"] if getattr(args, "pingpong", False) else []
    return f"--count {count}" + (f" with {' and '.join(timing)}" if timing else "")


def chain_morph(args, load_pair, build_morph):
    """(a function of no arguments that builds the morph, the pairs of its segments) of
    keyframe-timed render options: a MorphChain of three or more mesh files (read and checked
    here, so a bad file is exit 2 before any work), or for a pair ``build_morph(args, pair)``, a
    Morph (``load_pair(args)`` here). Either warns of its findings when built (and fails with
    --strict)."""
    paths = list(getattr(args, "pair", None) or ())
    if len(paths) < 3:
        pair = load_pair(args)

        def make_morph():
            morph = build_morph(args, pair)
            findings = warn_findings(morph.report)
            if findings and args.strict:
                raise RenderError(f"--strict: {len(findings)} finding(s) about the pair (above); nothing was written")
            return morph

        return make_morph, [pair]
    if args.example:
        raise UsageError("give either keyframe files or --example NAME, not both")
    keyframes, triangles, pairs = load_keyframes(paths, getattr(args, "max_input", DEFAULT_MAX_INPUT_BYTES))
    # K - 1 Morphs: estimated as one of (K - 1) m triangles (the buffers drawn are counted as many
    # times over, a small part beside the morphs)
    check_job_memory(args, resolve_device(args.device), len(pairs) * pairs[0].n_triangles,
                     len(pairs) * pairs[0].n_vertices, settings=render_settings_from(args))
    durations = parse_durations(args.durations) if args.durations is not None else None
    options = morph_options_from(args, pairs[0])  # --root, --anchor checked before any work

    def make_chain():
        device = resolve_device(args.device)
        options["solver_options"] = solver_options_from(args, device)
        try:
            chain = MorphChain(keyframes, triangles, durations, device=device, names=paths, **options)
        except ValueError as error:
            raise UsageError(str(error)) from None
        warn_segments(args, chain.reports, paths)
        return chain

    return make_chain, pairs


def warn_segments(args, reports, paths) -> None:
    """Each segment's findings (``reports``: one check report per segment), as warnings that
    name its two keyframe files; with --strict they fail the render before anything is written."""
    count = 0
    for k, report in enumerate(reports):
        for line in pair_findings(report):
            count += 1
            warnings.warn(f"{paths[k]} -> {paths[k + 1]}: {line}", PairWarning, stacklevel=2)
    if count and args.strict:
        raise RenderError(f"--strict: {count} finding(s) about the keyframes (above); nothing was written")
