"""The model core: the exact lattice, the specimen, the grain state, contacts,
breakage rules and the loading loop. No files, no plots, no argparse."""

__all__: list[str] = []
