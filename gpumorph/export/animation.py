"""The render loop: frames solved in sequence, drawn and read back while the next one solves,
then written (PNG frames in a few threads, video frames from one), and the whole animation in
one call, :func:`render_animation`."""
from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import deque

import numpy as np

from gpumorph.arguments import is_whole
from gpumorph.errors import RenderError, UsageError
from gpumorph.export.chunked import encode_settings, open_video_writer
from gpumorph.export.files import check_output_path, remove_stale_temporaries
from gpumorph.export.frames import frame_record, output_kind, unconverged_error, view_frames
from gpumorph.export.png import PngSequence, png_workers
from gpumorph.export.run import start_run
from gpumorph.export.video import DEFAULT_PRESET, PRESETS, check_fps
from gpumorph.morph.sequence import frame_bounds, renders_on_device, solved_frames
from gpumorph.render import (
    BACKENDS,
    DEFAULT_BACKGROUND,
    Renderer,
    Texturing,
    as_color,
    as_size,
    check_view,
    create_context,
    fit_view,
    get_colormap,
)

__all__ = ["fit_frames", "frame_colouring", "make_renderer", "render_animation", "render_items", "render_settings"]

# Whether an export keeps its GL context current through its loop of frames (Renderer.current)
# rather than making it current and releasing it in each submit and collect: a benchmark's
# setting (bench_encode.py --hold-context). It made no difference on an H200 (BENCHMARKS.md,
# fifteenth session).
HOLD_CONTEXT = False


def _held(renderer):
    return renderer.current() if HOLD_CONTEXT else contextlib.nullcontext()


def fit_frames(box, size) -> tuple[float, float, float, float]:
    """The view of the whole animation from the union of its frames' boxes."""
    if not np.all(np.isfinite(box)):
        raise RenderError("the morph's vertices are not finite in some frame; nothing to frame")
    return fit_view(box, size)


def render_settings(output, *, size=(1280, 720), samples: int = 4, view=None, fps: float = 30,
                    quality: int | None = None, colormap: str = "cyclic", wireframe: bool = False,
                    highlight_degenerate: bool = True, background=DEFAULT_BACKGROUND,
                    gl_backend: str = "auto", preset: str = DEFAULT_PRESET, texture=None) -> dict:
    """The checked drawing options of an animation (UsageError for a bad one), as a dict.

    Both the one-process export and the farm's workers draw with exactly these.
    """
    kind = output_kind(output)
    size = as_size(size)
    get_colormap(colormap)  # a name of COLORMAPS, or a Colormap (render.solid_colormap: --fill)
    background = as_color(background)
    fps = check_fps(kind, fps)
    if quality is not None and not (is_whole(quality) and 0 <= quality <= 10):
        raise UsageError(f"quality {quality!r} must be a whole number from 0 to 10")
    if preset not in PRESETS:
        raise UsageError(f"preset {preset!r} is not one of {', '.join(PRESETS)}")
    if not is_whole(samples) or samples < 0:
        raise UsageError(f"samples {samples!r} must be a whole number >= 0")
    for name, flag in (("wireframe", wireframe), ("highlight_degenerate", highlight_degenerate)):
        if not isinstance(flag, (bool, np.bool_)):
            raise UsageError(f"{name} must be True or False, got {flag!r}")
    if gl_backend not in BACKENDS:
        raise UsageError(f"GL backend {gl_backend!r} is not one of {', '.join(BACKENDS)}")
    if view is not None:
        view = check_view(view, size)
    if kind == "mp4" and background is None:
        raise UsageError("MP4 (H.264, yuv420p) has no transparency: give a background colour, or write PNG frames")
    if texture is not None and not isinstance(texture, Texturing):
        raise UsageError(f"texture must be a gpumorph.render.Texturing, got {type(texture).__name__}")
    return {
        "size": size,
        "samples": int(samples),
        "view": view,
        "fps": fps,
        "quality": quality,
        "colormap": colormap,
        "wireframe": bool(wireframe),
        "highlight_degenerate": bool(highlight_degenerate),
        "background": background,
        "gl_backend": gl_backend,
        "preset": preset,
        "texture": texture,
    }


def make_renderer(ctx, morph, settings: dict, view) -> Renderer:
    """The Renderer of ``morph`` for these ``render_settings`` and the animation's fixed view."""
    return Renderer(
        ctx,
        morph.triangles,
        morph.angles,
        size=settings["size"],
        samples=settings["samples"],
        view=view,
        colormap=settings["colormap"],
        wireframe=settings["wireframe"],
        highlight_degenerate=settings["highlight_degenerate"],
        background=settings["background"],
        texture=settings.get("texture"),
    )


def _solved_items(morph, items, times, cache, allow_unconverged: bool):
    """(item, V or the frame's error, info) for each plan entry, in order. The error is the
    solve's (info None), or for a solve that missed its tolerance, unless allowed, a
    RenderError that fails the frame (info says why)."""
    frames = [(item["frame"], item["t"]) for item in items]
    solved = solved_frames(morph, frames, times=times, cache=cache, on_device=renders_on_device(morph))
    for item, (_, V, info) in zip(items, solved):
        if info is not None and not info["converged"] and not allow_unconverged:
            V = RenderError(unconverged_error(info))
        yield item, V, info


def frame_colouring(morph, t: float) -> dict:
    """The renderer's colour arguments of frame t: a keyframe chain's cumulative angles at t
    (``morph.angles_at(t)``, drawn as they are); none for a Morph, coloured by t * a_T."""
    angles_at = getattr(morph, "angles_at", None)
    return {} if angles_at is None else {"angles": angles_at(float(t))}


def _collect(inflight, keep: int, collect_one) -> None:
    """Collect the oldest frames of the renderer's pipeline until at most `keep` are in it."""
    while len(inflight) > keep:
        collect_one()


def render_items(morph, renderer, items, *, on_record, cache=None, workers: int | None = None,
                 times=None, allow_unconverged: bool = False) -> None:
    """Render the PNG frames of ``items`` (entries of :func:`plan_frames`, ascending frames)
    and write them.

    Each finished frame goes to ``on_record`` as a :func:`frame_record` (status "rendered", or
    "failed" with the error: a frame that cannot be solved, drawn or written does not stop the
    others). A frame whose solve missed its tolerance fails and is not written, unless
    ``allow_unconverged``; its record says ``"converged": false`` either way.
    ``cache``: {k: (V, info)} of frames solved already (see ``frame_bounds``). ``times``: the
    whole sequence's t values, so that frames are solved in the Morph's aligned blocks.
    ``workers``: PNG encoder threads (default :func:`png_workers`).
    """
    writer = PngSequence(workers or png_workers(), on_record)
    inflight = deque()  # (item, started, info) of the frames submitted to the renderer, oldest first
    finished = False

    lend = getattr(renderer, "lends_frames", False)  # the encoder threads read the pixel buffers

    def collect_one():
        item, started, info = inflight.popleft()
        try:
            image, release = renderer.collect(lend=True) if lend else (renderer.collect(), None)
        except Exception as error:  # reported with the frame; the other frames go on
            on_record(frame_record(item, "failed", time.perf_counter() - started, error, info))
            return
        premultiplied = lend and image.ndim == 3 and image.shape[2] == 4  # lent RGBA: straightened by the thread
        writer.write(item, image, started, info, release, premultiplied=premultiplied)

    try:
        started = time.perf_counter()
        with _held(renderer):
            for item, V, info in _solved_items(morph, items, times, cache, allow_unconverged):
                try:
                    if isinstance(V, Exception):
                        raise V
                    # drawn and read back while the next frame is solved (the renderer's pipeline)
                    renderer.submit(V, float(item["t"]), **frame_colouring(morph, item["t"]))
                    inflight.append((item, started, info))
                except UsageError:
                    raise
                except Exception as error:  # reported with the frame; the other frames go on
                    on_record(frame_record(item, "failed", time.perf_counter() - started, error, info))
                started = time.perf_counter()
                _collect(inflight, renderer.PIPELINE_DEPTH - 1, collect_one)
            _collect(inflight, 0, collect_one)
        finished = True
    finally:
        # Interrupted: frames not yet being encoded are dropped; those being written finish
        # (or remove their temporary file), so no temporary file of this process stays behind.
        _drop_in_flight(renderer, inflight)
        writer.close(cancel=not finished)


def _render_video(morph, renderer, kind, output, todo, settings, cache, finished, times, allow_unconverged):
    # A video cannot leave out a frame: any failure ends the run (exit 1).
    yuv420 = kind == "mp4" and getattr(renderer, "supports_yuv420", False)
    writer = open_video_writer(output, kind, settings, len(todo), yuv420_size=renderer.size if yuv420 else None)
    inflight = deque()
    complete = False

    def collect_one():
        item, started, info = inflight.popleft()
        writer.write(item["frame"], renderer.collect())
        finished(frame_record(item, "rendered", time.perf_counter() - started, info=info))

    try:
        started = time.perf_counter()
        with _held(renderer):
            for item, V, info in _solved_items(morph, todo, times, cache, allow_unconverged):
                if isinstance(V, Exception):
                    if info is not None:  # unconverged: say which frame
                        raise RenderError(f"frame {item['frame']}: {V}")
                    raise V
                renderer.submit(V, float(item["t"]), yuv420, **frame_colouring(morph, item["t"]))
                inflight.append((item, started, info))
                started = time.perf_counter()
                _collect(inflight, renderer.PIPELINE_DEPTH - 1, collect_one)
            _collect(inflight, 0, collect_one)
        complete = True
    finally:
        _drop_in_flight(renderer, inflight)  # a failure mid-video
        # a video that misses frames is no video: an interrupted or failed run leaves none
        writer.close(discard=not complete)


def _drop_in_flight(renderer, inflight) -> None:
    """Collect and discard the frames still in the renderer's pipeline (a run that stops)."""
    while inflight:
        inflight.popleft()
        try:
            renderer.collect()
        except Exception:  # the run is ending already; its own error is the one to report
            pass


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
    overwrite: bool = False,
    on_frame=None,
    ctx=None,
    preset: str = None,
    allow_unconverged: bool = False,
    texture=None,
    encode_jobs=1,
    encoder: str = "x264",
    times=None,
    contact_sheet=None,
) -> dict:
    """Render ``count`` frames of ``morph`` to ``output`` and return a summary dict.

    morph: has ``vertices(t) -> (n, 2)``, ``angles (m,)``, ``triangles (m, 3)``, ``device``, and on
    CUDA ``vertices_device(t) -> wp.array(vec2d)`` (then frames go to OpenGL without a host copy);
    or a function of no arguments that returns one, called only if some frame needs rendering.
    output: ``frames/frame_####.png`` (a PNG per frame; without ``#``, ``_####`` is appended),
    ``out.mp4`` (H.264; ``quality`` 0-10, default 8; x264 ``preset``, default medium) or
    ``out.gif`` (looping).
    view: (x0, x1, y0, y1) with the image's aspect, or None to fit the union of the frames' boxes:
    every frame's up to VIEW_FIT_LIMIT (256) frames, else those of :func:`view_frames` (257
    evenly spaced frames of the job, the first and the last among them).
    background: (r, g, b) in [0, 1], or None for transparent RGBA (PNG and GIF only).
    frames: a spec (``"0-59"``, ``"0..99:10,120"``, see :func:`parse_frames`) or indices of the
    frames to write, PNG sequences only; the times and the fitted view still come from the whole
    job of ``count`` frames, so chunks rendered apart fit together.
    overwrite: render PNG frames that already exist too; by default they are skipped (a frame
    file that exists is complete: frames are written to a temporary file and renamed).
    allow_unconverged: write frames whose solve missed its tolerance (``morph.info``); by
    default such a frame fails (a video fails as a whole).
    encode_jobs, encoder: an MP4 encoded in segments by up to N ffmpeg processes ("auto": see
    :func:`auto_jobs`), joined without re-encoding; x264 or nvenc (see :mod:`export.chunked`).
    times: every frame's t (a sequence, e.g. a keyframe chain's FrameTimeline) in place of the
    ``count`` frames at ``ease(k / (count - 1))``; count is then its length.
    on_frame: called with a :func:`frame_record` dict for each finished frame (skipped ones too).
    contact_sheet: an export.ContactSheet: gets the frames requested and those rendered (write it after).
    ctx: a moderngl context to draw with; None makes one (``gl_backend``, ``gl_device``).
    texture: a :class:`~gpumorph.render.Texturing` (images, per-vertex UVs): textured frames.
    progress: a tqdm bar on stderr; None shows it when stderr is a terminal.

    Returns :meth:`Run.summary`: {"frames" (rendered), "requested", "skipped", "failed"
    (records of the frames that failed or are missing after the run), "unconverged",
    "seconds", "frames_per_second", "output", "size", "view", "samples", "renderer"}.
    """
    settings = render_settings(output, size=size, samples=samples, view=view, fps=fps, quality=quality,
                               colormap=colormap, wireframe=wireframe, highlight_degenerate=highlight_degenerate,
                               background=background, gl_backend=gl_backend, preset=preset or DEFAULT_PRESET,
                               texture=texture)
    settings.update(encode_settings(output, encode_jobs, encoder))
    run = start_run(output, count, frames, ease=ease, overwrite=overwrite, on_frame=on_frame, times=times)
    view = settings["view"]
    gl_renderer, used_samples = None, 0
    if contact_sheet is not None:
        contact_sheet.choose(run.plan)
    if run.todo:
        # a place that cannot take the output is a usage error before any work
        check_output_path(run.template, make_folders=True)
        if callable(morph) and not hasattr(morph, "vertices"):
            morph = morph()
        cache = {}
        if view is None:
            # The union of the frames' boxes (all of them, or a fixed sample of a long job): the
            # framing stays still for the whole animation.
            box, cache = frame_bounds(morph, run.times, keep=[item["frame"] for item in run.todo],
                                      indices=view_frames(run.count))
            view = fit_frames(box, settings["size"])
        gl_renderer, used_samples = _render_todo(morph, run, settings, view, cache, ctx, gl_device, progress,
                                                 allow_unconverged, contact_sheet)
    return run.summary(settings, view, used_samples, gl_renderer)


def _render_todo(morph, run, settings, view, cache, ctx, gl_device, progress, allow_unconverged, sheet=None):
    from tqdm import tqdm

    own_context = ctx is None
    if own_context:
        device = str(getattr(morph, "device", "cpu"))
        if gl_device is None and device.startswith("cuda:") and settings["gl_backend"] != "osmesa":
            # draw on the GPU that solves (EGL device N for cuda:N, the farm's convention), so
            # the vertex buffer is filled from Warp without leaving the card
            gl_device = int(device.split(":")[1])
        ctx = create_context(settings["gl_backend"], gl_device)
    with ctx:
        gl_renderer = ctx.info.get("GL_RENDERER", "?")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    folder = os.path.dirname(run.template)
    renderer = None
    try:
        if folder:
            os.makedirs(folder, exist_ok=True)
        renderer = make_renderer(ctx, morph, settings, view)
        renderer = sheet.watch(renderer) if sheet is not None else renderer
        with tqdm(total=len(run.todo), unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:

            def finished(record):
                bar.update(1)
                run.report(record)

            if run.kind == "png":
                remove_stale_temporaries([item["path"] for item in run.todo])
                render_items(morph, renderer, run.todo, on_record=finished, cache=cache, times=run.times,
                             allow_unconverged=allow_unconverged)
            else:
                _render_video(morph, renderer, run.kind, run.template, run.todo, settings, cache, finished,
                              run.times, allow_unconverged)
    finally:
        samples = renderer.samples if renderer is not None else 0
        try:
            if renderer is not None:
                renderer.release()
        finally:
            if own_context:
                ctx.release()
    return gl_renderer, samples
