"""The benchmark algorithms (SAC, SAC-TLA, TD3, TQC, PPO, MASAC) and the algorithm registry.

Every algorithm trains end to end through the Hydra config and ``train`` on a tiny budget;
then what is particular to each: TD3's exploration noise and delayed actor updates, TQC's
quantile critics, PPO's on-policy batches and GAE, MASAC's centralised critic and replay of
the global state, and an algorithm registered from outside the package without a yaml file.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch
from conftest import CONF, REPO
from hydra.core.config_store import ConfigStore
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import DDPGLoss, LossModule

from marl_uav.algorithms import register_algorithm
from marl_uav.algorithms.actor_critic import Networks
from marl_uav.algorithms.off_policy import OffPolicyAlgorithm, OffPolicyConfig
from marl_uav.algorithms.ppo import PPO
from marl_uav.envs.keys import ACTION, ADVANTAGE, LOG_PROB, VALUE_TARGET
from marl_uav.training.config import compose_config, validate_config
from marl_uav.training.trainer import build_algorithm, make_train_env, train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]
# Small critics and batches: these tests check wiring, not learning.
OFF_POLICY = ["algorithm.batch_size=128", "algorithm.utd_ratio=0.05"]
SMALL_TQC = ["algorithm.num_qvalue_nets=3", "algorithm.n_quantiles=8"]
TLA = ["model=tla", "model.window=4", "model.hidden_size=32"]
ON_POLICY = [
    "trainer.init_random_frames=0",
    "algorithm.ppo_epochs=3",
    "algorithm.minibatch_size=100",
]
METRICS = [
    "frames",
    "time_avg_aoi",
    "energy_kj",
    "q_fraction",
    "coverage",
    "return_mean",
    "return_uav_0",
    "return_uav_1",
    "agent_transitions",
    "time_avg_aoi_std",
    "energy_kj_std",
    "grad_norm",
    "wall_seconds",
]
# NaN when no training episode finished since the last row (the tiny budget).
MAYBE_NAN = ["train_return_mean"]
SAC_LOSSES = ["loss_qvalue", "loss_actor", "loss_alpha", "alpha"]
TD3_LOSSES = ["loss_qvalue", "loss_actor"]
PPO_LOSSES = ["loss_objective", "loss_critic", "loss_entropy", "entropy"]


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def collect_batch(settings, algo, frames: int = 200) -> TensorDictBase:
    """One batch of ``algo.policy`` on the training env (sampling, as the trainer collects)."""
    env = make_train_env(settings)
    env.set_seed(0)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=frames,
        total_frames=frames,
        exploration_type=ExplorationType.RANDOM,
        auto_register_policy_transforms=False,
    )
    batch = next(iter(collector))
    collector.shutdown()
    return batch


# --------------------------------------------------------------------------- end to end
@pytest.mark.parametrize(
    ("overrides", "losses"),
    [
        pytest.param(["algorithm=sac", *OFF_POLICY], SAC_LOSSES, id="sac"),
        pytest.param(["algorithm=sac_tla", *OFF_POLICY, *TLA[1:]], SAC_LOSSES, id="sac_tla"),
        pytest.param(["algorithm=td3", *OFF_POLICY], TD3_LOSSES, id="td3"),
        pytest.param(["algorithm=tqc", *OFF_POLICY, *SMALL_TQC], SAC_LOSSES, id="tqc"),
        pytest.param(["algorithm=ppo", *ON_POLICY], PPO_LOSSES, id="ppo"),
        pytest.param(["algorithm=masac", *OFF_POLICY], SAC_LOSSES, id="masac"),
        pytest.param(["algorithm=td3", *OFF_POLICY, *TLA], TD3_LOSSES, id="td3-tla-shared"),
        pytest.param(
            ["algorithm=td3", *OFF_POLICY, *TLA, "model.shared_encoder=false"],
            TD3_LOSSES,
            id="td3-tla-separate",
        ),
        pytest.param(
            ["algorithm=tqc", *OFF_POLICY, *SMALL_TQC, *TLA], SAC_LOSSES, id="tqc-tla-shared"
        ),
        pytest.param(
            ["algorithm=tqc", *OFF_POLICY, *SMALL_TQC, *TLA, "model.shared_encoder=false"],
            SAC_LOSSES,
            id="tqc-tla-separate",
        ),
        pytest.param(
            ["algorithm=td3", *OFF_POLICY, "model.centralised_critic=true"],
            TD3_LOSSES,
            id="td3-centralised",
        ),
        pytest.param(
            ["algorithm=ppo", *ON_POLICY, "model.centralised_critic=true"],
            PPO_LOSSES,
            id="ppo-centralised",
        ),
        pytest.param(["algorithm=ppo", *ON_POLICY, *TLA], PPO_LOSSES, id="ppo-tla-shared"),
        pytest.param(
            ["algorithm=ppo", *ON_POLICY, *TLA, "model.shared_encoder=false"],
            PPO_LOSSES,
            id="ppo-tla-separate",
        ),
    ],
)
def test_trains_end_to_end_with_the_documented_outputs(overrides, losses, tmp_path):
    cfg = compose_config([*TINY, "trainer.eval_every_frames=800", *overrides])
    result = train(cfg, tmp_path)
    rows = read_rows(tmp_path / "metrics.csv")
    assert [int(float(r["frames"])) for r in rows] == [800]
    assert set(METRICS + MAYBE_NAN + losses) <= set(rows[0]), sorted(rows[0])
    for column in METRICS + losses:
        assert math.isfinite(float(rows[0][column])), column
    assert math.isfinite(result["time_avg_aoi"])
    assert json.loads((tmp_path / "evaluation.json").read_text())["episodes"] == 2
    state = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["algorithm"]
    assert state["updates"] > 0
    # Resuming restores every piece of state the algorithm saved.
    algo = build_algorithm(validate_config(cfg))
    algo.load_state_dict(state)
    assert algo.updates == state["updates"]


# --------------------------------------------------------------------------- TD3
def td3_algo(*overrides: str):
    settings = validate_config(compose_config([*TINY, "algorithm=td3", *OFF_POLICY, *overrides]))
    return settings, build_algorithm(settings, make_train_env(settings))


def test_td3_explores_with_gaussian_noise_only_when_sampling():
    settings, algo = td3_algo("algorithm.exploration_sigma=0.3")
    td = make_train_env(settings, num_envs=500).reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        mean = algo.nets.policy(td.clone()).get(ACTION)
        evaluated = algo.policy(td.clone()).get(ACTION)
    with set_exploration_type(ExplorationType.RANDOM):
        noisy = algo.policy(td.clone()).get(ACTION)
    assert torch.equal(evaluated, mean)  # no noise in evaluation
    noise = (noisy - mean)[mean.abs() < 0.5]  # away from the bounds, where it is clipped
    assert 0.2 < noise.std() < 0.4
    assert noisy.abs().max() <= 1.0


def test_td3_updates_the_actor_and_targets_every_policy_delay_steps():
    settings, algo = td3_algo("algorithm.policy_delay=3")
    assert algo.loss.policy_noise == 0.2 and algo.loss.noise_clip == 0.5
    algo.buffer.extend(collect_batch(settings, algo))
    actor = algo.loss.actor_network_params
    target_actor = algo.loss.target_actor_network_params
    critic = algo.loss.qvalue_network_params
    changed = []
    for _ in range(6):
        before = [p.clone() for p in (actor, target_actor, critic)]
        metrics = algo.gradient_step(algo.buffer.sample())
        after = (actor, target_actor, critic)
        changed.append([not (b == a).all() for b, a in zip(before, after, strict=True)])
        assert ("loss_actor" in metrics) == changed[-1][0]
    assert [c[0] for c in changed] == [True, False, False, True, False, False]  # actor
    assert [c[1] for c in changed] == [True, False, False, True, False, False]  # its target
    assert all(c[2] for c in changed)  # the critics learn every step


# --------------------------------------------------------------------------- TQC
@pytest.mark.parametrize("centralised", [False, True])
def test_tqc_critic_outputs_quantiles_per_agent(centralised):
    overrides = [*TINY, "algorithm=tqc", *OFF_POLICY, "algorithm.n_quantiles=7"]
    overrides += ["algorithm.num_qvalue_nets=3", "algorithm.top_quantiles_to_drop_per_net=1"]
    overrides += [f"model.centralised_critic={str(centralised).lower()}"]
    settings = validate_config(compose_config(overrides))
    algo = build_algorithm(settings, make_train_env(settings))
    batch = collect_batch(settings, algo)
    out = algo.nets.critic(batch.reshape(-1)[:10])
    assert out.get(("uav", "state_action_value")).shape == (10, settings.scenario.n_uav, 7)
    assert algo.loss.num_qvalue_nets == 3 and algo.loss.top_quantiles_to_drop_per_net == 1
    algo.buffer.extend(batch)
    probe = batch[:, 0].clone()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        before = algo.policy(probe.clone()).get(ACTION)
    metrics = algo.gradient_step(algo.buffer.sample())
    assert {"loss_qvalue", "loss_actor", "loss_alpha", "alpha", "entropy"} <= set(metrics)
    assert all(math.isfinite(v) for v in metrics.values())
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        after = algo.policy(probe.clone()).get(ACTION)
    assert not torch.equal(before, after)  # the loss trains the policy the collector runs


def test_tqc_rejects_dropping_every_quantile():
    with pytest.raises(ValueError, match="top_quantiles_to_drop_per_net"):
        validate_config(compose_config([*TINY, "algorithm=tqc", "algorithm.n_quantiles=2"]))


# --------------------------------------------------------------------------- PPO
def test_ppo_updates_on_whole_on_policy_batches_with_gae(tmp_path, monkeypatch):
    """Each update gets exactly one fresh batch, whose log-probs are the current policy's;
    the loss sees GAE's advantages; the trainer's random warm-up frames are skipped."""
    updates, first_minibatches = [], []
    original_update, original_losses = PPO.update, PPO.losses

    def spy_update(self, batch):
        record = {"frames": batch.numel(), "on_policy": self.collected_by_policy(batch)}
        if record["on_policy"]:
            with torch.no_grad():
                dist = self.nets.policy.get_dist(batch)
                current = dist.log_prob(batch.get(ACTION))
            record["log_prob_error"] = float((current - batch.get(LOG_PROB)).abs().max())
        record["steps_before"] = self.updates
        self.spy_first_minibatch = True
        metrics = original_update(self, batch)
        record["steps"] = self.updates - record["steps_before"]
        record["metrics"] = metrics
        updates.append(record)
        return metrics

    def spy_losses(self, minibatch, step_actor):
        if self.spy_first_minibatch:
            first_minibatches.append(minibatch.clone())
            self.spy_first_minibatch = False
        return original_losses(self, minibatch, step_actor)

    monkeypatch.setattr(PPO, "update", spy_update)
    monkeypatch.setattr(PPO, "losses", spy_losses)
    overrides = [*TINY, "algorithm=ppo", "algorithm.ppo_epochs=2"]
    overrides += ["algorithm.minibatch_size=64", "trainer.eval_every_frames=800"]
    train(compose_config(overrides), tmp_path)  # on-policy: the trainer skips the random warm-up

    assert len(first_minibatches) == 4
    assert [u["frames"] for u in updates] == [200, 200, 200, 200]  # frames_per_batch
    assert all(u["on_policy"] for u in updates)
    for u in updates:
        assert u["log_prob_error"] < 1e-3
        assert u["steps"] == 2 * math.ceil(200 / 64)  # epochs x minibatches
        assert math.isfinite(u["metrics"]["loss_objective"])
    for minibatch in first_minibatches:
        assert minibatch.shape == (64,)
        advantage = minibatch.get(ADVANTAGE)
        assert advantage.shape == (64, 2, 1)
        assert advantage.std() > 0 and minibatch.get(VALUE_TARGET).std() > 0
    state = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["algorithm"]
    assert state["skipped_frames"] == 0  # nothing random reached PPO


def test_ppo_advantage_is_gae_of_the_per_agent_rewards():
    settings = validate_config(compose_config([*TINY, "algorithm=ppo", "algorithm.gae_lambda=1.0"]))
    algo = build_algorithm(settings, make_train_env(settings))
    assert isinstance(algo.policy, ProbabilisticActor)
    assert algo.loss.tensor_keys.sample_log_prob == LOG_PROB == ("uav", "action_log_prob")
    assert algo.loss.tensor_keys.advantage == ADVANTAGE
    batch = collect_batch(settings, algo)
    with torch.no_grad():
        algo.gae(batch)
    # lambda = 1: advantage + value = discounted return to the batch end, bootstrapped there.
    reward = batch.get(("next", "uav", "reward"))  # (envs, T, U, 1)
    done = batch.get(("next", "uav", "done")).float()
    terminated = batch.get(("next", "uav", "terminated")).float()
    with torch.no_grad():
        next_value = algo.nets.value(batch.get("next").clone()).get(("uav", "state_value"))
    expected = torch.zeros_like(reward)
    running = next_value[:, -1] * (1 - terminated[:, -1])
    for t in range(reward.shape[1] - 1, -1, -1):
        bootstrap = next_value[:, t] * (1 - terminated[:, t])
        running = torch.where(done[:, t].bool(), bootstrap, running)
        running = reward[:, t] + settings.algorithm.gamma * running
        expected[:, t] = running
    value = batch.get(("uav", "state_value"))
    torch.testing.assert_close(batch.get(ADVANTAGE) + value, expected, rtol=1e-4, atol=1e-3)


def test_ppo_reward_scale_scales_the_value_targets_not_the_batch():
    """GAE is linear in the rewards given the values: scaling them by c scales the TD
    errors' reward part; the collector's batch (and so the logged returns) is unchanged."""
    targets = {}
    for scale in (1.0, 0.1):
        settings = validate_config(
            compose_config([*TINY, "algorithm=ppo", f"algorithm.reward_scale={scale}"])
        )
        torch.manual_seed(0)
        algo = build_algorithm(settings, make_train_env(settings))
        batch = collect_batch(settings, algo)
        reward = batch.get(("next", "uav", "reward")).clone()
        algo.nets.value.module.apply(  # values of 0: the targets are the discounted rewards
            lambda m: torch.nn.init.zeros_(m.weight) if isinstance(m, torch.nn.Linear) else None
        )
        algo.nets.value.module.apply(
            lambda m: torch.nn.init.zeros_(m.bias) if isinstance(m, torch.nn.Linear) else None
        )
        sample = next(algo.samples(batch))
        targets[scale] = sample.get(VALUE_TARGET).abs().mean()
        torch.testing.assert_close(batch.get(("next", "uav", "reward")), reward)
    torch.testing.assert_close(targets[0.1], 0.1 * targets[1.0], rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="algorithm.reward_scale"):
        validate_config(compose_config([*TINY, "algorithm=ppo", "algorithm.reward_scale=0"]))


# --------------------------------------------------------------------------- MASAC
def test_masac_critic_reads_the_state_and_the_buffer_stores_it():
    settings = validate_config(compose_config([*TINY, "algorithm=masac", *OFF_POLICY]))
    assert settings.model.centralised_critic  # set by conf/algorithm/masac.yaml
    algo = build_algorithm(settings, make_train_env(settings))
    assert "state" in algo.nets.critic.in_keys
    assert "state" in algo.stored_keys() and ("next", "state") in algo.stored_keys()
    algo.update(collect_batch(settings, algo, frames=400))
    sample = algo.buffer.sample()
    assert sample.get("state").shape == (128, settings.scenario.state_dim)
    assert sample.get(("next", "state")).shape == (128, settings.scenario.state_dim)
    assert algo.updates > 0


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["model.centralised_critic=false"], "centralised_critic"),
        (["model=tla"], "shared_encoder"),
    ],
)
def test_masac_refuses_models_it_cannot_train(overrides, match):
    settings = validate_config(compose_config([*TINY, "algorithm=masac", *overrides]))
    with pytest.raises(ValueError, match=match):
        build_algorithm(settings)


# --------------------------------------------------------------------------- the registry
@dataclass
class DDPGExampleConfig(OffPolicyConfig):
    """DDPG needs nothing beyond the off-policy fields."""


class DDPGExample(OffPolicyAlgorithm):
    """DDPG (TorchRL's ``DDPGLoss``) on the deterministic actor, defined outside the package."""

    stochastic = False
    critic_loss_keys = ("loss_value",)
    actor_loss_keys = ("loss_actor",)

    def make_loss(self, nets: Networks, action_spec) -> LossModule:
        return DDPGLoss(nets.actor, nets.critic, loss_function="l2")


EXTERNAL = "ddpg_example"
register_algorithm(EXTERNAL, DDPGExampleConfig)(DDPGExample)


def test_register_algorithm_stores_a_selectable_config_node():
    assert f"{EXTERNAL}_schema.yaml" in ConfigStore.instance().repo["algorithm"]
    assert f"{EXTERNAL}.yaml" in ConfigStore.instance().repo["algorithm"]  # algorithm=<name>
    assert not (CONF / "algorithm" / f"{EXTERNAL}.yaml").exists()


def test_an_algorithm_registered_outside_the_package_trains_without_a_yaml(tmp_path):
    assert not (CONF / "algorithm" / f"{EXTERNAL}.yaml").exists()
    cfg = compose_config([*TINY, f"algorithm={EXTERNAL}", "+model=mlp", *OFF_POLICY])
    train(cfg, tmp_path)
    row = read_rows(tmp_path / "metrics.csv")[-1]
    for column in [*METRICS, "loss_value", "loss_actor"]:
        assert math.isfinite(float(row[column])), column
    assert json.loads((tmp_path / "evaluation.json").read_text())["episodes"] == 2


def test_an_external_algorithm_runs_from_the_command_line(tmp_path):
    """The plain command with plugins=[module] (docs/adding_an_algorithm.md): no launcher."""
    args = ["plugins=[test_algorithms]", *TINY, f"algorithm={EXTERNAL}", "+model=mlp"]
    args += [
        "trainer.total_frames=400",
        "trainer.eval_every_frames=400",
        f"hydra.run.dir={tmp_path}",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "tests"), str(REPO)])
    proc = subprocess.run(
        [sys.executable, "-m", "marl_uav.train", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert read_rows(tmp_path / "metrics.csv")[-1]["frames"] == "400.0"
    assert f"name: {EXTERNAL}" in (tmp_path / "config.yaml").read_text()
    assert "algorithm_plugin: test_algorithms" in (tmp_path / "config.yaml").read_text()


@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm=sac_tla", *TLA],
        ["algorithm=td3"],
        ["algorithm=ppo"],
        ["algorithm=tqc", *SMALL_TQC],
    ],
    ids=["sac_tla", "td3", "ppo", "tqc"],
)
def test_agent_id_lets_shared_weights_act_differently_on_equal_observations(overrides):
    actions = {}
    for agent_id in (False, True):
        settings = validate_config(
            compose_config([*TINY, *overrides, f"model.agent_id={agent_id}"])
        )
        env = make_train_env(settings, num_envs=2)
        env.set_seed(0)
        torch.manual_seed(0)
        algo = build_algorithm(settings, env)
        td = env.reset()
        # Every UAV sees the same thing (windows are built from the observation by CatFrames).
        for key in algo.nets.observation_keys:
            value = td.get(key)
            if value.ndim >= 3:
                td.set(key, value[:, :1].expand_as(value).clone())
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            actions[agent_id] = algo.policy(td).get(ACTION)
    same = actions[False][:, :1].expand_as(actions[False])
    torch.testing.assert_close(actions[False], same)  # symmetric without ids
    assert not torch.allclose(actions[True][:, 0], actions[True][:, 1])


@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm=sac_tla", *TLA],
        ["algorithm=td3"],
        ["algorithm=tqc", *SMALL_TQC],
        ["algorithm=masac"],
    ],
    ids=["sac_tla", "td3", "tqc", "masac"],
)
def test_critic_layer_norm_is_trained_in_every_q_head(overrides):
    settings = validate_config(
        compose_config([*TINY, *OFF_POLICY, *overrides, "model.critic_layer_norm=true"])
    )
    algo = build_algorithm(settings, make_train_env(settings))
    norms = [m for m in algo.nets.critic.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert len(norms) == len(settings.model.critic_hidden)
    algo.buffer.extend(collect_batch(settings, algo))
    before = [p.detach().clone() for p in algo.loss.qvalue_network_params.values(True, True)]
    metrics = algo.gradient_step(algo.buffer.sample())
    assert all(math.isfinite(v) for v in metrics.values())
    after = list(algo.loss.qvalue_network_params.values(True, True))
    assert all(not torch.equal(b, a) for b, a in zip(before, after, strict=True))


def test_critic_layer_norm_is_on_for_tla_and_off_for_configs_saved_without_it():
    from omegaconf import OmegaConf

    cfg = compose_config([*TINY, "algorithm=sac_tla"])
    assert validate_config(cfg).model.critic_layer_norm  # conf/model/tla.yaml
    assert not validate_config(compose_config([*TINY, "algorithm=sac"])).model.critic_layer_norm
    # A run saved before the key existed had plain Q heads; its checkpoint must still load.
    saved = OmegaConf.to_container(cfg, resolve=True)
    del saved["model"]["critic_layer_norm"]
    assert not validate_config(saved).model.critic_layer_norm


# --------------------------------------------------------------------------- torch.compile
@pytest.mark.parametrize(
    "overrides",
    [["algorithm=sac_tla", *OFF_POLICY, *TLA[1:]], ["algorithm=ppo", *ON_POLICY, *TLA]],
    ids=["sac_tla", "ppo"],
)
def test_compiled_encoder_gives_the_same_updates_and_checkpoints(overrides):
    results = {}
    for compiled in (False, True):
        settings = validate_config(compose_config([*TINY, *overrides, f"model.compile={compiled}"]))
        env = make_train_env(settings)
        env.set_seed(0)
        torch.manual_seed(0)
        algo = build_algorithm(settings, env)
        torch.manual_seed(1)
        batch = collect_batch(settings, algo)
        torch.manual_seed(2)
        metrics = algo.update(batch)
        results[compiled] = (metrics, algo.state_dict(), algo.nets.encoder.module)
    (plain, plain_state, plain_enc), (fused, fused_state, fused_enc) = results[False], results[True]
    assert plain_enc._compiled_call_impl is None and fused_enc._compiled_call_impl is not None
    assert plain.keys() == fused.keys() and plain
    for key in plain:
        assert math.isclose(plain[key], fused[key], rel_tol=1e-3, abs_tol=1e-5), key
    # Same checkpoint layout: a compiled run resumes an uncompiled one and back.
    assert plain_state.keys() == fused_state.keys()
    for part in ("encoder", "target_encoder"):
        if part in plain_state:
            assert plain_state[part].keys() == fused_state[part].keys()


@pytest.mark.parametrize(
    "overrides",
    [["model=mlp"], ["model.shared_encoder=false"], ["model.centralised_critic=true"]],
)
def test_compile_needs_the_shared_tla_encoder(overrides):
    with pytest.raises(ValueError, match="model.compile=true"):
        validate_config(
            compose_config([*TINY, "algorithm=sac_tla", *overrides, "model.compile=true"])
        )


@pytest.mark.slow
@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm=sac_tla", *TLA[1:]],
        ["algorithm=td3"],  # the delayed actor: one graph with, one without the actor step
        ["algorithm=tqc", *SMALL_TQC],
    ],
    ids=["sac_tla", "td3", "tqc"],
)
def test_compiled_gradient_step_matches_the_eager_one(overrides):
    # algorithm.compile=true hands losses, backward, Adam and the target updates to
    # torch.compile in one piece: same losses, same parameters after the steps.
    import torch._inductor.config

    results = {}
    for compiled in (False, True):
        cfg = [*TINY, *overrides, "algorithm.batch_size=32", f"algorithm.compile={compiled}"]
        settings = validate_config(compose_config(cfg))
        env = make_train_env(settings)
        torch.manual_seed(0)
        algo = build_algorithm(settings, env)
        torch.manual_seed(1)
        algo.buffer.extend(collect_batch(settings, algo))
        torch.manual_seed(2)
        samples = [algo.buffer.sample() for _ in range(3)]
        torch.manual_seed(3)
        with torch._inductor.config.patch(fallback_random=True):  # eager's RNG draws
            metrics = [algo.gradient_step(s) for s in samples]
        results[compiled] = metrics, algo.state_dict()
    (plain, plain_state), (fused, fused_state) = results[False], results[True]
    for a, b in zip(plain, fused, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert math.isclose(a[key], b[key], rel_tol=1e-3, abs_tol=1e-4), key
    for name, value in plain_state["loss"].items():
        torch.testing.assert_close(fused_state["loss"][name], value, rtol=1e-3, atol=1e-4)


def test_sac_critic_ln_is_sac_with_layer_norm_in_the_q_heads_only():
    def layer_norms(algo, part):
        return sum(isinstance(m, torch.nn.LayerNorm) for m in getattr(algo.nets, part).modules())

    for name, expected in (("sac", 0), ("sac_critic_ln", 1)):
        settings = validate_config(compose_config([*TINY, f"algorithm={name}"]))
        algo = build_algorithm(settings)
        assert settings.model.encoder == "mlp"
        assert layer_norms(algo, "critic") == expected  # the Q head's hidden layer (mlp.yaml)
        assert layer_norms(algo, "actor") == 0
