"""The wheel carries ``conf/``: installed apart from the checkout, ``parallel_env`` and the
console scripts run from another directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import CONF, REPO

from marl_uav.training.checkpoint import load_checkpoint

pytestmark = pytest.mark.slow

PROBE = """
import json
import marl_uav
from marl_uav.core.config import conf_dir
from marl_uav.envs import parallel_env

env = parallel_env("paper")
obs, _ = env.reset(seed=0)
print(json.dumps({
    "package": marl_uav.__file__,
    "conf": str(conf_dir()),
    "obs_shape": list(obs["uav_0"].shape),
}))
"""


def run(cmd: list[str], **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kwargs)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_installed_wheel_runs_without_the_checkout(tmp_path):
    pytest.importorskip("hatchling", reason="the build backend comes with pip install -e '.[dev]'")
    tmp_path = tmp_path.resolve()
    wheels, site, work, train_dir = (tmp_path / name for name in ("wheels", "site", "work", "run"))
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "-q"]
    run([*pip, "wheel", "--no-deps", "--no-build-isolation", str(REPO), "-w", str(wheels)])
    (wheel,) = wheels.glob("marl_uav-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        packaged = {name for name in archive.namelist() if name.startswith("marl_uav/conf/")}
    expected = {f"marl_uav/conf/{p.relative_to(CONF).as_posix()}" for p in CONF.rglob("*.yaml")}
    assert packaged == expected

    # --target, not a venv: the dependencies stay those installed here, the package is the
    # wheel's (first on PYTHONPATH, ahead of an editable install), the directory is not the repo.
    run([*pip, "install", "--no-deps", "--no-index", "--target", str(site), str(wheel)])
    env = {**os.environ, "PYTHONPATH": str(site), "PYTHONNOUSERSITE": "1", "OMP_NUM_THREADS": "1"}
    probe_out = run([sys.executable, "-c", PROBE], cwd=work, env=env).stdout
    probe = json.loads(probe_out.splitlines()[-1])
    assert Path(probe["package"]).is_relative_to(site), probe
    assert Path(probe["conf"]) == site / "marl_uav" / "conf"
    assert probe["obs_shape"] == [188]

    train = [str(site / "bin" / "marl-uav-train"), "scenario=small", "trainer=tiny"]
    run([*train, "device=cpu", "env.num_envs=4", f"hydra.run.dir={train_dir}"], cwd=work, env=env)
    assert (train_dir / "metrics.csv").exists()
    assert load_checkpoint(train_dir)["frames"] == 800  # a real checkpoint loads safely
    eval_dir = tmp_path / "eval"
    evaluate = [str(site / "bin" / "marl-uav-evaluate"), f"checkpoint={train_dir}", "episodes=1"]
    run([*evaluate, "gif=false", "device=cpu", f"hydra.run.dir={eval_dir}"], cwd=work, env=env)
    assert (eval_dir / "evaluation.json").exists()
    assert list(work.iterdir()) == []  # nothing written beside the caller
