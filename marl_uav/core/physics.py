"""The equations of MODEL.md, one function each, as pure torch on broadcastable tensors.

Every function works on any leading batch shape; the simulator calls them with
``(B, N_SN)`` or ``(B, N_UAV)`` tensors. Units: metres, seconds, watts, bits.
Nothing here knows about gymnasium, PettingZoo or TorchRL.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

SPEED_OF_LIGHT = 299_792_458.0

# Rotary-wing constants of Zeng, Xu, Zhang (2019): the defaults of ``propulsion_power`` and
# of ``ScenarioConfig``.
BLADE_POWER = 79.86  # P0, W
INDUCED_POWER = 88.63  # Pi, W
TIP_SPEED = 120.0  # U_tip, m/s
ROTOR_INDUCED_VELOCITY = 4.03  # v0, m/s
FUSELAGE_DRAG_RATIO = 0.6  # d0
AIR_DENSITY = 1.225  # rho, kg/m^3
ROTOR_SOLIDITY = 0.05  # s
ROTOR_DISC_AREA = 0.503  # A, m^2


def dbm_to_watt(dbm: float) -> float:
    """``P[W] = 10^((P[dBm] - 30) / 10)``."""
    return 10.0 ** ((dbm - 30.0) / 10.0)


def reference_gain(carrier_hz: float) -> float:
    """Free-space gain at 1 m, ``rho0 = (c / (4 pi f_c))^2`` (about -40 dB at 2.4 GHz)."""
    return (SPEED_OF_LIGHT / (4.0 * math.pi * carrier_hz)) ** 2


def elevation_deg(altitude: float, distance: Tensor) -> Tensor:
    """Elevation angle in degrees, ``theta = (180/pi) asin(H / d)``, ``d`` the 3D distance."""
    # H/d can exceed 1 by one ulp when the UAV is right above the SN.
    return torch.rad2deg(torch.asin((altitude / distance).clamp(max=1.0)))


def los_probability(theta_deg: Tensor, a: float, b: float) -> Tensor:
    """Al-Hourani et al. (2014): ``P_LoS = 1 / (1 + a exp(-b (theta - a)))``."""
    if a == 0:
        return torch.ones_like(theta_deg)
    # 1 / (1 + a e^{-b(theta - a)}) = sigmoid(b theta - (a b + ln a)), one fused op fewer.
    return torch.sigmoid(b * theta_deg - (a * b + math.log(a)))


def g2a_channel_gain(
    distance: Tensor,
    p_los: Tensor,
    carrier_hz: float,
    eta_los_db: float,
    eta_nlos_db: float,
) -> Tensor:
    """Mean G2A gain ``g = 1 / (P_LoS L_LoS + (1 - P_LoS) L_NLoS)``.

    ``L_LoS = FSPL 10^(eta_LoS/10)``, ``L_NLoS = FSPL 10^(eta_NLoS/10)``,
    ``FSPL = (4 pi f_c d / c)^2``.
    """
    fspl = (4.0 * math.pi * carrier_hz / SPEED_OF_LIGHT * distance).square()
    excess_los, excess_nlos = 10.0 ** (eta_los_db / 10.0), 10.0 ** (eta_nlos_db / 10.0)
    # P L_LoS + (1 - P) L_NLoS = FSPL (eta_NLoS + P (eta_LoS - eta_NLoS))
    excess = p_los * (excess_los - excess_nlos) + excess_nlos
    return torch.reciprocal(fspl * excess)


def shannon_rate(bandwidth: float, snr: Tensor) -> Tensor:
    """``R = B log2(1 + SNR)`` in bit/s."""
    return (bandwidth / math.log(2.0)) * torch.log1p(snr)


def g2a_rate(gain: Tensor, bandwidth: float, power: float, noise_watt: float) -> Tensor:
    """SN-to-UAV rate ``R_ij = B_sn log2(1 + P_sn g_ij / sigma2)``."""
    return shannon_rate(bandwidth, (power / noise_watt) * gain)


def association_counts(serving: Tensor, served: Tensor, n_uav: int) -> Tensor:
    """``c_j = sum_i beta_ij``: SNs served by each UAV.

    ``beta_ij = 1`` when SN ``i`` is served (``served``) and its serving UAV is ``j``
    (``serving``); the matrix is kept as this index, ``(..., N_SN)``, not ``(N_SN, N_UAV)``.
    """
    zeros = torch.zeros(serving.shape[:-1] + (n_uav,), device=serving.device)
    return zeros.scatter_add_(-1, serving, served.to(zeros.dtype))


def g2a_phase_time(
    serving: Tensor,
    served: Tensor,
    data_bits: float,
    rate: Tensor,
    n_uav: int,
    timing: str = "sum",
) -> tuple[Tensor, Tensor]:
    """Per-UAV G2A time ``delta_j`` and the phase length ``delta_G2A = max_j delta_j``.

    ``delta_j = sum_i beta_ij D_i / R_ij`` (``timing="sum"``, the paper's formula) or
    ``max_i`` of the same terms (``timing="parallel"``: the FDMA bands run side by side).

    Args:
        serving: ``(..., N_SN)`` index of each SN's nearest UAV.
        served: ``(..., N_SN)`` bool, the SN is within ``r_c`` of it.
        data_bits: ``D_i``.
        rate: ``(..., N_SN)`` rate of each SN to its serving UAV.
        n_uav: number of UAVs.
        timing: ``"sum"`` or ``"parallel"``.
    """
    per_sn = torch.where(served, data_bits / rate, 0.0)
    zeros = per_sn.new_zeros(per_sn.shape[:-1] + (n_uav,))
    if timing == "sum":
        delta_j = zeros.scatter_add_(-1, serving, per_sn)
    else:
        delta_j = zeros.scatter_reduce_(-1, serving, per_sn, "amax")
    return delta_j, delta_j.amax(-1)


def a2a_gain(distance: Tensor, rho0: float, alpha: float) -> Tensor:
    """LoS A2A gain ``h_jk = rho0 / d_jk^alpha``, pairs closer than 1 m taken as 1 m apart."""
    return rho0 / distance.clamp(min=1.0) ** alpha


def broadcast_rate(pair_rate: Tensor, eye: Tensor | None = None) -> Tensor:
    """``R_j^A2A = min_{k != j} R_jk`` from a ``(..., N_UAV, N_UAV)`` pair-rate matrix.

    The diagonal is ignored; with one UAV the rate is ``inf`` (nothing to broadcast).

    Args:
        pair_rate: the rates ``R_jk``.
        eye: optional cached ``(N_UAV, N_UAV)`` bool identity.
    """
    if eye is None:
        eye = torch.eye(pair_rate.shape[-1], dtype=torch.bool, device=pair_rate.device)
    return pair_rate.masked_fill(eye, math.inf).amin(-1)


def a2a_phase_time(collected_bits: Tensor, rate: Tensor) -> Tensor:
    """``delta_A2A = max_j S_j / R_j^A2A`` (0 with one UAV or when nothing was collected)."""
    return torch.where(collected_bits > 0, collected_bits / rate, 0.0).amax(-1)


def beamforming_snr(
    distance_bs: Tensor, power: float, g0: float, alpha: float, noise_watt: float, mode: str
) -> Tensor:
    """SNR at the BS from the UAVs' virtual antenna array.

    ``coherent``: ``SNR = (sum_j sqrt(P g0 d_jBS^-alpha))^2 / sigma2``;
    ``single``: the best single UAV, ``max_j P g0 d_jBS^-alpha / sigma2``.

    Args:
        distance_bs: ``(..., N_UAV)`` 3D distances to the BS.
    """
    # sqrt(P g0 d^-alpha) = sqrt(P g0) d^(-alpha/2)
    amplitude = math.sqrt(power * g0) * distance_bs.pow(-alpha / 2.0)
    combined = amplitude.sum(-1) if mode == "coherent" else amplitude.amax(-1)
    return combined.square() / noise_watt


def a2g_phase_time(slot: float, move: float, delta_g2a: Tensor, delta_a2a: Tensor) -> Tensor:
    """``delta_A2G = max(0, tau - tau_move - delta_G2A - delta_A2A)``."""
    return (slot - move - delta_g2a - delta_a2a).clamp(min=0.0)


def forwarded_fraction(s_g2a: Tensor, s_a2g: Tensor, s_c: float) -> Tensor:
    """``Q = min(S_G2A, S_A2G) / S_c``, in ``[0, 1]``."""
    return torch.minimum(s_g2a, s_a2g) / s_c


def aoi_update(aoi: Tensor, served: Tensor, q: Tensor) -> Tensor:
    """``A_i <- (1 - Q)(A_i + 1)`` for served SNs, ``A_i + 1`` otherwise.

    Args:
        aoi: ``(..., N_SN)``; served: ``(..., N_SN)`` bool; q: ``(...)``.
    """
    grown = aoi + 1.0
    return torch.where(served, (1.0 - q).unsqueeze(-1) * grown, grown)


def propulsion_power(
    speed: Tensor,
    blade_power: float = BLADE_POWER,
    induced_power: float = INDUCED_POWER,
    tip_speed: float = TIP_SPEED,
    induced_velocity: float = ROTOR_INDUCED_VELOCITY,
    drag_ratio: float = FUSELAGE_DRAG_RATIO,
    air_density: float = AIR_DENSITY,
    solidity: float = ROTOR_SOLIDITY,
    disc_area: float = ROTOR_DISC_AREA,
) -> Tensor:
    """Rotary-wing propulsion power (Zeng, Xu, Zhang 2019).

    ``P(v) = P0 (1 + 3 v^2 / U_tip^2) + Pi sqrt(sqrt(1 + v^4 / (4 v0^4)) - v^2 / (2 v0^2))
    + 0.5 d0 rho s A v^3``; ``P(0) = P0 + Pi`` is the hovering power.
    """
    v2 = speed.square()
    blade = (3.0 * blade_power / tip_speed**2) * v2 + blade_power
    u = v2 / (2.0 * induced_velocity**2)  # v^4 / (4 v0^4) = u^2
    # sqrt(1 + u^2) - u loses digits at high speed; it is >= 0 mathematically.
    inner = (u.square() + 1.0).sqrt() - u
    induced = induced_power * inner.clamp(min=0.0).sqrt()
    parasite = (0.5 * drag_ratio * air_density * solidity * disc_area) * v2 * speed
    return blade + induced + parasite


def slot_energy(
    move_power: Tensor, hover_power: float, move_time: float, hover_time: Tensor
) -> Tensor:
    """``E_j = P(v_j) tau_move + P_hov (delta_G2A + delta_A2A + delta_A2G)``."""
    return move_power * move_time + hover_power * hover_time.unsqueeze(-1)


def agent_reward(
    aoi_mean: Tensor,
    energy: Tensor,
    served: Tensor,
    out_of_bounds: Tensor,
    collision: Tensor,
    w_aoi: float,
    w_energy: float,
    w_coverage: float,
    penalty_oob: float,
    penalty_collision: float,
) -> Tensor:
    """``r_j = -rho1 A(t) - rho2 E_j + rho3 c_j - p_j`` (paper Eq. reward).

    ``p_j = p_oob [out of bounds] + p_col [in a collision]``.
    """
    penalty = penalty_oob * out_of_bounds.float() + penalty_collision * collision.float()
    return -w_aoi * aoi_mean.unsqueeze(-1) - w_energy * energy + w_coverage * served - penalty
