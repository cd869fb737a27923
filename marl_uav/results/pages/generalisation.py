"""docs/generalisation.md's tables and derived figures, from the generalisation bench's
outputs under ``generalisation/`` (``python -m marl_uav.experiments.research.generalisation``,
one JSON per checkpoint or per set of heuristics, and its ``*_table.txt`` tables) and the
fleet-size evaluations under ``generalisation/fleet_sizes/``.

:func:`derived` computes the page's figures that no single cell holds (a mean over seeds,
a difference, a range), quoted as ``marl_uav.results.pages.generalisation:derived#KEY``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from statistics import mean
from typing import Any

import pandas as pd

FOLDER = "generalisation"
KINDS = ("training_layout", "unseen_layouts")
BENCH = "bench/set_encoder_1thread.json"
# The set-encoder runs' wall time beside another set-encoder run (transcribed).
WALL = f"{FOLDER}/set_encoder_wall_beside_set.json"
SEEDS = (0, 1, 2)


def _json(results: Path, name: str) -> dict[str, Any]:
    return json.loads((results / FOLDER / f"{name}.json").read_text())


def fleet_sizes(results: Path, sizes: str = "4x60,6x100,2x30") -> str:
    """The DAgger set student (``dagger``) and ``greedy`` at each ``UxN`` of ``sizes``, on the
    paper layout and resampled: ``AoI / energy kJ`` from ``fleet_sizes/*.json``; a size is
    ``(trained)`` or ``(zero-shot)`` as the student's evaluation records it."""
    folder = results / FOLDER / "fleet_sizes"
    lines = [
        "| UAVs, SNs | layout | `dagger_set_layouts` | `greedy` |",
        "|---|---|---|---|",
    ]
    for size in sizes.split(","):
        n_uav, n_sn = size.split("x")
        for scenario, layout in (("paper", "paper layout"), ("paper_resample", "resampled")):
            found = {
                m: json.loads((folder / f"{scenario}_{m}_{n_uav}uav_{n_sn}sn.json").read_text())
                for m in ("dagger", "greedy")
            }
            kind = "zero-shot" if found["dagger"]["size"]["zero_shot"] else "trained"
            cells = [f"{r['time_avg_aoi']:.2f} / {r['energy_kj']:.1f}" for r in found.values()]
            lines.append(f"| {n_uav}, {n_sn} ({kind}) | {layout} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bench_table(results: Path, file: str, reference: str = "") -> str:
    """The Markdown table a bench wrote to ``file`` (under ``results``), as it is, but for
    the rows ``reference`` names (comma-separated labels, ``_`` for a space), a single entry
    each: their seed count shows ``-``."""
    names = {r.replace("_", " ") for r in reference.split(",") if r}
    lines = [line for line in (results / file).read_text().splitlines() if line.startswith("|")]
    out = []
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] in names:
            cells[1] = "-"
        out.append("| " + " | ".join(cells) + " |" if cells[0] in names else line)
    return "\n".join(out)


def _bench_means(results: Path, file: str, label: str) -> list[str]:
    """The means of the AoI cells (training, unseen layouts) of the row of ``file`` whose
    label starts with ``label``, as the bench wrote them."""
    for line in (results / file).read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0].startswith(label):
            return [re.findall(r"-?\d+\.\d+", c)[0] for c in cells[2:4]]
    raise ValueError(f"{file}: no row {label!r}")


def sn_counts(results: Path, counts: str = "30,60,100") -> str:
    """AoI, training layout / unseen layouts, at each SN count of ``counts``: the set encoder
    (mean of its seeds, from the bench's tables), greedy, static and the planner (from their
    JSONs; the 60-SN files are the paper scenario's own)."""
    lines = [
        "| SNs | SAC-TLA set | greedy | static | mppi (privileged) |",
        "|---|---|---|---|---|",
    ]
    for n_sn in counts.split(","):
        suffix = "" if n_sn == "60" else f"_nsn{n_sn}"
        table = (
            f"{FOLDER}/layouts_table.txt" if n_sn == "60" else f"{FOLDER}/sizes{suffix}_table.txt"
        )
        heuristics = _json(results, f"heuristics_paper{suffix}")
        planner = heuristics if n_sn == "60" else _json(results, f"mppi_paper_nsn{n_sn}")
        found = [heuristics["greedy"], heuristics["static"], planner["mppi"]]
        cells = [" / ".join(_bench_means(results, table, "SAC-TLA set"))]
        cells += [" / ".join(f"{f[k]['time_avg_aoi']:.2f}" for k in KINDS) for f in found]
        lines.append(f"| {n_sn} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _seeds(results: Path, name: str, kind: str, metric: str, seeds=SEEDS) -> list[float]:
    """``metric`` on ``kind`` of each seed's checkpoint in ``name.format(seed)``."""
    return [_json(results, name.format(s))["checkpoint"][kind][metric] for s in seeds]


def _range(values: list[float]) -> dict[str, float]:
    return {"min": min(values), "max": max(values)}


def _pct_range(values: list[float]) -> dict[str, float]:
    return _range([100 * v for v in values])


def _set_encoder_cost(results: Path) -> dict[str, Any]:
    """The set encoder's update against the flat one's (the 1-thread bench), and a real
    run's update beside another set-encoder run against the bench's."""
    bench = json.loads((results / BENCH).read_text())
    wall = json.loads((results / WALL).read_text())
    set_eager = bench["eager"]["sac_tla_set"]["update_ms"]
    ms = {k: 1000 * wall[f"seconds_{k}"] / wall["updates"] for k in ("low", "high")}
    return {
        "source": f"{BENCH}, {WALL}",
        "set_eager_over_flat_eager": set_eager / bench["eager"]["sac_tla"]["update_ms"],
        "set_eager_over_flat_compiled": set_eager / bench["sac_tla"]["update_ms"],
        "real_update_ms": {"min": ms["low"], "max": ms["high"]},
        "real_over_bench_pct": {
            "min": 100 * (ms["low"] / set_eager - 1),
            "max": 100 * (ms["high"] / set_eager - 1),
        },
    }


def derived(results: Path) -> dict[str, Any]:
    """The page's figures that no single cell of the bench's outputs holds."""
    fleet = results / FOLDER / "fleet_sizes"

    def size(scenario: str, method: str, cell: str, metric: str = "time_avg_aoi") -> float:
        return json.loads((fleet / f"{scenario}_{method}_{cell}.json").read_text())[metric]

    aoi = "time_avg_aoi"
    fixed, flat, sets = "sac_tla_fixed_seed{}", "flat_resample_seed{}", "set_resample_seed{}"
    fixed_train = _seeds(results, fixed, KINDS[0], aoi)
    converged = mean(fixed_train[:2])
    heuristics = _json(results, "heuristics_paper")
    greedy, planner = heuristics["greedy"], heuristics["mppi"]
    set_unseen = mean(_seeds(results, sets, KINDS[1], aoi))
    set_train = mean(_seeds(results, sets, KINDS[0], aoi))
    fixed_unseen = mean(_seeds(results, fixed, KINDS[1], aoi))
    coverage = {k: _seeds(results, fixed, k, "coverage") for k in KINDS}
    flat_final = []
    collisions = []
    flat_eval = [
        json.loads((results / "layouts" / "runs" / f"flat_seed{s}/evaluation.json").read_text())
        for s in SEEDS
    ]
    for seed in SEEDS:
        runs = results / "layouts" / "runs"
        flat_final.append(
            float(pd.read_csv(runs / f"flat_seed{seed}/metrics.csv")["entropy"].iloc[-1])
        )
        collisions.append(
            json.loads((runs / f"set_seed{seed}/evaluation.json").read_text())["collision_rate"]
        )
    by_count: dict[str, dict[str, Any]] = {
        "60sn": {
            "set_q_pct": _pct_range(
                [q for k in KINDS for q in _seeds(results, sets, k, "q_fraction")]
            )
        }
    }
    for n_sn in (30, 100):
        g = _json(results, f"heuristics_paper_nsn{n_sn}")["greedy"]
        m = _json(results, f"mppi_paper_nsn{n_sn}")["mppi"]
        name = sets + f"_nsn{n_sn}"
        by_count[f"{n_sn}sn"] = {
            "heuristic_planner_q_pct": _pct_range(
                [f[k]["q_fraction"] for f in (g, m) for k in KINDS]
            ),
            "planner_training_q_pct": 100 * m[KINDS[0]]["q_fraction"],
            "set_q_pct": _pct_range(
                [q for k in KINDS for q in _seeds(results, name, k, "q_fraction")]
            ),
            "set_training_aoi": mean(_seeds(results, name, KINDS[0], aoi)),
            "set_unseen_aoi": mean(_seeds(results, name, KINDS[1], aoi)),
            "set_unseen_energy_kj": mean(_seeds(results, name, KINDS[1], "energy_kj")),
            "set_above_planner_unseen": mean(_seeds(results, name, KINDS[1], aoi))
            - m[KINDS[1]][aoi],
            "planner_below_greedy": _range([g[k][aoi] - m[k][aoi] for k in KINDS]),
        }
    return {
        "source": f"{FOLDER}/*.json, {FOLDER}/fleet_sizes/*.json, layouts/runs/; "
        "python -m marl_uav.results.pages.generalisation",
        "fleet": {
            "6x100_resampled_student_below_greedy": size("paper_resample", "greedy", "6uav_100sn")
            - size("paper_resample", "dagger", "6uav_100sn"),
            "6x100_resampled_energy_below_greedy_pct": 100
            * (
                1
                - size("paper_resample", "dagger", "6uav_100sn", "energy_kj")
                / size("paper_resample", "greedy", "6uav_100sn", "energy_kj")
            ),
            "2x30_student_below_greedy": _range(
                [
                    size(s, "greedy", "2uav_30sn") - size(s, "dagger", "2uav_30sn")
                    for s in ("paper", "paper_resample")
                ]
            ),
        },
        "layouts": {
            "set_training_aoi": set_train,
            "set_unseen_aoi": set_unseen,
            "fixed_training_aoi": mean(fixed_train),
            "fixed_unseen_aoi": fixed_unseen,
            "fixed_converged_training_aoi": converged,
            "flat_training_aoi": mean(_seeds(results, flat, KINDS[0], aoi)),
            "set_energy_below_greedy_unseen_kj": greedy[KINDS[1]]["energy_kj"]
            - mean(_seeds(results, sets, KINDS[1], "energy_kj")),
            "set_better_off_field_than_fixed": fixed_unseen - set_unseen,
            "set_above_planner_unseen": set_unseen - planner[KINDS[1]][aoi],
            "converged_below_greedy_training": greedy[KINDS[0]][aoi] - converged,
            "converged_energy_below_greedy_kj": greedy[KINDS[0]]["energy_kj"]
            - mean(_seeds(results, fixed, KINDS[0], "energy_kj", SEEDS[:2])),
            "converged_above_planner_training": converged - planner[KINDS[0]][aoi],
            "greedy_above_planner_training": greedy[KINDS[0]][aoi] - planner[KINDS[0]][aoi],
            "fixed_above_planner_training": mean(fixed_train) - planner[KINDS[0]][aoi],
            "fixed_above_planner_unseen": fixed_unseen - planner[KINDS[1]][aoi],
            "fixed_coverage_training": _range(coverage[KINDS[0]]),
            "fixed_coverage_unseen": _range(coverage[KINDS[1]]),
            "flat_final_entropy": mean(flat_final),
            "set_collision_max_pct": 100 * max(collisions),
            "set_above_fixed_training_pct": 100 * (set_train / mean(fixed_train) - 1),
            "set_above_converged_training_pct": 100 * (set_train / converged - 1),
            "converged_share_of_greedy_gap_pct": 100
            * (converged - planner[KINDS[0]][aoi])
            / (greedy[KINDS[0]][aoi] - planner[KINDS[0]][aoi]),
            "flat_coverage_pct": 100 * mean(e["coverage"] for e in flat_eval),
            "flat_collision_pct": _pct_range([e["collision_rate"] for e in flat_eval]),
        },
        "set_encoder_cost": _set_encoder_cost(results),
        "sn_counts": by_count,
    }
