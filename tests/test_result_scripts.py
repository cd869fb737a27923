"""The one command that runs and snapshots the long sweeps (``docs/results/reproduce.sh``)
stays runnable.

It runs for hours and is not run here; what can break silently is its syntax, a sweep or
export it names that is gone, and the snapshot step that every session ends with.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
SCRIPT = RESULTS / "reproduce.sh"
SCRIPTS = sorted(RESULTS.rglob("*.sh"))

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: str(path.relative_to(RESULTS)))
def test_script_parses(script):
    result = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_one_command_runs_every_sweep():
    """The old per-sweep scripts are gone; reproduce.sh knows the four sweeps."""
    assert [p.name for p in SCRIPTS if p.parent in (RESULTS, RESULTS / "generalisation")] == [
        "reproduce.sh"
    ]
    text = SCRIPT.read_text()
    order = re.search(r"ORDER=\(([^)]*)\)", text).group(1).split()
    assert order == ["paper_figs", "ppo", "ablations", "layouts"]
    for name in order:
        assert re.search(rf"\[{name}\]=\"[0-9a-f]{{7,40}}\|", text), name


def test_snapshot_folders_and_exports_exist():
    """Each sweep's snapshot folder and each export's source run is committed."""
    text = SCRIPT.read_text()
    for folder in re.findall(r'^\s+\[\w+\]="[0-9a-f]+\|[^|]*\|([\w/]+)"$', text, re.MULTILINE):
        assert (RESULTS / folder).is_dir(), folder
    exports = dict(re.findall(r"^\s+\[(\w+)\]=(\w+/\w+)$", text, re.MULTILINE))
    assert exports and all((RESULTS / "policies" / f"{n}.pt").exists() for n in exports)


def test_snapshot_without_sweeps_changes_nothing(tmp_path):
    before = {path: path.stat().st_mtime_ns for path in RESULTS.rglob("*") if path.is_file()}
    result = subprocess.run(
        ["bash", str(SCRIPT), "snapshot"],
        env={"PATH": "/usr/bin:/bin", "SWEEPS": str(tmp_path / "sweeps")},
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    after = {path: path.stat().st_mtime_ns for path in RESULTS.rglob("*") if path.is_file()}
    assert after == before


def test_an_unknown_step_prints_the_usage():
    result = subprocess.run(["bash", str(SCRIPT), "nope"], capture_output=True, text=True)
    assert result.returncode == 2 and "reproduce.sh snapshot" in result.stderr
