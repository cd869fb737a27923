"""Tests of the SAC-TLA networks: LNGRU, temporal attention, encoders, actor and critics."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from marl_uav.models import (
    LNGRU,
    ActorNet,
    CentralisedQNet,
    LNGRUCell,
    MLPEncoder,
    QNet,
    TemporalAttention,
    TLAEncoder,
    grouped_layer_norm,
)

OBS_DIM = 12
HIDDEN = 16
WINDOW = 8
ACTION_DIM = 3


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


def left_padded_mask(n_valid: torch.Tensor, window: int) -> torch.Tensor:
    """``(B,)`` valid lengths to a ``(B, window)`` mask, True on the last ``n_valid`` steps."""
    return torch.arange(window) >= (window - n_valid).unsqueeze(-1)


# --- LNGRUCell / LNGRU -------------------------------------------------------------------------


def test_cell_without_layer_norm_equals_torch_gru_cell() -> None:
    reference = nn.GRUCell(OBS_DIM, HIDDEN)
    cell = LNGRUCell(OBS_DIM, HIDDEN, layer_norm=False)
    cell.load_gru_cell_weights(reference)
    h_ref = h = torch.randn(5, 3, HIDDEN)
    for _ in range(6):
        x = torch.randn(5, 3, OBS_DIM)
        h_ref = reference(x.flatten(0, 1), h_ref.flatten(0, 1)).unflatten(0, (5, 3))
        h = cell(x, h)
        torch.testing.assert_close(h, h_ref, atol=1e-6, rtol=0)


def test_lngru_without_layer_norm_equals_torch_gru() -> None:
    reference = nn.GRU(OBS_DIM, HIDDEN, batch_first=True)
    gru = LNGRU(OBS_DIM, HIDDEN, layer_norm=False)
    with torch.no_grad():
        gru.cell.weight_ih.copy_(reference.weight_ih_l0)
        gru.cell.weight_hh.copy_(reference.weight_hh_l0)
        gru.cell.bias_ih.copy_(reference.bias_ih_l0)
        gru.cell.bias_hh.copy_(reference.bias_hh_l0)
    x = torch.randn(6, WINDOW, OBS_DIM)
    torch.testing.assert_close(gru(x), reference(x)[0], atol=1e-6, rtol=0)


def test_grouped_layer_norm_normalises_each_gate_block() -> None:
    hidden = 32
    projections = torch.randn(7, 3 * hidden) * torch.tensor([1.0, 5.0, 0.1]).repeat_interleave(
        hidden
    ) + torch.tensor([3.0, -2.0, 0.5]).repeat_interleave(hidden)
    gain = torch.tensor([1.0, 2.0, 0.5]).unsqueeze(-1).expand(3, hidden)
    shift = torch.tensor([0.0, 1.0, -1.0]).unsqueeze(-1).expand(3, hidden)
    blocks = grouped_layer_norm(projections, gain, shift).unflatten(-1, (3, hidden))
    torch.testing.assert_close(blocks.mean(-1), shift[:, 0].expand(7, 3), atol=1e-5, rtol=0)
    torch.testing.assert_close(
        blocks.var(-1, unbiased=False), gain[:, 0].expand(7, 3) ** 2, atol=1e-3, rtol=1e-3
    )


def test_cell_input_gates_are_normalised_at_init() -> None:
    cell = LNGRUCell(OBS_DIM, HIDDEN, layer_norm=True)
    blocks = cell.input_gates(3.0 * torch.randn(9, OBS_DIM) + 1.0).unflatten(-1, (3, HIDDEN))
    torch.testing.assert_close(blocks.mean(-1), torch.zeros(9, 3), atol=1e-5, rtol=0)
    torch.testing.assert_close(blocks.var(-1, unbiased=False), torch.ones(9, 3), atol=1e-3, rtol=0)


def _scale_projections(cell: LNGRUCell, scale: float) -> None:
    with torch.no_grad():
        for weight in (cell.weight_ih, cell.bias_ih, cell.weight_hh, cell.bias_hh):
            weight.mul_(scale)


def test_layer_norm_changes_output_and_makes_it_scale_invariant() -> None:
    plain = LNGRUCell(OBS_DIM, HIDDEN, layer_norm=False)
    normalised = LNGRUCell(OBS_DIM, HIDDEN, layer_norm=True)
    normalised.load_state_dict(plain.state_dict(), strict=False)
    x, h = torch.randn(10, OBS_DIM), torch.randn(10, HIDDEN)
    out_ln, out_plain = normalised(x, h), plain(x, h)
    assert (out_ln - out_plain).abs().max() > 1e-2

    _scale_projections(normalised, 7.0)
    _scale_projections(plain, 7.0)
    # Exact up to LN's variance epsilon.
    torch.testing.assert_close(normalised(x, h), out_ln, atol=1e-4, rtol=0)
    assert (plain(x, h) - out_plain).abs().max() > 1e-2


def test_layer_norm_gains_are_per_gate() -> None:
    cell = LNGRUCell(OBS_DIM, HIDDEN, layer_norm=True)
    x, h = torch.randn(4, OBS_DIM), torch.randn(4, HIDDEN)
    before = cell(x, h)
    with torch.no_grad():
        cell.ln_hh_weight[2].mul_(3.0)  # only the candidate's hidden-side gain
    gates = cell.input_gates(x).unflatten(-1, (3, HIDDEN))
    assert (cell(x, h) - before).abs().max() > 1e-3
    # The input side is untouched by a hidden-side gain.
    torch.testing.assert_close(gates.var(-1, unbiased=False), torch.ones(4, 3), atol=1e-3, rtol=0)


@pytest.mark.parametrize("layer_norm", [True, False])
def test_lngru_output_shape_and_arbitrary_leading_dims(layer_norm: bool) -> None:
    gru = LNGRU(OBS_DIM, HIDDEN, layer_norm=layer_norm)
    x = torch.randn(3, 4, WINDOW, OBS_DIM)
    out = gru(x)
    assert out.shape == (3, 4, WINDOW, HIDDEN)
    torch.testing.assert_close(gru(x.flatten(0, 1)).unflatten(0, (3, 4)), out)


def test_lngru_steps_match_the_cell() -> None:
    gru = LNGRU(OBS_DIM, HIDDEN)
    x = torch.randn(5, WINDOW, OBS_DIM)
    h = torch.zeros(5, HIDDEN)
    states = []
    for t in range(WINDOW):
        h = gru.cell(x[:, t], h)
        states.append(h)
    torch.testing.assert_close(gru(x), torch.stack(states, dim=1))


@pytest.mark.parametrize("layer_norm", [True, False])
@pytest.mark.parametrize("attention", [True, False])
def test_gradients_finite_and_nonzero_for_every_parameter(
    layer_norm: bool, attention: bool
) -> None:
    encoder = TLAEncoder(OBS_DIM, HIDDEN, window=WINDOW, layer_norm=layer_norm, attention=attention)
    obs = torch.randn(6, 2, WINDOW, OBS_DIM)
    (encoder(obs) ** 2).sum().backward()
    for name, param in encoder.named_parameters():
        assert param.grad is not None, name
        assert torch.isfinite(param.grad).all(), name
        assert param.grad.abs().max() > 0, name


def test_padded_steps_keep_the_hidden_state() -> None:
    gru = LNGRU(OBS_DIM, HIDDEN)
    x = torch.randn(4, WINDOW, OBS_DIM)
    n_valid = torch.tensor([WINDOW, 5, 2, 1])
    mask = left_padded_mask(n_valid, WINDOW)
    states = gru(x, mask)
    assert (states[~mask] == 0).all()
    for row, valid in enumerate(n_valid.tolist()):
        suffix = gru(x[row : row + 1, WINDOW - valid :])
        torch.testing.assert_close(states[row, WINDOW - valid :], suffix[0], atol=1e-6, rtol=0)


@pytest.mark.parametrize("attention", [True, False])
def test_left_padded_window_equals_valid_suffix(attention: bool) -> None:
    encoder = TLAEncoder(OBS_DIM, HIDDEN, window=WINDOW, attention=attention)
    obs = torch.randn(4, 3, WINDOW, OBS_DIM)
    n_valid = torch.tensor([WINDOW, 6, 3, 1])
    mask = left_padded_mask(n_valid, WINDOW).unsqueeze(1).expand(4, 3, WINDOW)
    features = encoder(obs, mask)
    # Garbage in the padding must not leak through.
    torch.testing.assert_close(encoder(torch.where(mask[..., None], obs, 1e3), mask), features)
    for row, valid in enumerate(n_valid.tolist()):
        short = TLAEncoder(OBS_DIM, HIDDEN, window=valid, attention=attention)
        short.load_state_dict(encoder.state_dict())
        expected = short(obs[row, :, WINDOW - valid :])
        torch.testing.assert_close(features[row], expected, atol=1e-6, rtol=0)


# --- TemporalAttention -------------------------------------------------------------------------


def test_attention_matches_the_paper_formula() -> None:
    attention = TemporalAttention(HIDDEN)
    states = torch.randn(5, 2, WINDOW, HIDDEN)
    context, weights = attention(states)
    query = states[..., -1, :]
    scores = torch.einsum("...th,hk,...k->...t", states, attention.query_proj.weight, query)
    expected_weights = torch.softmax(scores, dim=-1)
    torch.testing.assert_close(weights, expected_weights)
    torch.testing.assert_close(context, (expected_weights[..., None] * states).sum(-2))


def test_attention_weights_sum_to_one_and_are_zero_on_padding() -> None:
    attention = TemporalAttention(HIDDEN)
    states = torch.randn(4, WINDOW, HIDDEN)
    mask = left_padded_mask(torch.tensor([WINDOW, 4, 2, 1]), WINDOW)
    context, weights = attention(states, mask)
    torch.testing.assert_close(weights.sum(-1), torch.ones(4))
    assert (weights[~mask] == 0).all()
    assert (weights[mask] > 0).all()
    # One valid step: all weight on the last state.
    torch.testing.assert_close(context[3], states[3, -1])


def test_attention_over_one_step_is_identity() -> None:
    attention = TemporalAttention(HIDDEN)
    states = torch.randn(3, 1, HIDDEN)
    context, weights = attention(states)
    torch.testing.assert_close(weights, torch.ones(3, 1))
    torch.testing.assert_close(context, states[:, 0])


# --- Encoders ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("leading", "window"), [((5,), WINDOW), ((5, 4), WINDOW), ((5, 4), 1)], ids=str
)
def test_tla_encoder_output_shapes(leading: tuple[int, ...], window: int) -> None:
    encoder = TLAEncoder(OBS_DIM, HIDDEN, window=window)
    obs = torch.randn(*leading, window, OBS_DIM)
    mask = torch.ones(*leading, window, dtype=torch.bool)
    features, weights = encoder.encode(obs, mask)
    assert encoder.out_dim == HIDDEN
    assert features.shape == (*leading, HIDDEN)
    assert weights is not None
    assert weights.shape == (*leading, window)
    assert encoder(obs).shape == (*leading, HIDDEN)


def test_tla_encoder_without_input_layers_feeds_raw_observations() -> None:
    encoder = TLAEncoder(OBS_DIM, HIDDEN, window=WINDOW, input_layers=())
    assert encoder.gru.input_size == OBS_DIM
    assert encoder(torch.randn(2, WINDOW, OBS_DIM)).shape == (2, HIDDEN)


def test_tla_encoder_rejects_a_wrong_window() -> None:
    encoder = TLAEncoder(OBS_DIM, HIDDEN, window=WINDOW)
    with pytest.raises(ValueError, match="obs_window"):
        encoder(torch.randn(2, WINDOW - 1, OBS_DIM))
    with pytest.raises(ValueError, match="mask"):
        encoder(torch.randn(2, WINDOW, OBS_DIM), torch.ones(2, WINDOW - 1, dtype=torch.bool))


@pytest.mark.parametrize("leading", [(5,), (5, 4)], ids=str)
def test_mlp_encoder_output_shapes(leading: tuple[int, ...]) -> None:
    encoder = MLPEncoder(OBS_DIM, (32, 24), activation="tanh")
    assert encoder.out_dim == 24
    assert encoder(torch.randn(*leading, OBS_DIM)).shape == (*leading, 24)


def test_unknown_activation_names_the_choices() -> None:
    with pytest.raises(ValueError, match="relu"):
        MLPEncoder(OBS_DIM, (8,), activation="swishy")


# --- Actor and critics -------------------------------------------------------------------------


def _tla() -> TLAEncoder:
    return TLAEncoder(OBS_DIM, HIDDEN, window=WINDOW)


def test_actor_outputs_loc_and_positive_scale() -> None:
    actor = ActorNet(_tla(), ACTION_DIM, hidden_sizes=(32,), scale_lb=1e-3)
    obs = torch.randn(5, 4, WINDOW, OBS_DIM)
    mask = torch.ones(5, 4, WINDOW, dtype=torch.bool)
    loc, scale = actor(obs, mask)
    assert loc.shape == scale.shape == (5, 4, ACTION_DIM)
    assert (scale >= 1e-3).all()
    loc_mlp, _ = ActorNet(MLPEncoder(OBS_DIM, (32,)), ACTION_DIM, (32,))(obs[..., -1, :])
    assert loc_mlp.shape == (5, 4, ACTION_DIM)


@pytest.mark.parametrize("detach", [True, False])
def test_detach_encoder_stops_actor_gradients_into_the_encoder(detach: bool) -> None:
    encoder = _tla()
    actor = ActorNet(encoder, ACTION_DIM, hidden_sizes=(32,), detach_encoder=detach)
    loc, scale = actor(torch.randn(5, 4, WINDOW, OBS_DIM))
    (loc.sum() + scale.sum()).backward()
    encoder_grads = [p.grad for p in encoder.parameters()]
    if detach:
        assert all(grad is None for grad in encoder_grads)
    else:
        assert all(grad is not None and grad.abs().max() > 0 for grad in encoder_grads)
    assert all(p.grad is not None and p.grad.abs().max() > 0 for p in actor.head.parameters())


@pytest.mark.parametrize("n_outputs", [1, 25])
def test_qnet_output_shape(n_outputs: int) -> None:
    qnet = QNet(_tla(), ACTION_DIM, hidden_sizes=(32, 32), n_outputs=n_outputs)
    obs = torch.randn(5, 4, WINDOW, OBS_DIM)
    mask = torch.ones(5, 4, WINDOW, dtype=torch.bool)
    action = torch.rand(5, 4, ACTION_DIM)
    assert qnet(obs, mask, action).shape == (5, 4, n_outputs)
    assert qnet(obs, action).shape == (5, 4, n_outputs)
    mlp_qnet = QNet(MLPEncoder(OBS_DIM, (32,)), ACTION_DIM, (32,), n_outputs=n_outputs)
    assert mlp_qnet(obs[..., -1, :], action).shape == (5, 4, n_outputs)


def test_critic_layer_norm_makes_each_hidden_layer_scale_invariant() -> None:
    """With ``layer_norm`` every hidden pre-activation is normalised: scaling a hidden layer's
    weight and bias changes nothing; without it the output moves."""
    obs, action = torch.randn(5, 4, OBS_DIM), torch.rand(5, 4, ACTION_DIM)
    for layer_norm in (True, False):
        qnet = QNet(MLPEncoder(OBS_DIM, (32,)), ACTION_DIM, (32, 32), layer_norm=layer_norm)
        norms = [m for m in qnet.head if isinstance(m, nn.LayerNorm)]
        assert len(norms) == (2 if layer_norm else 0)
        before = qnet(obs, action)
        with torch.no_grad():
            for linear in [m for m in qnet.head if isinstance(m, nn.Linear)][:-1]:
                linear.weight.mul_(3.0)
                linear.bias.mul_(3.0)
        moved = (qnet(obs, action) - before).abs().max()
        # (up to the norms' epsilon, next to small pre-activations at initialisation)
        assert (moved < 1e-3) if layer_norm else (moved > 1e-1)
    central = CentralisedQNet(20, ACTION_DIM, 4, (32, 32), layer_norm=True)
    state, actions = torch.randn(5, 20), torch.rand(5, 4, ACTION_DIM)
    before = central(state, actions)
    with torch.no_grad():
        for p in (central.joint_layer.weight, central.joint_layer.bias, central.agent_embedding):
            p.mul_(3.0)
    assert (central(state, actions) - before).abs().max() < 1e-3


@pytest.mark.parametrize("n_outputs", [1, 25])
def test_centralised_qnet_output_shape_and_agent_dependence(n_outputs: int) -> None:
    n_agents, state_dim = 4, 20
    qnet = CentralisedQNet(state_dim, ACTION_DIM, n_agents, (32, 32), n_outputs=n_outputs)
    state = torch.randn(5, state_dim)
    actions = torch.rand(5, n_agents, ACTION_DIM)
    values = qnet(state, actions)
    assert values.shape == (5, n_agents, n_outputs)
    # Same state and joint action, different agent id: different values.
    assert (values[:, 0] - values[:, 1]).abs().max() > 1e-4
    # Agent 0's value depends on agent 3's action (joint action input).
    other = actions.clone()
    other[:, 3] = -actions[:, 3]
    assert (qnet(state, other)[:, 0] - values[:, 0]).abs().max() > 1e-4
    with pytest.raises(ValueError, match="actions"):
        qnet(state, actions[:, :2])


def test_centralised_qnet_with_a_temporal_state_encoder() -> None:
    n_agents, state_dim = 4, 20
    encoder = TLAEncoder(state_dim, HIDDEN, window=WINDOW)
    qnet = CentralisedQNet(state_dim, ACTION_DIM, n_agents, (32,), state_encoder=encoder)
    state_window = torch.randn(2, 5, WINDOW, state_dim)
    mask = torch.ones(2, 5, WINDOW, dtype=torch.bool)
    actions = torch.rand(2, 5, n_agents, ACTION_DIM)
    assert qnet(state_window, mask, actions).shape == (2, 5, n_agents, 1)


def test_networks_train_under_torchrl_sac_loss() -> None:
    """SACLoss vmaps the Q-network over its 2 parameter sets: the LNGRU must support that."""
    n_agents, batch = 2, 6
    obs_keys = [("agents", "obs_window"), ("agents", "mask")]
    actor = ProbabilisticActor(
        TensorDictModule(
            ActorNet(_tla(), ACTION_DIM, (32,)),
            in_keys=obs_keys,
            out_keys=[("agents", "loc"), ("agents", "scale")],
        ),
        in_keys=[("agents", "loc"), ("agents", "scale")],
        out_keys=[("agents", "action")],
        distribution_class=TanhNormal,
        return_log_prob=True,
        log_prob_key=("agents", "action_log_prob"),
    )
    qvalue = ValueOperator(
        QNet(_tla(), ACTION_DIM, (32,)),
        in_keys=[*obs_keys, ("agents", "action")],
        out_keys=[("agents", "state_action_value")],
    )
    loss = SACLoss(actor, qvalue, num_qvalue_nets=2, target_entropy=-float(ACTION_DIM))
    target_updater = SoftUpdate(loss, tau=0.5)
    loss.set_keys(
        action=("agents", "action"),
        state_action_value=("agents", "state_action_value"),
        log_prob=("agents", "action_log_prob"),
        reward=("agents", "reward"),
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )

    def agents_td() -> TensorDict:
        mask = torch.ones(batch, n_agents, WINDOW, dtype=torch.bool)
        mask[:2, :, :5] = False
        return TensorDict(
            {
                "obs_window": torch.randn(batch, n_agents, WINDOW, OBS_DIM),
                "mask": mask,
            },
            batch_size=[batch, n_agents],
        )

    data = TensorDict({"agents": agents_td(), "next": {"agents": agents_td()}}, [batch])
    data["agents", "action"] = torch.rand(batch, n_agents, ACTION_DIM) * 2 - 1
    data["next", "agents", "reward"] = torch.randn(batch, n_agents, 1)
    data["next", "agents", "done"] = torch.zeros(batch, n_agents, 1, dtype=torch.bool)
    data["next", "agents", "terminated"] = torch.zeros(batch, n_agents, 1, dtype=torch.bool)
    losses = loss(data)
    total = losses["loss_actor"] + losses["loss_qvalue"] + losses["loss_alpha"]
    assert torch.isfinite(total)
    total.backward()
    for name, param in loss.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all(), name
    target_updater.step()
