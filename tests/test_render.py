"""Rendering: RGB frames, blitting against a full redraw, PNG and GIF files."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from marl_uav.core import Simulator, make_scenario
from marl_uav.envs.render import FrameRenderer, frame_data, render_frame
from marl_uav.policies import GreedyPolicy
from marl_uav.training.gif import save_episode_gif, save_frame_png


@pytest.fixture()
def stepped_sim() -> tuple[Simulator, torch.Tensor]:
    """A paper-scenario batch of 2 after 5 greedy slots, with the trails of env 0."""
    cfg = make_scenario("paper")
    sim = Simulator(cfg, 2, seed=0)
    sim.reset()
    policy = GreedyPolicy(cfg)
    trail = [sim.uav_pos[0].clone()]
    for _ in range(5):
        sim.step(policy(sim.observations()))
        trail.append(sim.uav_pos[0].clone())
    return sim, torch.stack(trail)


def test_render_frame_rgb(stepped_sim: tuple[Simulator, torch.Tensor]) -> None:
    sim, trails = stepped_sim
    image = render_frame(sim, trails=trails, fig_size=(6.0, 5.0), dpi=80)
    assert image.dtype == np.uint8
    assert image.shape == (400, 480, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20
    # The other environment of the batch is another picture.
    assert not np.array_equal(image, render_frame(sim, env_index=1, fig_size=(6.0, 5.0), dpi=80))


def test_blitted_frame_matches_full_redraw(stepped_sim: tuple[Simulator, torch.Tensor]) -> None:
    sim, trails = stepped_sim
    frame = frame_data(sim)
    fast = FrameRenderer(sim.config, blit=True)
    full = FrameRenderer(sim.config, blit=False).draw(frame, trails)
    fast.draw(frame_data(Simulator(sim.config, 1, seed=9)))  # a different frame first
    blitted = fast.draw(frame, trails)
    # Only antialiased edges where moving artists overlap static ones may differ.
    assert (blitted != full).any(-1).mean() < 0.01
    assert not np.array_equal(blitted, fast.draw(frame))  # the trails are drawn


def test_frame_data_matches_simulator(stepped_sim: tuple[Simulator, torch.Tensor]) -> None:
    sim, _ = stepped_sim
    last = sim.last
    assert last is not None
    for i in range(sim.num_envs):
        frame = frame_data(sim, i)
        assert frame.t == 5
        np.testing.assert_array_equal(frame.serving >= 0, last.sn_served[i].numpy())
        counts = np.bincount(frame.serving[frame.serving >= 0], minlength=sim.config.n_uav)
        np.testing.assert_array_equal(counts, last.served[i].numpy())
        # Every link goes to the nearest UAV, within r_c.
        d2 = np.square(frame.sn_pos[:, None] - frame.uav_pos[None]).sum(-1)
        served = frame.serving >= 0
        np.testing.assert_array_equal(frame.serving[served], d2[served].argmin(-1))
        assert (d2[served].min(-1) <= sim.config.comm_radius**2).all()
        assert frame.rate_bs == float(last.rate_bs[i])
        assert frame.q_fraction == pytest.approx(float(last.q_fraction[i]))
        np.testing.assert_array_equal(frame.energy, last.energy[i].numpy())


def test_start_frame_matches_a_slot_without_moving() -> None:
    """Before any slot the frame shows what a slot at the start positions would report."""
    cfg = make_scenario("paper")
    sim = Simulator(cfg, 3, seed=4)
    sim.reset()
    start = [frame_data(sim, i) for i in range(sim.num_envs)]
    assert all(f.t == 0 and f.q_fraction is None and f.energy is None for f in start)
    result = sim.step(torch.zeros(sim.num_envs, cfg.n_uav, 2))  # hover: positions unchanged
    for i, frame in enumerate(start):
        assert frame.rate_bs == pytest.approx(float(result.rate_bs[i]), rel=1e-6)
        np.testing.assert_array_equal(frame.serving >= 0, result.sn_served[i].numpy())
        np.testing.assert_array_equal(frame.serving, frame_data(sim, i).serving)


def test_frame_after_reset_ignores_the_previous_episode(
    stepped_sim: tuple[Simulator, torch.Tensor],
) -> None:
    """``sim.last`` (or a result passed in) still holds the old episode's slot after a reset."""
    sim, _ = stepped_sim
    stale = sim.last
    sim.reset(torch.tensor([True, False]))
    for frame in (frame_data(sim, 0), frame_data(sim, 0, result=stale)):
        assert frame.t == 0 and frame.q_fraction is None and frame.energy is None
        assert frame.aoi_mean == 0.0
    assert frame_data(sim, 1).q_fraction == pytest.approx(float(stale.q_fraction[1]))


def test_serving_ties_and_reach() -> None:
    cfg = make_scenario("small", n_sn=3, n_uav=2)
    sim = Simulator(cfg, 1, seed=0)
    # SN 0 is equally far from both UAVs (tie to UAV 0); SN 2 is out of reach.
    sim.reset(
        sn_positions=torch.tensor([[50.0, 0.0], [0.0, 0.0], [180.0, 180.0]]),
        uav_positions=torch.tensor([[0.0, 0.0], [100.0, 0.0]]),
    )
    np.testing.assert_array_equal(frame_data(sim).serving, [0, 0, -1])


def test_save_frame_png(tmp_path) -> None:
    path = save_frame_png(tmp_path / "sub" / "frame.png", scenario="small", step=3, dpi=50)
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size == (360, 320)


def test_save_episode_gif_frame_count(tmp_path) -> None:
    path = save_episode_gif(
        tmp_path / "episode.gif", scenario="small", policy="random", max_steps=4, fps=5, dpi=40
    )
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == 5  # the start plus one per slot
        assert gif.size == (288, 256)
        gif.seek(0)
        start = np.asarray(gif.convert("RGB"))
        gif.seek(4)
        assert not np.array_equal(start, np.asarray(gif.convert("RGB")))


def test_save_episode_gif_with_a_stateful_policy_object(tmp_path) -> None:
    """A learned policy is an object with ``reset``: it is reset once, then fed each slot."""
    cfg = make_scenario("small")

    class Stateful(GreedyPolicy):
        def __init__(self, config) -> None:
            super().__init__(config)
            self.resets: list[torch.Tensor] = []
            self.calls = 0

        def reset(self, mask: torch.Tensor | None = None) -> None:
            self.resets.append(mask)

        def __call__(self, obs: torch.Tensor) -> torch.Tensor:
            assert obs.shape == (1, cfg.n_uav, cfg.obs_dim)
            self.calls += 1
            return super().__call__(obs)

    policy = Stateful(cfg)
    path = save_episode_gif(tmp_path / "learned.gif", cfg, policy, max_steps=3, dpi=30)
    assert len(policy.resets) == 1 and policy.resets[0].shape == (1,)
    assert policy.calls == 3
    with Image.open(path) as gif:
        assert gif.n_frames == 4


def test_save_episode_gif_with_an_algorithm(tmp_path) -> None:
    """Anything with ``evaluation_policy`` (an ``Algorithm``) is rendered with that policy."""
    cfg = make_scenario("small")

    class Algorithm:
        asked: list[bool] = []

        def evaluation_policy(self, deterministic: bool = True) -> GreedyPolicy:
            self.asked.append(deterministic)
            return GreedyPolicy(cfg)

    algo = Algorithm()
    path = save_episode_gif(tmp_path / "algo.gif", cfg, algo, max_steps=2, dpi=30)
    assert algo.asked == [True]
    with Image.open(path) as gif:
        assert gif.n_frames == 3
    with pytest.raises(TypeError, match="policy must be"):
        save_episode_gif(tmp_path / "bad.gif", cfg, 42, max_steps=1)
