"""End to end: solve + render + readback + encode, per stage and as whole exports, against the
CPU reference path (direct solve on the CPU, host upload) measured in the same run.

    python benchmarks/bench_render.py --triangles 100000 --size 1280x720 --frames 24
    python benchmarks/bench_render.py --triangles 1000000 --size 4k --samples 4 --frames 120 --device cuda:0

"fps" is a whole export (start-up included); "steady" the rate once it runs (frames after the
first quarter).

Stages are timed one frame at a time with the device synchronised (the "where each millisecond
goes" table); the exports (PNG sequence, MP4) run the real pipeline of `render_animation`, in
which encoding overlaps solving and drawing.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import tempfile
import time

import numpy as np
import warp as wp

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet
from gpumorph.export import render_animation, write_png
from gpumorph.cli.values import parse_size
from gpumorph.render import Renderer, create_context, fit_view


def _sync(device):
    wp.synchronize_device(device)


def stage_times(morph, ctx, size, samples, frames, view):
    """Median milliseconds per frame of: vertex update, draw + RGB readback, PNG encode, draw +
    GPU YUV 4:2:0 conversion + readback, and handing those YUV bytes to ffmpeg's H.264 encoder
    (the MP4 route; ffmpeg encodes in its own threads, so this shows when the pipe is full)."""
    import imageio_ffmpeg

    device = morph.device
    on_device = wp.get_device(device).is_cuda
    renderer = Renderer(ctx, morph.triangles, morph.angles, size=size, samples=samples, view=view)
    times = np.linspace(0.0, 1.0, frames)
    solve, draw, png, draw_yuv, mp4 = [], [], [], [], []
    folder = tempfile.mkdtemp()
    writer = imageio_ffmpeg.write_frames(os.path.join(folder, "x.mp4"), size, pix_fmt_in="yuv420p", fps=30,
                                         codec="libx264", quality=8, macro_block_size=1, ffmpeg_log_level="error")
    writer.send(None)
    try:
        for i, t in enumerate(times):
            _sync(device)
            start = time.perf_counter()
            V = morph.vertices_device(t) if on_device else morph.vertices(t)
            _sync(device)
            mid = time.perf_counter()
            image = renderer.render_device(V, t) if on_device else renderer.render(V, t)
            end = time.perf_counter()
            write_png(os.path.join(folder, f"f{i}.png"), image)
            png_end = time.perf_counter()
            yuv = renderer.render_device(V, t, yuv420=True) if on_device else renderer.render(V, t, yuv420=True)
            yuv_end = time.perf_counter()
            writer.send(yuv)
            mp4_end = time.perf_counter()
            if i:  # the first frame compiles kernels and starts ffmpeg
                solve.append(mid - start)
                draw.append(end - mid)
                png.append(png_end - end)
                draw_yuv.append(yuv_end - png_end)
                mp4.append(mp4_end - yuv_end)
    finally:
        writer.close()
        renderer.release()
        shutil.rmtree(folder, ignore_errors=True)
    return {k: 1e3 * float(np.median(v)) for k, v in
            {"solve_ms": solve, "render_readback_ms": draw, "png_ms": png, "render_yuv_ms": draw_yuv,
             "mp4_ms": mp4}.items()}


def gl_stages(morph, ctx, size, samples, frames, view):
    """Median milliseconds of each stage of one frame (Renderer.profile: the GPU is waited for
    after each), for RGB and YUV 4:2:0 readback at ``samples``, and for RGB without MSAA and
    without the flipped-triangle highlight pass."""
    device = morph.device
    on_device = wp.get_device(device).is_cuda
    rows = []
    configs = [(samples, True, False), (samples, True, True), (0, True, False), (samples, False, False)]
    for n_samples, highlight, yuv420 in configs:
        renderer = Renderer(ctx, morph.triangles, morph.angles, size=size, samples=n_samples, view=view,
                            highlight_degenerate=highlight)
        renderer.profile = True
        stages = {}
        try:
            for i, t in enumerate(np.linspace(0.0, 1.0, frames)):
                V = morph.vertices_device(t) if on_device else morph.vertices(t)
                wp.synchronize_device(device)
                renderer.submit(V, t, yuv420)
                renderer.collect()
                if i:
                    for k, v in renderer.last_stages.items():
                        stages.setdefault(k, []).append(v)
        finally:
            renderer.release()
        label = f"{n_samples}x MSAA, {'yuv420' if yuv420 else 'rgb'}{'' if highlight else ', no highlight pass'}"
        rows.append((label, {k: float(np.median(v)) for k, v in stages.items()}))
    return rows


def export_rate(morph, output, frames, size, samples, view, preset=None):
    """(frames/s of the whole export, steady frames/s, summary): the whole export counts the
    context, renderer and encoder start-up and the view-fitting pass; the steady rate is that
    of the frames finished after the first quarter (at least two frames later)."""
    finished = []
    start = time.perf_counter()
    summary = render_animation(morph, output, count=frames, size=size, samples=samples, view=view, progress=False,
                               on_frame=lambda record: finished.append(time.perf_counter()), preset=preset)
    whole = frames / (time.perf_counter() - start)
    first = max(2, len(finished) // 4)
    steady = (len(finished) - 1 - first) / (finished[-1] - finished[first]) if len(finished) > first + 1 else float("nan")
    return whole, steady, summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--triangles", type=int, default=100_000)
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--device", default=None, help="default: cuda:0 when present, else cpu")
    parser.add_argument("--no-reference", action="store_true", help="skip the CPU reference rows")
    parser.add_argument("--presets", default="", help="also time the MP4 export of the device path with these "
                        "x264 presets, e.g. veryfast,ultrafast (the table's MP4 columns use the default)")
    args = parser.parse_args(argv)
    init_quiet()
    device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    size = parse_size(args.size)
    pair = gallery.vortex(args.triangles, layout="grid")
    ctx = create_context("egl", device_index=None)
    print(f"# gpumorph bench_render  {datetime.date.today()}  {platform.node()}  {wp.get_device(device).name}  "
          f"GL: {ctx.info['GL_RENDERER']}  cores: {os.cpu_count()}")
    print(f"# {pair.n_triangles} triangles, {pair.n_vertices} vertices, {size[0]}x{size[1]}, {args.samples}x MSAA, "
          f"{args.frames} frames")
    view = fit_view((-1.5, 1.5, -1.5, 1.5), size)
    runs = [("reference", "cpu", "direct")] if not args.no_reference else []
    runs.append(("this", device, "auto"))
    rows = {}
    for label, dev, solver in runs:
        start = time.perf_counter()
        morph = Morph(pair, device=dev, solver=solver)
        setup = time.perf_counter() - start
        stages = stage_times(morph, ctx, size, args.samples, min(args.frames, 12), view)
        if label == "this":
            print(f"# where a frame's milliseconds go on {dev} (GPU waited for after each stage):")
            for label_, parts in gl_stages(morph, ctx, size, args.samples, 6, view):
                total = sum(parts.values())
                print(f"#   {label_:>36}: " + "  ".join(f"{k} {v:.2f}" for k, v in parts.items())
                      + f"  = {total:.2f} ms")
        folder = tempfile.mkdtemp()
        try:
            png_fps, png_steady, _ = export_rate(morph, os.path.join(folder, "f_####.png"), args.frames, size,
                                                 args.samples, view)
            mp4_fps, mp4_steady, _ = export_rate(morph, os.path.join(folder, "out.mp4"), args.frames, size,
                                                 args.samples, view)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if label == "this" and args.presets:
            folder = tempfile.mkdtemp()
            try:
                for preset in args.presets.split(","):
                    fps, steady, _ = export_rate(morph, os.path.join(folder, f"{preset}.mp4"), args.frames, size,
                                                 args.samples, view, preset=preset)
                    mb = os.path.getsize(os.path.join(folder, f"{preset}.mp4")) / 1e6
                    print(f"# MP4, x264 preset {preset}: {fps:.2f} frames/s whole export, {steady:.2f} steady, "
                          f"{mb:.1f} MB")
            finally:
                shutil.rmtree(folder, ignore_errors=True)
        rows[label] = {"device": dev, "solver": morph.solver.name, "setup_s": setup, **stages,
                       "png_fps": png_fps, "mp4_fps": mp4_fps, "png_steady": png_steady, "mp4_steady": mp4_steady}
    print(f"{'path':>10} {'device':>7} {'solver':>7} {'setup s':>8} {'solve ms':>9} {'draw+read ms':>13} "
          f"{'png ms':>8} {'draw+yuv ms':>12} {'h264 ms':>8} {'PNG seq fps':>12} {'steady':>7} {'MP4 fps':>8} "
          f"{'steady':>7} {'x ref':>6}")
    ref = rows.get("reference")
    for label, r in rows.items():
        ratio = r["mp4_fps"] / ref["mp4_fps"] if ref else float("nan")
        print(f"{label:>10} {r['device']:>7} {r['solver']:>7} {r['setup_s']:>8.2f} {r['solve_ms']:>9.2f} "
              f"{r['render_readback_ms']:>13.2f} {r['png_ms']:>8.2f} {r['render_yuv_ms']:>12.2f} {r['mp4_ms']:>8.2f} "
              f"{r['png_fps']:>12.2f} {r['png_steady']:>7.2f} "
              f"{r['mp4_fps']:>8.2f} {r['mp4_steady']:>7.2f} {ratio:>6.2f}")


if __name__ == "__main__":
    main()
