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

Dask is an optional extra (``pip install gpumorph[farm]``), imported only when a farm runs.

Devices: with ``workers=N`` and ``device="auto"`` on a host with G GPUs, worker i renders on
``cuda:(i % G)`` and EGL device ``i % G`` (``CUDA_VISIBLE_DEVICES`` alone does not pick the EGL
device); without GPUs every worker uses the CPU and Mesa llvmpipe. Workers started by hand for
``--scheduler`` read ``GPUMORPH_DEVICE`` (``cuda:1``) and ``GPUMORPH_GL_DEVICE`` (``1``) from their
environment, else the job's ``device`` / ``gl_device``.

``client`` runs in the process that asks for the job, ``worker`` on the Dask workers.
"""
from gpumorph.farm.client import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_RETRIES,
    MORPH_OPTIONS,
    RENDER_OPTIONS,
    check_output,
    chunk_frames,
    connect,
    render_farm,
    require_distributed,
)
from gpumorph.farm.worker import (
    DEVICE_VARIABLE,
    GL_DEVICE_VARIABLE,
    WorkerState,
    bounds_task,
    load_source,
    render_task,
    worker_devices,
    worker_name,
    worker_slot,
    worker_state,
)

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_RETRIES",
    "DEVICE_VARIABLE",
    "GL_DEVICE_VARIABLE",
    "MORPH_OPTIONS",
    "RENDER_OPTIONS",
    "WorkerState",
    "bounds_task",
    "check_output",
    "chunk_frames",
    "connect",
    "load_source",
    "render_farm",
    "render_task",
    "require_distributed",
    "worker_devices",
    "worker_name",
    "worker_slot",
    "worker_state",
]
