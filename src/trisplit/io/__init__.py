"""Files: atomic writes, the run directory, checkpoints, exports and validation."""

__all__: list[str] = []
