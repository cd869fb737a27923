"""How cost grows with the fleet and the field: ``python -m marl_uav.bench.sizes --cost``.

At every size of the grid (``ScenarioConfig.at_size``, as the sizing study):

- ``env``: env-steps/s of the native batched env at ``--cost-envs`` environments, random
  actions, ``step_and_maybe_reset`` (``marl_uav.bench.env.bench_native``), over
  ``--cost-seconds``;
- each method but the heuristics (the planner, a policy export): its ms per slot on one
  env, the wall time of its calls alone (``marl_uav.experiments.decision_cost.ms_per_slot``),
  over ``--cost-slots`` slots (``--planner-slots`` for the planner) after two warm-up slots.

Writes ``OUT/cost.csv`` (``what, n_uav, n_sn, value, unit, seconds_per_unit``: the time of
one env-step or one slot's decision, in seconds), ``OUT/cost_order.csv`` (the fitted order:
``log t = a + b log n_uav + c log n_sn``, least squares, ``fit_orders``) and
``OUT/cost.png``. One intra-op thread (``--threads``) by default: the numbers of one run
compare; the machine's load moves them all.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

COST_COLUMNS = ("what", "n_uav", "n_sn", "value", "unit", "seconds_per_unit")
ORDER_COLUMNS = ("what", "order_n_uav", "order_n_sn", "points", "machine", "threads")


def fit_order(x: Sequence[float], y: Sequence[float]) -> float:
    """Slope of ``log y`` against ``log x`` (least squares): ``y ~ x^slope``.

    Raises:
        ValueError: fewer than two distinct ``x`` or a value <= 0.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if (x <= 0).any() or (y <= 0).any():
        raise ValueError("fit_order needs positive values")
    if len(np.unique(x)) < 2:
        raise ValueError("fit_order needs two distinct x")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def fit_orders(
    n_uav: Sequence[float], n_sn: Sequence[float], y: Sequence[float]
) -> tuple[float, float]:
    """``(b, c)`` of ``log y = a + b log n_uav + c log n_sn`` (least squares); a size that
    does not vary gets order NaN (it is left out of the fit)."""
    u, s, y = (np.log(np.asarray(v, float)) for v in (n_uav, n_sn, y))
    columns, names = [np.ones_like(y)], []
    for name, v in (("n_uav", u), ("n_sn", s)):
        if np.ptp(v) > 0:
            columns.append(v)
            names.append(name)
    coef = np.linalg.lstsq(np.stack(columns, 1), y, rcond=None)[0]
    fitted = dict(zip(names, coef[1:], strict=True))
    return float(fitted.get("n_uav", np.nan)), float(fitted.get("n_sn", np.nan))


def run_cost(methods: Sequence[Any], base: Any, args: argparse.Namespace) -> list[dict]:
    """Time the env and every non-heuristic method at every size; write the CSVs, figure."""
    import torch

    from marl_uav.bench.env import bench_native
    from marl_uav.console.progress import progress_bar
    from marl_uav.experiments.decision_cost import ms_per_slot
    from marl_uav.experiments.research.size_methods import player
    from marl_uav.training.episodes import evaluation_policy

    timed = [m for m in methods if m.kind != "heuristic"]
    sizes = [(u, s) for s in args.n_sn for u in args.n_uav]
    rows: list[dict[str, Any]] = []
    bar = progress_bar(sizes, desc="cost", unit="size")
    for n_uav, n_sn in bar:
        scenario = base.at_size(n_uav, n_sn)
        rate = bench_native(scenario, args.cost_envs, args.cost_seconds, "cpu")
        value = rate["env_steps_per_s"]
        rows.append(_row(f"env_{args.cost_envs}", n_uav, n_sn, value, "env_steps_per_s", 1 / value))
        for method in timed:
            played, _ = player(method, scenario, args.seed)
            policy = evaluation_policy(played, scenario)
            slots = args.planner_slots if method.kind == "planner" else args.cost_slots
            ms_per_slot(policy, scenario, 2)  # first calls: allocation, lazy modules
            ms = ms_per_slot(policy, scenario, slots)
            rows.append(_row(method.name, n_uav, n_sn, ms, "ms_per_slot", ms / 1e3))
        bar.write(
            f"{n_uav:>2} UAVs {n_sn:>3} SNs  "
            + "  ".join(f"{r['what']} {r['value']:,.1f}" for r in rows[-1 - len(timed) :])
        )
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    _write(out / "cost.csv", COST_COLUMNS, rows)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    orders = []
    for what in dict.fromkeys(r["what"] for r in rows):
        mine = [r for r in rows if r["what"] == what]
        b, c = fit_orders(
            [r["n_uav"] for r in mine],
            [r["n_sn"] for r in mine],
            [r["seconds_per_unit"] for r in mine],
        )
        orders.append(
            {
                "what": what,
                "order_n_uav": b,
                "order_n_sn": c,
                "points": len(mine),
                "machine": machine,
                "threads": torch.get_num_threads(),
            }
        )
        print(f"[cost] {what}: time ~ n_uav^{b:.2f} n_sn^{c:.2f}")
    _write(out / "cost_order.csv", ORDER_COLUMNS, orders)
    if not args.no_plot:
        from marl_uav.experiments.research.size_figures import plot_cost

        plot_cost(rows, orders).savefig(out / "cost.png", dpi=110, bbox_inches="tight")
    return rows


def _row(what: str, n_uav: int, n_sn: int, value: float, unit: str, seconds: float) -> dict:
    return {
        "what": what,
        "n_uav": n_uav,
        "n_sn": n_sn,
        "value": value,
        "unit": unit,
        "seconds_per_unit": seconds,
    }


def _write(path: Path, columns: Sequence[str], rows: Sequence[dict]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})
