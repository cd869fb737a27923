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


def compose(overrides: list[str], config_name: str = "config"):
    """The Hydra config of ``marl_uav.train`` with ``overrides``, composed in-process."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from marl_uav.training.config import register_configs

    register_configs()
    with initialize_config_dir(str(CONF), version_base="1.3"):
        return hydra_compose(config_name, overrides=overrides)
