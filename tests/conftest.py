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
