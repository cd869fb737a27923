"""Start-up time of the command line, each command in a fresh interpreter.

    python -m marl_uav.bench.startup [--repeats 5] [--json OUT]

Times ``import marl_uav``, ``python -m marl_uav.train --help`` (answered by
``marl_uav.console.cli`` before torch is imported), ``import torch`` for scale, and what a training
run imports before its first step (``marl_uav.training.trainer``). Each command runs
``--repeats`` times; the table shows the best and the median wall time. It also lists which
heavy packages each command imported (``torch``, ``torchrl``, ``tensordict``, ``pettingzoo``,
``gymnasium``, ``matplotlib``), so an import that creeps back shows.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

HEAVY = ("torch", "torchrl", "tensordict", "pettingzoo", "gymnasium", "matplotlib")
_HELP = (
    "import sys; sys.argv = ['marl_uav.train', '--help']; import marl_uav.train; "
    "marl_uav.experiments.train.main()"
)
# name: (the command timed, after ``python``; the code whose imports are listed)
COMMANDS: dict[str, tuple[list[str], str]] = {
    "import marl_uav": (["-c", "import marl_uav"], "import marl_uav"),
    "python -m marl_uav.train --help": (["-m", "marl_uav.train", "--help"], _HELP),
    "import torch": (["-c", "import torch"], "import torch"),
    "import marl_uav.training.trainer": (
        ["-c", "import marl_uav.training.trainer"],
        "import marl_uav.training.trainer",
    ),
}


def heavy_imports(code: str) -> list[str]:
    """The packages of ``HEAVY`` that ``python -c code`` leaves imported."""
    report = f"print('HEAVY:' + ','.join(m for m in {HEAVY!r} if m in sys.modules))"
    proc = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys\n{report}"],
        capture_output=True,
        text=True,
        check=True,
    )
    line = [x for x in proc.stdout.splitlines() if x.startswith("HEAVY:")][-1]
    return [m for m in line.removeprefix("HEAVY:").split(",") if m]


def time_command(args: list[str], repeats: int) -> dict[str, float]:
    """Best and median wall seconds of ``python *args`` over ``repeats`` fresh runs."""
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], capture_output=True, check=True)
        seconds.append(time.perf_counter() - start)
    return {"best_s": min(seconds), "median_s": statistics.median(seconds), "repeats": repeats}


def main(argv: Sequence[str] | None = None) -> dict[str, dict[str, object]]:
    """Time the commands, print the table and return ``{command: {best_s, median_s,
    repeats, imports}}``."""
    parser = argparse.ArgumentParser(prog="python -m marl_uav.bench.startup", description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="runs of each command")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument(
        "--only", default=None, help="comma-separated commands of the table (default: all)"
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats}")
    names = list(COMMANDS) if args.only is None else args.only.split(",")
    unknown = sorted(set(names) - set(COMMANDS))
    if unknown:
        raise ValueError(f"unknown --only {unknown}; allowed: {list(COMMANDS)}")
    results = {
        name: {
            **time_command(COMMANDS[name][0], args.repeats),
            "imports": heavy_imports(COMMANDS[name][1]),
        }
        for name in names
    }
    print(f"{'command':<36} {'best s':>7} {'median s':>9}  heavy imports")
    for name, row in results.items():
        heavy = ", ".join(row["imports"]) or "none"
        print(f"{name:<36} {row['best_s']:>7.2f} {row['median_s']:>9.2f}  {heavy}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
