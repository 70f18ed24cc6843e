"""Independent geometry checks with shapely: tiling, shapes and contacts.

Nothing here uses the split tree or the kept contact counts: grains come in
as vertex arrays ``(n, 3, 2)`` (float, in units of ``d0``, with the
right-angle vertex first) and everything is recomputed through shapely's
``STRtree``. On the dyadic lattice float64 coordinates are exact down to
:func:`trisplit.engine.lattice.float_exact_level` (100 for 5 x 5 squares, 106 for
1 x 1), so these comparisons are exact too; no tolerance is used. Deeper
grains have rounded float vertices and these checks fail on them;
:func:`check_state_exact` checks any depth in exact integer arithmetic.

Files are checked through :func:`validate_path`: a run directory (every
snapshot that kept geometry, and the final state) or a ``.vtu``/``.pvd``
written by ``trisplit export``, read with meshio.

Examples
--------
>>> from trisplit.engine.specimen import Specimen
>>> from trisplit.engine.grains import Grains
>>> g = Grains(Specimen(2, 2))
>>> report = check_grains(g.vertices_float(), g.levels(), g.coordination(), nx=2, ny=2)
>>> report.ok
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

__all__ = ["Report", "Pairs", "shapely_contacts", "check_grains", "check_state",
           "exact_contacts", "check_state_exact"]

_WALL_IDS = (-1, -2, -3, -4)
# DE-9IM patterns, exact predicates that build no geometry (about twice as
# fast as measuring intersections): boundaries meet along a segment of
# positive length; interiors meet (a positive-area overlap).
_SHARED_EDGE = "****1****"
_OVERLAP = "T********"


@dataclass
class Report:
    """Named checks, each passed or failed with a one-line reason."""

    checks: dict[str, str | None] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # what was skipped or sampled, and why

    def add(self, name: str, failure: str | None) -> None:
        """Record check ``name``: ``None`` if it held, else why not."""
        self.checks[name] = failure

    @property
    def ok(self) -> bool:
        """Whether every check held."""
        return all(v is None for v in self.checks.values())

    @property
    def failures(self) -> dict[str, str]:
        """The checks that failed, with their reasons."""
        return {k: v for k, v in self.checks.items() if v is not None}

    def lines(self) -> list[str]:
        """One printable line per check."""
        return [f"{'ok  ' if v is None else 'FAIL'}  {k}{'' if v is None else ': ' + v}"
                for k, v in self.checks.items()]


def _polygons(verts: np.ndarray):
    return shapely.polygons(np.asarray(verts, dtype=np.float64))


@dataclass
class Pairs:
    """Grains ``i < j`` whose bounding boxes meet, with their DE-9IM relation.

    One ``STRtree`` query by bounding box and one :func:`shapely.relate` per
    unordered pair give both verdicts the checks need: ``overlap``
    (:data:`_OVERLAP`, interiors meet) and ``edge`` (:data:`_SHARED_EDGE`,
    boundaries share a segment). Either implies the pair intersects, so the
    ``intersects`` query the checks once made first, and the second query and
    ``relate_pattern`` of each pair in both directions for the contacts (the
    relation is symmetric), changed no verdict and cost three times as much.
    """

    i: np.ndarray
    j: np.ndarray
    overlap: np.ndarray
    edge: np.ndarray
    tree: shapely.STRtree

    @classmethod
    def of(cls, polys, tree=None) -> Pairs:
        """The touching pairs ``i < j`` of ``polys``: one tree query, one DE-9IM relate a pair."""
        tree = shapely.STRtree(polys) if tree is None else tree
        qi, qj = tree.query(polys)
        keep = qi < qj
        qi, qj = qi[keep], qj[keep]
        m = shapely.relate(polys[qi], polys[qj]).astype("U9").view("U1").reshape(-1, 9)
        return cls(qi, qj, m[:, 0] != "F", m[:, 4] == "1", tree)

    def contacts(self) -> np.ndarray:
        """``(k, 2)`` grain pairs sharing a segment, both directions."""
        i, j = self.i[self.edge], self.j[self.edge]
        return np.concatenate([np.stack([i, j], axis=1), np.stack([j, i], axis=1)])


def shapely_contacts(verts: np.ndarray, nx: int, ny: int, periodic: bool = False,
                     related: Pairs | None = None) -> np.ndarray:
    """Contact pairs recomputed from polygons through ``shapely.STRtree``.

    Parameters
    ----------
    verts : (n, 3, 2) float array
        Grain vertices in units of ``d0``; the specimen is ``[0, nx] x [0, ny]``.
    periodic : bool
        Contacts across the specimen's edges (no walls).
    related : Pairs, optional
        The grains' :class:`Pairs`, when the caller has them already (not periodic).

    Returns
    -------
    (k, 2) int64 array
        Sorted unique ``(i, body)`` pairs, both directions for grain pairs;
        ``body`` is a grain index or a wall id (-1 left, -2 right, -3 bottom,
        -4 top). Two bodies touch iff their boundaries share positive length.
    """
    verts = np.asarray(verts, dtype=np.float64)
    n = verts.shape[0]
    polys = _polygons(verts)
    bounds = shapely.boundary(polys)
    pairs = []
    if periodic:
        shifts = [(sx * nx, sy * ny) for sx in (-1, 0, 1) for sy in (-1, 0, 1)]
        images = np.concatenate([verts + np.array(s, dtype=np.float64) for s in shifts])
        owner = np.tile(np.arange(n), len(shifts))
        tree = shapely.STRtree(_polygons(images))
        qi, qj = tree.query(polys, predicate="intersects")
        oj = owner[qj]
        keep = oj != qi
        qi, qj, oj = qi[keep], qj[keep], oj[keep]
        shared = shapely.relate_pattern(polys[qi], _polygons(images[qj]), _SHARED_EDGE)
        pairs.append(np.stack([qi, oj], axis=1)[shared])
    else:
        related = related or Pairs.of(polys)
        tree = related.tree
        pairs.append(related.contacts())
        walls = shapely.linestrings([
            [(0, 0), (0, ny)], [(nx, 0), (nx, ny)], [(0, 0), (nx, 0)], [(0, ny), (nx, ny)],
        ])
        wi, gi = tree.query(walls, predicate="intersects")
        shared = shapely.length(shapely.intersection(walls[wi], bounds[gi]))
        wall_ids = np.array(_WALL_IDS)[wi]
        pairs.append(np.stack([gi, wall_ids], axis=1)[shared > 0])
    out = np.concatenate(pairs).astype(np.int64) if pairs else np.empty((0, 2), np.int64)
    return np.unique(out, axis=0)


def _shape_failures(verts: np.ndarray, levels: np.ndarray) -> str | None:
    """Every grain right-isosceles with legs ``2**(-k/2)`` (units of ``d0``)."""
    v = np.asarray(verts, dtype=np.float64)
    a = v[:, 1] - v[:, 0]
    b = v[:, 2] - v[:, 0]
    leg2 = np.exp2(-np.asarray(levels, dtype=np.float64))
    bad = (
        (np.einsum("ij,ij->i", a, b) != 0)
        | (np.einsum("ij,ij->i", a, a) != leg2)
        | (np.einsum("ij,ij->i", b, b) != leg2)
    )
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        return f"{int(bad.sum())} grain(s) not right-isosceles of their level's size (first: #{i})"
    return None


def check_grains(
    verts: np.ndarray,
    levels: np.ndarray,
    coordination: np.ndarray | None,
    nx: int,
    ny: int,
    periodic: bool = False,
    contacts: np.ndarray | None = None,
) -> Report:
    """Check a set of grains against the specimen ``[0, nx] x [0, ny]``.

    Checks: areas sum to the specimen area; the union is the specimen; no
    two grains overlap in area; every grain is right-isosceles of its level's
    size; and, if given, ``coordination`` and ``contacts`` (``(i, body)``
    pairs) equal the STRtree recompute, with ``C >= 3``.
    """
    report = Report()
    verts = np.asarray(verts, dtype=np.float64)
    levels = np.asarray(levels)
    n = verts.shape[0]
    report.add("grains present", None if n > 0 else "no grains")
    if n == 0:
        return report
    polys = _polygons(verts)
    area = float(np.sum(np.exp2(-levels.astype(np.float64)) / 2.0))
    report.add("areas sum to the specimen",
               None if area == nx * ny else f"sum of areas {area!r} != {nx * ny}")
    box = shapely.box(0, 0, nx, ny)
    union = shapely.union_all(polys)
    gap = shapely.area(shapely.symmetric_difference(union, box))
    report.add("union is the specimen", None if gap == 0 else f"union differs by area {gap:.3g}")
    related = Pairs.of(polys)
    over, qi, qj = related.overlap, related.i, related.j
    report.add("no overlaps", None if not over.any() else
               f"{int(over.sum())} overlapping pair(s), first #{int(qi[over][0])} & #{int(qj[over][0])}")
    report.add("right-isosceles of their level", _shape_failures(verts, levels))
    if coordination is not None or contacts is not None:
        ref = shapely_contacts(verts, nx, ny, periodic, None if periodic else related)
        ref_c = np.bincount(ref[:, 0], minlength=n)
        if coordination is not None:
            c = np.asarray(coordination)
            bad = np.flatnonzero(c != ref_c)
            first = bad[0] if bad.size else 0
            report.add("C equals the shared-edge recompute", None if bad.size == 0 else
                       f"{bad.size} grain(s) differ, first #{first}: {int(c[first])} vs {int(ref_c[first])}")
            low = np.flatnonzero(c < 3)
            report.add("C >= 3", None if low.size == 0 else f"{low.size} grain(s) with C < 3")
        if contacts is not None:
            mine = np.unique(np.asarray(contacts, dtype=np.int64), axis=0)
            same = mine.shape == ref.shape and bool(np.all(mine == ref))
            report.add("contact set equals the STRtree recompute", None if same else
                       f"{mine.shape[0]} contacts vs {ref.shape[0]} recomputed")
    return report


def check_state(state) -> Report:
    """Check a live :class:`~trisplit.engine.grains.Grains` state, contacts included."""
    from trisplit.engine.contacts import contact_pairs

    leaf = state.leaf_ids()
    index = np.full(state.n_nodes, -1, dtype=np.int64)
    index[leaf] = np.arange(leaf.size)
    pairs = contact_pairs(state)
    body = pairs[:, 2]
    mapped = np.where(body >= 0, index[np.maximum(body, 0)], body)
    contacts = np.stack([index[pairs[:, 0]], mapped], axis=1)
    sp = state.specimen
    return check_grains(state.vertices_float(), state.levels(), state.coordination(),
                        sp.nx, sp.ny, sp.periodic, contacts)


def _line_key(ax, ay, bx, by):
    """The line through a grain side and the side's extent along it (exact ints).

    Sides are axis-parallel or at 45 degrees on the lattice, so a line is
    one of four families and an integer offset.
    """
    dx, dy = bx - ax, by - ay
    if dy == 0:
        return ("h", ay), min(ax, bx), max(ax, bx)
    if dx == 0:
        return ("v", ax), min(ay, by), max(ay, by)
    if dx == dy:
        return ("d", ay - ax), min(ax, bx), max(ax, bx)
    return ("a", ay + ax), min(ax, bx), max(ax, bx)


def exact_contacts(verts, nx: int, ny: int, side: int, periodic: bool = False) -> set:
    """Contact pairs from integer vertices, by exact segment overlap.

    Independent of the split tree and of floats: every grain side is put on
    its lattice line, and two bodies touch iff two of their sides on one
    line overlap with positive length (a wall is a side of the specimen).

    Parameters
    ----------
    verts : (n, 3, 2) int array
        Lattice vertices (:meth:`Grains.vertices`).
    side : int
        Lattice units per square side (``2**S``).

    Returns
    -------
    set of (int, int)
        ``(i, body)`` with ``i`` a grain index and ``body`` a grain index or
        a wall id (-1 left, -2 right, -3 bottom, -4 top), both directions.

    Examples
    --------
    >>> v = [[[8, 0], [0, 0], [8, 8]], [[0, 8], [8, 8], [0, 0]]]   # one square, S = 3
    >>> sorted(exact_contacts(v, 1, 1, 8))
    [(0, -3), (0, -2), (0, 1), (1, -4), (1, -1), (1, 0)]
    """
    W, H = nx * side, ny * side
    lines: dict = {}
    shifts = [(sx * W, sy * H) for sx in (-1, 0, 1) for sy in (-1, 0, 1)] if periodic else [(0, 0)]
    for i, tri in enumerate(np.asarray(verts).tolist()):
        for a, b in ((0, 1), (0, 2), (1, 2)):
            (ax, ay), (bx, by) = tri[a], tri[b]
            for sx, sy in shifts:
                key, lo, hi = _line_key(ax + sx, ay + sy, bx + sx, by + sy)
                lines.setdefault(key, []).append((lo, hi, i, (sx, sy) == (0, 0)))
    if not periodic:
        for wall, (key, lo, hi) in zip(_WALL_IDS, (
            (("v", 0), 0, H), (("v", W), 0, H), (("h", 0), 0, W), (("h", H), 0, W),
        )):
            lines.setdefault(key, []).append((lo, hi, wall, True))
    pairs = set()
    for segs in lines.values():
        segs.sort()
        active: list = []
        for lo, hi, body, home in segs:
            active = [s for s in active if s[1] > lo]
            for _, _, other, other_home in active:
                if other == body:
                    continue
                if home and body >= 0:
                    pairs.add((body, other))
                if other_home and other >= 0:
                    pairs.add((other, body))
            active.append((lo, hi, body, home))
    return pairs


def check_state_exact(state) -> Report:
    """Check a state at any depth in exact integer arithmetic.

    Checks: the initial grains tile the specimen (shapely, exact at level
    0); every split cut its grain along the altitude from the right angle
    to the hypotenuse's midpoint into its two children, so the live grains
    tile the specimen exactly; the areas (exact ints) sum to the specimen;
    and the kept contacts and ``C`` equal :func:`exact_contacts`.
    """
    from trisplit.engine.contacts import contact_pairs

    report = Report()
    sp = state.specimen
    n0 = sp.n_grains
    roots = check_grains(state.vertices_float(ids=np.arange(n0)), np.zeros(n0, np.int64),
                         None, sp.nx, sp.ny, sp.periodic)
    report.add("initial grains tile the specimen",
               None if roots.ok else "; ".join(roots.failures.values()))
    nodes = np.arange(state.n_nodes)
    inner = nodes[state.child[: state.n_nodes] >= 0]
    verts = state.vertices(nodes)
    c1 = state.child[inner].astype(np.int64)
    c2 = c1 + 1
    R, P, Q = verts[inner, 0], verts[inner, 1], verts[inner, 2]
    M = (P + Q) // 2

    def same(child, apex, b, c):
        v = verts[child]
        return ((v[:, 0] == apex).all(1)
                & (((v[:, 1] == b).all(1) & (v[:, 2] == c).all(1))
                   | ((v[:, 1] == c).all(1) & (v[:, 2] == b).all(1))))

    ok = (same(c1, M, R, P) & same(c2, M, Q, R)
          & (state.parent[c1] == inner) & (state.parent[c2] == inner)
          & (state.level[c1] == state.level[inner] + 1) & (state.level[c2] == state.level[inner] + 1))
    bad = inner[~ok]
    report.add("every split is the altitude cut of its grain", None if bad.size == 0 else
               f"{bad.size} split(s) wrong, first node #{int(bad[0])}")
    area = sum(1 << (2 * state.S - int(k)) for k in state.levels().tolist())
    report.add("areas sum to the specimen (exact)", None if area == sp.area_lattice2() else
               f"twice the area {area} != {sp.area_lattice2()}")
    leaf = state.leaf_ids()
    ref = exact_contacts(verts[leaf], sp.nx, sp.ny, 1 << state.S, sp.periodic)
    index = np.full(state.n_nodes, -1, dtype=np.int64)
    index[leaf] = np.arange(leaf.size)
    kept = {(int(index[g]), int(index[b]) if b >= 0 else int(b))
            for g, _, b in contact_pairs(state).tolist()}
    report.add("contacts equal the exact recompute", None if kept == ref else
               f"{len(kept ^ ref)} pair(s) differ, e.g. {sorted(kept ^ ref)[:3]}")
    ref_c = np.bincount(np.array([i for i, _ in ref], dtype=np.int64), minlength=leaf.size)
    c = state.coordination()
    diff = np.flatnonzero(c != ref_c)
    report.add("C equals the exact recompute", None if diff.size == 0 else
               f"{diff.size} grain(s) differ, first #{int(diff[0])}")
    report.add("C >= 3", None if c.min() >= 3 else f"{int((c < 3).sum())} grain(s) with C < 3")
    return report
