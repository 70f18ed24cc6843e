"""Figures: the paper's Figs. 1, 5/6 and 7, comparison plots, sweep maps (matplotlib).

* :mod:`trisplit.plots.paper`: the drawing functions (``figure1``, ``panels``,
  ``fractured_array``, ``dimension_against_a``, ``compression_lines``);
* :mod:`trisplit.plots.common`: axes helpers and the atomic :func:`~trisplit.plots.common.save`;
* :mod:`trisplit.plots.figures`: a run's figures (``read_run``, ``write_run_figures``),
  re-exporting the drawing functions and ``save``;
* :mod:`trisplit.plots.sweep`: the pictures of a sweep's table.
"""

__all__: list[str] = []
