"""Digests of every file a run and its exports write, for a set of scenes in both dimensions.

Run before and after a change that must keep the bytes; the two outputs must be equal::

    python scripts/digest_scenes.py > before.txt   # on the old commit
    python scripts/digest_scenes.py > after.txt    # on the new one
    diff before.txt after.txt

Each line is ``scene  file  sha256[:16]``; ``timing.json`` (wall time) is the one file left out.
``--quick`` runs the small scenes only, ``--only 3d`` the scenes whose name starts so.
``--without-stamps`` digests ``.npz`` files array by array without ``run_id`` and
``summary.json`` without ``run_id`` and ``voids_ratio_negative_from``: the content a run
had before its 3D files were stamped. ``--npz-arrays`` digests ``.npz`` files array by array
(stamps kept): the arrays a reader gets, whatever the zip container's compression.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

SMALL = {
    "fig5": [],
    "fig6-alt": ["specimen.pattern=alternating", "material.a=4", "loading.sigma_max=2.5"],
    "quenched": ["loading.scheme=quenched", "loading.sigma_max=2"],
    "per-class": ["loading.sampler=per-class", "loading.max_grains=30000", "specimen.nx=8",
                  "specimen.ny=8"],
    "periodic": ["specimen.boundary=periodic", "loading.sigma_max=2.5"],
    "weibull": ["breakage.rule=weibull", "loading.sigma_max=2.5"],
    "epstein": ["breakage.rule=epstein", "loading.max_grains=5000"],
    "palmer": ["breakage.rule=palmer-sanderson", "loading.max_grains=5000"],
    "sammis": ["breakage.rule=sammis", "loading.sigma_max=2.5"],
    "3d": ["specimen.dim=3", "specimen.nx=2", "specimen.ny=2", "specimen.nz=2",
           "material.a=2", "loading.max_grains=4000"],
    "3d-periodic": ["specimen.dim=3", "specimen.nx=2", "specimen.ny=2", "specimen.nz=2",
                    "specimen.boundary=periodic", "loading.max_grains=3000"],
    "3d-quenched": ["specimen.dim=3", "specimen.nx=2", "specimen.ny=2", "specimen.nz=2",
                    "loading.scheme=quenched", "loading.max_grains=3000"],
    "3d-sammis": ["specimen.dim=3", "specimen.nx=2", "specimen.ny=2", "specimen.nz=2",
                  "breakage.rule=sammis", "loading.max_grains=3000"],
    "3d-epstein": ["specimen.dim=3", "specimen.nx=2", "specimen.ny=2", "specimen.nz=2",
                   "breakage.rule=epstein", "loading.max_grains=3000"],
}
LARGE = {
    "large-per-grain": ["specimen.nx=20", "specimen.ny=20", "loading.max_grains=300000",
                        "output.geometry=false"],
    "large-per-class": ["specimen.nx=20", "specimen.ny=20", "loading.max_grains=300000",
                        "loading.sampler=per-class", "output.geometry=false"],
    "large-3d": ["specimen.dim=3", "specimen.nx=4", "specimen.ny=4", "specimen.nz=4",
                 "material.a=2", "loading.max_grains=150000", "output.geometry=false"],
}
EXPORTS2 = ["vtu", "png", "svg", "msh", "stl"]
EXPORTS3 = ["vtu", "stl", "ply", "png"]


def _sh(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "trisplit", *args], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


_STAMPS = ("run_id", "voids_ratio_negative_from")


def _content(p: Path, without_stamps: bool, npz_arrays: bool = False) -> bytes:
    if p.suffix == ".npz" and (npz_arrays or without_stamps):
        import numpy as np

        with zipfile.ZipFile(p) as z:
            arrays = {n: np.load(io.BytesIO(z.read(n))) for n in sorted(z.namelist())}
        return b"".join(n.encode() + str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()
                        for n, a in arrays.items() if not (without_stamps and n == "run_id.npy"))
    if not without_stamps:
        return p.read_bytes()
    if p.name == "summary.json":
        summary = {k: v for k, v in json.loads(p.read_text()).items() if k not in _STAMPS}
        return json.dumps(summary, sort_keys=True).encode()
    return p.read_bytes()


def digest(name: str, keys: list[str], root: Path, exports: bool,
           without_stamps: bool = False, npz_arrays: bool = False) -> list[str]:
    out = root / name
    three = "specimen.dim=3" in keys
    sets = [a for k in keys for a in ("--set", k)]
    _sh("run", "--out", str(out), "--seed", "7", *sets)
    _sh("figures", str(out))
    if exports:
        for fmt in EXPORTS3 if three else EXPORTS2:
            _sh("export", str(out), "--format", fmt)
    lines = []
    for p in sorted(out.rglob("*")):
        if p.is_file() and p.name != "timing.json" and ".trisplit" not in p.name:
            h = hashlib.sha256(_content(p, without_stamps, npz_arrays)).hexdigest()[:16]
            lines.append(f"{name}  {p.relative_to(out)}  {h}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the small scenes only")
    ap.add_argument("--no-exports", action="store_true", help="the run directories only")
    ap.add_argument("--only", default="", help="scenes whose name starts with this")
    ap.add_argument("--without-stamps", action="store_true",
                    help="npz arrays and summary.json without the run id stamps")
    ap.add_argument("--npz-arrays", action="store_true",
                    help="npz files array by array (stamps kept), not as zip bytes")
    args = ap.parse_args()
    scenes = SMALL if args.quick else {**SMALL, **LARGE}
    scenes = {k: v for k, v in scenes.items() if k.startswith(args.only)}
    with tempfile.TemporaryDirectory() as tmp:
        for name, keys in scenes.items():
            small = name in SMALL
            for line in digest(name, keys, Path(tmp), small and not args.no_exports,
                               args.without_stamps, args.npz_arrays):
                print(line, flush=True)


if __name__ == "__main__":
    main()
