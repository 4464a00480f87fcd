"""Animation export: frame times, output paths with ``####``, atomic PNG frames, MP4 and GIF.

``render_animation(morph, "frames/frame_####.png", count=120)`` renders frame k of N at
``t = ease(k / (N - 1))`` and writes it; the view fits the union of every frame's bounding box
(of 257 evenly spaced frames where N > 256), so the animation does not jitter. Encoding, not drawing, bounds the speed of export: PNG frames
are encoded in a few threads while the next frame renders, and video frames go to ffmpeg from a
background thread.

PNG sequences are safe to interrupt and re-run, which is what render farms do: a frame is
written to a temporary file in its folder and renamed into place, so a frame file that exists is
complete; frames that exist are skipped unless ``overwrite``; temporary files of processes that
died (SIGKILL) are removed by the next run that renders those frames.

The modules, one job each: ``frames`` (times, frame specs, paths, plans, frame records),
``timeline`` (keyframe frames, holds, ping-pong), ``files`` (atomic files, stale temporaries), ``png`` and ``video`` (the writers), ``run`` (a
run's plan, records and summary; signals), ``animation`` (the render loop). Solving frames in
sequence and their bounds live beside Morph, in :mod:`gpumorph.morph.sequence`.
"""
from gpumorph.export.animation import fit_frames, make_renderer, render_animation, render_items, render_settings
from gpumorph.export.files import (
    TEMPORARY_SUFFIX,
    check_output_path,
    host_tag,
    mark_written,
    open_temporary,
    remove_quietly,
    remove_stale_temporaries,
    replaced_atomically,
    temporary_prefix,
    write_atomically,
    written_whole,
)
from gpumorph.export.frames import (
    EASES,
    MAX_COUNT,
    MAX_FRAMES,
    OUTPUT_KINDS,
    VIEW_FIT_LIMIT,
    FrameTimes,
    check_count,
    describe_error,
    format_frames,
    frame_index,
    frame_path,
    frame_record,
    frame_template,
    frame_times,
    is_complete,
    output_kind,
    parse_frames,
    plan_frames,
    requested_frames,
    unconverged_error,
    view_frames,
)
from gpumorph.export.png import PNG_WORKERS_VARIABLE, PngSequence, encode_png, png_workers, write_png
from gpumorph.export.run import (
    LOG_FORMATS,
    Interrupted,
    Run,
    start_run,
    stop_on_signals,
    summary_line,
    summary_record,
)
from gpumorph.export.timeline import FrameTimeline, timeline_length
from gpumorph.export.video import DEFAULT_PRESET, DEFAULT_QUALITY, FPS_RANGES, PRESETS, VideoWriter, check_fps
from gpumorph.morph.sequence import frame_cache_bytes

__all__ = [
    "DEFAULT_PRESET",
    "DEFAULT_QUALITY",
    "EASES",
    "FPS_RANGES",
    "LOG_FORMATS",
    "MAX_COUNT",
    "MAX_FRAMES",
    "OUTPUT_KINDS",
    "PNG_WORKERS_VARIABLE",
    "PRESETS",
    "TEMPORARY_SUFFIX",
    "VIEW_FIT_LIMIT",
    "FrameTimeline",
    "FrameTimes",
    "Interrupted",
    "PngSequence",
    "Run",
    "VideoWriter",
    "check_count",
    "check_fps",
    "check_output_path",
    "describe_error",
    "encode_png",
    "fit_frames",
    "format_frames",
    "frame_cache_bytes",
    "frame_index",
    "frame_path",
    "frame_record",
    "frame_template",
    "frame_times",
    "host_tag",
    "is_complete",
    "make_renderer",
    "mark_written",
    "open_temporary",
    "output_kind",
    "parse_frames",
    "plan_frames",
    "png_workers",
    "remove_quietly",
    "remove_stale_temporaries",
    "render_animation",
    "render_items",
    "render_settings",
    "replaced_atomically",
    "requested_frames",
    "start_run",
    "stop_on_signals",
    "summary_line",
    "summary_record",
    "temporary_prefix",
    "timeline_length",
    "unconverged_error",
    "view_frames",
    "write_atomically",
    "write_png",
    "written_whole",
]
