"""Tables in the docs written from the results data, by the function the block names.

A table of results in Markdown is a block whose opening line names its writer and the
writer's arguments, so the table is regenerated, never retyped::

    <!-- table:marl_uav.experiments.research.size_figures:markdown metric=energy_kj -->
    | method | SNs | 2 UAVs | ... |
    <!-- /table -->

The writer is ``MODULE:FUNCTION`` (a module of this package) called as
``FUNCTION(results, **args)`` with ``results`` the results folder and every ``KEY=VALUE``
argument as a string; it returns the Markdown between the two marker lines.
``refresh(text, results)`` rewrites every block (``python -m marl_uav.results.leaderboard``
does it for README.md and docs/*.md) and ``stale`` lists the blocks that differ.
:func:`csv_table` is a writer for a plain CSV selection.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Callable
from pathlib import Path

import pandas as pd

END = "<!-- /table -->"
BLOCK = re.compile(
    r"^<!-- table:(?P<writer>[\w.]+:\w+)(?P<args>(?: [\w.]+=\S*)*) -->\n(?P<body>.*?)^"
    + re.escape(END)
    + "$",
    re.S | re.M,
)


class TableError(ValueError):
    """A table block whose writer or arguments are wrong."""


def writer(name: str) -> Callable[..., str]:
    """The function ``MODULE:FUNCTION`` names (``MODULE`` inside ``marl_uav``)."""
    module, _, function = name.partition(":")
    if not module.startswith("marl_uav."):
        raise TableError(f"table:{name}: the writer must be a marl_uav module's function")
    try:
        found = getattr(importlib.import_module(module), function)
    except (ImportError, AttributeError) as error:
        raise TableError(f"table:{name}: no such function ({error})") from None
    return found


def _args(text: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in text.split())


def render(match: re.Match[str], results: Path) -> str:
    """One block written again: its opening line, the writer's table, the closing line."""
    name, args = match["writer"], _args(match["args"])
    try:
        body = writer(name)(results, **args).strip("\n")
    except TypeError as error:
        raise TableError(f"table:{name}: {error}") from None
    return f"<!-- table:{name}{match['args']} -->\n{body}\n{END}"


def refresh(text: str, results: Path) -> str:
    """``text`` with every table block written again from ``results``."""
    return BLOCK.sub(lambda m: render(m, results), text)


def stale(text: str, results: Path) -> list[str]:
    """The writers of the blocks in ``text`` whose table is not what the data gives."""
    return [m["writer"] for m in BLOCK.finditer(text) if render(m, results) != m[0]]


def _format(value: object, digits: int) -> str:
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def csv_table(
    results: Path,
    file: str,
    columns: str,
    digits: str = "2",
    where: str = "",
    headers: str = "",
) -> str:
    """A CSV's ``columns`` (comma-separated) for the rows ``where`` says (``COL:VALUE``,
    comma-separated, all must hold), in the file's order, floats at ``digits`` decimals.
    ``headers`` (comma-separated, ``_`` for a space) names the columns in the table.

    Raises:
        TableError: no such file or column, or no row matches.
    """
    path = results / file
    if not path.is_file():
        raise TableError(f"table csv_table: no file {file} under {results.name}/")
    frame = pd.read_csv(path)
    names = columns.split(",")
    conditions = [c.split(":", 1) for c in where.split(",") if c]
    missing = [c for c in names + [k for k, _ in conditions] if c not in frame.columns]
    if missing:
        raise TableError(f"table csv_table: {file} has no column {', '.join(missing)}")
    for column, value in conditions:
        frame = frame[frame[column].astype(str) == value]
    if frame.empty:
        raise TableError(f"table csv_table: no row of {file} has {where}")
    shown = [h.replace("_", " ") for h in headers.split(",")] if headers else names
    if len(shown) != len(names):
        raise TableError(f"table csv_table: {len(shown)} headers for {len(names)} columns")
    numeric = [pd.api.types.is_numeric_dtype(frame[c]) for c in names]
    lines = [
        "| " + " | ".join(shown) + " |",
        "|" + "|".join("---:" if n else "---" for n in numeric) + "|",
    ]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(_format(row[c], int(digits)) for c in names) + " |")
    return "\n".join(lines)
