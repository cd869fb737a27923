"""MAPPO and IPPO: GAE on the group keys, the centralised value, value normalisation, the
large-batch config groups, a killed run's resume, and the throughput bench at a tiny size."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from conftest import REPO
from tensordict import TensorDict

from marl_uav.algorithms.mappo import IPPO, MAPPO
from marl_uav.envs.keys import (
    ADVANTAGE,
    DONE,
    NORMALISED_VALUE,
    OBSERVATION,
    REWARD,
    ROOT_DONE,
    ROOT_TERMINATED,
    ROOT_TRUNCATED,
    STATE,
    STATE_VALUE,
    TERMINATED,
    TRUNCATED,
    VALUE_TARGET,
)
from marl_uav.models import CentralisedValueNet
from marl_uav.models.set_value import CentralisedSetValueNet
from marl_uav.models.value_norm import ValueNorm
from marl_uav.training.config import compose_config, rollout_envs, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env, train

SMALL = ["scenario=small", "device=cpu"]


def build(overrides: list[str]):
    settings = validate_config(compose_config([*SMALL, *overrides]))
    return build_algorithm(settings, make_train_env(settings, num_envs=1)), settings


def constant_values(algo: MAPPO, values: torch.Tensor) -> None:
    """Sets MAPPO's flat centralised value to ``values[j]`` for UAV ``j`` in every state."""
    last = algo.nets.value[0].module.head[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(values)


def hand_gae(rewards, values, next_values, terminated, done, gamma, lmbda):
    """GAE by its definition, backwards over one env's steps (one agent)."""
    advantages = [0.0] * len(rewards)
    running = 0.0
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * next_values[t] * (1 - terminated[t]) - values[t]
        running = delta + gamma * lmbda * (1 - done[t]) * running
        advantages[t] = running
    return advantages


def test_gae_on_the_group_keys_matches_a_hand_computed_case_with_a_truncation():
    algo, settings = build(["algorithm=mappo"])
    n_uav, state_dim = settings.scenario.n_uav, settings.scenario.state_dim
    per_agent_value = torch.tensor([0.5, -1.5])
    constant_values(algo, per_agent_value)
    rewards = torch.tensor([[1.0, 2.0], [-1.0, 0.5], [3.0, -2.0], [0.25, 1.0]])  # (T, U)
    # t=1 is a truncation (done, not terminated: it bootstraps); t=3 ends the batch
    # terminated (no bootstrap); t=0 and t=2 go on.
    done = torch.tensor([0, 1, 0, 1], dtype=torch.bool)
    terminated = torch.tensor([0, 0, 0, 1], dtype=torch.bool)
    t = len(done)

    def flags(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(1, t, 1)

    def group(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(1, t, 1, 1).expand(1, t, n_uav, 1)

    no = torch.zeros(t, dtype=torch.bool)
    td = TensorDict(
        {
            STATE: torch.rand(1, t, state_dim),
            # as a collected batch has them: the flags of the step's own observation
            DONE: group(no),
            TERMINATED: group(no),
            TRUNCATED: group(no),
            ROOT_DONE: flags(no),
            ROOT_TERMINATED: flags(no),
            ROOT_TRUNCATED: flags(no),
            "next": {
                STATE: torch.rand(1, t, state_dim),
                REWARD: rewards.reshape(1, t, n_uav, 1),
                DONE: group(done),
                TERMINATED: group(terminated),
                TRUNCATED: group(done & ~terminated),
                ROOT_DONE: flags(done),
                ROOT_TERMINATED: flags(terminated),
                ROOT_TRUNCATED: flags(done & ~terminated),
            },
        },
        batch_size=(1, t),
    )
    with torch.no_grad():
        algo.gae(td)
    gamma, lmbda = settings.algorithm.gamma, settings.algorithm.gae_lambda
    for j in range(n_uav):
        v = float(per_agent_value[j])
        expected = hand_gae(
            rewards[:, j].tolist(),
            [v] * t,
            [v] * t,
            terminated.float().tolist(),
            done.float().tolist(),
            gamma,
            lmbda,
        )
        got = td.get(ADVANTAGE)[0, :, j, 0]
        torch.testing.assert_close(got, torch.tensor(expected), rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(td.get(VALUE_TARGET)[0, :, j, 0], got + v, rtol=1e-5, atol=1e-6)
    # The truncated step bootstraps from the next state's value; the terminated one does not.
    advantage = td.get(ADVANTAGE)[0, :, 0, 0]
    assert math.isclose(float(advantage[1]), -1.0 + gamma * 0.5 - 0.5, rel_tol=1e-5)
    assert math.isclose(float(advantage[3]), 0.25 - 0.5, rel_tol=1e-5)


@pytest.mark.parametrize("obs_encoder", ["flat", "set"])
def test_the_centralised_value_reads_the_global_state_once(obs_encoder):
    algo, settings = build(["algorithm=mappo", f"model.obs_encoder={obs_encoder}"])
    n_uav = settings.scenario.n_uav
    net_class = CentralisedSetValueNet if obs_encoder == "set" else CentralisedValueNet
    (net,) = [m for m in algo.nets.value.modules() if isinstance(m, net_class)]
    seen: list[tuple[int, ...]] = []
    handle = net.register_forward_hook(lambda _m, args, _out: seen.append(tuple(args[0].shape)))
    assert algo.nets.value.in_keys == [STATE]
    env = make_train_env(settings, num_envs=6)
    td = env.reset()
    out = algo.nets.value(td)
    handle.remove()
    # One input per env (no agent dim, no per-agent copies); one value per UAV out.
    assert seen[0] == (6, settings.scenario.state_dim)
    assert out.get(STATE_VALUE).shape == (6, n_uav, 1)
    assert out.get(NORMALISED_VALUE).shape == (6, n_uav, 1)


def test_ippo_values_each_uav_on_its_own_observation():
    algo, _ = build(["algorithm=ippo"])
    assert isinstance(algo, IPPO)
    assert algo.nets.value.in_keys == [OBSERVATION]
    assert STATE not in algo.nets.value.in_keys


@pytest.mark.parametrize(
    ("name", "critic", "message"),
    [("mappo", "false", "centralised_critic=true"), ("ippo", "true", "centralised_critic=false")],
)
def test_the_wrong_critic_is_refused_naming_the_key(name, critic, message):
    with pytest.raises(ValueError, match=message):
        build([f"algorithm={name}", f"model.centralised_critic={critic}"])


def test_value_norm_tracks_debiased_moments_and_inverts():
    norm = ValueNorm(decay=0.9)
    x = torch.tensor([1.0, 2.0, 3.0, 10.0])
    torch.testing.assert_close(norm(x), x)  # identity before any update
    norm.update(x)
    mean, std = norm.moments()
    # One update: the debiased moments are the batch's own.
    torch.testing.assert_close(mean, x.mean())
    torch.testing.assert_close(std, x.std(unbiased=False))
    y = torch.tensor([-4.0, 0.0])
    norm.update(y)
    weights = torch.tensor([0.1 * 0.9, 0.1]) / (0.1 * 0.9 + 0.1)
    expected_mean = weights[0] * x.mean() + weights[1] * y.mean()
    torch.testing.assert_close(norm.moments()[0], expected_mean)
    torch.testing.assert_close(norm(norm.normalize(y)), y)
    copy = ValueNorm(decay=0.9)
    copy.load_state_dict(norm.state_dict())
    torch.testing.assert_close(copy.moments()[1], norm.moments()[1])


def test_set_value_is_invariant_to_sn_order_and_equivariant_to_uav_order():
    torch.manual_seed(0)
    n_uav, n_sn = 3, 7
    net = CentralisedSetValueNet(n_uav, comm_radius=0.2, embed_dim=8, hidden_sizes=(16,))
    uav, sn, aoi = torch.rand(5, n_uav, 2), torch.rand(5, n_sn, 2), torch.rand(5, n_sn)

    def state(u, s, a):
        return torch.cat([u.flatten(-2), s.flatten(-2), a], dim=-1)

    out = net(state(uav, sn, aoi))
    assert out.shape == (5, n_uav, 1)
    sn_perm, uav_perm = torch.randperm(n_sn), torch.tensor([2, 0, 1])
    torch.testing.assert_close(net(state(uav, sn[:, sn_perm], aoi[:, sn_perm])), out)
    torch.testing.assert_close(net(state(uav[:, uav_perm], sn, aoi)), out[:, uav_perm])
    assert net(state(uav, torch.rand(5, 20, 2), torch.rand(5, 20))).shape == (5, n_uav, 1)
    with pytest.raises(ValueError, match="n_uav=3"):
        net(torch.rand(5, 2 * n_uav + 4))


def test_batched_env_sizes_rollouts_that_divide_the_batch():
    assert rollout_envs(32768) == 1024
    assert rollout_envs(200) == 5
    assert rollout_envs(1600) == 50
    assert rollout_envs(20) == 1
    settings = validate_config(compose_config(["algorithm=mappo"]))
    assert (settings.env.num_envs, settings.trainer.frames_per_batch) == (1024, 32768)
    assert settings.algorithm.value_norm and settings.algorithm.normalize_advantage
    tiny = validate_config(compose_config(["algorithm=ippo", "trainer=tiny"]))
    assert (tiny.env.num_envs, tiny.trainer.frames_per_batch) == (5, 200)
    budget = validate_config(compose_config(["algorithm=mappo", "budget=onpolicy_10m"]))
    assert budget.trainer.total_frames == 306 * 32768 and budget.env.num_envs == 1024
    # An off-policy algorithm keeps the default groups.
    assert validate_config(compose_config(["algorithm=sac"])).env.num_envs == 16


@pytest.mark.parametrize("name", ["mappo", "ippo"])
def test_one_update_learns_and_the_checkpoint_round_trips(name):
    algo, settings = build([f"algorithm={name}", "trainer=tiny"])
    env = make_train_env(settings)
    env.set_seed(0)
    from torchrl.collectors import Collector

    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=200,
        total_frames=200,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    metrics = algo.update(batch)
    assert all(math.isfinite(v) for v in metrics.values()), metrics
    assert float(algo.value_norm.debiasing_term) > 0
    state = algo.state_dict()
    again, _ = build([f"algorithm={name}", "trainer=tiny"])
    again.load_state_dict(state)
    torch.testing.assert_close(again.value_norm.moments()[0], algo.value_norm.moments()[0])
    td = env.reset()
    torch.testing.assert_close(
        again.nets.value(td.clone()).get(STATE_VALUE), algo.nets.value(td.clone()).get(STATE_VALUE)
    )


@pytest.mark.parametrize("obs_encoder", ["flat", "set"])
def test_tiny_mappo_run_writes_metrics_and_a_checkpoint(tmp_path, obs_encoder):
    cfg = compose_config(
        ["algorithm=mappo", "trainer=tiny", f"model.obs_encoder={obs_encoder}", *SMALL]
    )
    result = train(cfg, tmp_path)
    assert math.isfinite(result["time_avg_aoi"])
    with open(tmp_path / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(float(r["frames"])) for r in rows] == [400, 800]
    assert math.isfinite(float(rows[-1]["loss_critic"]))
    assert (tmp_path / "checkpoints" / "last.pt").exists()


@pytest.mark.slow  # a minute or more: a training run, killed and resumed in subprocesses
def test_a_killed_budget_run_resumes_with_the_same_frames_and_no_duplicate_rows(tmp_path):
    # budget=onpolicy_10m's own groups and cadence, at a tiny size.
    args = [
        "algorithm=mappo",
        "budget=onpolicy_10m",
        *SMALL,
        "env.num_envs=8",
        "trainer.frames_per_batch=256",
        "trainer.total_frames=2560",
        "trainer.eval_every_frames=256",
        "trainer.checkpoint_every_frames=512",
        "trainer.eval_episodes=2",
        "trainer.final_eval_episodes=2",
        "trainer.num_threads=1",
        "algorithm.minibatch_size=128",
        f"hydra.run.dir={tmp_path}",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}

    def launch(extra: list[str]) -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-m", "marl_uav.train", *args, *extra],
            cwd=REPO,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )

    proc = launch([])
    ckpt = tmp_path / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 300
    while not ckpt.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting on the file, not for a time
    assert ckpt.exists(), proc.communicate()[0].decode()[-2000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = torch.load(ckpt, weights_only=True)["frames"]
    assert 0 < killed_at < 2560
    resumed = launch(["resume=true"])
    out, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, out.decode()[-3000:]
    with open(tmp_path / "metrics.csv", newline="") as f:
        frames = [int(float(r["frames"])) for r in csv.DictReader(f)]
    assert frames == list(range(256, 2561, 256)), frames  # every row once, in order
    assert torch.load(ckpt, weights_only=True)["frames"] == 2560
    assert json.loads((tmp_path / "evaluation.json").read_text())["episodes"] == 2


def test_throughput_bench_runs_at_a_tiny_size(tmp_path, capsys):
    from marl_uav.bench.onpolicy import main

    out = tmp_path / "onpolicy.json"
    results = main(
        [
            "--settings",
            "mappo,ippo",
            "--threads",
            "1",
            "--batches",
            "1",
            "--scenario",
            "small",
            "--override",
            "trainer.frames_per_batch=256",
            "--override",
            "algorithm.minibatch_size=128",
            "--json",
            str(out),
        ]
    )
    for name in ("mappo", "ippo"):
        r = results[name]["1"]
        assert r["train_fps"] > 0 and r["gflop_per_step"] > 0
        shares = r["collect_share"] + r["gae_share"] + r["update_share"]
        assert math.isclose(shares, 1.0, rel_tol=1e-9)
        assert r["steps_per_batch"] == 5 * 2  # 5 epochs of 2 minibatches of 128
    assert json.loads(out.read_text())["matmul_gflops"]["1"] > 0
    assert "| mappo | 1 |" in capsys.readouterr().out


def test_onpolicy_figure_comes_from_the_run_folders(tmp_path):
    from test_plots import write_run

    from marl_uav.results.plots import make_onpolicy_results

    runs, baselines = tmp_path / "onpolicy", tmp_path / "standard"
    for seed in (0, 1):
        write_run(runs, "mappo", seed, [(300_000, 9.0, -50.0), (10_000_000, 3.0 + seed, -20.0)])
        write_run(baselines, "sac_tla", seed, [(10_000, 12.0, -80.0), (200_000, 5.0, -40.0)])
    write_run(baselines, "greedy", 0, [(0, 4.0, -30.0)])
    write_run(baselines, "td3", 0, [(200_000, 20.0, -90.0)])  # not a baseline of this figure
    planner = tmp_path / "heuristics.json"
    reference = {"mppi": {"training_layout": {"time_avg_aoi": 2.1, "episodes": 8}}}
    planner.write_text(json.dumps(reference))
    files = make_onpolicy_results(runs, baselines, tmp_path / "out", planner)
    assert files["curves"].stat().st_size > 10_000
    assert files["drawn"] == {"mappo": 2, "sac_tla": 2, "greedy": 1}  # td3 left out
    assert not (tmp_path / "out" / "summary.csv").exists()  # the numbers are the leaderboard's


@pytest.mark.parametrize("hidden_sizes", [(16, 16), ()])
def test_set_value_head_is_the_mlp_on_own_and_pooled_embeddings(hidden_sizes):
    # The head's first layer is split (the pooled part once per state): it must equal the
    # plain MLP on [own embedding, pooled vectors] for every UAV, and so must its gradients.
    torch.manual_seed(0)
    n_uav, n_sn = 3, 7
    net = CentralisedSetValueNet(n_uav, comm_radius=0.3, embed_dim=8, hidden_sizes=hidden_sizes)
    state = torch.rand(5, 2 * n_uav + 3 * n_sn)
    captured = {}
    net.uav_embed.register_forward_hook(lambda m, i, o: captured.__setitem__("uavs", o))
    net.sn_embed.register_forward_hook(lambda m, i, o: captured.__setitem__("sns", o))
    out = net(state)
    uavs, sns = captured["uavs"], captured["sns"]
    pooled = torch.cat([uavs.mean(-2), uavs.amax(-2), sns.mean(-2), sns.amax(-2)], -1)
    joint = torch.cat([uavs, pooled.unsqueeze(-2).expand(-1, n_uav, -1)], -1)
    expected = net.head(joint)
    torch.testing.assert_close(out, expected)
    weights = torch.rand_like(out)
    (grad,) = torch.autograd.grad((out * weights).sum(), net.head[0].weight, retain_graph=True)
    (expected_grad,) = torch.autograd.grad((expected * weights).sum(), net.head[0].weight)
    torch.testing.assert_close(grad, expected_grad)
