"""notebooks/per_agent_rewards.ipynb runs top to bottom on a tiny real run; git holds it
without outputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import REPO

from marl_uav.training.config import compose_config
from marl_uav.training.trainer import train

NOTEBOOK = REPO / "notebooks" / "per_agent_rewards.ipynb"
TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]


def _assert_stripped(nb: nbformat.NotebookNode, where: str) -> None:
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{where}: cell {i} has outputs"
            assert cell.execution_count is None, f"{where}: cell {i} has an execution count"


def test_notebook_in_git_has_no_outputs():
    _assert_stripped(nbformat.read(NOTEBOOK, as_version=4), str(NOTEBOOK))
    rel = NOTEBOOK.relative_to(REPO).as_posix()
    staged = subprocess.run(
        ["git", "show", f":{rel}"], cwd=REPO, capture_output=True, text=True, check=False
    )
    if staged.returncode == 0:  # tracked: the version in git's index too
        _assert_stripped(nbformat.reads(staged.stdout, as_version=4), f"git index:{rel}")


@pytest.fixture
def kernel_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A kernelspec running this interpreter (the venv's), found through JUPYTER_PATH."""
    from ipykernel.kernelspec import install

    prefix = tmp_path / "jupyter"
    name = "marl-uav-test"
    spec_dir = Path(install(kernel_name=name, prefix=str(prefix)))
    assert json.loads((spec_dir / "kernel.json").read_text())["argv"][0] == sys.executable
    monkeypatch.setenv("JUPYTER_PATH", str(prefix / "share" / "jupyter"))
    return name


def test_notebook_runs_on_a_tiny_run(tmp_path, kernel_name, monkeypatch):
    from nbclient import NotebookClient

    run_dir = tmp_path / "run"
    train(compose_config(TINY), run_dir)
    assert (run_dir / "checkpoints" / "last.pt").exists()
    monkeypatch.setenv("MARL_UAV_RUN_DIR", str(run_dir))
    monkeypatch.delenv("MARL_UAV_METHOD", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")  # %matplotlib inline still sets the inline one

    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        nb,
        kernel_name=kernel_name,
        timeout=180,
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell

    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 2, "the training overview and the trajectory figures"
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert str(run_dir) in text and "sac_tla" in text
