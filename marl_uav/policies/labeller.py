"""Label simulator states with the MPPI planner's action, many states per planning call.

The teacher of ``algorithm=dagger`` (``marl_uav.algorithms.dagger``). A state is a
simulator snapshot (``SimulatorState``: UAV and SN positions, AoI, slot) kept as a row of a
TorchRL storage (``LazyMemmapStorage``), beside whatever the student reads there (its
observation, or its window and mask). Its label is the first action of the planner's best
plan and that plan's predicted return (and greedy's, from the same state).

Batching: one planning call labels ``chunk`` states at once. ``MPPIPlanner`` branches its
``B`` states into ``B K`` environments and rolls them out in one batched ``Simulator.step``
per slot, so a chunk of 64 states is one ``(64 K)``-environment rollout instead of 64
Python-driven small ones (``marl_uav.bench.labeller`` measures it).

Resumable by shards: ``label_states`` labels chunk ``i`` into ``shard_<i>`` (a tensordict
memmap directory, the format of ``LazyMemmapStorage``), written under a temporary name and
renamed, so a shard is either whole or absent. A job killed at any moment goes on from the
first missing shard: each shard's planner noise is seeded by its index, so the resumed job's
labels are the ones the uninterrupted job would have written, none twice and none lost.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.data import LazyMemmapStorage

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.simulator import SimulatorState
from marl_uav.policies.mppi import MPPIPlanner

# The snapshot's fields, top-level keys of a state row.
SNAPSHOT_KEYS = ("uav_pos", "sn_pos", "aoi", "t")
# What a label adds to its state row.
LABEL_ACTION = "label_action"  # (U, 2) the first action of the planner's best plan
LABEL_VALUE = "label_value"  # () its predicted return (fleet reward over the horizon)
GREEDY_VALUE = "greedy_value"  # () greedy's predicted return from the same state
# () the proposal's (the student's closed loop) predicted return, if the labeller keeps it
PROPOSAL_VALUE = "proposal_value"
STATE_INDEX = "state_index"  # () the row's index in the labelled states
JOB = "job.json"
EMPTY = "empty"
SHARD = "shard_{:06d}"


@dataclasses.dataclass
class PlannerSettings:
    """The teacher's settings (``MPPIPlanner``'s arguments; defaults: ``algorithm=mppi``'s)."""

    samples: int = 256
    horizon: int = 30
    iterations: int = 3
    temperature: float = 0.5
    noise_std: float = 0.3
    discount: float = 1.0
    method: str = "mppi"
    elites: int = 16


def snapshot_rows(state: SimulatorState) -> TensorDict:
    """``state`` as ``B`` storage rows (``SNAPSHOT_KEYS``)."""
    return TensorDict({k: getattr(state, k) for k in SNAPSHOT_KEYS}, batch_size=[state.num_envs])


def state_of_rows(rows: TensorDictBase) -> SimulatorState:
    """The ``SimulatorState`` that storage rows hold (the step draws no random numbers, so
    any generator state will do)."""
    return SimulatorState(
        uav_pos=rows.get("uav_pos").to(torch.float32),
        sn_pos=rows.get("sn_pos").to(torch.float32),
        aoi=rows.get("aoi").to(torch.float32),
        t=rows.get("t").to(torch.long),
        generator_state=torch.Generator().get_state(),
    )


class Labeller:
    """The planner's labels for batches of states.

    Args:
        scenario: the planner's model.
        settings: the planner's settings.
        chunk: states per planning call (and per shard of ``label_states``).
        seed: base seed; the labels of chunk ``i`` use the planner noise seeded ``seed + i``.
        num_threads: intra-op threads while planning (``None``: torch's setting).
        proposal: an ``obs -> action`` policy added as a candidate beside greedy (the
            student as warm start, ``MPPIPlanner``'s ``proposal``); ``None``: greedy only.
    """

    def __init__(
        self,
        scenario: ScenarioConfig,
        settings: PlannerSettings | None = None,
        chunk: int = 64,
        seed: int = 0,
        num_threads: int | None = 1,
        proposal: Callable[[Tensor], Tensor] | None = None,
        keep_proposal_value: bool = False,
    ) -> None:
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1, got {chunk}")
        self.settings = settings or PlannerSettings()
        if keep_proposal_value and (proposal is None or self.settings.samples < 3):
            raise ValueError(
                "keep_proposal_value needs a proposal and samples >= 3 (the proposal is the "
                "third fixed candidate)"
            )
        self.keep_proposal_value = keep_proposal_value
        self.scenario = scenario
        self.chunk = chunk
        self.seed = seed
        self.planner = MPPIPlanner(
            scenario,
            **dataclasses.asdict(self.settings),
            seed=seed,
            num_threads=num_threads,
            proposal=proposal,
        )

    def plan_chunk(self, rows: TensorDictBase, index: int) -> TensorDict:
        """The labels of ``rows`` (at most ``chunk`` states; chunk ``index``) as a new
        TensorDict: ``LABEL_ACTION``, ``LABEL_VALUE``, ``GREEDY_VALUE`` (and
        ``PROPOSAL_VALUE`` with ``keep_proposal_value``)."""
        self.planner.reset()  # a label depends on its state and seed only, not on a past plan
        self.planner.generator.manual_seed(self.seed + index)
        plan = self.planner.plan(state_of_rows(rows))
        labels = {
            LABEL_ACTION: plan.action,
            LABEL_VALUE: plan.value,
            GREEDY_VALUE: plan.greedy_value,
        }
        if self.keep_proposal_value:
            labels[PROPOSAL_VALUE] = plan.proposal_value
        return TensorDict(labels, batch_size=rows.batch_size)

    def label(self, rows: TensorDictBase, index: int, start: int = 0) -> TensorDict:
        """``rows`` with their labels and ``STATE_INDEX`` (``start``, ``start + 1``, ...)."""
        out = rows.to_tensordict() if hasattr(rows, "to_tensordict") else rows.clone()
        out.update(self.plan_chunk(rows, index))
        out.set(STATE_INDEX, torch.arange(start, start + rows.shape[0]))
        return out

    def job(self, num_states: int) -> dict[str, Any]:
        """What decides a job's labels: a resumed job must match it."""
        return {
            "num_states": num_states,
            "chunk": self.chunk,
            "seed": self.seed,
            "settings": dataclasses.asdict(self.settings),
            "proposal": self.planner.proposal is not None,
            "scenario": self.scenario.name,
            # only when kept: the jobs of labellers before it read the same
            **({"proposal_value": True} if self.keep_proposal_value else {}),
        }


# ---------------------------------------------------------------------- on disk
def _atomic_dir(write: Callable[[Path], None], final: Path) -> None:
    """``write(tmp)`` into a fresh temporary directory, then rename it to ``final``."""
    tmp = final.with_name(f".{final.name}.tmp")
    if tmp.exists():  # left by a job killed while writing
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    write(tmp)
    os.replace(tmp, final)


def save_states(rows: TensorDictBase, path: str | Path) -> LazyMemmapStorage | TensorDict:
    """Keep ``rows`` in a ``LazyMemmapStorage`` dumped atomically to ``path`` (which must
    not exist yet); returns the storage (no rows: an empty TensorDict, and a marker file)."""
    path = Path(path)
    if rows.shape[0] == 0:
        _atomic_dir(lambda tmp: (tmp / EMPTY).touch(), path)
        return TensorDict({}, batch_size=[0])
    storage = LazyMemmapStorage(rows.shape[0])
    storage.set(torch.arange(rows.shape[0]), rows)
    _atomic_dir(storage.dumps, path)
    return storage


def load_states(path: str | Path) -> LazyMemmapStorage | TensorDict:
    """The storage ``save_states`` wrote to ``path``."""
    path = Path(path)
    if (path / EMPTY).exists():
        return TensorDict({}, batch_size=[0])
    meta = json.loads((path / "storage_metadata.json").read_text())
    size = meta.get("len", meta.get("_len"))
    storage = LazyMemmapStorage(int(size) if size else 1)
    storage.loads(path)
    return storage


def label_states(
    states: LazyMemmapStorage | TensorDictBase,
    out_dir: str | Path,
    labeller: Labeller,
    on_shard: Callable[[str, int], None] | None = None,
) -> TensorDict:
    """Label every state of ``states`` into shards under ``out_dir``, skipping the shards
    already there (a resumed job); returns all labels in state order.

    Args:
        states: the rows to label (a storage or a TensorDict).
        out_dir: where the shards go (created; outside git, e.g. the run directory).
        labeller: the teacher; a resumed job must use the same settings (``job.json``).
        on_shard: called as ``on_shard("written", i)`` once shard ``i``'s files are written
            under their temporary name and ``on_shard("saved", i)`` once it is renamed (a
            test kills the job there).

    Raises:
        ValueError: ``out_dir`` holds a job of other settings or another number of states.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n = len(states)
    job = labeller.job(n)
    job_path = out_dir / JOB
    if job_path.exists():
        saved = json.loads(job_path.read_text())
        if saved != job:
            raise ValueError(f"{out_dir} holds another labelling job: {saved} != {job}")
    else:
        tmp = job_path.with_name(f".{JOB}.tmp")
        tmp.write_text(json.dumps(job, indent=2))
        os.replace(tmp, job_path)
    for i in range(math.ceil(n / labeller.chunk)):
        final = out_dir / SHARD.format(i)
        if final.exists():
            continue
        start, stop = i * labeller.chunk, min(n, (i + 1) * labeller.chunk)
        rows = (
            states[start:stop]
            if isinstance(states, TensorDictBase)
            else states.get(slice(start, stop))
        )
        labels = labeller.label(rows, i, start)

        def write(tmp: Path, labels: TensorDict = labels, i: int = i) -> None:
            labels.memmap(tmp)
            if on_shard is not None:
                on_shard("written", i)

        _atomic_dir(write, final)
        if on_shard is not None:
            on_shard("saved", i)
    return load_labels(out_dir)


def shard_paths(out_dir: str | Path) -> list[Path]:
    """The whole shards under ``out_dir``, in order."""
    return sorted(p for p in Path(out_dir).glob("shard_*") if p.is_dir())


def load_labels(out_dir: str | Path) -> TensorDict:
    """Every whole shard under ``out_dir``, concatenated in state order (in memory)."""
    shards = [TensorDict.load_memmap(p).to_tensordict() for p in shard_paths(out_dir)]
    if not shards:
        return TensorDict({}, batch_size=[0])
    return torch.cat(shards, 0)
