"""The scripts that run and snapshot the long sweeps (docs/results/) stay runnable.

They run for hours on the development machine and are not run here; what can break
silently is their syntax, a script the queue calls that is gone, and the snapshot step
that every session ends with.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
SCRIPTS = sorted(RESULTS.rglob("*.sh"))

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def test_there_are_scripts():
    names = {path.name for path in SCRIPTS}
    assert {"run_queue.sh", "run_pinned.sh", "run_standard.sh", "run_bench.sh"} <= names


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: str(path.relative_to(RESULTS)))
def test_script_parses(script):
    result = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_queue_calls_only_scripts_that_exist():
    queue = (RESULTS / "run_queue.sh").read_text()
    called = re.findall(r'"\$HERE/([\w/.-]+\.sh)"', queue)
    called += re.findall(r"\b((?:standard|ppo|layouts|generalisation)/run_\w+\.sh)\b", queue)
    assert called, "the queue calls no script"
    for relative in set(called):
        assert (RESULTS / relative).is_file(), relative


def test_snapshot_without_sweeps_changes_nothing(tmp_path):
    before = {path: path.stat().st_mtime_ns for path in RESULTS.rglob("*") if path.is_file()}
    result = subprocess.run(
        ["bash", str(RESULTS / "run_queue.sh"), "snapshot"],
        env={"PATH": "/usr/bin:/bin", "SWEEPS": str(tmp_path / "sweeps")},
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    after = {path: path.stat().st_mtime_ns for path in RESULTS.rglob("*") if path.is_file()}
    assert after == before
