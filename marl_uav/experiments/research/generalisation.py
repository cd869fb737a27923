"""Generalisation to unseen sensor layouts: a checkpoint against greedy, static and MPPI.

    python -m marl_uav.experiments.research.generalisation --checkpoint RUN_DIR [--episodes 16]
        [--json OUT]
        [--methods checkpoint,greedy,static,mppi] [--layouts 16] [--seed 999]
        [--override scenario.KEY=VALUE ...] [--mppi-samples K] [--mppi-horizon H]
        [--mppi-iterations I] [--mppi-proposal POLICY] [--device cpu] [--threads 1]
    python -m marl_uav.experiments.research.generalisation --scenario paper --methods greedy,static

Every method is scored on the training layout (the checkpoint's scenario as trained, at its
``layout_seed``) and on the unseen layouts ``UNSEEN_LAYOUT_SEEDS`` (the first ``--layouts``
of them), which no config under ``conf/`` uses. Only the sensor positions change: the
checkpoint's ``n_sn`` and ``n_uav`` stay, and ``resample_sns`` is off. Every layout runs its
``--episodes`` episodes in one batched simulator from the same seed, so every method and
every layout starts the UAVs from the same positions; the seed defaults to the run's
``trainer.final_eval_seed`` (999), used neither in training nor by the periodic evaluation.

The table shows AoI, energy, coverage and return; the unseen-layout entries are the mean
over the layouts of each layout's mean over episodes, with the standard deviation across
layouts. ``--json OUT`` writes ``{method: {"training_layout": metrics, "unseen_layouts":
metrics, "per_layout": {layout_seed: metrics}}}`` (metrics of
``marl_uav.training.episodes.summarize``; the unseen ones add ``{key}_layout_std`` and ``layouts``).

``mppi`` is a privileged reference (it plans with the simulator itself) and slow: at its
defaults (256 samples, horizon 30) about 85 s per 8 paper episodes on the loaded 2-core
development machine, so 17 layouts take some 25 minutes; ``--mppi-samples 64
--mppi-horizon 15`` took 17 s per layout of 8 paper episodes there. Lower those or leave
``mppi`` out of ``--methods``. ``--mppi-proposal`` gives it a student as its proposal (a run
folder or a policy export, as ``algorithm.proposal``). Without ``--checkpoint`` only the
heuristics and MPPI are scored, on the ``--scenario`` preset.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pickle
import sys
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
import yaml
from torch import Tensor

from marl_uav.algorithms.config import ModelConfig
from marl_uav.console.progress import progress_bar
from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.experiments.evaluate import SIZE_KEYS, check_sizes
from marl_uav.training.episodes import evaluate
from marl_uav.training.metrics import headline, metric

# Layout seeds no training config uses (tests/test_generalisation.py checks conf/).
UNSEEN_LAYOUT_SEEDS = tuple(range(1000, 1016))
METHODS = ("checkpoint", "greedy", "static", "mppi")
# Seed of the episodes' starts without a run config to take trainer.final_eval_seed from.
DEFAULT_SEED = 999
# Metrics whose spread across layouts is reported as ``{key}_layout_std``: the headline ones.
SPREAD_KEYS = headline()
# The text table's columns, headed by the metric table's short names (Q is in the JSON, not
# the text table: it tracks the coverage to a few 1e-7 in these runs).
COLUMNS = {k: metric(k).short for k in SPREAD_KEYS if k != "q_fraction"}
# The bench chooses these per layout.
LAYOUT_KEYS = ("layout_seed", "resample_sns")
# The two kinds of layout every method is scored on, as the JSON names them.
LAYOUT_GROUPS = ("training_layout", "unseen_layouts")

# A layout's scenario -> the policy to score on it (an algorithm, a heuristic callable).
PolicyFactory = Callable[[ScenarioConfig], Any]


def layout_scenario(scenario: ScenarioConfig, layout_seed: int) -> ScenarioConfig:
    """``scenario`` with the fixed layout of ``layout_seed`` (and ``resample_sns`` off)."""
    return make_scenario(scenario, layout_seed=int(layout_seed), resample_sns=False)


def layout_positions(
    scenario: ScenarioConfig, layout_seed: int, device: str | torch.device = "cpu"
) -> Tensor:
    """``(N_SN, 2)`` sensor positions, in metres, of ``layout_seed`` in ``scenario``."""
    return Simulator(layout_scenario(scenario, layout_seed), 1, device=device, seed=0).layout


def score_layouts(
    policy_factory: PolicyFactory,
    scenario: ScenarioConfig,
    layout_seeds: Iterable[int],
    episodes: int,
    seed: int,
    device: str | torch.device = "cpu",
    progress: bool = False,
    desc: str = "layouts",
) -> dict[int, dict[str, float]]:
    """Evaluate a fresh policy on every layout, ``episodes`` episodes in one batched call each.

    Every layout uses the same simulator seed, so the UAV starts are the same on all of
    them (and for every method scored with the same ``seed``).

    Args:
        policy_factory: builds the policy for a layout's scenario (a new object per layout,
            so no state carries over): an algorithm, scored as trained on its training env,
            or an ``obs -> action`` callable.
        scenario: the scenario; only ``layout_seed`` (and ``resample_sns``, off) change.
        layout_seeds: the layouts.
        episodes: episodes per layout (the simulator's batch size).
        seed: simulator seed of every layout (the UAV starts).
        device: torch device of the simulator.
        progress: a tqdm bar over the layouts, and one over each layout's slots (on a
            terminal only, ``marl_uav.console.progress``).
        desc: the bar's label.

    Returns:
        ``{layout_seed: metrics}``, the metrics of ``marl_uav.training.episodes.summarize``.
    """
    scores: dict[int, dict[str, float]] = {}
    for layout_seed in progress_bar(list(layout_seeds), enabled=progress, desc=desc, unit="layout"):
        cfg = layout_scenario(scenario, layout_seed)
        # A slot bar under the layouts' one: a planner's layout takes minutes.
        scores[int(layout_seed)] = evaluate(
            policy_factory(cfg),
            cfg,
            episodes=episodes,
            seed=seed,
            device=device,
            progress=progress,
        )
    return scores


def summarize_layouts(scores: Mapping[int, Mapping[str, float]]) -> dict[str, float]:
    """Mean over layouts of every metric, ``{key}_layout_std`` across layouts, ``layouts``.

    The standard deviation is the sample one (0 for a single layout); ``*_std`` keys of
    the per-layout metrics (spreads over episodes) are averaged like the others.
    """
    if not scores:
        raise ValueError("no layouts to summarise")
    rows = list(scores.values())
    out = {key: sum(float(r[key]) for r in rows) / len(rows) for key in rows[0]}
    for key in SPREAD_KEYS:
        values = torch.tensor([float(r[key]) for r in rows], dtype=torch.float64)
        out[f"{key}_layout_std"] = float(values.std()) if len(rows) > 1 else 0.0
    out["layouts"] = len(rows)
    return out


def generalisation(
    factories: Mapping[str, PolicyFactory],
    scenario: ScenarioConfig,
    episodes: int,
    seed: int,
    layouts: int = len(UNSEEN_LAYOUT_SEEDS),
    device: str | torch.device = "cpu",
    progress: bool = False,
) -> dict[str, dict[str, Any]]:
    """Score every method on the training layout and on the first ``layouts`` unseen ones.

    Args:
        factories: ``{method: policy_factory}``.
        scenario: the training scenario; its ``layout_seed`` is the training layout.
        episodes: episodes per layout.
        seed: simulator seed of every layout and method.
        layouts: how many of ``UNSEEN_LAYOUT_SEEDS``.
        device: torch device of the simulators.
        progress: a tqdm bar over each method's layouts.

    Returns:
        ``{method: {"training_layout": metrics, "unseen_layouts": summarize_layouts(...),
        "per_layout": {str(layout_seed): metrics}}}``.

    Raises:
        ValueError: ``layouts`` out of range, or the training layout is one of the unseen.
    """
    if not 1 <= layouts <= len(UNSEEN_LAYOUT_SEEDS):
        raise ValueError(f"--layouts must be in [1, {len(UNSEEN_LAYOUT_SEEDS)}], got {layouts}")
    unseen = UNSEEN_LAYOUT_SEEDS[:layouts]
    trained = scenario.layout_seed
    if trained in UNSEEN_LAYOUT_SEEDS:
        raise ValueError(
            f"scenario.layout_seed={trained} is one of UNSEEN_LAYOUT_SEEDS "
            f"({UNSEEN_LAYOUT_SEEDS[0]}-{UNSEEN_LAYOUT_SEEDS[-1]}): its layouts would not be unseen"
        )
    results: dict[str, dict[str, Any]] = {}
    for name, factory in factories.items():
        scores = score_layouts(
            factory, scenario, (trained, *unseen), episodes, seed, device, progress, desc=name
        )
        held_out = {s: scores[s] for s in unseen}
        results[name] = {
            "training_layout": scores[trained],
            "unseen_layouts": summarize_layouts(held_out),
            "per_layout": {str(s): m for s, m in held_out.items()},
        }
    return results


# ---------------------------------------------------------------------- building methods
def parse_overrides(overrides: Sequence[str]) -> dict[str, Any]:
    """``["scenario.n_sn=100", ...]`` to ``{"n_sn": 100}`` (values parsed as yaml).

    Raises:
        ValueError: not ``scenario.KEY=VALUE``, or a key the bench sets per layout.
        KeyError: an unknown scenario key (the allowed ones are listed).
    """
    from marl_uav.core.config import SCENARIO_KEYS

    values: dict[str, Any] = {}
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.startswith("scenario.") or key.count(".") != 1:
            raise ValueError(f"--override must be scenario.KEY=VALUE, got {item!r}")
        name = key.removeprefix("scenario.")
        if name not in SCENARIO_KEYS:
            raise KeyError(f"unknown scenario key {key!r}; allowed: {list(SCENARIO_KEYS)}")
        if name in LAYOUT_KEYS:
            raise ValueError(
                f"{key} cannot be overridden: the bench evaluates the training layout and "
                "UNSEEN_LAYOUT_SEEDS with resample_sns off (choose how many with --layouts)"
            )
        values[name] = yaml.safe_load(value)
    return values


def load_checkpoint_factory(
    checkpoint: str | Path,
    overrides: Mapping[str, Any] | None = None,
    device: str = "cpu",
) -> tuple[PolicyFactory, ScenarioConfig, dict[str, Any]]:
    """Rebuild a run's algorithm from its checkpoint, as ``marl_uav.evaluate`` does
    (``marl_uav.training.factory.load_trained``).

    Args:
        checkpoint: a ``.pt`` file or a run directory (its ``checkpoints/last.pt``), or a
            policy export (its file or its name in ``docs/results/policies``).
        overrides: scenario fields to change for evaluation (``n_sn`` and ``n_uav`` only
            where the networks take any size).
        device: torch device of the networks.

    Returns:
        The policy factory (the trained networks do not depend on the layout, so every
        layout gets a fresh policy object of the same networks), the training scenario with
        ``overrides`` applied, and ``{"algorithm", "frames", "checkpoint", "final_eval_seed",
        "eval_seed", "trained_device", "resample_sns"}`` from the run.

    Raises:
        ValueError: a size the networks cannot take (the key is named).
    """
    from omegaconf import OmegaConf

    from marl_uav.training.checkpoint import is_policy_export, load_source
    from marl_uav.training.factory import load_trained

    state, path = load_source(checkpoint)
    saved = OmegaConf.create(state["config"])
    trained = make_scenario(OmegaConf.to_container(saved.scenario, resolve=True))
    scenario = make_scenario(trained, **dict(overrides or {}))
    check_sizes(
        dataclasses.asdict(trained),
        dataclasses.asdict(scenario),
        ModelConfig(**OmegaConf.to_container(saved.model, resolve=True)),
        export=str(path) if is_policy_export(state) else None,
    )
    info = {
        "algorithm": str(saved.algorithm.name),
        "frames": int(state["frames"]),
        "checkpoint": str(path),
        "final_eval_seed": OmegaConf.select(saved, "trainer.final_eval_seed"),
        "eval_seed": OmegaConf.select(saved, "trainer.eval_seed"),
        "trained_device": str(saved.get("device", "?")),
        "resample_sns": trained.resample_sns,
    }
    try:
        # Compiling speeds up long training, not a few evaluation episodes (it would cost
        # minutes); the weights and state_dict keys are the same either way.
        algo, _ = load_trained(state, device, scenario=scenario, compile=False)
    except RuntimeError as err:
        if "size mismatch" not in str(err):
            raise
        detail = ", ".join(f"scenario.{k}={getattr(scenario, k)}" for k in SIZE_KEYS)
        raise ValueError(
            f"{detail}: the checkpoint's networks were trained with n_sn={trained.n_sn}, "
            f"n_uav={trained.n_uav} and do not load at these sizes ({err})"
        ) from None

    def factory(_: ScenarioConfig) -> Any:
        return algo  # evaluated as trained: its TorchRL policy, on its training env

    return factory, scenario, info


def algorithm_factory(
    name: str, seed: int, device: str = "cpu", algorithm_overrides: Sequence[str] = ()
) -> PolicyFactory:
    """An evaluation-only algorithm (``greedy``, ``static``, ``mppi``, ...) from its yaml.

    Args:
        name: a registered algorithm with ``trainable=False``.
        seed: the run seed it is built with (seeds the ``random`` heuristic).
        device: torch device.
        algorithm_overrides: Hydra overrides of its yaml, e.g. ``algorithm.samples=64``.

    Raises:
        ValueError: a trainable or unknown algorithm, or a bad setting (the key is named).
    """
    from omegaconf import OmegaConf

    from marl_uav.algorithms import get_algorithm, registered_algorithms
    from marl_uav.training.config import compose_config as compose
    from marl_uav.training.config import validate_config
    from marl_uav.training.trainer import build_algorithm

    allowed = [n for n in registered_algorithms() if not get_algorithm(n).builder.trainable]
    if name not in allowed:
        raise ValueError(f"--methods: {name!r} is not checkpoint or one of {allowed}")
    cfg = compose([f"algorithm={name}", *algorithm_overrides])
    given = {item.partition("=")[0] for item in algorithm_overrides}
    if "elites" in cfg.algorithm and "algorithm.elites" not in given:
        # MPPI's CEM elites (unused by method=mppi) must not outnumber fewer samples.
        cfg.algorithm.elites = min(cfg.algorithm.elites, cfg.algorithm.samples)
    base = {
        "seed": seed,
        "device": device,
        "algorithm": OmegaConf.to_container(cfg.algorithm, resolve=True),
        "model": OmegaConf.to_container(cfg.model, resolve=True),
    }
    # A bad setting fails now, not at the first layout.
    validate_config({**base, "scenario": dataclasses.asdict(ScenarioConfig())})

    def factory(scenario: ScenarioConfig) -> Any:
        settings = validate_config({**base, "scenario": dataclasses.asdict(scenario)})
        return build_algorithm(settings)

    return factory


# ---------------------------------------------------------------------- command line
def _cell(value: float, spread: float | None = None) -> str:
    if spread is None:
        return f"{value:>20.3f}"
    return f"{value:>11.3f} +- {spread:<5.3f}"


def format_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The table: per method, its training-layout row and its unseen-layouts row."""
    head = f"{'method':<11}{'layouts':<13}" + "".join(f"{c:>20}" for c in COLUMNS.values())
    lines = [head + f"{'AoI gap':>10}"]
    for name, result in results.items():
        trained, unseen = result["training_layout"], result["unseen_layouts"]
        lines.append(f"{name:<11}{'training':<13}" + "".join(_cell(trained[k]) for k in COLUMNS))
        gap = unseen["time_avg_aoi"] - trained["time_avg_aoi"]
        label = f"unseen ({unseen['layouts']})"
        lines.append(
            f"{'':<11}{label:<13}"
            + "".join(_cell(unseen[k], unseen[f"{k}_layout_std"]) for k in COLUMNS)
            + f"{gap:>+10.3f}"
        )
    lines.append(
        "unseen: mean over layouts of each layout's mean over episodes +- std across layouts; "
        "AoI gap: unseen minus training"
    )
    return "\n".join(lines)


def _methods(text: str | None, has_checkpoint: bool) -> list[str]:
    if text is None:
        return [m for m in METHODS if has_checkpoint or m != "checkpoint"]
    methods = [m.strip() for m in text.split(",") if m.strip()]
    if not methods or len(set(methods)) != len(methods):
        raise ValueError(f"--methods must list distinct method names, got {text!r}")
    if "checkpoint" in methods and not has_checkpoint:
        raise ValueError("--methods names checkpoint but no --checkpoint was given")
    return methods


def main(argv: Sequence[str] | None = None) -> dict[str, dict[str, Any]]:
    from marl_uav.console.plugins import PLUGINS_HELP, load_plugins, take_plugins

    plugins, argv = take_plugins(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.experiments.research.generalisation",
        description=__doc__.splitlines()[0],
        epilog=PLUGINS_HELP,
    )
    parser.add_argument("--checkpoint", default=None, help="a run directory or a .pt file")
    parser.add_argument("--episodes", type=int, default=16, help="episodes per layout")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument(
        "--methods", default=None, help=f"comma-separated subset of {','.join(METHODS)}"
    )
    parser.add_argument(
        "--layouts", type=int, default=len(UNSEEN_LAYOUT_SEEDS), help="first N unseen layouts"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"seed of the starts (default: the run's final_eval_seed, else {DEFAULT_SEED})",
    )
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="scenario.KEY=VALUE",
        help="scenario field for every method's evaluation (repeatable)",
    )
    parser.add_argument("--scenario", default="paper", help="preset without --checkpoint")
    parser.add_argument("--mppi-samples", type=int, default=None)
    parser.add_argument("--mppi-horizon", type=int, default=None)
    parser.add_argument("--mppi-iterations", type=int, default=None)
    parser.add_argument(
        "--mppi-proposal", default=None, help="the planner's proposal: a run folder or export"
    )
    parser.add_argument("--device", default="cpu", help="cpu, cuda[:N] or auto")
    parser.add_argument("--threads", type=int, default=1, help="intra-op torch threads")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    args = parser.parse_args(argv)
    load_plugins(plugins)

    from marl_uav.training.config import resolve_device

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if not 1 <= args.layouts <= len(UNSEEN_LAYOUT_SEEDS):
        raise ValueError(
            f"--layouts must be in [1, {len(UNSEEN_LAYOUT_SEEDS)}], got {args.layouts}"
        )
    warnings.filterwarnings("ignore", message=".*PettingZoo in TorchRL is tested.*")
    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    methods = _methods(args.methods, args.checkpoint is not None)
    overrides = parse_overrides(args.override)

    factories: dict[str, PolicyFactory] = {}
    info: dict[str, Any] = {}
    if args.checkpoint is not None:
        factory, scenario, info = load_checkpoint_factory(args.checkpoint, overrides, device)
        if "checkpoint" in methods:
            factories["checkpoint"] = factory
        seed = info["final_eval_seed"] if args.seed is None else args.seed
        seed = DEFAULT_SEED if seed is None else seed
    else:
        scenario = make_scenario(args.scenario, **overrides)
        seed = DEFAULT_SEED if args.seed is None else args.seed
    planner = {
        "samples": args.mppi_samples,
        "horizon": args.mppi_horizon,
        "iterations": args.mppi_iterations,
        "proposal": args.mppi_proposal,
    }
    mppi = [f"algorithm.{key}={value}" for key, value in planner.items() if value is not None]
    for name in methods:
        if name != "checkpoint":
            factories[name] = algorithm_factory(name, seed, device, mppi if name == "mppi" else ())
    factories = {name: factories[name] for name in methods}

    unseen = UNSEEN_LAYOUT_SEEDS[: args.layouts]
    unseen_text = f"{unseen[0]}-{unseen[-1]}" if len(unseen) > 1 else str(unseen[0])
    source = (
        f"{info['algorithm']} checkpoint {info['checkpoint']} ({info['frames']:,} frames)"
        if info
        else "no checkpoint"
    )
    print(
        f"{source}; scenario '{scenario.name}' ({scenario.n_sn} SNs, {scenario.n_uav} UAVs); "
        f"{args.episodes} episodes per layout from seed {seed}; training layout_seed "
        f"{scenario.layout_seed}; unseen layout seeds {unseen_text}; device {device}"
    )
    if info.get("eval_seed") == seed:
        print(f"note: seed {seed} is the run's periodic evaluation seed", file=sys.stderr)
    if info.get("resample_sns"):
        print(
            "note: the run trained with resample_sns=true (a new layout every episode); its "
            "training-layout row is the layout of its layout_seed",
            file=sys.stderr,
        )
    devices = (info.get("trained_device", device), device)
    if devices[0] != device and any(d.startswith("cuda") for d in devices):
        # CUDA generators draw other numbers than the CPU's from the same seed.
        print(
            f"note: trained on {info['trained_device']}, evaluated on {device}: the layout "
            "and starts drawn from a seed depend on the device's generator",
            file=sys.stderr,
        )
    results = generalisation(
        factories,
        scenario,
        args.episodes,
        seed,
        args.layouts,
        device,
        progress=not args.no_progress,
    )
    print(format_table(results))
    bad = [
        f"{name}.{part}.{key}"
        for name, result in results.items()
        for part in LAYOUT_GROUPS
        for key, value in result[part].items()
        if not math.isfinite(value)
    ]
    if bad:
        print(f"note: non-finite metrics {bad}", file=sys.stderr)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    try:
        main()
    except (ValueError, KeyError, FileNotFoundError, pickle.UnpicklingError) as err:
        # A bad option or checkpoint: its message (which names the key or file), not a
        # traceback.
        sys.exit(f"error: {err.args[0] if err.args else err}")
