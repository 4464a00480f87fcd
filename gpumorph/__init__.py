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

from gpumorph.errors import SolverWarning  # noqa: E402
from gpumorph.mesh import MeshError, MeshPair  # noqa: E402
from gpumorph.morph import Morph, MorphChain  # noqa: E402

__all__ = ["MeshError", "MeshPair", "Morph", "MorphChain", "SolverWarning"]
__version__ = "0.1.0"
