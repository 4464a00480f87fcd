"""GLSL shaders, one stage per file, and their loader.

:func:`load_shader` reads a file of this package through ``importlib.resources`` (installed as
``gpumorph.shaders``, or the top-level ``shaders/`` folder of a source checkout), once per name.
"""
from __future__ import annotations

import functools
import importlib.resources

from gpumorph.errors import RenderError

__all__ = ["load_shader"]


@functools.lru_cache(maxsize=None)
def load_shader(name: str) -> str:
    """The text of the shader file ``name`` (e.g. ``"fill_fragment.glsl"``) in this package."""
    resource = importlib.resources.files(__name__).joinpath(name)
    if not resource.is_file():
        raise RenderError(f"shader file {name} is missing from the gpumorph.shaders package")
    return resource.read_text(encoding="utf-8")
