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
"""

from __future__ import annotations

import os

from trisplit.errors import CapacityError

__all__ = ["ENV_MAX_MEMORY", "Budget", "available_bytes"]

ENV_MAX_MEMORY = "TRISPLIT_MAX_MEMORY_GB"
_GB = 1e9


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

    Examples
    --------
    >>> b = Budget(0.001)            # 1 MB
    >>> b.fits(500_000), b.fits(2_000_000)
    (True, False)
    """

    def __init__(self, max_gb: float | None = None):
        self.source = "[output] max_memory_gb"
        if max_gb is None and os.environ.get(ENV_MAX_MEMORY):
            raw = os.environ[ENV_MAX_MEMORY]
            try:
                max_gb = float(raw)
            except ValueError:
                raise CapacityError(f"{ENV_MAX_MEMORY}: expected a number of GB > 0, "
                                    f"got {raw!r}") from None
            if not max_gb > 0:
                raise CapacityError(f"{ENV_MAX_MEMORY}: expected a number of GB > 0, got {raw!r}")
            self.source = ENV_MAX_MEMORY
        self.max_bytes = None if max_gb is None else int(max_gb * _GB)

    def limit(self) -> tuple[int | None, str]:
        """Bytes the state's arrays may take now, and where that figure comes from."""
        if self.max_bytes is not None:
            return self.max_bytes, f"{self.source} = {self.max_bytes / _GB:g}"
        avail = available_bytes()
        if avail is None:
            return None, "unknown"
        return avail, f"MemAvailable = {avail / _GB:.3g} GB"

    def fits(self, new_bytes: int) -> bool:
        """Whether arrays of ``new_bytes`` may be allocated."""
        limit, _ = self.limit()
        return limit is None or new_bytes <= limit
