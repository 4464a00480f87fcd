"""The morph: everything that does not depend on t computed once on one device, then frames."""
from gpumorph.morph.morph import (
    ANGLE_MODES,
    WEIGHT_MODES,
    Morph,
    check,
    component_pieces,
    lagrange_weights,
    make_report,
    parse_anchor,
)

__all__ = ["ANGLE_MODES", "WEIGHT_MODES", "Morph", "check", "component_pieces", "lagrange_weights", "make_report",
           "parse_anchor"]
