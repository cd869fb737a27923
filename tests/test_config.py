"""Scenario configs: presets, overrides and clear errors on bad values."""

from __future__ import annotations

import dataclasses

import pytest

from marl_uav.core import ScenarioConfig, make_scenario, scenario_presets
from marl_uav.core.simulator import Simulator


def test_presets():
    assert {"paper", "small", "large", "sparse"} <= set(scenario_presets())
    paper = make_scenario("paper")
    assert (paper.n_sn, paper.n_uav, paper.area_size) == (60, 4, 400.0)
    assert paper == ScenarioConfig()  # the dataclass defaults are the paper scenario
    small = make_scenario("small")
    assert (small.n_sn, small.n_uav, small.area_size) == (12, 2, 200.0)
    large = make_scenario("large")
    assert (large.n_sn, large.n_uav, large.area_size) == (200, 8, 800.0)
    assert make_scenario("sparse").comm_radius == 70.0
    resample = make_scenario("paper_resample")  # the paper scenario, a new layout per episode
    assert resample.resample_sns and dataclasses.replace(
        resample, resample_sns=False, name="paper"
    ) == make_scenario("paper")


def test_default_energy_weight_is_one_over_hover_energy():
    sim = Simulator(make_scenario("paper"))
    assert sim.hover_power == pytest.approx(168.49, abs=0.01)
    assert sim.w_energy == pytest.approx(1 / 168.49, rel=1e-4)
    assert Simulator(make_scenario("paper", w_energy=0.5)).w_energy == 0.5


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("n_uav", 0),
        ("n_sn", -3),
        ("comm_radius", -1.0),
        ("area_size", 0.0),
        ("power_uav", -0.1),
        ("bandwidth_bs", 0.0),
        ("d_min", -1.0),
        ("move_time", 2.0),
        ("beamforming", "mimo"),
        ("g2a_timing", "serial"),
        ("episode_length", 0),
        ("bs_position", [1.0, 2.0]),
    ],
)
def test_bad_values_name_the_key(key, value):
    with pytest.raises(ValueError, match=key):
        make_scenario("paper", **{key: value})


def test_unknown_key_lists_allowed():
    with pytest.raises(KeyError, match="comm_radius"):
        make_scenario("paper", comm_radus=50)


def test_config_object_and_dict_inputs():
    cfg = make_scenario("small", n_sn=5)
    assert make_scenario(cfg).n_sn == 5
    assert make_scenario({"n_sn": 7}).n_sn == 7
    assert cfg.obs_dim == 2 * 2 + 3 * 5


def test_every_model_yaml_sets_critic_layer_norm():
    """The yaml files are where a run's ``model.critic_layer_norm`` comes from; the
    dataclass default (off) only fills configs saved before the key existed."""
    from pathlib import Path

    import yaml

    from marl_uav.training.config import compose_config

    models = sorted((Path(__file__).resolve().parents[1] / "conf" / "model").glob("*.yaml"))
    assert models
    for path in models:
        assert "critic_layer_norm" in (yaml.safe_load(path.read_text()) or {}), path.name
    expected = {"sac_tla": True, "sac_critic_ln": True, "sac": False, "td3": False}
    for algorithm, on in expected.items():
        cfg = compose_config([f"algorithm={algorithm}"])
        assert cfg.model.critic_layer_norm is on, algorithm
