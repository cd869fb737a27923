"""Hydra entry point: ``python -m marl_uav.train [overrides]`` (or ``marl-uav-train``).

Examples::

    python -m marl_uav.train                                   # SAC-TLA, paper scenario
    python -m marl_uav.train algorithm=sac scenario=small trainer.total_frames=20000
    python -m marl_uav.train model.window=1 model.attention=false   # ablations
    python -m marl_uav.train resume=true hydra.run.dir=outputs/<date>/<time>
    python -m marl_uav.train --help                            # groups, options, common keys
    python -m marl_uav.train plugins=[my_pkg.redq] algorithm=redq   # an outside algorithm

Importing this module imports neither torch nor TorchRL: ``--help`` and a mistyped group
option (``marl_uav.console.cli``) are answered before the schemas are registered.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from marl_uav.console.cli import handle_command_line, one_line_errors
from marl_uav.paths import conf_dir


# An absolute path: the console script imports this module instead of running it as a file.
@hydra.main(config_path=str(conf_dir()), config_name="config", version_base="1.3")
def app(cfg: DictConfig) -> float:
    """The Hydra app: train with the composed ``cfg`` in Hydra's run directory."""
    from marl_uav.training.trainer import train

    hydra_cfg = HydraConfig.get()
    with one_line_errors("train"):
        metrics = train(
            cfg,
            Path(hydra_cfg.runtime.output_dir),
            overrides=list(hydra_cfg.overrides.task),
            # In a sweep, resume=true starts the jobs that never ran.
            start_if_missing=hydra_cfg.mode == RunMode.MULTIRUN,
        )
    # The returned value is what Hydra sweepers optimise.
    return float(metrics.get("time_avg_aoi", float("nan")))


def main() -> None:
    """``python -m marl_uav.train``: the curated ``--help``, the checks, then the Hydra app."""
    if handle_command_line("train"):
        return
    from marl_uav.training.config import register_configs

    register_configs()
    app()


if __name__ == "__main__":
    main()
