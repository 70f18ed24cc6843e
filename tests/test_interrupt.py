"""Issue 26, item 5: Ctrl-C or SIGTERM during `trisplit run` writes a checkpoint, says how to resume."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import slow_but
from trisplit.cli.main import main
from trisplit.io import checkpoint

SCENES = {
    2: ["--set", "loading.sigma_max=1.6", "--set", "loading.max_grains=3000",
        "--set", "loading.max_increments=60"],
    3: ["--set", "specimen.dim=3", "--set", "specimen.nx=2", "--set", "specimen.ny=1",
        "--set", "specimen.nz=1", "--set", "loading.sigma_max=1.6", "--set", "loading.max_increments=60"],
}
NO_CHECKPOINTS = ["--set", "output.checkpoint_every=0", "--set", "output.checkpoint_seconds=0", "--quiet"]


def _tree(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


CASES = [(2, signal.SIGINT), (3, signal.SIGTERM), (2, signal.SIGTERM), (3, signal.SIGINT)]


@pytest.mark.parametrize(("dim", "sig"), slow_but(CASES, CASES[0], CASES[1], unpack=True))
def test_a_signal_mid_run_writes_a_checkpoint_says_how_to_resume_and_resume_gives_the_same_bytes(
        tmp_path, dim, sig):
    args = [*SCENES[dim], *NO_CHECKPOINTS]
    ref, cut, marker = tmp_path / "ref", tmp_path / "cut", tmp_path / "at3"
    assert main(["run", "--out", str(ref), *args]) == 0
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name("signal_after.py")), str(marker),
                             "run", "--out", str(cut), *args], env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert marker.exists(), "the run must reach its third increment"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig  # 130 for SIGINT, 143 for SIGTERM
    lines = err.strip().splitlines()
    assert "writing a checkpoint" in lines[0]
    assert f"continue with: trisplit run --resume {str(cut)!r}" in lines[-1] and len(lines) == 2
    assert not (cut / "summary.json").exists()
    assert checkpoint.exists(cut / checkpoint.CHECKPOINT)
    assert int(lines[-1].split("after increment ")[1].split(":")[0]) >= 3
    assert main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert _tree(cut) == _tree(ref)


def test_resume_without_a_checkpoint_says_it_starts_over(tmp_path, capsys):
    run = tmp_path / "r"
    args = ["--set", "specimen.nx=2", "--set", "specimen.ny=2", "--set", "loading.sigma_max=1.2", "--quiet"]
    assert main(["run", "--out", str(run), *args]) == 0
    (run / "summary.json").unlink()  # unfinished, and no checkpoint: what a run killed early leaves
    capsys.readouterr()
    assert main(["run", "--resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no checkpoint, so the run starts over" in err
