"""Studies built on runs: the paper's reproduction, rule comparison, Dask sweeps."""

__all__: list[str] = []
