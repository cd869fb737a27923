"""Rendering: RGB frames, blitting against a full redraw, PNG and GIF files."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from marl_uav.core import Simulator, make_scenario
from marl_uav.envs.render import (
    FrameRenderer,
    beamforming_rate,
    dpam_serving,
    frame_data,
    render_frame,
    save_episode_gif,
    save_frame_png,
)
from marl_uav.policies import GreedyPolicy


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
        assert beamforming_rate(frame.uav_pos, sim.config) == pytest.approx(
            float(last.rate_bs[i]), rel=1e-4
        )
        assert frame.q_fraction == pytest.approx(float(last.q_fraction[i]))


def test_dpam_serving_ties_and_reach() -> None:
    sn = np.array([[50.0, 0.0], [0.0, 0.0], [300.0, 300.0]])
    uav = np.array([[0.0, 0.0], [100.0, 0.0]])
    # SN 0 is equally far from both (tie to UAV 0); SN 2 is out of reach.
    np.testing.assert_array_equal(dpam_serving(sn, uav, 100.0), [0, 0, -1])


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
