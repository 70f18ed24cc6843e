"""Class membership of the live grains: one list per (level, C) class.

Under eq. (13) every live grain of one level ``k`` and coordination number
``C`` has the same ``Pf`` at a given stress, so a round of the paper's
scheme needs only the classes, not the grains: the number selected in a
class of ``n`` grains is ``Binomial(n, Pf)`` and which ones is a uniform
sample of the class (:mod:`trisplit.engine.sampler`). This module keeps the
classes as the run goes, at a cost per split, not per live grain:

* a split removes its grain from its class and adds the two children to
  theirs (level ``k + 1``);
* the one body whose side spans the split point gains a contact
  (:mod:`trisplit.engine.contacts`): it moves from class ``C`` to ``C + 1``.

Storage: one ``int32`` pool holds every class's members in its own block
(``start``, ``size``, ``cap`` per class; a full block moves to the pool's
end with room to grow, and the pool is compacted in place when it runs
out); a per-node ``slot`` gives each live grain's place in its block, so
removal is a swap with the block's last member. Classes are numbered
``level * W + min(C, W - 1)`` with ``W = TABLE_COORD + 1``: the last
column holds the rare grains with ``C >= TABLE_COORD`` (the *tail*, whose
``Pf`` is evaluated per grain).

The blocks, read in class order, are the live-grain list
(:meth:`ClassIndex.leaves`); a state rebuilt from that list (a checkpoint)
regroups it stably into the same blocks in the same order, so a resumed run
draws the same grains: nothing beyond the grain columns is saved.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine.prefetch import prefetch
from trisplit.errors import CapacityError

__all__ = ["ClassIndex", "TABLE_COORD"]

# Coordination numbers below this are looked up in a table; larger ones
# (rare) are evaluated exactly per grain.
TABLE_COORD = 64
W = TABLE_COORD + 1

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _cls(g, level, cnt, w):
    c = cnt[g, 0] + cnt[g, 1] + cnt[g, 2]
    if c > w - 1:
        c = w - 1
    return level[g] * w + c


@_jit
def _move_raised(h, level, cnt, w, ops, sizes, n):
    """Write the class move of ``h``, a neighbour whose C a split raised by one; the new ``n``.

    Its old class is the one of ``C - 1``; a move (out of the old class, into
    the new) is written only if the two differ (a C past the last class stays).
    """
    cn = _cls(h, level, cnt, w)
    cc = cnt[h, 0] + cnt[h, 1] + cnt[h, 2] - 1
    co = level[h] * w + (cc if cc < w - 1 else w - 1)
    if co != cn:
        ops[n, 0] = -1 - co
        ops[n, 1] = h
        ops[n + 1, 0] = cn
        ops[n + 1, 1] = h
        sizes[co] -= 1
        sizes[cn] += 1
        n += 2
    return n


@_jit
def _build(leaves, n, level, cnt, w, pool, start, size, cap, slot):
    k = start.shape[0]
    size[:] = 0
    for i in range(n):
        size[_cls(leaves[i], level, cnt, w)] += 1
    off = 0
    for c in range(k):
        start[c] = off
        cap[c] = size[c] + size[c] // 4 + 8
        off += cap[c]
        size[c] = 0
    for i in range(n):
        g = leaves[i]
        c = _cls(g, level, cnt, w)
        pool[start[c] + size[c]] = g
        slot[g] = size[c]
        size[c] += 1
    return off


@_jit
def _sift(c, i, key, pool, start, size, slot, up=True):
    """Restore the min-heap order of block ``c`` on ``key`` around block index ``i``.

    Up, then down; ``up=False`` (bottom-up heapify, parents not yet ordered): down only.
    """
    b = start[c]
    s = size[c]
    g = pool[b + i]
    kg = key[g]
    while up and i > 0:
        j = (i - 1) >> 1
        h = pool[b + j]
        if key[h] <= kg:
            break
        pool[b + i] = h
        slot[h] = i
        i = j
    while True:  # down
        j = 2 * i + 1
        if j >= s:
            break
        if j + 1 < s and key[pool[b + j + 1]] < key[pool[b + j]]:
            j += 1
        h = pool[b + j]
        if key[h] >= kg:
            break
        pool[b + i] = h
        slot[h] = i
        i = j
    pool[b + i] = g
    slot[g] = i


@_jit
def _heapify(key, pool, start, size, slot):
    for c in range(start.shape[0]):
        for i in range(size[c] // 2 - 1, -1, -1):
            _sift(c, i, key, pool, start, size, slot, False)


@_jit
def _add(c, g, pool, start, size, cap, slot, meta):
    """Append ``g`` to class ``c``; False (nothing changed) if the pool is full."""
    s = size[c]
    if s == cap[c]:
        new = cap[c] + cap[c] // 2 + 16
        end = meta[0]
        if end + new > pool.shape[0]:
            meta[2] = new
            return False
        b = start[c]
        for j in range(s):
            pool[end + j] = pool[b + j]
        start[c] = end
        cap[c] = new
        meta[0] = end + new
    pool[start[c] + s] = g
    slot[g] = s
    size[c] = s + 1
    return True


@_jit
def _remove(c, g, pool, start, size, slot):
    i = slot[g]
    b = start[c]
    s = size[c] - 1
    last = pool[b + s]
    pool[b + i] = last
    slot[last] = i
    size[c] = s


@_jit
def _drop(c, g, heap, key, pool, start, size, slot):
    """Remove ``g`` from class ``c`` (and restore the heap there)."""
    i = slot[g]
    _remove(c, g, pool, start, size, slot)
    if heap and i < size[c]:
        _sift(c, i, key, pool, start, size, slot)


@_jit
def apply_ops(ops, i, n, heap, key, pool, start, size, cap, slot, meta):
    """Carry out the class moves ``ops[i:n]`` in order; where it stopped.

    A row ``(c, g)`` adds grain ``g`` to class ``c``, ``(-1 - c, g)``
    removes it. Returns ``n`` when done, else the add that waits for room
    (:meth:`ClassIndex.make_room`). The moves of a whole chunk of splits
    are known before the first is made, so the grains' places and the
    members that fill them are asked for well ahead.
    """
    while i < n:
        if i + 16 < n:
            prefetch(slot, ops[i + 16, 1])
        if i + 8 < n and ops[i + 8, 0] < 0:
            c = -1 - ops[i + 8, 0]
            prefetch(pool, start[c] + slot[ops[i + 8, 1]])
            if size[c] > 0:
                prefetch(slot, pool[start[c] + size[c] - 1])
        c = ops[i, 0]
        g = ops[i, 1]
        if c >= 0:
            if not _add(c, g, pool, start, size, cap, slot, meta):
                return i
            if heap:
                _sift(c, size[c] - 1, key, pool, start, size, slot)
        else:
            _drop(-1 - c, g, heap, key, pool, start, size, slot)
        i += 1
    return n


@_jit
def _compact(order, pool, start, size, cap, meta):
    """Close the gaps between blocks, in place (blocks visited by start)."""
    off = 0
    for c in order:
        b = start[c]
        s = size[c]
        new = min(cap[c], s + s // 4 + 8)
        for j in range(s):
            pool[off + j] = pool[b + j]
        start[c] = off
        cap[c] = new
        off += new
    meta[0] = off


@_jit
def _gather(pool, start, size, out):
    n = 0
    for c in range(start.shape[0]):
        b = start[c]
        for j in range(size[c]):
            out[n] = pool[b + j]
            n += 1
    return n


class ClassIndex:
    """The (level, C) classes of ``state``'s live grains, kept as it splits.

    Parameters
    ----------
    state : Grains
        Its live-grain list (in order) seeds the classes; the index then
        detaches it (:meth:`Grains.detach_leaves`) and rebuilds it on demand.
    """

    def __init__(self, state):
        self.state = state
        n_levels = state.level_counts.size
        self.n_classes = n_levels * W
        leaves = np.ascontiguousarray(state.leaf_ids(), dtype=np.int32)
        n = leaves.size
        self.start = np.zeros(self.n_classes, np.int64)
        self.size = np.zeros(self.n_classes, np.int64)
        self.cap = np.zeros(self.n_classes, np.int64)
        self.meta = np.zeros(3, np.int64)  # pool end, -, room a failed add wanted
        hint = state.node_capacity // 2
        need = n + n // 4 + 8 * self.n_classes
        self.pool = np.empty(0, np.int32)
        self._resize(max(need, int(1.3 * hint)), keep=0)
        self.meta[0] = _build(leaves, n, state.level, state.cnt, W, self.pool, self.start,
                              self.size, self.cap, self.slot)
        state.detach_leaves(self.leaves)

    def _resize(self, n: int, keep: int) -> None:
        state = self.state
        extra = (n - self.pool.size) * 4
        if extra > 0 and not state.budget.fits(state.nbytes + extra):
            limit, why = state.budget.limit()
            raise CapacityError(
                f"memory: expected the grain state to fit in {limit / 1e9:.3g} GB ({why}), "
                f"got {(state.nbytes + extra) / 1e9:.3g} GB with the class lists of "
                f"{state.n_leaves} grains; stop earlier ([loading] max_grains or sigma_max) "
                f"or allow more ({state.budget.more})")
        grown = np.empty(n, np.int32)
        grown[:keep] = self.pool[:keep]
        self.pool = grown
        state.side_bytes = self.pool.nbytes

    def make_room(self) -> None:
        """After a failed add: compact the pool, and grow it if still short."""
        want = int(self.meta[2])
        order = np.argsort(self.start, kind="stable")
        _compact(order, self.pool, self.start, self.size, self.cap, self.meta)
        end = int(self.meta[0])
        floor = want + self.state.n_leaves // 4 + 1024
        if self.pool.size - end < floor:
            self._resize(max(end + floor, int(self.pool.size * 1.25)), keep=end)

    def leaves(self) -> np.ndarray:
        """The live grains, class by class, each class in its block's order."""
        out = np.empty(self.state.n_leaves, np.int32)
        n = _gather(self.pool, self.start, self.size, out)
        if n != out.size:
            raise AssertionError(f"class lists hold {n} grains, the state {out.size}")
        return out

    def members(self, c: int) -> np.ndarray:
        """The grains of class ``c`` (a view: valid until the next split)."""
        b = int(self.start[c])
        return self.pool[b : b + int(self.size[c])]

    @property
    def slot(self) -> np.ndarray:
        """Each live grain's place in its class block (the state's ``slot`` field)."""
        return self.state.slot

    def arrays(self) -> tuple:
        """The arrays the compiled kernels take, in their order."""
        return self.pool, self.start, self.size, self.cap, self.slot, self.meta
