"""Rebuild a 3D state from its split history and its live grains' contact lists (a checkpoint).

A 3D checkpoint keeps (:mod:`trisplit.io.checkpoint_state`):

* the split history, ``parents`` and ``births`` (one each per split, in
  order; it only grows), from which the tree follows: node pairs
  ``n0 + 2i, n0 + 2i + 1`` are the children of split ``i``, their vertices
  the bisection of the parent's (:func:`trisplit.engine3d.lattice3.bisect`);
* the live grains in the state's order (``leaves``);
* each live grain's contact list, in list order: ``degree`` (grain
  neighbours per live grain, in ``leaves`` order) and ``contacts`` (the
  lists one after the other).

:func:`rebuild` makes the tree in one pass of bisections (no face test), then
the contact lists from the saved ones (each entry's twin found in its
neighbour's list), the face planes and wall counts of the live grains, and the
per-level counts. Every list holds the same neighbours in the same order as
the state that was saved, so a run continued from it makes the same splits
with the same lists: its files are the same bytes. (Only the entries' places
in the pool differ, which nothing reads; a split node's ``cnt`` and planes are
not kept: nothing reads them either.)

Nothing is trusted: the history must be one a run can make (each parent an
existing live node above the depth limit, increments in order), ``leaves``
the live grains of the tree, every contact symmetric, between two distinct
live grains, listed once, and a real face contact (the exact test of
:mod:`trisplit.engine3d.contacts3`, on both cores). A check that fails raises
:class:`RebuildError` naming it.

Examples
--------
>>> import numpy as np
>>> from trisplit.engine3d.grains3 import Grains3
>>> from trisplit.engine3d.specimen3 import Specimen3
>>> from trisplit.engine3d.contacts3 import contact_pairs
>>> from trisplit.engine3d.split3 import split_batch
>>> g = Grains3(Specimen3(1, 1, 1))
>>> split_batch(g, np.array([0, 3]), 1); split_batch(g, np.array([6]), 2)
>>> h = rebuild(Grains3(Specimen3(1, 1, 1)), *saved(g))
>>> bool((h.V[:h.n_nodes] == g.V[:g.n_nodes]).all()), np.array_equal(contact_pairs(h), contact_pairs(g))
(True, True)
"""

from __future__ import annotations

import numba as nb
import numpy as np

from trisplit.engine3d.contacts3 import _set_planes, _touch, _walls
from trisplit.engine3d.split3 import bisect_vertices
from trisplit.errors import CapacityError

__all__ = ["saved", "lists", "n_entries", "rebuild", "RebuildError"]

_jit = nb.njit(cache=True, nogil=True)


class RebuildError(ValueError):
    """Saved arrays that no run could have made (which check failed)."""


@_jit
def _lists(ids, head, nxt, oth, degree, out):
    n = 0
    for i in range(ids.shape[0]):
        e = head[ids[i]]
        d = 0
        while e >= 0:
            out[n] = oth[e]
            n += 1
            d += 1
            e = nxt[e]
        degree[i] = d
    return n


@_jit
def _n_entries(child, cnt, n_nodes):
    n = 0
    for g in range(n_nodes):
        if child[g] == -1:
            n += cnt[g, 0]
    return n


def n_entries(state) -> int:
    """Entries in the live grains' contact lists (nothing allocated): the size of ``contacts``."""
    return int(_n_entries(state.child, state.cnt, state.n_nodes))


def lists(state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(leaves, degree, contacts)`` of :func:`saved`, ``leaves`` a view: 4 bytes a grain and an entry."""
    ids = state.leaf_ids()
    degree = np.empty(ids.size, np.int32)
    contacts = np.empty(n_entries(state), np.int32)
    n = _lists(ids, state.head, state.nxt, state.oth, degree, contacts)
    return ids, degree, contacts[:n]


def saved(state) -> tuple[np.ndarray, ...]:
    """``(parents, births, leaves, degree, contacts)``: what :func:`rebuild` needs (int32)."""
    first = np.arange(state.specimen.n_grains, state.n_nodes, 2)
    ids, degree, contacts = lists(state)
    return state.parent[first].copy(), state.birth[first].copy(), ids.copy(), degree, contacts


@_jit
def _tree(parents, births, n_nodes, max_level, V, level, child, parent, birth, pos_of, leaves):
    """The splits' children, in order; ``(splits made, n_leaves, status)``.

    ``status`` 1: done; -1 parent not a node, -2 parent not live, -3 parent
    at the depth limit, -4 increments going backwards. Also the live grains
    in the per-grain sampler's order (``leaves``).
    """
    n_leaves = n_nodes
    for i in range(parents.shape[0]):
        g = parents[i]
        if g < 0 or g >= n_nodes:
            return i, n_leaves, -1
        if child[g] != -1:
            return i, n_leaves, -2
        if level[g] >= max_level:
            return i, n_leaves, -3
        if births[i] < 0 or (i > 0 and births[i] < births[i - 1]):
            return i, n_leaves, -4
        a = n_nodes
        b = a + 1
        n_nodes += 2
        lev = level[g]
        bisect_vertices(V, g, a, lev)
        for x in (a, b):
            level[x] = lev + 1
            child[x] = -1
            parent[x] = g
            birth[x] = births[i]
        child[g] = a
        p = pos_of[g]
        leaves[p] = a
        pos_of[a] = p
        leaves[n_leaves] = b
        pos_of[b] = n_leaves
        n_leaves += 1
    return parents.shape[0], n_leaves, 1


@_jit
def _lists_in(ids, degree, contacts, head, nxt, oth, cnt, V, pcode, box, periodic, span):
    """The live grains' lists from the saved ones, in place; ``span[g]`` = where ``g``'s starts, ends."""
    e = 0
    for i in range(ids.shape[0]):
        g = ids[i]
        d = degree[i]
        span[g, 0] = e
        span[g, 1] = e + d
        head[g] = e if d > 0 else -1
        for j in range(d):
            oth[e] = contacts[e]
            nxt[e] = e + 1 if j + 1 < d else -1
            e += 1
        cnt[g, 0] = d
        cnt[g, 1] = _walls(V, pcode, g, box, periodic)
        cnt[g, 2] = 0


@nb.njit(cache=True, nogil=True, parallel=True)
def _twins(ids, n_nodes, span, oth, twin, V, pcode, box, periodic):
    """Each entry's twin, on all cores; the number of entries failing a check (per check).

    ``bad[0]``: a neighbour that is not another live grain; ``bad[1]``: a contact
    listed by one grain only; ``bad[2]``: a neighbour listed twice; ``bad[3]``: two
    grains that share no face (each pair tested once, exactly).
    """
    bad = np.zeros((ids.shape[0], 4), np.int64)
    for i in nb.prange(ids.shape[0]):
        P = np.empty((3, 2), np.int64)
        Q = np.empty((3, 2), np.int64)
        g = ids[i]
        lo = span[g, 0]
        hi = span[g, 1]
        for e in range(lo, hi):
            h = oth[e]
            if h < 0 or h >= n_nodes or h == g or span[h, 0] < 0:
                bad[i, 0] += 1
                continue
            for x in range(lo, e):
                if oth[x] == h:
                    bad[i, 2] += 1
            f = span[h, 0]
            stop = span[h, 1]
            while f < stop and oth[f] != g:
                f += 1
            if f == stop:
                bad[i, 1] += 1
                continue
            twin[e] = f
            if h > g and not _touch(V, pcode, g, h, P, Q, box, periodic):
                bad[i, 3] += 1
    return bad.sum(axis=0)


@nb.njit(cache=True, nogil=True, parallel=True)
def _planes(ids, V, pcode):
    for i in nb.prange(ids.shape[0]):
        _set_planes(V, ids[i], pcode)


_WHY = {-1: "its parent is not a node made before it", -2: "its parent had already split",
        -3: "its parent is at the lattice's depth limit",
        -4: "its increment is < 0 or before the previous split's"}
_WHY_LISTS = ("a contact with a node that is not another live grain",
              "a contact listed by one grain only", "a neighbour listed twice",
              "contacts between grains that share no face")


def _ask(state, nbytes: int, what: str) -> None:
    """Ask the memory guard for the rebuild's scratch array (``what``, ``nbytes``) beside the state."""
    budget = state.budget
    if not budget.fits_beside(state.nbytes, nbytes):
        limit, why = budget.limit()
        raise CapacityError(
            f"memory: expected the 3D rebuild's {what} ({nbytes / 1e6:.3g} MB), beside the "
            f"grain state ({state.nbytes / 1e9:.3g} GB), to fit in {limit / 1e9:.3g} GB "
            f"({why}); allow more ({budget.more_on_resume})")


def rebuild(state, parents, births, leaves=None, degree=None, contacts=None):
    """The state :func:`saved` saved, made on the fresh ``state``; ``state``.

    With ``leaves`` alone missing, the live grains are in the per-grain
    sampler's order. ``degree`` and ``contacts`` must be given together
    (without them, see :func:`trisplit.engine3d.replay3.replay`).

    Raises
    ------
    RebuildError
        The arrays are not those of a state a run makes (which check failed).
    CapacityError
        The state or the scratch arrays (4 bytes a node, then 8) do not fit the memory guard.
    """
    sp = state.specimen
    n = np.size(parents)
    state.reserve(n, 0)
    wide = sum(8 * n for a in (parents, births) if np.asarray(a).dtype != np.int64)
    _ask(state, 4 * (state.n_nodes + 2 * n) + wide, "place of each live grain")
    parents = np.ascontiguousarray(parents, np.int64)
    births = np.ascontiguousarray(births, np.int64)
    pos_of = np.empty(state.n_nodes + 2 * n, np.int32)
    pos_of[: state.n_nodes] = np.arange(state.n_nodes)
    done, n_leaves, status = _tree(parents, births, state.n_nodes, sp.max_level, state.V,
                                   state.level, state.child, state.parent, state.birth, pos_of,
                                   state.leaves)
    if status < 0:
        raise RebuildError(f"split {done}: {_WHY[status]}")
    state.n_nodes += 2 * n
    state.n_leaves = n_leaves
    live = state.leaf_ids()
    if leaves is not None:
        leaves = np.asarray(leaves)
        if leaves.ndim != 1 or leaves.dtype.kind not in "iu" or leaves.size != live.size \
                or not np.array_equal(np.sort(leaves), np.sort(live)):
            raise RebuildError(f"a live-grain order of {leaves.size} entries that is not the "
                               f"{live.size} live grains of the split history")
        live[:] = leaves
    ids = live.astype(np.int32)
    if degree is None or contacts is None or np.ndim(degree) != 1 or np.ndim(contacts) != 1 \
            or np.asarray(degree).dtype.kind not in "iu" or np.asarray(contacts).dtype.kind not in "iu":
        raise RebuildError("contact lists missing or not 1-D integers")
    degree = np.ascontiguousarray(degree, np.int32)
    contacts = np.ascontiguousarray(contacts, np.int32)
    if degree.shape != ids.shape or (degree < 0).any() or int(degree.sum(dtype=np.int64)) != contacts.size:
        raise RebuildError(f"contact lists of {contacts.size} entries with {degree.size} "
                           f"degrees for {ids.size} live grains")
    state.reserve(0, contacts.size + 2)
    _planes(ids, state.V, state.pcode)
    del pos_of
    _ask(state, 8 * state.n_nodes, "list spans")
    span = np.full((state.n_nodes, 2), -1, np.int32)  # where each live grain's list starts, ends
    _lists_in(ids, degree, contacts, state.head, state.nxt, state.oth, state.cnt, state.V, state.pcode,
              sp.box, sp.periodic, span)
    bad = _twins(ids, state.n_nodes, span, state.oth, state.twin, state.V, state.pcode,
                 sp.box, sp.periodic)
    for n, why in zip(bad.tolist(), _WHY_LISTS):
        if n:
            raise RebuildError(f"{n} saved list entries: {why}")
    split = np.flatnonzero(state.child[: state.n_nodes] != -1)
    state.head[split] = -1
    state.cnt[split] = 0
    state.ptr[:] = (contacts.size, -1)
    size = state.level_counts.size
    state.level_counts[:] = np.bincount(state.level[ids], minlength=size)[:size]
    state.level_splits[:] = np.bincount(state.level[split], minlength=size)[:size]
    return state
