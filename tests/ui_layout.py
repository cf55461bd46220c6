"""Room for text in the sidebar, for the label-width checks (headless and in a real window)."""

from __future__ import annotations


def slot_px(slot: str, width: float, scale: float = 1.0) -> float:
    """Pixels of text that fit in a ``slot`` of a sidebar ``width`` px wide.

    Blender's layout: panel margins, a 40/60 split between a property's label and its value,
    icons and text padding. Calibrated on Blender 4.3's sidebar at its default width (246 px):
    "Bridge Up To" (69 px) fitted a label column, "Adapt Window" (79 px) was cut off, "Revert
    to Raw" fitted half a button row, "Toggle Raw / Clean" was cut off.
    """
    inner = width - 24 * scale
    return {
        "split_label": 0.4 * inner - 12 * scale,
        "checkbox": 0.6 * inner - 28 * scale,
        "half_button": inner / 2 - 28 * scale,
        "button": inner - 28 * scale,
        "line": inner - 20 * scale,
    }[slot]
