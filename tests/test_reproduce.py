"""The experiment records, the reproduce runner and the leaderboard (issue 41)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from marl_uav.experiments.record_sets import load_records, records_by_name
from marl_uav.experiments.records import EXPORTS, RECORDS, SWEEP_DEST
from marl_uav.results import leaderboard as lb
from marl_uav.results import quotes
from marl_uav.results.reproduce import REPO, main, reproduce, row_state, seed_state

RESULTS = REPO / "docs" / "results"
TINY = [
    "algorithm=sac",
    "scenario=small",
    "trainer=tiny",
    "device=cpu",
    "env.num_envs=4",
    "trainer.total_frames=1600",
    "trainer.checkpoint_every_frames=200",
    "trainer.eval_every_frames=400",
    "trainer.num_threads=1",
]


def _tiny_records(path: Path, *extra: dict) -> Path:
    rows = [
        {
            "name": "tiny_sac",
            "label": "tiny SAC",
            "kind": "comparison",
            "overrides": TINY,
            "seeds": [0],
            "sweep": "tiny",
            "subdir": "sac_seed{seed}",
        },
        *extra,
    ]
    path.write_text(yaml.safe_dump(rows))
    return path


def test_every_committed_run_folder_is_a_record_and_matches_it():
    """Each run folder under the results' sweeps belongs to a record, and none differs
    from its record (overrides, seed, pinned commit)."""
    claimed = {r.committed(RESULTS, s).resolve() for r in RECORDS for s in r.seeds}
    folders = set()
    for dest in SWEEP_DEST.values():
        # a chain's stages sit one level deeper (<chain folder>/<stage>)
        found = [*(RESULTS / dest).glob("*/config.yaml"), *(RESULTS / dest).glob("*/*/config.yaml")]
        folders |= {p.parent.resolve() for p in found if p.parent.name != ".hydra"}
    assert len(folders) >= 77  # the comparison, ablations, on-policy, DAgger, layouts
    assert folders - claimed == set()
    states = [seed_state(r, s, RESULTS, REPO / "no_runs") for r in RECORDS for s in r.seeds]
    assert [s for s in states if s.state == "mismatch"] == []
    assert sum(s.state == "done" for s in states) == len(folders)


def test_a_hand_edited_run_folder_is_reported_not_reused(tmp_path):
    record = records_by_name()["sac"]
    dest = record.committed(tmp_path, 0)
    shutil.copytree(record.committed(RESULTS, 0), dest)
    overrides = dest / ".hydra" / "overrides.yaml"
    overrides.write_text(overrides.read_text().replace("algorithm=sac", "algorithm=td3"))
    state = seed_state(record, 0, tmp_path, tmp_path / "runs")
    assert state.state == "mismatch"
    assert any(p.startswith("algorithm: run 'td3', record 'sac'") for p in state.problems)
    outcome = reproduce(["sac"], RECORDS, tmp_path, tmp_path / "runs")
    assert [(o.record.name, o.status) for o in outcome] == [("sac", "failed")]
    assert not (tmp_path / "runs" / "logs").exists()  # nothing ran


def test_dry_run_lists_rows_and_an_unknown_row_names_the_closest(capsys):
    assert main(["--dry-run", "sac_tla_finetune"]) == 0
    out = capsys.readouterr().out.splitlines()
    # the fine-tune and, first, the student it starts from
    assert out[0].startswith("[done] dagger_tla: 3/3 seeds done")
    assert out[1].startswith("[done] sac_tla_finetune: 3/3 seeds done")
    assert main(["--dry-run", "sac_tl"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean sac_tla" in err


def test_a_row_whose_dependency_failed_is_blocked(tmp_path):
    broken = {
        "name": "broken",
        "label": "broken",
        "kind": "comparison",
        "overrides": ["algorithm=no_such_algorithm"],
        "seeds": [0],
        "sweep": "tiny",
        "subdir": "broken_seed{seed}",
    }
    needs = {**broken, "name": "needs_it", "subdir": "needs_seed{seed}", "depends": ["broken"]}
    records = load_records(_tiny_records(tmp_path / "records.yaml", broken, needs))
    outcomes = reproduce(["needs_it"], records, tmp_path / "results", tmp_path / "runs")
    assert [(o.record.name, o.status) for o in outcomes] == [
        ("broken", "failed"),
        ("needs_it", "blocked"),
    ]
    assert "no such option" in (tmp_path / "runs" / "logs" / "broken.log").read_text()


def test_launcher_arguments_go_to_hydra_and_others_are_refused():
    from marl_uav.results.reproduce import _parse

    args, launcher = _parse(["sac", "hydra/launcher=joblib_2", "ppo", "hydra.launcher.n_jobs=4"])
    assert args.rows == ["sac", "ppo"]
    assert launcher == ["hydra/launcher=joblib_2", "hydra.launcher.n_jobs=4"]
    with pytest.raises(SystemExit):
        _parse(["sac", "algorithm=td3"])


def test_records_file_errors_name_the_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump([{"name": "x", "label": "x", "colour": "red"}]))
    with pytest.raises(ValueError, match=r"unknown fields \['colour'\].*missing fields"):
        load_records(path)


def _run(args: list[str], **kwargs) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "marl_uav.results.reproduce", *args]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    return subprocess.Popen(cmd, cwd=REPO, env=env, start_new_session=True, **kwargs)


@pytest.mark.slow
def test_a_tiny_row_end_to_end_and_after_a_sigkill(tmp_path):
    """reproduce ROW trains, is killed mid-row, resumes from the checkpoint, then turns
    the run into results as data and a leaderboard row."""
    records = _tiny_records(tmp_path / "records.yaml")
    results, runs = tmp_path / "results", tmp_path / "runs"
    args = ["tiny_sac", "--records", str(records), "--results", str(results)]
    args += ["--runs", str(runs), "--no-figures"]
    proc = _run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = runs / "tiny" / "sac_seed0" / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 300
    while not checkpoint.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert checkpoint.exists() and proc.poll() is None, "killed before the first checkpoint"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    (state,) = row_state(load_records(records)[0], results, runs).seeds
    assert state.state == "partial" and 0 < state.frames < 1600

    done = _run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out, _ = done.communicate(timeout=600)
    assert done.returncode == 0, out
    assert "[run] tiny_sac: training seeds [0]" in out and "[done] tiny_sac" in out
    folder = results / "tiny" / "sac_seed0"
    assert sorted(p.name for p in folder.iterdir()) == [
        ".hydra",
        "config.yaml",
        "evaluation.json",
        "git.json",
        "metrics.csv",
        "run.json",
    ]
    metrics = pd.read_csv(folder / "metrics.csv")
    assert metrics["frames"].is_unique and metrics["frames"].max() == 1600
    assert str(runs) not in (folder / ".hydra" / "hydra.yaml").read_text()
    board = pd.read_csv(results / lb.LEADERBOARD)
    assert list(board["name"]) == ["tiny_sac"] and board.loc[0, "frames"] == 1600
    evaluation = yaml.safe_load((folder / "evaluation.json").read_text())
    assert board.loc[0, "paper_aoi"] == pytest.approx(evaluation["time_avg_aoi"], rel=1e-5)
    # Run again: nothing left to train.
    again = _run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out, _ = again.communicate(timeout=300)
    assert again.returncode == 0 and "[run]" not in out and "[done] tiny_sac" in out


def test_seeds_bring_only_those_seeds_to_done(tmp_path, capsys):
    """``--seeds 1`` trains and commits seed 1 of a two-seed row, leaves seed 0 missing, and
    skips a row with neither; a seed list that is not integers is refused."""
    two = {
        "name": "tiny_two",
        "label": "tiny SAC, two seeds",
        "kind": "comparison",
        "overrides": [*TINY, "trainer.total_frames=400"],
        "seeds": [0, 1],
        "sweep": "tiny",
        "subdir": "two_seed{seed}",
        "paper": "",
    }
    records = _tiny_records(tmp_path / "records.yaml", two)
    results, runs = tmp_path / "results", tmp_path / "runs"
    args = ["--records", str(records), "--results", str(results), "--runs", str(runs)]
    args.append("--no-figures")
    assert main(["tiny_two", "tiny_sac", "--seeds", "1", *args]) == 1  # tiny_sac: skipped
    out = capsys.readouterr().out
    assert "[run] tiny_two: training seeds [1]" in out and "[done] tiny_two" in out
    assert "[skip] tiny_sac: none of its seeds [0] is in --seeds" in out
    states = row_state(load_records(records)[1], results, runs).seeds
    assert [s.state for s in states] == ["missing", "done"]
    assert main(["tiny_two", "--seeds", "one", *args]) == 2
    assert "--seeds integers" in capsys.readouterr().err


def test_the_docs_tables_are_the_leaderboard():
    """Every marked table of README.md and docs/*.md is rendered from leaderboard.csv as
    committed (README's top rows, docs/results.md's whole table, the pages' own rows)."""
    table, pairs = lb.read_leaderboard(RESULTS)
    text = lb.blocks(table, pairs)
    found = []
    for page in quotes.pages(REPO):
        doc = page.read_text()
        found += lb.BLOCK.findall(doc)
        assert lb.render_blocks(doc, table, pairs) == doc, f"{page.name}: rerun leaderboard"
    assert {"short", "full", "comparison"} <= set(found) and len(found) >= 5
    assert (RESULTS / lb.RENDERED).read_text().endswith(text["full"] + "\n")
    # every record with committed runs is a row, once
    assert sorted(table["name"]) == sorted(
        r.name for r in RECORDS if (r.committed(RESULTS, r.seeds[0]) / "config.yaml").exists()
    )
    # sorted by the paper layout's return, best first
    paper = table["paper_return"].dropna()
    assert paper.is_monotonic_decreasing and len(paper) > 20


@pytest.mark.slow
def test_the_leaderboard_regenerates_from_the_run_folders(tmp_path):
    """leaderboard.csv is what the committed run folders and evaluations give."""
    fresh = lb.leaderboard(RESULTS)
    fresh.to_csv(tmp_path / "board.csv", index=False, float_format="%.6g")
    assert (tmp_path / "board.csv").read_text() == (RESULTS / lb.LEADERBOARD).read_text()


def test_decision_cost_times_the_policy_not_the_env(tmp_path):
    """experiments.decision_cost: a learner's forward pass and greedy's rule, both measured; the
    JSON is what the leaderboard's ms_per_slot column reads."""
    from marl_uav.experiments import decision_cost

    out = tmp_path / "cost.json"
    argv = ["dagger", "greedy", "--slots", "3", "--repeats", "1", "--json", str(out)]
    assert decision_cost.main(argv) == 0
    costs = yaml.safe_load(out.read_text())["ms_per_slot"]
    assert set(costs) == {"dagger", "greedy"} and all(0 < v < 1000 for v in costs.values())
    row = lb.record_row(records_by_name()["greedy"], RESULTS, costs)
    assert row["ms_per_slot"] == costs["greedy"]


def test_decision_cost_freeze_ab_times_both_and_puts_the_freeze_back(capsys):
    """--freeze-ab: the set student with and without the rollout's folds, then the real
    ``frozen_weights`` in both places the rollout and ms_per_slot take it from."""
    from marl_uav.experiments import decision_cost
    from marl_uav.models import set_encoder
    from marl_uav.training import episodes

    real = set_encoder.frozen_weights
    argv = ["--freeze-ab", "chain_dagger", "--slots", "3", "--repeats", "1"]
    assert decision_cost.main(argv) == 0
    ab = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert ab["off"] > 0 and ab["on"] > 0 and ab["x"] == pytest.approx(ab["off"] / ab["on"], 0.01)
    assert episodes.frozen_weights is real and set_encoder.frozen_weights is real


def test_the_readmes_results_are_the_leaderboards():
    """Outside the leaderboard's block, the README's results section states no result."""
    readme = (REPO / "README.md").read_text()
    section = readme[
        readme.index("## Results\n") : readme.index("\n## ", readme.index("## Results\n") + 1)
    ]
    start = section.index(lb.MARKER.format(which="short"))
    outside = section[:start] + section[section.index(lb.END) :]
    assert re.findall(r"\d+\.\d+", outside) == []
    assert len(readme) < 15_000


def _chain_stage_folder(record, runs: Path, seed: int, stages: list[str]) -> Path:
    """A stage's run folder as the chain app leaves it: the composed config of the stage's
    overrides, a final evaluation, and ``chain.json`` listing ``stages``."""
    from omegaconf import OmegaConf

    from marl_uav.training.config import compose_config

    folder = record.running(runs, seed)
    folder.mkdir(parents=True)
    OmegaConf.save(compose_config(record.stage_overrides(runs, seed)), folder / "config.yaml")
    (folder / "evaluation.json").write_text("{}")
    (folder.parent / "chain.json").write_text(json.dumps({s: {} for s in stages}))
    return folder


def test_a_chain_row_is_its_stage_of_the_chain_and_checked_against_it(tmp_path):
    """Issue 37's rows: a stage's overrides are the chain's (common, the seed, its own, the
    earlier stage as init_actor), it is finished once chain.json lists it, and its config
    is checked against those overrides."""
    records = records_by_name()
    finetune = records["chain_finetune"]
    runs = tmp_path / "runs"
    plan = finetune.stage_overrides(runs, 1)
    assert "seed=1" in plan and "algorithm=sac_critic_ln_finetune" in plan
    assert "model.obs_encoder=set" in plan and "scenario=paper_resample" in plan
    assert f"algorithm.init_actor={runs / 'chain' / 'set_seed1' / 'dagger'}" in plan
    # the planner's proposal is the export of the chain's best stage, from the row it names
    assert records["mppi_chain_student"].depends == (EXPORTS["dagger_set_chain"][0],)

    folder = _chain_stage_folder(finetune, runs, 1, ["dagger"])
    assert seed_state(finetune, 1, tmp_path / "results", runs).state != "finished"
    (folder.parent / "chain.json").write_text(json.dumps({"dagger": {}, "finetune": {}}))
    assert seed_state(finetune, 1, tmp_path / "results", runs).state == "finished"

    config = folder / "config.yaml"
    config.write_text(config.read_text().replace("obs_encoder: set", "obs_encoder: flat"))
    state = seed_state(finetune, 1, tmp_path / "results", runs)
    assert state.state == "mismatch"
    assert state.problems == ["model.obs_encoder: run 'flat', record 'set'"]


def test_a_finishing_runner_tabulates_the_checkouts_records_one_at_a_time(tmp_path, monkeypatch):
    """The checkout's own results with the built-in records are tabulated by a fresh
    process (the records as committed now, not as the runner imported them hours ago),
    under a lock; other results in this process; a failed fresh process names its command."""
    import fcntl

    lock = tmp_path / "runs" / ".tabulate.lock"
    calls: list[tuple[list[str], bool]] = []

    def fake_run(command, **kwargs):
        with open(lock) as handle:  # held by the runner: a second taker would wait
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = False
            except BlockingIOError:
                held = True
        calls.append((command, held))
        return subprocess.CompletedProcess(command, len(calls) - 1)

    monkeypatch.setattr(lb.subprocess, "run", fake_run)
    lb.tabulate(RESULTS, RECORDS, REPO, lock)
    assert calls == [([sys.executable, "-m", "marl_uav.results.leaderboard"], True)]
    with pytest.raises(RuntimeError, match="run -m marl_uav.results.leaderboard"):
        lb.tabulate(RESULTS, RECORDS, REPO, lock)  # the fake's second call exits 1

    written: list[Path] = []
    monkeypatch.setattr(lb, "write_leaderboard", lambda results, *a, **k: written.append(results))
    lb.tabulate(tmp_path / "results", RECORDS, REPO, lock)
    assert written == [tmp_path / "results"] and len(calls) == 2
