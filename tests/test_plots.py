"""Figures and summary of a sweep (synthetic run directories), and the sweep configs."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import CONF
from omegaconf import OmegaConf

from marl_uav.algorithms.methods import method_of
from marl_uav.results import plots
from marl_uav.results import runs as run_lib
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.rundir import write_run_record

N_UAV = 2
ABLATION_OF = {
    "no_window": "sac_tla_no_window",
    "no_layer_norm": "sac_tla_no_layer_norm",
    "no_attention": "sac_tla_no_attention",
    "single_bf": "sac_tla_single_bf",
    "greedy_single_bf": "greedy_single_bf",
    "static_single_bf": "static_single_bf",
}
# The paper_figs grid: every method but the planner (a privileged reference, run apart).
PAPER_FIGS = [m for m in run_lib.METHODS if m != "mppi"]


def write_run(
    root: Path,
    algorithm: str,
    seed: int,
    curve: list[tuple[int, float, float]],
    energy: float = 30.0,
    model: dict | None = None,
    beamforming: str = "coherent",
    evaluation: bool = True,
) -> Path:
    """A run directory as the trainer writes it; ``curve`` holds (frames, aoi, return)."""
    run = root / f"{len(list(root.glob('*')))}_{algorithm}_seed{seed}"
    run.mkdir(parents=True)
    encoder = {"encoder": "tla", "window": 8, "layer_norm": True, "attention": True}
    config = {
        "seed": seed,
        "algorithm": {"name": algorithm},
        "model": {
            **(encoder if algorithm == "sac_tla" else {"encoder": "mlp", "window": 1}),
            **(model or {}),
        },
        "scenario": {"name": "small", "n_uav": N_UAV, "beamforming": beamforming},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    write_run_record(run, method_of(config), algorithm, seed)  # as the trainer does at start
    (run / ".hydra").mkdir()
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))  # not a run of its own
    columns = [
        "frames",
        "agent_transitions",
        "time_avg_aoi",
        "energy_kj",
        "q_fraction",
        "coverage",
        "return_mean",
        "return_uav_0",
        "return_uav_1",
        "time_avg_aoi_std",
        "energy_kj_std",
        "energy_kj_uav_0",
        "energy_kj_uav_1",
        "wall_seconds",
    ]
    rows = []
    for frames, aoi, ret in curve:
        rows.append(
            {
                "frames": frames,
                "agent_transitions": frames * N_UAV,
                "time_avg_aoi": aoi,
                "energy_kj": energy,
                "q_fraction": 1.0 / aoi,
                "coverage": 0.5,
                "return_mean": ret,
                "return_uav_0": ret - 1.0,
                "return_uav_1": ret + 1.0,
                "time_avg_aoi_std": 0.1,
                "energy_kj_std": 0.2,
                "energy_kj_uav_0": energy / 2,
                "energy_kj_uav_1": energy / 2,
                "wall_seconds": frames / 100,
            }
        )
    with open(run / "metrics.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    if evaluation:
        last = {k: v for k, v in rows[-1].items() if k not in ("frames", "agent_transitions")}
        (run / "evaluation.json").write_text(json.dumps({**last, "episodes": 4}))
    return run


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    root = tmp_path / "sweep"
    # SAC-TLA: two seeds evaluated at different frames (a wall cap stopped seed 1 early)
    write_run(
        root,
        "sac_tla",
        0,
        [(3200, 20.0, -300.0), (6400, 14.0, -200.0), (9600, 10.0, -100.0)],
        energy=30.0,
    )
    write_run(root, "sac_tla", 1, [(3200, 22.0, -320.0), (6400, 14.0, -180.0)], energy=34.0)
    write_run(root, "sac", 0, [(3200, 24.0, -350.0), (6400, 20.0, -260.0)], energy=31.0)
    # no evaluation.json: a run killed before its end falls back on the last metrics row
    write_run(
        root, "sac", 1, [(3200, 26.0, -370.0), (6400, 22.0, -280.0)], energy=33.0, evaluation=False
    )
    for seed in (0, 1):
        write_run(root, "greedy", seed, [(0, 5.0, -70.0)], energy=33.5)
    write_run(root, "sac_tla", 0, [(3200, 21.0, -310.0), (6400, 16.0, -240.0)], model={"window": 1})
    write_run(
        root, "sac_tla", 0, [(3200, 23.0, -330.0), (6400, 18.0, -260.0)], model={"attention": False}
    )
    write_run(
        root, "sac_tla", 0, [(3200, 30.0, -400.0), (6400, 25.0, -350.0)], beamforming="single"
    )
    (root / "99_tqc_seed0").mkdir()  # a job that failed at start: config.yaml only
    (root / "99_tqc_seed0" / "config.yaml").write_text(
        yaml.safe_dump({"algorithm": {"name": "tqc"}})
    )
    return root


def test_method_names_from_configs():
    assert method_of({"algorithm": {"name": "sac"}, "model": {"window": 1}}) == "sac"
    tla = {"encoder": "tla", "window": 1, "layer_norm": False, "attention": True}
    assert (
        method_of({"algorithm": {"name": "sac_tla"}, "model": tla})
        == "sac_tla_no_window_no_layer_norm"
    )
    cfg = {"algorithm": {"name": "greedy"}, "scenario": {"beamforming": "single"}}
    assert method_of(cfg) == "greedy_single_bf"
    cfg = {"algorithm": {"name": "mappo"}, "model": {"encoder": "mlp", "obs_encoder": "set"}}
    assert method_of(cfg) == "mappo_set"
    student = {"encoder": "tla", "window": 8, "obs_encoder": "flat"}
    assert method_of({"algorithm": {"name": "dagger"}, "model": student}) == "dagger_tla"
    assert method_of({"algorithm": {"name": "sac_tla"}, "model": student}) == "sac_tla"
    planner = {"name": "mppi", "samples": 256, "horizon": 30, "iterations": 3, "proposal": None}
    assert method_of({"algorithm": planner}) == "mppi"
    cheap = {**planner, "samples": 64, "iterations": 1, "proposal": "runs/dagger/seed0"}
    assert method_of({"algorithm": cheap}) == "mppi_64x30x1_student"


def test_find_runs_skips_hydra_dirs_and_unfinished_jobs(sweep):
    notes: list[str] = []
    runs = run_lib.find_runs(sweep, notes)
    assert len(runs) == 9
    assert not any(".hydra" in str(r.path) for r in runs)
    assert any("99_tqc_seed0" in n for n in notes)
    assert len(run_lib.find_runs(runs[0].path)) == 1  # a run directory on its own


def test_summary_rows_columns_means_and_spreads(sweep, tmp_path):
    report = plots.make_figures(sweep, tmp_path / "out")
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(summary["algorithm"]) == [
        "sac_tla",
        "sac",
        "greedy",
        "sac_tla_no_window",
        "sac_tla_no_attention",
        "sac_tla_single_bf",
    ]
    for column in (
        "algorithm",
        "seeds",
        "time_avg_aoi",
        "time_avg_aoi_std",
        "energy_kj",
        "energy_kj_std",
        "q_fraction",
        "q_fraction_std",
        "coverage",
        "coverage_std",
    ):
        assert column in summary.columns, column
    row = summary.set_index("algorithm")
    # SAC-TLA: final AoI 10 and 14 -> mean 12, sample std sqrt(8); energy 30, 34
    assert row.loc["sac_tla", "seeds"] == 2
    assert row.loc["sac_tla", "time_avg_aoi"] == pytest.approx(12.0)
    assert row.loc["sac_tla", "time_avg_aoi_std"] == pytest.approx(math.sqrt(8.0))
    assert row.loc["sac_tla", "energy_kj"] == pytest.approx(32.0)
    assert row.loc["sac_tla", "energy_kj_std"] == pytest.approx(math.sqrt(8.0))
    assert row.loc["sac_tla", "q_fraction"] == pytest.approx((1 / 10 + 1 / 14) / 2)
    assert row.loc["sac_tla", "frames"] == pytest.approx((9600 + 6400) / 2)
    # SAC seed 1 has no evaluation.json: its last metrics row counts
    assert row.loc["sac", "time_avg_aoi"] == pytest.approx(21.0)
    assert row.loc["sac", "time_avg_aoi_std"] == pytest.approx(math.sqrt(2.0))
    assert row.loc["greedy", "time_avg_aoi"] == pytest.approx(5.0)
    assert row.loc["greedy", "time_avg_aoi_std"] == 0.0
    assert row.loc["sac_tla_no_window", "seeds"] == 1
    assert row.loc["sac_tla_no_window", "time_avg_aoi_std"] == 0.0
    assert row.loc["sac_tla_single_bf", "time_avg_aoi"] == pytest.approx(25.0)
    # 95 % bootstrap interval of the mean over seeds: two seeds 10 and 14 resample to
    # means 10, 12, 14 (probability 1/4, 1/2, 1/4), so the percentile interval is [10, 14]
    assert row.loc["sac_tla", "time_avg_aoi_ci_low"] == pytest.approx(10.0)
    assert row.loc["sac_tla", "time_avg_aoi_ci_high"] == pytest.approx(14.0)
    assert row.loc["greedy", "time_avg_aoi_ci_low"] == row.loc["greedy", "time_avg_aoi_ci_high"]
    assert math.isnan(row.loc["sac_tla_no_window", "energy_kj_ci_low"])  # one seed
    assert row.loc["sac_tla", "commit"] == "?"  # no git.json in these hand-made runs
    # AoI over training, the area under each seed's AoI curve over the frames it spans:
    # seed 0 (20, 14, 10 at 3200, 6400, 9600) -> (17 + 12) / 2 = 14.5, seed 1 -> 18
    assert row.loc["sac_tla", "aoi_over_training"] == pytest.approx((14.5 + 18.0) / 2)
    assert row.loc["greedy", "aoi_over_training"] == pytest.approx(5.0)  # one row: its AoI
    # missing methods are notes, not errors
    assert any("td3" in n and "tqc" in n and "ppo" in n for n in report.notes)
    assert any("no_layer_norm" in n for n in report.notes)


def test_learning_curve_mean_and_spread_over_seeds(sweep):
    groups = run_lib.group_runs(run_lib.find_runs(sweep))
    curve = run_lib.learning_curve(groups["sac_tla"], "return_mean")
    np.testing.assert_array_equal(curve.frames, [3200, 6400, 9600])
    np.testing.assert_array_equal(curve.n, [2, 2, 1])
    np.testing.assert_allclose(curve.mean, [-310.0, -190.0, -100.0])
    np.testing.assert_allclose(curve.std, [np.std([-300, -320], ddof=1), np.sqrt(200), 0.0])
    assert run_lib.learning_curve(groups["sac_tla"], "no_such_column") is None
    np.testing.assert_allclose(curve.ci_low[:2], [-320.0, -200.0])
    assert np.isnan(curve.ci_low[2])  # one seed at 9600 frames: no interval
    # against wall time: the runs' own clocks (here frames / 100 seconds)
    wall = run_lib.learning_curve(groups["sac_tla"], "return_mean", x="wall_seconds")
    np.testing.assert_array_equal(wall.x, [32.0, 64.0, 96.0])


def test_mean_ci_covers_the_mean_like_a_normal_interval():
    rng = np.random.default_rng(1)
    x = rng.normal(5.0, 2.0, size=400)
    mean, low, high = run_lib.mean_ci(x)
    half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
    assert mean == pytest.approx(x.mean())
    assert low == pytest.approx(mean - half, abs=0.06) and high == pytest.approx(
        mean + half, abs=0.06
    )
    assert all(math.isnan(v) for v in run_lib.mean_ci([3.0])[1:])


def test_summary_names_the_commits_and_finished_only_leaves_out_running_jobs(sweep, tmp_path):
    for run in sorted(sweep.glob("*_sac_tla_seed*")):
        (run / "config.yaml").write_text(
            (run / "config.yaml").read_text() + "trainer:\n  total_frames: 9600\n"
        )
        (run / "git.json").write_text(json.dumps({"commit": "a" * 40, "dirty": False}))
    summary = plots.make_figures(sweep, tmp_path / "all").summary.set_index("algorithm")
    assert summary.loc["sac_tla", "commit"] == "aaaaaaaaaa"
    report = plots.make_figures(sweep, tmp_path / "done", finished_only=True)
    done = report.summary.set_index("algorithm")
    # seed 1 stopped at 6400 of its 9600 frames, so only seed 0 (AoI 10) is left
    assert done.loc["sac_tla", "seeds"] == 1 and done.loc["sac_tla", "time_avg_aoi"] == 10.0
    assert any("not finished" in n for n in report.notes)


def test_pngs_exist_and_are_not_blank(sweep, tmp_path):
    from matplotlib.image import imread

    report = plots.make_figures(sweep, tmp_path / "out", dpi=60)
    assert set(report.files) == {
        "summary",
        "claims",
        "episode_reward",
        "aoi_curves",
        "aoi_energy",
        "ablations",
        "beamforming",
        "wall_time",
    }
    # The claims table comes from the same summary (its verdicts: tests/test_claims.py).
    assert "| SAC-TLA has the lowest AoI of the learners |" in report.files["claims"].read_text()
    for name, path in report.files.items():
        if name in ("summary", "claims"):
            continue
        assert path.stat().st_size > 5_000, name
        image = imread(path)
        assert image.shape[0] > 100 and image.shape[1] > 100
        assert image[..., :3].std() > 0.05, f"{name} is blank"


def test_only_heuristics_is_not_an_error(tmp_path):
    write_run(tmp_path / "s", "static", 0, [(0, 8.0, -90.0)])
    report = plots.make_figures(tmp_path / "s", tmp_path / "out")
    assert set(report.files) == {"summary", "claims", "aoi_energy"}
    assert any("episode_reward" in n for n in report.notes)


def test_command_line_accepts_key_value(sweep, tmp_path, capsys):
    assert plots.main([f"sweep_dir={sweep}", f"out_dir={tmp_path / 'cli'}", "dpi=50"]) == 0
    assert (tmp_path / "cli" / "summary.csv").exists()
    assert "sac_tla" in capsys.readouterr().out
    assert plots.main(["--sweep-dir", str(sweep), "--out-dir", str(tmp_path / "cli2")]) == 0
    with pytest.raises(FileNotFoundError):
        plots.make_figures(tmp_path / "nothing_here")


def test_per_agent_helpers(sweep):
    run = run_lib.pick_run(run_lib.find_runs(sweep))
    assert run.method == "sac_tla" and run.seed == 0
    assert run_lib.per_agent_columns(run.metrics, "return") == ["return_uav_0", "return_uav_1"]
    assert run_lib.per_agent_columns(run.metrics, "energy_kj") == [
        "energy_kj_uav_0",
        "energy_kj_uav_1",
    ]
    assert run_lib.per_agent_columns(run.metrics, "coverage") == []
    fig = plots.plot_training_overview(run)
    # returns: one line per agent and their mean; AoI and Q are fleet-wide: one line;
    # energy per UAV (the fleet's is their sum); coverage: no per-UAV columns, the fleet's
    assert [len(ax.lines) for ax in fig.axes] == [3, 1, 1, 2, 1]


# --- The sweep configs -----------------------------------------------------------------


def _declared(group: str) -> bool:
    """Whether conf/config.yaml's defaults list has ``group`` (then no ``+`` is needed)."""
    defaults = yaml.safe_load((CONF / "config.yaml").read_text())["defaults"]
    names = [next(iter(d)) if isinstance(d, dict) else str(d) for d in defaults]
    return any(n.removeprefix("optional ").strip() == group for n in names)


def compose_sweep(experiment: str, budget: str, *overrides: str):
    plus = {g: "" if _declared(g) else "+" for g in ("experiment", "budget")}
    args = [f"{plus['experiment']}experiment={experiment}", f"{plus['budget']}budget={budget}"]
    return compose_config([*args, *overrides], return_hydra_config=True)


def sweep_grid(cfg) -> dict[str, list[str]]:
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    return {key: [v.strip() for v in str(value).split(",")] for key, value in params.items()}


LAUNCHERS = {
    "joblib_2": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher",
    "slurm": "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher",
    "ray_cluster": "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher",
}
PLUGINS = {
    "joblib_2": "hydra_plugins.hydra_joblib_launcher",
    "slurm": "hydra_plugins.hydra_submitit_launcher",
    "ray_cluster": "hydra_plugins.hydra_ray_launcher",
}


@pytest.mark.parametrize("budget", ["quick", "standard", "full"])
@pytest.mark.parametrize("launcher", sorted(LAUNCHERS))
def test_paper_figs_composes_with_each_budget_and_launcher(budget, launcher):
    pytest.importorskip(PLUGINS[launcher], reason=f"{launcher}'s Hydra plugin is not installed")
    cfg = compose_sweep("paper_figs", budget, f"hydra/launcher={launcher}")
    grid = sweep_grid(cfg)
    assert sorted(grid["algorithm"]) == sorted(PAPER_FIGS)
    assert len(grid["seed"]) >= 3
    assert cfg.scenario.name == "paper"
    assert cfg.hydra.launcher._target_ == LAUNCHERS[launcher]
    if launcher == "joblib_2":
        assert cfg.hydra.launcher.n_jobs == 2
    resolved = OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
    if launcher == "slurm":
        assert resolved["setup"][0] == f"export OMP_NUM_THREADS={resolved['cpus_per_task']}"
    trainer = validate_config(cfg).trainer
    if budget == "quick":
        assert trainer.max_wall_seconds is not None and trainer.max_wall_seconds <= 600
        assert trainer.total_frames <= 50_000 and not trainer.progress
    elif budget == "standard":  # a frame budget, not a wall cap; held-out final episodes
        assert trainer.total_frames == 200_000 and trainer.max_wall_seconds is None
        assert trainer.num_threads == 1 and trainer.final_eval_episodes == 64
        assert trainer.final_eval_seed not in (trainer.eval_seed, 0, 1, 2)
    else:
        assert trainer.total_frames >= 500_000


def test_default_launcher_of_the_experiment_is_joblib():
    cfg = compose_sweep("paper_figs", "quick")
    assert cfg.hydra.launcher._target_ == LAUNCHERS["joblib_2"]
    assert cfg.hydra.runtime.choices["hydra/launcher"] == "joblib_2"


@pytest.mark.parametrize("algorithm", PAPER_FIGS)
def test_every_grid_point_validates(algorithm):
    cfg = compose_sweep("paper_figs", "quick", f"algorithm={algorithm}", "seed=2")
    settings = validate_config(cfg)
    assert settings.algorithm.name == algorithm and settings.seed == 2


def test_ablations_grid_gives_the_plot_rows():
    cfg = compose_sweep("ablations", "quick")
    grid = sweep_grid(cfg)
    assert sorted(grid["+experiment/ablation"]) == sorted(ABLATION_OF)
    assert len(grid["seed"]) >= 3
    for variant, method in ABLATION_OF.items():
        cfg = compose_sweep("ablations", "quick", f"+experiment/ablation={variant}")
        validate_config(cfg)
        config = OmegaConf.to_container(cfg, resolve=False)
        config.pop("hydra")
        assert method_of(config) == method
