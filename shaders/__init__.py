"""GLSL shaders, one stage per file, and their loader.

:func:`load_shader` reads a file of this package through ``importlib.resources`` (installed as
``gpumorph.shaders``, or the top-level ``shaders/`` folder of a source checkout), once per name,
with ``#include "part.glsl"`` lines expanded (GLSL has no include): parts such as
``colormap_lookup.glsl`` are shared by several stages, and are no stage themselves.
"""
from __future__ import annotations

import functools
import importlib.resources
import re

from gpumorph.errors import RenderError

__all__ = ["load_shader"]


_INCLUDE = re.compile(r'^#include "([A-Za-z0-9_.]+)"[ \t]*$', re.M)


@functools.lru_cache(maxsize=None)
def load_shader(name: str) -> str:
    """The text of the shader file ``name`` (e.g. ``"fill_fragment.glsl"``) in this package, each
    line ``#include "part.glsl"`` replaced by that file's text (parts may include parts; a
    part included twice, or including itself, is a RenderError)."""
    return _expand(name, ())


def _expand(name: str, within: tuple[str, ...]) -> str:
    if name in within:
        raise RenderError(f"shader file {name} includes itself (through {' -> '.join(within)})")
    resource = importlib.resources.files(__name__).joinpath(name)
    if not resource.is_file():
        where = f" (included by {within[-1]})" if within else ""
        raise RenderError(f"shader file {name}{where} is missing from the gpumorph.shaders package")
    text = resource.read_text(encoding="utf-8")
    return _INCLUDE.sub(lambda match: _expand(match.group(1), within + (name,)).rstrip("\n"), text)
