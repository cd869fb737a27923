"""Progress bars on a terminal only, and the line that says why training stopped early."""

from __future__ import annotations

import io
import logging
import os
import re
import signal
import subprocess
import sys

import pytest
from conftest import REPO

from marl_uav.console.progress import plain_torchrl_log, progress_bar
from marl_uav.core.config import make_scenario
from marl_uav.training.config import compose_config
from marl_uav.training.episodes import evaluate
from marl_uav.training.gif import save_episode_gif
from marl_uav.training.trainer import StopNotice, train

TINY = ["scenario=small", "trainer=tiny", "device=cpu", "env.num_envs=4"]


class Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def use_terminal(monkeypatch) -> Terminal:
    """A terminal as stderr, set in the test itself (pytest's capture resets stderr when the
    test starts, after the fixtures)."""
    stream = Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    return stream


def test_a_bar_draws_on_a_terminal_only(monkeypatch):
    terminal = use_terminal(monkeypatch)
    assert progress_bar(range(3), enabled=False).disable
    list(progress_bar(range(3), enabled=True, desc="work"))
    assert "work" in terminal.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a log file, a pipe, CI
    assert progress_bar(range(3), enabled=True).disable
    assert list(progress_bar(range(3), enabled=True)) == [0, 1, 2]


def test_evaluation_and_gif_show_their_slots_and_frames(monkeypatch, tmp_path):
    terminal = use_terminal(monkeypatch)
    scenario = make_scenario("small", episode_length=6)
    quiet = evaluate("greedy", scenario, episodes=2, seed=0)
    assert terminal.getvalue() == ""
    loud = evaluate("greedy", scenario, episodes=2, seed=0, progress=True)
    assert loud == quiet  # the bar changes nothing
    assert re.search(r"2 episodes: .*/6 \[.*slot/s", terminal.getvalue())  # left when done
    save_episode_gif(tmp_path / "a.gif", scenario, "greedy", max_steps=3, dpi=30, progress=True)
    assert "GIF episode" in terminal.getvalue() and "GIF frames" in terminal.getvalue()
    assert re.search(r"GIF frames.*4/4 \[", terminal.getvalue())


def test_the_training_bar_shows_the_rate_and_the_wall_cap_says_so(monkeypatch, tmp_path):
    terminal = use_terminal(monkeypatch)
    cfg = compose_config([*TINY, "trainer.max_wall_seconds=0.001", "trainer.progress=true"])
    train(cfg, tmp_path)
    out = terminal.getvalue()
    assert "collecting the first batch" in out
    assert re.search(r"train: .*200/800 .*frame/s", out), out[-2000:]  # from the first batch
    lines = [line for line in out.splitlines() if line.startswith("[train] stopped")]
    assert lines == [
        "[train] stopped by the wall-clock cap, trainer.max_wall_seconds=0.001 at 200 of 800 "
        "frames; last checkpoint at 200 frames (resume=true continues)"
    ]


def test_a_full_run_says_nothing_and_ctrl_c_says_where_it_stopped(capsys):
    notice = StopNotice()
    with notice:
        notice.start(0, 800)
        notice.frames = 800
        notice.report()  # no reason: the budget was reached
    assert capsys.readouterr().err == ""
    with pytest.raises(KeyboardInterrupt), StopNotice() as notice:
        notice.start(0, 800)
        notice.frames = 400
        raise KeyboardInterrupt
    assert capsys.readouterr().err == "[train] stopped by Ctrl-C (SIGINT) at 400 of 800 frames\n"


def test_sigterm_says_where_it_stopped_and_still_ends_by_the_signal():
    code = (
        "import os, signal; from marl_uav.training.trainer import StopNotice\n"
        "with StopNotice() as n:\n"
        "    n.start(0, 1000); n.frames = 600; n.checkpoint_frames = 400\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    import time; time.sleep(30)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == -signal.SIGTERM, proc.stderr[-2000:]
    said = [line for line in proc.stderr.splitlines() if line.startswith("[train]")]
    assert said == [
        "[train] stopped by SIGTERM at 600 of 1,000 frames; last checkpoint at 400 frames "
        "(resume=true continues)"
    ]


def test_torchrl_log_lines_are_plain_text_off_a_terminal():
    from torchrl._utils import _CustomFormatter  # the coloured format of TorchRL's handler

    logger = logging.getLogger("torchrl")
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(_CustomFormatter())
    logger.addHandler(handler)
    try:
        logger.info("coloured")
        assert "\033[" in stream.getvalue()
        plain_torchrl_log()
        logger.info("plain")
        assert stream.getvalue().splitlines()[-1].endswith("[torchrl][INFO] plain")
        assert "\033[" not in stream.getvalue().splitlines()[-1]
    finally:
        logger.removeHandler(handler)
