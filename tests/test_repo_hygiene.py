"""Results stay data: what git tracks is summaries, tables, figures and small policy exports.

No training state (checkpoints with optimiser or replay state, mid-run snapshots) is
committed, no tracked file is over 2 MiB, the policy exports stay under 20 MB in all, no
committed file carries one machine's absolute paths, and the docs site leaves raw run
folders out. ``make test`` runs this with the rest of the suite.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pathspec
import pytest
import torch
import yaml
from conftest import REPO

from marl_uav.training.checkpoint import EXPORT_DIR, is_policy_export

MAX_FILE_BYTES = 2 * 1024 * 1024
MAX_EXPORT_BYTES = 20 * 1000 * 1000
# torch files by suffix: every tracked one must be a policy export in EXPORT_DIR
TORCH_SUFFIXES = {".pt", ".pth", ".ckpt", ".tar"}
# what a training checkpoint holds besides the policy
TRAINING_STATE_KEYS = {"optimizer", "rng", "algorithm", "buffer", "replay_buffer", "next_ckpt"}
# a machine's home or work folders (the prefixes the development machines used)
MACHINE_PATH = re.compile(r"(?<![\w.~$])/(?:work|root|home|Users)/[\w.-]")

pytestmark = pytest.mark.skipif(
    shutil.which("git") is None or not (REPO / ".git").exists(), reason="needs a git checkout"
)


def tracked_files() -> list[Path]:
    """The files git tracks that exist in the work tree (a removal not committed yet is out)."""
    out = subprocess.run(
        ["git", "-C", str(REPO), "ls-files", "-z"], capture_output=True, check=True
    ).stdout.decode()
    return [REPO / name for name in out.split("\0") if name and (REPO / name).is_file()]


def test_no_tracked_file_is_over_2_mib():
    big = {
        str(p.relative_to(REPO)): p.stat().st_size
        for p in tracked_files()
        if p.stat().st_size > MAX_FILE_BYTES
    }
    assert not big, f"tracked files over {MAX_FILE_BYTES:,} bytes: {big}"


def test_tracked_torch_files_are_policy_exports_only():
    torch_files = [p for p in tracked_files() if p.suffix in TORCH_SUFFIXES]
    wrong = []
    for path in torch_files:
        name = str(path.relative_to(REPO))
        if path.parent != EXPORT_DIR:
            wrong.append(f"{name}: outside {EXPORT_DIR.relative_to(REPO)}")
            continue
        state = torch.load(path, map_location="cpu", weights_only=True)
        if not is_policy_export(state):
            wrong.append(f"{name}: not a policy export")
        elif TRAINING_STATE_KEYS & set(state):
            wrong.append(f"{name}: holds training state {sorted(TRAINING_STATE_KEYS & set(state))}")
    assert not wrong, wrong


def test_no_training_run_state_is_tracked():
    """Checkpoint folders, replay buffers and mid-run snapshots are never results."""
    pattern = re.compile(r"(^|/)(checkpoints|replay_buffer|buffers?)/|\.(tmp|ckpt)$")
    found = [str(p.relative_to(REPO)) for p in tracked_files()]
    assert not [name for name in found if pattern.search(name)]


def test_policy_exports_fit_the_budget_and_exist():
    exports = sorted(EXPORT_DIR.glob("*.pt"))
    assert exports, f"no policy exports in {EXPORT_DIR}"
    total = sum(p.stat().st_size for p in exports)
    assert total <= MAX_EXPORT_BYTES, f"policy exports take {total:,} bytes"


def test_no_absolute_machine_paths_in_tracked_files():
    hits = []
    for path in tracked_files():
        data = path.read_bytes()
        if b"\0" in data[:8192]:  # binary (figures, exports)
            continue
        for number, line in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
            if MACHINE_PATH.search(line):
                hits.append(f"{path.relative_to(REPO)}:{number}: {line.strip()[:100]}")
    assert not hits, "absolute machine paths:\n" + "\n".join(hits[:30])


def test_machine_path_pattern_catches_what_it_should():
    # Built from pieces: this file is tracked too, and its own check reads it.
    for top in ("work", "root", "home"):
        assert MACHINE_PATH.search(f"tree is /{top}/sweep_layouts"), top
        assert MACHINE_PATH.search(f'"/{top}/someone/x.pt"'), top
    assert not MACHINE_PATH.search("docs/results/work/x and ~/home/x and $HOME/work/x")


def test_docs_site_leaves_raw_run_folders_out():
    """Every folder under docs/ that holds a run (config.yaml + metrics.csv) is excluded."""
    config = yaml.safe_load((REPO / "mkdocs.yml").read_text())
    spec = pathspec.GitIgnoreSpec.from_lines(str(config.get("exclude_docs", "")).splitlines())
    docs = REPO / "docs"
    runs = {p.parent for p in docs.rglob("metrics.csv") if (p.parent / "config.yaml").exists()}
    assert runs, "no run folders under docs/ (the check would pass vacuously)"
    for run in runs:
        relative = run.relative_to(docs).as_posix()
        assert spec.match_file(f"{relative}/metrics.csv"), f"docs/{relative} is not excluded"
        assert spec.match_file(f"{relative}/config.yaml"), f"docs/{relative} is not excluded"


def test_only_the_convert_path_loads_with_weights_only_false():
    """``python -m marl_uav.training.checkpoint convert --unsafe`` is the one opt-out."""
    opt_out = "weights_only=" + "False"  # built from pieces: this file is scanned too
    found = [
        str(p.relative_to(REPO))
        for p in tracked_files()
        if p.suffix == ".py" and opt_out in p.read_text()
    ]
    assert found == ["marl_uav/training/checkpoint.py"], found
    source = (REPO / "marl_uav" / "training" / "checkpoint.py").read_text()
    calls = [line for line in source.splitlines() if f"load(path, {opt_out})" in line]
    assert len(calls) == 1 and "_torch_load" in calls[0]  # convert_checkpoint's --unsafe


def test_code_is_formatted_without_opt_outs():
    # ruff format --check runs in make test; an opt-out marker would hide a statement from it.
    marker = "fmt: " + "skip"  # built from pieces: this file is scanned too
    hits = [
        f"{path.relative_to(REPO)}:{number}"
        for path in tracked_files()
        if path.suffix == ".py"
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if marker in line or "fmt: " + "off" in line
    ]
    assert not hits, f"formatter opt-outs: {hits}"
