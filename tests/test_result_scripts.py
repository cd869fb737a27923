"""The tuning journal's shell scripts (docs/results/ppo_tuning) stay runnable: they run for
hours and are not run here; what can break silently is their syntax."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
SCRIPTS = sorted(RESULTS.rglob("*.sh"))

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def test_the_scripts_are_the_tuning_stages():
    """The long sweeps run through marl_uav.results.reproduce, not scripts of their own."""
    assert [str(p.relative_to(RESULTS)) for p in SCRIPTS] == [
        "ppo_tuning/stage2.sh",
        "ppo_tuning/stage3.sh",
    ]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: str(path.relative_to(RESULTS)))
def test_script_parses(script):
    result = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
