"""Animation export: frame times, output paths with ``####``, atomic PNG frames, MP4 and GIF.

``render_animation(morph, "frames/frame_####.png", count=120)`` renders frame k of N at
``t = ease(k / (N - 1))`` and writes it; the view fits the union of every frame's bounding box,
so the animation does not jitter. Encoding, not drawing, bounds the speed of export: PNG frames
are encoded in a few threads while the next frame renders, and video frames go to ffmpeg from a
background thread.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import sys
import tempfile
import time
from collections import deque

import numpy as np

from gpumorph.errors import RenderError, UsageError
from gpumorph.render import (
    BACKENDS,
    COLORMAPS,
    DEFAULT_BACKGROUND,
    Renderer,
    check_view,
    create_context,
    fit_view,
    parse_color,
    parse_size,
    parse_view,
)

__all__ = [
    "EASES",
    "add_render_arguments",
    "frame_path",
    "frame_times",
    "output_kind",
    "parse_frames",
    "render_animation",
    "run_render",
    "summary_line",
    "write_png",
]

EASES = ("linear", "smoothstep")
OUTPUT_KINDS = {".png": "png", ".mp4": "mp4", ".gif": "gif"}
DEFAULT_QUALITY = 8
# Frames of all N vertex sets are kept between the bounds pass and the render pass up to this
# many bytes; beyond it they are computed a second time.
FRAME_CACHE_BYTES = 256 * 2**20
_HASH_RUN = re.compile(r"#+")


# ---------------------------------------------------------------------------------------------
# Times and paths


def frame_times(count: int, ease: str = "linear") -> np.ndarray:
    """(count,) float64: frame k of N at s = k / (N - 1) (0 for a single frame), eased.

    ``smoothstep`` is 3 s^2 - 2 s^3: the morph starts and ends at rest.
    """
    count = int(count)
    if count < 1:
        raise UsageError(f"count {count} must be at least 1")
    if ease not in EASES:
        raise UsageError(f"ease {ease!r} is not one of {', '.join(EASES)}")
    s = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
    if ease == "smoothstep":
        s = s * s * (3.0 - 2.0 * s)
    return s


def output_kind(output) -> str:
    """``"png"`` (a frame sequence), ``"mp4"`` or ``"gif"``, from the output's extension."""
    extension = os.path.splitext(os.fspath(output))[1].lower()
    if extension not in OUTPUT_KINDS:
        raise UsageError(f"output {os.fspath(output)!r} must end in .png (frames), .mp4 or .gif")
    return OUTPUT_KINDS[extension]


def _frame_template(output, count: int) -> str:
    output = os.fspath(output)
    if _HASH_RUN.search(output):
        return output
    stem, extension = os.path.splitext(output)
    return f"{stem}_{'#' * max(4, len(str(count - 1)))}{extension}"


def frame_path(template, index: int, count: int | None = None) -> str:
    """The path of frame ``index``: each run of ``#`` becomes the zero-padded number.

    ``frame_path("frames/frame_####.png", 7) == "frames/frame_0007.png"``; a ``.png`` path
    without ``#`` gets ``_####`` (wider where ``count`` needs it) before its extension.
    """
    template = _frame_template(template, count if count is not None else 1)
    return _HASH_RUN.sub(lambda match: f"{index:0{len(match.group(0))}d}", template)


def parse_frames(text, count: int) -> list[int]:
    """``"0-59"``, ``"7"``, ``"0-9,20-29"`` (inclusive ranges), or indices -> sorted indices < count.

    None means every frame.
    """
    if text is None:
        return list(range(count))
    if not isinstance(text, str):
        indices = sorted({int(index) for index in text})
        if indices and (indices[0] < 0 or indices[-1] >= count):
            raise UsageError(f"frame indices must be in 0-{count - 1} (count {count})")
        return indices
    indices = set()
    for part in str(text).split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if not match:
            raise UsageError(f"frames {text!r} must be ranges like 0-59 or 0-9,20-29")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise UsageError(f"frame range {part!r} runs backwards")
        if last >= count:
            raise UsageError(f"frame range {part!r} goes past the last frame, {count - 1} (count {count})")
        indices.update(range(first, last + 1))
    return sorted(indices)


# ---------------------------------------------------------------------------------------------
# Writers


def write_png(path, image: np.ndarray, compress_level: int = 4) -> None:
    """Write one PNG atomically: a temporary file in the same folder, then ``os.replace``.

    A crash or a kill mid-write never leaves a truncated frame under the final name.
    """
    import imageio.v3 as iio

    path = os.fspath(path)
    folder = os.path.dirname(path) or "."
    data = iio.imwrite("<bytes>", image, extension=".png", compress_level=compress_level)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        raise


class _PngSequence:
    def __init__(self, template: str, count: int, workers: int):
        self.template, self.count = template, count
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
        self._pending = deque()
        self._limit = workers + 2

    def path(self, index: int) -> str:
        return frame_path(self.template, index, self.count)

    def write(self, index: int, image: np.ndarray):
        # At most a few frames wait for encoding, so memory stays bounded at 8K too.
        while len(self._pending) >= self._limit:
            self._pending.popleft().result()
        self._pending.append(self._pool.submit(write_png, self.path(index), image))

    def close(self):
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True)


class _Video:
    """MP4 (H.264, yuv420p, through imageio-ffmpeg) or looping GIF, fed from one thread."""

    def __init__(self, path: str, kind: str, fps: float, quality: int | None, transparent: bool):
        import imageio.v2 as imageio

        self.kind = kind
        if kind == "mp4":
            self._writer = imageio.get_writer(
                path,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=quality if quality is not None else DEFAULT_QUALITY,
                pixelformat="yuv420p",
                # Sizes are made even here (yuv420p needs it); imageio would rescale instead.
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
        else:
            # GIF keeps time in 1/100 s; disposal 2 clears each frame so that a transparent
            # background does not show the previous frame through.
            options = {"disposal": 2} if transparent else {}
            self._writer = imageio.get_writer(path, format="GIF", mode="I", duration=1000.0 / fps, loop=0, **options)
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self._pending = deque()
        self._started = False

    def write(self, index: int, image: np.ndarray):
        if self.kind == "mp4":
            image = _pad_to_even(image)
        if not self._started:
            # The first frame starts ffmpeg: fork from the main thread (a fork from a worker
            # thread with preexec_fn breaks the child's threading state).
            self._writer.append_data(image)
            self._started = True
            return
        while len(self._pending) >= 2:
            self._pending.popleft().result()
        self._pending.append(self._pool.submit(self._writer.append_data, image))

    def close(self):
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True)
            self._writer.close()


def _pad_to_even(image: np.ndarray) -> np.ndarray:
    # H.264 in yuv420p needs even sizes: repeat the last row / column, invisible in the video.
    height, width = image.shape[:2]
    pad_rows, pad_cols = height % 2, width % 2
    if not (pad_rows or pad_cols):
        return image
    return np.pad(image, ((0, pad_rows), (0, pad_cols), (0, 0)), mode="edge")


# ---------------------------------------------------------------------------------------------
# The main entry


def _frame_vertices(morph, t: float, on_device: bool):
    return morph.vertices_device(t) if on_device else morph.vertices(t)


def _vertex_bounds(V, on_device: bool) -> tuple[float, float, float, float]:
    if on_device:
        import warp as wp

        from gpumorph.kernels import interop

        bounds = wp.array([np.inf, -np.inf, np.inf, -np.inf], dtype=wp.float64, device=V.device)
        if V.shape[0]:
            wp.launch(interop.vec2d_bounds, dim=V.shape[0], inputs=[V], outputs=[bounds], device=V.device)
        return tuple(float(v) for v in bounds.numpy())
    V = np.asarray(V)
    if len(V) == 0:
        return (np.inf, -np.inf, np.inf, -np.inf)
    lo, hi = V.min(axis=0), V.max(axis=0)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def render_animation(
    morph,
    output,
    *,
    count: int = 60,
    size=(1280, 720),
    samples: int = 4,
    view=None,
    fps: float = 30,
    quality: int | None = None,
    ease: str = "linear",
    colormap: str = "cyclic",
    wireframe: bool = False,
    highlight_degenerate: bool = True,
    background=DEFAULT_BACKGROUND,
    gl_backend: str = "auto",
    gl_device: int | None = None,
    progress: bool | None = None,
    frames=None,
    resume: bool = False,
    ctx=None,
) -> dict:
    """Render ``count`` frames of ``morph`` to ``output`` and return a summary dict.

    morph: has ``vertices(t) -> (n, 2)``, ``angles (m,)``, ``triangles (m, 3)``, ``device``, and on
    CUDA ``vertices_device(t) -> wp.array(vec2d)`` (then frames go to OpenGL without a host copy).
    output: ``frames/frame_####.png`` (a PNG per frame; without ``#``, ``_####`` is appended),
    ``out.mp4`` (H.264; ``quality`` 0-10, default 8) or ``out.gif`` (looping).
    view: (x0, x1, y0, y1) with the image's aspect, or None to fit the union of all frames' boxes.
    background: (r, g, b) in [0, 1], or None for transparent RGBA (PNG and GIF only).
    frames: indices (or ``"0-59"``) of the frames to write, PNG sequences only; the times and the
    fitted view still come from all ``count`` frames, so chunks rendered apart fit together.
    resume: skip PNG frames that already exist.
    ctx: a moderngl context to draw with; None makes one (``gl_backend``, ``gl_device``).
    progress: a tqdm bar on stderr; None shows it when stderr is a terminal.

    Returns {"frames", "seconds", "frames_per_second", "output", "size", "view", "samples",
    "renderer", "skipped"}.
    """
    start = time.perf_counter()
    kind = output_kind(output)
    output = os.fspath(output)
    size = parse_size(size)
    times = frame_times(count, ease)
    count = len(times)
    if colormap not in COLORMAPS:
        raise UsageError(f"colormap {colormap!r} is not one of {', '.join(COLORMAPS)}")
    background = parse_color(background)
    fps = float(fps)
    if not fps > 0:
        raise UsageError(f"fps {fps:g} must be > 0")
    if quality is not None and not (0 <= quality <= 10):
        raise UsageError(f"quality {quality} must be between 0 and 10")
    if int(samples) < 0:
        raise UsageError(f"samples {samples} must be >= 0")
    if view is not None:
        view = check_view(view, size)
    if kind == "mp4" and background is None:
        raise UsageError("MP4 (H.264, yuv420p) has no transparency: give a background colour, or write PNG frames")
    if kind != "png" and (frames is not None or resume):
        raise UsageError("frame ranges and resume apply to PNG frame sequences only, not to video")
    indices = parse_frames(frames, count)
    template = _frame_template(output, count) if kind == "png" else output
    skipped = []
    if kind == "png" and resume:
        skipped = [k for k in indices if os.path.exists(frame_path(template, k, count))]
        indices = [k for k in indices if k not in set(skipped)]

    on_device = str(getattr(morph, "device", "cpu")).startswith("cuda") and hasattr(morph, "vertices_device")
    cache = {}
    if view is None:
        # The union of every frame's box: the framing stays still for the whole animation.
        box = [np.inf, -np.inf, np.inf, -np.inf]
        wanted = set(indices)
        keep = True
        for k, t in enumerate(times):
            V = _frame_vertices(morph, float(t), on_device)
            keep = keep and len(wanted) * len(V) * 16 <= FRAME_CACHE_BYTES
            x0, x1, y0, y1 = _vertex_bounds(V, on_device)
            box = [min(box[0], x0), max(box[1], x1), min(box[2], y0), max(box[3], y1)]
            if keep and k in wanted:
                cache[k] = V
        if not np.all(np.isfinite(box)):
            raise RenderError("the morph's vertices are not finite in some frame; nothing to frame")
        view = fit_view(box, size)

    own_context = ctx is None
    if own_context:
        ctx = create_context(gl_backend, gl_device)
    with ctx:
        gl_renderer = ctx.info.get("GL_RENDERER", "?")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    folder = os.path.dirname(template if kind == "png" else output)
    if folder:
        os.makedirs(folder, exist_ok=True)
    writer = None
    renderer = None
    try:
        renderer = Renderer(
            ctx,
            morph.triangles,
            morph.angles,
            size=size,
            samples=samples,
            view=view,
            colormap=colormap,
            wireframe=wireframe,
            highlight_degenerate=highlight_degenerate,
            background=background,
        )
        if kind == "png":
            writer = _PngSequence(template, count, workers=max(1, min(8, (os.cpu_count() or 2) - 1)))
        else:
            writer = _Video(output, kind, fps, quality, transparent=background is None)
        from tqdm import tqdm

        with tqdm(total=len(indices), unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:
            for k in indices:
                t = float(times[k])
                V = cache.pop(k) if k in cache else _frame_vertices(morph, t, on_device)
                image = renderer.render_device(V, t) if on_device else renderer.render(V, t)
                writer.write(k, image)
                bar.update(1)
    finally:
        try:
            if writer is not None:
                writer.close()
        finally:
            if renderer is not None:
                renderer.release()
            if own_context:
                ctx.release()
    seconds = time.perf_counter() - start
    return {
        "frames": len(indices),
        "seconds": seconds,
        "frames_per_second": len(indices) / seconds if seconds > 0 else float("inf"),
        "output": template if kind == "png" else output,
        "size": size,
        "view": tuple(view),
        "samples": renderer.samples if renderer is not None else 0,
        "renderer": gl_renderer,
        "skipped": len(skipped),
    }


def summary_line(summary: dict) -> str:
    """One line for people: frames, seconds, frames per second, output."""
    width, height = summary["size"]
    skipped = f", {summary['skipped']} already there" if summary.get("skipped") else ""
    return (
        f"rendered {summary['frames']} frames{skipped} ({width}x{height}) in {summary['seconds']:.2f} s "
        f"({summary['frames_per_second']:.1f} frames/s) -> {summary['output']}"
    )


# ---------------------------------------------------------------------------------------------
# Command-line glue (cli.py builds the parser and maps errors to exit codes)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``gpumorph render`` (output, frames, image, GL) to ``parser``."""
    group = parser.add_argument_group("rendering")
    group.add_argument("-o", "--output", required=True,
                       help="frames/frame_####.png (# runs become the frame number), out.mp4 or out.gif")
    group.add_argument("--count", type=_positive_int, default=60,
                       help="number of frames; frame k of N has t = k/(N-1) (default 60)")
    group.add_argument("--frames", default=None,
                       help="write only these frames, e.g. 0-59 or 0-9,20-29 (PNG sequences)")
    group.add_argument("--resume", action="store_true", help="skip PNG frames that already exist")
    group.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT, or 720p, 1080p, 4k, 8k (default 1280x720)")
    group.add_argument("--samples", type=int, default=4, help="MSAA samples, 0 for none (default 4)")
    group.add_argument("--view", default=None,
                       help="world rectangle x0,x1,y0,y1 with the image's aspect (write --view=-2,2,-1,1 "
                            "when x0 is negative); default: fit all frames")
    group.add_argument("--fps", type=float, default=30.0, help="frames per second of MP4/GIF (default 30)")
    group.add_argument("--quality", type=int, default=None, help=f"MP4 quality 0-10 (default {DEFAULT_QUALITY})")
    group.add_argument("--ease", choices=EASES, default="linear", help="time easing (default linear)")
    group.add_argument("--colormap", choices=tuple(COLORMAPS), default="cyclic",
                       help="cyclic: angle t*a, one turn per cycle (default); sequential: over the morph's "
                            "angle range; sequential-frame: over each frame's range")
    group.add_argument("--wireframe", action="store_true", help="draw the mesh edges")
    group.add_argument("--highlight-degenerate", action=argparse.BooleanOptionalAction, default=True,
                       help="draw triangles with signed area <= 0 in the highlight colour (default on)")
    group.add_argument("--background", default="white",
                       help="colour name, #rrggbb, r,g,b in [0, 1], or none for transparent (default white)")
    group.add_argument("--gl-backend", choices=BACKENDS, default="auto",
                       help="headless OpenGL: egl, osmesa, or auto (EGL, then OSMesa)")
    group.add_argument("--gl-device", type=int, default=None, help="EGL device index (GPU) to render on")


def run_render(args: argparse.Namespace, morph) -> int:
    """Render as the parsed ``args`` ask; print the one-line summary; return the exit code 0."""
    summary = render_animation(
        morph,
        args.output,
        count=args.count,
        size=parse_size(args.size),
        samples=args.samples,
        view=parse_view(args.view) if args.view is not None else None,
        fps=args.fps,
        quality=args.quality,
        ease=args.ease,
        colormap=args.colormap,
        wireframe=args.wireframe,
        highlight_degenerate=args.highlight_degenerate,
        background=parse_color(args.background),
        gl_backend=args.gl_backend,
        gl_device=args.gl_device,
        frames=getattr(args, "frames", None),
        resume=getattr(args, "resume", False),
    )
    print(summary_line(summary))
    return 0
