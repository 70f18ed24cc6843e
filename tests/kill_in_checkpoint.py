"""``python tests/kill_in_checkpoint.py N WHERE ARGS...``: the CLI, SIGKILLed inside its N-th checkpoint.

``WHERE`` is ``segment`` (half way through appending the first array's new
rows: a segment file longer than the last manifest says) or ``manifest``
(half the new manifest written to its temporary file, before the rename).
A crash, or the OOM killer, part way through a checkpoint: the last
complete checkpoint must be what ``--resume`` continues from. Patches
:mod:`trisplit.io.checkpoint_store` in this process only.
"""

import os
import signal
import sys


def main() -> None:
    from trisplit.cli.main import main as cli
    from trisplit.io import checkpoint_store as cs

    n, where, argv = int(sys.argv[1]), sys.argv[2], sys.argv[3:]
    calls = {"write": 0}
    write, put, atomic = cs.Store.write, cs._put, cs.atomic_write

    def counted(self, *args, **kwargs):
        calls["write"] += 1
        return write(self, *args, **kwargs)

    def half_put(fd, rows, lo, hi):
        if calls["write"] == n and where == "segment" and hi - lo >= 2:
            put(fd, rows, lo, lo + (hi - lo) // 2)
            os.fsync(fd)
            os.kill(os.getpid(), signal.SIGKILL)
        return put(fd, rows, lo, hi)

    def half_manifest(path, data):
        if calls["write"] == n and where == "manifest":
            with open(path.with_name(f".{path.name}.cut.tmp"), "wb") as fh:
                fh.write(data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        return atomic(path, data)

    cs.Store.write, cs._put, cs.atomic_write = counted, half_put, half_manifest
    sys.exit(cli(argv))


if __name__ == "__main__":
    main()
