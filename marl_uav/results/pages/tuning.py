"""Table writers and derived figures of docs/tuning.md (the learning check and tuning journal).

The table blocks name :func:`learning_check`, :func:`tuning_history` and :func:`ppo_stage`.
The page's prose quotes the derived figures (differences, spreads, ratios) from
:func:`check_figures` and :func:`ppo_figures`, computed from the same data at each refresh
(quoted as ``marl_uav.results.pages.tuning:check_figures#KEY``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from marl_uav.results.runs import Run, find_runs
from marl_uav.results.tuning import flatten, score

CHECK = "learning_check"
SEEDS = ("seed0", "seed1", "seed2")
HEURISTICS = (("greedy", "greedy"), ("static", "static"), ("random", "random (for scale)"))
METRIC = "time_avg_aoi"
SHOWN = ("time_avg_aoi", "energy_kj", "q_fraction", "coverage", "return_mean")
LAST = 3  # periodic evaluations a PPO tuning run is scored on


def _check(results: Path, folder: str) -> dict[str, dict[str, float]]:
    """The ``results`` of ``folder/learning_check.json``, by method."""
    return json.loads((results / folder / "learning_check.json").read_text())["results"]


def _heuristics(results: Path) -> dict[str, dict[str, float]]:
    """The heuristics' scores, the same in every seed's check (same held-out episodes).

    Raises:
        ValueError: two seeds' checks disagree on a heuristic.
    """
    checks = [_check(results, f"{CHECK}/{s}") for s in SEEDS]
    for name, _ in HEURISTICS:
        if any(c[name][METRIC] != checks[0][name][METRIC] for c in checks):
            raise ValueError(f"learning checks disagree on {name}")
    return checks[0]


def _row(label: str, aoi: str, r: dict[str, float]) -> str:
    cells = [label, aoi, f"{r['energy_kj']:.1f}", f"{r['q_fraction']:.3f}"]
    cells += [f"{r['coverage']:.3f}", f"{r['return_mean']:.1f}"]
    return "| " + " | ".join(cells) + " |"


def learning_check(results: Path) -> str:
    """The learning check's table: each seed's SAC-TLA, their mean (+- the s.e. over seeds)
    and the heuristics, on the 256 held-out episodes; an AoI below greedy's in bold."""
    heuristics = _heuristics(results)
    greedy = heuristics["greedy"][METRIC]
    runs = [_check(results, f"{CHECK}/{s}")["sac_tla"] for s in SEEDS]

    def aoi(value: float, spread: float) -> str:
        text = f"{value:.2f} +- {spread:.2f}"
        return f"**{text}**" if value < greedy else text

    lines = [
        "| method | time-averaged AoI (slots) | energy (kJ / episode) | Q | coverage | return |",
        "|---|---|---|---|---|---|",
    ]
    for seed, r in enumerate(runs):
        label = f"SAC-TLA, seed {seed} ({r['frames']:,.0f} frames)"
        lines.append(_row(label, aoi(r[METRIC], r[f"{METRIC}_std"]), r))
    frame = pd.DataFrame(runs)
    mean = frame.mean().to_dict()
    se = frame[METRIC].std(ddof=1) / math.sqrt(len(frame))
    label = f"SAC-TLA, mean of the {len(runs)} seeds"
    lines.append(_row(label, aoi(mean[METRIC], se) + " (s.e. over seeds)", mean))
    for name, shown in HEURISTICS:
        r = heuristics[name]
        lines.append(_row(shown, f"{r[METRIC]:.2f} +- {r[f'{METRIC}_std']:.2f}", r))
    return "\n".join(lines)


def _joined(values: list[str]) -> str:
    """``"a / b"``, or one value where every seed's is the same."""
    return values[0] if len(set(values)) == 1 else " / ".join(values)


def _minutes(values: list[float]) -> str:
    """One run's minutes at one decimal; several runs' as a range of whole minutes."""
    if len(values) == 1:
        return f"{values[0]:.1f}"
    low, high = round(min(values)), round(max(values))
    return str(low) if low == high else f"{low}-{high}"


def _from_run(results: Path, row: dict[str, str]) -> dict[str, str]:
    """A tuning-history row whose figures come from a learning-check run's files: the
    periodic AoI at ``mid_kframes`` thousand frames (and its minutes), the last, and the
    held-out check."""
    folder = results / row["data"]
    curve = pd.read_csv(folder / "metrics.csv")
    mid = curve[(curve["frames"] / 1000).round() == float(row["mid_kframes"])].iloc[0]
    last = curve.iloc[-1]
    check = _check(results, row["data"])["sac_tla"]
    return {
        **row,
        "mid_aoi": f"{mid[METRIC]:.1f}",
        "mid_minutes": str(mid["wall_seconds"] / 60),
        "end_aoi": f"{last[METRIC]:.1f}",
        "end_kframes": f"{last['frames'] / 1000:.0f}",
        "held_out_aoi": f"{check[METRIC]:.2f}",
        "held_out_episodes": str(int(check["episodes"])),
    }


def _history_cells(group: list[dict[str, str]]) -> list[str]:
    """The table cells of one tuning-history row (one run, one or more seeds)."""
    first = group[0]
    files = bool(first["data"])
    mid = " / ".join(r["mid_aoi"] for r in group) if first["mid_aoi"] else "-"
    if first["mid_aoi"] and first["mid_note"]:
        mid += f" ({first['mid_note']})"
    elif first["mid_aoi"] and first["mid_kframes"]:
        minutes = [float(r["mid_minutes"]) for r in group]
        shown = _minutes(minutes) if files else first["mid_minutes"]
        mid += f" ({first['mid_kframes']}k, {shown} min)"
    if first["stopped_minutes"]:
        end = f"stopped at {first['stopped_minutes']} min"
    elif not first["end_aoi"]:
        end = "-"
    else:
        inside = [_joined([f"{r['end_kframes']}k" for r in group])]
        if first["end_minutes"]:
            inside.append(f"{first['end_minutes']} min")
        end = " / ".join(r["end_aoi"] for r in group) + f" ({', '.join(inside)})"
        if first["held_out_aoi"]:
            held = " / ".join(r["held_out_aoi"] for r in group)
            end += f"; **{held}**" if first["bold"] == "true" else f"; {held}"
            if first["held_out_episodes"] != "32":
                end += f" ({first['held_out_episodes']} episodes)"
    return [first["label"], first["changed"], first["threads"], mid, end]


def tuning_history(results: Path, file: str = "learning_check/tuning_history.csv") -> str:
    """The SAC-TLA tuning runs, one table row per run (the consecutive rows of ``file`` with
    one label and thread count: its seeds, joined by ``/``): the transcribed rows as their
    source stated them, the rows naming a ``data`` folder from that run's ``metrics.csv``
    and ``learning_check.json``."""
    frame = pd.read_csv(results / file, dtype=str, keep_default_na=False)
    groups: list[list[dict[str, str]]] = []
    for row in frame.to_dict("records"):
        row = _from_run(results, row) if row["data"] else row
        last = groups[-1][0] if groups else {}
        if (last.get("label"), last.get("threads")) == (row["label"], row["threads"]):
            groups[-1].append(row)
        else:
            groups.append([row])
    lines = [
        "| run | changed from the defaults | threads | AoI at ~14 min "
        "| at 29 min (frames); held-out |",
        "|---|---|---|---|---|",
    ]
    lines += ["| " + " | ".join(_history_cells(g)) + " |" for g in groups]
    return "\n".join(lines)


def _lr(value: float) -> str:
    """``3e-4`` for 0.0003."""
    mantissa, _, exponent = f"{value:.0e}".partition("e")
    return f"{mantissa}e{int(exponent)}"


def _ppo_runs(results: Path) -> list[dict[str, Any]]:
    """Every PPO tuning run (``ppo_tuning/stage*``) as its setting, seed, score (the mean
    of its last periodic evaluations) and held-out AoI; the stopped runs of
    ``ppo_tuning/stopped.csv`` with their recorded score and no held-out AoI."""
    rows = []
    runs: list[Run] = find_runs(results / "ppo_tuning")
    for run in runs:
        flat = flatten(run.config)
        rows.append(
            {
                "stage": run.path.parent.name,
                "folder": run.path.name,
                "gamma": float(flat["algorithm.gamma"]),
                "lr": float(flat["algorithm.lr"]),
                "reward_scale": float(flat["algorithm.reward_scale"]),
                "ppo_epochs": int(flat["algorithm.ppo_epochs"]),
                "minibatch_size": int(flat["algorithm.minibatch_size"]),
                "seed": int(flat["seed"]),
                "frames": float(run.metrics["frames"].max()),
                "score": score(run, METRIC, LAST),
                "held_out": float(run.evaluation.get(METRIC, math.nan)),
                "stopped": False,
            }
        )
    stopped = pd.read_csv(results / "ppo_tuning" / "stopped.csv")
    for r in stopped.to_dict("records"):
        rows.append(
            {
                "stage": "stopped",
                "folder": "",
                **{k: r[k] for k in ("gamma", "lr", "reward_scale", "frames", "score")},
                **{k: int(r[k]) for k in ("ppo_epochs", "minibatch_size", "seed")},
                "held_out": math.nan,
                "stopped": True,
            }
        )
    return rows


def ppo_stage(results: Path, stage: str) -> str:
    """PPO tuning stage 1 (the grid over ``gamma``, ``lr`` and ``reward_scale``, best first)
    or 2 (``ppo_epochs`` and ``minibatch_size`` at stage 1's best, stages 2 and 3 and the
    stopped runs); the best seed-0 score in bold."""
    rows = _ppo_runs(results)
    if stage == "1":
        rows = sorted((r for r in rows if r["stage"] == "stage1"), key=lambda r: r["score"])
        head = ["gamma", "lr", "reward_scale"]
    elif stage == "2":
        best = min((r for r in rows if r["stage"] == "stage1"), key=lambda r: r["score"])
        same = ("gamma", "lr", "reward_scale")
        rows = [r for r in rows if all(r[k] == best[k] for k in same)]
        rows.sort(key=lambda r: (r["ppo_epochs"], -r["minibatch_size"], r["seed"]))
        head = ["ppo_epochs", "minibatch_size"]
    else:
        raise ValueError(f"ppo_stage: stage {stage!r} is not 1 or 2")
    top = min(r["score"] for r in rows if r["seed"] == 0 and not r["stopped"])
    lines = ["| " + " | ".join([*head, "AoI, last 3 evals", "held-out AoI"]) + " |"]
    lines.append("|" + "---|" * len(head) + "---:|---:|")
    for r in rows:
        if stage == "1":
            cells = [f"{r['gamma']:g}", _lr(r["lr"]), f"{r['reward_scale']:.1f}"]
        else:
            seed = f", seed {r['seed']}" if r["seed"] else ""
            cells = [str(r["ppo_epochs"]), f"{r['minibatch_size']}{seed}"]
        shown = f"{r['score']:.2f}"
        if r["score"] == top:
            shown = f"**{shown}**"
        if r["stopped"]:
            shown += f" (stopped at {r['frames']:,.0f} frames)"
        seeds = [
            s["score"]
            for s in rows
            if not s["stopped"] and all(s[k] == r[k] for k in head if k != "seed")
        ]
        if r["seed"] and len(seeds) > 1:
            spread = pd.Series(seeds).std(ddof=1)
            shown += f" (seed 0 and {r['seed']}: {sum(seeds) / len(seeds):.2f} +- {spread:.2f})"
        held = "-" if math.isnan(r["held_out"]) else f"{r['held_out']:.2f}"
        lines.append("| " + " | ".join([*cells, shown, held]) + " |")
    return "\n".join(lines)


def check_figures(results: Path) -> dict[str, Any]:
    """The learning check's derived figures docs/tuning.md quotes: each seed's AoI against
    greedy (with the unpaired standard error the runs' files allow), the spread over seeds,
    the plain-Q-head runs' greedy standard error and the separate encoders' update cost."""
    greedy = _heuristics(results)["greedy"]
    runs = {s: _check(results, f"{CHECK}/{s}")["sac_tla"] for s in SEEDS}
    seeds = {}
    for name, r in runs.items():
        seeds[name] = {
            "aoi_below_greedy": greedy[METRIC] - r[METRIC],
            "aoi_above_greedy": r[METRIC] - greedy[METRIC],
            "aoi_gap_se": math.sqrt(
                (r[f"{METRIC}_std"] ** 2 + greedy[f"{METRIC}_std"] ** 2) / r["episodes"]
            ),
            "energy_below_greedy_kj": greedy["energy_kj"] - r["energy_kj"],
        }
    frame = pd.DataFrame(runs.values())
    plain = _check(results, f"{CHECK}/plain_q_heads/seed0")["greedy"]
    history = json.loads((results / CHECK / "history.json").read_text())
    cost = history["encoder_update_ms"]
    below = [s["energy_below_greedy_kj"] for s in seeds.values()]
    return {
        "written_by": "python -m marl_uav.results.pages.tuning (learning_check/seed*, "
        "plain_q_heads/seed0 and history.json)",
        "seeds": seeds,
        "mean": {c: float(frame[c].mean()) for c in SHOWN},
        "mean_aoi_se": float(frame[METRIC].std(ddof=1) / math.sqrt(len(frame))),
        "aoi_spread_over_seeds": float(frame[METRIC].std(ddof=1)),
        "aoi_std_min": float(frame[f"{METRIC}_std"].min()),
        "aoi_std_max": float(frame[f"{METRIC}_std"].max()),
        "energy_below_greedy_min_kj": min(below),
        "energy_below_greedy_max_kj": max(below),
        "energy_below_greedy_min_pct": 100 * min(below) / greedy["energy_kj"],
        "energy_below_greedy_max_pct": 100 * max(below) / greedy["energy_kj"],
        "plain_q_heads_greedy_se": plain[f"{METRIC}_std"] / math.sqrt(plain["episodes"]),
        "separate_encoder_cost_ratio": cost["separate"] / cost["shared"],
    }


def ppo_figures(results: Path) -> dict[str, Any]:
    """The PPO tuning runs' scores (the mean of each run's last periodic evaluations) and
    the kept setting's seed gap."""
    ppo = {
        r["folder"].replace(".", "_"): r["score"] for r in _ppo_runs(results) if not r["stopped"]
    }
    kept = "g0_95_lr0_0003_rs0_1_ep20_mb400_ent0_01_seed"
    return {
        "written_by": "python -m marl_uav.results.pages.tuning (ppo_tuning/stage*: the mean "
        f"of each run's last {LAST} periodic evaluations)",
        "score": ppo,  # by run folder, "." written "_"
        "kept_seed_gap": abs(ppo[f"{kept}1"] - ppo[f"{kept}0"]),
    }
