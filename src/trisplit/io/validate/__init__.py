"""Independent checks of the geometry: of a state in memory and of written files."""

__all__: list[str] = []
