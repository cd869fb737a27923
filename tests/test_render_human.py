"""``render_mode="human"``, headless (Agg): PettingZoo's render test, the figure it draws, and
the notebook path (one output image updated in place)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec

from marl_uav.envs import parallel_env
from marl_uav.envs import render as render_module


@pytest.fixture(autouse=True)
def agg_backend():
    """A headless backend whatever MPLBACKEND says, and no figure left behind."""
    previous = plt.get_backend()
    plt.switch_backend("agg")
    plt.close("all")
    yield
    plt.close("all")
    plt.switch_backend(previous)


def still(env) -> dict[str, np.ndarray]:
    return {a: np.zeros(2, np.float32) for a in env.agents}


def test_pettingzoo_render_test_passes():
    assert "human" in parallel_env("small").metadata["render_modes"]
    render_test(lambda render_mode=None: parallel_to_aec(parallel_env("small", render_mode)))
    assert plt.get_fignums() == []  # close() closed the human window


def test_human_mode_draws_the_rgb_frame_and_returns_none():
    human = parallel_env("small", render_mode="human")
    frames = parallel_env("small", render_mode="rgb_array")
    human.reset(seed=0)  # human mode draws on reset and step by itself
    frames.reset(seed=0)
    assert len(plt.get_fignums()) == 1
    figure = human._window.fig
    for _ in range(3):
        human.step(still(human))
        frames.step(still(frames))
    assert human.render() is None
    shown = np.asarray(figure.axes[0].images[0].get_array())
    np.testing.assert_array_equal(shown, frames.render())
    assert plt.get_fignums() == [figure.number]  # one figure, updated in place
    human.close()
    assert plt.get_fignums() == []


def test_a_closed_window_reopens_on_the_next_frame():
    env = parallel_env("small", render_mode="human")
    env.reset(seed=0)
    plt.close(env._window.fig)  # the user closes the window
    env.step(still(env))
    assert len(plt.get_fignums()) == 1


def test_notebook_shows_one_output_updated_in_place(monkeypatch):
    pytest.importorskip("IPython")
    shown = []

    class Handle:
        def update(self, fig):
            shown.append(("update", fig))

    def display(fig, display_id):
        assert display_id is True
        shown.append(("display", fig))
        return Handle()

    monkeypatch.setattr(render_module, "_inline_backend", lambda: True)
    monkeypatch.setattr("IPython.display.display", display)
    env = parallel_env("small", render_mode="human")
    env.reset(seed=0)
    env.step(still(env))
    assert env.render() is None
    figure = env._window.fig
    assert shown == [("display", figure), ("update", figure), ("update", figure)]
    # Closed for pyplot: the inline backend would otherwise show it again when the cell ends.
    assert plt.get_fignums() == []
