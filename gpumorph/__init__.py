"""gpumorph: as-rigid-as-possible morphs of planar triangle meshes with coherent rotation
angles, on the GPU with NVIDIA Warp, rendered headless with moderngl."""
from gpumorph.mesh import MeshError, MeshPair
from gpumorph.morph import Morph

__all__ = ["MeshError", "MeshPair", "Morph"]
__version__ = "0.1.0"
