"""Snapshots, restores and branches of the batched simulator are exact."""

from __future__ import annotations

import pytest
import torch

from marl_uav.core import Simulator, SlotResult, make_scenario
from marl_uav.core.simulator import SimulatorState


def _actions(num_envs: int, n_uav: int, steps: int, seed: int) -> torch.Tensor:
    """``(steps, num_envs, n_uav, 2)`` actions in the box, some beyond the unit disc."""
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(steps, num_envs, n_uav, 2, generator=gen) * 2.2 - 1.1


def _rollout(sim: Simulator, actions: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
    """What every slot produced, plus the state after it."""
    out = []
    for action in actions:
        r = sim.step(action)
        out.append(
            (r.reward, r.aoi_mean, r.q_fraction, r.energy, r.served, r.collision, r.truncated)
            + (sim.uav_pos.clone(), sim.aoi.clone(), sim.t.clone())
        )
    return out


def _assert_rollouts_equal(first: list, second: list) -> None:
    assert len(first) == len(second)
    for slot_a, slot_b in zip(first, second, strict=True):
        for a, b in zip(slot_a, slot_b, strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)


@pytest.mark.parametrize("scenario", ["small", "paper"])
def test_restore_repeats_the_rollout_from_the_snapshot(scenario: str) -> None:
    cfg = make_scenario(scenario, resample_sns=True)
    sim = Simulator(cfg, 3, seed=4)
    sim.reset()
    _rollout(sim, _actions(3, cfg.n_uav, 7, seed=0))
    snap = sim.snapshot()
    future = _actions(3, cfg.n_uav, 12, seed=1)
    first = _rollout(sim, future)
    sim.reset()  # draws from the generator: the snapshot holds its state too
    first_starts = (sim.uav_pos.clone(), sim.sn_pos.clone())

    sim.restore(snap)
    _assert_rollouts_equal(first, _rollout(sim, future))
    sim.reset()
    torch.testing.assert_close(sim.uav_pos, first_starts[0], rtol=0, atol=0)
    torch.testing.assert_close(sim.sn_pos, first_starts[1], rtol=0, atol=0)
    # The snapshot is a copy: stepping and resetting after it left it unchanged.
    sim.restore(snap)
    _assert_rollouts_equal(first, _rollout(sim, future))


def test_snapshot_keeps_the_last_result_and_restore_checks_shapes() -> None:
    cfg = make_scenario("small")
    sim = Simulator(cfg, 2, seed=0)
    sim.reset()
    sim.step(torch.zeros(2, cfg.n_uav, 2))
    snap = sim.snapshot()
    sim.step(torch.ones(2, cfg.n_uav, 2))
    sim.restore(snap)
    assert isinstance(sim.last, SlotResult) and sim.last is snap.last
    other = Simulator(cfg, 3, seed=0)
    with pytest.raises(ValueError, match=r"state.uav_pos must have shape \(3, 2, 2\)"):
        other.restore(snap)
    with pytest.raises(ValueError, match="k must be >= 1"):
        snap.branch(0)
    with pytest.raises(ValueError, match="with 6 environments"):
        sim.branch(3, into=Simulator(cfg, 4, seed=0))


def _placed(cfg, state: SimulatorState, i: int) -> Simulator:
    """A fresh one-env simulator put into environment ``i`` of ``state`` by reset options."""
    sim = Simulator(cfg, 1, seed=123)
    sim.reset(sn_positions=state.sn_pos[i], uav_positions=state.uav_pos[i], aoi=state.aoi[i])
    sim.t[:] = state.t[i]  # reset options have no slot counter; it only drives truncation
    return sim


@pytest.mark.parametrize("scenario", ["small", "paper"])
def test_branched_rollout_equals_fresh_simulators_placed_in_that_state(scenario: str) -> None:
    cfg = make_scenario(scenario, resample_sns=True, episode_length=20)
    b, k, steps = 3, 4, 9
    sim = Simulator(cfg, b, seed=2)
    sim.reset()
    _rollout(sim, _actions(b, cfg.n_uav, 6, seed=3))
    present = sim.snapshot()

    branched = sim.branch(k)
    assert branched.num_envs == b * k
    # Copy j of env b is index b * k + j.
    torch.testing.assert_close(
        branched.uav_pos.reshape(b, k, cfg.n_uav, 2),
        present.uav_pos.unsqueeze(1).expand(-1, k, -1, -1),
        rtol=0,
        atol=0,
    )
    future = _actions(b * k, cfg.n_uav, steps, seed=4)
    together = _rollout(branched, future)
    for i in range(b * k):
        alone = _rollout(_placed(cfg, present, i // k), future[:, i : i + 1])
        picked = [tuple(x[i : i + 1] for x in slot) for slot in together]
        _assert_rollouts_equal(picked, alone)
    # Branching left the original where it was.
    torch.testing.assert_close(sim.uav_pos, present.uav_pos, rtol=0, atol=0)
    torch.testing.assert_close(sim.t, present.t, rtol=0, atol=0)


def test_branch_into_reuses_the_simulator_and_same_actions_give_equal_copies() -> None:
    cfg = make_scenario("paper")
    b, k = 2, 3
    sim = Simulator(cfg, b, seed=5)
    sim.reset()
    _rollout(sim, _actions(b, cfg.n_uav, 4, seed=6))
    target = Simulator(cfg, b * k, seed=0)
    assert sim.branch(k, into=target) is target
    future = _actions(b, cfg.n_uav, 8, seed=7)
    together = _rollout(target, future.repeat_interleave(k, 1))
    alone = _rollout(sim, future)
    for slot_t, slot_a in zip(together, alone, strict=True):
        for t_val, a_val in zip(slot_t, slot_a, strict=True):
            for j in range(k):
                torch.testing.assert_close(t_val[j::k], a_val, rtol=0, atol=0)
