"""The loading loop of section 3 (eqs. 21-23) on a 3D state.

The same loop as :func:`trisplit.engine.loading.run_increment` (stress
``sigma_start (1 + dlnsigma)**(i-1)``, rounds under the 2 % rule for the
paper's scheme, to exhaustion for the quenched one, the same selection
kernels and random draws), with the 3D split
(:func:`trisplit.engine3d.contacts3.split_batch`) in place of the 2D one.
"""

from __future__ import annotations

from trisplit.engine.loading import Increment, _stopped_after, stress_at
from trisplit.engine.numerics import beyond
from trisplit.engine3d.contacts3 import split_batch
from trisplit.errors import DepthLimitError

__all__ = ["run_increment3"]


def run_increment3(state, scheme, loading, increment: int, sigma_start: float):
    """Run stress increment ``increment`` on a 3D ``state``; ``(row, reason)`` as in 2D."""
    sigma = stress_at(increment, sigma_start, loading.dlnsigma)
    if beyond(sigma, loading.sigma_max):
        return None, "sigma_max"
    if state.n_leaves == 0:
        return None, "no_grains"
    lattice_max = state.specimen.max_level
    scheme.at_stress(sigma, state.level_counts.size)
    before = state.level_splits.copy()
    splits = rounds = 0
    state.increment = increment
    while True:
        state.round = rounds
        n0 = state.n_leaves
        sel = scheme.select(state)
        if sel.size:
            deepest = int(state.level[state.leaves[sel]].max())
            if deepest >= lattice_max:
                raise DepthLimitError(
                    f"a grain at level {deepest} was selected to split at increment "
                    f"{increment}, but level {lattice_max} is the deepest the exact 3D "
                    f"lattice of this specimen holds; set [loading] max_level "
                    f"(a comminution limit) to at most {lattice_max}")
        first_new = state.n_nodes
        split_batch(state, sel, increment)
        scheme.born(state, first_new)
        rounds += 1
        splits += sel.size
        if scheme.done(sel.size, n0, loading.stop_fraction):
            break
    row = Increment(increment, sigma, state.n_leaves, splits, rounds,
                    state.level_splits - before)
    return row, _stopped_after(state, loading, increment)
