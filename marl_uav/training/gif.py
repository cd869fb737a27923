"""One episode of a policy as a GIF or a PNG, drawn with ``marl_uav.envs.render``.

``save_episode_gif`` (what ``evaluate`` and the trainer write as ``episode.gif``) and
``save_frame_png`` play a heuristic, a policy callable or an algorithm for one episode on
the env it trains on (``marl_uav.training.episodes.rollout``, one environment seeded with
``seed``) and draw each slot with ``FrameRenderer``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marl_uav.console.progress import progress_bar
from marl_uav.core.config import ScenarioConfig, make_scenario
from marl_uav.core.simulator import Simulator
from marl_uav.envs.render import DEFAULT_DPI, DEFAULT_FIG_SIZE, FrameData, FrameRenderer, frame_data
from marl_uav.training.episodes import (
    EvaluationPolicy,
    PolicyLike,
    evaluation_policy,
    make_evaluation_env,
    rollout,
    simulator_of,
)


def _resolve(
    scenario: str | ScenarioConfig | dict[str, Any], policy: Any, seed: int, overrides: dict
) -> tuple[ScenarioConfig, EvaluationPolicy]:
    cfg = make_scenario(scenario, **overrides)
    return cfg, evaluation_policy(policy, cfg, seed)


@torch.no_grad()
def record_episode(
    cfg: ScenarioConfig,
    policy: EvaluationPolicy | PolicyLike | Any,
    seed: int = 0,
    max_steps: int | None = None,
    device: str | torch.device = "cpu",
    progress: bool = False,
) -> tuple[list[FrameData], np.ndarray]:
    """Run one episode (the start of ``Simulator(cfg, 1, seed=seed)``) on the env the
    policy trains on and snapshot every slot.

    Args:
        cfg: the scenario.
        policy: anything ``marl_uav.training.episodes.evaluation_policy`` takes.
        seed: the episode's seed.
        max_steps: slots to run; default (and at most) the whole episode.
        device: torch device of the simulator (the policy's device).
        progress: a tqdm bar over the slots (on a terminal only, ``marl_uav.console.progress``).

    Returns:
        ``steps + 1`` frames (the start, then after each slot) and the trajectory
        ``(steps + 1, U, 2)``.
    """
    steps = cfg.episode_length if max_steps is None else min(int(max_steps), cfg.episode_length)
    if steps < 0:
        raise ValueError(f"max_steps must be >= 0, got {max_steps}")
    resolved = evaluation_policy(policy, cfg, seed)
    env = make_evaluation_env(resolved, cfg, 1, seed, device)
    frames, positions = [], []
    bar = progress_bar(
        enabled=progress, total=steps + 1, desc="GIF episode", unit="slot", leave=False
    )

    def snapshot(sim: Simulator) -> None:
        frames.append(frame_data(sim, 0, sim.last))  # no result at the start
        positions.append(sim.uav_pos[0].cpu().numpy().copy())
        bar.update(1)

    if steps:
        rollout(resolved, env, steps, snapshot)
    else:
        env.reset()
        snapshot(simulator_of(env))
    bar.close()
    return frames, np.stack(positions)


def save_episode_gif(
    path: str | Path,
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    policy: PolicyLike | str | Any = "greedy",
    seed: int = 0,
    fps: int = 8,
    max_steps: int | None = None,
    fig_size: tuple[float, float] = DEFAULT_FIG_SIZE,
    dpi: int = DEFAULT_DPI,
    trail_length: int | None = None,
    device: str | torch.device = "cpu",
    progress: bool = False,
    **overrides: Any,
) -> Path:
    """Run one episode and write it as a GIF with ``matplotlib.animation`` and Pillow.

    The GIF has ``steps + 1`` frames: the start, then one per slot.

    Args:
        path: output file (``.gif``); parent folders are created.
        scenario: a preset name, a ``ScenarioConfig`` or a mapping of its fields.
        policy: a heuristic name (``random``, ``static``, ``greedy``), a policy callable
            (a ``LearnedPolicy`` too), a TorchRL module, or an algorithm (a learner: its
            TorchRL policy as trained, on the env it trains on).
        seed: simulator seed (and the random policy's seed when given by name).
        fps: frames per second.
        max_steps: slots to run; default the whole episode.
        fig_size: figure size in inches.
        dpi: dots per inch.
        trail_length: slots of trail to draw; default the whole history.
        device: torch device of the simulator (where a learned policy's networks are).
        progress: tqdm bars over the episode's slots and the frames drawn (on a terminal
            only, ``marl_uav.console.progress``).
        **overrides: scenario fields by name.

    Returns:
        The path written.
    """
    cfg, policy = _resolve(scenario, policy, seed, overrides)
    frames, trajectory = record_episode(cfg, policy, seed, max_steps, device, progress)
    renderer = FrameRenderer(cfg, fig_size, dpi)
    # The animation plays the blitted frames through one pixel-exact image on a bare figure:
    # saving that figure is cheap, while saving the scene figure would redraw its axes.
    first = renderer.draw(frames[0], trajectory[:1])
    height, width, _ = first.shape
    player = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(player)
    screen = player.add_axes((0.0, 0.0, 1.0, 1.0))
    screen.set_axis_off()
    image = screen.imshow(first, interpolation="none")

    drawn = progress_bar(enabled=progress, total=len(frames), desc="GIF frames", unit="frame")

    def update(i: int) -> list:
        start = 0 if trail_length is None else max(0, i - trail_length)
        image.set_data(renderer.draw(frames[i], trajectory[start : i + 1]))
        if drawn.n < len(frames):  # FuncAnimation draws the first frame twice (its init)
            drawn.update(1)
        return [image]

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim = animation.FuncAnimation(
        player,
        update,
        frames=len(frames),
        interval=1000 / fps,
        blit=False,
        repeat=False,
        cache_frame_data=False,
    )
    anim.save(path, writer=animation.PillowWriter(fps=fps), dpi=dpi)
    drawn.close()
    return path


def save_frame_png(
    path: str | Path,
    scenario: str | ScenarioConfig | dict[str, Any] = "paper",
    policy: PolicyLike | str | Any = "greedy",
    seed: int = 0,
    step: int = 40,
    fig_size: tuple[float, float] = DEFAULT_FIG_SIZE,
    dpi: int = DEFAULT_DPI,
    device: str | torch.device = "cpu",
    **overrides: Any,
) -> Path:
    """Run one episode for ``step`` slots and write that frame (with trails) as a PNG.

    Args:
        path: output file (``.png``); parent folders are created.
        scenario: a preset name, a ``ScenarioConfig`` or a mapping of its fields.
        policy: a heuristic name, a policy callable or an algorithm (as for the GIF).
        seed: simulator seed (and the random policy's seed when given by name).
        step: slots to run before the frame is taken.
        fig_size: figure size in inches.
        dpi: dots per inch.
        device: torch device of the simulator.
        **overrides: scenario fields by name.

    Returns:
        The path written.
    """
    from PIL import Image

    cfg, policy = _resolve(scenario, policy, seed, overrides)
    frames, trajectory = record_episode(cfg, policy, seed, step, device)
    image = FrameRenderer(cfg, fig_size, dpi).draw(frames[-1], trajectory)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path
