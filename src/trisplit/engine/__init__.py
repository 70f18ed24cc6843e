"""The model core: lattice, specimen, grain state, contacts, rules and the loading loop.

No files, no plots, no argparse.
"""

__all__: list[str] = []
