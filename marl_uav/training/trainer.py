"""The training loop: env, algorithm, collector, loop, evaluation, logging, checkpoints.

``train(cfg, run_dir)`` reads top to bottom: config, env and algorithm, restored state,
collector, the loop (update, evaluation and checkpoint on their ``Cadence``), and
``_finish``, the final evaluation a heuristic's run shares. Frames count env steps of all
environments together (each holds every UAV); agent-transitions are frames times ``n_uav``.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import Logger, get_logger

from marl_uav.algorithms import get_algorithm
from marl_uav.algorithms.base import Algorithm
from marl_uav.console.progress import plain_torchrl_log, progress_bar
from marl_uav.envs.keys import EPISODE_REWARD, ROOT_DONE
from marl_uav.training.checkpoint import (
    CHECKPOINT_DIR,
    LAST,
    MetricsCSV,
    atomic_torch_save,
    find_checkpoint,
    load_checkpoint,
    lock_run_dir,
    rng_state,
    set_rng_state,
)
from marl_uav.training.config import Settings, TrainerConfig, resolve_compile, validate_config
from marl_uav.training.environment import make_environment, model_window
from marl_uav.training.episodes import (
    evaluation_policy,
    make_evaluation_env,
    run_episodes,
    summarize,
)

SAVED_CONFIG = "config.yaml"
# Keys the command line may change when resuming (the saved config wins for the rest).
RESUME_OVERRIDES = (
    "trainer.total_frames",
    "trainer.max_wall_seconds",
    "trainer.progress",
    "device",
)
EVALUATION = "evaluation.json"
METRICS = "metrics.csv"
GIT = "git.json"


def make_train_env(settings: Settings, num_envs: int | None = None) -> EnvBase:
    """The training env (``marl_uav.training.environment.make_environment``): the
    scenario's TorchRL env with a step counter, each agent's episode return and, for a
    temporal model, the observation window. Evaluation steps the same env."""
    return make_environment(
        settings.scenario,
        num_envs or settings.env.num_envs,
        window=model_window(settings.model),
        backend=settings.env.backend,
        device=settings.device,
    )


def build_algorithm(settings: Settings, env: EnvBase | None = None) -> Algorithm:
    env = env if env is not None else make_train_env(settings, num_envs=1)
    settings.algorithm.compile = resolve_compile(settings)
    spec = get_algorithm(settings.algorithm.name)
    algo = spec.builder(settings.algorithm, settings.model, settings.scenario, env, settings.device)
    algo.seed = settings.seed
    proposal = getattr(settings.algorithm, "proposal", None)
    if proposal is not None:  # algorithm=mppi: a trained policy's plan as one more candidate
        from marl_uav.training.checkpoint import load_trained

        trained, _ = load_trained(proposal, settings.device, scenario=settings.scenario)
        algo.proposal_policy = trained.evaluation_policy(deterministic=True)
    return algo


def evaluate_policy(
    algo: Algorithm, settings: Settings, episodes: int, seed: int, progress: bool = False
) -> dict[str, float]:
    """Deterministic episodes on fixed seeds, with the metrics of ``marl_uav.training.episodes``:
    the policy as trained, on the training env with ``episodes`` environments seeded with
    ``seed`` (``progress``: a bar over the slots, on a terminal)."""
    policy = evaluation_policy(algo, settings.scenario)
    env = make_evaluation_env(policy, settings.scenario, episodes, seed, settings.device)
    return summarize(run_episodes(policy, env, progress=progress))


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002  user code (and old libraries) may use the global RNG
    torch.manual_seed(seed)


def finished_episode_returns(batch: TensorDictBase) -> list[float]:
    """The mean agent return of each training episode that ends in ``batch`` (``RewardSum``'s
    sums at the done steps), in the order they end."""
    done = batch.get(("next", ROOT_DONE)).squeeze(-1)  # (envs, T)
    returns = batch.get(("next", *EPISODE_REWARD))  # (envs, T, n_uav, 1)
    # Time-major: the order of the episodes' ends.
    return returns.transpose(0, 1)[done.transpose(0, 1)].mean((-2, -1)).tolist()


def override_keys(overrides: list[str] | None) -> set[str]:
    """The dotted keys that command-line overrides (``key=value``, ``+key=``, ``++key=``) set."""
    keys = set()
    for item in overrides or []:
        key = item.split("=", 1)[0].lstrip("+~")
        keys.add(key)
    return keys


def _config_and_checkpoint(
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
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout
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

    Raises:
        RunDirLockedError: another process is training in ``run_dir``.
    """
    run_dir = Path(run_dir)
    # One process per run directory (two resumes: the second stops); a line if stopped early.
    with lock_run_dir(run_dir), StopNotice() as notice:
        return _train(cfg, run_dir, overrides, start_if_missing, notice)


def _train(
    cfg: DictConfig | dict[str, Any],
    run_dir: Path,
    overrides: list[str] | None,
    start_if_missing: bool,
    notice: StopNotice,
) -> dict[str, float]:
    # Config: the saved one on resume, validated before anything is written.
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    resuming = bool(cfg.get("resume"))  # the command line's, not the saved config's
    cfg, checkpoint = _config_and_checkpoint(cfg, run_dir, overrides, start_if_missing)
    settings = validate_config(cfg)
    trainer_cfg = settings.trainer
    if resuming and _finished(run_dir, checkpoint, trainer_cfg.total_frames):
        # A finished sweep job: its files stay as they are.
        return json.loads((run_dir / EVALUATION).read_text())
    _start_run(cfg, settings, run_dir, checkpoint, start_if_missing)

    # Env and algorithm.
    env = make_train_env(settings)
    env.set_seed(settings.seed)
    algo = build_algorithm(settings, env)
    algo.run_dir = run_dir
    metrics_csv = MetricsCSV(run_dir / METRICS)
    if not algo.trainable:  # a heuristic: evaluation only, same outputs as a trained run
        result = evaluate_policy(algo, settings, trainer_cfg.eval_episodes, trainer_cfg.eval_seed)
        metrics_csv.append(_metrics_row(0, settings.scenario.n_uav, result, [], [], 0.0))
        return _finish(algo, settings, run_dir)

    # Counters and state, restored on resume.
    run = RunState.fresh(trainer_cfg)
    if checkpoint is not None:
        run = _restore(checkpoint, algo, env, settings, metrics_csv)
    elif _init_actor(settings) is not None:  # a fine-tune: the trained actor, scored at frame 0
        run.last_eval = _start_from_trained(algo, settings, metrics_csv)
    if run.frames >= trainer_cfg.total_frames:  # e.g. checkpoint= a finished run: evaluate it again
        return _finish(algo, settings, run_dir)
    # A resumed off-policy run starts with an empty replay buffer: refill it with the
    # current policy before any update (these frames are not counted in the budget).
    refill = algo.refill_frames(trainer_cfg.init_random_frames) if checkpoint is not None else 0

    # Collector, logger, progress bar.
    collector = _make_collector(env, algo, settings, run.frames, refill)
    logger = _make_logger(settings, run_dir)
    progress = (
        _progress_bar(trainer_cfg.total_frames, run.frames, run.last_eval)
        if trainer_cfg.progress
        else None
    )

    # The loop: learn from each batch; evaluate and checkpoint on their cadence.
    clock = WallClock(run.wall_seconds)
    update_metrics, train_returns = [], []
    notice.start(run.frames, trainer_cfg.total_frames)
    for batch in collector:
        if refill > 0:
            algo.store(batch)
            refill -= batch.numel()
            continue
        run.frames += batch.numel()
        notice.frames = run.frames
        update_metrics.append(algo.update(batch))
        train_returns += finished_episode_returns(batch)
        out_of_time = trainer_cfg.max_wall_seconds is not None and (
            clock.session() > trainer_cfg.max_wall_seconds
        )
        last = run.frames >= trainer_cfg.total_frames or out_of_time
        if run.evaluation.due(run.frames, last):
            run.last_eval = evaluate_policy(
                algo, settings, trainer_cfg.eval_episodes, trainer_cfg.eval_seed
            )
            row = _metrics_row(
                run.frames,
                settings.scenario.n_uav,
                run.last_eval,
                update_metrics,
                train_returns,
                clock.total(),
            )
            _log_row(row, metrics_csv, logger, run.frames)
            update_metrics, train_returns = [], []
            if progress is not None:
                aoi, ret = run.last_eval["time_avg_aoi"], run.last_eval["return_mean"]
                progress.set_postfix(aoi=f"{aoi:.2f}", ret=f"{ret:.1f}")
        if run.checkpointing.due(run.frames, last):
            _save_checkpoint(run, algo, cfg, run_dir, wall_seconds=clock.total())
            notice.checkpoint_frames = run.frames
        if progress is not None:
            if not run.last_eval:  # until the first evaluation's AoI replaces it
                progress.set_postfix_str("AoI at the first evaluation", refresh=False)
            progress.update(batch.numel())
        if out_of_time:
            notice.reason = (
                f"the wall-clock cap, trainer.max_wall_seconds={trainer_cfg.max_wall_seconds:g}"
            )
            break
    collector.shutdown()
    if progress is not None:
        progress.close()
    notice.report()
    # Also after the wall cap: resume=true continues such a run (its checkpoint's frames
    # are short of the budget) and rewrites evaluation.json at the end.
    return _finish(algo, settings, run_dir)


class StopNotice:
    """One line on stderr when training stops short of its budget, with the frames reached:
    the wall-clock cap (``reason``, said by ``report``), Ctrl-C (SIGINT) or SIGTERM.

    As a context manager it handles SIGTERM while training (where nothing else does, in the
    main thread): the line, then the default action, so the process still ends by the
    signal. Ctrl-C's ``KeyboardInterrupt`` gets its line on the way out.
    """

    def __init__(self) -> None:
        self.frames: int | None = None  # None until the loop starts: nothing to say before
        self.total = 0
        self.checkpoint_frames: int | None = None
        self.reason: str | None = None
        self._previous: Any = None

    def start(self, frames: int, total: int) -> None:
        self.frames, self.total = frames, total

    def say(self, reason: str) -> None:
        from tqdm import tqdm

        saved = (
            ""
            if self.checkpoint_frames is None
            else (f"; last checkpoint at {self.checkpoint_frames:,} frames (resume=true continues)")
        )
        line = f"[train] stopped by {reason} at {self.frames:,} of {self.total:,} frames{saved}"
        tqdm.write(line, file=sys.stderr)  # above a bar still drawn

    def report(self) -> None:
        """Say ``reason`` if one was set (the wall-clock cap)."""
        if self.reason is not None:
            self.say(self.reason)

    def _on_sigterm(self, signum: int, frame: Any) -> None:
        if self.frames is not None:
            self.say("SIGTERM")
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)

    def __enter__(self) -> StopNotice:
        main = threading.current_thread() is threading.main_thread()
        if main and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
            self._previous = signal.signal(signal.SIGTERM, self._on_sigterm)
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        if exc_type is KeyboardInterrupt and self.frames is not None:
            self.say("Ctrl-C (SIGINT)")


class WallClock:
    """Training wall time: this process's, and the run's across resumes."""

    def __init__(self, before: float = 0.0) -> None:
        self.before = before
        self.start = time.perf_counter()

    def session(self) -> float:
        """Seconds since this process started training (what ``max_wall_seconds`` caps)."""
        return time.perf_counter() - self.start

    def total(self) -> float:
        """Seconds of the whole run, earlier processes included."""
        return self.before + self.session()


@dataclass
class Cadence:
    """Something done every ``every`` frames, next when the frames reach ``next_at``."""

    every: int
    next_at: int

    def due(self, frames: int, last: bool = False) -> bool:
        """Whether it is due at ``frames`` (always on the ``last`` batch); if so, ``next_at``
        moves on by whole ``every`` steps to past ``frames`` (points a batch jumped over are
        skipped, not made up)."""
        if frames < self.next_at and not last:
            return False
        self.next_at += self.every * max(1, math.ceil((frames - self.next_at + 1) / self.every))
        return True


@dataclass
class RunState:
    """What a checkpoint restores: the frames so far, the cadences, the latest evaluation and
    the wall time of the run's earlier processes."""

    frames: int
    evaluation: Cadence
    checkpointing: Cadence
    last_eval: dict[str, float]
    # Training wall time of the run's earlier processes (max_wall_seconds is per process).
    wall_seconds: float

    @classmethod
    def fresh(cls, trainer_cfg: TrainerConfig) -> RunState:
        return cls(
            frames=0,
            evaluation=Cadence(trainer_cfg.eval_every_frames, trainer_cfg.eval_every_frames),
            checkpointing=Cadence(
                trainer_cfg.checkpoint_every_frames, trainer_cfg.checkpoint_every_frames
            ),
            last_eval={},
            wall_seconds=0.0,
        )


def _start_run(
    cfg: DictConfig,
    settings: Settings,
    run_dir: Path,
    checkpoint: dict[str, Any] | None,
    start_if_missing: bool = False,
) -> None:
    """Refuse a fresh run in an occupied directory; write the config and ``git.json``; set
    the threads, seeds and warnings of the process."""
    if checkpoint is None and (run_dir / METRICS).exists() and start_if_missing:
        # A sweep job killed before its first checkpoint: its rows cannot be continued.
        (run_dir / METRICS).replace(run_dir / f"{METRICS}.before_restart")
    if checkpoint is None and (run_dir / METRICS).exists():
        raise FileExistsError(
            f"{run_dir} already holds a run ({METRICS}); pass resume=true to continue it, "
            "or choose a new hydra.run.dir"
        )
    (run_dir / SAVED_CONFIG).write_text(OmegaConf.to_yaml(cfg))
    _record_provenance(run_dir, checkpoint["frames"] if checkpoint else 0)
    if settings.trainer.num_threads is not None:  # e.g. 1 per job when sweeps run side by side
        torch.set_num_threads(settings.trainer.num_threads)
    _seed_everything(settings.seed)
    warnings.filterwarnings("ignore", message=".*PettingZoo in TorchRL is tested.*")
    plain_torchrl_log()  # no ANSI codes in logs


def _restore(
    checkpoint: dict[str, Any],
    algo: Algorithm,
    env: EnvBase,
    settings: Settings,
    metrics_csv: MetricsCSV,
) -> RunState:
    """The algorithm, RNGs and counters of a checkpoint; ``metrics.csv`` cut back to it."""
    trainer_cfg = settings.trainer
    algo.load_state_dict(checkpoint["algorithm"])
    frames = checkpoint["frames"]
    set_rng_state(checkpoint["rng"])
    env.set_seed(settings.seed + frames)
    metrics_csv.truncate_after(frames, source=Path(checkpoint["run_dir"]) / METRICS)
    return RunState(
        frames=frames,
        evaluation=Cadence(trainer_cfg.eval_every_frames, checkpoint["next_eval"]),
        checkpointing=Cadence(trainer_cfg.checkpoint_every_frames, checkpoint["next_ckpt"]),
        last_eval=checkpoint.get("last_eval", {}),
        wall_seconds=checkpoint.get("wall_seconds", 0.0),
    )


def _init_actor(settings: Settings) -> str | None:
    """``algorithm.init_actor``: the trained actor a fine-tune starts from (or ``None``)."""
    return getattr(settings.algorithm, "init_actor", None)


def _start_from_trained(
    algo: Algorithm, settings: Settings, metrics_csv: MetricsCSV
) -> dict[str, float]:
    """Load ``algorithm.init_actor``'s actor into a fresh run's algorithm (the one loader,
    ``load_trained``) and write its evaluation as ``metrics.csv``'s frame-0 row, before any
    update: the curve starts at the student as loaded."""
    from marl_uav.checks import ConfigError
    from marl_uav.training.checkpoint import load_trained

    source = _init_actor(settings)
    try:
        trained, _ = load_trained(
            source, settings.device, scenario=settings.scenario, compile=False
        )
    except FileNotFoundError as error:
        raise ConfigError(f"algorithm.init_actor={source!r}: {error}") from error
    algo.load_actor(trained)
    trainer_cfg = settings.trainer
    result = evaluate_policy(algo, settings, trainer_cfg.eval_episodes, trainer_cfg.eval_seed)
    metrics_csv.append(_metrics_row(0, settings.scenario.n_uav, result, [], [], 0.0))
    return result


def _save_checkpoint(
    run: RunState, algo: Algorithm, cfg: DictConfig, run_dir: Path, wall_seconds: float
) -> None:
    atomic_torch_save(
        {
            "algorithm": algo.state_dict(),
            "frames": run.frames,
            "next_eval": run.evaluation.next_at,
            "next_ckpt": run.checkpointing.next_at,
            "rng": rng_state(),
            "config": OmegaConf.to_container(cfg, resolve=True),
            "run_dir": str(run_dir),
            "last_eval": run.last_eval,
            "wall_seconds": wall_seconds,
        },
        run_dir / CHECKPOINT_DIR / LAST,
    )


def _make_collector(
    env: EnvBase, algo: Algorithm, settings: Settings, frames: int, refill: int
) -> Collector:
    """The rest of the budget (plus the refill), with the random warm-up of off-policy runs."""
    trainer_cfg = settings.trainer
    return Collector(
        env,
        algo.policy,
        frames_per_batch=trainer_cfg.frames_per_batch,
        total_frames=trainer_cfg.total_frames - frames + refill,
        # Random warm-up frames carry no log-probs: on-policy learners start from their policy,
        # and so does a fine-tune from a trained actor (its own actions are the exploration).
        init_random_frames=0
        if algo.on_policy or _init_actor(settings) is not None
        else max(0, trainer_cfg.init_random_frames - frames),
        exploration_type=ExplorationType.RANDOM,
        device=settings.device,
        auto_register_policy_transforms=False,  # the env already has every transform it needs
    )


def _make_logger(settings: Settings, run_dir: Path) -> Logger:
    """TorchRL's logger beside ``metrics.csv`` (``logger.backend``)."""
    extra = {}
    if settings.logger.backend == "wandb":
        extra = {"project": settings.logger.project, "mode": settings.logger.wandb_mode}
    return get_logger(
        settings.logger.backend, logger_name=str(run_dir), experiment_name="logs", **extra
    )


def _progress_bar(total_frames: int, frames: int, last_eval: dict[str, float]) -> Any:
    """The frames bar (on a terminal only); its rate, frames/s, shows from the first batch."""
    bar = progress_bar(total=total_frames, initial=frames, desc="train", unit="frame")
    if last_eval:  # resumed
        bar.set_postfix(
            aoi=f"{last_eval['time_avg_aoi']:.2f}", ret=f"{last_eval['return_mean']:.1f}"
        )
    else:
        bar.set_postfix_str("collecting the first batch")
    return bar


def _log_row(row: dict[str, float], metrics_csv: MetricsCSV, logger: Logger, frames: int) -> None:
    metrics_csv.append(row)
    for key, value in row.items():
        if isinstance(value, float) and math.isfinite(value):
            logger.log_scalar(key, value, step=frames)


def _finish(algo: Algorithm, settings: Settings, run_dir: Path) -> dict[str, float]:
    """The final evaluation on held-out episodes into ``evaluation.json`` (and the GIF)."""
    trainer_cfg = settings.trainer
    result = evaluate_policy(
        algo,
        settings,
        trainer_cfg.final_eval_episodes,
        trainer_cfg.final_eval_seed,
        progress=trainer_cfg.progress,
    )
    result = {**result, "seed": trainer_cfg.final_eval_seed}
    (run_dir / EVALUATION).write_text(json.dumps(result, indent=2))
    if trainer_cfg.gif:
        _write_gif(algo, settings, run_dir, trainer_cfg.progress)
    return result


def _write_gif(algo: Algorithm, settings: Settings, run_dir: Path, progress: bool) -> Path:
    """One deterministic evaluation episode (the first evaluation seed) as ``episode.gif``."""
    from marl_uav.training.gif import save_episode_gif

    return save_episode_gif(
        run_dir / "episode.gif",
        scenario=settings.scenario,
        policy=algo.evaluation_policy(deterministic=True),
        seed=settings.trainer.eval_seed,
        progress=progress,
    )


def _metrics_row(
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
