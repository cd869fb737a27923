"""The batched labeller: its labels are the planner's, and a killed job resumes by shards."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch

from marl_uav.core import make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.policies.labeller import (
    GREEDY_VALUE,
    LABEL_ACTION,
    LABEL_VALUE,
    STATE_INDEX,
    Labeller,
    PlannerSettings,
    label_states,
    load_states,
    save_states,
    shard_paths,
    snapshot_rows,
)
from marl_uav.policies.mppi import MPPIPlanner

TINY = PlannerSettings(samples=8, horizon=4, iterations=2, elites=4)


def visited_states(num_envs: int = 10, slots: int = 5) -> tuple[Simulator, torch.Tensor]:
    """A small scenario's states after a few random slots (deterministic)."""
    sim = Simulator(make_scenario("small"), num_envs, seed=1)
    sim.reset()
    gen = torch.Generator().manual_seed(2)
    for _ in range(slots):
        sim.step(torch.rand(num_envs, 2, 2, generator=gen) * 2 - 1)
    return sim


def test_labels_are_the_planners_first_action(tmp_path: Path) -> None:
    sim = visited_states()
    snapshot = sim.snapshot()
    labeller = Labeller(sim.config, TINY, chunk=4, seed=3)
    labels = label_states(
        save_states(snapshot_rows(snapshot), tmp_path / "states"), tmp_path / "labels", labeller
    )
    assert labels.shape == (10,)
    assert torch.equal(labels[STATE_INDEX], torch.arange(10))
    assert len(shard_paths(tmp_path / "labels")) == 3  # 4 + 4 + 2
    for shard, (start, stop) in enumerate([(0, 4), (4, 8), (8, 10)]):
        # The planner as algorithm=mppi builds it, seeded with the shard's seed, planning from
        # the simulator's own snapshot of those environments.
        planner = MPPIPlanner(sim.config, **vars(TINY), seed=3 + shard)
        state = type(snapshot)(
            uav_pos=snapshot.uav_pos[start:stop],
            sn_pos=snapshot.sn_pos[start:stop],
            aoi=snapshot.aoi[start:stop],
            t=snapshot.t[start:stop],
            generator_state=snapshot.generator_state,
        )
        plan = planner.plan(state)
        assert torch.equal(labels[LABEL_ACTION][start:stop], plan.action)
        assert torch.equal(labels[LABEL_VALUE][start:stop], plan.value)
    # Elitist: greedy's sequence is a candidate, so no label scores below it.
    assert (labels[LABEL_VALUE] >= labels[GREEDY_VALUE]).all()


def test_labels_depend_on_the_state_and_seed_only(tmp_path: Path) -> None:
    rows = snapshot_rows(visited_states().snapshot())
    labeller = Labeller(make_scenario("small"), TINY, chunk=4, seed=3)
    first = label_states(rows, tmp_path / "a", labeller)
    again = label_states(rows, tmp_path / "b", labeller)  # the planner's last plan is forgotten
    assert torch.equal(first[LABEL_ACTION], again[LABEL_ACTION])
    other = label_states(rows, tmp_path / "c", Labeller(make_scenario("small"), TINY, 4, seed=4))
    assert not torch.equal(first[LABEL_ACTION], other[LABEL_ACTION])


def test_a_job_of_other_settings_is_refused(tmp_path: Path) -> None:
    rows = snapshot_rows(visited_states().snapshot())
    label_states(rows, tmp_path, Labeller(make_scenario("small"), TINY, chunk=4))
    with pytest.raises(ValueError, match="another labelling job"):
        label_states(rows, tmp_path, Labeller(make_scenario("small"), TINY, chunk=5))


JOB = """
import os, signal, sys
from pathlib import Path
sys.path.insert(0, {tests!r})
from test_labeller import TINY, visited_states
from marl_uav.core import make_scenario
from marl_uav.policies.labeller import Labeller, label_states, load_states, save_states
from marl_uav.policies.labeller import snapshot_rows

root = Path({root!r})
if not (root / "states").exists():
    save_states(snapshot_rows(visited_states().snapshot()), root / "states")

def kill(stage, shard):
    # Killed while shard 2's files are written, before it is renamed into place.
    if stage == "written" and shard == 2:
        os.kill(os.getpid(), signal.SIGKILL)

label_states(load_states(root / "states"), root / "labels",
             Labeller(make_scenario("small"), TINY, chunk=3, seed=5), on_shard=kill)
"""


def test_a_killed_job_resumes_without_duplicate_or_lost_labels(tmp_path: Path) -> None:
    script = JOB.format(tests=str(Path(__file__).parent), root=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    assert [p.name for p in shard_paths(tmp_path / "labels")] == ["shard_000000", "shard_000001"]
    assert (tmp_path / "labels" / ".shard_000002.tmp").exists()  # the half-written shard

    labeller = Labeller(make_scenario("small"), TINY, chunk=3, seed=5)
    planned = []
    original = labeller.label
    labeller.label = lambda rows, index, start=0: (
        planned.append(index) or original(rows, index, start)
    )
    labels = label_states(load_states(tmp_path / "states"), tmp_path / "labels", labeller)
    assert planned == [2, 3]  # only the missing shards are planned again
    assert torch.equal(labels[STATE_INDEX], torch.arange(10))
    assert not (tmp_path / "labels" / ".shard_000002.tmp").exists()

    whole = label_states(
        load_states(tmp_path / "states"),
        tmp_path / "whole",
        Labeller(make_scenario("small"), TINY, chunk=3, seed=5),
    )
    assert torch.equal(labels[LABEL_ACTION], whole[LABEL_ACTION])
    assert torch.equal(labels["uav_pos"], whole["uav_pos"])


def test_a_proposal_is_a_candidate_beside_greedy() -> None:
    """With K=3 and one iteration the candidates are greedy's and the proposal's sequences
    only (no noise), so the plan is the better of the two."""
    sim = visited_states(num_envs=1)
    state = sim.snapshot()

    def proposal() -> MPPIPlanner:  # a policy better than greedy (its noise seeded alike)
        return MPPIPlanner(sim.config, samples=32, horizon=4, iterations=2, elites=4, seed=7)

    # The proposal's own closed-loop return over the horizon.
    policy, value = proposal(), torch.zeros(1)
    for _ in range(4):
        value += sim.step(policy(sim.observations())).reward.sum(-1)
    sim.restore(state)
    planner = MPPIPlanner(
        sim.config, samples=3, horizon=4, iterations=1, elites=3, proposal=proposal()
    )
    plan = planner.plan(state)
    assert value > plan.greedy_value  # this state: the proposal beats greedy
    assert torch.allclose(plan.value, value)
    assert torch.allclose(plan.proposal_value, value)  # the proposal's own return, kept
    without = MPPIPlanner(sim.config, samples=2, horizon=4, iterations=1, elites=2).plan(state)
    assert torch.equal(without.value, without.greedy_value)  # K=2 without it: greedy twice
    assert without.proposal_value is None
