"""``python tests/kill_after.py N ARGS...``: the trisplit CLI, SIGKILLed after its N-th checkpoint.

A crash, or the OOM killer, for the resume tests: no clean-up runs, the files
are left as a killed run leaves them. The shipped CLI has no such hook; this
patches :class:`trisplit.io.checkpoint.Checkpointer` in this process only.
"""

import os
import signal
import sys


def main() -> None:
    from trisplit.cli.main import main as cli
    from trisplit.io.checkpoint import Checkpointer

    n, argv = int(sys.argv[1]), sys.argv[2:]
    saved = Checkpointer.on_increment

    def on_increment(self, state, row):
        before = self.written
        saved(self, state, row)
        if self.written > before and self.written == n:
            os.kill(os.getpid(), signal.SIGKILL)

    Checkpointer.on_increment = on_increment
    sys.exit(cli(argv))


if __name__ == "__main__":
    main()
