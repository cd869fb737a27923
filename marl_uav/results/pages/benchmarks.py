"""Table writers and derived figures of docs/benchmarks.md.

The tables are written from the committed bench outputs under ``docs/results/bench`` (and
``docs/results/sizes``); the ratios and ranges its prose states are :func:`derived` from
them at each refresh (quoted as ``marl_uav.results.pages.benchmarks:derived#KEY``).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

import pandas as pd

from marl_uav.results.tables import TableError

# decision_cost.json's rows as the page names them.
POLICIES = {
    "mppi": "MPPI 256x30x3 (the planner's defaults)",
    "mppi_student": "MPPI 256x30x3 + student proposal",
    "mppi_64x30x1/mppi_16x30x1": "MPPI 64x30x1 / 16x30x1",
    "dagger_set": "DAgger set student (across layouts)",
    "dagger": "DAgger flat student",
    "chain_dagger/chain_finetune/chain_dagger2": "expert iteration's stages (set, issue 37)",
    "sac_tla": "SAC-TLA",
    "mappo": "MAPPO",
    "greedy": "greedy",
}
ONPOLICY = ("ppo", "mappo", "ippo", "mappo_set")
# issue 37's chain stages: one architecture, so their spread is the measurement's
CHAIN_ROWS = ("chain_dagger", "chain_finetune", "chain_dagger2")


def _read(results: Path, file: str) -> Any:
    path = results / file
    if not path.is_file():
        raise TableError(f"benchmarks: no file {file} under {results.name}/")
    return json.loads(path.read_text())


def _fmt(value: object, spec: str) -> str:
    """``value`` by the format ``spec``: ``s`` as is, a Python format spec, one ending in
    ``%`` for a fraction as ``N %``, ``SPEC_UNIT`` for ``N UNIT``; ``None`` is empty."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if spec == "s":
        return str(value)
    spec, _, unit = spec.partition("_")
    if spec.endswith("%"):
        spec, unit = spec[:-1], "%"
        value = float(value) * 100
    return f"{float(value):{spec}}" + (f" {unit}" if unit else "")


def _markdown(headers: list[str], align: str, rows: list[list[str]]) -> str:
    rule = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
    lines = ["| " + " | ".join(headers) + " |", rule]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def json_table(
    results: Path,
    file: str,
    columns: str,
    formats: str,
    headers: str,
    table: str = "rows",
    align: str = "",
) -> str:
    """The rows of ``file``'s object ``table`` (row name to its cells), in the file's order:
    ``columns`` (comma-separated) by ``formats`` (``/``-separated, as :func:`_fmt` reads
    them), under ``headers`` (comma-separated, ``_`` for a space, ``%2C`` for a comma,
    ``%5F`` for ``_``), aligned by ``align`` (``l``/``r`` per column; strings left and
    numbers right when empty).

    Raises:
        TableError: no such file, table or cell, or the arguments' lengths differ.
    """
    data = _read(results, file)
    rows = data.get(table) if isinstance(data, dict) else None
    if not isinstance(rows, dict):
        raise TableError(f"benchmarks json_table: {file} has no table {table!r}")
    names, specs = columns.split(","), formats.split("/")
    shown = [
        h.replace("_", " ").replace("%2C", ",").replace("%5F", "_") for h in headers.split(",")
    ]
    if not len(names) == len(specs) == len(shown) or (align and len(align) != len(names)):
        raise TableError("benchmarks json_table: columns, formats, headers, align differ")
    body = []
    for key, row in rows.items():
        missing = [c for c in names if c not in row]
        if missing:
            raise TableError(f"benchmarks json_table: {file} row {key} has no {missing}")
        body.append([_fmt(row[c], s) for c, s in zip(names, specs, strict=True)])
    align = align or "".join("l" if s == "s" else "r" for s in specs)
    return _markdown(shown, align, body)


def _runs(data: dict[str, Any], mode: str) -> dict[str, dict[str, float]]:
    """The algorithms' records of one mode of a ``bench.throughput`` JSON."""
    if mode == "eager":
        return data["eager"]
    return {k: v for k, v in data.items() if isinstance(v, dict) and k != "eager"}


def update_cost(results: Path, file: str, flops: str = "yes") -> str:
    """The update cost table of a ``marl_uav.bench.throughput --json`` file: per algorithm
    and mode (eager, then compiled) the update's time, its multiple of SAC's in the same
    mode, GFLOP per update (when ``flops`` is ``yes``), the achieved rate, its fraction of
    the matmul rate and the compiled step's compile time."""
    data = _read(results, file)
    headers = ["algorithm", "mode", "update (ms)", "x SAC"]
    headers += ["GFLOP / update"] * (flops == "yes")
    headers += ["GFLOP/s", "of matmul rate", "compile (s)"]
    rows = []
    for mode in ("eager", "compiled"):
        runs = _runs(data, mode)
        for name, run in runs.items():
            row = [name, mode, f"{run['update_ms']:.1f}"]
            row.append(f"{run['update_ms'] / runs['sac']['update_ms']:.2f}")
            row += [f"{run['gflops']:.3f}"] * (flops == "yes")
            row += [f"{run['achieved_gflops_per_s']:.1f}", _fmt(run["peak_fraction"], ".1f%")]
            row.append(f"{run['warmup_s']:.0f}" if mode == "compiled" else "")
            rows.append(row)
    return _markdown(headers, "ll" + "r" * (len(headers) - 2), rows)


def decision_cost(results: Path, rows: str = ",".join(POLICIES)) -> str:
    """The ms per slot of ``bench/decision_cost.json``'s ``rows`` (comma-separated; ``a/b``
    for two in one row): from 100 ms on to the ms, below it to a tenth."""
    cost = _read(results, "bench/decision_cost.json")["ms_per_slot"]
    body = []
    for row in rows.split(","):
        try:
            values = [cost[name] for name in row.split("/")]
        except KeyError as error:
            raise TableError(f"benchmarks decision_cost: no row {error}") from None
        shown = " / ".join(f"{v:,.0f}" if v >= 100 else f"{v:.1f}" for v in values)
        body.append([POLICIES.get(row, row), shown])
    return _markdown(["policy", "ms / slot"], "ll", body)


def cost_grid(results: Path, what: str, digits: str = "1") -> str:
    """One ``what`` of ``sizes/cost.csv`` as SNs by UAVs (at ``digits`` decimals, thousands
    separated), under a line naming its unit and the fitted order of ``sizes/cost_order.csv``."""
    cost = pd.read_csv(results / "sizes" / "cost.csv")
    cost = cost[cost["what"] == what]
    order = pd.read_csv(results / "sizes" / "cost_order.csv").set_index("what")
    if cost.empty or what not in order.index:
        raise TableError(f"benchmarks cost_grid: no {what} in sizes/cost.csv")
    grid = cost.pivot(index="n_sn", columns="n_uav", values="value")
    unit = {"env_steps_per_s": "env steps per s", "ms_per_slot": "ms per slot"}
    b, c = order.loc[what, "order_n_uav"], order.loc[what, "order_n_sn"]
    title = f"{what} ({unit[cost['unit'].iloc[0]]}); fitted time ~ n_uav^{b:.2f} n_sn^{c:.2f}"
    body = [[str(n_sn)] + [f"{v:,.{int(digits)}f}" for v in grid.loc[n_sn]] for n_sn in grid.index]
    table = _markdown(
        ["SNs"] + [f"{n} UAVs" for n in grid.columns], "r" * (1 + grid.shape[1]), body
    )
    return f"{title}\n\n{table}"


def onpolicy(results: Path, target: str = "5000", bold: str = "2") -> str:
    """``bench/onpolicy.json`` per thread count and setting: batch shape, training
    frames/s (bold at ``bold`` threads where it passes ``target``), each part's share, the
    update's GFLOP/s and its fraction of the matmul rate."""
    data = _read(results, "bench/onpolicy.json")
    threads = sorted(data["matmul_gflops"], key=int)
    body = []
    for t in threads:
        for name in ONPOLICY:
            run = data[name][t]
            fps = f"{run['train_fps']:,.0f}"
            if t == bold and run["train_fps"] >= float(target):
                fps = f"**{fps}**"
            slots = run["frames_per_batch"] // run["num_envs"]
            body.append(
                [name, t, f"{run['num_envs']:,} x {slots}"]
                + [f"{run['ppo_epochs']} x {run['minibatch_size']:,}", fps]
                + [_fmt(run[f"{p}_share"], ".0f%") for p in ("collect", "gae", "update")]
                + [f"{run['update_gflops_per_s']:.1f}", _fmt(run["peak_fraction"], ".0f%")]
            )
    headers = ["setting", "threads", "envs x slots", "epochs x minibatch", "train frames/s"]
    headers += ["collection", "GAE", "update", "update GFLOP/s", "of matmul rate"]
    return _markdown(headers, "lrllrrrrrr", body)


def _gemm_ceiling(results: Path) -> dict[str, dict[str, float]]:
    """Per algorithm, over both runs of ``bench/gemm_ceiling_1thread.txt``, the lowest and
    highest rate of its matmuls alone (per cent of the matmul rate) and their share of
    the eager step (per cent)."""
    path = results / "bench" / "gemm_ceiling_1thread.txt"
    if not path.is_file():
        raise TableError(f"benchmarks: no file {path.name} under {results.name}/bench/")
    found: dict[str, list[tuple[float, float]]] = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 11 or cells[1] != "eager":
            continue
        update, gemm, rate = float(cells[2]), float(cells[7]), float(cells[8].rstrip(" %"))
        found.setdefault(cells[0], []).append((rate, 100 * gemm / update))
    return {
        name: {
            "rate_low_pct": min(r for r, _ in runs),
            "rate_high_pct": max(r for r, _ in runs),
            "share_low_pct": min(s for _, s in runs),
            "share_high_pct": max(s for _, s in runs),
        }
        for name, runs in found.items()
    }


def _ratio(runs: dict[str, Any], a: str, b: str) -> float:
    return runs[a]["update_ms"] / runs[b]["update_ms"]


def derived(results: Path) -> dict[str, Any]:
    """The ratios, ranges, shares and conversions the page's prose states, from the committed
    data (``bench/shares.json`` holds the shares whose page was their only record)."""
    one, two = (
        _read(results, "bench/train_1thread.json"),
        _read(results, "bench/train_2threads.json"),
    )
    out: dict[str, Any] = {
        "compile_speedup": {
            f"{name}_{t}": data["eager"][name]["update_ms"] / data[name]["update_ms"]
            for t, data in (("1thread", one), ("2threads", two))
            for name in data["eager"]
        },
        "x_sac": {
            f"{name}_{mode}": _ratio(_runs(one, mode), name, "sac")
            for mode in ("eager", "compiled")
            for name in one["eager"]
        },
        "percent_of_matmul": {
            f"{name}_{mode}_{t}": 100 * _runs(data, mode)[name]["peak_fraction"]
            for t, data in (("1thread", one), ("2threads", two))
            for mode in ("eager", "compiled")
            for name in data["eager"]
        },
        "replay_gib_per_million": one["eager"]["sac"]["bytes_per_agent_transition"] * 1e6 / 2**30,
    }
    out["gemm_ceiling"] = _gemm_ceiling(results)
    env = _read(results, "bench/env_throughput.json")
    out["env_run_gap_pct"] = {
        name: 100 * abs(1 - env["rows"][name]["env_steps_per_s"] / earlier)
        for name, earlier in env["earlier_run"].items()
    }
    enc = _read(results, "bench/set_encoder_1thread.json")
    out["set_encoder"] = {
        f"x_flat_{mode}": _ratio(_runs(enc, mode), "sac_tla_set", "sac_tla")
        for mode in ("eager", "compiled")
    }
    # The set encoder against the flat one, repeats in turn in one run (--repeats) and the
    # two earlier single runs: the spread says how far one measurement is from the target.
    rep = _read(results, "bench/set_encoder_repeats.json")
    turns = rep["repeats"]["eager"]["x_sac_tla"]["sac_tla_set"]
    every = [*turns, *(r["x_sac_tla"] for r in rep["earlier_runs"])]
    out["set_encoder_repeats"] = {
        "median": statistics.median(turns),
        "low": min(every),
        "high": max(every),
        "at_most_2x": sum(x <= 2 for x in every),
        "runs": len(every),
    }
    ev = _read(results, "bench/eval_path.json")
    ratios = [r["ratio"] for run in ("first", "second") for r in ev[run].values()]
    extra = [r["env_s"] - r["old_s"] for r in ev["first"].values()]
    stack = ev["stack"]
    out["eval_path"] = {
        "ratio_low": min(ratios),
        "ratio_high": max(ratios),
        "extra_s_low": min(extra),
        "extra_s_high": max(extra),
        "floor_ms": stack["rollout"]["ms_per_slot"] - stack["simulator"]["ms_per_slot"],
    }
    lab = _read(results, "bench/labeller.json")["rows"]
    gain = [max(r["chunk_16"], r["chunk_64"]) / r["chunk_1"] for r in lab.values()]
    teach = _read(results, "dagger/teacher_labels/flat_seed0.json")["rows"]
    out["labeller"] = {
        "batching_low": min(gain),
        "batching_high": max(gain),
        "student_aoi": {r["teacher"]: r["time_avg_aoi"] for r in teach},
    }
    b256 = _read(results, "bench/train_batch256.json")["learning_runs"]
    norm = _read(results, "bench/shares.json")["layer_norm"]
    out["batch256"] = {
        "compiled_frames_per_minute_gain": b256["eager_minutes"] / b256["compiled_minutes"],
        "layer_norm_cost_pct": 100 * (norm["update_ms_with"] / norm["update_ms_without"] - 1),
    }
    slot = _read(results, "bench/decision_cost.json")["ms_per_slot"]
    out["decision_cost"] = {
        "planner_x_set_student": slot["mppi"] / slot["dagger_set"],
        "planner_student_x_set_student": slot["mppi_student"] / slot["dagger_set"],
        "planner_x_chain_students_low": slot["mppi"] / max(slot[c] for c in CHAIN_ROWS),
        "planner_x_chain_students_high": slot["mppi"] / min(slot[c] for c in CHAIN_ROWS),
        "static_pct_of_set_student": 100 * slot["static"] / slot["dagger_set"],
    }
    cpu = _read(results, "bench/onpolicy_cpu.json")["rows"]
    pol = _read(results, "bench/onpolicy.json")
    out["onpolicy"] = {
        "set_x_flat_update": cpu["mappo_set"]["update_s"] / cpu["mappo"]["update_s"],
        "hours_per_10m": {n: 1e7 / pol[n]["2"]["train_fps"] / 3600 for n in ONPOLICY},
        "minutes_per_10m": {n: 1e7 / pol[n]["2"]["train_fps"] / 60 for n in ONPOLICY},
        "x_ppo": {n: pol[n]["2"]["train_fps"] / pol["ppo"]["2"]["train_fps"] for n in ONPOLICY},
        "set_peak_low_pct": 100 * min(r["peak_fraction"] for r in pol["mappo_set"].values()),
        "set_peak_high_pct": 100 * max(r["peak_fraction"] for r in pol["mappo_set"].values()),
    }
    last = pd.read_csv(results / "onpolicy/runs/mappo_set_seed1/metrics.csv").iloc[-1]
    out["mappo_set_seed1"] = {
        "frames": float(last["frames"]),
        "frames_per_s": float(last["frames"] / last["wall_seconds"]),
        "hours": float(last["wall_seconds"] / 3600),
    }
    return out
