"""The morph: everything that does not depend on t computed once on one device, then frames.

polar: what depends on the pair alone (polar decompositions, angles, the check report);
guesses: key frames and extrapolated starts of iterative solves; batch: blocks of frames solved
together and their translation; morph: the Morph.
"""
from gpumorph.morph.batch import MASKED_COMPONENTS, FrameBatch, Translation, component_pieces
from gpumorph.morph.guesses import KeyFrames, key_intervals, lagrange_weights
from gpumorph.morph.morph import Morph, parse_anchor
from gpumorph.morph.polar import ANGLE_MODES, MAX_LOOPS, WEIGHT_MODES, Polar, check, make_report

__all__ = ["ANGLE_MODES", "MASKED_COMPONENTS", "MAX_LOOPS", "WEIGHT_MODES", "FrameBatch", "KeyFrames", "Morph",
           "Polar", "Translation", "check", "component_pieces", "key_intervals", "lagrange_weights", "make_report",
           "parse_anchor"]
