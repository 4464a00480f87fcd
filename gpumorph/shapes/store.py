"""Save a pair made from shapes with its provenance.

The .npz gets the three keys every pair file has (source, target, triangles) and one more,
``provenance``: a JSON string (a 0-d unicode array, readable without pickle). MeshPair.load
reads only the three keys it knows, so the file stays an ordinary pair file.
"""
from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from gpumorph.errors import UsageError

PROVENANCE_KEY = "provenance"


def save_pair(pair, path: str | os.PathLike) -> None:
    """Write ``pair`` to a .npz with its ``provenance`` (if any) as JSON."""
    path = pathlib.Path(path)
    if path.suffix.lower() != ".npz":
        raise UsageError(f"{path}: a pair made from shapes is written as a .npz file")
    provenance = json.dumps(getattr(pair, "provenance", {}), sort_keys=True)
    # Through a file object: np.savez would append ".npz" to a name that lacks it in lower case.
    with open(path, "wb") as f:
        np.savez(f, source=pair.source, target=pair.target, triangles=pair.triangles,
                 **{PROVENANCE_KEY: np.array(provenance)})


def load_provenance(path: str | os.PathLike) -> dict:
    """The provenance stored in a pair .npz ({} if none)."""
    with np.load(path, allow_pickle=False) as data:
        if PROVENANCE_KEY not in data.files:
            return {}
        return json.loads(str(data[PROVENANCE_KEY]))
