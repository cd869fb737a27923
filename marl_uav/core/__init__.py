"""The system model: scenario config, the equations, and the batched simulator (pure torch)."""

from marl_uav.core.config import ScenarioConfig, make_scenario, scenario_presets
from marl_uav.core.simulator import INFO_KEYS, Simulator, SlotResult

__all__ = [
    "INFO_KEYS",
    "ScenarioConfig",
    "Simulator",
    "SlotResult",
    "make_scenario",
    "scenario_presets",
]
