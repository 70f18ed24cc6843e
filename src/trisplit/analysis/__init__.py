"""What a run's records mean: size distributions, fractal dimension, compression.

Also the paper's closed forms and statistics over seeds; numpy only. One
module per concept (:mod:`~trisplit.analysis.grading`,
:mod:`~trisplit.analysis.fractal`, :mod:`~trisplit.analysis.compression`,
:mod:`~trisplit.analysis.stats`, :mod:`~trisplit.analysis.theory`);
:mod:`~trisplit.analysis.measures` re-exports the measurements in one namespace.
"""

__all__: list[str] = []
