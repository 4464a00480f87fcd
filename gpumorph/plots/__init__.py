"""Pictures of what the tool measures, drawn with numpy and Pillow: the check plot (source and
target, the violating dual loop and inverted triangles), the report plot (smallest area ratio
and largest rotation over t, coherent against naive angles) and their data (curves)."""
from gpumorph.plots.canvas import Chart, font, nice_ticks
from gpumorph.plots.check_plot import COLORS, CheckPlot, check_labels, check_plot, drawn_loop
from gpumorph.plots.raster import Panel, draw_segments, fill_dots, fill_triangles

__all__ = ["COLORS", "Chart", "CheckPlot", "Panel", "check_labels", "check_plot", "draw_segments", "drawn_loop",
           "fill_dots", "fill_triangles", "font", "nice_ticks"]
