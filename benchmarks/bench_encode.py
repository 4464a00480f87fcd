"""Does export wait for anything but its encoder? The encoder-alone ceiling against the whole
export, for PNG and x264 presets, and chunked parallel x264 (--encode-jobs) against one process.

    python benchmarks/bench_encode.py --size 640x360 --frames 24 --triangles 2000      # a CPU machine
    python benchmarks/bench_encode.py --size 4k --frames 120 --triangles 1000000 --device cuda:0

(a) ceiling: the frames rendered first and held in memory (RGB for PNG, the YUV 4:2:0 bytes the
    MP4 route sends where the renderer converts on the GPU), then fed straight to the writer the
    export uses (PngSequence; VideoWriter, or ChunkedVideoWriter for jobs > 1): writer start-up,
    encoding and the final rename, nothing else.
(b) export: the whole `render_animation` call through the public API (its own GL context,
    renderer, solves, readback, encoder start-up), with the Morph set up beforehand, its key
    frames included (issue 16 counts them in the set-up; (a)'s frames are solved the export's
    way first), and a fixed view (--fit-view adds the view-fitting pass). --cold-png adds a
    PNG export of a Morph just built, which solves its key frames and first block inside the
    export, as a first export does.
(c) chunked: x264 at --chunk-preset (medium) with --encode-jobs J for each J of --jobs up to the
    usable cores: ceiling and export as above, and the export's speedup over J = 1.

Rates are frames/s (frames / wall seconds); ratio = export / ceiling (the goal: >= 0.9);
"1st" columns: seconds from the start of the ceiling's or the export's run until the call
that hands its first frame to the writer begins (for the export, its start-up: context,
renderer, the first frames' solves, draws and readback);
each export row's second line: where the export's main thread spent the run, submitting frames
to the renderer (upload, draw, readback start), collecting them (waiting for the pixels and
copying them to the host), handing them to the writer (PNG: waiting while the encoder threads
hold enough frames; MP4: the pipe to ffmpeg), and the rest (the solves, set-up, Python), and
the route of the host copy (--host-copy);
--repeat R keeps the best of R runs of each row.
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np
import warp as wp

from gpumorph import Morph, gallery
from gpumorph.cli.values import parse_size
from gpumorph.devices import init_quiet
from gpumorph.export import PngSequence, animation, plan_frames, png, png_workers, render_animation
from gpumorph.export.chunked import open_video_writer, usable_cores
from gpumorph.render import Renderer, create_context, fit_view, readback


def precompute(morph, ctx, size, samples, frames, view, yuv420):
    """The frames of the export, rendered once: (RGB images, YUV 4:2:0 bytes or None).

    They are solved as the export solves them (``frame_sequence``: aligned blocks, from the key
    frames), so the key frames, which issue 16 counts in the set-up, and the block solver's
    first use are paid here, before any row."""
    on_device = wp.get_device(morph.device).is_cuda
    renderer = Renderer(ctx, morph.triangles, morph.angles, size=size, samples=samples, view=view)
    yuv420 = yuv420 and renderer.supports_yuv420
    rgb, yuv = [], []
    times = np.linspace(0.0, 1.0, frames)
    try:
        for k, V in morph.frame_sequence(times):
            t = float(times[k])
            draw = renderer.render_device if on_device else renderer.render
            V = V if on_device else V.numpy()
            rgb.append(draw(V, t))
            if yuv420:
                yuv.append(draw(V, t, yuv420=True))
    finally:
        renderer.release()
    return rgb, (yuv if yuv420 else None)


def best(repeat, run):
    """Of ``repeat`` results of ``run()``, the one with the highest rate (its first item)."""
    return max((run() for _ in range(repeat)), key=lambda result: result[0])


def png_ceiling(folder, frames):
    items = plan_frames(os.path.join(folder, "c_####.png"), len(frames), overwrite=True)
    start = time.perf_counter()
    handed = []
    writer = PngSequence(png_workers(), lambda record: None)
    for item, image in zip(items, frames):
        handed.append(time.perf_counter())
        writer.write(item, image, start)
    writer.close()
    return len(frames) / (time.perf_counter() - start), handed[0] - start


@contextlib.contextmanager
def _not_encoded():
    """PNG frames that the export's writer takes and drops, unencoded (their lent pixel
    buffers given back at once): the export's rate without its encoders."""
    saved = png.write_png

    def drop(path, image, compress_level=None, *, on_read=None):
        if on_read is not None:
            on_read()

    png.write_png = drop
    try:
        yield
    finally:
        png.write_png = saved


def video_ceiling(path, frames, settings, yuv420_size):
    start = time.perf_counter()
    handed = []
    writer = open_video_writer(path, "mp4", settings, len(frames), yuv420_size=yuv420_size)
    try:
        for k, image in enumerate(frames):
            handed.append(time.perf_counter())
            writer.write(k, image)
    except BaseException:
        writer.close(discard=True)
        raise
    writer.close()
    return len(frames) / (time.perf_counter() - start), handed[0] - start


class _Probe:
    """Where the export's main thread spends its time, by wrapping for the duration (a
    benchmark's probe) the renderer's submit (upload, draw, start of the readback) and collect
    (the wait for a frame's pixels and their copy to the host), and the writer's write (for
    PNG: waiting while the encoder threads hold enough frames; for MP4: the pipe to ffmpeg).
    Also when the export first hands a frame to its writer (PNG records come later, once
    encoded)."""

    def __init__(self):
        self.at = None
        self.host_copy = None
        self.seconds = {"submit": 0.0, "collect": 0.0, "write": 0.0}

    def _timed(self, name, call):
        def timed(*args, **kwargs):
            if name == "submit" and self.host_copy is None:
                self.host_copy = args[0]._readback.host_copy  # the renderer's route to the host
            start = time.perf_counter()
            if name == "write" and self.at is None:
                self.at = start
            try:
                return call(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - start
        return timed

    def __enter__(self):
        probe = self
        self._saved = animation.PngSequence, animation.open_video_writer, Renderer.submit, Renderer.collect

        class Sequence(animation.PngSequence):
            def write(self, *args, **kwargs):
                return probe._timed("write", super().write)(*args, **kwargs)

        def open_writer(*args, **kwargs):
            writer = self._saved[1](*args, **kwargs)
            writer.write = self._timed("write", writer.write)
            return writer

        animation.PngSequence, animation.open_video_writer = Sequence, open_writer
        Renderer.submit = self._timed("submit", self._saved[2])
        Renderer.collect = self._timed("collect", self._saved[3])
        return self

    def __exit__(self, *exc):
        animation.PngSequence, animation.open_video_writer, Renderer.submit, Renderer.collect = self._saved


def export_rate(morph, output, frames, size, samples, view, **options):
    """(frames/s of the whole export, seconds until it first handed a frame to its writer, the
    main thread's seconds: {"submit", "collect", "write", "other", "whole"})."""
    start = time.perf_counter()
    with _Probe() as probe:
        render_animation(morph, output, count=frames, size=size, samples=samples, view=view, progress=False,
                         overwrite=True, **options)
    whole = time.perf_counter() - start
    seconds = {**probe.seconds, "other": whole - sum(probe.seconds.values()), "whole": whole,
               "host_copy": probe.host_copy}
    return frames / whole, probe.at - start, seconds


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", default="4k")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--triangles", type=int, default=100_000)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--device", default=None, help="default: cuda:0 when present, else cpu")
    parser.add_argument("--presets", default="medium,fast,veryfast,ultrafast", help="x264 presets of (a) and (b)")
    parser.add_argument("--chunk-preset", default="medium", help="x264 preset of the chunked rows (c)")
    parser.add_argument("--jobs", default="1,2,4,8,16", help="encode jobs of (c), those up to the usable cores")
    parser.add_argument("--no-png", action="store_true", help="skip the PNG rows")
    parser.add_argument("--fit-view", action="store_true", help="exports fit their view (one more solve pass)")
    parser.add_argument("--cold-png", action="store_true",
                        help="a PNG row more: the export of a Morph just built (its key frames solved in the export)")
    parser.add_argument("--host-copy", choices=readback.HOST_COPIES, default=None,
                        help=f"how the exports copy frames to the host (default {readback.HOST_COPY}; "
                             "see gpumorph.render.readback)")
    parser.add_argument("--pending-extra", type=int, default=None,
                        help=f"frames a PNG writer holds beyond one per thread, ceiling and export alike "
                             f"(default {png.PENDING_EXTRA}; gpumorph.export.png.PENDING_EXTRA)")
    parser.add_argument("--hold-context", action="store_true",
                        help="exports keep their GL context current through the loop (animation.HOLD_CONTEXT)")
    parser.add_argument("--pipeline-depth", type=int, default=None,
                        help=f"frames in the renderer's pipeline (default {Renderer.PIPELINE_DEPTH})")
    parser.add_argument("--null-png", action="store_true",
                        help="the PNG export's frames are not encoded or written: what the export's own "
                             "thread reaches without encoders (its ratio to the encoders' ceiling)")
    parser.add_argument("--switch-interval", type=float, default=None,
                        help="Python's thread switch interval in seconds (sys.setswitchinterval; default 0.005)")
    parser.add_argument("--repeat", type=int, default=1, help="best of R runs per row (default 1)")
    parser.add_argument("--folder", default=None, help="where the outputs go (default: a temporary folder)")
    args = parser.parse_args(argv)
    if args.host_copy is not None:
        readback.HOST_COPY = args.host_copy
    if args.pending_extra is not None:
        png.PENDING_EXTRA = args.pending_extra
    animation.HOLD_CONTEXT = args.hold_context
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    if args.pipeline_depth is not None:
        Renderer.PIPELINE_DEPTH = args.pipeline_depth
    init_quiet()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    size = parse_size(args.size)
    cores = usable_cores()
    pair = gallery.vortex(args.triangles, layout="grid")
    ctx = create_context("egl", device_index=None)
    print(f"# gpumorph bench_encode  {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC  "
          f"{platform.node()}  {wp.get_device(device).name}  GL: {ctx.info['GL_RENDERER']}  cores: {cores}")
    start = time.perf_counter()
    morph = Morph(pair, device=device)
    print(f"# {pair.n_triangles} triangles, {pair.n_vertices} vertices ({morph.solver.name} solver on {device}, "
          f"set up in {time.perf_counter() - start:.1f} s, not timed below), {size[0]}x{size[1]}, "
          f"{args.samples}x MSAA, {args.frames} frames at {args.fps:g} fps, "
          f"{'fitted' if args.fit_view else 'fixed'} view, best of {args.repeat}, PNG: {png_workers()} threads "
          f"and {png.PENDING_EXTRA} frames more; renderer pipeline {Renderer.PIPELINE_DEPTH} frames; "
          f"context {'held through' if animation.HOLD_CONTEXT else 'made current in each call'}; "
          f"switch interval {sys.getswitchinterval() * 1e3:g} ms")
    view = fit_view((-1.5, 1.5, -1.5, 1.5), size)
    export_view = None if args.fit_view else view
    start = time.perf_counter()
    rgb, yuv = precompute(morph, ctx, size, args.samples, args.frames, view, yuv420=True)
    ctx.release()
    print(f"# frames precomputed in {time.perf_counter() - start:.1f} s, the export's way (its key frames: "
          f"{morph.key_seconds:.2f} s) ({'YUV 4:2:0 from the GPU' if yuv is not None else 'RGB: no GPU YUV route'} for MP4)")
    video_frames, yuv_size = (yuv, size) if yuv is not None else (rgb, None)
    folder = args.folder or tempfile.mkdtemp(prefix="bench_encode_")
    os.makedirs(folder, exist_ok=True)
    rows = []

    def row(label, jobs, ceiling, export, output=None):
        (ceiling, ceiling_first), (export, export_first, seconds) = ceiling, export
        megabytes = os.path.getsize(output) / 1e6 if output and os.path.exists(output) else float("nan")
        rows.append((label, jobs, ceiling, export, megabytes))
        print(f"{label:>18} {jobs:>5} {ceiling:>12.2f} {export:>11.2f} {export / ceiling:>7.2f} {megabytes:>8.1f} "
              f"{ceiling_first:>10.3f} {export_first:>10.3f}", flush=True)
        print(f"{'':>18} {'':>5} the export's main thread: " + ", ".join(
            f"{name} {seconds[name]:.3f} s" for name in ("submit", "collect", "write", "other")) +
            f" of {seconds['whole']:.3f} s (host copy: {seconds['host_copy']})", flush=True)

    common = {"fps": args.fps, "quality": None, "background": (1.0, 1.0, 1.0)}
    print(f"{'output':>18} {'jobs':>5} {'ceiling fps':>12} {'export fps':>11} {'ratio':>7} {'MB':>8} "
          f"{'ceiling 1st':>10} {'export 1st':>10}")
    try:
        if not args.no_png:
            ceiling = best(args.repeat, lambda: png_ceiling(folder, rgb))
            export = best(args.repeat, lambda: export_rate(morph, os.path.join(folder, "e_####.png"), args.frames,
                                                           size, args.samples, export_view))
            row("png", png_workers(), ceiling, export)
            if args.null_png:
                with _not_encoded():
                    export = best(args.repeat, lambda: export_rate(morph, os.path.join(folder, "n_####.png"),
                                                                   args.frames, size, args.samples, export_view))
                row("png, not encoded", png_workers(), ceiling, export)
            if args.cold_png:
                fresh = Morph(pair, device=device)
                export = export_rate(fresh, os.path.join(folder, "e_cold_####.png"), args.frames, size,
                                     args.samples, export_view)
                row("png, cold Morph", png_workers(), ceiling, export)
                del fresh
        for preset in [p for p in args.presets.split(",") if p]:
            settings = {**common, "preset": preset, "encode_jobs": 1, "encoder": "x264"}
            path, out = os.path.join(folder, f"c_{preset}.mp4"), os.path.join(folder, f"e_{preset}.mp4")
            ceiling = best(args.repeat, lambda: video_ceiling(path, video_frames, settings, yuv_size))
            export = best(args.repeat, lambda: export_rate(morph, out, args.frames, size, args.samples, export_view,
                                                           preset=preset, fps=args.fps))
            row(f"mp4 x264 {preset}", 1, ceiling, export, out)
        first = None
        for jobs in [int(j) for j in args.jobs.split(",") if j and int(j) <= cores]:
            preset = args.chunk_preset
            settings = {**common, "preset": preset, "encode_jobs": jobs, "encoder": "x264"}
            path, out = os.path.join(folder, f"c_{preset}_j{jobs}.mp4"), os.path.join(folder, f"e_{preset}_j{jobs}.mp4")
            ceiling = best(args.repeat, lambda: video_ceiling(path, video_frames, settings, yuv_size))
            export = best(args.repeat, lambda: export_rate(morph, out, args.frames, size, args.samples, export_view,
                                                           preset=preset, fps=args.fps, encode_jobs=jobs))
            row(f"chunked {preset}", jobs, ceiling, export, out)
            first = first or (jobs, export[0])
            print(f"{'':>18} {'':>5} export speedup over {first[0]} job{'s' if first[0] > 1 else ''}: "
                  f"{export[0] / first[1]:.2f}x", flush=True)
    finally:
        if args.folder is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
