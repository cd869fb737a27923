"""Shared test set-up: one intra-op thread per test process.

The suite runs under pytest-xdist on 2 cores; two processes each spinning two OpenMP
threads oversubscribe the machine and make small-tensor code 10-100x slower.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)
os.environ.setdefault("MPLBACKEND", "Agg")
warnings.filterwarnings("ignore", message=".*PettingZoo in TorchRL is tested.*")

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"


@pytest.fixture(scope="session")
def conf_dir() -> Path:
    return CONF


def evaluate_run(run_dir: Path, out_dir: Path) -> dict:
    """``marl_uav.evaluate checkpoint=RUN`` on the run's own final-evaluation episodes,
    checked so that a broken run fails, not only a missing number.

    The result must name the run's algorithm, frames and checkpoint and the episodes and
    seed asked for; every metric is finite and within what the model allows (AoI between 0
    and (T + 1) / 2, the value when no SN is ever served; shares in [0, 1]; energy > 0, the
    UAVs' sum); and it equals the run's ``evaluation.json``: the checkpoint holds the policy
    that the run scored, and loading it gives the same numbers on the same episodes.
    """
    import json
    import math

    from marl_uav.experiments.evaluate import run_evaluation
    from marl_uav.training.checkpoint import load_checkpoint
    from marl_uav.training.config import compose_config

    checkpoint = load_checkpoint(run_dir)
    config = checkpoint["config"]
    trainer, scenario = config["trainer"], config["scenario"]
    episodes, seed = trainer["final_eval_episodes"], trainer["final_eval_seed"]
    overrides = [f"checkpoint={run_dir}", f"episodes={episodes}", f"seed={seed}", "gif=false"]
    result = run_evaluation(compose_config(overrides, "evaluate"), out_dir, overrides)
    assert result["algorithm"] == config["algorithm"]["name"]
    assert result["checkpoint"] == str(run_dir / "checkpoints" / "last.pt")
    assert result["frames"] == checkpoint["frames"] >= trainer["total_frames"]
    assert result["episodes"] == episodes and result["seed"] == seed
    assert result["scenario_config"] == scenario
    metrics = {k: v for k, v in result.items() if isinstance(v, float)}
    assert metrics and all(math.isfinite(v) for v in metrics.values()), metrics
    assert 0 <= result["time_avg_aoi"] <= (scenario["episode_length"] + 1) / 2
    shares = ("q_fraction", "coverage", "collision_rate", "out_of_bounds_rate")
    assert all(0 <= result[k] <= 1 for k in shares), {k: result[k] for k in shares}
    per_uav = [result[f"energy_kj_uav_{j}"] for j in range(scenario["n_uav"])]
    assert result["energy_kj"] > 0 and math.isclose(sum(per_uav), result["energy_kj"], rel_tol=1e-5)
    own = json.loads((run_dir / "evaluation.json").read_text())
    assert {k: result[k] for k in own} == own
    return result
