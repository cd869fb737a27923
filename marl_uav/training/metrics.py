"""The metric table: every metric of an evaluation, one row each.

``marl_uav.training.episodes.summarize`` computes the rows (each reads its ``of`` from
``EpisodeStats``), the trainer writes every one into ``metrics.csv`` and the logger, the
results' ``summary.csv`` takes the ``summary`` rows, and the plots and benches take labels,
units and directions from here. A new metric is a row here and its computation (a property
of ``EpisodeStats``). This module imports nothing, so every layer can read it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """One metric.

    Attributes:
        name: its key (``evaluation.json``, ``metrics.csv``, ``summary.csv``); a per-agent
            metric's columns are ``<name>_<j>`` (``return_uav_0``).
        label: its name on axes and in tables.
        unit: its unit (``""``: a fraction or a count without one).
        lower_is_better: which way is better (AoI, energy: lower).
        of: the ``EpisodeStats`` attribute that computes it: a tensor with the episodes
            first (the metric is its mean; per agent: of ``[:, j]``), or the value itself
            (a float; per agent, a list). ``""``: not an evaluation's (the results compute
            it from the learning curve).
        per_agent: one value per UAV.
        spread: also ``<name>_std``, the standard deviation over episodes (ddof 1).
        summary: a column of the results' ``summary.csv`` (mean over seeds, CI).
        short: its head in the benches' text tables.
    """

    name: str
    label: str
    unit: str
    lower_is_better: bool
    of: str
    per_agent: bool = False
    spread: bool = False
    summary: bool = False
    short: str = ""

    @property
    def axis_label(self) -> str:
        return f"{self.label} ({self.unit})" if self.unit else self.label

    def columns(self, n_uav: int) -> list[str]:
        """Its keys in an evaluation of ``n_uav`` agents (the spread not included)."""
        return [f"{self.name}_{j}" for j in range(n_uav)] if self.per_agent else [self.name]


METRICS: tuple[Metric, ...] = (
    Metric(
        "time_avg_aoi",
        "time-averaged AoI",
        "slots",
        True,
        "time_avg_aoi",
        spread=True,
        summary=True,
        short="AoI",
    ),
    Metric(
        "energy_kj",
        "UAV energy per episode",
        "kJ",
        True,
        "energy_kj",
        spread=True,
        summary=True,
        short="energy kJ",
    ),
    Metric("q_fraction", "forwarded fraction Q", "", False, "q", summary=True, short="Q"),
    Metric(
        "coverage",
        "coverage",
        "",
        False,
        "total_coverage",
        spread=True,
        summary=True,
        short="coverage",
    ),
    Metric(
        "return_mean",
        "episode reward",
        "",
        False,
        "returns",
        spread=True,
        summary=True,
        short="return",
    ),
    Metric("return_uav", "episode reward per UAV", "", False, "returns", per_agent=True),
    Metric(
        "energy_kj_uav", "energy per UAV and episode", "kJ", True, "energy_kj_uav", per_agent=True
    ),
    Metric("coverage_uav", "coverage per UAV", "", False, "coverage", per_agent=True),
    Metric("collision_rate", "collisions per UAV-slot", "", True, "collision_rate"),
    Metric("out_of_bounds_rate", "out-of-bounds aims per UAV-slot", "", True, "out_of_bounds_rate"),
    # From the learning curve (marl_uav.results.runs.Run.aoi_over_training), not an evaluation.
    Metric("aoi_over_training", "AoI over training", "slots", True, "", summary=True),
)


def metric(name: str) -> Metric:
    """The row named ``name``.

    Raises:
        KeyError: no row has that name.
    """
    for row in METRICS:
        if row.name == name:
            return row
    raise KeyError(f"no metric named {name!r}; the table has {[m.name for m in METRICS]}")


def evaluated() -> tuple[Metric, ...]:
    """The rows an evaluation computes (``summarize``), in the table's order."""
    return tuple(m for m in METRICS if m.of)


def summary_metrics() -> tuple[str, ...]:
    """``summary.csv``'s metrics, in the table's order."""
    return tuple(m.name for m in METRICS if m.summary)


def headline() -> tuple[str, ...]:
    """The evaluation's headline metrics: its ``summary`` rows (the benches' tables)."""
    return tuple(m.name for m in evaluated() if m.summary)


def axis_label(name: str) -> str:
    """``name``'s axis label, or ``name`` itself when the table has no such row."""
    try:
        return metric(name).axis_label
    except KeyError:
        return name


def lower_is_better(name: str) -> bool:
    return metric(name).lower_is_better


def evaluation_columns(evaluation: Mapping[str, float], n_uav: int) -> list[str]:
    """The metric keys of ``evaluation`` in the order ``metrics.csv`` writes them: every
    evaluated row's values, then their spreads."""
    rows = evaluated()
    keys = [c for m in rows for c in m.columns(n_uav)]
    keys += [f"{m.name}_std" for m in rows if m.spread]
    return [k for k in keys if k in evaluation]
