"""The per-class sampler: rounds that cost what they split, not what is alive.

``[loading] sampler = "per-class"`` draws the paper's round (section 3,
eq. 13) class by class. Every live grain of one (level, C) class has the
same ``Pf`` at the round's stress and the grains choose independently, so
the number selected in a class of ``n`` grains is ``Binomial(n, Pf)`` and,
given that number, the selected set is a uniform sample without
replacement of the class. Drawing the number and then the sample (a
partial Fisher-Yates shuffle of the class's block) is therefore the same
law as one ``u <= Pf`` test per grain, at a cost of O(classes + selected)
per round instead of O(live grains). The grains are then split in the
order drawn; the geometry and contacts do not depend on that order
(:func:`trisplit.engine.contacts.apply_splits`).

The draws come from the run's generator (numba's ``Generator`` support),
so a seed fixes the run, and the class lists are rebuilt from the grain
columns on resume (:mod:`trisplit.engine.classes`).

Grains whose ``C`` lies beyond the table (``C >= TABLE_COORD``, rare) are
tested one by one with the rule's exact formula.
"""

from __future__ import annotations

import collections

import numba as nb
import numpy as np

from trisplit.engine import split
from trisplit.engine.classes import (
    TABLE_COORD,
    ClassIndex,
    W,
    _cls,
    _heapify,
    _move_raised,
    apply_ops,
)
from trisplit.engine.constants import SAMPLERS
from trisplit.engine.contacts import _ask
from trisplit.engine.draws import _class_counts, _draws, _reached, _swaps
from trisplit.engine.parallel import worker
from trisplit.engine.split import _count

__all__ = ["PerClassFresh", "PerClassQuenched", "SAMPLERS"]


_jit = nb.njit(cache=True, nogil=True)
_NO_LEAVES = np.zeros(0, np.int32)  # selections are node ids (contacts._ask_ahead)


@_jit
def _count_tree(sel, lo, hi, walks, n_nodes, rx, level, cnt, level_counts, level_splits, w, ops,
                sizes):
    """The ordered pass of splits ``sel[lo:hi]``; writes the class moves they make to ``ops``.

    ``walks`` are the chunk's walks (:func:`trisplit.engine.split.grow`).

    Per split: the grain leaves its class, its two children join theirs,
    and the raised body (if its class changes) moves from ``C`` to ``C + 1``
    (rows as :func:`trisplit.engine.classes.apply_ops` reads them).
    ``sizes`` (the class sizes once every move written is made) follows.
    Returns ``(n_nodes, number of moves)``.
    """
    n = 0
    for i in range(lo, hi):
        _ask(i, lo, hi, sel, _NO_LEAVES, walks, rx, cnt)
        g = sel[i]
        c = _cls(g, level, cnt, w)
        ops[n, 0] = -1 - c
        ops[n, 1] = g
        sizes[c] -= 1
        h = _count(g, n_nodes, walks[i - lo], level, cnt, level_counts, level_splits)
        for child in (n_nodes, n_nodes + 1):
            n += 1
            c = _cls(child, level, cnt, w)
            ops[n, 0] = c
            ops[n, 1] = child
            sizes[c] += 1
        n += 1
        n_nodes += 2
        if h >= 0:
            n = _move_raised(h, level, cnt, w, ops, sizes, n)
    return n_nodes, n


# at most 5 class moves per split (_count_tree)
_MOVES = 5
# chunks whose class moves may wait for the worker (each holds a buffer of
# 1.3 MB): the worker runs only on a core the splits leave idle
# (engine/parallel.py), so the moves fall behind during the walks and catch
# up during the ordered passes and the draws
_LAG = 2




def _from_tree(state):
    """Read the stopped state's live grains from its tree, not the class lists.

    After a failed class move (a full pool the budget cannot grow) the lists
    may lack moves.
    """
    state.detach_leaves(lambda: np.flatnonzero(
        state.child[: state.n_nodes] == -1).astype(np.int32))


def _chunks2(state, sel, increment, sizes, buffer):
    """Split the 2D grains ``sel`` chunk by chunk; yields each chunk's ``(ops, n_ops)``.

    A chunk grown and walked on both cores, then counted in order on this
    thread; its class moves are made on the worker, in order, while the
    next chunks are split and the next round draws (the moves touch only
    the class lists and ``slot``; the splits never read them). Chunks of
    2^15 measured fastest for this (docs/speed.md: smaller chunks' moves
    write the records the splitting core has just written).
    """
    parts, walks_out = split.chunks(sel.size)
    for lo, hi in parts:
        ops = buffer(_MOVES * (hi - lo))
        first = state.n_nodes
        try:
            walks = split.grow(state, sel, _NO_LEAVES, lo, hi, increment, walks_out)
            state.n_nodes, n_ops = _count_tree(
                sel, lo, hi, walks, state.n_nodes, state.rx, state.level, state.cnt,
                state.level_counts, state.level_splits, W, ops, sizes)
            state.n_leaves += hi - lo
        finally:
            if state.n_nodes == first:  # stopped between the passes: not made
                split.ungrow(state, sel, _NO_LEAVES, lo, hi)
        yield ops, n_ops


class PerClassFresh:
    """The paper's scheme drawn per (level, C) class (module docstring).

    Selections are node ids (not positions in the live-grain list).
    """

    _heap = False
    _nokey = np.zeros(1)

    def __init__(self, state, rule, rng):
        self.rule, self.rng = rule, rng
        self.index = ClassIndex(state)
        self._m = np.zeros(self.index.n_classes, np.int64)
        self._after_moves(state)

    def _after_moves(self, state):
        """Reading the class lists waits for the moves still being made (:meth:`split`)."""
        self._state = state
        # the class moves handed to the worker and not yet waited for, in
        # order: (future, buffer); the sizes the classes have once they are made
        self._moving = collections.deque()
        self._sizes = self.index.size.copy()
        self._buffers: list = []
        self._stop = False  # a move failed (or the run stopped): skip the rest
        state.detach_leaves(self._live)

    def _live(self):
        """The live grains, class by class (:meth:`ClassIndex.leaves`), once the moves are made."""
        self._wait(self._state)
        return self.index.leaves()

    def _wait(self, state, keep: int = 0):
        """Wait until at most ``keep`` chunks of class moves are still to be made."""
        try:
            while len(self._moving) > keep:
                future, buffer = self._moving[0]
                future.result()
                self._moving.popleft()
                self._buffers.append(buffer)
        except BaseException:
            self._abandon(state)
            raise

    def _abandon(self, state):
        """Stop making class moves (the run stops): the live grains come from the tree."""
        self._stop = True
        for future, _ in self._moving:
            try:
                future.result()  # let the one being made finish (the rest return at once)
            except BaseException:
                pass
        self._moving.clear()
        _from_tree(state)

    def at_stress(self, sigma, n_levels):
        """The ``Pf[level, C]`` table of the stress ``sigma`` (eq. 13)."""
        self.sigma = sigma
        self.table = np.ascontiguousarray(self.rule.table(sigma, n_levels, TABLE_COORD),
                                          dtype=np.float64)

    def select(self, state):
        """Node ids selected this round: class counts, then uniform samples, then the tail.

        The counts and the draws need the classes' sizes only: while the last
        class moves of the round before are still being made, they use the
        sizes those moves will leave; the swaps wait for the moves.
        """
        ix = self.index
        total = _class_counts(self.rng, self.table, W, self._sizes, self._m)
        rows = np.empty((total, 3), np.int32)
        _draws(self.rng, self._m, self._sizes, rows)
        self._wait(state)
        sel = np.empty(total, np.int32)
        _swaps(rows, ix.pool, ix.start, ix.slot, sel)
        drawn = np.flatnonzero(self._m)
        deepest = int(drawn[-1]) // W if drawn.size else -1
        tail = self._tail(state)
        if tail.size:
            sel = np.concatenate([sel, tail])
            deepest = max(deepest, int(state.level[tail].max()))
        self._deepest = (sel, deepest)
        return sel

    def _tail(self, state):
        """Grains with ``C >= TABLE_COORD``: the rule's exact ``Pf`` per grain."""
        ids = self._tail_members()
        if not ids.size:
            return ids
        p = self.rule.probability(state.level[ids], state.cnt[ids].sum(axis=1), self.sigma)
        return ids[self.rng.random(ids.size) <= p]

    def _tail_members(self):
        """The tail classes' grains, level by level (a copy)."""
        ix = self.index
        levels = np.flatnonzero(ix.size[W - 1 : self.table.shape[0] * W : W])
        if not levels.size:
            return np.empty(0, np.int32)
        return np.concatenate([ix.members(k * W + W - 1) for k in levels]).astype(np.int32)

    def truncate(self, sel, keep):
        """A uniform sample of ``keep`` of the selected grains (the ``max_grains`` cap)."""
        return sel[np.sort(self.rng.choice(sel.size, keep, replace=False))]

    _deepest = (None, -1)

    def deepest(self, state, sel):
        """Deepest level among the selected (the depth-limit check).

        For a selection as :meth:`select` made it, the deepest class drawn
        from says (no grain is read); else (a truncated one) the grains.
        """
        made, deepest = self._deepest
        if sel is made:
            return deepest
        return int(state.level[sel].max())

    def split(self, state, sel, increment):
        """Split the selected grains, keeping the class lists.

        The chunks and their class moves are the geometry's: 2D's
        (:func:`_chunks2`) or the state's own (``class_chunks``, 3D).
        """
        if not sel.size:
            return
        own = getattr(state, "class_chunks", None)
        sel = state.split_order(sel) if own else split.space_order(state, sel)
        state.reserve(sel.size)
        self._before_split(state, sel.size)
        chunks = own or (lambda *args: _chunks2(state, *args))
        try:
            for ops, n_ops in chunks(sel, increment, self._sizes,
                                     lambda rows: self._buffer(state, rows)):
                self._moving.append((worker().submit(self._move, state, ops, n_ops), ops))
        except BaseException:
            self._abandon(state)
            raise
        state.leaves_changed()

    def _buffer(self, state, rows):
        """A buffer of ``rows`` class moves, once at most ``_LAG`` chunks wait for the worker."""
        self._wait(state, _LAG)
        while self._buffers:
            ops = self._buffers.pop()
            if ops.shape[0] >= rows:
                return ops
        return np.empty((rows, 2), np.int32)  # (small rounds keep small buffers)

    def _move(self, state, ops, n_ops):
        """Make the class moves ``ops[:n_ops]``, growing the pool when it is full."""
        ix, i = self.index, 0
        try:
            while not self._stop:
                i = apply_ops(ops, i, n_ops, self._heap, self._key(state), *ix.arrays())
                if i >= n_ops:
                    return
                ix.make_room()
        except BaseException:
            self._stop = True  # the moves after these must not be made on broken lists
            raise

    def _key(self, state):
        return self._nokey

    def _before_split(self, state, n_splits):
        pass

    def born(self, state, first_node):
        """Nothing to draw at birth in the paper's scheme."""
        pass

    def done(self, n_split, n_start, stop_fraction):
        """The 2 % rule of section 3."""
        return n_split == 0 or n_split < stop_fraction * n_start


class PerClassQuenched(PerClassFresh):
    """The quenched scheme per class: each class a min-heap on the grains' strengths.

    A grain breaks when ``ln x(level, C, sigma) >= ln t`` (:mod:`trisplit.engine.selection`);
    within a class ``ln x`` is one number, so the grains that break are the
    top of the class's heap, found without visiting the others. Strengths
    are drawn at birth as in the per-grain scheme (one ``u`` per new node,
    in node order), before the split that makes the node, so the new grain
    enters its heap with its strength.
    """

    _heap = True

    def __init__(self, state, rule, rng):
        self.rule, self.rng = rule, rng
        if "ln_strength" not in state.extra:
            state.add_column("ln_strength", np.float64)
            self._draw(state, 0, state.n_nodes)
        self.index = ClassIndex(state)
        ix = self.index
        _heapify(state.extra["ln_strength"], ix.pool, ix.start, ix.size, ix.slot)
        self._after_moves(state)

    def _draw(self, state, first, last):
        if last > first:
            u = self.rng.random(last - first)
            with np.errstate(divide="ignore"):
                state.extra["ln_strength"][first:last] = np.log(-np.log(u))

    def _key(self, state):
        return state.extra["ln_strength"]

    def _before_split(self, state, n_splits):
        self._draw(state, state.n_nodes, state.n_nodes + 2 * n_splits)

    def at_stress(self, sigma, n_levels):
        """The ``ln x[level, C]`` table of the stress ``sigma``."""
        self.sigma = sigma
        self.table = np.ascontiguousarray(self.rule.log_table(sigma, n_levels, TABLE_COORD),
                                          dtype=np.float64)

    def select(self, state):
        """Node ids whose strength the load reaches: heap tops, then the tail."""
        self._wait(state)
        ix, key = self.index, state.extra["ln_strength"]
        n = _reached(self.table, W, key, ix.pool, ix.start, ix.size, self._nokey_i, False)
        sel = np.empty(n, np.int32)
        _reached(self.table, W, key, ix.pool, ix.start, ix.size, sel, True)
        ids = self._tail_members()
        if not ids.size:
            return sel
        lnx = self.rule.log_load(state.level[ids], state.cnt[ids].sum(axis=1), self.sigma)
        return np.concatenate([sel, ids[key[ids] <= lnx]])

    _nokey_i = np.zeros(1, np.int32)

    def done(self, n_split, n_start, stop_fraction):
        """Rounds until no grain breaks."""
        return n_split == 0
