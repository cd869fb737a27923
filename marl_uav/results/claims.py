"""The paper's claims, checked against a sweep's ``summary.csv``.

``check_claims(summary)`` turns the table of ``marl_uav.results.runs.summarize_runs`` (means and
95 % bootstrap intervals over seeds) into one verdict per claim of arXiv 2502.09038, so the
README's "what holds" is computed from the runs, not written by hand. ``marl_uav.results.plots``
writes the result as ``claims.md`` beside ``summary.csv``.

Each claim is a set of pairwise comparisons "method A is below (or above) method B in a
metric". A comparison is **separated** when A's and B's intervals do not overlap, and
otherwise decided by the means alone. A claim's verdict:

=========================  ===================================================================
``holds``                  every comparison goes the claimed way, and every one is separated
``holds on the means``     every comparison goes the claimed way, and some intervals overlap
``does not hold``          some comparison goes the other way with separated intervals
``not on the means``       some comparison goes the other way, and no reversal is separated
``not measured``           a method it needs has no runs
=========================  ===================================================================

With 3 seeds a bootstrap interval is wide and rough, so "on the means" is the honest verdict
for most close calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

from marl_uav.algorithms.methods import methods_of
from marl_uav.results.runs import LEARNERS, SINGLE_BF

VERDICTS = ("holds", "holds on the means", "not on the means", "does not hold", "not measured")
ABLATED = methods_of("ablation")  # the method records' ablations of SAC-TLA
BEAMFORMING_BASES = ("sac_tla", "greedy", "static")
UNITS = {
    "time_avg_aoi": "AoI",
    "energy_kj": "kJ",
    "return_mean": "reward",
    "aoi_over_training": "AoI over training",
}


@dataclass(frozen=True)
class Comparison:
    """``a`` is claimed to be below ``b`` in ``metric`` (``lower=False``: above)."""

    a: str
    b: str
    metric: str
    lower: bool = True


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims and what the runs say."""

    name: str
    verdict: str
    evidence: str


def _interval(rows: pd.DataFrame, method: str, metric: str) -> tuple[float, float, float]:
    row = rows.loc[method]
    return float(row[metric]), float(row[f"{metric}_ci_low"]), float(row[f"{metric}_ci_high"])


def compare(rows: pd.DataFrame, comparison: Comparison) -> tuple[bool, bool]:
    """``(goes the claimed way on the means, intervals separated)``."""
    a, a_low, a_high = _interval(rows, comparison.a, comparison.metric)
    b, b_low, b_high = _interval(rows, comparison.b, comparison.metric)
    claimed = a < b if comparison.lower else a > b
    separated = a_high < b_low or b_high < a_low
    return claimed, separated


def verdict(rows: pd.DataFrame, comparisons: Sequence[Comparison]) -> str:
    """The verdict of a claim made of ``comparisons`` (see the module docstring)."""
    needed = {m for c in comparisons for m in (c.a, c.b)}
    if not comparisons or not needed <= set(rows.index):
        return "not measured"
    outcomes = [compare(rows, c) for c in comparisons]
    if all(claimed for claimed, _ in outcomes):
        return "holds" if all(sep for _, sep in outcomes) else "holds on the means"
    if any(not claimed and sep for claimed, sep in outcomes):
        return "does not hold"
    return "not on the means"


def _describe(rows: pd.DataFrame, methods: Sequence[str], metric: str) -> str:
    parts = []
    for method in methods:
        if method not in rows.index:
            parts.append(f"{method}: no runs")
            continue
        mean, low, high = _interval(rows, method, metric)
        if math.isnan(low) or math.isnan(high):  # one seed: no interval
            parts.append(f"{method} {mean:.2f} (1 seed)")
        elif math.isclose(low, high):
            parts.append(f"{method} {mean:.2f}")
        else:
            parts.append(f"{method} {mean:.2f} [{low:.2f}, {high:.2f}]")
    return f"{UNITS.get(metric, metric)}: " + ", ".join(parts)


def build_claim(
    rows: pd.DataFrame, name: str, a: str, bs: Sequence[str], metric: str, lower: bool = True
) -> Claim:
    """The claim ``name``: ``a`` below (``lower``) or above each of ``bs`` in ``metric``."""
    comparisons = [Comparison(a, b, metric, lower) for b in bs]
    return Claim(name, verdict(rows, comparisons), _describe(rows, [a, *bs], metric))


def check_claims(summary: pd.DataFrame) -> list[Claim]:
    """One ``Claim`` per claim of the paper (and the control for SAC-TLA's critic)."""
    rows = summary.set_index("algorithm")
    learners = [m for m in LEARNERS if m in rows.index]
    others = [m for m in learners if m != "sac_tla"]
    not_td3 = [m for m in learners if m != "td3"]

    def claim(name: str, a: str, bs: list[str], metric: str, lower: bool = True) -> Claim:
        return build_claim(rows, name, a, bs, metric, lower)

    claims = [
        claim("SAC-TLA has the lowest AoI of the learners", "sac_tla", others, "time_avg_aoi"),
        claim(
            "SAC-TLA has the best episode reward of the learners",
            "sac_tla",
            others,
            "return_mean",
            lower=False,
        ),
        claim(
            "SAC-TLA converges fastest (lowest AoI averaged over training)",
            "sac_tla",
            others,
            "aoi_over_training",
        ),
        claim(
            "SAC-TLA's lead is its temporal encoder, not the Q heads' layer norm",
            "sac_tla",
            ["sac_critic_ln"],
            "time_avg_aoi",
        ),
        claim("TD3 uses the least energy of the learners", "td3", not_td3, "energy_kj"),
        claim(
            "TD3 has the highest AoI of the learners",
            "td3",
            not_td3,
            "time_avg_aoi",
            lower=False,
        ),
    ]
    for ablated in ABLATED:
        name = f"removing {ablated.removeprefix('sac_tla_no_').replace('_', ' ')} costs AoI"
        claims.append(claim(name, "sac_tla", [ablated], "time_avg_aoi"))
    for base in BEAMFORMING_BASES:
        name = f"coherent beamforming beats single-UAV transmission ({base})"
        claims.append(claim(name, base, [base + SINGLE_BF], "time_avg_aoi"))
    return claims


def check_rivals(summary: pd.DataFrame, method: str = "sac_tla") -> list[Claim]:
    """``method`` against each other learner in final AoI, in reward and in AoI over
    training, one verdict a pair.

    The claims "lowest AoI" and "best reward" fail as a whole on one rival; these say which
    rivals ``method`` does beat, and how firmly.
    """
    rows = summary.set_index("algorithm")
    aspects = (
        ("time_avg_aoi", True, "lower AoI"),
        ("return_mean", False, "higher reward"),
        ("aoi_over_training", True, "faster convergence (AoI over training)"),
    )
    return [
        build_claim(rows, f"{method} {better} than {rival}", method, [rival], metric, lower)
        for rival in LEARNERS
        if rival in rows.index and rival != method
        for metric, lower, better in aspects
    ]


def claims_markdown(
    claims: Sequence[Claim], summary: pd.DataFrame, rivals: Sequence[Claim] = ()
) -> str:
    """The claims as a Markdown table, with the learners and seeds it rests on; ``rivals``
    (``check_rivals``) as a second table."""
    rows = summary.set_index("algorithm")
    seeds = ", ".join(f"{m} {int(rows.loc[m, 'seeds'])}" for m in LEARNERS if m in rows.index)
    lines = [
        "# The paper's claims, checked",
        "",
        "| claim (arXiv 2502.09038) | verdict | evidence: mean [95 % CI over seeds] |",
        "|---|---|---|",
        *(f"| {c.name} | {c.verdict} | {c.evidence} |" for c in claims),
        "",
        f"Seeds per learner: {seeds or 'none'}. A verdict without 'on the means' needs "
        "non-overlapping intervals.",
    ]
    if rivals:
        lines += [
            "",
            "## Against each learner",
            "",
            "| comparison | verdict | evidence: mean [95 % CI over seeds] |",
            "|---|---|---|",
            *(f"| {c.name} | {c.verdict} | {c.evidence} |" for c in rivals),
        ]
    return "\n".join(lines) + "\n"
