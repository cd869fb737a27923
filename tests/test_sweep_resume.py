"""A killed Hydra sweep picks up where it was: finished jobs untouched, interrupted ones
resumed from their checkpoint, raised budgets continue finished jobs.

Run through the joblib launcher and through submitit's local launcher (the code path of
``hydra/launcher=slurm``), each killed with SIGKILL on its whole process group.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import REPO

pytestmark = pytest.mark.slow

GRID = ["algorithm=greedy,sac", "seed=0"]
COMMON = [
    "scenario=small",
    "trainer=tiny",
    "device=cpu",
    "env.num_envs=4",
    "trainer.total_frames=6000",
    "trainer.checkpoint_every_frames=400",
    "hydra.sweep.subdir=${algorithm.name}_seed${seed}",
]
LAUNCHERS = {
    "joblib": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=1"],
    "submitit_local": ["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"],
}


def sweep(sweep_dir: Path, launcher: str, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [
        sys.executable,
        "-m",
        "marl_uav.train",
        "-m",
        *GRID,
        *COMMON,
        *LAUNCHERS[launcher],
        f"hydra.sweep.dir={sweep_dir}",
        *extra,
    ]
    return subprocess.Popen(
        cmd,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # one process group: the launcher's workers die with it
    )


def snapshot(run_dir: Path) -> dict[str, tuple[int, bytes]]:
    """Every file of a run with its mtime, the first launch's ``.hydra/`` record included."""
    files = [p for p in run_dir.rglob("*") if p.is_file() and p.suffix != ".log"]
    # Hydra's job log is appended to; a relaunch writes its record beside the first one.
    files = [p for p in files if not any(part.startswith("relaunch-") for part in p.parts)]
    return {str(p.relative_to(run_dir)): (p.stat().st_mtime_ns, p.read_bytes()) for p in files}


def frames_column(path: Path) -> list[int]:
    with open(path, newline="") as f:
        return [int(float(r["frames"])) for r in csv.DictReader(f)]


@pytest.mark.parametrize("launcher", sorted(LAUNCHERS))
def test_killed_sweep_resumes_and_skips_finished_jobs(tmp_path, launcher):
    greedy, sac = tmp_path / "greedy_seed0", tmp_path / "sac_seed0"
    ckpt = sac / "checkpoints" / "last.pt"
    proc = sweep(tmp_path, launcher)
    deadline = time.time() + 300
    # Kill once the heuristic job is done and the learner has a checkpoint mid-run.
    while time.time() < deadline and proc.poll() is None:
        if (greedy / "evaluation.json").exists() and ckpt.exists():
            break
        time.sleep(0.05)  # polling the files' state, not waiting for a time
    assert proc.poll() is None, proc.communicate()[0].decode()[-3000:]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = torch.load(ckpt, weights_only=True)
    assert 0 < killed["frames"] < 6000
    assert not (sac / "evaluation.json").exists()
    before = snapshot(greedy)

    resumed = sweep(tmp_path, launcher, "resume=true")
    out, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, out.decode()[-3000:]
    assert snapshot(greedy) == before  # the finished job: not run again, files untouched
    relaunches = sorted((greedy / ".hydra").glob("relaunch-*/overrides.yaml"))
    assert len(relaunches) == 1 and "resume=true" in relaunches[0].read_text().lower()
    final = torch.load(ckpt, weights_only=True)
    assert final["frames"] >= 6000
    assert final["algorithm"]["updates"] > killed["algorithm"]["updates"]
    frames = frames_column(sac / "metrics.csv")
    assert frames == sorted(set(frames)) and frames[-1] >= 6000  # no row twice
    git = json.loads((sac / "git.json").read_text())
    assert len(git["resumes"]) == 1 and git["resumes"][0]["frames"] == killed["frames"]

    if launcher != "joblib":
        return
    # The same sweep with a raised budget continues the finished learner, not the heuristic.
    before = snapshot(greedy)
    raised = sweep(tmp_path, launcher, "resume=true", "trainer.total_frames=6400")
    out, _ = raised.communicate(timeout=600)
    assert raised.returncode == 0, out.decode()[-3000:]
    assert snapshot(greedy) == before
    assert torch.load(ckpt, weights_only=True)["frames"] >= 6400
    assert frames_column(sac / "metrics.csv")[-1] >= 6400
