"""The sizing study: AoI and energy of every method over a grid of fleet and field sizes.

    python -m marl_uav.bench.sizes [--methods greedy static mppi dagger_set_layouts]
        [--policy NAME_OR_PATH ...] [--n-uav 2 3 4 6 8] [--n-sn 30 60 100 200]
        [--episodes 16] [--seed 999] [--planner 16x30x1] [--override scenario.KEY=VALUE ...]
        [--out docs/results/sizes] [--cost] [--threads 1]

Every size is ``make_scenario("paper", **overrides).at_size(n_uav, n_sn)``: its field by
``scenario.area_rule`` (``density`` by default: the side ``400 m * sqrt(n_sn / 60)``, so the
paper's SN density holds and 200 SNs get 730 m) and a new SN layout drawn at every reset.
Each cell runs its ``--episodes`` held-out episodes side by side in one batched env seeded
with ``--seed`` (``marl_uav.training.episodes.evaluate``): the same seed and episode count
give the same UAV starts and SN layouts to every method at that size.

Methods (``--methods``, then ``--policy``): a heuristic (``greedy``, ``static``, ``random``);
``mppi`` (the privileged planner at ``--planner`` ``KxHxI``: samples, horizon, iterations;
its row is ``mppi_KxHxI``); or a policy export or checkpoint (a name under
``docs/results/policies/`` such as ``dagger_set_layouts``, or a path), which must be
size-free to play at sizes it did not train at. A learned policy's row at a size not in its
``trained_sizes`` (``marl_uav.training.checkpoint.policy_sizes``) is ``zero_shot``.

Writes ``OUT/sizes.csv`` (one row per method, size and ``beamforming`` mode; ``COLUMNS``)
after every cell, and skips the cells already there, so a cut-off run resumes; then
``OUT/sizes.png`` (``size_figures.plot_sizes``). ``--cost`` times instead
(``size_cost``): ``OUT/cost.csv``, ``OUT/cost_order.csv`` and ``OUT/cost.png``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl_uav.experiments.research.size_methods import Method, player, resolve_methods

DEFAULT_OUT = Path("docs/results/sizes")
N_UAV = (2, 3, 4, 6, 8)
N_SN = (30, 60, 100, 200)
METHODS = ("greedy", "static", "mppi", "dagger_set_layouts")
METRICS = ("time_avg_aoi", "energy_kj", "return_mean")
# A cell's identity: resuming skips a row with these values.
KEY = ("method", "n_uav", "n_sn", "beamforming")
COLUMNS = (
    *KEY,
    "area_size",
    "episode_length",
    "zero_shot",
    "episodes",
    "seed",
    *(f"{m}{s}" for m in METRICS for s in ("", "_std", "_ci95")),
    "q_fraction",
    "coverage",
    "seconds",
)
# The size keys the grid sets; an override may not.
GRID_KEYS = ("n_uav", "n_sn", "n_uav_choices", "n_sn_choices", "resample_sns")


def positive_int(text: str) -> int:
    """An integer >= 1 (argparse ``type``: its error names the option)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def planner_budget(text: str) -> tuple[int, int, int]:
    """``KxHxI`` (samples, horizon, iterations), e.g. ``16x30x1``."""
    parts = text.lower().split("x")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"must be KxHxI (e.g. 16x30x1), got {text!r}")
    return tuple(positive_int(p) for p in parts)  # type: ignore[return-value]


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``scenario.KEY=VALUE`` strings as ``{KEY: value}`` (values read as YAML).

    Raises:
        ValueError: not ``scenario.KEY=VALUE``, an unknown key, or a key the grid sets.
    """
    import yaml

    from marl_uav.core.config import SCENARIO_KEYS

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.startswith("scenario."):
            raise ValueError(f"--override must be scenario.KEY=VALUE, got {item!r}")
        key = key.removeprefix("scenario.")
        if key not in SCENARIO_KEYS:
            raise ValueError(f"--override: unknown key scenario.{key} (one of {SCENARIO_KEYS})")
        if key in GRID_KEYS:
            raise ValueError(f"--override: scenario.{key} is set by the grid (--n-uav, --n-sn)")
        out[key] = yaml.safe_load(value)
    return out


def interval95(std: float, k: int) -> float:
    """Half-width of the 95 % Student-t interval of a mean of ``k`` values (NaN for one)."""
    if k < 2:
        return math.nan
    from scipy import stats

    return float(stats.t.ppf(0.975, k - 1) * std / math.sqrt(k))


def score_cell(method: Method, scenario: Any, episodes: int, seed: int) -> dict[str, Any]:
    """One CSV row: ``method`` over ``episodes`` episodes of ``scenario`` from ``seed``."""
    from marl_uav.training.episodes import evaluate

    played, zero_shot = player(method, scenario, seed)
    start = time.perf_counter()
    metrics = evaluate(played, scenario, episodes=episodes, seed=seed)
    row: dict[str, Any] = {
        "method": method.name,
        "n_uav": scenario.n_uav,
        "n_sn": scenario.n_sn,
        "beamforming": scenario.beamforming,
        "area_size": round(scenario.area_size, 3),
        "episode_length": scenario.episode_length,
        "zero_shot": zero_shot,
        "episodes": episodes,
        "seed": seed,
    }
    for name in METRICS:
        std = metrics[f"{name}_std"]
        row.update({name: metrics[name], f"{name}_std": std})
        row[f"{name}_ci95"] = interval95(std, episodes)
    row.update(q_fraction=metrics["q_fraction"], coverage=metrics["coverage"])
    row["seconds"] = round(time.perf_counter() - start, 2)
    return row


def cell_key(row: dict[str, Any]) -> tuple[str, ...]:
    """A row's ``KEY`` values, as the CSV holds them (strings)."""
    return tuple(str(row[k]) for k in KEY)


def planned_key(method: Method, scenario: Any) -> tuple[str, ...]:
    """The ``KEY`` of the row ``method`` at ``scenario`` would write."""
    return cell_key(
        {
            "method": method.name,
            "n_uav": scenario.n_uav,
            "n_sn": scenario.n_sn,
            "beamforming": scenario.beamforming,
        }
    )


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a sizes CSV (strings), or none."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def write_rows(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write ``rows`` (sorted by method, then size) to ``path`` with ``COLUMNS``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    order = sorted(rows, key=lambda r: (str(r["method"]), int(r["n_sn"]), int(r["n_uav"])))
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in order:
            writer.writerow({k: _cell(row.get(k, "")) for k in COLUMNS})
    tmp.replace(path)


def _cell(value: Any) -> Any:
    return f"{value:.6g}" if isinstance(value, float) else value


def run_grid(
    methods: Sequence[Method],
    base: Any,
    n_uav: Sequence[int],
    n_sn: Sequence[int],
    episodes: int,
    seed: int,
    out: Path,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Score every method at every size not already in ``out/sizes.csv``; returns all rows.

    Args:
        methods: from ``resolve_methods``.
        base: the scenario whose ``at_size`` makes each size.
        n_uav: fleet sizes.
        n_sn: field sizes.
        episodes: episodes per cell.
        seed: their seed.
        out: the output folder.
        progress: a bar over the cells (on a terminal only).
    """
    from marl_uav.console.progress import progress_bar

    path = out / "sizes.csv"
    rows = read_rows(path)
    done = {cell_key(r) for r in rows}
    cells = [(m, base.at_size(u, s)) for m in methods for s in n_sn for u in n_uav]
    todo = [(m, sc) for m, sc in cells if planned_key(m, sc) not in done]
    if len(todo) < len(cells):
        print(f"[sizes] {len(cells) - len(todo)} of {len(cells)} cells already in {path}")
    bar = progress_bar(todo, enabled=progress, desc="sizes", unit="cell")
    for method, scenario in bar:
        bar.set_postfix_str(f"{method.name} {scenario.n_uav}x{scenario.n_sn}")
        try:
            row = score_cell(method, scenario, episodes, seed)
        except ValueError as error:  # a fixed-size policy at another size
            print(f"[sizes] skipped {method.name} at {scenario.n_uav}x{scenario.n_sn}: {error}")
            continue
        rows.append(row)
        write_rows(path, rows)
        bar.write(
            f"{row['method']:<22} {row['n_uav']:>2} UAVs {row['n_sn']:>3} SNs  "
            f"AoI {row['time_avg_aoi']:7.2f}  energy {row['energy_kj']:7.2f} kJ  "
            f"{'zero-shot ' if row['zero_shot'] else ''}({row['seconds']} s)"
        )
    return rows


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.bench.sizes", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument(
        "--policy", action="append", default=[], help="an extra export or checkpoint (repeat)"
    )
    parser.add_argument("--n-uav", nargs="+", type=positive_int, default=list(N_UAV))
    parser.add_argument("--n-sn", nargs="+", type=positive_int, default=list(N_SN))
    parser.add_argument("--episodes", type=positive_int, default=16)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument("--planner", type=planner_budget, default=(16, 30, 1))
    parser.add_argument("--override", action="append", default=[], help="scenario.KEY=VALUE")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--threads", type=positive_int, default=1)
    parser.add_argument("--no-plot", action="store_true")
    parser.add_argument("--cost", action="store_true", help="time the env and the policies")
    parser.add_argument("--cost-envs", type=positive_int, default=4096)
    parser.add_argument("--cost-seconds", type=float, default=2.0)
    parser.add_argument("--cost-slots", type=positive_int, default=20)
    parser.add_argument("--planner-slots", type=positive_int, default=3)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        overrides = parse_overrides(args.override)
        methods = resolve_methods([*args.methods, *args.policy], args.planner)
    except ValueError as error:
        parser.error(str(error))
    if not methods:
        parser.error("--methods: name at least one method")

    import torch

    from marl_uav.core.config import make_scenario

    torch.set_num_threads(args.threads)
    try:
        base = make_scenario("paper", **overrides)
    except (KeyError, ValueError) as error:
        parser.error(f"--override: {error}")
    if args.cost:
        from marl_uav.experiments.research.size_cost import run_cost

        run_cost(methods, base, args)
        return 0
    rows = run_grid(methods, base, args.n_uav, args.n_sn, args.episodes, args.seed, args.out)
    if not args.no_plot and rows:
        from marl_uav.experiments.research.size_figures import plot_sizes

        plot_sizes(rows).savefig(args.out / "sizes.png", dpi=110, bbox_inches="tight")
    print(f"[sizes] {len(rows)} rows in {args.out / 'sizes.csv'}")
    repo = Path(__file__).resolve().parents[3]
    if args.out.resolve() == repo / DEFAULT_OUT:
        import subprocess

        # The committed study: docs/sizing.md's tables and quotes follow the new rows (the
        # results layer's command, run as a process: this layer does not import it).
        page = ["-m", "marl_uav.results.quotes", "docs/sizing.md"]
        subprocess.run([sys.executable, *page], cwd=repo, check=True)
        print("[sizes] rewrote docs/sizing.md's tables and quotes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
