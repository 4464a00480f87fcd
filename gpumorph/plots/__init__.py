"""Pictures of what the tool measures, drawn with numpy and Pillow: the check plot (source and
target, the violating dual loop and inverted triangles), the report plot (smallest area ratio
and largest rotation over t, coherent against naive angles), and the report's data (curves)."""
from gpumorph.plots.canvas import Chart, font, nice_ticks
from gpumorph.plots.check_plot import COLORS, CheckPlot, check_labels, check_plot, drawn_loop, winding
from gpumorph.plots.curves import DEFAULT_SAMPLES, morph_curves, sample_times, summarize
from gpumorph.plots.raster import Panel, draw_segments, fill_dots, fill_triangles
from gpumorph.plots.report_plot import MODE_COLORS, report_plot, report_table

__all__ = ["COLORS", "DEFAULT_SAMPLES", "MODE_COLORS", "Chart", "CheckPlot", "Panel", "check_labels", "check_plot",
           "draw_segments", "drawn_loop", "fill_dots", "fill_triangles", "font", "morph_curves", "nice_ticks",
           "report_plot", "report_table", "sample_times", "summarize", "winding"]
