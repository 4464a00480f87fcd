"""Compatible triangulations from two outlines (point lists, JSON, SVG, PNG)."""
