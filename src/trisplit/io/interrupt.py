"""Ctrl-C and ``kill`` during a run: a checkpoint at the end of the increment, then a clean exit.

While :func:`trisplit.io.runner.run_scene` steps a run (in the main thread),
SIGINT and SIGTERM only ask its :class:`~trisplit.io.checkpoint.Checkpointer`
to stop: at the end of the increment under way it writes a checkpoint
(a consistent state, the same file a scheduled checkpoint is) and raises
:class:`RunInterrupted`, whose message says how to resume; ``trisplit run``
prints it and exits ``128 + signal`` (130, 143). A second signal stops at
once, without a new checkpoint. A signal before the first increment has
nothing to save, and says so.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["RunInterrupted", "SIGNALS", "stop_on_signal"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by ``signum``; ``message`` is the one line to print, ``exit_code`` 128 + signum."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signum, self.message = int(signum), message
        self.exit_code = 128 + int(signum)


@contextmanager
def stop_on_signal(saver) -> Iterator[None]:
    """While the block runs, SIGINT/SIGTERM set ``saver.stop_signal`` (the second one raises at once).

    Outside the main thread (where Python cannot take signals) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if saver.stop_signal is None:
            saver.stop_signal = signum
            print("trisplit: interrupted: writing a checkpoint at the end of this increment "
                  "(interrupt again to stop at once, without one)", file=sys.stderr, flush=True)
            return
        raise RunInterrupted(signum, "trisplit: interrupted again: stopped at once, no new checkpoint "
                                     "written (the last one, if any, is kept)")

    old = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
