"""The command line's options, and what the parsed options mean: the pair, the device, the
Morph's options and the drawing settings, each checked once (a UsageError, exit 2)."""
from __future__ import annotations

import argparse
import os
import re

import warp as wp

from gpumorph import gallery
from gpumorph.cli.encode import add_encode_arguments
from gpumorph.cli.memory import add_memory_argument, check_job_memory
from gpumorph.cli.texture import add_texture_arguments
from gpumorph.cli.values import (
    MAX_EXAMPLE_TRIANGLES,
    ease_argument,
    example_triangles,
    frame_count,
    parse_bytes,
    parse_color,
    parse_size,
    parse_view,
    positive_float,
    positive_int,
    size_argument,
)
from gpumorph.devices import default_device, init_quiet
from gpumorph.cli.fill import fill_colormap
from gpumorph.errors import UsageError
from gpumorph.export import (
    DEFAULT_PRESET,
    DEFAULT_QUALITY,
    EASES,
    FPS_RANGES,
    LOG_FORMATS,
    PRESETS,
    check_output_path,
    frame_template,
    output_kind,
    render_settings,
)
from gpumorph.export.frames import MAX_FRAMES
from gpumorph.farm import DEFAULT_CHUNK_SIZE, DEFAULT_RETRIES
from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES, MeshPair
from gpumorph.morph import ANGLE_MODES, WEIGHT_MODES, parse_anchor
from gpumorph.render import BACKENDS, COLORMAPS
from gpumorph.solve import SOLVERS

__all__ = [
    "NUMBER_LIST_OPTIONS",
    "add_farm_arguments",
    "add_morph_arguments",
    "add_pair_arguments",
    "add_render_arguments",
    "add_verbose_argument",
    "attach_number_lists",
    "check_new_file",
    "check_render_output",
    "check_root",
    "example_names",
    "load_pair",
    "morph_options_from",
    "pair_source",
    "render_settings_from",
    "resolve_device",
    "solver_options_from",
]


# Options whose value is a list of numbers that may start with a minus sign: argparse takes
# "-1,2" for an option, so such a value is attached to its option ("--times=-1,2") first.
NUMBER_LIST_OPTIONS = ("--times", "--view")


def attach_number_lists(argv: list[str]) -> list[str]:
    """``argv`` with each value of NUMBER_LIST_OPTIONS that starts with "-" and reads as
    numbers (``--times -1,2``) attached to its option (``--times=-1,2``)."""
    argv = list(argv)
    result = []
    position = 0
    while position < len(argv):
        token = argv[position]
        if token == "--":
            result.extend(argv[position:])
            break
        following = argv[position + 1] if position + 1 < len(argv) else None
        if token in NUMBER_LIST_OPTIONS and following is not None and following.startswith("-") and \
                _reads_as_numbers(following):
            result.append(f"{token}={following}")
            position += 2
            continue
        result.append(token)
        position += 1
    return result


def _reads_as_numbers(text: str) -> bool:
    parts = [part for part in re.split(r"[,\s]+", text.strip()) if part]
    try:
        for part in parts:
            float(part)
    except ValueError:
        return False
    return bool(parts)


def example_names(last: str = "or") -> str:
    """The gallery's pair names as prose: "spiral, ring, curl, vortex or rigid"."""
    names = list(gallery.EXAMPLES)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} {last} {names[-1]}"


def add_verbose_argument(parser: argparse.ArgumentParser) -> None:
    """--verbose: Warp's start-up messages, which are kept off stderr by default."""
    parser.add_argument("--verbose", action="store_true",
                        help="show Warp's start-up messages on stderr (kept quiet by default; with "
                             "--log-format json, as JSON lines)")


def add_script_arguments(parser: argparse.ArgumentParser, *, size: str | None, count: int | None = 24,
                         fps: float | None = 24.0, samples: bool = True, wireframe: bool = True) -> None:
    """The options the example scripts share: --size (and --count, --fps, --samples,
    --wireframe where they draw animations), --device and --gl-backend."""
    if size is not None:
        parser.add_argument("--size", default=size, type=size_argument,
                            help=f"WIDTHxHEIGHT, or 1080p, 4k, ... (default {size})")
    if count is not None:
        parser.add_argument("--count", type=positive_int, default=count, help=f"frames, t from 0 to 1 (default {count})")
    if fps is not None:
        parser.add_argument("--fps", type=positive_float, default=fps, help=f"frames per second (default {fps:g})")
    if samples:
        parser.add_argument("--samples", type=int, default=4, help="MSAA samples (default 4)")
    if wireframe:
        parser.add_argument("--wireframe", action="store_true", help="draw the mesh edges")
    parser.add_argument("--device", default=None, help="Warp device, cpu or cuda:0 (default: cuda:0 if present)")
    parser.add_argument("--gl-backend", choices=BACKENDS, default="auto", help="headless OpenGL route")


def add_pair_arguments(parser: argparse.ArgumentParser) -> None:
    """PAIR (a .npz, or SRC DST mesh files), or --example NAME [--example-size TRIANGLES]."""
    parser.add_argument("pair", nargs="*", metavar="PAIR",
                        help="a .npz pair, or two mesh files SRC DST (OBJ, OFF, PLY); render: or three or "
                             "more keyframe mesh files K0 K1 K2 ... (a chain)")
    parser.add_argument("--example", metavar="NAME",
                        help=f"a built-in pair instead of PAIR: {', '.join(gallery.EXAMPLES)}")
    parser.add_argument("--example-size", type=example_triangles, metavar="TRIANGLES",
                        help=f"approximate triangle count of the --example pair (at most {MAX_EXAMPLE_TRIANGLES:,})")
    parser.add_argument("--max-input", type=parse_bytes, default=DEFAULT_MAX_INPUT_BYTES, metavar="SIZE",
                        help=f"the largest input file, and the most an .npz may inflate to (default "
                             f"{DEFAULT_MAX_INPUT_BYTES // 2**30}G; e.g. 8G)")
    add_memory_argument(parser)


def add_morph_arguments(parser: argparse.ArgumentParser, with_solver: bool = True) -> None:
    """The Morph's options: angles, device, root, and with_solver weights, anchor and the solver's."""
    parser.add_argument("--angles", choices=ANGLE_MODES, default="coherent",
                        help="rotation angle assignment (default: coherent)")
    parser.add_argument("--device", default="auto",
                        help="Warp device: cpu, cuda:0, ... or auto (CUDA when present; default)")
    parser.add_argument("--root", type=int, default=0, help="BFS root triangle (default 0)")
    if with_solver:
        parser.add_argument("--weights", choices=WEIGHT_MODES, default="uniform",
                            help="per-triangle energy weights (default: uniform)")
        parser.add_argument("--anchor", default="centroid",
                            help="translation: centroid (default) or vertex:K")
        parser.add_argument("--solver", choices=SOLVERS, default="auto",
                            help="auto (default): direct on cpu, amg on CUDA; cg: Jacobi-PCG; amg: multigrid-PCG")
        iterative = ("for the iterative solvers (cg, amg); an error with the direct solver (--solver direct, "
                     "or auto on a CPU device, where auto means direct)")
        parser.add_argument("--tol", type=positive_float, default=None, metavar="X",
                            help=f"stop when the residual is at most X times the right-hand side's norm, {iterative}")
        parser.add_argument("--max-iter", type=positive_int, default=None, metavar="N",
                            help=f"at most N iterations a solve, {iterative}")


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``gpumorph render`` (output, frames, image, GL, logs) to ``parser``."""
    group = parser.add_argument_group("rendering")
    group.add_argument("--strict", action="store_true", help="exit 1, rendering nothing, when check has a finding "
                       "about the pair (angles not coherent, inverted target triangles)")
    group.add_argument("-o", "--output", required=True,
                       help="frames/frame_####.png (# runs become the frame number; without #, _#### goes "
                       "before .png), out.mp4 or out.gif")
    group.add_argument("--count", type=frame_count, default=60,
                       help=f"number of frames; frame k of N has t = k/(N-1) (default 60, at most 2^53); one "
                            f"run renders at most {MAX_FRAMES:,} of them: --frames picks those")
    group.add_argument("--frames", default=None, metavar="SPEC",
                       help="write only these frames of a PNG sequence: comma-separated frames and inclusive "
                            f"ranges, e.g. 0-59, 0..59, 0-59:10 (every 10th), 0-9,20-29; at most {MAX_FRAMES:,} "
                            "frames a run")
    group.add_argument("--overwrite", action="store_true",
                       help="render PNG frames that already exist too (default: skip them; a frame file that "
                            "exists is complete), and replace an MP4 or GIF that exists (default: refuse, exit 2)")
    group.add_argument("--allow-unconverged", action="store_true",
                       help="write frames whose solve missed its tolerance (default: such a frame fails, exit 1)")
    group.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT, or 720p, 1080p, 4k, 8k (default 1280x720)")
    group.add_argument("--samples", type=int, default=4, help="MSAA samples, 0 for none (default 4)")
    group.add_argument("--view", default=None,
                       help="world rectangle x0,x1,y0,y1 with the image's aspect (--view -2,2,-1,1 and "
                            "--view=-2,2,-1,1 both work); default: fit every "
                            "frame, or for --count over 256 a fixed sample of 257 evenly spaced frames (the "
                            "same for every task of a job)")
    (mp4_low, mp4_high), (gif_low, gif_high) = FPS_RANGES["mp4"], FPS_RANGES["gif"]
    group.add_argument("--fps", type=float, default=30.0,
                       help=f"frames per second of MP4/GIF (default 30): {mp4_low:g}-{mp4_high:g} for an MP4, "
                            f"{gif_low:.4g}-{gif_high:g} for a GIF, whose frame delays are whole 1/100 s")
    group.add_argument("--quality", type=int, default=None, help=f"MP4 quality 0-10 (default {DEFAULT_QUALITY})")
    group.add_argument("--preset", choices=PRESETS, default=DEFAULT_PRESET,
                       help=f"MP4 x264 preset: faster presets encode 4K several times faster, in bigger files "
                            f"(default {DEFAULT_PRESET})")
    add_encode_arguments(group)
    group.add_argument("--ease", type=ease_argument, default="linear", metavar="EASE",
                       help=f"time easing: {', '.join(EASES)} or cubic:x1,y1,x2,y2 as in CSS, each in [0, 1] "
                            "(default linear)")
    group.add_argument("--colormap", choices=tuple(COLORMAPS), default="cyclic",
                       help="cyclic: angle t*a, one turn per cycle (default); sequential: over the morph's "
                            "angle range; sequential-frame: over each frame's range")
    group.add_argument("--fill", default=None, metavar="COLOUR",
                       help="every triangle in this colour instead of a colormap (a name, #rrggbb or r,g,b in "
                            "[0, 1]): the shape itself morphing; auto: the colours `gpumorph pair` recorded of "
                            "the drawings (dissolving from the source's to the target's)")
    group.add_argument("--wireframe", action="store_true", help="draw the mesh edges")
    group.add_argument("--highlight-degenerate", action=argparse.BooleanOptionalAction, default=True,
                       help="draw triangles with signed area <= 0 in the highlight colour (default on)")
    group.add_argument("--background", default="white",
                       help="colour name, #rrggbb, r,g,b in [0, 1], or none for transparent (default white)")
    group.add_argument("--gl-backend", choices=BACKENDS, default="auto",
                       help="headless OpenGL: egl, osmesa, or auto (EGL, then OSMesa)")
    group.add_argument("--gl-device", type=int, default=None, help="EGL device index (GPU) to render on")
    group.add_argument("--log-format", choices=LOG_FORMATS, default="human",
                       help="human (default): a progress bar and a summary line; json: one JSON object per "
                            "finished frame and warning, and a final summary, on stderr")
    group.add_argument("--dry-run", action="store_true",
                       help="print the plan (frames, paths, skip or render) as JSON on stdout; render nothing")
    add_texture_arguments(parser)
    from gpumorph.cli.chain import add_chain_arguments  # keyframe chains and timing (cli/chain.py)

    add_chain_arguments(group)


def add_farm_arguments(parser: argparse.ArgumentParser) -> None:
    """The render-farm options of ``gpumorph render``: --workers, --scheduler, --chunk-size, --retries."""
    group = parser.add_argument_group("render farm (Dask; pip install gpumorph[farm])")
    where = group.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=None, metavar="N",
                       help="render on N local worker processes (a Dask LocalCluster on 127.0.0.1); "
                            "worker i uses GPU i %% G")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="render on the workers of a running Dask scheduler, e.g. tcp://host:8786")
    group.add_argument("--chunk-size", type=positive_int, default=DEFAULT_CHUNK_SIZE, metavar="N",
                       help=f"frames per task (default {DEFAULT_CHUNK_SIZE})")
    group.add_argument("--retries", type=int, default=DEFAULT_RETRIES, metavar="K",
                       help=f"extra tries of a chunk that raised an error (default {DEFAULT_RETRIES}); chunks "
                            "of workers that died are rescheduled by Dask anyway")


def load_pair(args) -> MeshPair:
    """The pair of the parsed PAIR or --example options."""
    if args.example and args.pair:
        raise UsageError("give either PAIR or --example NAME, not both")
    if args.example:
        if args.example in gallery.EXAMPLES:
            _check_memory(args, args.example_size or 2000, build_example=True)
        try:
            return gallery.example(args.example, args.example_size)
        except (KeyError, ValueError) as error:  # unknown name, or a bad --example-size
            raise UsageError(str(error.args[0]) if error.args else str(error)) from None
    limit = getattr(args, "max_input", DEFAULT_MAX_INPUT_BYTES)
    if len(args.pair) in (1, 2):
        pair = MeshPair.load(*args.pair, max_bytes=limit)
        _check_memory(args, pair.n_triangles, pair.n_vertices)
        return pair
    if not args.pair:
        raise UsageError("no input: give PAIR (a .npz pair or SRC DST mesh files) or --example NAME")
    raise UsageError(f"PAIR takes one .npz or two mesh files, got {len(args.pair)} paths")


def _check_memory(args, n_triangles: int, n_vertices: int | None = None, build_example: bool = False) -> None:
    """The memory estimate of the parsed command's job, checked (see cli.memory)."""
    render = getattr(args, "size", None) is not None and getattr(args, "output", None)
    check_job_memory(args, resolve_device(getattr(args, "device", None) or "auto"), n_triangles, n_vertices,
                     build_example, render_settings_from(args) if render else None)


def pair_source(args) -> dict:
    """Where farm workers load the pair of the parsed options from (see farm.render_farm)."""
    if args.example:
        return {"example": args.example, "size": args.example_size}
    return {"paths": [os.path.abspath(path) for path in args.pair],
            "max_bytes": getattr(args, "max_input", DEFAULT_MAX_INPUT_BYTES)}


def resolve_device(name: str) -> str:
    """The Warp device of ``--device`` (auto: CUDA where present), checked to exist here."""
    init_quiet()
    if name == "auto":
        return default_device()
    try:
        if str(name).startswith("cuda") and not wp.is_cuda_available():
            # asked here, Warp's native library would print its own CUDA errors on stderr
            raise RuntimeError("no CUDA")
        device = str(wp.get_device(name))
    except (RuntimeError, ValueError):
        found = ", ".join(str(d) for d in wp.get_devices())
        raise UsageError(f"device {name!r} is not available (Warp found: {found})") from None
    if device == "cpu" and not wp.is_cpu_available():
        raise UsageError("Warp's CPU device cannot compile kernels in this installation (its warp-clang "
                         "library is missing): use --device cuda:0")
    return device


def check_root(root: int, pair: MeshPair) -> None:
    """--root names a triangle of the pair."""
    if not 0 <= root < pair.n_triangles:
        raise UsageError(f"--root {root} is out of range: the pair has {pair.n_triangles} triangles")


def morph_options_from(args, pair: MeshPair) -> dict:
    """The Morph's keyword arguments of the parsed options (angles, weights, anchor, solver,
    root), checked against the pair; the solver's options come from :func:`solver_options_from`."""
    check_root(args.root, pair)
    try:
        parse_anchor(args.anchor, pair.n_vertices)
    except ValueError as error:
        raise UsageError(str(error)) from None
    return {"angles": args.angles, "weights": args.weights, "anchor": args.anchor, "solver": args.solver,
            "root": args.root}


def solver_options_from(args, device: str | None) -> dict | None:
    """Morph's ``solver_options`` of --tol and --max-iter (None for neither); a UsageError
    where they would meet the direct solver: --solver direct, or auto on a CPU ``device``
    (None: the device is not known here, as on a farm's workers)."""
    options = {key: value for key, value in (("tol", args.tol), ("max_iter", args.max_iter)) if value is not None}
    if not options:
        return None
    direct = args.solver == "direct" or (args.solver == "auto" and device is not None
                                         and not str(device).startswith("cuda"))
    if direct:
        given = " and ".join(f"--{key.replace('_', '-')}" for key in options)
        where = "" if args.solver == "direct" else f" (auto on {device})"
        raise UsageError(f"{given} set the iterative solvers (cg, amg); the solver here is direct{where}: "
                         "give --solver cg or --solver amg")
    return options


def check_new_file(path, overwrite: bool, *, make_folders: bool = False, touch: bool = True) -> None:
    """-o ``path`` can be written (export.check_output_path), and a file that is there already
    is replaced only with --overwrite: the command line never replaces a file unasked."""
    if os.path.lexists(path) and not os.path.isdir(path) and not overwrite:
        raise UsageError(f"output {os.fspath(path)!r} exists: --overwrite replaces it")
    check_output_path(path, make_folders=make_folders, touch=touch)


def check_render_output(args) -> None:
    """-o can take what the render writes, before any work (UsageError otherwise): its folder
    can be made and written (in a dry run: looked at only), and an MP4 or GIF that exists is
    replaced only with --overwrite (a PNG sequence skips the frames that exist instead)."""
    touch = not getattr(args, "dry_run", False)
    if output_kind(args.output) == "png":
        check_output_path(frame_template(args.output, args.count), make_folders=True, touch=touch)
    else:
        check_new_file(args.output, args.overwrite, make_folders=True, touch=touch)


def render_settings_from(args) -> dict:
    """The checked drawing settings (export.render_settings) of the parsed render options."""
    return render_settings(
        args.output,
        size=parse_size(args.size),
        samples=args.samples,
        view=parse_view(args.view) if args.view is not None else None,
        fps=args.fps,
        quality=args.quality,
        colormap=fill_colormap(args),
        wireframe=args.wireframe,
        highlight_degenerate=args.highlight_degenerate,
        background=parse_color(args.background),
        gl_backend=args.gl_backend,
        preset=args.preset,
    )
