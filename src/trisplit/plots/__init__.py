"""Figures: the paper's Figs. 1, 5/6 and 7, comparison plots, sweep maps (matplotlib)."""

__all__: list[str] = []
