"""Scenes and runs: what a run simulates (the scene) and the run itself in memory."""

__all__: list[str] = []
