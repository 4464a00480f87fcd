"""Where a PNG frame's GPU time goes, and what would shorten it: the draw and the readback of
one frame, each in variants, with nothing else running (no solve, no encoder).

    python benchmarks/bench_draw.py --triangles 20000 --size 640x360                 # a CPU machine
    python benchmarks/bench_draw.py --triangles 1000000 --size 4k --device cuda:0

Draw rows (the mesh's source positions, the frame's multisampled target; GPU time by a GL timer
query, median of --repeat):
  fill        gpumorph's fill program (the colormap lookup per fragment)
  constant    one constant colour per fragment: the rasteriser and ROPs alone
  per-tri     one packed RGBA8 colour per triangle read by gl_PrimitiveID: the lookup moved off
              the fragments (the colours computed elsewhere, e.g. by a kernel each frame)
  resolve     the multisample resolve into the single-sample target (copy_framebuffer)
Readback rows (from the resolved target):
  pbo rgb     read_into a pixel buffer (3 components, the PNG route), then the host's read of it
  pbo rgba    the same with 4 components
  cuda rgba   read_into a pixel buffer registered with CUDA, which copies it to pinned host
              memory on its own stream (CUDA devices only)
Pipelined rows: --frames frames drawn, resolved and read back with 3 in flight, the way an
export runs, for the pbo and cuda routes: frames/s and milliseconds a frame.
"""
from __future__ import annotations

import argparse
import datetime
import platform
import time
from collections import deque

import moderngl
import numpy as np
import warp as wp

from gpumorph import gallery
from gpumorph.cli.values import parse_size
from gpumorph.devices import init_quiet
from gpumorph.render import create_context, fit_view
from gpumorph.render.colormaps import get_colormap
from gpumorph.render.programs import compile_program

VERTEX = """#version 430 core
in vec2 position;
uniform vec2 scale;
void main() { gl_Position = vec4(position * scale, 0.0, 1.0); }
"""
CONSTANT = """#version 430 core
out vec4 color;
void main() { color = vec4(0.9, 0.5, 0.2, 1.0); }
"""
PER_TRIANGLE = """#version 430 core
layout(std430, binding = 2) readonly buffer Colors { uint colors[]; };
out vec4 color;
void main() { color = unpackUnorm4x8(colors[gl_PrimitiveID]); }
"""


def median_gpu_ms(ctx, run, repeat):
    """Median GPU milliseconds of run() by a GL timer query, after one warm-up."""
    run()
    ctx.finish()
    times = []
    for _ in range(repeat):
        query = ctx.query(time=True)
        with query:
            run()
        times.append(query.elapsed / 1e6)
    return float(np.median(times))


def median_wall_ms(ctx, run, repeat):
    """Median wall milliseconds of run() followed by finish, after one warm-up."""
    run()
    ctx.finish()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        ctx.finish()
        times.append((time.perf_counter() - start) * 1e3)
    return float(np.median(times))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triangles", type=int, default=20_000)
    parser.add_argument("--example", default="vortex")
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--device", default=None, help="default: cuda:0 when present, else cpu")
    args = parser.parse_args(argv)
    init_quiet()
    device = args.device or ("cuda:0" if wp.get_cuda_device_count() else "cpu")
    cuda = wp.get_device(device).is_cuda
    width, height = parse_size(args.size)
    pair = gallery.example(args.example, args.triangles)
    m = len(pair.triangles)
    ctx = create_context("egl", wp.get_device(device).ordinal if cuda else None)
    print(f"# bench_draw {datetime.date.today()} {platform.node()} {ctx.info['GL_RENDERER']}")
    print(f"# {args.example}: {m:,} triangles, {width}x{height}, {args.samples} samples, device {device}")
    with ctx:  # the context current for every GL call below
        lo, hi = pair.source.min(axis=0), pair.source.max(axis=0)
        view = fit_view((lo[0], hi[0], lo[1], hi[1]), (width, height))
        x0, x1, y0, y1 = view
        center = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        vbo = ctx.buffer((pair.source - center).astype(np.float32).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(pair.triangles, dtype=np.uint32).tobytes())
        scale = (2.0 / (x1 - x0), -2.0 / (y1 - y0))
        angles = np.linspace(0.0, 6.0, m).astype(np.float32)
        colormap = get_colormap("cyclic")
        table = np.ones((len(colormap.table), 4), dtype=np.float32)
        table[:, :3] = colormap.table
        angle_buffer, table_buffer = ctx.buffer(angles.tobytes()), ctx.buffer(table.tobytes())
        rgba = (np.random.default_rng(0).integers(0, 2**32, m, dtype=np.uint64)).astype(np.uint32)
        color_buffer = ctx.buffer(rgba.tobytes())

        fill = compile_program(ctx, "fill")
        fill["t"].value, fill["cyclic"].value, fill["highlight"].value = 0.5, 1, 0
        fill["value_range"].value = (0.0, 1.0)
        constant = ctx.program(vertex_shader=VERTEX, fragment_shader=CONSTANT)
        per_tri = ctx.program(vertex_shader=VERTEX, fragment_shader=PER_TRIANGLE)
        programs = {"fill": fill, "constant": constant, "per-tri": per_tri}
        vaos = {}
        for name, program in programs.items():
            program["scale"].value = scale
            vaos[name] = ctx.vertex_array(program, [(vbo, "2f", "position")], ibo, index_element_size=4)

        ms = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4, samples=args.samples)]) \
            if args.samples > 1 else None
        single = ctx.framebuffer(color_attachments=[ctx.renderbuffer((width, height), 4)])
        target = ms or single

        def draw(name):
            def run():
                target.use()
                ctx.viewport = (0, 0, width, height)
                ctx.clear(0.0, 0.0, 0.0, 1.0)
                angle_buffer.bind_to_storage_buffer(0)
                table_buffer.bind_to_storage_buffer(1)
                color_buffer.bind_to_storage_buffer(2)
                vaos[name].render(moderngl.TRIANGLES)
            return run

        def resolve():
            if ms is not None:
                ctx.copy_framebuffer(single, ms)

        print("\n| draw | GPU ms (timer query) | wall ms (with finish) |\n|---|---|---|")
        for name in programs:
            run = draw(name)
            gpu, wall = median_gpu_ms(ctx, run, args.repeat), median_wall_ms(ctx, run, args.repeat)
            print(f"| {name} | {gpu:.2f} | {wall:.2f} |")
        draw("fill")()
        gpu, wall = median_gpu_ms(ctx, resolve, args.repeat), median_wall_ms(ctx, resolve, args.repeat)
        print(f"| resolve | {gpu:.2f} | {wall:.2f} |")
        resolve()

        pbo = ctx.buffer(reserve=width * height * 4, dynamic=True)
        host = {c: np.empty((height, width, c), dtype=np.uint8) for c in (3, 4)}
        print("\n| readback | GPU ms of read_into (timer query) | wall ms, read_into + host read |\n|---|---|---|")
        for components in (3, 4):
            def start(c=components):
                single.read_into(pbo, components=c, alignment=1)

            def whole(c=components):
                single.read_into(pbo, components=c, alignment=1)
                pbo.read_into(host[c], size=host[c].nbytes)
            print(f"| pbo {'rgb' if components == 3 else 'rgba'} | {median_gpu_ms(ctx, start, args.repeat):.2f} | "
                  f"{median_wall_ms(ctx, whole, args.repeat):.2f} |")

        cuda_pbos = []
        if cuda:
            nbytes = width * height * 4

            def cuda_slot():
                """(pixel buffer, its CUDA registration, pinned host bytes, event) of one frame."""
                buffer = ctx.buffer(reserve=nbytes)
                registered = wp.RegisteredGLBuffer(buffer.glo, device, flags=wp.RegisteredGLBuffer.READ_ONLY,
                                                   fallback_to_copy=False)
                return buffer, registered, wp.empty(nbytes, dtype=wp.uint8, device="cpu", pinned=True), wp.Event(device)

            cuda_pbos = [cuda_slot() for _ in range(3)]
            stream = wp.Stream(device)

            def cuda_start(slot):
                buffer, registered, pinned, event = cuda_pbos[slot]
                single.read_into(buffer, components=4, alignment=1)
                mapped = registered.map(dtype=wp.uint8, shape=(nbytes,))
                with wp.ScopedStream(stream):
                    wp.copy(pinned, mapped)
                    stream.record_event(event)
                registered.unmap()

            def cuda_collect(slot):
                _, _, pinned, event = cuda_pbos[slot]
                wp.synchronize_event(event)
                return pinned.numpy().reshape(height, width, 4)

            def cuda_whole():
                cuda_start(0)
                cuda_collect(0)
            print(f"| cuda rgba | - | {median_wall_ms(ctx, cuda_whole, args.repeat):.2f} |")

        def pipelined(route):
            inflight = deque()
            pbos = [ctx.buffer(reserve=width * height * 4, dynamic=True) for _ in range(3)]
            out = np.empty((height, width, 3), dtype=np.uint8)
            start_time = time.perf_counter()
            for k in range(args.frames + 3):
                if k < args.frames:
                    draw("fill")()
                    resolve()
                    slot = k % 3
                    if route == "pbo":
                        single.read_into(pbos[slot], components=3, alignment=1)
                    else:
                        cuda_start(slot)
                    inflight.append(slot)
                if len(inflight) == 3 or (k >= args.frames and inflight):
                    slot = inflight.popleft()
                    if route == "pbo":
                        pbos[slot].read_into(out, size=out.nbytes)
                    else:
                        cuda_collect(slot)
            ctx.finish()
            seconds = time.perf_counter() - start_time
            for buffer in pbos:
                buffer.release()
            return args.frames / seconds, seconds * 1e3 / args.frames

        print(f"\n| pipelined ({args.frames} frames, 3 in flight) | frames/s | ms a frame |\n|---|---|---|")
        for route in ["pbo"] + (["cuda"] if cuda else []):
            rate, per = pipelined(route)
            print(f"| {route} | {rate:.1f} | {per:.2f} |")
        cuda_pbos.clear()  # unregistered from CUDA while the context still exists


if __name__ == "__main__":
    main()
