"""Property tests: no placement of UAVs and SNs gives NaN or inf anywhere."""

from __future__ import annotations

import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from marl_uav.core import Simulator, make_scenario

CFG = make_scenario("small", n_sn=6, n_uav=3)
SIZE = CFG.area_size
coords = st.floats(0.0, SIZE, allow_nan=False, allow_infinity=False, width=32)
actions = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False, width=32)


def all_finite(sim: Simulator, res) -> bool:
    tensors = [sim.observations(), sim.state(), sim.aoi]
    tensors += [getattr(res, k).float() for k in res.__dataclass_fields__]
    return all(bool(torch.isfinite(x).all()) for x in tensors)


@settings(max_examples=150, deadline=None)
@given(
    uav=arrays("float32", (3, 2), elements=coords),
    sn=arrays("float32", (6, 2), elements=coords),
    act=arrays("float32", (3, 2), elements=actions),
    stack=st.booleans(),
    above=st.booleans(),
    beamforming=st.sampled_from(["coherent", "single"]),
    timing=st.sampled_from(["sum", "parallel"]),
)
def test_any_placement_is_finite(uav, sn, act, stack, above, beamforming, timing):
    cfg = make_scenario(CFG, beamforming=beamforming, g2a_timing=timing)
    uav = torch.from_numpy(uav)
    sn = torch.from_numpy(sn)
    if stack:  # every UAV on the same spot
        uav[:] = uav[0]
    if above:  # a UAV right above an SN
        sn[0] = uav[0]
    sim = Simulator(cfg, seed=0)
    sim.reset(uav_positions=uav, sn_positions=sn)
    res = sim.step(torch.from_numpy(act).unsqueeze(0))
    assert all_finite(sim, res)
    assert 0.0 <= float(res.q_fraction) <= 1.0
    assert float(res.delta_a2g) >= 0.0
    obs = sim.observations()
    assert float(obs.min()) >= 0.0 and float(obs.max()) <= 1.0
    assert (sim.uav_pos >= 0).all() and (sim.uav_pos <= SIZE).all()
    if stack and cfg.d_min > 0:
        assert bool(res.collision.all()) or float(torch.from_numpy(act).abs().max()) > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_whole_random_episodes_stay_finite(seed):
    sim = Simulator(CFG, num_envs=4, seed=seed)
    sim.reset()
    gen = torch.Generator().manual_seed(seed)
    for _ in range(CFG.episode_length):
        res = sim.step(torch.rand(4, 3, 2, generator=gen) * 2 - 1)
    assert all_finite(sim, res)
    assert bool(res.truncated.all())
    assert float(sim.aoi.max()) <= CFG.episode_length
