"""What a job needs in memory, estimated before anything large is allocated, and the check of
that estimate against what the host and the device have.

The mesh-dependent parts are bytes per triangle measured as peaks above the loaded pair by
``benchmarks/bench_memory.py`` (BENCHMARKS.md, "Memory"), rounded up; the image-dependent
parts are counted from the buffers the renderer and the writers allocate. An estimate, not a
bound: it is there to refuse, in one line and before any work, a job that cannot fit.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from gpumorph.errors import UsageError

__all__ = ["MemoryEstimate", "available_memory", "check_memory", "estimate_job", "format_bytes"]

# Peak bytes per triangle above the loaded pair (measured, then rounded up; BENCHMARKS.md):
# the Morph's set-up and its frames, by where the morph runs and how it solves
MORPH_BYTES_PER_TRIANGLE = {
    ("cpu", "direct"): 1000,  # SuperLU's factors dominate
    ("cpu", "iterative"): 600,  # cg, amg
    ("cuda", "direct"): 1000,  # the factorization is on the host
    ("cuda", "iterative"): 300,  # the host's share of the set-up (128 MB measured at 1M, 160 at 4M)
}
# the device arrays, hierarchy (built on the device) and frame blocks of 8: 834-838 B a triangle
# measured at 1M and 4M by bench_memory.py, a peak of 903 at 16M by bench_setup.py (H200)
CUDA_DEVICE_BYTES_PER_TRIANGLE = 1000
# the process itself: Python, numpy, Warp and its kernels, and on CUDA its context
WARP_BYTES = {"cpu": 256 * 2**20, "cuda": 512 * 2**20}  # 204 MB and 204 + 260 MB measured
EXAMPLE_BYTES_PER_TRIANGLE = 500  # building a built-in example (470 measured at 1M)
# x264 keeps its lookahead and reference frames, 1.5 bytes a pixel each (yuv420p)
X264_FRAMES = {"ultrafast": 8, "superfast": 8, "veryfast": 20, "faster": 30, "fast": 40, "medium": 50,
               "slow": 60, "slower": 70, "veryslow": 70}


def format_bytes(n: float) -> str:
    """1.5 GiB, 320 MiB, 12 KiB: for messages."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


@dataclass
class MemoryEstimate:
    """Bytes a job needs on the host and on its CUDA device (0 for a CPU job), by part:
    ``parts`` maps a name to (``"host"`` or ``"device"``, bytes)."""

    parts: dict[str, tuple[str, int]] = field(default_factory=dict)

    def add(self, name: str, where: str, nbytes: float) -> None:
        if nbytes > 0:
            self.parts[name] = (where, int(nbytes))

    @property
    def host(self) -> int:
        return sum(b for where, b in self.parts.values() if where == "host")

    @property
    def device(self) -> int:
        return sum(b for where, b in self.parts.values() if where == "device")

    def largest(self, where: str) -> str:
        """The biggest part on ``where``, for messages: 'the morph (1.2 GiB)'."""
        name, (_, nbytes) = max(((n, p) for n, p in self.parts.items() if p[0] == where), key=lambda item: item[1][1])
        return f"{name} ({format_bytes(nbytes)})"

    def as_dict(self) -> dict:
        return {"host_bytes": self.host, "device_bytes": self.device,
                "parts": {name: {"where": where, "bytes": b} for name, (where, b) in self.parts.items()}}


def estimate_job(
    n_triangles: int,
    *,
    device: str = "cpu",
    solver: str = "auto",
    build_example: bool = False,
    output_kind: str | None = None,
    size: tuple[int, int] | None = None,
    samples: int = 0,
    count: int = 0,
    preset: str = "medium",
    kept_frames: int = 0,
    n_vertices: int | None = None,
) -> MemoryEstimate:
    """The memory of a job on ``n_triangles``: a built-in example built (``build_example``), the
    Morph on ``device`` with ``solver`` (auto: direct on the CPU, amg on CUDA), and, when
    ``output_kind`` is "png", "mp4" or "gif", rendering at ``size`` with ``samples`` MSAA
    samples (``count`` frames: a GIF holds them all until it is written); ``kept_frames``
    vertex arrays held at once (``interpolate`` keeps every frame it writes)."""
    cuda = str(device).startswith("cuda")
    iterative = solver in ("cg", "amg") or (solver == "auto" and cuda)
    n_vertices = n_triangles if n_vertices is None else n_vertices  # about m/2 to m for planar meshes
    estimate = MemoryEstimate()
    if build_example:
        estimate.add("building the example", "host", EXAMPLE_BYTES_PER_TRIANGLE * n_triangles)
    key = ("cuda" if cuda else "cpu", "iterative" if iterative else "direct")
    estimate.add("Python, Warp and its kernels", "host", WARP_BYTES[key[0]])
    estimate.add("the morph", "host", MORPH_BYTES_PER_TRIANGLE[key] * n_triangles)
    if cuda:
        estimate.add("the morph on the GPU", "device", CUDA_DEVICE_BYTES_PER_TRIANGLE * n_triangles)
    estimate.add("the frames kept", "host", 16 * n_vertices * kept_frames)
    if output_kind and size:
        width, height = size
        pixels = width * height
        # MSAA colour target and its resolve target (RGBA8), the YUV conversion on CUDA; with
        # llvmpipe (no GPU) these are host memory
        gl_where = "device" if cuda else "host"
        estimate.add("the framebuffers", gl_where, 4 * pixels * (max(samples, 1) + 1) + (6 * pixels if cuda else 0))
        estimate.add("the vertex and index buffers", gl_where, 8 * n_vertices + 12 * n_triangles + 4 * n_triangles)
        # read-back images in flight (the frame being written and the next two)
        estimate.add("the read-back frames", "host", 3 * 4 * pixels)
        if output_kind == "mp4":
            estimate.add("the x264 encoder", "host", 1.5 * pixels * X264_FRAMES.get(preset, 70))
        elif output_kind == "gif":
            estimate.add("the GIF's frames", "host", 4 * pixels * max(count, 1))
    return estimate


def _cgroup_limit() -> int | None:
    """What this process's cgroup (a container's memory limit) still allows, or None."""
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            with open(limit_file) as f:
                text = f.read().strip()
            if text == "max":
                return None
            limit = int(text)
            with open(usage_file) as f:
                usage = int(f.read().strip())
        except (OSError, ValueError):
            continue
        if limit >= 2**60:  # cgroup v1's "no limit"
            return None
        return max(limit - usage, 0)
    return None


def host_available() -> int | None:
    """Bytes the host can still give: MemAvailable (Linux), within a container's limit; None
    where neither can be read."""
    available = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    available = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if available is None:
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, AttributeError):
            available = None
    limit = _cgroup_limit()
    if limit is not None:
        available = limit if available is None else min(available, limit)
    return available


def available_memory(device: str) -> tuple[int | None, int | None]:
    """(host bytes available, device bytes free): the device's None for the CPU."""
    device_free = None
    if str(device).startswith("cuda"):
        import warp as wp

        device_free = int(wp.get_device(device).free_memory)
    return host_available(), device_free


def check_memory(estimate: MemoryEstimate, device: str, max_memory: int | None = None) -> None:
    """UsageError, in one line, where the estimate exceeds what the host or the device has, or
    ``max_memory`` bytes where given (which replaces both detected amounts)."""
    host, device_free = available_memory(device)
    if max_memory is not None:
        host = device_free = max_memory
    for where, need, have, what in (("host", estimate.host, host, "this host"),
                                    ("device", estimate.device, device_free, device)):
        if have is None or need <= have:
            continue
        given = (f"--max-memory allows {format_bytes(have)}" if max_memory is not None
                 else f"{what} has {format_bytes(have)} available")
        raise UsageError(
            f"this job needs about {format_bytes(need)} of {where} memory, mostly {estimate.largest(where)}, "
            f"and {given}: use a smaller mesh, image or job, or --max-memory SIZE to try anyway")
