"""The picture of ``gpumorph report --plot``: over t in [0, 1], the smallest triangle area ratio
and the largest measured rotation of the coherent-angle morph against the naive-angle one (the
seed paper's Figures 2 and 3 as curves), and the text table the command prints."""
from __future__ import annotations

import math

import numpy as np

from gpumorph.plots.canvas import TEXT, Chart, font, new_image, text_width
from gpumorph.plots.curves import summarize

__all__ = ["DEFAULT_SIZE", "MODE_COLORS", "report_plot", "report_table"]

MODE_COLORS = {"coherent": (40, 150, 80), "naive": (215, 60, 45)}
ZERO = (120, 120, 130)
DEFAULT_SIZE = (1400, 560)


def report_table(curves_by_mode: dict) -> list[str]:
    """The lines ``gpumorph report`` prints: for each mode its smallest area ratio, the t and
    triangle where, its frames with a degenerate triangle, and its largest rotation."""
    lines = [f"{'angles':9} {'smallest area ratio':>19} {'at t':>7} {'triangle':>9} "
             f"{'degenerate frames':>18} {'largest rotation':>17}"]
    for mode, curves in curves_by_mode.items():
        s = summarize(curves)
        lines.append(f"{mode:9} {s['smallest_area_ratio']:>19.4g} {s['t']:>7.4g} {s['triangle']:>9d} "
                     f"{str(s['degenerate_frames']) + ' of ' + str(s['frames']):>18} "
                     f"{s['largest_rotation'] / (2 * math.pi):>11.3g} turns")
    return lines


def report_plot(curves_by_mode: dict, size=DEFAULT_SIZE, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8: two charts over t, the smallest area ratio (left; below the dashed
    zero line a triangle has degenerated) and the largest rotation in turns (right), one curve
    per angle mode of ``curves_by_mode`` ({mode: morph_curves(...)})."""
    width, height = (int(v) for v in size)
    image, draw = new_image(width, height)
    top = 34 if title else 8
    if title:
        draw.text((width / 2 - text_width(title, 17) / 2, 8), title, fill=TEXT, font=font(17))
    half = width // 2
    ratios = np.concatenate([c["smallest_area_ratio"] for c in curves_by_mode.values()])
    turns = np.concatenate([c["largest_rotation"] for c in curves_by_mode.values()]) / (2 * math.pi)
    left = Chart(draw, (0, top, half, height), (0, 1), (min(ratios.min(), 0.0), max(ratios.max(), 1.0)),
                 title="smallest triangle area ratio (signed area at t / source area)", xlabel="t",
                 ylabel="area ratio", legend_below=True)
    right = Chart(draw, (half, top, width, height), (0, 1), (0.0, max(turns.max(), 0.5)),
                  title="largest rotation of a triangle (measured)", xlabel="t", ylabel="turns", legend_below=True)
    left.hline(0.0, ZERO)
    entries = []
    for mode, curves in curves_by_mode.items():
        color = MODE_COLORS.get(mode, TEXT)
        left.line(curves["t"], curves["smallest_area_ratio"], color)
        right.line(curves["t"], curves["largest_rotation"] / (2 * math.pi), color)
        s = summarize(curves)
        entries.append((f"{mode} ({s['degenerate_frames']} of {s['frames']} frames degenerate)", color))
    left.legend(entries, "below")
    right.legend([(mode, MODE_COLORS.get(mode, TEXT)) for mode in curves_by_mode], "below")
    return np.asarray(image)
