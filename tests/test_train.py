"""The SAC-TLA trainer through its Hydra entry point: outputs, resume, configs, replay windows."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import CONF, REPO
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from marl_uav.algorithms.replay import WindowReplayBuffer, assemble_windows
from marl_uav.envs.keys import (
    OBSERVATION,
    REWARD,
    ROOT_DONE,
    STEP_COUNT,
    STEPS_TO_NEXT,
    WINDOW,
    WINDOW_MASK,
)
from marl_uav.envs.window import window_mask
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import (
    build_algorithm,
    finished_episode_returns,
    make_train_env,
    train,
)

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]
COLUMNS = [
    "frames",
    "time_avg_aoi",
    "energy_kj",
    "q_fraction",
    "coverage",
    "return_mean",
    "return_uav_0",
    "return_uav_1",
    "loss_qvalue",
    "loss_actor",
    "loss_alpha",
    "alpha",
]


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def run_train(args: list[str], **kwargs) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "marl_uav.train", *args]
    return subprocess.Popen(
        cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **kwargs
    )


def collect_into_buffer(env, algo, frames: int) -> None:
    """Collect ``frames`` env frames with the algorithm's policy into its replay buffer."""
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=frames,
        total_frames=frames,
        auto_register_policy_transforms=False,
    )
    for batch in collector:
        algo.buffer.extend(batch)
    collector.shutdown()


def test_hydra_entry_point_trains_sac_tla(tmp_path):
    proc = run_train([*TINY, f"hydra.run.dir={tmp_path}"])
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out.decode()[-3000:]
    rows = read_rows(tmp_path / "metrics.csv")
    assert len(rows) == 2
    assert set(COLUMNS) <= set(rows[0])
    assert [int(float(r["frames"])) for r in rows] == [400, 800]
    for col in COLUMNS:
        assert math.isfinite(float(rows[-1][col])), col
    assert (tmp_path / "checkpoints" / "last.pt").exists()
    assert (tmp_path / "config.yaml").exists()
    evaluation = json.loads((tmp_path / "evaluation.json").read_text())
    assert math.isfinite(evaluation["time_avg_aoi"]) and evaluation["episodes"] == 2
    assert (tmp_path / "logs").is_dir()  # the TorchRL csv logger


@pytest.mark.slow  # minutes: a training run, killed and resumed in subprocesses
def test_sigkill_then_resume_continues_frames_without_duplicate_rows(tmp_path):
    args = [
        *TINY,
        "trainer.total_frames=2400",
        "trainer.eval_every_frames=400",
        # a checkpoint every other row: the row after one stands for a whole interval
        "trainer.checkpoint_every_frames=800",
        f"hydra.run.dir={tmp_path}",
    ]
    proc = run_train(args)
    ckpt = tmp_path / "checkpoints" / "last.pt"
    metrics = tmp_path / "metrics.csv"

    def past_the_checkpoint() -> bool:
        """A row written after the last checkpoint: the one a resume must drop."""
        if not ckpt.exists() or not metrics.exists():
            return False
        rows = [int(float(r["frames"])) for r in read_rows(metrics)]
        return bool(rows) and rows[-1] > torch.load(ckpt, weights_only=True)["frames"]

    deadline = time.time() + 300
    while not past_the_checkpoint() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)  # polling the files' state, not waiting for a time
    assert past_the_checkpoint(), "no row past a checkpoint before the deadline"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    saved = torch.load(ckpt, weights_only=True)
    assert 0 < saved["frames"] < 2400
    resumed = run_train(["resume=true", "trainer.total_frames=2400", f"hydra.run.dir={tmp_path}"])
    out, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, out.decode()[-3000:]
    frames = [int(float(r["frames"])) for r in read_rows(tmp_path / "metrics.csv")]
    assert frames == sorted(set(frames)), frames  # increasing, no duplicated rows
    assert frames[-1] >= 2400 and frames[0] == 400
    final = torch.load(ckpt, weights_only=True)
    assert final["frames"] >= 2400
    assert final["algorithm"]["updates"] > saved["algorithm"]["updates"]


def test_resume_without_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="hydra.run.dir"):
        train(compose_config([*TINY, "resume=true"]), tmp_path)


def test_every_yaml_composes_into_its_schema():
    groups = {
        p.name: sorted(x.stem for x in p.glob("*.yaml")) for p in CONF.iterdir() if p.is_dir()
    }
    assert {"scenario", "algorithm", "model", "trainer", "logger", "env"} <= set(groups)
    checked = 0
    for group, options in groups.items():
        if group in ("experiment", "budget", "launcher", "hydra"):
            continue
        for option in options:
            cfg = compose_config([f"{group}={option}"])
            settings = validate_config(cfg)
            if group == "algorithm":
                assert settings.algorithm.name == option
            checked += 1
    assert checked >= 15


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("scenario.n_uav=0", "n_uav"),
        ("scenario.comm_radius=-5", "comm_radius"),
        ("model.window=0", "window"),
        ("env.backend=vmas", "backend"),
        ("env.num_envs=0", "num_envs"),
        ("trainer.total_frames=-1", "total_frames"),
        ("model.encoder=transformer", "encoder"),
        ("device=tpu", "device"),
    ],
)
def test_bad_values_fail_before_training_naming_the_key(override, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        train(compose_config([*TINY, override]), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


def test_typos_and_unknown_algorithm_fail_at_composition():
    from hydra.errors import ConfigCompositionException, HydraException

    with pytest.raises((ConfigCompositionException, HydraException), match="trainer.total_frame"):
        compose_config(["trainer.total_frame=10"])
    with pytest.raises((ConfigCompositionException, HydraException), match="nope"):
        compose_config(["algorithm=nope"])
    with pytest.raises(Exception, match="total_frames"):
        compose_config(["trainer.total_frames=many"])
    with pytest.raises(ValueError, match="allowed"):
        validate_config({"algorithm": {"name": "nope"}})


def test_replay_windows_equal_the_collectors_catframes_windows():
    settings = validate_config(
        compose_config([*TINY, "scenario.episode_length=12", "model.window=4"])
    )
    env = make_train_env(settings)
    env.set_seed(0)
    algo = build_algorithm(settings, env)
    keys = algo.stored_keys() + [WINDOW, ("next", *WINDOW), WINDOW_MASK, ("next", WINDOW_MASK)]
    buffer = WindowReplayBuffer(10_000, num_envs=4, window=4, batch_size=512, keys=keys)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=4 * 10,
        total_frames=4 * 60,
        auto_register_policy_transforms=False,
    )
    for batch in collector:
        buffer.extend(batch)
    collector.shutdown()
    sample = buffer.sample()
    # Rebuilt windows vs the ones CatFrames wrote during collection (stored here for the test).
    frames = buffer.buffer.sample()  # raw frames with the stored windows
    stored = frames[:, -1]
    rebuilt = assemble_windows(frames.exclude("index"), 4)
    assert torch.equal(rebuilt.get(WINDOW), stored.get(WINDOW))
    assert torch.equal(rebuilt.get(("next", *WINDOW)), stored.get(("next", *WINDOW)))
    # Nothing overwritten yet: the frames found are the ones the step count tells.
    assert torch.equal(rebuilt.get(WINDOW_MASK), stored.get(WINDOW_MASK))
    assert torch.equal(rebuilt.get(("next", WINDOW_MASK)), stored.get(("next", WINDOW_MASK)))
    # Episode starts really are in the sample (windows with zero padding).
    assert (sample.get("step_count") < 3).any()
    assert sample.get(WINDOW).shape == (512, 2, 4 * settings.scenario.obs_dim)


@pytest.mark.parametrize("n_steps", [1, 3])
def test_windows_at_the_ring_overwrite_point_mask_the_lost_frames(n_steps):
    """Where the ring has overwritten a window's older frames, the rebuilt window holds
    zeros there: the mask the encoder reads must not count them as observations, although
    the step count says the episode had reached them."""
    window, envs = 4, 4
    settings = validate_config(
        compose_config([*TINY, "scenario.episode_length=50", f"model.window={window}"])
    )
    env = make_train_env(settings, num_envs=envs)
    env.set_seed(0)
    algo = build_algorithm(settings, env)
    assert WINDOW_MASK in algo.nets.encoder.in_keys  # what the encoder's mask comes from
    buffer = WindowReplayBuffer(
        envs * 10,
        num_envs=envs,
        window=window,
        batch_size=8,
        keys=algo.stored_keys(),
        n_steps=n_steps,
        gamma=0.9,
    )
    collect = Collector(
        env,
        algo.policy,
        frames_per_batch=envs * 5,
        total_frames=envs * 25,
        auto_register_policy_transforms=False,
    )
    for batch in collect:  # 25 steps into a ring of 10: it wraps, mid-episode
        buffer.extend(batch)
    collect.shutdown()
    storage = buffer.buffer.storage
    filled = len(storage)
    # Every stored transition with its window, as the sampler indexes them.
    offset = torch.arange(1 - window, n_steps) * envs
    index = (torch.arange(filled).unsqueeze(-1) + offset) % filled
    out = assemble_windows(storage[index], window, n_steps, 0.9)
    frames = out.get(WINDOW).unflatten(-1, (window, -1))  # (N, agents, window, obs_dim)
    holds_frame = frames.abs().sum(-1).gt(0).all(-2)  # (N, window)
    mask = out.get(WINDOW_MASK)
    assert torch.equal(mask, holds_frame)
    next_frames = out.get(("next", *WINDOW)).unflatten(-1, (window, -1))
    assert torch.equal(out.get(("next", WINDOW_MASK)), next_frames.abs().sum(-1).gt(0).all(-2))
    # The overwrite point is in there: frames lost although the episode had reached them.
    by_steps = window_mask(out.get(STEP_COUNT), window)
    lost = by_steps & ~mask
    assert lost.any()
    assert (mask[:, -1]).all() and torch.equal(mask, mask.cummax(-1).values)  # left padding


@pytest.mark.parametrize("window", [1, 3])
def test_n_step_transitions_match_the_collected_trajectories(window):
    n, gamma, envs, steps = 4, 0.9, 3, 30
    settings = validate_config(
        compose_config([*TINY, "scenario.episode_length=7", f"model.window={window}"])
    )
    env = make_train_env(settings, num_envs=envs)
    env.set_seed(1)
    algo = build_algorithm(settings, env)
    keys = [*algo.stored_keys(), ("next", *WINDOW)]
    buffer = WindowReplayBuffer(
        10_000, num_envs=envs, window=window, batch_size=256, keys=keys, n_steps=n, gamma=gamma
    )
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=envs * 10,
        total_frames=envs * steps,
        auto_register_policy_transforms=False,
    )
    history = []
    for batch in collector:
        buffer.extend(batch)
        history.append(batch)
    collector.shutdown()
    history = torch.cat(history, dim=1)  # (envs, steps), episodes of 7 across batches
    index, _ = buffer.buffer.sampler.sample(buffer.buffer.storage, 256)
    out = assemble_windows(buffer.buffer.storage[index], window, n, gamma)
    rewards = history.get(("next", "uav", "reward"))
    traj = history.get(("collector", "traj_ids"))
    for b, flat in enumerate(index[:, window - 1].tolist()):
        e, t = flat % envs, flat // envs
        m = 1
        while m < n and t + m < steps and traj[e, t + m] == traj[e, t]:
            m += 1
        expected = sum(gamma**k * rewards[e, t + k] for k in range(m))
        torch.testing.assert_close(out.get(("next", "uav", "reward"))[b], expected)
        assert (out.get(STEPS_TO_NEXT)[b] == m).all()
        last = history[e, t + m - 1]
        # The next window is the one CatFrames wrote after the m-th step.
        assert torch.equal(out.get(("next", *WINDOW))[b], last.get(("next", *WINDOW)))
        assert torch.equal(out.get(("next", "step_count"))[b], last.get(("next", "step_count")))
        assert torch.equal(out.get(WINDOW)[b], history[e, t].get(WINDOW))
    # Every case occurs: full n-step returns and ones cut by the episode's end.
    assert out.get(STEPS_TO_NEXT).eq(n).any() and out.get(STEPS_TO_NEXT).lt(n).any()


def test_n_step_sac_trains_through_the_loss(tmp_path):
    result = train(compose_config([*TINY, "algorithm=sac", "algorithm.n_steps=3"]), tmp_path)
    rows = read_rows(tmp_path / "metrics.csv")
    assert all(math.isfinite(float(r["loss_qvalue"])) for r in rows[1:])
    assert math.isfinite(result["time_avg_aoi"])
    with pytest.raises(ValueError, match="n_steps"):
        validate_config(compose_config([*TINY, "algorithm.n_steps=0"]))


@pytest.mark.parametrize("algorithm", ["sac", "tqc"])
def test_n_step_targets_bootstrap_with_gamma_to_the_m(algorithm):
    gamma = 0.5
    overrides = [f"algorithm={algorithm}", "algorithm.n_steps=3", f"algorithm.gamma={gamma}"]
    settings = validate_config(compose_config([*TINY, *overrides]))
    env = make_train_env(settings)
    algo = build_algorithm(settings, env)
    collect_into_buffer(env, algo, frames=80)
    sample = algo._loss_view(algo.buffer.sample())
    target = algo.loss.compute_target if algorithm == "tqc" else algo.loss._compute_target_v2
    m = sample.get(STEPS_TO_NEXT)
    one_step = sample.clone()
    one_step.set(STEPS_TO_NEXT, torch.ones_like(m))
    torch.manual_seed(0)  # the same next actions in both targets
    with_m = target(sample.clone())
    torch.manual_seed(0)
    with_1 = target(one_step)
    if with_m.ndim == 2:  # SAC: (batch, agents); TQC: (batch, agents, atoms)
        with_m, with_1 = with_m.unsqueeze(-1), with_1.unsqueeze(-1)
    reward = sample.get(("next", "uav", "reward")).reshape(*with_m.shape[:2], 1)
    m = m.reshape(*with_m.shape[:2], 1)
    # r + gamma^m V' against r + gamma V': the same V'.
    torch.testing.assert_close((with_m - reward) / gamma**m, (with_1 - reward) / gamma)
    assert m.gt(1).any()


def test_buffer_stores_single_frames_and_fits_the_memory_target():
    settings = validate_config(compose_config(["scenario=paper", "device=cpu", "env.num_envs=4"]))
    env = make_train_env(settings)
    algo = build_algorithm(settings, env)
    assert WINDOW not in algo.stored_keys() and OBSERVATION in algo.stored_keys()
    collect_into_buffer(env, algo, frames=40)
    per_agent_transition = algo.buffer.bytes_per_frame() / settings.scenario.n_uav
    assert per_agent_transition * 1_000_000 < 4 * 2**30
    # Single frames: about two observations (this one and the next) per agent transition.
    assert per_agent_transition < 2.2 * settings.scenario.obs_dim * 4


def test_learned_policy_adapter_matches_the_collection_policy():
    settings = validate_config(compose_config([*TINY, "model.window=3"]))
    env = make_train_env(settings, num_envs=2)
    env.set_seed(3)
    algo = build_algorithm(settings, env)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(10, algo.policy)
    adapter = algo.evaluation_policy(deterministic=True)
    adapter.reset()
    for t in range(10):
        action = adapter(rollout[:, t].get(OBSERVATION))
        torch.testing.assert_close(action, rollout[:, t].get(("uav", "action")))


def test_training_returns_are_rewardsums_of_the_episodes_that_end():
    settings = validate_config(compose_config([*TINY, "scenario.episode_length=7"]))
    env = make_train_env(settings, num_envs=3)
    env.set_seed(2)
    collector = Collector(
        env,
        None,
        frames_per_batch=3 * 10,
        total_frames=3 * 30,
        auto_register_policy_transforms=False,
    )
    running, returns, expected = torch.zeros(3, dtype=torch.float64), [], []
    for batch in collector:  # episodes of 7 steps across batches of 10
        returns += finished_episode_returns(batch)
        rewards = batch.get(("next", *REWARD)).double().mean((-2, -1))  # (envs, T)
        done = batch.get(("next", ROOT_DONE)).squeeze(-1)
        for t in range(rewards.shape[1]):  # time-major: the order episodes end in
            running += rewards[:, t]
            expected += running[done[:, t]].tolist()
            running[done[:, t]] = 0.0
    collector.shutdown()
    assert len(returns) == 3 * (30 // 7)
    torch.testing.assert_close(torch.tensor(returns), torch.tensor(expected), rtol=1e-6, atol=0)


def test_cadence_is_due_at_its_points_and_on_the_last_batch():
    from marl_uav.training.trainer import Cadence

    cadence = Cadence(every=400, next_at=400)
    due = [f for f in range(200, 2001, 200) if cadence.due(f)]
    assert due == [400, 800, 1200, 1600, 2000] and cadence.next_at == 2400
    jumpy = Cadence(every=400, next_at=400)
    assert jumpy.due(1000) and jumpy.next_at == 1200  # 400 and 800 were jumped over: once
    assert not jumpy.due(1100) and jumpy.due(1100, last=True) and jumpy.next_at == 1600


def test_heuristic_run_writes_the_same_outputs_and_a_gif(tmp_path):
    result = train(
        compose_config(
            [*TINY, "algorithm=greedy", "trainer.gif=true", "scenario.episode_length=5"]
        ),
        tmp_path,
    )
    assert math.isfinite(result["time_avg_aoi"])
    assert json.loads((tmp_path / "evaluation.json").read_text()) == result
    assert [r["frames"] for r in read_rows(tmp_path / "metrics.csv")] == ["0.0"]
    assert (tmp_path / "episode.gif").stat().st_size > 0


def test_a_fresh_run_refuses_an_occupied_run_directory(tmp_path):
    train(compose_config([*TINY, "algorithm=static"]), tmp_path)
    with pytest.raises(FileExistsError, match="resume=true"):
        train(compose_config([*TINY, "algorithm=static"]), tmp_path)


def sampled(*overrides: str):
    """Settings, algorithm and one replay sample after 40 collected frames."""
    settings = validate_config(compose_config([*TINY, *overrides]))
    env = make_train_env(settings)
    algo = build_algorithm(settings, env)
    collect_into_buffer(env, algo, frames=40)
    return settings, algo, algo.buffer.sample()


def test_reward_scale_scales_the_loss_rewards_only():
    _, algo, sample = sampled("algorithm.reward_scale=0.5")
    raw = sample.get(("next", "uav", "reward")).clone()
    scaled = algo._scaled(sample).get(("next", "uav", "reward"))
    torch.testing.assert_close(scaled, 0.5 * raw)
    with pytest.raises(ValueError, match="reward_scale"):
        validate_config(compose_config([*TINY, "algorithm.reward_scale=-1"]))


def test_team_reward_gives_every_uav_the_mean_of_the_scaled_rewards():
    settings, algo, sample = sampled("algorithm.team_reward=true", "algorithm.reward_scale=0.5")
    raw = sample.get(("next", "uav", "reward")).clone()
    assert raw.shape[-2:] == (settings.scenario.n_uav, 1)
    assert not torch.allclose(raw, raw[..., :1, :].expand_as(raw))  # the UAVs' rewards differ
    team = algo._scaled(sample).get(("next", "uav", "reward"))
    expected = 0.5 * raw.mean(dim=-2, keepdim=True).expand_as(raw)
    torch.testing.assert_close(team, expected)


@pytest.mark.slow  # minutes: the bench script trains, then scores 3 heuristics
def test_learning_check_script_trains_then_compares_with_the_heuristics(tmp_path):
    from marl_uav.experiments.research.learning_check import PER_EPISODE, aoi_gap, check, verdict
    from marl_uav.policies import HEURISTICS

    overrides = ["trainer=tiny", "device=cpu", "env.num_envs=4", "trainer.num_threads=1"]
    results = check(overrides, 0.1, tmp_path, episodes=3, eval_seed=7, scenario="small")
    assert list(results) == ["sac_tla", *HEURISTICS]
    assert results["sac_tla"]["frames"] > 0 and results["static"]["episodes"] == 3
    assert all(math.isfinite(m["time_avg_aoi"]) for m in results.values())
    beats = verdict(results, "sac_tla")
    mine = results["sac_tla"]
    expected = mine["time_avg_aoi"] < results["greedy"]["time_avg_aoi"] and (
        mine["energy_kj"] <= results["greedy"]["energy_kj"]
    )
    assert beats["greedy"] == expected
    assert set(beats) == {"static", "greedy"}  # random is listed for scale only
    gap, se = aoi_gap(results, "sac_tla", "greedy")
    assert gap == results["greedy"]["time_avg_aoi"] - mine["time_avg_aoi"]
    # The paired error: of the per-episode differences on the same 3 episodes.
    per_episode = {
        m: torch.tensor(results[m][PER_EPISODE], dtype=torch.float64) for m in ("sac_tla", "greedy")
    }
    assert all(len(v) == 3 for v in per_episode.values())
    assert float(per_episode["greedy"].mean()) == pytest.approx(results["greedy"]["time_avg_aoi"])
    diff = per_episode["greedy"] - per_episode["sac_tla"]
    assert se == pytest.approx(float(diff.std()) / 3**0.5, rel=1e-12)


def test_learning_check_aoi_gap_is_paired_over_the_same_episodes():
    from marl_uav.experiments.research.learning_check import PER_EPISODE, aoi_gap

    # Hard episodes are hard for both methods: the other is 1 slot worse in every episode.
    learner = [4.0, 9.0, 5.0, 12.0]
    results = {
        "learner": {"time_avg_aoi": 7.5, PER_EPISODE: learner},
        "other": {"time_avg_aoi": 8.5, PER_EPISODE: [a + 1.0 for a in learner]},
    }
    gap, se = aoi_gap(results, "learner", "other")
    assert gap == 1.0 and se == 0.0  # unpaired, sqrt((s^2 + s^2) / 4) would be ~2.5
    results["other"][PER_EPISODE] = [5.0, 10.0, 6.0, 11.0]  # one episode better
    gap, se = aoi_gap(results, "learner", "other")
    assert se == pytest.approx(float(torch.tensor([1.0, 1.0, 1.0, -1.0]).std()) / 2)


def test_learning_check_plot_draws_the_committed_runs(tmp_path):
    from marl_uav.results.plots import plot_checks

    runs = sorted((REPO / "docs" / "results" / "learning_check").glob("seed*"))
    assert runs, "the committed learning-check runs are missing"
    out = plot_checks(runs, tmp_path / "curves.png")
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"


def test_sampled_batches_are_contiguous():
    # Strided samples make the vmapped critics copy their inputs in every layer (3.5x slower).
    _, _, sample = sampled("algorithm=sac")
    strided = [k for k, v in sample.items(True, True) if not v.is_contiguous()]
    assert not strided, strided


def test_resume_takes_only_the_budget_keys_given_on_the_command_line(tmp_path):
    # A 400-frame run resumed with a config composed at tiny's 800 frames: without the key on
    # the command line the saved 400 stands (finished: nothing is touched), with it the run
    # continues to 800.
    train(compose_config([*TINY, "trainer.total_frames=400"]), tmp_path)
    files = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    again = train(compose_config([*TINY, "resume=true"]), tmp_path, overrides=["resume=true"])
    assert again == json.loads((tmp_path / "evaluation.json").read_text())
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()} == files
    train(
        compose_config([*TINY, "resume=true", "trainer.total_frames=800"]),
        tmp_path,
        overrides=["resume=true", "trainer.total_frames=800"],
    )
    assert torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["frames"] == 800
    assert [int(float(r["frames"])) for r in read_rows(tmp_path / "metrics.csv")] == [400, 800]
    git = json.loads((tmp_path / "git.json").read_text())
    assert [r["frames"] for r in git["resumes"]] == [400]


def test_a_resumed_off_policy_run_refills_its_buffer_before_updating(tmp_path, monkeypatch):
    from marl_uav.algorithms.off_policy import OffPolicyAlgorithm

    train(compose_config([*TINY, "trainer.total_frames=400"]), tmp_path)
    seen: list[int] = []
    original = OffPolicyAlgorithm.update

    def spy(self, batch):
        seen.append(len(self.buffer))  # before this batch is stored
        return original(self, batch)

    monkeypatch.setattr(OffPolicyAlgorithm, "update", spy)
    cfg = compose_config([*TINY, "resume=true", "trainer.total_frames=800"])
    train(cfg, tmp_path, overrides=["trainer.total_frames=800"])
    settings = validate_config(cfg)
    # tiny: 200 random warm-up frames, refilled with the policy before the first update
    assert seen and seen[0] >= settings.trainer.init_random_frames
    assert torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["frames"] == 800


def test_a_resumed_run_ends_where_a_fresh_one_does_when_the_refill_is_a_part_batch(tmp_path):
    # batches of 160 frames, a refill of 200 (the warm-up): 1.25 batches; 1,000 frames are
    # 6.25 batches, so a fresh run ends at 7 batches, and so must one resumed at 480.
    tiny = [*TINY, "trainer.frames_per_batch=160", "trainer.checkpoint_every_frames=160"]
    train(compose_config([*tiny, "trainer.total_frames=480"]), tmp_path)
    assert torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["frames"] == 480
    again = [*tiny, "resume=true", "trainer.total_frames=1000"]
    train(compose_config(again), tmp_path, overrides=again[len(TINY) :])
    assert int(float(read_rows(tmp_path / "metrics.csv")[-1]["frames"])) == 7 * 160


def test_resume_in_a_sweep_starts_a_job_that_never_ran(tmp_path):
    result = train(compose_config([*TINY, "resume=true"]), tmp_path, start_if_missing=True)
    assert math.isfinite(result["time_avg_aoi"])
    # killed after its first metrics row, before its first checkpoint: started again
    other = tmp_path / "killed_early"
    other.mkdir()
    (other / "metrics.csv").write_text("frames,time_avg_aoi\n400.0,9.0\n")
    train(compose_config([*TINY, "resume=true"]), other, start_if_missing=True)
    assert [int(float(r["frames"])) for r in read_rows(other / "metrics.csv")] == [400, 800]
    assert (other / "metrics.csv.before_restart").exists()


def test_the_final_evaluation_is_on_held_out_episodes(tmp_path):
    cfg = compose_config([*TINY, "algorithm=static", "trainer.final_eval_episodes=3"])
    result = train(cfg, tmp_path)
    assert result["episodes"] == 3 and result["seed"] == 999
    periodic = read_rows(tmp_path / "metrics.csv")[-1]
    assert float(periodic["time_avg_aoi"]) != result["time_avg_aoi"]  # other starts
    with pytest.raises(ValueError, match="final_eval_seed"):
        validate_config(compose_config([*TINY, "trainer.final_eval_seed=12345"]))


def test_a_run_records_its_git_commit(tmp_path):
    train(compose_config([*TINY, "algorithm=static"]), tmp_path)
    git = json.loads((tmp_path / "git.json").read_text())
    assert len(git["commit"]) == 40 and isinstance(git["dirty"], bool)
    assert git["resumes"] == []


def test_compile_auto_is_on_for_long_off_policy_runs_only():
    from marl_uav.training.config import resolve_compile

    assert not resolve_compile(validate_config(compose_config(TINY)))
    assert resolve_compile(validate_config(compose_config(["budget=standard"])))
    assert not resolve_compile(
        validate_config(compose_config(["budget=standard", "algorithm=ppo"]))
    )
    assert not resolve_compile(validate_config(compose_config(["algorithm.compile=false"])))
    with pytest.raises(ValueError, match="algorithm.compile"):
        validate_config(compose_config(["algorithm=ppo", "algorithm.compile=true"]))
