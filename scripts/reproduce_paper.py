"""Reproduce the paper: ``python scripts/reproduce_paper.py [--seeds N] [--out DIR] [--quick]``.

A thin wrapper around :func:`trisplit.studies.reproduce.reproduce` (the same as
``trisplit reproduce``); by default it writes into the repository's
``assets/`` (``assets/reproduction.md``, ``assets/figures/``).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from trisplit.cli.main import main  # noqa: E402

if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--out" not in argv:
        argv += ["--out", str(ROOT / "assets")]
    sys.exit(main(["reproduce", *argv]))
