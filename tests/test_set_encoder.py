"""Tests of the set encoders: the observation layout against the simulator, the per-element
features, order invariance, size independence, gradients and determinism."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from marl_uav.core.config import make_scenario
from marl_uav.core.observation import ObservationLayout
from marl_uav.core.simulator import Simulator
from marl_uav.models.encoders import mlp
from marl_uav.models.set_encoder import (
    SN_FEATURES,
    UAV_FEATURES,
    AttentionPool,
    ElementMLP,
    SetEncoder,
    SetTLAEncoder,
    frozen_weights,
    normalised_comm_radius,
    sn_features,
    uav_features,
)

VARIANTS = [
    {"pooling": "attention", "keys": "features"},
    {"pooling": "attention", "keys": "embedding"},
    {"pooling": "deepsets"},
]
VARIANT_IDS = ["attention-features", "attention-embedding", "deepsets"]


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


def rollout(name: str, steps: int = 15, num_envs: int = 3) -> Simulator:
    """A simulator of preset ``name`` after ``steps`` random slots (AoI no longer all zero)."""
    sim = Simulator(make_scenario(name), num_envs=num_envs, seed=0)
    sim.reset()
    generator = torch.Generator().manual_seed(1)
    for _ in range(steps):
        sim.step(torch.rand((num_envs, sim.config.n_uav, 2), generator=generator) * 2 - 1)
    return sim


def random_observations(n_uav: int, n_sn: int, *batch: int) -> torch.Tensor:
    """Observations in the simulator's ranges (positions and AoI in [0, 1])."""
    return torch.rand(*batch, 2 * n_uav + 3 * n_sn)


def permute_elements(
    obs: torch.Tensor, layout: ObservationLayout, sn_order: torch.Tensor, uav_order: torch.Tensor
) -> torch.Tensor:
    """``obs`` with its SNs (positions and AoI together) and other UAVs reordered."""
    parts = layout.split(obs)
    return torch.cat(
        [
            parts.own,
            parts.uavs[..., uav_order, :].flatten(-2),
            parts.sn_positions[..., sn_order, :].flatten(-2),
            parts.sn_aoi[..., sn_order],
        ],
        dim=-1,
    )


def assert_changes(changed: torch.Tensor, out: torch.Tensor, shuffled: torch.Tensor) -> None:
    """Every output row moved, by far more than reordering the elements moves it."""
    rounding = (shuffled - out).abs().max().clamp(min=1e-7)
    moved = (changed - out).abs().amax(-1)
    assert (moved > 10 * rounding).all(), (moved.min(), rounding)
    assert moved.max() > 1e-4


# --------------------------------------------------------------------------- layout
@pytest.mark.parametrize("name", ["small", "paper"])
def test_layout_splits_the_simulators_observations(name):
    sim = rollout(name)
    c = sim.config
    obs = sim.observations()  # (B, U, obs_dim)
    layout = ObservationLayout.from_scenario(c)
    assert layout.obs_dim == c.obs_dim == obs.shape[-1]
    assert ObservationLayout.infer(c.n_uav, c.obs_dim) == layout
    parts = layout.split(obs)
    uav = sim.uav_pos / c.area_size
    assert parts.own.shape == (sim.num_envs, c.n_uav, 2)
    assert parts.uavs.shape == (sim.num_envs, c.n_uav, c.n_uav - 1, 2)
    assert parts.sns.shape == (sim.num_envs, c.n_uav, c.n_sn, 3)
    torch.testing.assert_close(parts.own, uav)
    for j in range(c.n_uav):
        others = [(j + 1 + k) % c.n_uav for k in range(c.n_uav - 1)]
        torch.testing.assert_close(parts.uavs[:, j], uav[:, others])
    sn = (sim.sn_pos / c.area_size).unsqueeze(1).expand(-1, c.n_uav, -1, -1)
    aoi = (sim.aoi / c.episode_length).unsqueeze(1).expand(-1, c.n_uav, -1)
    assert aoi.max() > 0
    torch.testing.assert_close(parts.sn_positions, sn)
    torch.testing.assert_close(parts.sn_aoi, aoi)
    torch.testing.assert_close(parts.sns, torch.cat([sn, aoi.unsqueeze(-1)], -1))


@pytest.mark.parametrize("name", ["small", "paper"])
@pytest.mark.parametrize("placed", [False, True], ids=["random", "overlapping"])
def test_features_match_the_simulators_geometry_and_association(name, placed):
    sim = rollout(name, steps=30)
    c = sim.config
    if placed:  # all UAVs within 30 m of the centre: their radii overlap on many SNs
        centre = c.area_size / 2
        uavs = centre + 30 * torch.stack([torch.arange(c.n_uav) - 1.5, torch.zeros(c.n_uav)], 1)
        sim.reset(uav_positions=uavs, aoi=torch.rand(c.n_sn) * c.episode_length)
    parts = ObservationLayout.from_scenario(c).split(sim.observations())
    radius = normalised_comm_radius(c)
    assert radius == c.comm_radius / c.area_size
    features = sn_features(parts, radius)
    assert features.shape == (sim.num_envs, c.n_uav, c.n_sn, len(SN_FEATURES))
    dx, dy, distance, in_range, nearest, aoi = features.unbind(-1)
    offset_m = sim.sn_pos.unsqueeze(1) - sim.uav_pos.unsqueeze(2)  # (B, U, N, 2) metres
    torch.testing.assert_close(dx, offset_m[..., 0] / c.area_size)
    torch.testing.assert_close(dy, offset_m[..., 1] / c.area_size)
    torch.testing.assert_close(distance, offset_m.norm(dim=-1) / c.area_size)
    torch.testing.assert_close(in_range, (offset_m.norm(dim=-1) <= c.comm_radius).float())
    torch.testing.assert_close(aoi, (sim.aoi / c.episode_length).unsqueeze(1).expand_as(aoi))
    # nearest_in_range is DPAM's association: beta[i, j] = served[i] and serving[i] == j.
    serving, served, _ = sim.associate(sim.sn_pos, sim.uav_pos)
    beta = served.unsqueeze(1) & (serving.unsqueeze(1) == torch.arange(c.n_uav)[:, None])
    assert beta.any()
    if placed:  # some SN is in range of this UAV but DPAM gives it to another one
        assert (in_range.bool() & ~beta).any()
    torch.testing.assert_close(nearest, beta.float())

    uavs = uav_features(parts, ones_column=True)
    assert uavs.shape == (sim.num_envs, c.n_uav, c.n_uav - 1, len(UAV_FEATURES) + 1)
    assert (uavs[..., -1] == 1).all()
    torch.testing.assert_close(uavs[..., 2], uavs[..., :2].norm(dim=-1))


def test_layout_infers_n_sn_and_rejects_sizes_that_fit_no_layout():
    assert ObservationLayout.infer(4, 2 * 4 + 3 * 100) == ObservationLayout(4, 100)
    assert ObservationLayout.infer(1, 2 + 3) == ObservationLayout(1, 1)
    for obs_dim in (189, 8, 10, 0):
        with pytest.raises(ValueError, match=f"{obs_dim} values fits no layout with n_uav=4"):
            ObservationLayout.infer(4, obs_dim)
    with pytest.raises(ValueError, match="n_sn must be an integer >= 1"):
        ObservationLayout(4, 0)
    with pytest.raises(ValueError, match=r"expected observations \(\.\.\., 188\)"):
        ObservationLayout(4, 60).split(torch.zeros(3, 187))
    encoder = SetEncoder(4, 0.25, n_sn=60)
    with pytest.raises(ValueError, match="fits no layout"):
        encoder(torch.zeros(2, 190))
    tla = SetTLAEncoder(4, 0.25, window=8, n_sn=60)
    with pytest.raises(ValueError, match="fits no layout"):
        tla(torch.zeros(2, 8, 190))
    with pytest.raises(ValueError, match=r"obs_window \(\.\.\., 8, obs_dim\)"):
        tla(torch.zeros(2, 7, 188))


def test_bad_arguments_are_rejected_with_the_name():
    with pytest.raises(ValueError, match="pooling must be one of"):
        SetEncoder(4, 0.25, pooling="sum")
    with pytest.raises(ValueError, match="keys must be one of"):
        SetEncoder(4, 0.25, keys="values")
    with pytest.raises(ValueError, match="comm_radius"):
        SetEncoder(4, 0.0)
    with pytest.raises(ValueError, match="chunk_size"):
        SetEncoder(4, 0.25, chunk_size=0)
    with pytest.raises(ValueError, match="divisible by num_heads"):
        SetEncoder(4, 0.25, embed_dim=30, num_heads=4)
    with pytest.raises(ValueError, match="window must be >= 1"):
        SetTLAEncoder(4, 0.25, window=0)


# --------------------------------------------------------------------------- building blocks
def test_attention_pool_is_multihead_attention_with_one_query():
    embed_dim, key_dim, heads = 16, 6, 4
    pool = AttentionPool(embed_dim, key_dim, heads)
    reference = nn.MultiheadAttention(
        embed_dim, heads, kdim=key_dim, vdim=embed_dim, batch_first=True
    )
    with torch.no_grad():
        for parameter in pool.parameters():
            parameter.normal_(std=0.5)
        reference.q_proj_weight.copy_(pool.q_proj.weight)
        reference.k_proj_weight.copy_(pool.k_weight)
        reference.v_proj_weight.copy_(pool.v_proj.weight)
        key_bias = torch.randn(embed_dim)  # any: it cancels in the softmax
        reference.in_proj_bias.copy_(torch.cat([pool.q_proj.bias, key_bias, pool.v_proj.bias]))
        reference.out_proj.weight.copy_(pool.out_proj.weight)
        reference.out_proj.bias.copy_(pool.out_proj.bias)
    query = torch.randn(5, 3, embed_dim)
    keys = torch.randn(5, 3, 9, key_dim)
    values = torch.randn(5, 3, 9, embed_dim)
    expected, _ = reference(
        query.reshape(15, 1, embed_dim),
        keys.reshape(15, 9, key_dim),
        values.reshape(15, 9, embed_dim),
    )
    torch.testing.assert_close(
        pool(query, keys, values), expected.reshape(5, 3, embed_dim), rtol=1e-4, atol=1e-4
    )


def test_frozen_weights_fold_once_give_the_same_output_and_let_go_on_leaving(monkeypatch):
    encoder = SetEncoder(4, 0.25)
    obs = torch.rand(3, 4, ObservationLayout(4, 60).obs_dim)
    with torch.no_grad():
        expected = encoder(obs)
    folds = []
    original = AttentionPool.folded_query
    monkeypatch.setattr(
        AttentionPool, "folded_query", lambda pool: folds.append(pool) or original(pool)
    )
    with torch.no_grad(), frozen_weights(encoder):
        outputs = [encoder(obs) for _ in range(3)]
    for out in outputs:
        assert torch.equal(out, expected)  # the same fold, the same bits
    assert len(folds) == 2  # the UAV pool and the SN pool, once each for three calls
    # A weight changed after leaving (as .data writes do, which no version counter sees).
    encoder.sn_pool.q_proj.weight.data.add_(0.5)
    with torch.no_grad():
        assert not torch.equal(encoder(obs), expected)
    # With gradients inside the context every call folds afresh and the weights get them.
    with frozen_weights(encoder):
        encoder(obs).sum().backward()
        encoder(obs).sum().backward()
    assert encoder.sn_pool.q_proj.weight.grad is not None
    assert all(pool._folds is None for pool in (encoder.uav_pool, encoder.sn_pool))


def test_frozen_weights_takes_anything_and_nests():
    with frozen_weights(lambda td: td):  # a callable policy: nothing to freeze
        pass
    encoder = SetEncoder(4, 0.25)
    obs = torch.rand(2, 4, ObservationLayout(4, 60).obs_dim)
    with torch.no_grad(), frozen_weights(encoder):
        with frozen_weights(encoder):
            encoder(obs)
        assert encoder.sn_pool._folds is not None  # the outer context still holds it
    assert encoder.sn_pool._folds is None and not encoder.sn_pool._frozen


def test_element_mlp_is_the_mlp_on_the_features_without_the_ones_column():
    element = ElementMLP(6, (16, 8), "relu")
    reference = mlp(6, (16, 8))
    reference.load_state_dict(
        {
            "0.weight": element.first.weight,
            "0.bias": element.first.bias,
            "2.weight": element.rest[0].weight,
            "2.bias": element.rest[0].bias,
        }
    )
    features = torch.randn(4, 10, 6)
    with_ones = torch.cat([features, torch.ones(4, 10, 1)], -1)
    torch.testing.assert_close(element(with_ones), reference(features))
    # and the same gradients (its weight operand is laid out unlike nn.Linear's)
    weights = torch.rand(4, 10, 8)
    grads = torch.autograd.grad((element(with_ones) * weights).sum(), list(element.parameters()))
    expected = torch.autograd.grad(
        (reference(features) * weights).sum(), list(reference.parameters())
    )
    for grad, want in zip(grads, expected, strict=True):
        torch.testing.assert_close(grad, want)
    with pytest.raises(ValueError, match="ones column"):
        element(features)


# --------------------------------------------------------------------------- invariance
@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
def test_set_encoder_ignores_the_order_of_sns_and_uavs(variant):
    n_uav, n_sn = 4, 60
    layout = ObservationLayout(n_uav, n_sn)
    encoder = SetEncoder(n_uav, 0.25, n_sn=n_sn, **variant)
    obs = random_observations(n_uav, n_sn, 6, n_uav)
    shuffled = permute_elements(obs, layout, torch.randperm(n_sn), torch.randperm(n_uav - 1))
    assert not torch.equal(shuffled, obs)
    out = encoder(obs)
    assert out.shape == (6, n_uav, encoder.out_dim)
    torch.testing.assert_close(encoder(shuffled), out, rtol=1e-5, atol=1e-5)

    older = obs.clone()
    older[..., 2 * n_uav + 2 * n_sn + 17] += 0.5  # one SN's AoI
    assert_changes(encoder(older), out, encoder(shuffled))


@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
def test_set_tla_encoder_ignores_the_order_of_sns_and_uavs(variant):
    n_uav, n_sn, window = 4, 60, 8
    layout = ObservationLayout(n_uav, n_sn)
    encoder = SetTLAEncoder(n_uav, 0.25, hidden_size=32, window=window, n_sn=n_sn, **variant)
    obs = random_observations(n_uav, n_sn, 3, n_uav, window)
    mask = torch.arange(window) >= torch.tensor([0, 3, 7])[:, None, None]  # left padding
    mask = mask.expand(3, n_uav, window)
    # The same SN and UAV order at every step: elements keep their identity over time.
    shuffled = permute_elements(obs, layout, torch.randperm(n_sn), torch.randperm(n_uav - 1))
    out = encoder(obs, mask)
    assert out.shape == (3, n_uav, 32)
    torch.testing.assert_close(encoder(shuffled, mask), out, rtol=1e-5, atol=1e-5)

    older = obs.clone()
    older[..., -1, 2 * n_uav + 2 * n_sn + 5] += 0.5  # one SN's AoI at the newest step
    assert_changes(encoder(older, mask), out, encoder(shuffled, mask))


def test_set_tla_encoder_skips_padded_steps():
    encoder = SetTLAEncoder(4, 0.25, hidden_size=16, window=4, n_sn=10)
    obs = random_observations(4, 10, 2, 4)
    mask = torch.tensor([[False, False, True, True], [True, True, True, True]])
    features, weights = encoder.encode(obs, mask)
    torch.testing.assert_close(weights.sum(-1), torch.ones(2))
    assert (weights[0, :2] == 0).all()
    padded = obs.clone()
    padded[0, :2] = 0.0  # what the replay buffer writes before an episode's start
    torch.testing.assert_close(encoder(padded, mask), features)
    # The same weights on the valid suffix alone (the window length is not in the weights).
    suffix = SetTLAEncoder(4, 0.25, hidden_size=16, window=2, n_sn=10)
    suffix.load_state_dict(encoder.state_dict())
    torch.testing.assert_close(suffix(obs[:1, 2:]), features[:1])


# --------------------------------------------------------------------------- sizes
@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
def test_the_same_weights_run_on_other_numbers_of_sns_and_uavs(variant):
    paper = make_scenario("paper")
    trained = SetTLAEncoder.from_scenario(paper, hidden_size=32, window=4, **variant)
    for n_sn in (30, 100):
        out = trained(random_observations(4, n_sn, 2, 4, 4))
        assert out.shape == (2, 4, 32) and torch.isfinite(out).all()

    for n_uav, n_sn in ((3, 100), (1, 30), (6, 12)):
        other = make_scenario(paper, n_uav=n_uav, n_sn=n_sn)
        encoder = SetTLAEncoder.from_scenario(other, hidden_size=32, window=4, **variant)
        encoder.load_state_dict(trained.state_dict())  # strict: no size-dependent tensor
        assert encoder.obs_dim == other.obs_dim
        out = encoder(random_observations(n_uav, n_sn, 2, n_uav, 4))
        assert out.shape == (2, n_uav, 32) and torch.isfinite(out).all()


def test_from_scenario_takes_the_radius_in_observation_units():
    small = make_scenario("small")
    encoder = SetEncoder.from_scenario(small)
    assert encoder.comm_radius == small.comm_radius / small.area_size
    assert (encoder.n_uav, encoder.obs_dim) == (small.n_uav, small.obs_dim)
    assert SetTLAEncoder.from_scenario(make_scenario("paper")).obs_dim == 188


# --------------------------------------------------------------------------- training
@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
def test_gradients_reach_every_parameter(variant):
    sim = rollout("paper", steps=10, num_envs=2)
    window = torch.stack([sim.observations()] * 3, dim=-2)  # (B, U, T, obs)
    encoder = SetTLAEncoder.from_scenario(sim.config, hidden_size=16, window=3, **variant)
    encoder(window).square().mean().backward()
    for name, parameter in encoder.named_parameters():
        assert parameter.grad is not None, name
        assert torch.isfinite(parameter.grad).all(), name
        assert parameter.grad.abs().max() > 0, name


def test_chunking_does_not_change_the_result():
    obs = random_observations(4, 20, 7, 4, 3)
    chunked = SetTLAEncoder(4, 0.25, hidden_size=16, window=3, n_sn=20, chunk_size=5)
    whole = SetTLAEncoder(4, 0.25, hidden_size=16, window=3, n_sn=20, chunk_size=None)
    whole.load_state_dict(chunked.state_dict())
    torch.testing.assert_close(chunked(obs), whole(obs))


def test_output_is_deterministic_for_a_fixed_seed():
    obs = random_observations(4, 60, 2, 4, 8)
    outputs = []
    for _ in range(2):
        torch.manual_seed(123)
        encoder = SetTLAEncoder.from_scenario(make_scenario("paper"))
        outputs.append(encoder(obs))
    assert torch.equal(outputs[0], outputs[1])
    torch.manual_seed(124)
    assert not torch.equal(SetTLAEncoder.from_scenario(make_scenario("paper"))(obs), outputs[0])
