"""What an algorithm declares to the trainer, and what it is handed when it is built.

As BenchMARL's ``AlgorithmConfig`` says what the experiment must do for it (``on_policy()``,
``supports_continuous_actions()``), a class here declares ``capabilities`` (a
``Capabilities``): whether the trainer collects random warm-up frames first, whether a
fresh run may start from a trained actor, whether it takes a trained proposal policy,
whether it trains across sizes.
``register_algorithm`` checks that what is declared is implemented
(``check_capabilities``), so a wrong declaration fails at registration, naming the
algorithm; ``marl_uav.training.factory.build_algorithm`` hands the constructor a
``BuildContext`` (the run's seed and directory, the loaded proposal). The trainer reads the
declaration and has no per-algorithm branch.

Light on purpose (no torch): the registry imports it.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marl_uav.checks import ConfigError

# What a class that declares ``pretrained_start`` implements: ``check_student(config)`` is
# called with the trained run's saved config before it is built (a misfit fails in one line),
# then ``load_actor(trained)`` with the loaded algorithm.
PRETRAINED_HOOKS = ("check_student", "load_actor")
# What a class that declares ``any_size`` implements: the modules ``set_scenario`` resizes.
ANY_SIZE_HOOKS = ("sized_modules",)
# The config field each capability reads.
INIT_ACTOR, PROPOSAL = "init_actor", "proposal"


@dataclass(frozen=True)
class Capabilities:
    """What the trainer must do for an algorithm (a class variable, ``capabilities``)."""

    # learns from the batch its current policy just collected (PPO): benches and docs read it
    on_policy: bool = False
    # the trainer collects trainer.init_random_frames uniform random frames before the first
    # update (replay learners); an on-policy learner must not (random actions have no
    # log-probs), nor a learner that labels its own visits (DAgger)
    random_warmup: bool = True
    # algorithm.init_actor may name a trained actor: a fresh run loads it (PRETRAINED_HOOKS),
    # scores it at frame 0 before any update and collects no random warm-up frames
    pretrained_start: bool = False
    # algorithm.proposal may name a trained policy: build_algorithm loads it and hands its
    # deterministic evaluation policy in as BuildContext.proposal
    proposal: bool = False
    # trains across sizes (scenario.n_uav_choices / n_sn_choices): the trainer switches it
    # to each batch's size with Algorithm.set_scenario, which resizes sized_modules() (the
    # same weights); whatever it keeps between batches keeps each sample's size
    any_size: bool = False


@dataclass(frozen=True)
class BuildContext:
    """What ``build_algorithm`` hands an algorithm's constructor (``context=``)."""

    # the run's seed (seeds e.g. the random heuristic)
    seed: int = 0
    # the run's directory, for data kept on disk (DAgger's labels, a fine-tune's
    # demonstrations); None outside a training run (an evaluation, a bench)
    run_dir: Path | None = None
    # algorithm.proposal's trained policy, loaded (only with Capabilities.proposal)
    proposal: Callable[..., Any] | None = None
    # the frames behind the weights it is about to be loaded with (load_trained); 0: fresh
    frames: int = 0


def check_capabilities(name: str, builder: type, config_class: type) -> None:
    """Refuse a class whose declared ``capabilities`` it does not implement.

    Raises:
        ConfigError: one line naming the algorithm, its class and every missing piece.
    """
    where = f"algorithm {name!r} ({builder.__module__}.{builder.__qualname__})"
    caps = getattr(builder, "capabilities", None)
    if not isinstance(caps, Capabilities):
        raise ConfigError(f"{where}: capabilities must be a Capabilities, got {caps!r}")
    fields = {f.name for f in dataclasses.fields(config_class)}
    missing = []
    if caps.on_policy and caps.random_warmup:
        missing.append(
            "on_policy=True needs random_warmup=False (random actions have no log-probs)"
        )
    if caps.pretrained_start:
        missing += [
            f"pretrained_start=True needs a method {hook}()"
            for hook in PRETRAINED_HOOKS
            if not callable(getattr(builder, hook, None))
        ]
        if INIT_ACTOR not in fields:
            missing.append(f"pretrained_start=True needs {config_class.__name__}.{INIT_ACTOR}")
    if caps.any_size:
        missing += [
            f"any_size=True needs a method {hook}()"
            for hook in ANY_SIZE_HOOKS
            if not callable(getattr(builder, hook, None))
        ]
    if caps.proposal and PROPOSAL not in fields:
        missing.append(f"proposal=True needs {config_class.__name__}.{PROPOSAL}")
    if not _takes_context(builder):
        missing.append("its __init__ must take context= (a BuildContext) and pass it on")
    if missing:
        raise ConfigError(f"{where} cannot be registered: {'; '.join(missing)}")


def _takes_context(builder: type) -> bool:
    parameters = inspect.signature(builder).parameters.values()
    return any(p.name == "context" or p.kind is p.VAR_KEYWORD for p in parameters)
