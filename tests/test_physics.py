"""Each equation of MODEL.md against numbers worked out here in plain Python (math module)."""

from __future__ import annotations

import math

import pytest
import torch

from marl_uav.core import Simulator, make_scenario
from marl_uav.core import physics as ph

C = 299_792_458.0
F_C = 2.4e9
NOISE = 10 ** ((-110 - 30) / 10)  # -110 dBm in W
RHO0 = (C / (4 * math.pi * F_C)) ** 2


def g2a_rate_by_hand(horizontal: float, altitude: float = 100.0) -> float:
    d = math.hypot(horizontal, altitude)
    theta = math.degrees(math.asin(altitude / d))
    p_los = 1 / (1 + 9.61 * math.exp(-0.16 * (theta - 9.61)))
    fspl = (4 * math.pi * F_C * d / C) ** 2
    loss = p_los * fspl * 10**0.1 + (1 - p_los) * fspl * 10**2.0
    return 1e6 * math.log2(1 + 0.1 / loss / NOISE)


def t(x: float | list[float]) -> torch.Tensor:
    return torch.tensor(x, dtype=torch.float64)


def test_reference_gain_is_minus_40_db():
    assert 10 * math.log10(ph.reference_gain(F_C)) == pytest.approx(-40.05, abs=0.01)
    assert ph.dbm_to_watt(-110.0) == pytest.approx(1e-14)


@pytest.mark.parametrize("theta", [10.0, 26.57, 45.0, 90.0])
def test_los_probability(theta):
    expected = 1 / (1 + 9.61 * math.exp(-0.16 * (theta - 9.61)))
    assert float(ph.los_probability(t(theta), 9.61, 0.16)) == pytest.approx(expected, rel=1e-12)


def test_elevation_right_above_is_90_degrees():
    assert float(ph.elevation_deg(100.0, t(100.0))) == pytest.approx(90.0)
    assert float(ph.elevation_deg(100.0, t(200.0))) == pytest.approx(30.0)


@pytest.mark.parametrize("horizontal", [0.0, 50.0, 100.0, 200.0])
def test_g2a_gain_and_rate(horizontal):
    d = math.hypot(horizontal, 100.0)
    theta = ph.elevation_deg(100.0, t(d))
    p_los = ph.los_probability(theta, 9.61, 0.16)
    gain = ph.g2a_channel_gain(t(d), p_los, F_C, 1.0, 20.0)
    rate = ph.g2a_rate(gain, 1e6, 0.1, NOISE)
    assert float(rate) == pytest.approx(g2a_rate_by_hand(horizontal), rel=1e-9)


def test_g2a_reference_figures():
    # MODEL.md: an SN right below a UAV gets about 16.3 Mbit/s, one 200 m away about 9.0.
    assert g2a_rate_by_hand(0.0) / 1e6 == pytest.approx(16.3, abs=0.05)
    assert g2a_rate_by_hand(200.0) / 1e6 == pytest.approx(9.0, abs=0.05)


def test_g2a_phase_time_sum_and_parallel():
    serving = torch.tensor([[0, 0, 1, 1]])
    served = torch.tensor([[True, True, True, False]])
    rate = t([[1e6, 2e6, 4e6, 8e6]])
    delta_j, delta = ph.g2a_phase_time(serving, served, 1e5, rate, 3, "sum")
    assert delta_j.tolist()[0] == pytest.approx([0.1 + 0.05, 0.025, 0.0])
    assert float(delta) == pytest.approx(0.15)
    delta_j, delta = ph.g2a_phase_time(serving, served, 1e5, rate, 3, "parallel")
    assert delta_j.tolist()[0] == pytest.approx([0.1, 0.025, 0.0])
    assert ph.association_counts(serving, served, 3).tolist() == [[2.0, 1.0, 0.0]]


def test_a2a_broadcast_rate_is_minimum_over_others():
    pos = t([[0.0, 0.0], [100.0, 0.0], [0.0, 300.0]])
    dist = torch.cdist(pos, pos)
    h = ph.a2a_gain(dist, RHO0, 2.0)
    pair = ph.shannon_rate(1e6, 0.1 * h / NOISE)
    rate = ph.broadcast_rate(pair)
    farthest = (300.0, math.hypot(100, 300), math.hypot(100, 300))
    by_hand = [1e6 * math.log2(1 + 0.1 * RHO0 / d**2 / NOISE) for d in farthest]
    assert rate.tolist() == pytest.approx(by_hand, rel=1e-9)
    # A2A time: max_j S_j / R_j; zero when nothing was collected.
    collected = t([2e5, 0.0, 1e5])
    assert float(ph.a2a_phase_time(collected, rate)) == pytest.approx(
        max(2e5 / by_hand[0], 1e5 / by_hand[2])
    )
    assert float(ph.a2a_phase_time(torch.zeros(3, dtype=torch.float64), rate)) == 0.0


def test_a2a_clamps_pairs_closer_than_one_metre():
    assert float(ph.a2a_gain(t(0.0), RHO0, 2.0)) == pytest.approx(RHO0)
    assert float(ph.a2a_gain(t(0.3), RHO0, 2.0)) == pytest.approx(RHO0)


def test_beamforming_snr_reference_figure():
    # MODEL.md: four UAVs at (100|300, 100|300) reach the BS at ~13.6 Mbit/s, SNR ~40.9 dB.
    dists = [
        math.sqrt((1000 - x) ** 2 + (1000 - y) ** 2 + 100**2)
        for x in (100, 300)
        for y in (100, 300)
    ]
    snr_hand = sum(math.sqrt(0.1 * RHO0 / d**2) for d in dists) ** 2 / NOISE
    snr = ph.beamforming_snr(t(dists), 0.1, RHO0, 2.0, NOISE, "coherent")
    assert float(snr) == pytest.approx(snr_hand, rel=1e-9)
    assert 10 * math.log10(float(snr)) == pytest.approx(40.9, abs=0.05)
    assert float(ph.shannon_rate(1e6, snr)) / 1e6 == pytest.approx(13.6, abs=0.05)
    single = ph.beamforming_snr(t(dists), 0.1, RHO0, 2.0, NOISE, "single")
    assert float(single) == pytest.approx(0.1 * RHO0 / min(dists) ** 2 / NOISE, rel=1e-9)
    # N coherent transmitters gain up to N^2 over one: here between N and N^2 (unequal paths).
    assert 4 < float(snr) / float(single) < 16


def test_forwarded_fraction_and_a2g_time():
    assert float(ph.a2g_phase_time(1.0, 0.5, t(0.1), t(0.15))) == pytest.approx(0.25)
    assert float(ph.a2g_phase_time(1.0, 0.5, t(0.4), t(0.3))) == 0.0
    q = ph.forwarded_fraction(t(3e6), t(2e6), 6e6)
    assert float(q) == pytest.approx(1 / 3)
    assert float(ph.forwarded_fraction(t(3e6), t(9e6), 6e6)) == pytest.approx(0.5)


def test_aoi_update():
    aoi = t([[0.0, 4.0, 9.0]])
    served = torch.tensor([[True, False, True]])
    new = ph.aoi_update(aoi, served, t([0.25]))
    assert new.tolist()[0] == pytest.approx([0.75 * 1, 5.0, 0.75 * 10])
    # Q = 1 resets a served SN's AoI to zero; Q = 0 lets it grow as if unserved.
    assert ph.aoi_update(aoi, served, t([1.0])).tolist()[0] == pytest.approx([0.0, 5.0, 0.0])
    assert ph.aoi_update(aoi, served, t([0.0])).tolist()[0] == pytest.approx([1.0, 5.0, 10.0])


@pytest.mark.parametrize(("speed", "power"), [(0.0, 168.49), (10.0, 126.03), (20.0, 178.30)])
def test_propulsion_power_check_values(speed, power):
    assert float(ph.propulsion_power(t(speed))) == pytest.approx(power, abs=0.01)


def test_propulsion_power_by_hand_at_7_ms():
    v = 7.0
    by_hand = (
        79.86 * (1 + 3 * v**2 / 120**2)
        + 88.63 * math.sqrt(math.sqrt(1 + v**4 / (4 * 4.03**4)) - v**2 / (2 * 4.03**2))
        + 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * v**3
    )
    assert float(ph.propulsion_power(t(v))) == pytest.approx(by_hand, rel=1e-12)


def test_reward_terms():
    r = ph.agent_reward(
        aoi_mean=t([10.0]),
        energy=t([[168.49, 200.0]]),
        served=t([[4.0, 0.0]]),
        out_of_bounds=torch.tensor([[False, True]]),
        collision=torch.tensor([[True, True]]),
        w_aoi=0.1,
        w_energy=1 / 168.49,
        w_coverage=0.05,
        penalty_oob=1.0,
        penalty_collision=1.0,
    )
    assert r.tolist()[0] == pytest.approx([-1.0 - 1.0 + 0.2 - 1.0, -1.0 - 200 / 168.49 - 2.0])


def test_one_slot_of_the_simulator_by_hand():
    """A whole slot at the reference formation, recomputed from the formulas above."""
    cfg = make_scenario("paper", n_sn=3)
    sim = Simulator(cfg, seed=0)
    formation = torch.tensor([[100.0, 100.0], [300.0, 100.0], [100.0, 300.0], [300.0, 300.0]])
    sns = torch.tensor([[100.0, 100.0], [150.0, 100.0], [200.0, 300.0]])
    sim.reset(uav_positions=formation, sn_positions=sns, aoi=torch.tensor([2.0, 0.0, 5.0]))
    res = sim.step(torch.zeros(1, 4, 2))
    # SN0 below UAV0, SN1 50 m from UAV0, SN2 100 m from UAV2 and UAV3: tie -> lower index 2.
    assert res.served.tolist() == [[2, 0, 1, 0]]
    delta_0 = 1e5 / g2a_rate_by_hand(0.0) + 1e5 / g2a_rate_by_hand(50.0)
    delta_2 = 1e5 / g2a_rate_by_hand(100.0)
    assert float(res.delta_g2a) == pytest.approx(max(delta_0, delta_2), rel=1e-5)
    rate_a2a = [1e6 * math.log2(1 + 0.1 * RHO0 / d**2 / NOISE) for d in (math.hypot(200, 200),)]
    # UAV0's farthest peer is UAV3 (diagonal); UAV2's farthest is UAV1 (diagonal).
    assert float(res.delta_a2a) == pytest.approx(2e5 / rate_a2a[0], rel=1e-5)
    dists = [math.sqrt((1000 - x) ** 2 + (1000 - y) ** 2 + 100**2) for x, y in formation.tolist()]
    rate_bs = 1e6 * math.log2(1 + sum(math.sqrt(0.1 * RHO0) / d for d in dists) ** 2 / NOISE)
    assert float(res.rate_bs) == pytest.approx(rate_bs, rel=1e-5)
    delta_a2g = 0.5 - float(res.delta_g2a) - float(res.delta_a2a)
    assert float(res.delta_a2g) == pytest.approx(delta_a2g, rel=1e-5)
    q = min(3e5, delta_a2g * rate_bs) / 3e5
    assert float(res.q_fraction) == pytest.approx(q, rel=1e-5)
    assert sim.aoi.tolist()[0] == pytest.approx([(1 - q) * 3, (1 - q) * 1, (1 - q) * 6], rel=1e-5)
    assert float(res.aoi_mean) == pytest.approx((1 - q) * 10 / 3, rel=1e-5)
    hover = 168.49 * 0.5 + 168.49 * 0.5  # no motion: P(0) over the whole slot
    assert res.energy.tolist()[0] == pytest.approx([hover] * 4, rel=1e-4)
    expected_r = [-0.1 * (1 - q) * 10 / 3 - 1.0 + 0.05 * c for c in (2, 0, 1, 0)]
    assert res.reward.tolist()[0] == pytest.approx(expected_r, rel=1e-4)


def test_move_phase_speed_clipping_and_flags():
    cfg = make_scenario("paper", n_sn=3)
    sim = Simulator(cfg, seed=0)
    sim.reset(
        uav_positions=torch.tensor([[5.0, 200.0], [200.0, 200.0], [205.0, 200.0], [300, 300]])
    )
    # UAV0 flies out of the area (clipped), UAV1 and UAV2 are 5 m apart (collision),
    # UAV3 gets an over-long action that is scaled to norm 1.
    res = sim.step(torch.tensor([[[-1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [3.0, 4.0]]]))
    assert sim.uav_pos[0, 0].tolist() == pytest.approx([0.0, 200.0])
    assert res.out_of_bounds.tolist() == [[True, False, False, False]]
    assert res.collision.tolist() == [[False, True, True, False]]
    # Actions are clipped to the box first: (1, 1) scaled to norm 1 -> 10 m at 20 m/s.
    assert sim.uav_pos[0, 3].tolist() == pytest.approx([300 + 10 / math.sqrt(2)] * 2, rel=1e-5)
    assert res.speed.tolist()[0] == pytest.approx([10.0, 0.0, 0.0, 20.0], rel=1e-5)
    p = [float(ph.propulsion_power(t(v))) for v in (10.0, 0.0, 0.0, 20.0)]
    hover_time = float(res.delta_g2a + res.delta_a2a + res.delta_a2g)
    assert res.energy.tolist()[0] == pytest.approx(
        [pv * 0.5 + 168.49 * hover_time for pv in p], rel=1e-4
    )


def test_single_uav_has_no_a2a_phase():
    cfg = make_scenario("small", n_uav=1)
    sim = Simulator(cfg, seed=0)
    sim.reset(uav_positions=torch.tensor([[100.0, 100.0]]))
    res = sim.step(torch.zeros(1, 1, 2))
    assert float(res.delta_a2a) == 0.0
    assert int(res.served.sum()) > 0


def test_parallel_g2a_timing_is_never_slower():
    base = Simulator(make_scenario("paper"), seed=1)
    par = Simulator(make_scenario("paper", g2a_timing="parallel"), seed=1)
    base.reset()
    par.reset()
    a = torch.zeros(1, 4, 2)
    r_sum, r_par = base.step(a), par.step(a)
    assert float(r_par.delta_g2a) <= float(r_sum.delta_g2a)
    assert float(r_par.q_fraction) >= float(r_sum.q_fraction)


def test_single_beamforming_is_weaker():
    coh = Simulator(make_scenario("paper"), seed=1)
    one = Simulator(make_scenario("paper", beamforming="single"), seed=1)
    coh.reset()
    one.reset()
    a = torch.zeros(1, 4, 2)
    r_coh, r_one = coh.step(a), one.step(a)
    assert float(r_one.rate_bs) < float(r_coh.rate_bs)
    assert float(r_one.q_fraction) <= float(r_coh.q_fraction)
