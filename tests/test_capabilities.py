"""What an algorithm declares (``marl_uav.algorithms.capabilities``), the trainer does.

A toy algorithm from outside the package, registered with ``register_algorithm`` like a
plugin, declares no random warm-up and a start from a trained actor; the trainer, which is
not edited, collects no random frame and loads the actor at frame 0. A declaration the class
does not implement fails at registration, naming the algorithm and what is missing.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn

from marl_uav.algorithms import register_algorithm, registered_algorithms
from marl_uav.algorithms.base import Algorithm, Losses
from marl_uav.algorithms.capabilities import BuildContext, Capabilities
from marl_uav.algorithms.config import AlgorithmConfig
from marl_uav.checks import ConfigError
from marl_uav.envs.keys import ACTION, OBSERVATION
from marl_uav.training.checkpoint import load_checkpoint
from marl_uav.training.config import compose_config
from marl_uav.training.trainer import train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4", "+model=mlp"]
# Two random batches of 200 frames, were the warm-up collected.
WARM_UP = ["trainer.init_random_frames=400"]
# What the toys saw: one entry per collected batch, and the starts they were handed.
seen_batches: list[dict[str, Any]] = []
seen_starts: list[dict[str, Any]] = []


@dataclass
class ToyConfig(AlgorithmConfig):
    """A constant action to learn; ``init_actor`` is what ``pretrained_start`` reads."""

    lr: float = 0.1
    compile: bool | None = False
    # the trained actor to start from (a run directory or checkpoint), or None
    init_actor: str | None = None


class Constant(nn.Module):
    """Every UAV's action is ``tanh(bias)``: any random frame differs from it."""

    def __init__(self) -> None:
        super().__init__()
        self.bias = nn.Parameter(torch.zeros(2))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.bias).expand(*obs.shape[:-1], 2)


class Toy(Algorithm):
    """Learns ``tanh(bias) -> 0.5``; records each batch and each start it is handed."""

    capabilities: ClassVar[Capabilities] = Capabilities(random_warmup=False, pretrained_start=True)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.net = Constant()
        self._policy = TensorDictModule(self.net, in_keys=[OBSERVATION], out_keys=[ACTION])
        self.setup_optimizer()

    @property
    def policy(self) -> TensorDictModule:
        return self._policy

    def samples(self, batch: TensorDictBase) -> Iterator[TensorDictBase]:
        actions = batch.get(ACTION)
        mine = torch.tanh(self.net.bias.detach()).expand_as(actions)
        seen_batches.append({"name": self.name, "by_policy": bool(torch.equal(actions, mine))})
        yield batch

    def losses(self, sample: TensorDictBase, step_actor: bool) -> Losses:
        return {"loss_toy": (torch.tanh(self.net.bias) - 0.5).square().sum()}, {}

    def parameter_groups(self) -> list[dict[str, Any]]:
        return [{"params": list(self.net.parameters())}]

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "net": self.net.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.net.load_state_dict(state["net"])

    # ----------------------------------------------------------------- pretrained_start
    def check_student(self, config: dict[str, Any]) -> None:
        seen_starts.append({"checked": config["algorithm"]["name"]})

    def load_actor(self, trained: Algorithm) -> None:
        self.net.load_state_dict(trained.net.state_dict())
        seen_starts.append({"loaded_frames": trained.frames, "bias": trained.net.bias.tolist()})


class ToyWithWarmUp(Toy):
    """The same toy, declaring the default: a random warm-up, no pretrained start."""

    capabilities: ClassVar[Capabilities] = Capabilities()


register_algorithm("toy_start", ToyConfig)(Toy)
register_algorithm("toy_warm_up", ToyConfig)(ToyWithWarmUp)


def metric_frames(run_dir: Path) -> list[int]:
    with (run_dir / "metrics.csv").open() as f:
        return [int(float(row["frames"])) for row in csv.DictReader(f)]


def test_the_trainer_honours_a_declared_warm_up_and_a_pretrained_start(tmp_path: Path) -> None:
    seen_batches.clear()
    seen_starts.clear()
    # No warm-up declared: every batch is the policy's, although init_random_frames asks 400.
    first = tmp_path / "first"
    train(compose_config([*TINY, "algorithm=toy_start", *WARM_UP]), first)
    assert [b["by_policy"] for b in seen_batches] == [True] * 4
    assert metric_frames(first) == [400, 800] and not seen_starts  # no init_actor: a fresh start

    # A start from the first run's actor: checked, loaded and scored at frame 0.
    seen_batches.clear()
    second = tmp_path / "second"
    train(compose_config([*TINY, "algorithm=toy_start", f"algorithm.init_actor={first}"]), second)
    trained = load_checkpoint(first / "checkpoints" / "last.pt")
    bias = trained["algorithm"]["net"]["bias"].tolist()
    assert bias != [0.0, 0.0]  # it learned: the loaded weights are not a fresh build's
    assert seen_starts == [{"checked": "toy_start"}, {"loaded_frames": 800, "bias": bias}]
    assert metric_frames(second) == [0, 400, 800]
    assert [b["by_policy"] for b in seen_batches] == [True] * 4

    # The default declaration: the trainer's random warm-up comes first.
    seen_batches.clear()
    train(compose_config([*TINY, "algorithm=toy_warm_up", *WARM_UP]), tmp_path / "warm_up")
    assert [b["by_policy"] for b in seen_batches] == [False, False, True, True]


def test_a_build_context_reaches_the_constructor(tmp_path: Path) -> None:
    from marl_uav.training.config import validate_config
    from marl_uav.training.factory import build_algorithm

    settings = validate_config(compose_config([*TINY, "algorithm=toy_start", "seed=3"]))
    algo = build_algorithm(settings, run_dir=tmp_path)
    assert algo.context == BuildContext(seed=3, run_dir=tmp_path)
    assert algo.run_dir == tmp_path and algo.frames == 0 and algo.pretrained_actor is None


# --------------------------------------------------------------------------- bad input
def _register(name: str, capabilities: Capabilities, config: type = ToyConfig, **body: Any):
    body = {"capabilities": capabilities, "__module__": __name__, **body}
    builder = type(name.title(), (Toy,), body)
    return register_algorithm(name, config)(builder)


@dataclass
class PlainConfig(AlgorithmConfig):
    """Neither init_actor nor proposal."""


def _no_context(self, cfg, model, scenario, env, device) -> None:
    Toy.__init__(self, cfg, model, scenario, env, device)


@pytest.mark.parametrize(
    ("capabilities", "config", "body", "missing"),
    [
        (Capabilities(pretrained_start=True), ToyConfig, {"load_actor": None}, "load_actor()"),
        (Capabilities(pretrained_start=True), PlainConfig, {}, "PlainConfig.init_actor"),
        (Capabilities(proposal=True), ToyConfig, {}, "ToyConfig.proposal"),
        (Capabilities(on_policy=True), ToyConfig, {}, "random_warmup=False"),
        (Capabilities(), ToyConfig, {"__init__": _no_context}, "context="),
    ],
)
def test_a_capability_declared_but_not_implemented_fails_at_registration(
    capabilities: Capabilities, config: type, body: dict[str, Any], missing: str
) -> None:
    with pytest.raises(ConfigError, match=r"algorithm 'toy_bad' \(test_capabilities\.") as err:
        _register("toy_bad", capabilities, config, **body)
    assert missing in str(err.value) and "\n" not in str(err.value)
    assert "toy_bad" not in registered_algorithms()
