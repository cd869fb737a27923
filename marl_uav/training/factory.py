"""Builds a run's parts from its settings, as TorchRL's sota ``utils.py``: the training
env, the algorithm (handed its ``BuildContext``: the seed, the run directory and, where it
declares ``Capabilities.proposal``, the trained proposal policy), a policy's evaluation, and
``load_trained``, the one way from a checkpoint, a run directory, an export or an export's
name to a ready algorithm (``marl_uav.evaluate``, ``marl_uav.results.runs`` and the
generalisation experiment all call it). The trainer and the exports import it; it imports
neither."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from torchrl.envs import EnvBase

from marl_uav.algorithms import AlgorithmSpec, get_algorithm
from marl_uav.algorithms.base import Algorithm
from marl_uav.algorithms.capabilities import BuildContext
from marl_uav.algorithms.heuristic import EvaluationOnly
from marl_uav.training.checkpoint import is_policy_export, load_source
from marl_uav.training.config import Settings, resolve_compile, validate_config
from marl_uav.training.environment import make_environment, model_window
from marl_uav.training.episodes import (
    evaluation_policy,
    make_evaluation_env,
    run_episodes,
    summarize,
)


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


def build_algorithm(
    settings: Settings,
    env: EnvBase | None = None,
    run_dir: str | Path | None = None,
    frames: int = 0,
) -> Algorithm | EvaluationOnly:
    """The registered algorithm of ``settings`` (a learner, or an evaluation-only policy).

    Args:
        settings: the run's validated config.
        env: the training env whose specs it is built for (default: one of one env).
        run_dir: the run's directory (a training run's; ``None`` elsewhere).
        frames: the frames behind the weights the caller loads next (``load_trained``).
    """
    env = env if env is not None else make_train_env(settings, num_envs=1)
    settings.algorithm.compile = resolve_compile(settings)
    spec = get_algorithm(settings.algorithm.name)
    context = BuildContext(
        seed=settings.seed,
        run_dir=None if run_dir is None else Path(run_dir),
        proposal=_proposal(spec, settings),
        frames=frames,
    )
    return spec.builder(
        settings.algorithm, settings.model, settings.scenario, env, settings.device, context=context
    )


def _proposal(spec: AlgorithmSpec, settings: Settings) -> Any:
    """``algorithm.proposal``'s trained policy (deterministic), for a class that declares
    ``Capabilities.proposal`` and names one; otherwise ``None``."""
    source = settings.algorithm.proposal if spec.builder.capabilities.proposal else None
    if source is None:
        return None
    trained, _ = load_trained(source, settings.device, scenario=settings.scenario)
    return trained.evaluation_policy(deterministic=True)


def evaluate_policy(
    algo: Algorithm, settings: Settings, episodes: int, seed: int, progress: bool = False
) -> dict[str, float]:
    """Deterministic episodes on fixed seeds, with the metrics of ``marl_uav.training.episodes``:
    the policy as trained, on the training env with ``episodes`` environments seeded with
    ``seed`` (``progress``: a bar over the slots, on a terminal), at the scenario's own
    ``n_uav`` / ``n_sn`` (a run across sizes too)."""
    if isinstance(algo, Algorithm):  # trained across sizes: back at the scenario's own
        algo.set_scenario(settings.scenario)
    policy = evaluation_policy(algo, settings.scenario)
    env = make_evaluation_env(policy, settings.scenario, episodes, seed, settings.device)
    return summarize(run_episodes(policy, env, progress=progress))


def load_trained(
    source: str | Path | dict[str, Any],
    device: str = "cpu",
    scenario: Any = None,
    compile: bool | None = None,
) -> tuple[Any, Any]:
    """A trained algorithm, ready to evaluate, from a checkpoint or a policy export.

    The one loader: ``marl_uav.evaluate``, ``marl_uav.results.runs.load_algorithm`` and the
    generalisation bench call it.

    Args:
        source: a checkpoint file, a run directory, an export file, an export's name, or
            what ``load_source`` returned already (``state``: nothing is read again).
        device: where the networks go (the run may have trained elsewhere).
        scenario: a ``ScenarioConfig`` to evaluate on instead of the run's own (same
            ``n_sn`` / ``n_uav`` for networks whose sizes depend on them).
        compile: ``False`` turns off ``model.compile`` / ``algorithm.compile`` (the weights
            and keys are the same; a short evaluation does not repay compiling); ``None``
            keeps the run's.

    Returns:
        ``(algorithm, settings)``, ``settings`` the run's validated config; the run's frame
        count is ``algorithm.frames``. An export rebuilds the whole algorithm but loads only
        its policy (the critics stay at their initial weights).
    """
    state = source if isinstance(source, dict) else load_source(source)[0]
    config = {**state["config"], "device": device}
    if scenario is not None:
        config["scenario"] = dataclasses.asdict(scenario)
    if compile is False:
        config["model"] = {**config.get("model", {}), "compile": False}
        config["algorithm"] = {**config["algorithm"], "compile": False}
    settings = validate_config(config)
    algo = build_algorithm(settings, frames=int(state["frames"]))
    if is_policy_export(state):
        algo.policy.load_state_dict(state["policy"])
    else:
        algo.load_state_dict(state["algorithm"])
    return algo, settings
