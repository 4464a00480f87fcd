"""The morph: everything that does not depend on t computed once on one device, then frames.

polar: what depends on the pair alone (polar decompositions, angles, the check report);
guesses: key frames and extrapolated starts of iterative solves; batch: blocks of frames solved
together and their translation; morph: the Morph; quality: what a morph does to its triangles
on sampled frames, and `check`; sequence: frames of a sequence for export, the vertex cache and
bounds; chain: MorphChain, a morph through several keyframes.
"""
from gpumorph.morph.batch import MASKED_COMPONENTS, FrameBatch, Translation, component_pieces
from gpumorph.morph.guesses import KeyFrames, key_intervals, lagrange_weights
from gpumorph.morph.morph import Morph, parse_anchor
from gpumorph.morph.polar import ANGLE_MODES, MAX_LOOPS, WEIGHT_MODES, Polar, make_report, thinnest_triangle
from gpumorph.morph.chain import MorphChain, key_times, load_keyframes
from gpumorph.morph.quality import MAX_SAMPLED_FRAMES, SAMPLED_FRAMES, check, degenerate_frames, sample_count
from gpumorph.morph.sequence import frame_bounds, frame_cache_bytes, frame_sequence, renders_on_device, vertex_bounds

__all__ = ["ANGLE_MODES", "MASKED_COMPONENTS", "MAX_LOOPS", "MAX_SAMPLED_FRAMES", "SAMPLED_FRAMES", "WEIGHT_MODES",
           "FrameBatch", "KeyFrames", "Morph", "MorphChain", "Polar", "Translation", "check", "component_pieces", "degenerate_frames",
           "frame_bounds", "frame_cache_bytes", "frame_sequence", "key_intervals", "key_times", "lagrange_weights", "load_keyframes", "make_report",
           "parse_anchor", "renders_on_device", "sample_count", "thinnest_triangle", "vertex_bounds"]
