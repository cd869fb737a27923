"""Typed scenario configuration (the ``scenario`` group), with the MODEL.md defaults.

The dataclass is the schema: Hydra registers it in its ConfigStore, ``parallel_env``
and ``make_torchrl_env`` build it from a preset yaml plus keyword overrides. Every
invalid value is rejected in ``__post_init__`` with the key named.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import yaml

from marl_uav.core import physics
from marl_uav.paths import conf_dir  # noqa: F401  re-exported: its home before marl_uav.paths

BEAMFORMING_CHOICES = ("coherent", "single")
# How the field's side follows a drawn n_sn (training across sizes, ``ScenarioConfig.at_size``).
AREA_RULES = ("density", "fixed")
G2A_TIMING_CHOICES = ("sum", "parallel")


@dataclass
class ScenarioConfig:
    """All parameters of the system model; defaults are the paper scenario."""

    name: str = "paper"
    n_sn: int = 60
    n_uav: int = 4
    area_size: float = 400.0
    bs_position: list[float] = field(default_factory=lambda: [1000.0, 1000.0, 0.0])
    altitude: float = 100.0
    slot_length: float = 1.0
    move_time: float = 0.5
    v_max: float = 20.0
    d_min: float = 10.0
    comm_radius: float = 100.0
    episode_length: int = 100
    data_bits: float = 1e5
    carrier_hz: float = 2.4e9
    noise_dbm: float = -110.0
    bandwidth_sn: float = 1e6
    bandwidth_uav: float = 1e6
    bandwidth_bs: float = 1e6
    power_sn: float = 0.1
    power_uav: float = 0.1
    los_a: float = 9.61
    los_b: float = 0.16
    eta_los_db: float = 1.0
    eta_nlos_db: float = 20.0
    path_loss_exponent: float = 2.0
    w_aoi: float = 0.1
    # None means 1 / (P_hov * slot_length), the MODEL.md default.
    w_energy: float | None = None
    w_coverage: float = 0.05
    penalty_oob: float = 1.0
    penalty_collision: float = 1.0
    layout_seed: int = 0
    resample_sns: bool = False
    beamforming: str = "coherent"
    g2a_timing: str = "sum"
    # Propulsion model of Zeng, Xu, Zhang (2019); rotary-wing constants.
    blade_power: float = physics.BLADE_POWER
    induced_power: float = physics.INDUCED_POWER
    tip_speed: float = physics.TIP_SPEED
    rotor_induced_velocity: float = physics.ROTOR_INDUCED_VELOCITY
    fuselage_drag_ratio: float = physics.FUSELAGE_DRAG_RATIO
    air_density: float = physics.AIR_DENSITY
    rotor_solidity: float = physics.ROTOR_SOLIDITY
    rotor_disc_area: float = physics.ROTOR_DISC_AREA
    # Training across sizes: each collected batch draws its fleet and field from these
    # (None: n_uav / n_sn alone); evaluations stay at n_uav / n_sn (docs/generalisation.md).
    n_uav_choices: list[int] | None = None
    n_sn_choices: list[int] | None = None
    # A drawn size's field: density (area_size * sqrt(drawn n_sn / n_sn): this SN density)
    # or fixed (area_size at every size)
    area_rule: str = "density"

    def __post_init__(self) -> None:
        for key in ("n_sn", "n_uav", "episode_length"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"scenario.{key} must be an integer >= 1, got {value!r}")
        positive = (
            "area_size",
            "altitude",
            "slot_length",
            "v_max",
            "comm_radius",
            "data_bits",
            "carrier_hz",
            "bandwidth_sn",
            "bandwidth_uav",
            "bandwidth_bs",
            "power_sn",
            "power_uav",
            "path_loss_exponent",
            "tip_speed",
            "rotor_induced_velocity",
            "air_density",
            "rotor_disc_area",
        )
        for key in positive:
            value = float(getattr(self, key))
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"scenario.{key} must be a finite number > 0, got {value!r}")
        non_negative = (
            "move_time",
            "d_min",
            "w_aoi",
            "w_coverage",
            "penalty_oob",
            "penalty_collision",
            "blade_power",
            "induced_power",
            "fuselage_drag_ratio",
            "rotor_solidity",
            "los_a",
            "los_b",
        )
        for key in non_negative:
            value = float(getattr(self, key))
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"scenario.{key} must be a finite number >= 0, got {value!r}")
        if self.w_energy is not None and (not math.isfinite(self.w_energy) or self.w_energy < 0):
            raise ValueError(f"scenario.w_energy must be >= 0 or null, got {self.w_energy!r}")
        if self.move_time > self.slot_length:
            raise ValueError(
                f"scenario.move_time ({self.move_time}) must be <= scenario.slot_length "
                f"({self.slot_length})"
            )
        if len(self.bs_position) != 3:
            raise ValueError(f"scenario.bs_position must be [x, y, z], got {self.bs_position!r}")
        if self.beamforming not in BEAMFORMING_CHOICES:
            raise ValueError(
                f"scenario.beamforming must be one of {BEAMFORMING_CHOICES}, "
                f"got {self.beamforming!r}"
            )
        if self.g2a_timing not in G2A_TIMING_CHOICES:
            raise ValueError(
                f"scenario.g2a_timing must be one of {G2A_TIMING_CHOICES}, got {self.g2a_timing!r}"
            )
        for key in ("n_uav_choices", "n_sn_choices"):
            _check_choices(key, getattr(self, key))
        if self.area_rule not in AREA_RULES:
            raise ValueError(
                f"scenario.area_rule must be one of {list(AREA_RULES)}, got {self.area_rule!r}"
            )

    @property
    def draws_sizes(self) -> bool:
        """Does training draw its size per batch (``n_uav_choices`` or ``n_sn_choices``)?"""
        return self.n_uav_choices is not None or self.n_sn_choices is not None

    def size_choices(self) -> list[tuple[int, int]]:
        """The ``(n_uav, n_sn)`` sizes a batch may have, in order: every pair of the choices
        (a missing list is this scenario's own count); ``[(n_uav, n_sn)]`` without choices."""
        uavs = self.n_uav_choices if self.n_uav_choices is not None else [self.n_uav]
        sns = self.n_sn_choices if self.n_sn_choices is not None else [self.n_sn]
        return [(u, n) for u in dict.fromkeys(uavs) for n in dict.fromkeys(sns)]

    def at_size(self, n_uav: int, n_sn: int) -> ScenarioConfig:
        """This scenario with ``n_uav`` UAVs and ``n_sn`` SNs: one size to train at, its field
        by ``area_rule`` and a new SN layout at every reset; no choices of its own."""
        area = self.area_size
        if self.area_rule == "density":  # n_sn / area_size**2 stays this scenario's
            area = self.area_size * math.sqrt(n_sn / self.n_sn)
        return dataclasses.replace(
            self,
            n_uav=n_uav,
            n_sn=n_sn,
            area_size=area,
            resample_sns=True,
            n_uav_choices=None,
            n_sn_choices=None,
        )

    @property
    def obs_dim(self) -> int:
        """Per-agent observation size ``2 N_UAV + 3 N_SN``."""
        return 2 * self.n_uav + 3 * self.n_sn

    @property
    def state_dim(self) -> int:
        """Global state size: UAV positions, SN positions and SN AoI."""
        return 2 * self.n_uav + 3 * self.n_sn


def _check_choices(key: str, choices: Any) -> None:
    """Refuse ``scenario.<key>`` unless it is null or a non-empty list of integers >= 1."""
    if choices is None:
        return
    values = list(choices) if isinstance(choices, (list, tuple)) else None
    if not values or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in values):
        raise ValueError(
            f"scenario.{key} must be null or a non-empty list of integers >= 1, got {choices!r}"
        )


SCENARIO_KEYS = tuple(f.name for f in dataclasses.fields(ScenarioConfig))


def scenario_presets() -> list[str]:
    """Names of the presets in ``conf/scenario/``."""
    return sorted(p.stem for p in (conf_dir() / "scenario").glob("*.yaml"))


def make_scenario(
    scenario: str | ScenarioConfig | dict[str, Any] = "paper", **overrides: Any
) -> ScenarioConfig:
    """Build a validated scenario from a preset name, a config or a dict, plus overrides.

    Args:
        scenario: a preset name in ``conf/scenario/`` (``paper``, ``small``, ...), a
            ``ScenarioConfig``, or a mapping of its fields (e.g. a Hydra ``cfg.scenario``).
        **overrides: scenario fields by name, e.g. ``n_sn=30``.

    Raises:
        KeyError: an unknown preset or field name (the allowed names are listed).
        ValueError: an invalid value (the key is named).
    """
    if isinstance(scenario, ScenarioConfig):
        values = dataclasses.asdict(scenario)
    elif isinstance(scenario, str):
        presets = scenario_presets()
        if scenario not in presets:
            raise KeyError(f"unknown scenario {scenario!r}; allowed: {presets}")
        with open(conf_dir() / "scenario" / f"{scenario}.yaml") as f:
            values = yaml.safe_load(f) or {}
        values.pop("defaults", None)
        values.setdefault("name", scenario)
    else:
        values = dict(scenario)
    values.update(overrides)
    unknown = sorted(set(values) - set(SCENARIO_KEYS))
    if unknown:
        raise KeyError(f"unknown scenario key(s) {unknown}; allowed: {list(SCENARIO_KEYS)}")
    if "bs_position" in values:
        values["bs_position"] = [float(v) for v in values["bs_position"]]
    return ScenarioConfig(**values)
