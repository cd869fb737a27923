"""Encoders of the observation as sets: SNs and other UAVs, order- and count-independent.

The flat observation (own position, the other UAVs, the SN positions and AoI, all in
``[0, 1]``) is split into its named parts by ``marl_uav.core.observation.ObservationLayout``;
``SetEncoder`` turns each SN and each other UAV into features relative to the observing UAV,
embeds them with one shared MLP per element type and pools each set symmetrically
(attention with the UAV's own embedding as the query, or mean + max), so the output does
not depend on the order of the elements and the weights do not depend on ``N_SN`` or
``N_UAV``. ``SetTLAEncoder`` runs it on every step of a window and then SAC-TLA's LNGRU
and temporal attention, with ``TLAEncoder``'s call convention:

=================  ============================================  ====================
encoder            inputs                                        output
=================  ============================================  ====================
``SetEncoder``     ``obs (..., obs_dim)``                        ``(..., out_dim)``
``SetTLAEncoder``  ``obs_window (..., T, obs_dim)``,             ``(..., out_dim)``
                   optional ``mask (..., T)`` bool (left pad)
=================  ============================================  ====================

``obs_dim`` may be ``2 N_UAV + 3 N_SN`` for any ``N_SN`` (``N_SN`` is inferred per call);
to run the same weights with another ``N_UAV``, build the encoder for it and load the
state dict (it holds no size-dependent tensor), or ``resize`` it in place (training across
sizes switches the size of the same modules between batches).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.observation import ObservationLayout, ObservationParts
from marl_uav.models.attention import TemporalAttention
from marl_uav.models.encoders import Activation, make_activation, mlp
from marl_uav.models.lngru import LNGRU

__all__ = [
    "KEYS",
    "POOLINGS",
    "SN_FEATURES",
    "UAV_FEATURES",
    "AttentionPool",
    "ElementMLP",
    "SetEncoder",
    "SetTLAEncoder",
    "frozen_weights",
    "normalised_comm_radius",
    "sn_features",
    "uav_features",
]

POOLINGS = ("attention", "deepsets")
KEYS = ("features", "embedding")
# Per-element feature columns, in order (all relative to the observing UAV, in observation
# units, i.e. metres / area_size).
SN_FEATURES = ("dx", "dy", "distance", "in_range", "nearest_in_range", "aoi")
UAV_FEATURES = ("dx", "dy", "distance")
OWN_FEATURES = ("x", "y")


def normalised_comm_radius(scenario: ScenarioConfig) -> float:
    """The DPAM radius ``r_c`` in observation units (positions are divided by ``area_size``).

    The radius is horizontal and the observed positions are horizontal, so an SN is within
    ``r_c`` of a UAV exactly when their observed distance is within this value.
    """
    return scenario.comm_radius / scenario.area_size


def uav_features(parts: ObservationParts, ones_column: bool = False) -> Tensor:
    """``(..., N_UAV - 1, 3)``: each other UAV's offset ``(dx, dy)`` from the observer, distance.

    Args:
        parts: the split observation.
        ones_column: append a column of ones (the input ``ElementMLP`` takes).
    """
    offset = parts.uavs - parts.own.unsqueeze(-2)
    dx, dy = offset.unbind(-1)
    columns = [dx, dy, torch.sqrt(dx * dx + dy * dy)]
    if ones_column:
        columns.append(torch.ones_like(dx))
    return torch.stack(columns, dim=-1)


def sn_features(parts: ObservationParts, comm_radius: float, ones_column: bool = False) -> Tensor:
    """``(..., N_SN, 6)`` per-SN features relative to the observer, columns ``SN_FEATURES``.

    ``dx, dy``: offset of the SN from the observing UAV; ``distance``: its norm;
    ``in_range``: 1 where ``distance <= comm_radius`` (the SN could be served by this UAV);
    ``nearest_in_range``: 1 where the SN is in range and no other UAV is nearer, i.e. DPAM
    associates it with this UAV (an exact tie, which DPAM gives to the lower index, counts
    for the observer: the observation does not tell absolute indices); ``aoi``: ``A_i / T``.

    Args:
        parts: the split observation.
        comm_radius: ``r_c`` in observation units (``normalised_comm_radius``).
        ones_column: append a column of ones (the input ``ElementMLP`` takes).
    """
    # Coordinates as separate (..., N_SN) tensors: norms over a size-2 dim are slow kernels.
    sn_x, sn_y = parts.sn_positions.unbind(-1)
    dx = sn_x - parts.own[..., 0:1]
    dy = sn_y - parts.own[..., 1:2]
    squared = dx * dx + dy * dy
    in_range = squared <= comm_radius**2
    if parts.uavs.shape[-2] > 0:
        # (..., N_SN, N_UAV - 1) squared distances of every SN to every other UAV.
        other_x, other_y = parts.uavs.unsqueeze(-3).unbind(-1)
        ox = sn_x.unsqueeze(-1) - other_x
        oy = sn_y.unsqueeze(-1) - other_y
        nearest = in_range & (squared <= (ox * ox + oy * oy).amin(-1))
    else:
        nearest = in_range
    dtype = dx.dtype
    columns = [dx, dy, torch.sqrt(squared), in_range.to(dtype), nearest.to(dtype), parts.sn_aoi]
    if ones_column:
        columns.append(torch.ones_like(dx))
    return torch.stack(columns, dim=-1)


class ElementMLP(nn.Module):
    """``mlp(in_features, sizes, activation=...)`` on set elements whose features end in a 1.

    The first layer's bias enters through that column, in the one matmul ``x [W | b]^T``:
    ``nn.Linear`` on a ``(rows, in)`` input runs ``addmm``, which first copies the broadcast
    bias into its output, one more pass over the largest tensor of the set encoder (and its
    backward another, summing the bias gradient). ReLU runs in place for the same reason.
    The matmul's weight operand is a contiguous ``(in + 1, out)`` tensor, not the transposed
    view ``nn.Linear`` uses: for a transposed operand autograd forms the weight gradient as
    ``grad^T x``, a reduction over the ~30,000 element rows with 7 output columns that
    MKL runs ~5x slower than ``x^T grad`` (the element MLP's forward and backward measured
    2.2x faster). Parameters are an ``nn.Linear``'s, so the module reads like ``mlp``.

    Args:
        in_features: feature columns, without the ones column.
        sizes: layer sizes, each followed by the activation (at least one).
        activation: activation name or class.
    """

    def __init__(self, in_features: int, sizes: Sequence[int], activation: Activation) -> None:
        super().__init__()
        if not sizes:
            raise ValueError("ElementMLP needs at least one layer size")
        self.in_features = in_features
        self.first = nn.Linear(in_features, sizes[0])
        self.first_activation = make_activation(activation)
        if isinstance(self.first_activation, nn.ReLU):
            # The matmul's output is used by nothing else; its backward needs only its inputs.
            self.first_activation.inplace = True
        self.rest = mlp(sizes[0], sizes[1:], activation=activation)

    def forward(self, features: Tensor) -> Tensor:
        """``(..., in_features + 1)`` features whose last column is 1 to ``(..., sizes[-1])``."""
        if features.shape[-1] != self.in_features + 1:
            raise ValueError(
                f"expected (..., {self.in_features} features + a ones column), "
                f"got {tuple(features.shape)}"
            )
        weight = torch.cat([self.first.weight.T, self.first.bias.unsqueeze(0)])
        return self.rest(self.first_activation(features @ weight))


class AttentionPool(nn.Module):
    """Multi-head attention of one query over a set, as ``nn.MultiheadAttention`` computes it.

    ``out = W_o concat_h(sum_i softmax_i(q_h . k_hi / sqrt(d)) v_hi) + b_o`` with
    ``q = W_q query + b_q``, ``k_i = W_k key_i + b_k``, ``v_i = W_v value_i + b_v``: exactly
    ``nn.MultiheadAttention(embed_dim, num_heads, kdim=key_dim, vdim=embed_dim)`` on one query.
    With one query the key and value projections fold out of the per-element work:
    ``q_h . W_k^h key_i = (W_k^{hT} q_h) . key_i`` and ``sum_i a_i W_v^h v_i = W_v^h sum_i a_i
    v_i`` (the key bias shifts all of a head's scores equally and drops out of the softmax;
    the value bias adds once, since the weights sum to one). Per element that costs
    ``heads (key_dim + embed_dim)`` multiply-adds instead of ``embed_dim (key_dim +
    embed_dim)``, which is what makes attention over 60 SNs in every window step affordable.

    Args:
        embed_dim: size of the query, of each value and of the output.
        key_dim: size of each key (``embed_dim`` for keys that are the values themselves).
        num_heads: heads; ``embed_dim`` must be divisible by it.
    """

    def __init__(self, embed_dim: int, key_dim: int, num_heads: int = 4) -> None:
        super().__init__()
        if num_heads < 1 or embed_dim % num_heads:
            raise ValueError(
                f"embed_dim ({embed_dim}) must be divisible by num_heads ({num_heads})"
            )
        self.embed_dim = embed_dim
        self.key_dim = key_dim
        self.num_heads = num_heads
        self.head_dim = embed_dim // num_heads
        self.q_proj = nn.Linear(embed_dim, embed_dim)
        # (out, in) like nn.Linear; no key bias (it cancels in the softmax).
        self.k_weight = nn.Parameter(torch.empty(embed_dim, key_dim))
        self.v_proj = nn.Linear(embed_dim, embed_dim)
        self.out_proj = nn.Linear(embed_dim, embed_dim)
        nn.init.xavier_uniform_(self.k_weight)
        # Set by ``frozen_weights``: keep the folds of the first call without gradients.
        self._frozen = False
        self._folds: tuple[Tensor, Tensor, Tensor, Tensor] | None = None

    def forward(self, query: Tensor, keys: Tensor, values: Tensor) -> Tensor:
        """Pools a set into ``(..., embed_dim)``.

        Args:
            query: ``(..., embed_dim)``.
            keys: ``(..., N, key_dim)``, ``N >= 1``.
            values: ``(..., N, embed_dim)``.
        """
        folds = self._folds
        if folds is None:
            folds = (*self.folded_query(), *self.folded_output())
            if self._frozen and not torch.is_grad_enabled():
                self._folds = folds
        query_weight, query_bias, out_weight, out_bias = folds
        query_keys = F.linear(query, query_weight, query_bias)
        query_keys = query_keys.unflatten(-1, (self.num_heads, self.key_dim))
        scores = query_keys @ keys.transpose(-1, -2)  # (..., h, N)
        pooled = torch.softmax(scores, dim=-1) @ values  # (..., h, embed_dim)
        return F.linear(pooled.flatten(-2), out_weight, out_bias)

    def folded_output(self) -> tuple[Tensor, Tensor]:
        """Weight ``(embed_dim, heads embed_dim)`` and bias of ``W_o (concat_h W_v^h pooled_h
        + b_v) + b_o``: one matmul on the flattened heads."""
        h, d = self.num_heads, self.head_dim
        v_weight = self.v_proj.weight.unflatten(0, (h, d))  # (h, d, embed_dim)
        o_weight = self.out_proj.weight.unflatten(1, (h, d))  # (embed_dim, h, d)
        out_weight = torch.einsum("ohd,hde->ohe", o_weight, v_weight).flatten(1)
        out_bias = torch.addmv(self.out_proj.bias, self.out_proj.weight, self.v_proj.bias)
        return out_weight, out_bias

    def folded_query(self) -> tuple[Tensor, Tensor]:
        """Weight ``(heads key_dim, embed_dim)`` and bias mapping a query straight to each
        head's ``W_k^{hT} q_h / sqrt(d)`` (so the batch pays one matmul, not three)."""
        h, d = self.num_heads, self.head_dim
        scale = 1.0 / math.sqrt(d)
        k_weight = self.k_weight.unflatten(0, (h, d))  # (h, d, key_dim)
        q_weight = self.q_proj.weight.unflatten(0, (h, d))  # (h, d, embed_dim)
        weight = torch.einsum("hdi,hdk->hki", q_weight, k_weight).flatten(0, 1) * scale
        bias = torch.einsum("hd,hdk->hk", self.q_proj.bias.unflatten(0, (h, d)), k_weight)
        return weight, bias.flatten() * scale

    def extra_repr(self) -> str:
        return f"embed_dim={self.embed_dim}, key_dim={self.key_dim}, num_heads={self.num_heads}"


@contextmanager
def frozen_weights(module: Any) -> Iterator[None]:
    """Within it, every ``AttentionPool`` of ``module`` (an ``nn.Module``; anything else has
    none) folds its weights on its first call without gradients and reuses the fold: for a
    rollout, whose weights do not change. The folds are a third of a one-env decision of the
    set student (docs/benchmarks.md). On leaving, the folds are dropped, so a weight changed
    after it is seen; a call with gradients inside it folds afresh, as outside."""
    modules = module.modules() if isinstance(module, nn.Module) else ()
    pools = [m for m in modules if isinstance(m, AttentionPool)]
    before = [pool._frozen for pool in pools]
    for pool in pools:
        pool._frozen = True
    try:
        yield
    finally:
        for pool, frozen in zip(pools, before, strict=True):
            pool._frozen = frozen
            if not frozen:
                pool._folds = None


class SetEncoder(nn.Module):
    """Encodes one observation as its own state plus a set of UAVs and a set of SNs.

    Each element type has one shared per-element MLP (``embed_hidden`` hidden layers, then an
    ``embed_dim`` layer, each followed by the activation) on its features: own state
    ``OWN_FEATURES``, each other UAV ``UAV_FEATURES``, each SN ``SN_FEATURES``. Each set is
    pooled symmetrically, by multi-head attention with the own embedding as the query and the
    element embeddings as values (``pooling="attention"``), or by mean and max over the set
    (``"deepsets"``). The attention's keys are the element's features (``keys="features"``:
    scores linear in offset, distance, range flags and AoI; no second gradient path into
    the largest tensor, measured ~1.2x cheaper) or its embedding (``"embedding"``, the
    textbook choice). The own embedding and the two
    pooled vectors are concatenated and projected to ``out_dim`` (linear + activation, as
    ``TLAEncoder``'s input MLP ends). With one UAV the UAV set is empty and pools to zeros.

    Args:
        n_uav: UAVs in the scenario (fixes where the SNs start in the observation).
        comm_radius: DPAM radius in observation units (``normalised_comm_radius``).
        out_dim: output size.
        embed_dim: size of every element embedding and of the pooled attention vectors.
        embed_hidden: hidden layers of the per-element MLPs before the embedding layer.
        pooling: ``"attention"`` or ``"deepsets"`` (mean + max).
        keys: what the attention's keys are made of, ``"features"`` or ``"embedding"``.
        num_heads: attention heads (``embed_dim`` must be divisible by it).
        activation: activation name or class of every MLP.
        n_sn: SNs of the scenario the encoder is built for (sets ``obs_dim``; inputs may have
            any other ``n_sn``).
        chunk_size: observations encoded at a time (``None``: all at once). The per-SN
            tensors are ``N_SN`` times larger than the rest; in chunks of 512 they stay a few
            MB (measured ~13% faster on CPU at batch 256 x 4 agents x 8 steps, even at 64).
            The result does not depend on it.
    """

    def __init__(
        self,
        n_uav: int,
        comm_radius: float,
        out_dim: int = 64,
        embed_dim: int = 32,
        embed_hidden: Sequence[int] = (),
        pooling: str = "attention",
        keys: str = "features",
        num_heads: int = 4,
        activation: Activation = "relu",
        n_sn: int = 1,
        chunk_size: int | None = 512,
    ) -> None:
        super().__init__()
        if pooling not in POOLINGS:
            raise ValueError(f"pooling must be one of {POOLINGS}, got {pooling!r}")
        if keys not in KEYS:
            raise ValueError(f"keys must be one of {KEYS}, got {keys!r}")
        if not math.isfinite(comm_radius) or comm_radius <= 0:
            raise ValueError(f"comm_radius must be a finite number > 0, got {comm_radius!r}")
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1 or None, got {chunk_size!r}")
        self.layout = ObservationLayout(n_uav, n_sn)
        # A plain float, not a buffer: the weights load into an encoder of another scenario.
        self.comm_radius = float(comm_radius)
        self.pooling = pooling
        self.keys = keys
        self.chunk_size = chunk_size
        self.embed_dim = embed_dim
        self.out_dim = out_dim
        sizes = (*embed_hidden, embed_dim)
        self.own_embed = mlp(len(OWN_FEATURES), sizes, activation=activation)
        self.uav_embed = ElementMLP(len(UAV_FEATURES), sizes, activation)
        self.sn_embed = ElementMLP(len(SN_FEATURES), sizes, activation)
        self.uav_pool: AttentionPool | None = None
        self.sn_pool: AttentionPool | None = None
        if pooling == "attention":
            by_features = keys == "features"
            uav_keys = len(UAV_FEATURES) if by_features else embed_dim
            sn_keys = len(SN_FEATURES) if by_features else embed_dim
            self.uav_pool = AttentionPool(embed_dim, uav_keys, num_heads)
            self.sn_pool = AttentionPool(embed_dim, sn_keys, num_heads)
            self.pooled_dim = embed_dim
        else:
            self.pooled_dim = 2 * embed_dim
        self.project = mlp(embed_dim + 2 * self.pooled_dim, (out_dim,), activation=activation)

    @classmethod
    def from_scenario(cls, scenario: ScenarioConfig, **kwargs: Any) -> SetEncoder:
        """A ``SetEncoder`` for ``scenario``'s observations; ``kwargs`` as ``__init__``'s."""
        return cls(scenario.n_uav, normalised_comm_radius(scenario), n_sn=scenario.n_sn, **kwargs)

    @property
    def n_uav(self) -> int:
        return self.layout.n_uav

    def resize(self, scenario: ScenarioConfig) -> None:
        """Read ``scenario``'s observations from now on (its ``n_uav``, ``n_sn`` and DPAM
        radius in its field's units); the weights stay as they are."""
        self.layout = ObservationLayout.from_scenario(scenario)
        self.comm_radius = normalised_comm_radius(scenario)

    @property
    def obs_dim(self) -> int:
        """Observation size of the scenario the encoder was built for."""
        return self.layout.obs_dim

    def layout_for(self, obs_dim: int) -> ObservationLayout:
        """The layout of an observation of ``obs_dim`` values (any ``n_sn``, this ``n_uav``).

        Raises:
            ValueError: ``obs_dim`` is not ``2 n_uav + 3 n_sn`` for any ``n_sn >= 1``.
        """
        if obs_dim == self.layout.obs_dim:
            return self.layout
        return ObservationLayout.infer(self.layout.n_uav, obs_dim)

    def forward(self, obs: Tensor) -> Tensor:
        """Encodes ``obs (..., obs_dim)`` into ``(..., out_dim)``.

        Raises:
            ValueError: ``obs_dim`` is not ``2 n_uav + 3 n_sn`` for this ``n_uav``.
        """
        layout = self.layout_for(obs.shape[-1])
        rows = obs.reshape(-1, obs.shape[-1])
        if self.chunk_size is None or rows.shape[0] <= self.chunk_size:
            encoded = self._encode(layout, rows)
        else:
            chunks = rows.split(self.chunk_size)
            encoded = torch.cat([self._encode(layout, chunk) for chunk in chunks])
        return encoded.reshape(*obs.shape[:-1], self.out_dim)

    def _encode(self, layout: ObservationLayout, obs: Tensor) -> Tensor:
        parts = layout.split(obs)
        own = self.own_embed(parts.own)
        uav_inputs = uav_features(parts, ones_column=True)
        sn_inputs = sn_features(parts, self.comm_radius, ones_column=True)
        pooled_uavs = self._pool(self.uav_pool, own, uav_inputs, self.uav_embed(uav_inputs))
        pooled_sns = self._pool(self.sn_pool, own, sn_inputs, self.sn_embed(sn_inputs))
        return self.project(torch.cat([own, pooled_uavs, pooled_sns], dim=-1))

    def _pool(
        self, pool: AttentionPool | None, query: Tensor, features: Tensor, embedded: Tensor
    ) -> Tensor:
        if embedded.shape[-2] == 0:
            return embedded.new_zeros(*query.shape[:-1], self.pooled_dim)
        if pool is None:
            return torch.cat([embedded.mean(-2), embedded.amax(-2)], dim=-1)
        # features[..., :-1] drops the ones column without a copy (a strided matmul operand).
        keys = features[..., :-1] if self.keys == "features" else embedded
        return pool(query, keys, embedded)

    def extra_repr(self) -> str:
        return (
            f"n_uav={self.n_uav}, comm_radius={self.comm_radius:g}, pooling={self.pooling!r}, "
            f"keys={self.keys!r}, out_dim={self.out_dim}"
        )


class SetTLAEncoder(nn.Module):
    """SAC-TLA on set features: ``SetEncoder`` per window step, LNGRU, temporal attention.

    Same call convention and ``encode`` as ``TLAEncoder`` (``obs_window (..., T, obs_dim)``
    with ``T == window``, optional left-padding ``mask (..., T)``), so it can replace it under
    ``WindowEncoder``. Padded steps (zero observations) are encoded like any other and then
    skipped by the LNGRU and the attention.

    Args:
        n_uav: UAVs in the scenario.
        comm_radius: DPAM radius in observation units (``normalised_comm_radius``).
        hidden_size: LNGRU hidden size ``H``; ``out_dim == H``.
        window: window length ``T``.
        layer_norm: layer-normalised GRU (``False``: plain GRU).
        attention: attention over the window's hidden states (``False``: the last one).
        set_dim: output size of the per-step set encoder (the GRU input); ``None``: ``H``.
        **set_options: the per-step ``SetEncoder``'s keyword arguments (``embed_dim``,
            ``embed_hidden``, ``pooling``, ``keys``, ``num_heads``, ``activation``, ``n_sn``,
            ``chunk_size``, which counts window steps: observations), with its defaults.
    """

    def __init__(
        self,
        n_uav: int,
        comm_radius: float,
        hidden_size: int = 64,
        window: int = 8,
        layer_norm: bool = True,
        attention: bool = True,
        set_dim: int | None = None,
        **set_options: Any,
    ) -> None:
        super().__init__()
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.window = window
        self.out_dim = hidden_size
        out_dim = hidden_size if set_dim is None else set_dim
        self.set_encoder = SetEncoder(n_uav, comm_radius, out_dim=out_dim, **set_options)
        self.gru = LNGRU(self.set_encoder.out_dim, hidden_size, layer_norm=layer_norm)
        self.attention = TemporalAttention(hidden_size) if attention else None

    @classmethod
    def from_scenario(cls, scenario: ScenarioConfig, **kwargs: Any) -> SetTLAEncoder:
        """A ``SetTLAEncoder`` for ``scenario``'s observations; ``kwargs`` as ``__init__``'s."""
        return cls(scenario.n_uav, normalised_comm_radius(scenario), n_sn=scenario.n_sn, **kwargs)

    @property
    def obs_dim(self) -> int:
        """Observation size of the scenario the encoder was built for (``WindowEncoder``
        unflattens ``CatFrames`` windows with it)."""
        return self.set_encoder.obs_dim

    def encode(
        self, obs_window: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor | None]:
        """Encodes a window and also returns the attention weights.

        Args:
            obs_window: ``(..., T, obs_dim)`` observations, oldest first, ``T == window``;
                ``obs_dim = 2 n_uav + 3 n_sn`` for any ``n_sn``.
            mask: optional ``(..., T)`` bool, ``False`` on padding before the episode start.

        Returns:
            ``features (..., out_dim)`` and ``weights (..., T)`` (``None`` without attention).
        """
        if obs_window.dim() < 2 or obs_window.shape[-2] != self.window:
            raise ValueError(
                f"expected obs_window (..., {self.window}, obs_dim), got {tuple(obs_window.shape)}"
            )
        hidden_states = self.gru(self.set_encoder(obs_window), mask)
        if self.attention is None:
            return hidden_states[..., -1, :], None
        return self.attention(hidden_states, mask)

    def forward(self, obs_window: Tensor, mask: Tensor | None = None) -> Tensor:
        """Encodes ``obs_window (..., T, obs_dim)`` and ``mask (..., T)`` to ``(..., out_dim)``."""
        return self.encode(obs_window, mask)[0]
