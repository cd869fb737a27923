"""The training loop: env, algorithm, collector, loop, evaluation, logging, checkpoints.

``train(cfg, run_dir)`` reads top to bottom. Frames count env steps of all environments
together (each holds every UAV); agent-transitions are frames times ``n_uav``.
"""

from __future__ import annotations

import json
import math
import random
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import Compose, EnvBase, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import get_logger

from marl_uav.algorithms import get_algorithm
from marl_uav.algorithms.base import Algorithm
from marl_uav.core.simulator import Simulator
from marl_uav.envs import make_torchrl_env
from marl_uav.envs.keys import REWARD, ROOT_DONE
from marl_uav.envs.window import window_transform
from marl_uav.evaluation import run_episodes, summarize
from marl_uav.training.checkpoint import (
    CHECKPOINT_DIR,
    LAST,
    MetricsCSV,
    atomic_torch_save,
    find_checkpoint,
    load_checkpoint,
    rng_state,
    set_rng_state,
)
from marl_uav.training.config import Settings, resolve_compile, validate_config

SAVED_CONFIG = "config.yaml"
# Keys the command line may change when resuming (the saved config wins for the rest).
RESUME_OVERRIDES = (
    "trainer.total_frames",
    "trainer.max_wall_seconds",
    "trainer.progress",
    "device",
)
EVALUATION = "evaluation.json"
GIT = "git.json"


def make_train_env(settings: Settings, num_envs: int | None = None) -> EnvBase:
    """The training env: the scenario's TorchRL env with a step counter and, for a temporal
    model, the observation window (``marl_uav.envs.window``)."""
    base = make_torchrl_env(
        settings.scenario,
        num_envs=num_envs or settings.env.num_envs,
        backend=settings.env.backend,
        device=settings.device,
    )
    transforms = [StepCounter()]
    if settings.model.encoder == "tla":
        transforms.append(window_transform(settings.model.window))
    return TransformedEnv(base, Compose(*transforms))


def build_algorithm(settings: Settings, env: EnvBase | None = None) -> Algorithm:
    env = env if env is not None else make_train_env(settings, num_envs=1)
    settings.algorithm.compile = resolve_compile(settings)
    spec = get_algorithm(settings.algorithm.name)
    algo = spec.builder(settings.algorithm, settings.model, settings.scenario, env, settings.device)
    algo.seed = settings.seed
    return algo


def evaluate_policy(
    algo: Algorithm, settings: Settings, episodes: int, seed: int
) -> dict[str, float]:
    """Deterministic episodes on fixed seeds, with the metrics of ``marl_uav.evaluation``."""
    sim = Simulator(settings.scenario, num_envs=episodes, device=settings.device, seed=seed)
    return summarize(run_episodes(algo.evaluation_policy(deterministic=True), sim))


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002  user code (and old libraries) may use the global RNG
    torch.manual_seed(seed)


def _episode_returns(
    batch: TensorDictBase, running: torch.Tensor
) -> tuple[list[float], torch.Tensor]:
    """Finished training episodes' mean agent return; ``running`` carries partial sums."""
    rewards = batch.get(("next", *REWARD)).squeeze(-1).sum(-1)  # (envs, T)
    done = batch.get(("next", ROOT_DONE)).squeeze(-1)
    finished = []
    for t in range(rewards.shape[1]):
        running = running + rewards[:, t]
        if done[:, t].any():
            finished += (running[done[:, t]] / batch.get(("next", *REWARD)).shape[-2]).tolist()
            running = torch.where(done[:, t], 0.0, running)
    return finished, running


def override_keys(overrides: list[str] | None) -> set[str]:
    """The dotted keys that command-line overrides (``key=value``, ``+key=``, ``++key=``) set."""
    keys = set()
    for item in overrides or []:
        key = item.split("=", 1)[0].lstrip("+~")
        keys.add(key)
    return keys


def _load_settings(
    cfg: DictConfig, run_dir: Path, overrides: list[str] | None, start_if_missing: bool
) -> tuple[DictConfig, dict[str, Any] | None]:
    """On resume, the run's saved config wins; of ``RESUME_OVERRIDES`` only the keys given
    on the command line (``overrides``) replace the saved values (a raised budget)."""
    checkpoint = None
    if cfg.get("checkpoint"):
        checkpoint = load_checkpoint(cfg.checkpoint)
    elif cfg.get("resume"):
        path = find_checkpoint(run_dir)
        if path is not None:
            checkpoint = load_checkpoint(path)
        elif not start_if_missing:
            raise FileNotFoundError(
                f"resume=true but {run_dir / CHECKPOINT_DIR / LAST} does not exist; "
                "pass hydra.run.dir=<the run's directory> or checkpoint=PATH"
            )
    if checkpoint is not None:
        saved = OmegaConf.create(checkpoint["config"])
        given = override_keys(overrides)
        for key in RESUME_OVERRIDES:
            if key in given:
                OmegaConf.update(saved, key, OmegaConf.select(cfg, key), merge=False)
        cfg = saved
    return cfg, checkpoint


def git_provenance() -> dict[str, Any]:
    """The code's git commit and whether the work tree had changes (None outside a checkout)."""
    import subprocess

    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
            check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(status.strip())}


def _record_provenance(run_dir: Path, frames: int) -> None:
    """``git.json``: the commit that started the run, and each commit that resumed it."""
    path = run_dir / GIT
    info = json.loads(path.read_text()) if path.exists() else None
    current = {**git_provenance(), "frames": frames}
    if info is None:
        info = {**current, "resumes": []}
    else:
        info.setdefault("resumes", []).append(current)
    path.write_text(json.dumps(info, indent=2))


def _finished(run_dir: Path, checkpoint: dict[str, Any] | None, total_frames: int) -> bool:
    """A run that reached its budget and wrote its final evaluation (nothing left to do)."""
    if not (run_dir / EVALUATION).exists():
        return False
    return checkpoint is None or checkpoint["frames"] >= total_frames


def train(
    cfg: DictConfig | dict[str, Any],
    run_dir: str | Path,
    overrides: list[str] | None = None,
    start_if_missing: bool = False,
) -> dict[str, float]:
    """Train with the composed Hydra ``cfg``, writing everything into ``run_dir``.

    Args:
        cfg: the composed config.
        run_dir: the run's directory.
        overrides: the command line's overrides (``HydraConfig.get().overrides.task``): on
            resume, only ``RESUME_OVERRIDES`` keys named here replace the saved config's.
        start_if_missing: with ``resume=true`` and no checkpoint, start a new run instead of
            failing (a sweep job that never started).

    Returns:
        The final evaluation's metrics (held-out episodes).
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    resuming = bool(cfg.get("resume"))  # the command line's, not the saved config's
    cfg, checkpoint = _load_settings(cfg, run_dir, overrides, start_if_missing)
    settings = validate_config(cfg)
    t_cfg, scenario = settings.trainer, settings.scenario
    if resuming and _finished(run_dir, checkpoint, t_cfg.total_frames):
        # A finished sweep job: its files stay as they are.
        return json.loads((run_dir / EVALUATION).read_text())
    if checkpoint is None and (run_dir / "metrics.csv").exists():
        raise FileExistsError(
            f"{run_dir} already holds a run (metrics.csv); pass resume=true to continue it, "
            "or choose a new hydra.run.dir"
        )
    (run_dir / SAVED_CONFIG).write_text(OmegaConf.to_yaml(cfg))
    _record_provenance(run_dir, checkpoint["frames"] if checkpoint else 0)
    if t_cfg.num_threads is not None:  # e.g. 1 per job when sweeps run jobs side by side
        torch.set_num_threads(t_cfg.num_threads)
    _seed_everything(settings.seed)
    warnings.filterwarnings("ignore", message=".*PettingZoo in TorchRL is tested.*")

    # Env and algorithm.
    env = make_train_env(settings)
    env.set_seed(settings.seed)
    algo = build_algorithm(settings, env)

    if not algo.trainable:  # a heuristic: evaluation only, same outputs as a trained run
        result = evaluate_policy(algo, settings, t_cfg.eval_episodes, t_cfg.eval_seed)
        MetricsCSV(run_dir / "metrics.csv").append(_row(0, scenario.n_uav, result, [], [], 0.0))
        return _finish(algo, settings, run_dir)

    # Counters, restored on resume.
    frames, next_eval, next_ckpt = 0, t_cfg.eval_every_frames, t_cfg.checkpoint_every_frames
    metrics_csv = MetricsCSV(run_dir / "metrics.csv")
    if checkpoint is not None:
        algo.load_state_dict(checkpoint["algorithm"])
        frames, next_eval, next_ckpt = (checkpoint[k] for k in ("frames", "next_eval", "next_ckpt"))
        set_rng_state(checkpoint["rng"])
        env.set_seed(settings.seed + frames)
        source = Path(checkpoint["run_dir"]) / "metrics.csv"
        metrics_csv.truncate_after(frames, source=source)
    if frames >= t_cfg.total_frames:  # e.g. checkpoint= a finished run: evaluate it again
        return _finish(algo, settings, run_dir)
    # A resumed off-policy run starts with an empty replay buffer: refill it with the
    # current policy before any update (these frames are not counted in the budget).
    refill = algo.refill_frames(t_cfg.init_random_frames) if checkpoint is not None else 0

    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=t_cfg.frames_per_batch,
        total_frames=t_cfg.total_frames - frames + refill,
        # Random warm-up frames carry no log-probs: on-policy learners start from their policy.
        init_random_frames=0 if algo.on_policy else max(0, t_cfg.init_random_frames - frames),
        exploration_type=ExplorationType.RANDOM,
        device=settings.device,
        auto_register_policy_transforms=False,  # the env already has every transform it needs
    )
    logger = get_logger(
        settings.logger.backend, logger_name=str(run_dir), experiment_name="logs",
        **({"project": settings.logger.project, "mode": settings.logger.wandb_mode}
           if settings.logger.backend == "wandb" else {}),
    )  # fmt: skip

    def save(last_eval: dict[str, float]) -> None:
        atomic_torch_save(
            {
                "algorithm": algo.state_dict(),
                "frames": frames,
                "next_eval": next_eval,
                "next_ckpt": next_ckpt,
                "rng": rng_state(),
                "config": OmegaConf.to_container(cfg, resolve=True),
                "run_dir": str(run_dir),
                "last_eval": last_eval,
                "wall_seconds": wall_before + time.perf_counter() - start,
            },
            run_dir / CHECKPOINT_DIR / LAST,
        )

    progress = None
    if t_cfg.progress:
        from tqdm.auto import tqdm

        progress = tqdm(total=t_cfg.total_frames, initial=frames, unit="frame", dynamic_ncols=True)
    # Wall time counts across resumes (max_wall_seconds is per process, though).
    wall_before = checkpoint.get("wall_seconds", 0.0) if checkpoint else 0.0
    start, pending, train_returns = time.perf_counter(), [], []
    running = torch.zeros(settings.env.num_envs)
    last_eval: dict[str, float] = checkpoint.get("last_eval", {}) if checkpoint else {}
    out_of_time = False
    for batch in collector:
        if refill > 0:
            algo.store(batch)
            refill -= batch.numel()
            continue
        frames += batch.numel()
        pending.append(algo.update(batch))
        finished, running = _episode_returns(batch, running)
        train_returns += finished

        done = frames >= t_cfg.total_frames
        out_of_time = t_cfg.max_wall_seconds is not None and (
            time.perf_counter() - start > t_cfg.max_wall_seconds
        )
        if frames >= next_eval or done or out_of_time:
            next_eval += t_cfg.eval_every_frames * max(
                1, math.ceil((frames - next_eval + 1) / t_cfg.eval_every_frames)
            )
            last_eval = evaluate_policy(algo, settings, t_cfg.eval_episodes, t_cfg.eval_seed)
            row = _row(
                frames,
                scenario.n_uav,
                last_eval,
                pending,
                train_returns,
                wall_before + time.perf_counter() - start,
            )
            metrics_csv.append(row)
            for key, value in row.items():
                if isinstance(value, float) and math.isfinite(value):
                    logger.log_scalar(key, value, step=frames)
            pending, train_returns = [], []
            if progress is not None:
                progress.set_postfix(
                    aoi=f"{last_eval['time_avg_aoi']:.2f}", ret=f"{last_eval['return_mean']:.1f}"
                )
        if frames >= next_ckpt or done or out_of_time:
            next_ckpt += t_cfg.checkpoint_every_frames * max(
                1, math.ceil((frames - next_ckpt + 1) / t_cfg.checkpoint_every_frames)
            )
            save(last_eval)
        if progress is not None:
            progress.update(batch.numel())
        if out_of_time:
            break
    collector.shutdown()
    if progress is not None:
        progress.close()
    # Also after the wall cap: resume=true continues such a run (its checkpoint's frames
    # are short of the budget) and rewrites evaluation.json at the end.
    return _finish(algo, settings, run_dir)


def _finish(algo: Algorithm, settings: Settings, run_dir: Path) -> dict[str, float]:
    """The final evaluation on held-out episodes into ``evaluation.json`` (and the GIF)."""
    t_cfg = settings.trainer
    result = evaluate_policy(algo, settings, t_cfg.final_eval_episodes, t_cfg.final_eval_seed)
    result = {**result, "seed": t_cfg.final_eval_seed}
    (run_dir / EVALUATION).write_text(json.dumps(result, indent=2))
    if t_cfg.gif:
        _write_gif(algo, settings, run_dir)
    return result


def _write_gif(algo: Algorithm, settings: Settings, run_dir: Path) -> Path:
    """One deterministic evaluation episode (the first evaluation seed) as ``episode.gif``."""
    from marl_uav.envs.render import save_episode_gif

    return save_episode_gif(
        run_dir / "episode.gif", scenario=settings.scenario,
        policy=algo.evaluation_policy(deterministic=True), seed=settings.trainer.eval_seed,
    )  # fmt: skip


def _row(
    frames: int,
    n_uav: int,
    evaluation: dict[str, float],
    updates: list[dict[str, float]],
    train_returns: list[float],
    wall: float,
) -> dict[str, float]:
    keys = ["time_avg_aoi", "energy_kj", "q_fraction", "coverage", "return_mean"]
    keys += [f"{m}_uav_{j}" for m in ("return", "energy_kj", "coverage") for j in range(n_uav)]
    row: dict[str, float] = {"frames": float(frames), "agent_transitions": float(frames * n_uav)}
    row.update({k: float(evaluation[k]) for k in keys})
    row["time_avg_aoi_std"] = float(evaluation["time_avg_aoi_std"])
    row["energy_kj_std"] = float(evaluation["energy_kj_std"])
    names = sorted({k for u in updates for k in u})
    for name in names:
        values = [u[name] for u in updates if name in u]
        row[name] = float(np.mean(values)) if values else math.nan
    row["train_return_mean"] = float(np.mean(train_returns)) if train_returns else math.nan
    row["wall_seconds"] = wall
    return row
