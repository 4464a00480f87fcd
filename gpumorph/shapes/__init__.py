"""Compatible triangulations from two outlines: point lists, JSON, SVG paths, PNG silhouettes.

    from gpumorph.shapes import compatible_pair
    pair = compatible_pair("a.svg", "b.svg", triangles=20000, match="0:0,40:52")

See docs/shapes.md for the method and its guarantees.
"""
from gpumorph.shapes.build import compatible_pair, load_outline, summary
from gpumorph.shapes.correspond import Correspondence, correspond
from gpumorph.shapes.landmarks import parse_landmarks
from gpumorph.shapes.outline import Outline, make_outline
from gpumorph.shapes.readers import SUFFIXES, read_outline
from gpumorph.shapes.store import load_provenance, save_pair

__all__ = ["SUFFIXES", "Correspondence", "Outline", "compatible_pair", "correspond", "load_outline", "load_provenance",
           "make_outline", "parse_landmarks", "read_outline", "save_pair", "summary"]
