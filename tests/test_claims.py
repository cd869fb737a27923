"""The paper's claims checked from a summary table: every verdict, from synthetic rows."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from marl_uav.results.claims import (
    Comparison,
    check_claims,
    check_rivals,
    claims_markdown,
    compare,
    verdict,
)
from marl_uav.results.runs import METRICS


def _summary(rows: dict[str, dict[str, tuple[float, float, float]]]) -> pd.DataFrame:
    """``{method: {metric: (mean, ci_low, ci_high)}}`` as summarize_runs' columns."""
    records = []
    for method, metrics in rows.items():
        record = {"algorithm": method, "seeds": 3}
        for metric in METRICS:
            mean, low, high = metrics.get(metric, (0.0, 0.0, 0.0))
            record.update({metric: mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high})
        records.append(record)
    return pd.DataFrame(records)


def _aoi(mean: float, half: float = 0.1) -> dict[str, tuple[float, float, float]]:
    return {"time_avg_aoi": (mean, mean - half, mean + half)}


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        (_aoi(3.0), _aoi(4.0), "holds"),  # below, intervals apart
        (_aoi(3.0, 0.8), _aoi(4.0, 0.8), "holds on the means"),  # below, overlapping
        (_aoi(4.0, 0.8), _aoi(3.0, 0.8), "not on the means"),  # above, overlapping
        (_aoi(4.0), _aoi(3.0), "does not hold"),  # above, intervals apart
    ],
)
def test_a_comparison_is_separated_only_when_the_intervals_do_not_overlap(a, b, expected):
    rows = _summary({"sac_tla": a, "sac": b}).set_index("algorithm")
    assert verdict(rows, [Comparison("sac_tla", "sac", "time_avg_aoi")]) == expected
    claimed, separated = compare(rows, Comparison("sac", "sac_tla", "time_avg_aoi", lower=False))
    assert claimed == (expected.startswith("holds"))
    assert separated == (expected in ("holds", "does not hold"))


def test_check_claims_reads_every_claim_from_the_table():
    rows = {
        "sac_tla": {
            "time_avg_aoi": (3.6, 3.5, 3.7),
            "return_mean": (-70, -71, -69),
            "energy_kj": (64.0, 63.8, 64.2),
        },
        "sac_critic_ln": {
            "time_avg_aoi": (3.8, 3.4, 4.2),
            "return_mean": (-72, -75, -69),
            "energy_kj": (64.5, 64.0, 65.0),
        },
        "td3": {
            "time_avg_aoi": (9.0, 8.0, 10.0),
            "return_mean": (-150, -160, -140),
            "energy_kj": (65.0, 64.9, 65.1),  # not the least energy: TD3's claim fails
        },
        "sac_tla_no_window": _aoi(5.0),
        "sac_tla_no_attention": _aoi(3.5, 0.5),
        "greedy": _aoi(4.0, 0.0),
        "greedy_single_bf": _aoi(6.0, 0.0),
    }
    claims = {c.name: c for c in check_claims(_summary(rows))}
    verdicts = {name: c.verdict for name, c in claims.items()}
    assert verdicts["SAC-TLA has the lowest AoI of the learners"] == "holds on the means"
    assert verdicts["SAC-TLA has the best episode reward of the learners"] == "holds on the means"
    assert verdicts["TD3 uses the least energy of the learners"] == "does not hold"
    assert verdicts["TD3 has the highest AoI of the learners"] == "holds"
    assert verdicts["removing window costs AoI"] == "holds"
    assert verdicts["removing attention costs AoI"] == "not on the means"
    assert verdicts["removing layer norm costs AoI"] == "not measured"
    assert verdicts["coherent beamforming beats single-UAV transmission (greedy)"] == "holds"
    assert verdicts["coherent beamforming beats single-UAV transmission (static)"] == (
        "not measured"
    )
    evidence = claims["removing window costs AoI"].evidence
    assert evidence == "AoI: sac_tla 3.60 [3.50, 3.70], sac_tla_no_window 5.00 [4.90, 5.10]"
    table = claims_markdown(list(claims.values()), _summary(rows))
    assert "| TD3 has the highest AoI of the learners | holds |" in table
    assert "Seeds per learner: sac_tla 3, sac_critic_ln 3, td3 3." in table


def test_one_seed_has_no_interval_and_decides_on_the_means():
    rows = {"sac_tla": _aoi(3.0), "sac_critic_ln": {"time_avg_aoi": (4.0, math.nan, math.nan)}}
    claims = {c.name: c for c in check_claims(_summary(rows))}
    control = claims["SAC-TLA's lead is its temporal encoder, not the Q heads' layer norm"]
    assert control.verdict == "holds on the means"
    assert control.evidence == "AoI: sac_tla 3.00 [2.90, 3.10], sac_critic_ln 4.00 (1 seed)"


def test_without_the_learners_nothing_is_claimed():
    claims = check_claims(_summary({"greedy": _aoi(4.0), "static": _aoi(8.0)}))
    assert {c.verdict for c in claims} == {"not measured"}


def test_rivals_say_which_learners_sac_tla_beats():
    rows = {
        "sac_tla": {
            "time_avg_aoi": (5.1, 3.6, 8.0),
            "return_mean": (-88, -120, -73),
            "aoi_over_training": (8.0, 7.0, 9.0),
        },
        "sac_critic_ln": {
            "time_avg_aoi": (4.1, 4.0, 4.2),
            "return_mean": (-78, -79, -77),
            "aoi_over_training": (11.0, 10.0, 12.0),
        },
        "sac": {"time_avg_aoi": (12.5, 10.5, 14.5), "return_mean": (-178, -203, -152)},
        "greedy": _aoi(4.0, 0.0),  # a heuristic: not a rival
    }
    rivals = {c.name: c for c in check_rivals(_summary(rows))}
    assert set(rivals) == {
        f"sac_tla {better} than {rival}"
        for rival in ("sac_critic_ln", "sac")
        for better in ("lower AoI", "higher reward", "faster convergence (AoI over training)")
    }
    assert rivals["sac_tla lower AoI than sac"].verdict == "holds"
    assert rivals["sac_tla higher reward than sac"].verdict == "holds"
    assert rivals["sac_tla lower AoI than sac_critic_ln"].verdict == "not on the means"
    faster = rivals["sac_tla faster convergence (AoI over training) than sac_critic_ln"]
    assert faster.verdict == "holds"
    assert faster.evidence.startswith("AoI over training: sac_tla 8.00 [7.00, 9.00]")
    assert rivals["sac_tla lower AoI than sac"].evidence == (
        "AoI: sac_tla 5.10 [3.60, 8.00], sac 12.50 [10.50, 14.50]"
    )
    # the whole claim fails on sac_critic_ln alone
    claims = {c.name: c for c in check_claims(_summary(rows))}
    assert claims["SAC-TLA has the lowest AoI of the learners"].verdict == "not on the means"
    table = claims_markdown(list(claims.values()), _summary(rows), list(rivals.values()))
    assert "## Against each learner" in table
    assert "| sac_tla lower AoI than sac | holds |" in table
    assert "## Against each learner" not in claims_markdown(list(claims.values()), _summary(rows))
