"""In the client: connect to Dask, cut the frames into chunks, fit the view from the workers'
boxes, send the chunks, collect their records as they finish."""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sys
import time
import warnings

from gpumorph.errors import RenderError, UsageError
from gpumorph.export import (
    check_output_path,
    describe_error,
    fit_frames,
    format_frames,
    frame_record,
    output_kind,
    plan_frames,
    remove_stale_temporaries,
    render_settings,
    start_run,
    view_frames,
)
from gpumorph.farm.worker import bounds_task, job_times, render_task
from gpumorph.morph.sequence import union_bounds
from gpumorph.signals import held_signals

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_RETRIES",
    "MORPH_OPTIONS",
    "RENDER_OPTIONS",
    "check_output",
    "chunk_frames",
    "connect",
    "render_farm",
    "require_distributed",
]

DEFAULT_CHUNK_SIZE = 8
DEFAULT_RETRIES = 2
# What render_farm passes on to each worker's Morph and Renderer.
MORPH_OPTIONS = ("angles", "weights", "anchor", "solver", "root", "solver_options")
RENDER_OPTIONS = ("size", "samples", "view", "colormap", "wireframe", "highlight_degenerate", "background",
                  "gl_backend")
_MISSING_DASK = "--workers and --scheduler need Dask: pip install 'gpumorph[farm]' (dask and distributed)"


def chunk_frames(indices, chunk_size: int) -> list[list[int]]:
    """Consecutive runs of at most ``chunk_size`` of the frame indices, in order."""
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise UsageError(f"chunk size {chunk_size} must be at least 1")
    indices = list(indices)
    return [indices[start : start + chunk_size] for start in range(0, len(indices), chunk_size)]


def check_output(output) -> None:
    """A UsageError unless ``output`` is a PNG frame template: a farm's chunks write frames."""
    if output_kind(output) != "png":
        raise UsageError("a render farm writes PNG frame sequences (frames/frame_####.png), not MP4 or GIF")


def require_distributed():
    """The ``distributed`` module, or a UsageError that says what to install."""
    try:
        import distributed
    except ImportError:
        raise UsageError(_MISSING_DASK) from None
    return distributed


def _close(thing) -> None:
    with held_signals():
        thing.close()


def _close_local(client, cluster) -> None:
    """Close our own LocalCluster and its client, with the logs of its scheduler (which runs in
    this process) off meanwhile: after an interruption it logs a CRITICAL message and a
    traceback for the keys of a client that went first, or an ERROR for a graph update cut
    short if the cluster goes first. Neither is news to the user."""
    before = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        with held_signals():
            try:
                client.close()
            finally:
                cluster.close()
    finally:
        logging.disable(before)


@contextlib.contextmanager
def connect(client=None, workers: int | None = None, scheduler: str | None = None):
    """(Client, whether we started its cluster): the given client, one to ``scheduler``, or a
    LocalCluster of ``workers`` processes, closed at the end (a given client stays open).
    Connecting and closing run in held sections (gpumorph.signals): an interruption waits for
    them, so that no half-started cluster is left behind."""
    if client is not None:
        yield client, False
        return
    distributed = require_distributed()
    with contextlib.ExitStack() as opened:
        if scheduler:
            try:
                with held_signals():
                    own = distributed.Client(scheduler, timeout="30s")
                    opened.callback(_close, own)
            except (OSError, TimeoutError) as error:
                raise RenderError(f"could not reach the Dask scheduler at {scheduler}: {error}") from None
            except ValueError as error:
                raise UsageError(f"--scheduler {scheduler!r}: {error}") from None
            yield own, False
            return
        with held_signals():
            cluster = distributed.LocalCluster(
                n_workers=int(workers),
                processes=True,
                threads_per_worker=1,
                host="127.0.0.1",
                # No dashboard; the scheduler's small HTTP server stays on 127.0.0.1 on a free port.
                dashboard_address=None,
                scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                worker_dashboard_address=None,
                # GPU workers hold big host buffers now and then; the nanny must not pause or kill them.
                memory_limit=0,
                silence_logs=logging.ERROR,
            )
            opened.callback(_close, cluster)
            own = distributed.Client(cluster)
            opened.pop_all()
            opened.callback(_close_local, own, cluster)
        yield own, True


def _source_key(pair, source) -> str:
    digest = hashlib.sha256()
    if source is not None:
        digest.update(json.dumps(source, sort_keys=True).encode())
        for path in [*source.get("paths", ()), *source.get("keyframes", ())]:
            stat = os.stat(path)
            digest.update(f"{stat.st_size}:{stat.st_mtime_ns}".encode())
    else:
        for array in (pair.source, pair.target, pair.triangles):
            digest.update(str(array.dtype).encode() + str(array.shape).encode())
            digest.update(memoryview(array).cast("B") if array.flags.c_contiguous else array.tobytes())
    return digest.hexdigest()[:20]


def _key(*parts) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:20]


def render_farm(
    pair,
    output,
    *,
    count: int = 60,
    frames=None,
    client=None,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    retries: int = DEFAULT_RETRIES,
    morph_options: dict | None = None,
    device: str = "auto",
    gl_device: int | None = None,
    ease: str = "linear",
    overwrite: bool = False,
    allow_unconverged: bool = False,
    on_frame=None,
    progress: bool | None = None,
    timeline: dict | None = None,
    **render_options,
) -> dict:
    """Render an animation on Dask workers; the same files as :func:`export.render_animation`.

    pair: a MeshPair (scattered to the workers once), or the source the workers load it from:
    ``{"paths": ["pair.npz"]}`` (absolute paths on a file system they share) or
    ``{"example": "spiral", "size": 2000}``; or the keyframe mesh files of a MorphChain,
    ``{"keyframes": [paths], "durations": None or [K - 1 shares]}``.
    timeline: a keyframe FrameTimeline's ``job()`` (holds, ping-pong) in place of ``count``
    frames eased by ``ease``.
    output: a PNG frame template (``frames/frame_####.png``) on a file system the workers share.
    client / scheduler / workers: a distributed Client, a scheduler address, or the number of
    local worker processes to start (one of them).
    morph_options: Morph's angles, weights, anchor, solver, root, solver_options; device:
    ``"auto"`` (one GPU per worker, see the package notes) or a Warp device for every worker;
    gl_device: the EGL device.
    render_options: size, samples, view, colormap, wireframe, highlight_degenerate, background,
    gl_backend, as :func:`export.render_animation` takes them (and allow_unconverged).
    on_frame: called in the client with each finished frame's record (plus "worker").

    Returns the summary of :func:`export.render_animation` (its "renderer" is None), with
    "workers" (how many there were at the start) and "chunks". Warnings raised on the workers
    (a SolverWarning) are raised again here, once each.
    """
    check_output(output)
    unknown = set(render_options) - set(RENDER_OPTIONS)
    if unknown:
        raise TypeError(f"render_farm() got unexpected options {', '.join(sorted(unknown))}")
    settings = render_settings(output, **render_options)
    morph_options = dict(morph_options or {})
    if set(morph_options) - set(MORPH_OPTIONS):
        raise TypeError(f"morph_options may hold {', '.join(MORPH_OPTIONS)}, got {', '.join(sorted(morph_options))}")
    if retries < 0:
        raise UsageError(f"retries {retries} must be >= 0")
    if sum(x is not None for x in (client, workers, scheduler)) != 1:
        raise UsageError("give exactly one of client, workers (a local cluster) or scheduler (an address)")
    if workers is not None and int(workers) < 1:
        raise UsageError(f"workers {workers} must be at least 1")
    output = os.path.abspath(os.fspath(output))
    run = start_run(output, count, frames, ease=ease, overwrite=overwrite, on_frame=on_frame,
                    times=job_times({"count": count, "ease": ease, "timeline": timeline}))
    source = None if hasattr(pair, "triangles") else dict(pair)
    for key in ("paths", "keyframes"):
        if source is not None and key in source:
            source[key] = [os.path.abspath(os.fspath(path)) for path in source[key]]
    chunks = chunk_frames([item["frame"] for item in run.todo], chunk_size)
    view = settings["view"]
    n_workers, samples = 0, 0  # samples: as in one process, 0 where no frame drew
    if run.todo:
        check_output_path(run.template, make_folders=True)
        os.makedirs(os.path.dirname(run.template), exist_ok=True)
        morph_key = _key(_source_key(pair if source is None else None, source), morph_options, device, gl_device)
        job = {
            "morph_key": morph_key,
            "source": source,
            "morph": morph_options,
            "device": device,
            "gl_device": gl_device,
            "pin_by_slot": client is None and workers is not None,
            "output": run.template,
            "count": run.count,
            "ease": ease,
            "timeline": timeline,
            "overwrite": overwrite,
            "allow_unconverged": bool(allow_unconverged),
            "settings": settings,
            "view": view,
        }
        try:
            with connect(client, workers, scheduler) as (dask_client, _):
                with held_signals():
                    n_workers = len(dask_client.scheduler_info().get("workers", {}))
                view, samples = _run_job(dask_client, job, pair if source is None else None, chunks, chunk_size,
                                         retries, run.report, progress)
        finally:
            # Workers that died mid-frame (a kill, a closed local cluster) left temporary files.
            remove_stale_temporaries([item["path"] for item in run.todo])
    summary = run.summary(settings, view, samples, None)
    summary.update(workers=n_workers, chunks=len(chunks))
    return summary


class _Warnings:
    """Shows the warnings that come back from the workers, each distinct one once."""

    def __init__(self):
        self._seen = set()

    def show(self, caught) -> None:
        for category, message in caught:
            if (category, message) not in self._seen:
                self._seen.add((category, message))
                warnings.warn(message, category, stacklevel=2)


def _finished(futures, step: float = 0.1):
    """(future, result, error) for each of the futures as it finishes, error None or what it
    raised. The client's calls run in held sections (gpumorph.signals) with sleeps of ``step``
    seconds between them: an interruption inside Dask's own waits would leave its tasks
    failing on the event loop's thread, each with a traceback on stderr."""
    distributed = require_distributed()
    with held_signals():
        pending = distributed.as_completed(futures)
    while True:
        with held_signals():
            if pending.is_empty():
                return
            done = []
            for future in pending.next_batch(block=False):
                try:
                    done.append((future, future.result(), None))
                except Exception as error:
                    done.append((future, None, error))
        if not done:
            time.sleep(step)
        yield from done


def _run_job(client, job, pair, chunks, chunk_size, retries, report, progress):
    from tqdm import tqdm

    relay = _Warnings()
    futures = []
    try:
        with held_signals():
            pair_future = client.scatter(pair, broadcast=True) if pair is not None else None
        view = job["view"]
        if view is None:
            # The view of the whole animation: the boxes of the frames it fits (view_frames),
            # measured where the Morphs are.
            all_chunks = chunk_frames(view_frames(job["count"]), chunk_size)
            with held_signals():
                futures = [client.submit(bounds_task, job, chunk, pair_future, retries=retries, pure=False)
                           for chunk in all_chunks]
            measured = []
            for _, result, error in _finished(futures):
                if error is not None:
                    raise RenderError(f"the workers could not measure the frames to fit the view: "
                                      f"{describe_error(error)}")
                measured.append(result)
            for _, caught in measured:
                relay.show(caught)
            view = fit_frames(union_bounds(box for box, _ in measured), job["settings"]["size"])
            job = dict(job, view=view)
        job["render_key"] = _key(job["morph_key"], job["settings"], view)
        with held_signals():
            futures = [client.submit(render_task, job, chunk, pair_future, retries=retries, pure=False)
                       for chunk in chunks]
        chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks)}
        show = sys.stderr.isatty() if progress is None else bool(progress)
        total = sum(len(chunk) for chunk in chunks)
        drawn = []  # each chunk's MSAA samples, where it drew
        with tqdm(total=total, unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:
            for future, result, error in _finished(futures):
                if error is None:
                    chunk_records, caught, samples = result
                    if samples is not None:
                        drawn.append(samples)
                else:  # the chunk failed on every try: its frames are listed
                    message = f"chunk of frames {format_frames(chunk_of[future.key])}: {describe_error(error)}"
                    plan = plan_frames(job["output"], job["count"], chunk_of[future.key], ease=job["ease"],
                                       overwrite=True, times=job_times(job))
                    chunk_records, caught = [frame_record(item, "failed", error=message) for item in plan], []
                relay.show(caught)
                for record in chunk_records:
                    bar.update(1)
                    report(record)
        return view, (min(drawn) if drawn else 0)
    except BaseException:
        # Interrupted, or the client failed: no chunk should go on without us.
        with contextlib.suppress(Exception), held_signals():
            client.cancel(futures)
        raise
