"""What the training loop keeps as it goes: the frames and the cadences of evaluation and
checkpoints (``RunState``, what a checkpoint restores), the wall clock across resumes, and
the one line said when training stops short of its budget (``StopNotice``)."""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from marl_uav.console.progress import to_log_files
from marl_uav.training.config import TrainerConfig

# The run's lines, all under the trainer's name (as in ``train.log``).
log = logging.getLogger("marl_uav.training.trainer")


class StopNotice:
    """One line on stderr when training stops short of its budget, with the frames reached:
    the wall-clock cap (``reason``, said by ``report``), Ctrl-C (SIGINT) or SIGTERM.

    As a context manager it handles SIGTERM while training (where nothing else does, in the
    main thread): the line, then the default action, so the process still ends by the
    signal. Ctrl-C's ``KeyboardInterrupt`` gets its line on the way out.
    """

    def __init__(self) -> None:
        self.frames: int | None = None  # None until the loop starts: nothing to say before
        self.total = 0
        self.checkpoint_frames: int | None = None
        self.reason: str | None = None
        self._previous: Any = None

    def start(self, frames: int, total: int) -> None:
        self.frames, self.total = frames, total

    def say(self, reason: str) -> None:
        from tqdm import tqdm

        saved = (
            ""
            if self.checkpoint_frames is None
            else (f"; last checkpoint at {self.checkpoint_frames:,} frames (resume=true continues)")
        )
        line = f"[train] stopped by {reason} at {self.frames:,} of {self.total:,} frames{saved}"
        tqdm.write(line, file=sys.stderr)  # above a bar still drawn
        if reason != "SIGTERM":  # not from a signal handler: a file handler's lock may be held
            to_log_files(log, line)

    def report(self) -> None:
        """Say ``reason`` if one was set (the wall-clock cap)."""
        if self.reason is not None:
            self.say(self.reason)

    def _on_sigterm(self, signum: int, frame: Any) -> None:
        if self.frames is not None:
            self.say("SIGTERM")
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)

    def __enter__(self) -> StopNotice:
        main = threading.current_thread() is threading.main_thread()
        if main and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
            self._previous = signal.signal(signal.SIGTERM, self._on_sigterm)
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        if exc_type is KeyboardInterrupt and self.frames is not None:
            self.say("Ctrl-C (SIGINT)")


class WallClock:
    """Training wall time: this process's, and the run's across resumes."""

    def __init__(self, before: float = 0.0) -> None:
        self.before = before
        self.start = time.perf_counter()

    def session(self) -> float:
        """Seconds since this process started training (what ``max_wall_seconds`` caps)."""
        return time.perf_counter() - self.start

    def total(self) -> float:
        """Seconds of the whole run, earlier processes included."""
        return self.before + self.session()


@dataclass
class Cadence:
    """Something done every ``every`` frames, next when the frames reach ``next_at``."""

    every: int
    next_at: int

    def due(self, frames: int, last: bool = False) -> bool:
        """Whether it is due at ``frames`` (always on the ``last`` batch); if so, ``next_at``
        moves on by whole ``every`` steps to past ``frames`` (points a batch jumped over are
        skipped, not made up)."""
        if frames < self.next_at and not last:
            return False
        self.next_at += self.every * max(1, math.ceil((frames - self.next_at + 1) / self.every))
        return True


@dataclass
class RunState:
    """What a checkpoint restores: the frames so far, the cadences, the latest evaluation and
    the wall time of the run's earlier processes."""

    frames: int
    evaluation: Cadence
    checkpointing: Cadence
    last_eval: dict[str, float]
    # Training wall time of the run's earlier processes (max_wall_seconds is per process).
    wall_seconds: float

    @classmethod
    def fresh(cls, trainer_cfg: TrainerConfig) -> RunState:
        return cls(
            frames=0,
            evaluation=Cadence(trainer_cfg.eval_every_frames, trainer_cfg.eval_every_frames),
            checkpointing=Cadence(
                trainer_cfg.checkpoint_every_frames, trainer_cfg.checkpoint_every_frames
            ),
            last_eval={},
            wall_seconds=0.0,
        )
