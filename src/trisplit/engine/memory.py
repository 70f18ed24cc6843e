"""How much memory a run may use, and the check made before it grows.

The grain state is the only part of a run that grows without bound, and it
grows in a few large steps (:meth:`trisplit.engine.grains.Grains.reserve`). Before
each step the new arrays' size is projected from the node count and the
bytes per node, and compared with a budget:

* ``[output] max_memory_gb`` of the scene, if set (the whole state must fit);
* else the environment variable ``TRISPLIT_MAX_MEMORY_GB``, if set;
* else ``MemAvailable`` of ``/proc/meminfo`` at the time of the step (the
  new arrays must fit beside the old ones while they are copied).

A step that does not fit raises :class:`~trisplit.errors.CapacityError`
before anything is allocated, so the run stops with a clear message and
keeps every file it has written.

The grain state is not all a run holds: the per-increment records and the
snapshots (:class:`trisplit.engine.records.Recorder`) grow too, a few KB per
increment and a full copy of the live grains per snapshot with geometry.
They are counted in :attr:`Budget.held`, and under a cap every growth, of
the state or of the records, must fit beside what is held. A cap is at most
:data:`MAX_GB` (1e9 GB); larger or non-finite values are refused.
"""

from __future__ import annotations

import os

from trisplit.errors import CapacityError

__all__ = ["ENV_MAX_MEMORY", "MAX_GB", "Budget", "available_bytes", "parse_gb"]

ENV_MAX_MEMORY = "TRISPLIT_MAX_MEMORY_GB"
MAX_GB = 1e9
_GB = 1e9


def parse_gb(raw: str, where: str = ENV_MAX_MEMORY) -> float:
    """A memory cap in GB from text: a finite number in (0, :data:`MAX_GB`].

    Examples
    --------
    >>> parse_gb("0.5")
    0.5
    >>> parse_gb("inf")
    Traceback (most recent call last):
    ...
    trisplit.errors.CapacityError: TRISPLIT_MAX_MEMORY_GB: expected a number of GB > 0 and <= 1e+09, got 'inf'
    """
    try:
        gb = float(raw)
    except ValueError:
        gb = float("nan")
    if not 0 < gb <= MAX_GB:  # NaN fails too
        raise CapacityError(f"{where}: expected a number of GB > 0 and <= {MAX_GB:g}, "
                            f"got {raw[:80]!r}")
    return gb


def available_bytes() -> int | None:
    """``MemAvailable`` from ``/proc/meminfo`` in bytes, or ``None`` if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


class Budget:
    """The memory a grain state may hold.

    Parameters
    ----------
    max_gb : float, optional
        Cap on the state's arrays in GB (1e9 bytes); ``None`` reads
        ``TRISPLIT_MAX_MEMORY_GB`` and then ``MemAvailable``.
    source : str, optional
        Where ``max_gb`` comes from, as messages name it (default the scene
        key; ``resume_run``'s ``max_memory_gb`` says ``--max-memory-gb``).

    Examples
    --------
    >>> b = Budget(0.001)            # 1 MB
    >>> b.fits(500_000), b.fits(2_000_000)
    (True, False)
    """

    def __init__(self, max_gb: float | None = None, source: str = "[output] max_memory_gb"):
        self.source = source
        if max_gb is None and os.environ.get(ENV_MAX_MEMORY):
            max_gb = parse_gb(os.environ[ENV_MAX_MEMORY])
            self.source = ENV_MAX_MEMORY
        elif max_gb is not None:
            where = "output.max_memory_gb" if source.startswith("[output]") else source
            max_gb = parse_gb(repr(max_gb), where)
        self.max_bytes = None if max_gb is None else int(max_gb * _GB)
        self.held = 0  # bytes held besides the grain state (records, snapshots)
        self.peak = 0  # the most any check asked to allow (beside held, under a cap)

    def limit(self) -> tuple[int | None, str]:
        """Bytes the state's arrays may take now, and where that figure comes from."""
        if self.max_bytes is not None:
            return self.max_bytes, f"{self.source} = {self.max_bytes / _GB:g}"
        avail = available_bytes()
        if avail is None:
            return None, "unknown"
        return avail, f"MemAvailable = {avail / _GB:.3g} GB"

    @property
    def more(self) -> str:
        """How to allow more, for a message: the key, or the resume's option if it set the cap."""
        if self.source == "--max-memory-gb":
            return "a larger --max-memory-gb"
        return "[output] max_memory_gb, or --resume DIR --max-memory-gb GB from a checkpoint"

    @property
    def more_on_resume(self) -> str:
        """:attr:`more` for a resume: the scene's key is fixed there (it is in the run id)."""
        return self.more if self.source == "--max-memory-gb" else "--resume DIR --max-memory-gb GB"

    def fits(self, new_bytes: int) -> bool:
        """Whether arrays of ``new_bytes`` may be allocated (beside :attr:`held`, under a cap)."""
        limit, _ = self.limit()
        held = self.held if self.max_bytes is not None else 0
        self.peak = max(self.peak, new_bytes + held)
        return limit is None or new_bytes + held <= limit

    def fits_beside(self, state_bytes: int, new_bytes: int) -> bool:
        """Whether a buffer of ``new_bytes`` may be allocated while a state of ``state_bytes`` is held.

        Under a cap the state, :attr:`held` and the buffer must fit in it;
        without, the buffer must fit in ``MemAvailable`` (the state is there already).

        Examples
        --------
        >>> b = Budget(0.001)
        >>> b.fits_beside(600_000, 300_000), b.fits_beside(600_000, 500_000)
        (True, False)
        """
        return self.fits(state_bytes + new_bytes if self.max_bytes is not None else new_bytes)
