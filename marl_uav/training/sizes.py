"""Training across sizes: one fleet and field size per collected batch.

With ``scenario.n_uav_choices`` / ``scenario.n_sn_choices`` (``ScenarioConfig.size_choices``)
the trainer collects through a ``SizeDrawnCollector`` instead of one TorchRL ``Collector``.
Before each batch it draws one ``(n_uav, n_sn)`` (balanced: ``size_index``), switches the
algorithm to it (``Algorithm.set_scenario``: the same weights, its set modules read that
size) and collects the batch with that size's own ``Collector`` on that size's env
(``ScenarioConfig.at_size``: the field by ``scenario.area_rule``, a new SN layout every
reset), built at the size's first draw; when the size comes again its environments go on
with their episodes. A batch holds one size, so nothing is padded.

The draw of batch ``i`` depends only on the run's seed and ``i`` (``size_index``), so a run
resumed at ``i`` batches draws what the uninterrupted run would have. Evaluations stay at
the scenario's own ``n_uav`` / ``n_sn`` (``marl_uav.training.factory.evaluate_policy``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from marl_uav.algorithms.base import Algorithm
from marl_uav.core.config import ScenarioConfig
from marl_uav.training.config import Settings
from marl_uav.training.environment import make_environment, model_window

# The draws' stream, apart from every other use of the run's seed.
_SIZE_STREAM = 0x5123
# Each size's envs are seeded this far apart (and apart from the base env's seed).
_SIZE_SEED_STRIDE = 1_000_003


def size_index(seed: int, batch: int, sizes: int) -> int:
    """Which of ``sizes`` sizes batch number ``batch`` of a run seeded ``seed`` has.

    Balanced: every block of ``sizes`` consecutive batches is a permutation of the sizes
    (drawn from the seed and the block), so each size gets the same share of the batches and
    none is left out once a run has ``sizes`` batches. Independent draws left 4 of 12 sizes
    without a single batch in a 12-batch DAgger run.
    """
    block, position = divmod(batch, sizes)
    order = np.random.default_rng([_SIZE_STREAM, seed, block]).permutation(sizes)
    return int(order[position])


class SizeDrawnCollector:
    """The trainer's collector when the scenario draws sizes (the module docstring).

    Args:
        settings: the run's validated config (its scenario has choices).
        algo: the algorithm, declaring ``Capabilities.any_size`` (checked at start-up).
        make_collector: ``env -> Collector`` of the policy on ``env``, endless
            (``total_frames=-1``): the trainer's settings.
        frames: the frames the run has already (a resumed run's).
    """

    def __init__(
        self,
        settings: Settings,
        algo: Algorithm,
        make_collector: Callable[[EnvBase], Collector],
        frames: int = 0,
    ) -> None:
        scenario = settings.scenario
        self.settings = settings
        self.algo = algo
        self.make_collector = make_collector
        self.sizes = scenario.size_choices()
        self.scenarios = [scenario.at_size(*size) for size in self.sizes]
        self.frames = frames
        self.total_frames = settings.trainer.total_frames
        num_envs = settings.env.num_envs
        self.requested_frames_per_batch = settings.trainer.frames_per_batch
        # TorchRL's Collector rounds a batch up to whole steps of all environments.
        self.batch_frames = -(-self.requested_frames_per_batch // num_envs) * num_envs
        self.first_frames = frames  # seeds the envs of a resumed run apart
        self.envs: dict[int, EnvBase] = {}
        self.collectors: dict[int, Collector] = {}
        self.iterators: dict[int, Iterator[TensorDictBase]] = {}
        self.last: tuple[int, int] | None = None

    def __iter__(self) -> Iterator[TensorDictBase]:
        """Batches until the budget, each at a drawn size; the algorithm is left at it."""
        while self.frames < self.total_frames:
            k = size_index(self.settings.seed, self.frames // self.batch_frames, len(self.sizes))
            if k not in self.collectors:
                self.envs[k] = self._make_env(k)
                # First the policy fits the env: the collector runs it once when built.
                self.algo.set_scenario(self.scenarios[k], self.envs[k])
                self.collectors[k] = self.make_collector(self.envs[k])
                self.iterators[k] = iter(self.collectors[k])
            self.algo.set_scenario(self.scenarios[k], self.envs[k])
            batch = next(self.iterators[k])
            self.frames += batch.numel()
            self.last = self.sizes[k]
            yield batch

    def batch_metrics(self) -> dict[str, float]:
        """The last batch's size, as metrics (``metrics.csv`` averages them per row)."""
        if self.last is None:
            return {}
        return {"train_n_uav": float(self.last[0]), "train_n_sn": float(self.last[1])}

    def trained_sizes(self) -> list[list[int]]:
        """``[[n_uav, n_sn], ...]``: the sizes its batches had, a resumed run's earlier ones
        too (the draws are the seed's), for the checkpoint: a size among the choices that no
        batch drew is not one the policy trained at."""
        batches = range(self.frames // self.batch_frames)
        drawn = {self.sizes[size_index(self.settings.seed, i, len(self.sizes))] for i in batches}
        return [list(size) for size in sorted(drawn)]

    def shutdown(self) -> None:
        for collector in self.collectors.values():
            collector.shutdown()

    def _make_env(self, k: int) -> EnvBase:
        settings = self.settings
        env = make_environment(
            self.scenarios[k],
            settings.env.num_envs,
            window=model_window(settings.model),
            backend=settings.env.backend,
            device=settings.device,
        )
        env.set_seed(settings.seed + self.first_frames + _SIZE_SEED_STRIDE * (k + 1))
        return env


def describe_sizes(scenario: ScenarioConfig) -> str:
    """``2-3 UAVs x 10-20 SNs (area_rule=density)``-like words for the run's first line."""
    uavs = sorted({u for u, _ in scenario.size_choices()})
    sns = sorted({n for _, n in scenario.size_choices()})
    return (
        f"{'/'.join(map(str, uavs))} UAVs x {'/'.join(map(str, sns))} SNs "
        f"(area_rule={scenario.area_rule})"
    )
