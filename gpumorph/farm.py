"""Render farms: frame ranges in chunks on Dask distributed workers, one GPU per worker.

``gpumorph render PAIR -o frames/f_####.png --count 240 --workers 4`` starts a local Dask
cluster (127.0.0.1 only, one process and one thread per worker); ``--scheduler tcp://host:8786``
uses a running one. Frames go to the workers in chunks (``--chunk-size``). Each worker process
builds its Morph and its renderer once and keeps them for its later chunks of the same job. The
view is the same for every chunk: the workers measure the frames' boxes, the client takes their
union, fits the view once and sends it with every chunk.

Chunks are idempotent, so Dask may run one twice: frames are written atomically and frames that
exist are skipped. A chunk whose worker dies is run again elsewhere (the scheduler reschedules
it; ``retries`` more attempts follow an error); the files are the same as a one-process run's.

Dask is an optional extra (``pip install gpumorph[farm]``), imported only here and only when used.

Devices: with ``workers=N`` and ``device="auto"`` on a host with G GPUs, worker i renders on
``cuda:(i % G)`` and EGL device ``i % G`` (``CUDA_VISIBLE_DEVICES`` alone does not pick the EGL
device); without GPUs every worker uses the CPU and Mesa llvmpipe. Workers started by hand for
``--scheduler`` read ``GPUMORPH_DEVICE`` (``cuda:1``) and ``GPUMORPH_GL_DEVICE`` (``1``) from their
environment, else the job's ``device`` / ``gl_device``.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import logging
import os
import sys
import threading
import time

from gpumorph import export
from gpumorph.errors import RenderError, UsageError

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_RETRIES",
    "add_farm_arguments",
    "chunk_frames",
    "render_farm",
    "run_farm",
]

DEFAULT_CHUNK_SIZE = 8
DEFAULT_RETRIES = 2
DEVICE_VARIABLE = "GPUMORPH_DEVICE"
GL_DEVICE_VARIABLE = "GPUMORPH_GL_DEVICE"
_MISSING_DASK = "--workers and --scheduler need Dask: pip install 'gpumorph[farm]' (dask and distributed)"
MORPH_OPTIONS = ("angles", "weights", "anchor", "solver", "root")


def chunk_frames(indices, chunk_size: int) -> list[list[int]]:
    """Consecutive runs of at most ``chunk_size`` of the frame indices, in order."""
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise UsageError(f"chunk size {chunk_size} must be at least 1")
    indices = list(indices)
    return [indices[start : start + chunk_size] for start in range(0, len(indices), chunk_size)]


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise UsageError(_MISSING_DASK) from None
    return distributed


# ---------------------------------------------------------------------------------------------
# On the workers: one Morph and one renderer per process, kept between chunks of a job


_WORKER = {"morph_key": None, "morph": None, "device": None, "gl_device": None,
           "render_key": None, "ctx": None, "renderer": None, "builds": 0}
# A worker with several threads runs our chunks one at a time: one GL context, one GPU.
_WORKER_LOCK = threading.Lock()


def _worker_slot():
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


def _worker_devices(job: dict) -> tuple[str, int | None]:
    device = os.environ.get(DEVICE_VARIABLE) or job["device"]
    gl_device = os.environ.get(GL_DEVICE_VARIABLE) or job["gl_device"]
    gl_device = int(gl_device) if gl_device is not None else None
    if device == "auto":
        import warp as wp

        from gpumorph.devices import init_quiet

        init_quiet()
        gpus = wp.get_cuda_device_count()
        if not gpus:
            return "cpu", gl_device
        slot = _worker_slot() if job["pin_by_slot"] else None
        index = slot % gpus if slot is not None else 0
        if gl_device is None and slot is not None:
            gl_device = index
        return f"cuda:{index}", gl_device
    return device, gl_device


def _load_source(source: dict):
    from gpumorph.mesh import MeshPair

    if "paths" in source:
        return MeshPair.load(*source["paths"])
    from gpumorph import gallery

    return gallery.example(source["example"], source.get("size"))


def _release_renderer():
    renderer, ctx = _WORKER["renderer"], _WORKER["ctx"]
    _WORKER.update(render_key=None, renderer=None, ctx=None)
    try:
        if renderer is not None:
            renderer.release()
    finally:
        if ctx is not None:
            ctx.release()


def _worker_morph(job: dict, pair):
    if _WORKER["morph_key"] == job["morph_key"]:
        return _WORKER["morph"]
    # A new job: what the last one kept goes first (GPU memory, the GL context).
    _release_renderer()
    _WORKER.update(morph_key=None, morph=None)
    from gpumorph.devices import init_quiet
    from gpumorph.morph import Morph

    init_quiet()  # Warp's greeting would go to every worker's log
    device, gl_device = _worker_devices(job)
    if pair is None:
        pair = _load_source(job["source"])
    morph = Morph(pair, device=device, **job["morph"])
    _WORKER.update(morph_key=job["morph_key"], morph=morph, device=device, gl_device=gl_device,
                   builds=_WORKER["builds"] + 1)
    return morph


def _worker_renderer(job: dict, morph):
    if _WORKER["render_key"] == job["render_key"]:
        return _WORKER["renderer"]
    _release_renderer()
    from gpumorph.render import create_context

    settings = job["settings"]
    ctx = create_context(settings["gl_backend"], _WORKER["gl_device"])
    try:
        renderer = export.make_renderer(ctx, morph, settings, job["view"])
    except BaseException:
        ctx.release()
        raise
    _WORKER.update(render_key=job["render_key"], ctx=ctx, renderer=renderer)
    return renderer


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return str(os.getpid())


def bounds_task(job: dict, frames: list[int], pair=None) -> tuple[float, float, float, float]:
    """On a worker: the union of the boxes of these frames, (x0, x1, y0, y1)."""
    with _WORKER_LOCK:
        morph = _worker_morph(job, pair)
        times = export.frame_times(job["count"], job["ease"])
        box, _ = export.frame_bounds(morph, times, keep_bytes=0, indices=frames)
        return box


def render_task(job: dict, frames: list[int], pair=None) -> list[dict]:
    """On a worker: render the frames of one chunk that are not there yet; their records."""
    with _WORKER_LOCK:
        plan = export.plan_frames(job["output"], job["count"], frames, ease=job["ease"], overwrite=job["overwrite"])
        records = [export.frame_record(item, "skipped") for item in plan if item["action"] == "skip"]
        todo = [item for item in plan if item["action"] == "render"]
        if todo:
            morph = _worker_morph(job, pair)
            renderer = _worker_renderer(job, morph)
            export.remove_stale_temporaries([item["path"] for item in todo])
            times = export.frame_times(job["count"], job["ease"])
            export.render_items(morph, renderer, todo, on_record=records.append, times=times)
        name = _worker_name()
        for record in records:
            record["worker"] = name
        return sorted(records, key=lambda record: record["frame"])


# ---------------------------------------------------------------------------------------------
# In the client


@contextlib.contextmanager
def _connect(client=None, workers: int | None = None, scheduler: str | None = None):
    """A distributed Client: the given one, one to ``scheduler``, or a LocalCluster of ``workers``."""
    if client is not None:
        yield client, False
        return
    distributed = _import_distributed()
    if scheduler:
        try:
            own = distributed.Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as error:
            raise RenderError(f"could not reach the Dask scheduler at {scheduler}: {error}") from None
        except ValueError as error:
            raise UsageError(f"--scheduler {scheduler!r}: {error}") from None
        try:
            yield own, False
        finally:
            own.close()
        return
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
    try:
        own = distributed.Client(cluster)
        try:
            yield own, True
        finally:
            own.close()
    finally:
        cluster.close()


def _source_key(pair, source) -> str:
    digest = hashlib.sha256()
    if source is not None:
        digest.update(json.dumps(source, sort_keys=True).encode())
        for path in source.get("paths", ()):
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
    on_frame=None,
    progress: bool | None = None,
    **render_options,
) -> dict:
    """Render an animation on Dask workers; the same files as :func:`export.render_animation`.

    pair: a MeshPair (scattered to the workers once), or the source the workers load it from:
    ``{"paths": ["pair.npz"]}`` (absolute paths on a file system they share) or
    ``{"example": "spiral", "size": 2000}``.
    output: a PNG frame template (``frames/frame_####.png``) on a file system the workers share.
    client / scheduler / workers: a distributed Client, a scheduler address, or the number of
    local worker processes to start (one of them).
    morph_options: Morph's angles, weights, anchor, solver, root; device: ``"auto"`` (one GPU per
    worker, see the module notes) or a Warp device for every worker; gl_device: the EGL device.
    render_options: size, samples, view, colormap, wireframe, highlight_degenerate, background,
    gl_backend, as :func:`export.render_animation` takes them.
    on_frame: called in the client with each finished frame's record (plus "worker").

    Returns the summary of :func:`export.render_animation` (its "renderer" is None), with
    "workers" (how many there were at the start) and "chunks".
    """
    start = time.perf_counter()
    if export.output_kind(output) != "png":
        raise UsageError("a render farm writes PNG frame sequences (frames/frame_####.png), not MP4 or GIF")
    unknown = set(render_options) - {"size", "samples", "view", "colormap", "wireframe", "highlight_degenerate",
                                     "background", "gl_backend"}
    if unknown:
        raise TypeError(f"render_farm() got unexpected options {', '.join(sorted(unknown))}")
    settings = export.render_settings(output, **render_options)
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
    times, plan, todo, records, report = export.start_run(output, count, frames, ease=ease, overwrite=overwrite,
                                                          on_frame=on_frame)
    count = len(times)
    template = export._frame_template(output, count)
    source = None if hasattr(pair, "triangles") else dict(pair)
    if source is not None and "paths" in source:
        source["paths"] = [os.path.abspath(os.fspath(path)) for path in source["paths"]]
    todo = [item["frame"] for item in todo]
    chunks = chunk_frames(todo, chunk_size)
    view = settings["view"]
    n_workers = 0
    if todo:
        folder = os.path.dirname(template)
        os.makedirs(folder, exist_ok=True)
        morph_key = _key(_source_key(pair if source is None else None, source), morph_options, device, gl_device)
        job = {
            "morph_key": morph_key,
            "source": source,
            "morph": morph_options,
            "device": device,
            "gl_device": gl_device,
            "pin_by_slot": client is None and workers is not None,
            "output": template,
            "count": count,
            "ease": ease,
            "overwrite": overwrite,
            "settings": settings,
            "view": view,
        }
        paths = [item["path"] for item in plan if item["action"] == "render"]
        try:
            with _connect(client, workers, scheduler) as (dask_client, local):
                n_workers = len(dask_client.scheduler_info().get("workers", {}))
                view = _run_job(dask_client, job, pair if source is None else None, chunks, chunk_size, retries,
                                report, progress)
        finally:
            # Workers that died mid-frame (a kill, a closed local cluster) left temporary files.
            export.remove_stale_temporaries(paths)
    summary = export._summary(plan, records, "png", template, settings, view, settings["samples"], None,
                              time.perf_counter() - start)
    summary.update(workers=n_workers, chunks=len(chunks))
    return summary


def _run_job(client, job, pair, chunks, chunk_size, retries, report, progress):
    distributed = _import_distributed()
    from tqdm import tqdm

    futures = []
    try:
        pair_future = client.scatter(pair, broadcast=True) if pair is not None else None
        view = job["view"]
        if view is None:
            # The view of the whole animation: every frame's box, measured where the Morphs are.
            all_chunks = chunk_frames(range(job["count"]), chunk_size)
            futures = [client.submit(bounds_task, job, chunk, pair_future, retries=retries, pure=False)
                       for chunk in all_chunks]
            try:
                boxes = client.gather(futures)
            except Exception as error:
                raise RenderError(f"the workers could not measure the frames to fit the view: "
                                  f"{export._describe(error)}") from None
            view = export.fit_frames(export.union_bounds(boxes), job["settings"]["size"])
            job = dict(job, view=view)
        job["render_key"] = _key(job["morph_key"], job["settings"], view)
        futures = [client.submit(render_task, job, chunk, pair_future, retries=retries, pure=False)
                   for chunk in chunks]
        chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks)}
        show = sys.stderr.isatty() if progress is None else bool(progress)
        total = sum(len(chunk) for chunk in chunks)
        with tqdm(total=total, unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:
            for future in distributed.as_completed(futures):
                try:
                    chunk_records = future.result()
                except Exception as error:  # the chunk failed on every try: its frames are listed
                    message = f"chunk of frames {export.format_frames(chunk_of[future.key])}: {export._describe(error)}"
                    plan = export.plan_frames(job["output"], job["count"], chunk_of[future.key],
                                              ease=job["ease"], overwrite=True)
                    chunk_records = [export.frame_record(item, "failed", error=message) for item in plan]
                for record in chunk_records:
                    bar.update(1)
                    report(record)
        return view
    except BaseException:
        # Interrupted, or the client failed: no chunk should go on without us.
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise


# ---------------------------------------------------------------------------------------------
# Command-line glue


def add_farm_arguments(parser: argparse.ArgumentParser) -> None:
    """The render-farm options of ``gpumorph render``: --workers, --scheduler, --chunk-size, --retries."""
    from gpumorph.cli.values import positive_int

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


def pair_source(args) -> dict:
    """Where workers load the pair of the parsed ``gpumorph render`` arguments from."""
    if args.example:
        return {"example": args.example, "size": args.example_size}
    return {"paths": [os.path.abspath(path) for path in args.pair]}


def dry_run_chunks(args: argparse.Namespace) -> dict:
    """What ``--dry-run`` adds to the plan on a farm: {"chunks": the frames of each task}."""
    if export.output_kind(args.output) != "png":
        raise UsageError("--workers and --scheduler render PNG frame sequences (frames/frame_####.png), not MP4 or GIF")
    plan = export.plan_frames(args.output, args.count, args.frames, ease=args.ease, overwrite=args.overwrite)
    return {"chunks": chunk_frames([item["frame"] for item in plan if item["action"] == "render"], args.chunk_size)}


def run_farm(args: argparse.Namespace, pair) -> int:
    """``gpumorph render ... --workers N | --scheduler ADDRESS``: render, report, the exit code."""
    from gpumorph.morph import parse_anchor

    if export.output_kind(args.output) != "png":
        raise UsageError("--workers and --scheduler render PNG frame sequences (frames/frame_####.png), not MP4 or GIF")
    if not 0 <= args.root < pair.n_triangles:
        raise UsageError(f"--root {args.root} is out of range: the pair has {pair.n_triangles} triangles")
    try:
        parse_anchor(args.anchor, pair.n_vertices)
    except ValueError as error:
        raise UsageError(str(error)) from None
    _import_distributed()
    log_format = getattr(args, "log_format", "human")
    finished = []

    def on_frame(record):
        finished.append(record)
        if log_format == "json":
            export.emit_json({"event": "frame", **record})

    settings = export._render_settings_from(args)
    try:
        with export.stop_on_signals():
            summary = render_farm(
                pair_source(args),
                args.output,
                count=args.count,
                frames=args.frames,
                workers=args.workers,
                scheduler=args.scheduler,
                chunk_size=args.chunk_size,
                retries=args.retries,
                morph_options={key: getattr(args, key) for key in MORPH_OPTIONS},
                device=args.device,
                gl_device=args.gl_device,
                ease=args.ease,
                overwrite=args.overwrite,
                on_frame=on_frame,
                progress=False if log_format == "json" else None,
                **{key: settings[key] for key in ("size", "samples", "view", "colormap", "wireframe",
                                                  "highlight_degenerate", "background", "gl_backend")},
            )
    except export.Interrupted as error:
        return export.report_interrupted(args, error, sum(record["status"] != "failed" for record in finished))
    return export.report_outcome(args, summary, workers=summary["workers"], chunks=summary["chunks"])
