"""On the Dask workers: one Morph and one renderer per process, kept between the chunks of a
job, the devices a worker draws on, and the two tasks (measure frames, render frames).

A task returns its result with the warnings raised while it ran (``[(category, message)]``):
the client shows them, so that they reach the command line's log, not the worker's stderr.
"""
from __future__ import annotations

import os
import threading
import warnings

import warp as wp

from gpumorph import gallery
from gpumorph.devices import init_quiet
from gpumorph.export import (
    FrameTimeline,
    FrameTimes,
    frame_record,
    make_renderer,
    plan_frames,
    remove_stale_temporaries,
    render_items,
)
from gpumorph.mesh import DEFAULT_MAX_INPUT_BYTES, MeshPair
from gpumorph.morph import Morph, MorphChain, load_keyframes
from gpumorph.morph.sequence import frame_bounds
from gpumorph.render import create_context

__all__ = [
    "DEVICE_VARIABLE",
    "GL_DEVICE_VARIABLE",
    "WorkerState",
    "bounds_task",
    "job_times",
    "load_source",
    "render_task",
    "worker_devices",
    "worker_name",
    "worker_slot",
    "worker_state",
]

DEVICE_VARIABLE = "GPUMORPH_DEVICE"
GL_DEVICE_VARIABLE = "GPUMORPH_GL_DEVICE"


def worker_slot():
    """The index of this worker in a LocalCluster (its name 0..N-1), or None."""
    try:
        from distributed import get_worker

        name = get_worker().name
    except (ImportError, ValueError):
        return None
    try:
        return int(name)
    except (TypeError, ValueError):
        return None


def worker_name() -> str:
    """This worker's name for the frame records (the process id outside Dask)."""
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return str(os.getpid())


def worker_devices(job: dict, slot=None) -> tuple[str, int | None]:
    """(Warp device, EGL device or None) of this worker for ``job``.

    ``GPUMORPH_DEVICE`` / ``GPUMORPH_GL_DEVICE`` in the worker's environment win; else the job's
    device, where ``"auto"`` on a host with G GPUs is ``cuda:(slot % G)`` and EGL device
    ``slot % G`` for the workers of a local cluster (``job["pin_by_slot"]``), cuda:0 for others,
    and the CPU without GPUs. slot: this worker's index (None: :func:`worker_slot`).
    """
    device = os.environ.get(DEVICE_VARIABLE) or job["device"]
    gl_device = os.environ.get(GL_DEVICE_VARIABLE) or job["gl_device"]
    gl_device = int(gl_device) if gl_device is not None else None
    if device == "auto":
        init_quiet()
        gpus = wp.get_cuda_device_count()
        if not gpus:
            return "cpu", gl_device
        slot = (worker_slot() if slot is None else slot) if job["pin_by_slot"] else None
        index = slot % gpus if slot is not None else 0
        if gl_device is None and slot is not None:
            gl_device = index
        return f"cuda:{index}", gl_device
    return device, gl_device


def job_times(job: dict):
    """Every frame's t of a job: FrameTimes(count, ease), or the keyframe FrameTimeline that
    ``job["timeline"]`` describes (FrameTimeline.job)."""
    timeline = job.get("timeline")
    if timeline:
        return FrameTimeline(**timeline, ease=job["ease"])
    return FrameTimes(job["count"], job["ease"])


def build_morph(source: dict, pair, device, options: dict):
    """The Morph of a job's pair, or for ``{"keyframes": [paths], "durations": ...}`` the
    MorphChain through those mesh files."""
    if "keyframes" in source:
        keyframes, triangles, _ = load_keyframes(source["keyframes"], source.get("max_bytes", DEFAULT_MAX_INPUT_BYTES))
        return MorphChain(keyframes, triangles, source.get("durations"), device=device, names=source["keyframes"],
                          **options)
    return Morph(pair if pair is not None else load_source(source), device=device, **options)


def load_source(source: dict):
    """The MeshPair of a job's source: ``{"paths": [...], "max_bytes": limit (optional)}`` or
    ``{"example": name, "size": n}``."""
    if "paths" in source:
        return MeshPair.load(*source["paths"], max_bytes=source.get("max_bytes", DEFAULT_MAX_INPUT_BYTES))
    return gallery.example(source["example"], source.get("size"))


class WorkerState:
    """What one worker process keeps between the chunks of a job: its Morph (``morph_key``
    names what it was built from), its devices, its GL context and renderer (``render_key``),
    and ``builds``, how many Morphs the process has built."""

    def __init__(self):
        self.morph_key = self.morph = self.device = self.gl_device = None
        self.render_key = self.ctx = self.renderer = None
        self.builds = 0
        # A worker with several threads runs our chunks one at a time: one GL context, one GPU.
        self.lock = threading.Lock()

    def release_renderer(self) -> None:
        renderer, ctx = self.renderer, self.ctx
        self.render_key = self.renderer = self.ctx = None
        try:
            if renderer is not None:
                renderer.release()
        finally:
            if ctx is not None:
                ctx.release()

    def morph_for(self, job: dict, pair=None):
        """The job's Morph: kept from an earlier chunk, or built (from ``pair`` or the source)."""
        if self.morph_key == job["morph_key"]:
            return self.morph
        # A new job: what the last one kept goes first (GPU memory, the GL context).
        self.release_renderer()
        self.morph_key = self.morph = None
        init_quiet()  # Warp's greeting would go to every worker's log
        device, gl_device = worker_devices(job)
        morph = build_morph(job["source"] or {}, pair, device, job["morph"])
        self.morph_key, self.morph, self.device, self.gl_device = job["morph_key"], morph, device, gl_device
        self.builds += 1
        return morph

    def renderer_for(self, job: dict, morph):
        """The job's renderer (its settings and view), kept from an earlier chunk or made."""
        if self.render_key == job["render_key"]:
            return self.renderer
        self.release_renderer()
        settings = job["settings"]
        ctx = create_context(settings["gl_backend"], self.gl_device)
        try:
            renderer = make_renderer(ctx, morph, settings, job["view"])
        except BaseException:
            ctx.release()
            raise
        self.render_key, self.ctx, self.renderer = job["render_key"], ctx, renderer
        return renderer


_STATE = WorkerState()


def worker_state() -> WorkerState:
    """The state of this worker process (one per process)."""
    return _STATE


def bounds_task(job: dict, frames: list[int], pair=None):
    """On a worker: (the union of the boxes of these frames (x0, x1, y0, y1), warnings)."""
    state = worker_state()
    with state.lock, warnings.catch_warnings(record=True) as caught:
        morph = state.morph_for(job, pair)
        box, _ = frame_bounds(morph, job_times(job), keep_bytes=0, indices=frames)
    return box, [(warning.category, str(warning.message)) for warning in caught]


def render_task(job: dict, frames: list[int], pair=None):
    """On a worker: render the frames of one chunk that are not there yet; (their records,
    warnings, the MSAA samples they drew with, or None where none was drawn)."""
    state = worker_state()
    with state.lock, warnings.catch_warnings(record=True) as caught:
        times = job_times(job)
        plan = plan_frames(job["output"], job["count"], frames, ease=job["ease"], overwrite=job["overwrite"],
                           times=times)
        records = [frame_record(item, "skipped") for item in plan if item["action"] == "skip"]
        todo = [item for item in plan if item["action"] == "render"]
        samples = None
        if todo:
            morph = state.morph_for(job, pair)
            renderer = state.renderer_for(job, morph)
            samples = renderer.samples  # what this worker's GL device offers of those asked
            remove_stale_temporaries([item["path"] for item in todo])
            render_items(morph, renderer, todo, on_record=records.append, times=times,
                         allow_unconverged=job["allow_unconverged"])
        name = worker_name()
        for record in records:
            record["worker"] = name
        records.sort(key=lambda record: record["frame"])
    return records, [(warning.category, str(warning.message)) for warning in caught], samples
