"""Rank the settings of a tuning sweep: ``python -m marl_uav.results.tuning SWEEP_DIR [...]``.

A setting is what its runs' configs set differently from the sweep's other runs (found by
comparing the flattened ``config.yaml`` files, so the table names exactly what was tuned).
Its score is the mean, over its seeds, of each run's last ``--last`` periodic evaluations
(``metrics.csv``: the trainer's evaluation seed). The held-out final evaluation
(``evaluation.json``) is shown beside it but never ranks: choosing on the held-out episodes
would leak them into the comparison they are reserved for.

    python -m marl_uav.results.tuning multirun/ppo_tuning/stage1 multirun/ppo_tuning/stage2
    python -m marl_uav.results.tuning SWEEP --metric return_mean --last 5     # higher is better
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from marl_uav.results.runs import Run, find_runs
from marl_uav.training.metrics import METRICS as METRIC_TABLE
from marl_uav.training.metrics import lower_is_better

METRIC_NAMES = {m.name for m in METRIC_TABLE}

# Config keys that differ between runs without being a setting.
IGNORED = ("seed", "resume", "trainer.progress")


def flatten(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"algorithm.lr": 3e-4, ...}`` from a nested config (lists kept as values)."""
    out: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = tuple(value) if isinstance(value, list) else value
    return out


def varied_keys(runs: Sequence[Run]) -> list[str]:
    """Config keys whose values differ between ``runs`` (sorted), seeds left out."""
    flat = [flatten(run.config) for run in runs]
    keys = sorted(set().union(*flat)) if flat else []
    return [k for k in keys if k not in IGNORED and len({repr(f.get(k)) for f in flat}) > 1]


def score(run: Run, metric: str, last: int) -> float:
    """Mean of the run's last ``last`` periodic evaluations of ``metric`` (NaN without)."""
    if metric not in run.metrics or not len(run.metrics):
        return math.nan
    return float(run.metrics[metric].dropna().tail(last).mean())


def rank_settings(runs: Sequence[Run], metric: str = "time_avg_aoi", last: int = 3) -> pd.DataFrame:
    """One row per setting, best first: its varied keys, seeds, mean frames, ``score``
    (mean over seeds of ``score(run)``), its spread over seeds, and ``held_out`` (the mean
    final evaluation, for information only).

    Raises:
        ValueError: no runs, or ``last < 1``.
    """
    if not runs:
        raise ValueError("no runs to rank")
    if last < 1:
        raise ValueError(f"last must be >= 1, got {last}")
    keys = varied_keys(runs)
    rows: dict[tuple, dict[str, Any]] = {}
    for run in runs:
        flat = flatten(run.config)
        setting = tuple(repr(flat.get(k)) for k in keys)
        row = rows.setdefault(
            setting, {**{k: flat.get(k) for k in keys}, "_scores": [], "_held": [], "_fr": []}
        )
        row["_scores"].append(score(run, metric, last))
        row["_held"].append(float(run.evaluation.get(metric, math.nan)))
        row["_fr"].append(float(run.metrics["frames"].max()) if "frames" in run.metrics else 0.0)
    table = []
    for row in rows.values():
        scores = pd.Series(row.pop("_scores"))
        held = pd.Series(row.pop("_held"))
        frames = row.pop("_fr")
        table.append(
            {
                **row,
                "seeds": len(scores),
                "frames": sum(frames) / len(frames),
                "score": scores.mean(),
                "score_std": scores.std(ddof=1) if len(scores) > 1 else 0.0,
                "held_out": held.mean(),
            }
        )
    frame = pd.DataFrame(table)
    ascending = metric not in METRIC_NAMES or lower_is_better(metric)  # a loss: lower
    return frame.sort_values("score", ascending=ascending, na_position="last").reset_index(
        drop=True
    )


def markdown(table: pd.DataFrame, metric: str, last: int) -> str:
    """The ranking as a Markdown table."""
    columns = list(table.columns)
    head = [*columns[:-5], "seeds", "frames", f"{metric}, last {last} evals", "held-out"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i in range(len(table)):
        row = {c: table.at[i, c] for c in columns}  # per cell: a row Series would upcast ints
        cells = [str(row[c]) for c in columns[:-5]]
        spread = f" +- {row['score_std']:.2f}" if row["seeds"] > 1 else ""
        cells += [
            str(int(row["seeds"])),
            f"{row['frames']:,.0f}",
            f"{row['score']:.2f}{spread}",
            f"{row['held_out']:.2f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path, help="multirun folders or run dirs")
    parser.add_argument("--metric", default="time_avg_aoi")
    parser.add_argument("--last", type=int, default=3, help="periodic evaluations averaged")
    args = parser.parse_args(argv)
    notes: list[str] = []
    runs = [run for sweep in args.sweeps for run in find_runs(sweep, notes)]
    table = rank_settings(runs, args.metric, args.last)
    print(markdown(table, args.metric, args.last))
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    return table


if __name__ == "__main__":
    main()
