"""gpumorph: as-rigid-as-possible morphs of planar triangle meshes with coherent rotation
angles, on the GPU with NVIDIA Warp, rendered headless with moderngl."""
import os as _os

# Run from a source checkout without installing: the top-level kernels/ and shaders/ folders
# (installed as gpumorph.kernels and gpumorph.shaders) sit beside this package, not inside it.
_root = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if not _os.path.isdir(_os.path.join(__path__[0], "kernels")) and _os.path.isfile(
    _os.path.join(_root, "kernels", "morph_kernels.py")
):
    __path__.append(_root)

__all__ = ["MeshError", "MeshPair", "Morph", "MorphChain", "SolverWarning"]
__version__ = "0.1.0"

# Imported on first use (PEP 562): `import gpumorph` stays light, so that the command line's
# entry point (gpumorph.__main__.entry) is running before Warp and numpy load, and a Ctrl-C
# while they do is its one line, not a traceback.
_HOMES = {"MeshError": "gpumorph.mesh", "MeshPair": "gpumorph.mesh", "Morph": "gpumorph.morph",
          "MorphChain": "gpumorph.morph", "SolverWarning": "gpumorph.errors"}


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'gpumorph' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
