"""What every subcommand shares: the parser that raises instead of exiting, the
argument error, and the progress bar over stress increments."""

from __future__ import annotations

import argparse

from trisplit.errors import TrisplitError

__all__ = ["ArgumentError", "Parser", "Progress"]


class ArgumentError(TrisplitError):
    """A command-line argument the library never sees (a bad flag or combination)."""


class Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one clean line, not usage + exit."""

    def error(self, message):
        raise ArgumentError(message)


class Progress:
    """A tqdm bar over the stress increments, shown only on a terminal."""

    def __init__(self, total: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="inc", desc="crushing", leave=True,
                            dynamic_ncols=True)

    def on_increment(self, state, row):
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(sigma=f"{row.sigma:.3g}", grains=row.grains, refresh=False)

    def on_end(self, state, reason):
        if self.bar is not None:
            self.bar.close()
