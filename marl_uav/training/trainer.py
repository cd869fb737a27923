"""The training loop: env, algorithm, collector, loop, evaluation, logging, checkpoints.

``train(cfg, run_dir)`` reads top to bottom: config, env and algorithm, restored state,
collector, the loop (update, evaluation and checkpoint on their ``Cadence``), and
``_finish``, the final evaluation a heuristic's run shares. Frames count env steps of all
environments together (each holds every UAV); agent-transitions are frames times ``n_uav``.

What a run says goes through ``logging`` (Hydra's console handler and its ``train.log``):
its start, a budget that whole batches round up, the true warm-up, each evaluation, and one
last line with the frames reached, the wall time, the final evaluation's AoI, energy and
return, and the run directory.

Its parts live beside it: ``factory`` builds the env, the algorithm and the evaluation,
``resume`` decides what a resumed run continues with, ``run_state`` keeps the counters and
cadences, ``rundir`` the run directory's lock, ``metrics.csv`` and ``git.json``, and
``checkpoint`` saves and loads.
"""

from __future__ import annotations

import json
import logging
import math
import random
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import Logger, get_logger
from tqdm.contrib.logging import logging_redirect_tqdm

from marl_uav.algorithms import get_algorithm
from marl_uav.algorithms.base import Algorithm
from marl_uav.algorithms.heuristic import EvaluationOnly
from marl_uav.console.plugins import load_plugins, parse_plugins
from marl_uav.console.progress import (
    plain_torchrl_log,
    progress_bar,
    torchrl_to_log_files,
)
from marl_uav.envs.keys import EPISODE_REWARD, ROOT_DONE
from marl_uav.training.checkpoint import (
    CHECKPOINT_DIR,
    LAST,
    atomic_torch_save,
    load_source,
    rng_state,
    set_rng_state,
)
from marl_uav.training.config import (
    ALGORITHM_PLUGIN,
    Settings,
    TrainerConfig,
    check_run_memory,
    validate_config,
)
from marl_uav.training.factory import (
    build_algorithm,
    evaluate_policy,
    load_trained,
    make_train_env,
)
from marl_uav.training.metrics import evaluation_columns
from marl_uav.training.resume import (
    RESUME_OVERRIDES,  # noqa: F401  its old path
    config_and_checkpoint,
    run_finished,
    say_finished,
)
from marl_uav.training.run_state import Cadence, RunState, StopNotice, WallClock
from marl_uav.training.rundir import (
    EVALUATION,
    METRICS,
    SAVED_CONFIG,
    MetricsCSV,
    lock_run_dir,
    record_provenance,
    record_run,
)
from marl_uav.training.sizes import SizeDrawnCollector, describe_sizes

log = logging.getLogger(__name__)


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
    # Log lines go above a progress bar (logging_redirect_tqdm), not through it.
    with (
        lock_run_dir(run_dir),
        StopNotice() as notice,
        torchrl_to_log_files(),
        logging_redirect_tqdm(),
    ):
        return _train(cfg, run_dir, overrides, start_if_missing, notice)


def _train(
    cfg: DictConfig | dict[str, Any],
    run_dir: Path,
    overrides: list[str] | None,
    start_if_missing: bool,
    notice: StopNotice,
) -> dict[str, float]:
    # Config: the saved one on resume, validated before anything is written.
    started = time.perf_counter()
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    # The plugins the command line names; a checkpoint's record is never imported by itself.
    load_plugins(parse_plugins(cfg.get("plugins")))
    resuming = bool(cfg.get("resume"))  # the command line's, not the saved config's
    cfg, checkpoint = config_and_checkpoint(cfg, run_dir, overrides, start_if_missing)
    settings = validate_config(cfg)
    check_run_memory(settings)  # a scenario too large for this machine: refused here
    trainer_cfg = settings.trainer
    if resuming and run_finished(run_dir, checkpoint, trainer_cfg.total_frames):
        # A finished sweep job: its files stay as they are.
        say_finished(run_dir, checkpoint, trainer_cfg.total_frames)
        result = json.loads((run_dir / EVALUATION).read_text())
        frames = checkpoint["frames"] if checkpoint else 0
        _say_done("already finished", frames, time.perf_counter() - started, result, run_dir)
        return result
    _record_plugin(cfg, settings)
    _start_run(cfg, settings, run_dir, checkpoint, start_if_missing)
    log.info(
        "%s on scenario '%s' in %s%s",
        settings.algorithm.name,
        settings.scenario.name,
        run_dir,
        "" if checkpoint is None else f", from a checkpoint at {checkpoint['frames']:,} frames",
    )
    if settings.scenario.draws_sizes:
        log.info("across sizes: %s, one a batch", describe_sizes(settings.scenario))

    # Env and algorithm.
    env = make_train_env(settings)
    env.set_seed(settings.seed)
    algo = build_algorithm(settings, env, run_dir=run_dir)
    metrics_csv = MetricsCSV(run_dir / METRICS)
    if not algo.trainable:  # a heuristic: evaluation only, same outputs as a trained run
        result = evaluate_policy(algo, settings, trainer_cfg.eval_episodes, trainer_cfg.eval_seed)
        metrics_csv.append(_metrics_row(0, settings.scenario.n_uav, result, [], [], 0.0))
        return _finish(algo, settings, run_dir, 0, started)

    # Counters and state, restored on resume.
    run = RunState.fresh(trainer_cfg)
    if checkpoint is not None:
        run = _restore(checkpoint, algo, env, settings, metrics_csv)
    elif algo.pretrained_actor is not None:  # Capabilities.pretrained_start, scored at frame 0
        run.last_eval = _start_from_trained(algo, settings, metrics_csv)
    if run.frames >= trainer_cfg.total_frames:  # e.g. checkpoint= a finished run: evaluate it again
        return _finish(algo, settings, run_dir, run.frames, started)
    # A resumed off-policy run starts with an empty replay buffer: refill it with the
    # current policy before any update (these frames are not counted in the budget).
    refill = algo.refill_frames(trainer_cfg.init_random_frames) if checkpoint is not None else 0
    # In whole batches, as the loop stores them: a part batch would take one batch from the
    # budget (a run resumed at 20,800 of 100,000 frames stopped at 99,200, a fresh one 100,800).
    refill = -(-refill // trainer_cfg.frames_per_batch) * trainer_cfg.frames_per_batch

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
        metrics = algo.update(batch)
        if isinstance(collector, SizeDrawnCollector):  # which size the batch had
            metrics.update(collector.batch_metrics())
        update_metrics.append(metrics)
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
            log.info(
                "%s frames: AoI %.3f, energy %.2f kJ, return %.2f (evaluation, %d episodes)",
                f"{run.frames:,}",
                run.last_eval["time_avg_aoi"],
                run.last_eval["energy_kj"],
                run.last_eval["return_mean"],
                trainer_cfg.eval_episodes,
            )
            update_metrics, train_returns = [], []
            if progress is not None:
                aoi, ret = run.last_eval["time_avg_aoi"], run.last_eval["return_mean"]
                progress.set_postfix(aoi=f"{aoi:.2f}", ret=f"{ret:.1f}")
        if run.checkpointing.due(run.frames, last):
            sizes = collector.trained_sizes() if isinstance(collector, SizeDrawnCollector) else None
            _save_checkpoint(run, algo, cfg, run_dir, clock.total(), sizes)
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
    return _finish(algo, settings, run_dir, run.frames, started)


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
    record_provenance(run_dir, checkpoint["frames"] if checkpoint else 0)
    record_run(run_dir, settings)  # the method, recorded once: the results read it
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


def _start_from_trained(
    algo: Algorithm, settings: Settings, metrics_csv: MetricsCSV
) -> dict[str, float]:
    """Load ``algorithm.init_actor``'s actor into a fresh run's algorithm (the one loader,
    ``load_trained``; the hooks of ``Capabilities.pretrained_start``) and write its
    evaluation as ``metrics.csv``'s frame-0 row, before any update: the curve starts at the
    student as loaded."""
    from marl_uav.checks import ConfigError

    source = algo.pretrained_actor
    try:
        state, _ = load_source(source)
    except FileNotFoundError as error:
        raise ConfigError(f"algorithm.init_actor={source!r}: {error}") from error
    algo.check_student(state["config"])  # another shape: one line naming the keys
    trained, _ = load_trained(state, settings.device, scenario=settings.scenario, compile=False)
    algo.load_actor(trained)
    trainer_cfg = settings.trainer
    result = evaluate_policy(algo, settings, trainer_cfg.eval_episodes, trainer_cfg.eval_seed)
    metrics_csv.append(_metrics_row(0, settings.scenario.n_uav, result, [], [], 0.0))
    return result


def _save_checkpoint(
    run: RunState,
    algo: Algorithm,
    cfg: DictConfig,
    run_dir: Path,
    wall_seconds: float,
    trained_sizes: list[list[int]] | None = None,
) -> None:
    atomic_torch_save(
        {
            # across sizes: the sizes drawn so far (checkpoint.policy_sizes), else absent
            **({"trained_sizes": trained_sizes} if trained_sizes is not None else {}),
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
) -> Collector | SizeDrawnCollector:
    """The rest of the budget (plus the refill), with the random warm-up of off-policy runs;
    a ``SizeDrawnCollector`` of one endless collector per size when the scenario draws sizes
    (the algorithms that can have no warm-up and no refill).

    TorchRL's collector rounds both up to whole batches and warns in its own terms (a
    warm-up beyond the budget included): ``_say_budget`` says what will actually run instead.
    """
    trainer_cfg = settings.trainer
    # As the algorithm declares (Capabilities.random_warmup); a start from a trained actor
    # has none either: its own actions are the exploration.
    warm_up = algo.capabilities.random_warmup and algo.pretrained_actor is None
    random_frames = max(0, trainer_cfg.init_random_frames - frames) if warm_up else 0

    def collector_on(env: EnvBase, total_frames: int) -> Collector:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"(total|init_random)_frames \(\d+\) is not")
            return Collector(
                env,
                algo.policy,
                frames_per_batch=trainer_cfg.frames_per_batch,
                total_frames=total_frames,
                init_random_frames=random_frames,
                exploration_type=ExplorationType.RANDOM,
                device=settings.device,
                auto_register_policy_transforms=False,  # the env has every transform it needs
            )

    if settings.scenario.draws_sizes:
        collector = SizeDrawnCollector(settings, algo, lambda e: collector_on(e, -1), frames)
    else:
        collector = collector_on(env, trainer_cfg.total_frames - frames + refill)
    _say_budget(trainer_cfg, collector.requested_frames_per_batch, frames, refill, random_frames)
    return collector


def _say_budget(
    trainer_cfg: TrainerConfig, batch: int, frames: int, refill: int, random_frames: int
) -> None:
    """A line when whole batches of ``batch`` frames round the budget up, and one with the
    true warm-up when the batches or the budget change it, as the collector will run them
    (it stops at the first batch at or past its total; a batch is random while the frames
    before it are fewer than ``random_frames``; the refill's batches come first)."""
    collected = -(-(trainer_cfg.total_frames - frames + refill) // batch) * batch
    refill_batches = -(-refill // batch) if refill > 0 else 0
    end = frames + collected - refill_batches * batch
    if end != trainer_cfg.total_frames:
        log.info(
            "trainer.total_frames=%s is not a whole number of batches of %s frames "
            "(trainer.frames_per_batch): the run will reach %s frames",
            f"{trainer_cfg.total_frames:,}",
            f"{batch:,}",
            f"{end:,}",
        )
    warm_up = min(-(-random_frames // batch) * batch, collected)
    if random_frames > 0 and warm_up != random_frames:
        beyond = "; that is the whole run" if warm_up == collected else ""
        log.info(
            "warm-up: the first %s frames are random actions (trainer.init_random_frames=%s "
            "in whole batches of %s%s)",
            f"{warm_up:,}",
            f"{trainer_cfg.init_random_frames:,}",
            f"{batch:,}",
            beyond,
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


def _record_plugin(cfg: DictConfig, settings: Settings) -> None:
    """Write into the run's config (``config.yaml``, checkpoints, exports) which plugin module
    registered its algorithm, so that loading it can name the module to pass as
    ``plugins=[...]`` (nothing for a built-in one)."""
    plugin = get_algorithm(settings.algorithm.name).plugin
    if plugin is not None:
        with open_dict(cfg):
            cfg[ALGORITHM_PLUGIN] = plugin


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.1f} s"
    return f"{seconds / 60:.1f} min" if seconds < 7200 else f"{seconds / 3600:.2f} h"


def _say_done(
    what: str, frames: int, seconds: float, result: dict[str, Any], run_dir: Path
) -> None:
    """The run's last line: frames, wall time, the final evaluation's headline, where it is."""
    log.info(
        "%s: %s frames in %s; final evaluation (%s episodes): AoI %.3f, energy %.2f kJ, "
        "return %.2f; run directory %s",
        what,
        f"{frames:,}",
        _duration(seconds),
        result.get("episodes", "?"),
        result["time_avg_aoi"],
        result["energy_kj"],
        result["return_mean"],
        run_dir,
    )


def _finish(
    algo: Algorithm | EvaluationOnly, settings: Settings, run_dir: Path, frames: int, started: float
) -> dict[str, float]:
    """The final evaluation on held-out episodes into ``evaluation.json`` (and the GIF), and
    the run's last line (``frames`` reached, wall time since ``started``)."""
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
    _say_done("done", frames, time.perf_counter() - started, result, run_dir)
    return result


def _write_gif(
    algo: Algorithm | EvaluationOnly, settings: Settings, run_dir: Path, progress: bool
) -> Path:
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
    row: dict[str, float] = {"frames": float(frames), "agent_transitions": float(frames * n_uav)}
    # Every metric of the evaluation (the table's, in its order): no list to keep up here.
    row.update({k: float(evaluation[k]) for k in evaluation_columns(evaluation, n_uav)})
    names = sorted({k for u in updates for k in u})
    for name in names:
        values = [u[name] for u in updates if name in u]
        row[name] = float(np.mean(values)) if values else math.nan
    row["train_return_mean"] = float(np.mean(train_returns)) if train_returns else math.nan
    row["wall_seconds"] = wall
    return row
