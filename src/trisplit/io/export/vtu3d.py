"""ParaView output of a 3D run: VTK_TETRA cells, one ``.vtu`` per frame and a ``.pvd``.

The 3D counterpart of :mod:`trisplit.io.export.vtu`, with the same cell
data names (:data:`~trisplit.io.export.CELL_FIELDS`): ``size_mm`` is
``d0 2**(-k/3)`` (:mod:`trisplit.engine3d.lattice3`) and
``failure_probability`` is eq. (13) with ``w = 3``. Points are in mm,
merged on the exact lattice coordinates (neighbouring tetrahedra share
points); a frame is a snapshot with geometry or the final state
(``grains.npz``). Field data as in 2D, plus ``nz`` and ``dim = 3``
(``periodic`` 1 for a periodic box). ``failure_probability`` only for the
rules with a per-grain Pf, as in 2D. ``trisplit export`` and
:func:`trisplit.export` come here for a 3D run (:func:`export3d`), which also
writes PNG, STL, PLY and GLB through :mod:`trisplit.io.export.mesh3d`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from trisplit.engine.loading import stress_at
from trisplit.engine3d.lattice3 import sizes3
from trisplit.engine3d.rules3 import make_rule3
from trisplit.errors import ExportError, RunDirError
from trisplit.io.export._load import CELL_FIELDS, LENGTH_UNIT
from trisplit.io.export._registry import formats
from trisplit.io.export.vtu import write_mesh_vtu, write_pvd
from trisplit.io.files import read_npz
from trisplit.io.rundir import RunDir
from trisplit.model.scene import Scene

if TYPE_CHECKING:
    import meshio

__all__ = ["Frame3", "is_3d", "load_frames3", "frame_mesh3", "write_frames3", "export3d",
           "format3"]

_DTYPES = {"grain_id": np.int64, "level": np.int32, "size_mm": np.float64,
           "coordination": np.int32, "parent_id": np.int64, "birth_stress": np.float64,
           "failure_probability": np.float64}


@dataclass
class Frame3:
    """The grains of one moment of a 3D run: exact vertices and cell data."""

    label: str
    increment: int
    sigma: float
    vertices: np.ndarray   # (n, 4, 3) lattice integers
    S: int
    fields: dict
    cells: dict


def is_3d(run_dir) -> bool:
    """Whether ``run_dir``'s scene has ``[specimen] dim = 3``."""
    try:
        return int(RunDir(run_dir).read_scene_dict().get("specimen", {}).get("dim", 2)) == 3
    except (RunDirError, OSError, ValueError):
        return False


def _frame(label, increment, sigma, cols, scene, summary) -> Frame3:
    mat, lo = scene["material"], scene.get("loading", {})
    level = np.asarray(cols["level"], np.int64)
    C = np.asarray(cols["coordination"], np.int64)
    rule = make_rule3(Scene.from_dict(scene))  # the run's rule, comminution limit included
    a = float(getattr(rule, "a", mat.get("a", 0.0)))  # the selecting rules have none
    birth = np.asarray(cols["birth"], np.int64)
    s0, dl = float(summary["sigma_start"]), float(lo.get("dlnsigma", 0.01))
    cells = {
        "grain_id": np.asarray(cols["node"], np.int64), "level": level,
        "size_mm": sizes3(int(level.max()) + 1 if level.size else 1, float(mat["d0"]))[level],
        "coordination": C, "parent_id": np.asarray(cols["parent"], np.int64),
        "birth_stress": np.where(birth > 0, stress_at(np.maximum(birth, 1), s0, dl), 0.0),
    }
    if hasattr(rule, "probability"):  # rules with a per-grain Pf only, as in 2D
        cells["failure_probability"] = rule.probability(level, C, sigma)
    sp = scene["specimen"]
    S = int(summary["lattice_scale_exponent"])
    fields = {"TimeValue": float(sigma), "sigma": float(sigma),
              "sigma_MPa": float(sigma * mat["sigma0"]), "increment": int(increment),
              "d0_mm": float(mat["d0"]), "m": float(mat["m"]), "a": a, "nx": int(sp["nx"]),
              "ny": int(sp["ny"]), "nz": int(sp.get("nz", 1)),
              "periodic": int(sp.get("boundary", "walls") == "periodic"), "dim": 3, "S": S,
              "max_level": -1 if rule.max_level is None else int(rule.max_level)}
    return Frame3(label, int(increment), float(sigma), np.asarray(cols["vertices"], np.int64),
                  S, fields, cells)


def load_frames3(run_dir, at: str = "all") -> list[Frame3]:
    """Frames of a 3D run: snapshot labels, ``"last"``, ``"all"`` or a comma list."""
    d = RunDir(run_dir)
    scene, summary = d.read_scene_dict(), d.read_summary("; run the scene into it first")
    labels = d.snapshot_labels()

    def snap(label):
        z = read_npz(d.snapshot(label))
        return _frame(label, int(z["increment"].ravel()[0]), float(z["sigma"].ravel()[0]), z,
                      scene, summary)

    def last():
        if not d.grains.exists():
            if not labels:
                raise RunDirError(f"{str(d.path)!r}: expected grains.npz or a snapshot with "
                                  f"geometry, got neither")
            return snap(labels[-1])
        return _frame("last", summary["increments"], summary["sigma"], read_npz(d.grains),
                      scene, summary)

    frames = []
    for w in [w.strip() for w in str(at).split(",") if w.strip()]:
        if w == "all":
            frames += [snap(lab) for lab in labels]
            if d.grains.exists():
                f = last()
                if not frames or f.increment > frames[-1].increment:
                    frames.append(f)
        elif w == "last":
            frames.append(last())
        elif w in labels:
            frames.append(snap(w))
        else:
            raise RunDirError(f"expected a snapshot with geometry in {str(d.path)!r} "
                              f"(one of {', '.join(labels + ['last', 'all'])}), got none by that name",
                              argument="at", value=w)
    if not frames:
        raise RunDirError("expected at least one frame, got none", argument="at", value=at)
    return frames


def frame_mesh3(frame: Frame3) -> meshio.Mesh:
    """A meshio tetra mesh (VTK_TETRA) of one frame, points in mm, shared on the lattice."""
    import meshio

    pts, inv = np.unique(frame.vertices.reshape(-1, 3), axis=0, return_inverse=True)
    tets = inv.reshape(-1, 4).astype(np.int64)
    # VTK_TETRA wants 3 on the side of (0, 1, 2) its normal points to: positive volume
    d = (pts[tets[:, 1:]] - pts[tets[:, :1]]).astype(np.float64)
    neg = np.linalg.det(d) < 0
    tets[neg, 1], tets[neg, 2] = tets[neg, 2], tets[neg, 1].copy()
    scale = frame.fields["d0_mm"] / float(1 << frame.S)
    cell_data = {n: [np.asarray(frame.cells[n], dtype=_DTYPES[n])] for n in CELL_FIELDS
                 if n in frame.cells}
    return meshio.Mesh(pts.astype(np.float64) * scale, [("tetra", tets)], cell_data=cell_data)


def write_frames3(frames: list[Frame3], out) -> list[Path]:
    """One ``.vtu`` (``out`` ends in ``.vtu``, one frame) or ``<stem>_<label>.vtu`` + ``.pvd``."""
    out = Path(out)
    comment = (f"trisplit 3D frame: points in {LENGTH_UNIT}, VTK_TETRA cells, stresses as "
               f"sigma/sigma0")
    if out.suffix.lower() == ".vtu" and len(frames) == 1:
        return [write_mesh_vtu(frame_mesh3(frames[0]), frames[0].fields, out, comment)]
    pvd = out.with_suffix(".pvd")
    written = [write_mesh_vtu(frame_mesh3(f), f.fields, pvd.with_name(f"{pvd.stem}_{f.label}.vtu"),
                              comment) for f in frames]
    written.append(write_pvd([(f.sigma, p.name) for f, p in zip(frames, written)], pvd))
    return written


def format3(fmt: str | None, out) -> str:
    """The 3D format ``fmt`` names or ``out``'s extension picks (default vtu); others refused by name."""
    exts3 = {f.name: f.extensions for f in formats().values() if 3 in f.dims}
    if fmt is None and out is not None:
        ext = Path(out).suffix.lower()
        fmt = next((k for k, exts in exts3.items() if ext in exts), ext or None)
    fmt = fmt or "vtu"
    if fmt not in exts3 or (out is not None and Path(out).suffix.lower() not in
                                exts3[fmt] + ("",)):
        got = fmt if fmt not in exts3 else Path(out).suffix
        raise ExportError(f"expected one of {sorted(exts3)} for a 3D run (with a matching --out "
                          f"extension); the other formats draw 2D grains", argument="fmt", value=got)
    return fmt


def export3d(run_dir, fmt: str | None = None, at: str | None = None, out=None) -> list[Path]:
    """Export a 3D run: VTU/PVD (all frames), or PNG, STL, PLY, GLB (the last frame by default).

    PNG, STL, PLY and GLB are written by :mod:`trisplit.io.export.mesh3d`;
    the 2D-only formats are refused by name. :func:`trisplit.io.export.export`
    comes here for a 3D run once it has refused the options 3D does not take.
    """
    fmt = format3(fmt, out)
    frames = load_frames3(run_dir, at or ("all" if fmt == "vtu" else "last"))
    ext = ".pvd" if fmt == "vtu" else f".{fmt}"
    target = Path(out) if out is not None else Path(run_dir) / "export" / f"crushing{ext}"
    target.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "vtu":
        return write_frames3(frames, target)
    from trisplit.io.export import mesh3d

    if fmt == "png":
        return mesh3d.write_png3(run_dir, frames, target)
    return mesh3d.write_mesh3(frames, target, fmt)
