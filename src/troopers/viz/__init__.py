"""Figures of a run (optional extra ``troopers[viz]``: matplotlib)."""

from __future__ import annotations

from .figures import plot_coverage, plot_map, plot_result, save_comparison_figure, save_figures, save_map_preview

__all__ = ["plot_map", "plot_coverage", "plot_result", "save_figures", "save_map_preview", "save_comparison_figure"]
