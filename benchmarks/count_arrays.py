"""The device arrays a Morph holds for an export, counted: every Warp array reachable from the
Morph (each once), summed by owner, in bytes a triangle. A count, not a measurement of the
device's memory (bench_memory.py measures that): no allocator rounding, no CUDA context, no
temporaries. It runs on any device, so the CPU machine can see what a change saves.

    python benchmarks/count_arrays.py --triangles 200000 --device cpu
"""
from __future__ import annotations

import argparse

import numpy as np
import warp as wp

from gpumorph import Morph, gallery
from gpumorph.devices import init_quiet


def reachable_arrays(root, name: str = "morph", depth: int = 8) -> dict[int, tuple[int, str]]:
    """{pointer: (bytes allocated, the first path that reaches it)} for the Warp arrays under `root`
    (attributes of gpumorph objects, lists, tuples and dicts)."""
    found: dict[int, tuple[int, str]] = {}
    seen_objects: set[int] = set()

    def walk(obj, path: str, left: int) -> None:
        if isinstance(obj, wp.array):
            if obj.ptr is not None and obj.ptr not in found:
                found[obj.ptr] = (obj.capacity or obj.size * wp.types.type_size_in_bytes(obj.dtype), path)
            return
        if left == 0 or id(obj) in seen_objects:
            return
        if isinstance(obj, (list, tuple)):
            seen_objects.add(id(obj))
            for i, item in enumerate(obj):
                walk(item, f"{path}[{i}]", left - 1)
        elif isinstance(obj, dict):
            seen_objects.add(id(obj))
            for key, item in obj.items():
                walk(item, f"{path}[{key!r}]", left - 1)
        elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("gpumorph"):
            seen_objects.add(id(obj))
            for key, item in vars(obj).items():
                walk(item, f"{path}.{key}", left - 1)

    walk(root, name, depth)
    return found


def owners(found: dict[int, tuple[int, str]], level: int) -> dict[str, int]:
    """Bytes by the first `level` parts of each array's path."""
    out: dict[str, int] = {}
    for nbytes, path in found.values():
        key = ".".join(path.split(".")[: level + 1])
        out[key] = out.get(key, 0) + nbytes
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triangles", type=int, default=200000)
    parser.add_argument("--layout", default="grid")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--solver", default="amg")
    args = parser.parse_args(argv)
    init_quiet()
    pair = gallery.vortex(args.triangles, layout=args.layout)
    morph = Morph(pair, device=args.device, solver=args.solver)
    for _ in morph.frame_sequence(np.linspace(0.0, 1.0, 16), batch=8):  # a block of 8 and its solver
        pass
    morph.key_frames_for(120, 8)  # a 120-frame export's key frames
    found = reachable_arrays(morph)
    m = pair.n_triangles
    total = sum(nbytes for nbytes, _ in found.values())
    print(f"# {m} triangles ({args.layout}), {args.device}, {morph.solver.name}: {len(found)} arrays, "
          f"{total / m:.0f} B a triangle")
    for level in (1, 2):
        for key, nbytes in sorted(owners(found, level).items(), key=lambda kv: -kv[1])[:12]:
            if nbytes >= 0.02 * total:
                print(f"  {key:<40} {nbytes / m:8.1f} B a triangle")
    return {"triangles": m, "bytes_per_triangle": total / m, "arrays": len(found)}


if __name__ == "__main__":
    main()
