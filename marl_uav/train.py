"""``python -m marl_uav.train [overrides]`` (or ``marl-uav-train``): the training app.

A thin entry point: the app is ``marl_uav.experiments.train``. Importing it imports neither
torch nor TorchRL, so ``--help`` answers in about a second.
"""

from __future__ import annotations

from marl_uav.experiments.train import app, main

__all__ = ["app", "main"]

if __name__ == "__main__":
    main()
