"""The shapely second opinion on a random sample of a large frame.

Building shapely polygons and an ``STRtree`` for every grain costs minutes
at 10^6 grains, so by default large frames get the independent shapely
check on random patches: cells of a coarse grid, picked through random
grains (so fine and coarse regions are sampled in proportion to their grain
counts). Every grain whose bounding box meets a picked cell goes to shapely:

* the union of those grains must cover the picked cells (inside the
  specimen) exactly, and no two of them may overlap;
* grains whose bounding box lies wholly inside picked cells have all their
  neighbours in the sample (a neighbour's bounding box meets theirs), so
  their ``C`` recomputed by :func:`~trisplit.io.validate.geometry.shapely_contacts`
  must equal the recorded one.

With ``sample=None`` the whole frame goes through shapely
(``trisplit validate --full``).
"""

from __future__ import annotations

import numpy as np
import shapely

from trisplit.io.validate.geometry import Pairs, Report, shapely_contacts

__all__ = ["DEFAULT_SAMPLE", "sample_mask", "sample_mask_lattice", "check_sample"]

DEFAULT_SAMPLE = 5_000    # about this many grains go to shapely by default
_PER_CELL = 16            # grains per grid cell on average


def _cells(lo, hi, h, G):
    return (np.clip(np.floor(lo / h).astype(np.int64), 0, G - 1),
            np.clip(np.floor(hi / h).astype(np.int64), 0, G - 1))


def _pick(cell, n: int, G: int, sample: int, seed: int):
    """The picked grid cells ``(G, G)``: cells through random grains, about half the sample."""
    rng = np.random.default_rng(seed)
    per_cell = np.bincount(cell, minlength=G * G)
    # cells through random grains, until they hold about half the sample (their
    # neighbours meeting them bring the rest)
    cand = cell[rng.choice(n, size=min(n, max(64, sample)), replace=False)]
    _, first = np.unique(cand, return_index=True)
    cand = cand[np.sort(first)]
    take = int(np.searchsorted(np.cumsum(per_cell[cand]), sample * 2 // 3)) + 1
    picked = np.zeros(G * G, dtype=np.int64)
    picked[cand[:take]] = 1
    return picked.reshape(G, G)


def _region(picked, hx, hy):
    iy, ix = np.nonzero(picked)
    return shapely.union_all(shapely.box(ix * hx, iy * hy, (ix + 1) * hx, (iy + 1) * hy))


def sample_mask(verts: np.ndarray, nx: int, ny: int, sample: int, seed: int = 0):
    """``(included, interior, picked_region)`` for a sample of about ``sample`` grains.

    ``verts`` is ``(n, 3, 2)`` float in units of ``d0``. ``included`` are the
    grains meeting a picked cell; ``interior`` those wholly inside picked
    cells; ``picked_region`` the picked cells as a shapely geometry.
    """
    n = verts.shape[0]
    G = int(max(1, min(4096, np.sqrt(n / _PER_CELL))))
    hx, hy = nx / G, ny / G
    lo, hi = verts.min(axis=1), verts.max(axis=1)
    cx0, cx1 = _cells(lo[:, 0], hi[:, 0], hx, G)
    cy0, cy1 = _cells(lo[:, 1], hi[:, 1], hy, G)
    c = verts.mean(axis=1)
    cell = (np.clip((c[:, 1] / hy).astype(np.int64), 0, G - 1) * G
            + np.clip((c[:, 0] / hx).astype(np.int64), 0, G - 1))
    picked = _pick(cell, n, G, sample, seed)
    pre = np.zeros((G + 1, G + 1), dtype=np.int64)
    pre[1:, 1:] = picked.cumsum(0).cumsum(1)
    count = pre[cy1 + 1, cx1 + 1] - pre[cy0, cx1 + 1] - pre[cy1 + 1, cx0] + pre[cy0, cx0]
    cells = (cy1 - cy0 + 1) * (cx1 - cx0 + 1)
    return count > 0, count == cells, _region(picked, hx, hy)


def sample_mask_lattice(lattice: np.ndarray, S: int, nx: int, ny: int, sample: int, seed: int = 0):
    """:func:`sample_mask` of ``to_float(lattice, S)``, without that float copy.

    Same cells, same picks, same masks (one compiled pass over the integer
    vertices, :func:`trisplit.io.validate._sample_kernels.grid_cells`): at 10^7 grains
    about 20 bytes a grain instead of about 150.
    """
    from trisplit.io.validate import _sample_kernels as _kernels

    n = lattice.shape[0]
    G = int(max(1, min(4096, np.sqrt(n / _PER_CELL))))
    hx, hy = nx / G, ny / G
    box, cell = _kernels.grid_cells(np.ascontiguousarray(lattice, dtype=np.int64),
                                    float(np.ldexp(1.0, -S)), hx, hy, np.int64(G))
    picked = _pick(cell, n, G, sample, seed)
    del cell
    pre = np.zeros((G + 1, G + 1), dtype=np.int64)
    pre[1:, 1:] = picked.cumsum(0).cumsum(1)
    inc, interior = _kernels.picked_counts(box, pre)
    return inc, interior, _region(picked, hx, hy)


def check_sample(report: Report, verts: np.ndarray, coordination, nx: int, ny: int,
                 periodic: bool, sample: int, seed: int = 0, S: int | None = None) -> None:
    """Add the sampled shapely checks to ``report`` (see the module docstring).

    ``verts`` is float ``(n, 3, 2)`` in units of ``d0``, or with ``S`` the
    integer lattice vertices (only the sampled grains are made floats).
    """
    if S is None:
        inc, interior, region = sample_mask(verts, nx, ny, sample, seed)
    else:
        inc, interior, region = sample_mask_lattice(verts, S, nx, ny, sample, seed)
    idx = np.flatnonzero(inc)
    if S is None:
        v = verts[idx]
    else:
        from trisplit.engine.lattice import to_float

        v = to_float(verts[idx], S, 1.0)
    polys = shapely.polygons(v)
    report.notes.append(f"shapely on a random sample: {idx.size} of {verts.shape[0]} grains in "
                        f"{len(shapely.get_parts(region))} patch(es); --full checks every grain")
    gap = shapely.area(shapely.difference(shapely.intersection(region, shapely.box(0, 0, nx, ny)),
                                          shapely.union_all(polys)))
    related = Pairs.of(polys)
    over = related.overlap
    problems = []
    # float64 unions of many grains leave roundoff slivers (7e-17 d0^2 at m = 1000, 2e5 grains);
    # a grain missing or misplaced on the lattice leaves at least the area of the smallest
    # grain present, so gaps below a thousandth of it are the arithmetic's, not the tiling's
    tol = 1e-3 * float(shapely.area(polys).min()) if idx.size else 0.0
    if gap > tol:
        problems.append(f"sampled cells not covered by area {gap:.3g} d0^2")
    if over.any():
        problems.append(f"{int(over.sum())} overlapping pair(s), first #{int(idx[related.i[over][0]])}")
    report.add("shapely sample: no gap or overlap", "; ".join(problems) or None)
    if coordination is None:
        return
    ref = shapely_contacts(v, nx, ny, False, related)
    c_ref = np.bincount(ref[:, 0], minlength=idx.size)
    if periodic:  # neighbours across the edges are images not in the sample: judge inner grains
        lo, hi = v.min(axis=1), v.max(axis=1)
        inner = (lo[:, 0] > 0) & (lo[:, 1] > 0) & (hi[:, 0] < nx) & (hi[:, 1] < ny)
    else:
        inner = np.ones(idx.size, dtype=bool)
    judge = interior[idx] & inner
    report.notes.append(f"shapely sample: C judged on the {int(judge.sum())} grains whose "
                        f"neighbours are all in the sample")
    c = np.asarray(coordination)[idx]
    diff = np.flatnonzero(judge & (c != c_ref))
    report.add("shapely sample: C equals the shared-edge recompute",
               None if diff.size == 0 else f"{diff.size} grain(s) differ, first #{int(idx[diff[0]])}: "
               f"{int(c[diff[0]])} vs {int(c_ref[diff[0]])}")
