"""``device=cuda`` end to end: the native env, training (off- and on-policy, the replay
windows) and evaluation keep their tensors on the GPU. Skipped without CUDA."""

from __future__ import annotations

import math

import pytest
import torch

from marl_uav.training.config import compose_config as compose

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")

TINY = ["scenario=small", "trainer=tiny", "device=cuda", "env.num_envs=4"]


def test_native_env_steps_on_the_gpu():
    from marl_uav.envs import make_torchrl_env

    env = make_torchrl_env("small", num_envs=8, backend="native", device="cuda", seed=0)
    td = env.rollout(5)
    assert td.device.type == "cuda"
    assert td.get(("next", "uav", "reward")).device.type == "cuda"


@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm=sac_tla", "model.window=3"],
        ["algorithm=td3"],
        ["algorithm=tqc", "algorithm.num_qvalue_nets=2", "algorithm.n_quantiles=8"],
        ["algorithm=ppo", "trainer.init_random_frames=0"],
    ],
    ids=["sac_tla", "td3", "tqc", "ppo"],
)
def test_training_and_evaluation_run_on_the_gpu(tmp_path, overrides):
    from marl_uav.training.factory import load_trained
    from marl_uav.training.trainer import train

    result = train(compose([*TINY, *overrides]), tmp_path)
    assert math.isfinite(result["time_avg_aoi"])
    algo, settings = load_trained(tmp_path, device="cuda")
    assert settings.device == "cuda"
    assert all(p.device.type == "cuda" for p in algo.policy.parameters())


def test_replay_windows_are_assembled_on_the_buffer_device():
    from torchrl.collectors import Collector

    from marl_uav.training.config import validate_config
    from marl_uav.training.trainer import build_algorithm, make_train_env

    settings = validate_config(compose([*TINY, "algorithm=sac_tla", "model.window=3"]))
    env = make_train_env(settings)
    algo = build_algorithm(settings, env)
    collector = Collector(
        env,
        algo.policy,
        frames_per_batch=40,
        total_frames=40,
        device="cuda",
        auto_register_policy_transforms=False,
    )
    for batch in collector:
        algo.buffer.extend(batch)
    collector.shutdown()
    sample = algo.buffer.sample()
    assert sample.device.type == "cuda"
    assert sample.get(("uav", "obs_window")).device.type == "cuda"
