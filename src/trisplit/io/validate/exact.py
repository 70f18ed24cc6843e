"""Exact, scalable geometry checks on the integer lattice: O(N log N), vectorised.

Nothing here uses the split tree, the engine's contact kernels or floats:
grains come in as integer vertices ``(n, 3, 2)`` (lattice units, ``d0 =
2**S``, read from a run directory or mapped back from an exported file) and
every verdict is recomputed from the geometry alone.

The tiling check is a boundary-chain argument. Orient every triangle
counter-clockwise and add the specimen's outline clockwise (the four walls).
On every supporting line (sides are horizontal, vertical or at +-45 degrees
on the lattice, so a line is a family and an integer offset), sum the signed
unit coverage of the sides lying on it. If that sum is zero everywhere on
every line, the chain of all triangle boundaries equals the specimen's
outline, so the winding number, which is the sum of the triangles'
indicator functions, is 1 inside the specimen and 0 outside: the grains
cover it without gap or overlap. Conversely any gap or overlap leaves an
unmatched piece of side on some line. One sort of the ``6 n`` interval
endpoints by (line, position) and a cumulative sum decide it.

The same sweep yields the contacts: on each elementary piece
of a line, the side running forward and the side running backward belong to
the two bodies that share it; distinct such pairs are the contacts, walls
included, and ``C`` is the number of distinct partners.

Examples
--------
>>> v = np.array([[[8, 0], [0, 0], [8, 8]], [[0, 8], [8, 8], [0, 0]]])   # one square, S = 3
>>> r = check_lattice(v, np.array([0, 0]), np.array([3, 3]), 1, 1, 3)
>>> r.ok, r.failures
(True, {})
"""

from __future__ import annotations

import numpy as np

from trisplit.io.validate import _kernels as _k
from trisplit.io.validate.geometry import Report

__all__ = ["EXACT_CHECKS", "orient_ccw", "shape_failures", "tiling_and_contacts", "check_lattice"]

EXACT_CHECKS = (
    "grains present",
    "vertices inside the specimen",
    "right-isosceles of their level (exact)",
    "areas sum to the specimen (exact)",
    "grains tile the specimen (exact, no gap or overlap)",
    "C equals the exact recompute",
    "C >= 3",
)

_WALLS = (-1, -2, -3, -4)  # left, right, bottom, top


def orient_ccw(v: np.ndarray) -> np.ndarray:
    """Triangles ``(n, 3, 2)`` int64 with vertices ``1, 2`` swapped where clockwise."""
    a = (v[:, 1] - v[:, 0]).astype(np.float64)
    b = (v[:, 2] - v[:, 0]).astype(np.float64)
    cw = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0
    out = v.copy()
    out[cw, 1], out[cw, 2] = v[cw, 2], v[cw, 1]
    return out


def shape_failures(v: np.ndarray, levels: np.ndarray, S: int) -> np.ndarray:
    """Indices of grains that are not right-isosceles at their level's size, exactly.

    With ``R`` first, a level-``k`` grain has legs ``a = P - R`` and ``b = Q - R``
    with ``b = +-rot90(a)``: axis-parallel of length ``2**(S - k/2)`` for even
    ``k``, diagonal with both components ``+-2**(S - (k+1)/2)`` for odd ``k``
    (paper Fig. 4). Integer comparisons only; no product can overflow.
    """
    k = np.asarray(levels, dtype=np.int64)
    if k.shape == v.shape[:1] and v.ndim == 3 and v.shape[1:] == (3, 2):  # compiled, same test
        return np.flatnonzero(~_k.shape_ok(np.ascontiguousarray(v, dtype=np.int64), k, np.int64(S)))
    a = v[:, 1] - v[:, 0]
    b = v[:, 2] - v[:, 0]
    rot = ((b[:, 0] == -a[:, 1]) & (b[:, 1] == a[:, 0])) | ((b[:, 0] == a[:, 1]) & (b[:, 1] == -a[:, 0]))
    ok_k = (k >= 0) & (k <= 2 * S)
    e = np.where(ok_k, S - (k + 1) // 2, 0)
    step = np.left_shift(np.int64(1), np.clip(e, 0, 62))
    ax, ay = np.abs(a[:, 0]), np.abs(a[:, 1])
    even = (k % 2 == 0) & (((ax == step) & (ay == 0)) | ((ax == 0) & (ay == step)))
    odd = (k % 2 == 1) & (ax == step) & (ay == step)
    return np.flatnonzero(~(rot & ok_k & (e >= 0) & (even | odd)))


def _sides(v: np.ndarray, fams: np.ndarray, f: int, W: int, H: int, periodic: bool):
    """The sides of family ``f`` (and the walls on it) as ``offset, lo, hi, weight, body``.

    ``weight`` is +1 where the side runs towards larger position
    (:func:`trisplit.io.validate._kernels.sides`).
    """
    walls = not periodic and f in (0, 1)
    offset, lo, hi, weight, body = _k.sides(v, fams, np.int8(f), 2 if walls else 0, np.int64(W),
                                            np.int64(H), bool(periodic))
    if walls:
        # the walls as bodies, running against the grains' sides on them:
        # left up, right down (vertical); bottom -x, top +x (horizontal)
        offset[-2:] = [0, W] if f == 1 else [0, H]
        lo[-2:] = 0
        hi[-2:] = [H, H] if f == 1 else [W, W]
        weight[-2:] = [1, -1] if f == 1 else [-1, 1]
        body[-2:] = _WALLS[:2] if f == 1 else _WALLS[2:]
    return offset, lo, hi, weight, body


def _order(fam, offset, pos, tie) -> np.ndarray:
    """Sort events by (family, offset, position, tie); one packed int64 key when it fits."""
    omin, omax = int(offset.min()), int(offset.max())
    pmin, pmax = int(pos.min()), int(pos.max())
    ob, pb = (omax - omin).bit_length(), (pmax - pmin).bit_length()
    if 2 + ob + pb + 1 <= 63:
        key = fam.astype(np.int64) << (ob + pb + 1)
        key |= (offset - omin) << (pb + 1)
        key |= (pos - pmin) << 1
        key |= tie
        return np.argsort(key, kind="stable")
    return np.lexsort((tie, pos, offset, fam))


def _sweep(f, offset, lo, hi, weight, body):
    """Unmatched coverage and contact pairs on the lines of family ``f``."""
    m = lo.size
    # events: start (tie 1) and end (tie 0, first at equal position)
    packed = _k.event_order(offset, lo, hi)
    if packed is not None:
        order, keys, (omin, pmin, pb, L) = packed
        del offset, lo, hi
        unmatched, first, pairs = _k.sweep_keys(order, keys, np.int64(omin), np.int64(pmin),
                                                np.int64(pb), np.int64(L), weight, body, np.int64(f))
    else:  # too deep to pack one key: argsort or lexsort
        pos = np.concatenate([lo, hi])
        tie = np.concatenate([np.ones(m, np.int64), np.zeros(m, np.int64)])
        order = _order(np.zeros(2 * m, np.int8), np.concatenate([offset, offset]), pos, tie)
        del pos, tie
        unmatched, first, pairs = _k.sweep(order, offset, lo, hi, weight, body, np.int64(f))
    return unmatched, (tuple(int(x) for x in first) if unmatched else None), pairs


def tiling_and_contacts(v: np.ndarray, nx: int, ny: int, S: int, periodic: bool = False,
                        inplace: bool = False):
    """The boundary-chain tiling verdict and the contact pairs, from integer vertices.

    Returns
    -------
    unmatched : int
        Elementary pieces of line where the sides do not cancel (0 for a tiling).
    first : tuple or None
        ``(body, family, offset, position)`` of the first such piece.
    pairs : (k, 2) int64 array
        Sorted unique ``(i, body)`` contacts, both directions for grain pairs;
        walls are -1 left, -2 right, -3 bottom, -4 top.
    off_lattice : int array
        Grains with a side in none of the four lattice directions.

    ``inplace=True`` lets it shift and reorder ``v`` itself (int64) to save memory.
    """
    v = np.asarray(v, dtype=np.int64)
    if not inplace or not v.flags.c_contiguous:
        v = np.array(v, dtype=np.int64, order="C")
    unmatched, first, code, base, off = _tiling_codes(v, nx, ny, S, periodic)
    code = code[np.concatenate([[True], code[1:] != code[:-1]])] if code.size else code
    pairs = np.stack([code // base, code % base - 8], axis=1)
    return unmatched, first, pairs, off


def _tiling_codes(v: np.ndarray, nx: int, ny: int, S: int, periodic: bool):
    """:func:`tiling_and_contacts` with the contacts as sorted ``i * base + body + 8`` codes.

    ``v`` (C-contiguous int64) comes back reordered (counter-clockwise) but
    with its coordinates unchanged.
    """
    W, H = nx << S, ny << S
    # drop the trailing zero bits every coordinate shares: same geometry, smaller
    # numbers, so the sort key packs into one int64 for all but very deep runs
    common = int(np.bitwise_or.reduce(v.ravel())) | W | H if v.size else W | H
    tz = (common & -common).bit_length() - 1
    # shift, make every triangle counter-clockwise (in place), the sides' families
    fams = _k.orient_families(v, np.int64(tz))
    off = np.flatnonzero((fams < 0).any(axis=1))
    base = np.int64(len(v) + 8)
    unmatched, first, codes = 0, None, []
    for f in range(4):  # one family at a time keeps the sweep's peak memory down
        sides = _sides(v, fams, f, W >> tz, H >> tz, periodic)
        if sides[0].size == 0:
            continue
        u, where, p = _sweep(f, *sides)
        del sides
        unmatched += u
        first = first or where
        # both directions of every pair of distinct bodies, a grain first, as one int64 code
        codes.append(_k.pair_codes(p, base))
        del p
    del fams
    np.left_shift(v, tz, out=v)  # the coordinates as they came (only common zero bits were dropped)
    code = np.concatenate(codes) if codes else np.empty(0, np.int64)
    del codes
    code.sort()  # in place; np.sort + mask: ~10x np.unique's hash
    return unmatched, first, code, base, off


def check_lattice(v, levels, coordination, nx: int, ny: int, S: int, periodic: bool = False,
                  contacts: np.ndarray | None = None, inplace: bool = False) -> Report:
    """Check grains given as integer lattice vertices, exactly, in O(N log N).

    Parameters
    ----------
    v : (n, 3, 2) int array
        Vertices in lattice units (``d0 = 2**S``), any vertex order.
    levels, coordination : (n,) int arrays
        Each grain's level and its recorded ``C`` (``None``: not checked).
    nx, ny, S, periodic
        The specimen ``[0, nx d0] x [0, ny d0]`` and its boundary.
    contacts : (k, 2) int array, optional
        Recorded ``(i, body)`` pairs to compare with the recompute.
    inplace : bool
        Reorder the vertices of ``v`` itself (same triangles, same
        coordinates; no copy of ``v``, 48 bytes a grain).
    """
    report = Report()
    v = np.asarray(v, dtype=np.int64)
    levels = np.asarray(levels, dtype=np.int64)
    n = v.shape[0]
    report.add("grains present", None if n > 0 else "no grains")
    if n == 0:
        return report
    W, H = nx << S, ny << S
    out = np.flatnonzero(((v[..., 0] < 0) | (v[..., 0] > W) | (v[..., 1] < 0) | (v[..., 1] > H)).any(1))
    report.add("vertices inside the specimen", None if out.size == 0 else
               f"{out.size} grain(s) reach outside [0, {nx}] x [0, {ny}] d0 (first #{int(out[0])})")
    # R first, in place on a copy (on ``v`` itself with ``inplace``: same triangles after)
    v = _k.right_angle_first(v if inplace and v.flags.c_contiguous else np.array(v, order="C"))
    bad = shape_failures(v, levels, S)
    report.add("right-isosceles of their level (exact)", None if bad.size == 0 else
               f"{bad.size} grain(s) not right-isosceles of their level's size (first #{int(bad[0])})")
    ok_k = (levels >= 0) & (levels <= 2 * S)
    counts = np.bincount(levels[ok_k], minlength=1)
    area2 = sum(int(c) << (2 * S - k) for k, c in enumerate(counts.tolist()) if c)
    want = (nx * ny) << (2 * S + 1)
    report.add("areas sum to the specimen (exact)", None if area2 == want and ok_k.all() else
               f"sum of areas {area2 / (1 << (2 * S + 1))!r} d0^2 != {nx * ny}"
               + ("" if ok_k.all() else f"; {int((~ok_k).sum())} level(s) outside 0..{2 * S}"))
    unmatched, first, code, base, off = _tiling_codes(v, nx, ny, S, periodic)
    if off.size or unmatched:
        why = []
        if off.size:
            why.append(f"{off.size} grain(s) with a side off the lattice directions (first #{int(off[0])})")
        if unmatched:
            b, f, o, p = first
            line = ("y", "x", "y-x", "y+x")[f]
            why.append(f"{unmatched} piece(s) of side unmatched (gap or overlap), first by body {b} on "
                       f"the line {line} = {o / (1 << S):.17g} d0 at {p / (1 << S):.17g} d0")
        report.add("grains tile the specimen (exact, no gap or overlap)", "; ".join(why))
    else:
        report.add("grains tile the specimen (exact, no gap or overlap)", None)
    if coordination is not None:
        c = np.asarray(coordination, dtype=np.int64)
        ref = _k.partner_counts(code, base, n)
        diff = np.flatnonzero(c != ref)
        report.add("C equals the exact recompute", None if diff.size == 0 else
                   f"{diff.size} grain(s) differ, first #{int(diff[0])}: {int(c[diff[0]])} vs "
                   f"{int(ref[diff[0]])}")
        low = np.flatnonzero(c < 3)
        report.add("C >= 3", None if low.size == 0 else f"{low.size} grain(s) with C < 3")
    if contacts is not None:
        code = code[np.concatenate([[True], code[1:] != code[:-1]])] if code.size else code
        pairs = np.stack([code // base, code % base - 8], axis=1)
        mine = np.unique(np.asarray(contacts, dtype=np.int64).reshape(-1, 2), axis=0)
        same = mine.shape == pairs.shape and bool(np.all(mine == pairs))
        report.add("contact set equals the exact recompute", None if same else
                   f"{mine.shape[0]} contacts vs {pairs.shape[0]} recomputed")
    return report
