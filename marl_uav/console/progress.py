"""What the long steps print: progress bars, and TorchRL's log lines in plain text.

A bar is drawn only where someone is watching: when its caller asks for it (the apps'
``progress`` options, on by default) and stderr, where tqdm writes, is a terminal. Logs,
CI, pipes and notebook kernels get no bar and no carriage-return noise, and no ANSI colour
codes from TorchRL's console log (``plain_torchrl_log``).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any


def on_a_terminal() -> bool:
    """Whether stderr is a terminal (tqdm's stream)."""
    stream = sys.stderr
    return stream is not None and hasattr(stream, "isatty") and stream.isatty()


def progress_bar(iterable: Iterable[Any] | None = None, *, enabled: bool = True, **kwargs: Any):
    """A ``tqdm`` bar, disabled unless ``enabled`` and stderr is a terminal.

    Args:
        iterable: what to iterate over (``None``: update the bar by hand).
        enabled: the caller's ``progress`` option.
        **kwargs: passed to ``tqdm`` (``total``, ``desc``, ``unit``, ...).

    Returns:
        The ``tqdm`` object; a disabled one iterates and updates as usual, drawing nothing.
    """
    from tqdm import tqdm

    kwargs.setdefault("dynamic_ncols", True)
    return tqdm(iterable, disable=not (enabled and on_a_terminal()), **kwargs)


def plain_torchrl_log() -> None:
    """TorchRL's console handler colours its prefix with ANSI codes, which show raw in a log
    file or CI: give it a plain format where its stream is not a terminal.

    Call it after importing TorchRL (which installs the handler).
    """
    for handler in logging.getLogger("torchrl").handlers:
        stream = getattr(handler, "stream", None)
        if stream is not None and not (hasattr(stream, "isatty") and stream.isatty()):
            handler.setFormatter(
                logging.Formatter("%(asctime)s [%(name)s][%(levelname)s] %(message)s")
            )


@contextmanager
def torchrl_to_log_files() -> Iterator[None]:
    """TorchRL's log lines also into the root logger's files while the block runs (Hydra's
    ``<app>.log``): TorchRL's logger does not propagate to the root, so the run's log file
    would lack them. Removed afterwards: the next Hydra job closes those files."""
    torchrl = logging.getLogger("torchrl")
    files = [
        h
        for h in logging.getLogger().handlers
        if isinstance(h, logging.FileHandler) and h not in torchrl.handlers
    ]
    for handler in files:
        torchrl.addHandler(handler)
    try:
        yield
    finally:
        for handler in files:
            torchrl.removeHandler(handler)


def to_log_files(logger: logging.Logger, message: str) -> None:
    """``message`` into the root logger's files only (Hydra's ``<app>.log``), for a line
    already printed on the console another way."""
    record = logger.makeRecord(logger.name, logging.INFO, "", 0, message, None, None)
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)
