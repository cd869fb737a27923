"""The method records (``marl_uav.algorithms.methods``) agree with what they describe: each
record's config composes into a run of that method, kinds and ``needs_checkpoint`` match the
algorithm registry, and runs, claims, plots and the docs' tables read the same records."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf
from test_result_tables import LABELS as DOC_TABLE_LABELS

from marl_uav.algorithms import get_algorithm
from marl_uav.algorithms.methods import METHOD_RECORDS, METHODS_BY_NAME, method_of, methods_of
from marl_uav.policies import HEURISTICS
from marl_uav.results import claims, plots, runs
from marl_uav.training.config import compose_config


@pytest.mark.parametrize("method", METHOD_RECORDS, ids=lambda m: m.name)
def test_each_record_composes_into_a_run_of_its_method(method):
    cfg = compose_config(method.config.split())
    config = OmegaConf.to_container(cfg, resolve=True)
    assert method_of(config) == method.name
    trainable = get_algorithm(config["algorithm"]["name"]).builder.trainable
    assert method.needs_checkpoint == trainable
    assert (method.kind in ("learner", "ablation")) == trainable


def test_records_cover_the_heuristics_and_are_unique():
    assert len(METHODS_BY_NAME) == len(METHOD_RECORDS)
    assert set(methods_of("heuristic")) == set(HEURISTICS)
    assert len({m.color for m in METHOD_RECORDS}) == len(METHOD_RECORDS)


def test_runs_claims_and_plots_read_the_records():
    # the paper's comparison, in its table order (a change here changes claims.md)
    assert runs.LEARNERS == ("sac_tla", "sac_critic_ln", "sac", "td3", "tqc", "ppo")
    assert "masac" not in runs.LEARNERS and "masac" in methods_of("learner", compared_only=False)
    assert runs.HEURISTICS == ("static", "greedy", "random", "mppi")
    assert ("sac_tla", *claims.ABLATED) == runs.ABLATIONS
    for method in METHOD_RECORDS:
        assert plots.label(method.name) == method.label
        assert plots.color(method.name) == method.color
    assert plots.label("sac_tla_single_bf") == "SAC-TLA (single)"


def test_the_docs_tables_name_recorded_methods():
    for label, method in DOC_TABLE_LABELS.items():
        assert method.removesuffix(runs.SINGLE_BF) in METHODS_BY_NAME, label
