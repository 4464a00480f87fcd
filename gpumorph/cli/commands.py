"""The commands: check, interpolate, example, and render (one process, a dry run, or a farm)."""
from __future__ import annotations

import contextlib
import json
import os
import sys
import time

import numpy as np

from gpumorph import farm, gallery
from gpumorph.devices import host_device
from gpumorph.cli.arguments import (
    check_new_file,
    check_render_output,
    check_root,
    example_names,
    load_pair,
    morph_options_from,
    pair_source,
    render_settings_from,
    resolve_device,
    solver_options_from,
)
from gpumorph.cli.encode import encode_options_from
from gpumorph.cli.fill import resolve_auto_fill
from gpumorph.cli.chain import chain_morph, chain_source, chain_timeline, describe_count, warn_segments
from gpumorph.cli.output import (
    emit_json,
    format_check,
    pair_findings,
    print_plan,
    report_interrupted,
    report_outcome,
    warn_findings,
)
from gpumorph.cli.texture import texturing_from
from gpumorph.cli.plots import check_contact_sheet, check_plot_output, contact_sheet_of, write_check_plot, \
    write_contact_sheet
from gpumorph.cli.values import parse_times
from gpumorph.errors import RenderError, UsageError
from gpumorph.export import (
    Interrupted,
    mark_written,
    plan_frames,
    render_animation,
    replaced_atomically,
    stop_on_signals,
)
from gpumorph.export.frames import requested_frames
from gpumorph.export.memory import EXAMPLE_BYTES_PER_TRIANGLE, MemoryEstimate, check_memory
from gpumorph.mesh import MESH_SUFFIXES, MeshPair
from gpumorph.morph import Morph, check

__all__ = [
    "build_morph",
    "cmd_check",
    "cmd_example",
    "cmd_interpolate",
    "cmd_render",
    "run_dry_run",
    "run_farm",
    "run_render",
]

# Setting up a Morph this big takes seconds (factorization or multigrid hierarchy): say so.
_ANNOUNCE_TRIANGLES = 100_000


def build_morph(args, pair: MeshPair):
    """The Morph of the parsed options, on the device they name (checked here)."""
    options = morph_options_from(args, pair)
    device = resolve_device(args.device)
    options["solver_options"] = solver_options_from(args, device)
    start = time.perf_counter()
    # a line for people watching a terminal; a JSON log holds JSON lines only
    announce = (sys.stderr.isatty() and pair.n_triangles >= _ANNOUNCE_TRIANGLES
                and getattr(args, "log_format", "human") == "human")
    if announce:
        print(f"gpumorph: setting up the morph of {pair.n_triangles:,} triangles on {device} ...",
              file=sys.stderr, end="", flush=True)
    try:
        morph = Morph(pair, device=device, **options)
    except ValueError as error:
        raise UsageError(str(error)) from None
    if announce:
        print(f" {time.perf_counter() - start:.1f} s ({morph.solver.name} solver)", file=sys.stderr)
    return morph


def cmd_check(args) -> int:
    check_plot_output(args)  # before any work
    pair = load_pair(args)
    check_root(args.root, pair)
    device = resolve_device(args.device)
    frames = args.sample_frames
    options = morph_options_from(args, pair) if frames else {}
    try:
        report = check(pair, angles=args.angles, device=device, root=args.root, frames=frames,
                       weights=options.get("weights", "uniform"), solver=options.get("solver", "auto"),
                       solver_options=solver_options_from(args, device) if frames else None)
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(json.dumps(report, indent=1) if args.json else format_check(report))
    write_check_plot(args, pair, report)
    findings = pair_findings(report) if args.strict else []
    if findings:
        where = "the JSON report on stdout" if args.json else "the report above"
        raise RenderError(f"--strict: {len(findings)} finding(s) about the pair (see {where})")
    return 0


def _warn_findings(args, report: dict) -> None:
    """Warn of the pair's findings; with --strict they fail the command (exit 1) before any output
    is written."""
    findings = warn_findings(report)
    if findings and getattr(args, "strict", False):
        raise RenderError(f"--strict: {len(findings)} finding(s) about the pair (above); nothing was written")


@contextlib.contextmanager
def writing(*paths):
    """Yield a temporary path for each of ``paths`` (with its suffix: writers pick the format by
    it), renamed into place at the end; a failure to write (a full disk) is a RenderError
    naming the output, and leaves no file behind."""
    try:
        with contextlib.ExitStack() as stack:
            yield [stack.enter_context(replaced_atomically(path, os.path.splitext(path)[1][1:] or None))
                   for path in paths]
    except OSError as error:
        raise RenderError(f"writing {' and '.join(paths)}: {error.strerror or error}") from None


def cmd_interpolate(args) -> int:
    times = parse_times(args.times)
    if not args.output.endswith(".npz"):
        raise UsageError(f"-o {args.output!r}: interpolate writes a .npz file")
    check_new_file(args.output, args.overwrite)  # before any work
    pair = load_pair(args)
    morph = build_morph(args, pair)
    _warn_findings(args, morph.report)
    V, unconverged = _solved_frames(morph, times, args.allow_unconverged)
    with writing(args.output) as (temporary,):
        np.savez(temporary, t=times, V=V, angles=morph.angles)
    accepted = f", {len(unconverged)} of them unconverged (accepted: --allow-unconverged)" if unconverged else ""
    print(f"wrote {args.output}: {len(times)} frame(s) of {pair.n_vertices} vertices{accepted}", file=sys.stderr)
    return 0


def _solved_frames(morph, times: np.ndarray, allow_unconverged: bool) -> tuple[np.ndarray, list[int]]:
    """(V (k, n, 2) at each of ``times``, as morph.frames solves them; the indices of those whose
    solve missed its tolerance). A RenderError, before anything is written, where a frame's
    vertices are not finite, or (without ``allow_unconverged``) a solve did not converge."""
    V = np.empty((len(times), morph.pair.n_vertices, 2))
    unconverged, infos = [], {}
    for k, X in morph.frame_sequence(times):
        V[k] = X.numpy()
        info = morph.info
        if info is not None and not info["converged"]:
            unconverged.append(k)
            infos[k] = info
    broken = [k for k in range(len(times)) if not np.isfinite(V[k]).all()]
    if broken:
        raise RenderError(f"the vertices at t = {_listed(times[broken])} are not finite (NaN or infinite): "
                          f"nothing was written")
    if unconverged and not allow_unconverged:
        info = infos[unconverged[0]]
        raise RenderError(f"the {morph.solver.name} solver did not converge at t = {_listed(times[unconverged])} "
                          f"(at t = {times[unconverged[0]]:g}: residual {info['residual']:.3g} after "
                          f"{info['iterations']} iterations, tolerance {info['tolerance']:.3g}): nothing was written; "
                          "raise --max-iter, loosen --tol, or accept them with --allow-unconverged")
    return V, unconverged


def _listed(values, most: int = 5) -> str:
    """"0, 0.5, 1" or "0, 0.1, 0.2, 0.3, 0.4 and 7 more"."""
    shown = ", ".join(f"{value:g}" for value in values[:most])
    return shown + (f" and {len(values) - most} more" if len(values) > most else "")


def cmd_example(args) -> int:
    if args.list:
        for name, make in sorted(gallery.EXAMPLES.items()):
            doc = (make.__doc__ or "").strip().splitlines()[0] if make.__doc__ else ""
            print(f"{name:8} {doc}")
        return 0
    if not args.name:
        raise UsageError(f"name an example ({example_names()}), or give --list")
    if not args.output:
        raise UsageError("-o is required: a .npz pair, or two mesh files SRC DST (.obj, .off, .ply)")
    outputs = args.output
    if len(outputs) == 1 and not outputs[0].endswith(".npz"):
        raise UsageError(f"-o {outputs[0]!r}: one output is a .npz pair; give two mesh files for SRC DST")
    if len(outputs) > 2:
        raise UsageError(f"-o takes one .npz or two mesh files, got {len(outputs)} paths")
    for output in outputs:
        check_new_file(output, args.overwrite)  # before the pair is made
    if len(outputs) == 2:
        for output in outputs:
            if os.path.splitext(output)[1].lower() not in MESH_SUFFIXES:
                raise UsageError(f"-o {output!r}: SRC and DST are mesh files ({', '.join(MESH_SUFFIXES)}); "
                                 "a .npz pair is written alone: -o pair.npz")
        if os.path.realpath(outputs[0]) == os.path.realpath(outputs[1]):
            raise UsageError(f"-o {outputs[0]} {outputs[1]}: SRC and DST are the same file; give two paths")
    if args.triangles:
        estimate = MemoryEstimate()
        estimate.add("building the example", "host", EXAMPLE_BYTES_PER_TRIANGLE * args.triangles)
        check_memory(estimate, "cpu", args.max_memory)
    try:
        pair = gallery.example(args.name, args.triangles)
    except (KeyError, ValueError) as error:
        raise UsageError(str(error.args[0]) if error.args else str(error)) from None
    with writing(*outputs) as temporaries:
        pair.save(*temporaries)
    print(f"wrote {' and '.join(outputs)}: {pair.n_vertices} vertices, {pair.n_triangles} triangles",
          file=sys.stderr)
    return 0


def cmd_render(args) -> int:
    # bad options, an output that cannot be written and a bad input are exit 2 before any work,
    # in a dry run too
    resolve_auto_fill(args)
    render_settings_from(args)
    encode_options_from(args)
    count = args.count
    timeline = chain_timeline(args)  # keyframe chains, --hold, --pingpong (cli/chain.py), or None
    if timeline is not None:
        args.timeline, args.count = timeline, len(timeline)
    requested_frames(args.frames, args.count, describe_count(args, count))
    check_render_output(args)
    check_contact_sheet(args)
    on_farm = bool(args.workers or args.scheduler)
    if timeline is not None:
        make_morph, pairs = chain_morph(args, load_pair, build_morph)
        texture = None
        if getattr(args, "texture", None) or getattr(args, "target_fill", None):
            if len(pairs) > 1:
                flag = "--texture" if getattr(args, "texture", None) else "--target-fill"
                raise UsageError(f"{flag} takes a pair (a .npz, two mesh files or --example), not a keyframe chain")
            texture = _texture_for(args, pairs[0], on_farm)
        if args.dry_run:
            return run_dry_run(args, _farm_chunks(args) if on_farm else None)
        return (run_farm(args, pairs if len(pairs) > 1 else pairs[0]) if on_farm
                else run_render(args, make_morph, texture))
    pair = load_pair(args)
    texture = _texture_for(args, pair, on_farm)
    if args.dry_run:
        return run_dry_run(args, _farm_chunks(args) if on_farm else None)
    if on_farm:
        return run_farm(args, pair)

    def make_morph():
        morph = build_morph(args, pair)
        _warn_findings(args, morph.report)
        return morph

    # The Morph is built only if some frame is not there yet: a re-run of a finished job is quick.
    return run_render(args, make_morph, texture)


def _texture_for(args, pair, on_farm: bool):
    """The Texturing of the --texture options for ``pair``, or None; images are read here, so a
    bad one is exit 2 before any work; the farm does not take textures."""
    texture = texturing_from(args, pair)
    if texture is not None and on_farm:
        flag = "--texture" if getattr(args, "texture", None) else "--target-fill"
        raise UsageError(f"{flag} renders in one process: the render farm (--workers, --scheduler) "
                         "does not take it")
    return texture


def run_dry_run(args, extra: dict | None = None) -> int:
    """``gpumorph render ... --dry-run``: check the options, print the plan as JSON; return 0."""
    render_settings_from(args)  # bad options are usage errors in a dry run too
    return print_plan(args, extra)


def _farm_chunks(args) -> dict:
    """What a dry run adds to the plan on a farm: {"chunks": the frames of each task}."""
    farm.check_output(args.output)
    plan = plan_frames(args.output, args.count, args.frames, ease=args.ease, overwrite=args.overwrite,
                       times=getattr(args, "timeline", None))
    return {"chunks": farm.chunk_frames([item["frame"] for item in plan if item["action"] == "render"],
                                        args.chunk_size)}


def _render_and_report(args, render, *summary_keys) -> int:
    """Run ``render(on_frame, progress)`` -> summary until done or stopped by a signal, log each
    finished frame (JSON), report the outcome (with ``summary_keys`` of the summary); the exit code."""
    log_format = getattr(args, "log_format", "human")
    finished = []
    mark_written(args.output, whole=False)  # a video this process wrote before is not this run's

    def on_frame(record):
        finished.append(record)
        if log_format == "json":
            emit_json({"event": "frame", **record})

    try:
        with stop_on_signals():
            summary = render(on_frame, False if log_format == "json" else None)
    except Interrupted as error:
        return report_interrupted(args, error, sum(record["status"] != "failed" for record in finished))
    return report_outcome(args, summary, **{key: summary[key] for key in summary_keys})


def run_render(args, morph, texture=None) -> int:
    """Render in this process as the parsed ``args`` ask and report; return the exit code.

    morph: a Morph, or a function of no arguments that builds it (only if some frame needs it).
    texture: a Texturing (gpumorph.render) for textured frames, or None.
    0: every requested frame exists; 1: some failed (listed); 128 + signal when interrupted.
    """
    if getattr(args, "dry_run", False):
        return run_dry_run(args)
    settings = render_settings_from(args)
    encoding = encode_options_from(args)
    check_render_output(args)
    sheet = contact_sheet_of(args)

    def render(on_frame, progress):
        summary = render_animation(
            morph,
            args.output,
            count=args.count,
            ease=args.ease,
            gl_device=args.gl_device,
            frames=getattr(args, "frames", None),
            overwrite=getattr(args, "overwrite", False),
            allow_unconverged=getattr(args, "allow_unconverged", False),
            times=getattr(args, "timeline", None),
            progress=progress,
            on_frame=on_frame,
            texture=texture,
            **{key: settings[key] for key in ("size", "samples", "view", "fps", "quality", "colormap",
                                              "wireframe", "highlight_degenerate", "background", "gl_backend",
                                              "preset")},
            **encoding,
            contact_sheet=sheet,
        )
        write_contact_sheet(sheet, getattr(args, "log_format", "human"))
        return summary

    return _render_and_report(args, render)


def run_farm(args, pair) -> int:
    """``gpumorph render ... --workers N | --scheduler ADDRESS``: render, report, the exit code.
    pair: the MeshPair, or a keyframe chain's segment pairs (a list, see cli/chain.py)."""
    farm.check_output(args.output)
    pairs = pair if isinstance(pair, list) else [pair]
    options = morph_options_from(args, pairs[0])
    device = args.device
    if device == "auto" and (args.tol is not None or args.max_iter is not None):
        # a local cluster's auto device is this host's; a scheduler's workers pick their own
        device = None if args.scheduler else resolve_device("auto")
    options["solver_options"] = solver_options_from(args, device)
    farm.require_distributed()
    settings = render_settings_from(args)
    # the workers build the Morphs; the pair's findings need no solver, so the client has them
    reports = [check(each, angles=args.angles, device=host_device(), root=args.root) for each in pairs]
    if len(pairs) > 1:
        warn_segments(args, reports, args.pair)
    else:
        _warn_findings(args, reports[0])
    timeline = getattr(args, "timeline", None)

    def render(on_frame, progress):
        job = {key: getattr(args, key) for key in ("count", "frames", "workers", "scheduler", "chunk_size", "retries",
                                                   "device", "gl_device", "ease", "overwrite", "allow_unconverged")}
        return farm.render_farm(chain_source(args) or pair_source(args), args.output, morph_options=options,
                                on_frame=on_frame, progress=progress, timeline=timeline.job() if timeline else None,
                                **job, **{key: settings[key] for key in farm.RENDER_OPTIONS})

    return _render_and_report(args, render, "workers", "chunks")
