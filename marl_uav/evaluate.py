"""``python -m marl_uav.evaluate [overrides]`` (or ``marl-uav-evaluate``): the evaluation app.

A thin entry point: the app is ``marl_uav.experiments.evaluate``.
"""

from __future__ import annotations

from marl_uav.experiments.evaluate import app, main

__all__ = ["app", "main"]

if __name__ == "__main__":
    main()
