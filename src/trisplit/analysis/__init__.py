"""What a run's records mean: size distributions, fractal dimension, compression,
the paper's closed forms and statistics over seeds. numpy only."""

__all__: list[str] = []
