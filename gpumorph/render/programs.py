"""The renderer's GL programs, compiled from the shader files in gpumorph.shaders."""
from __future__ import annotations

import moderngl

from gpumorph import shaders
from gpumorph.errors import RenderError

__all__ = ["PROGRAMS", "compile_program"]

# Shader stages of each program, as file names in gpumorph.shaders.
PROGRAMS = {
    "fill": {"vertex_shader": "mesh_vertex.glsl", "fragment_shader": "fill_fragment.glsl"},
    "wire": {"vertex_shader": "mesh_vertex.glsl", "fragment_shader": "wire_fragment.glsl"},
    "texture": {"vertex_shader": "texture_vertex.glsl", "fragment_shader": "texture_fragment.glsl"},
    "yuv420": {"vertex_shader": "fullscreen_vertex.glsl", "fragment_shader": "yuv420_fragment.glsl"},
}


def compile_program(ctx: moderngl.Context, name: str) -> moderngl.Program:
    """The program ``name`` of :data:`PROGRAMS`, compiled and linked on ``ctx`` (current).

    Raises RenderError naming the shader file(s) that failed, with the compiler's message.
    """
    stages = PROGRAMS[name]
    # Through the module, so that a test can stand in for the loader.
    sources = {stage: shaders.load_shader(file_name) for stage, file_name in stages.items()}
    try:
        return ctx.program(**sources)
    except moderngl.Error as error:
        message = str(error)
        # moderngl names the stage that failed (e.g. "fragment_shader") in its message.
        culprits = [file_name for stage, file_name in stages.items() if stage in message]
        where = " and ".join(f"shaders/{file_name}" for file_name in (culprits or stages.values()))
        detail = " ".join(line.strip() for line in message.splitlines() if line.strip() and "=" * 5 not in line)
        raise RenderError(f"{where} failed to compile or link ({name} program): {detail}") from None
