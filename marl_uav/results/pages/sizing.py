"""docs/sizing.md's tables and derived figures, from the sizing study's ``sizes/sizes.csv``
(``python -m marl_uav.bench.sizes``).

The table writers (:mod:`marl_uav.results.tables`) render every method the CSV holds, so
a new method's rows appear when the bench adds them. :func:`derived` computes the page's
figures that no single cell holds (a paired difference, a ratio, a range), quoted as
``marl_uav.results.pages.sizing:derived#KEY``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from marl_uav.experiments.research.size_figures import zero_shot

CSV = "sizes/sizes.csv"
# The methods of the study before the size-trained student: the Answers section's.
STUDY = ("greedy", "static", "mppi_16x30x1", "dagger_set_layouts")
# The size-trained students (leaderboard rows): each seed's method in sizes.csv is the
# row's name, then <name>_seed<k>; the seeds the CSV does not hold yet are left out.
SIZE_STUDENT, FIXED_STUDENT = "dagger_set_sizes", "dagger_set"
SIZE_STUDENT_144K = "dagger_set_sizes_144k"  # 3 rounds a size, the balanced draw
SIZE_STUDENT_WIDE = "dagger_set_sizes_144k_wide"  # the same, twice the element embedding


def size_students(row: str) -> dict[int, str]:
    return {seed: row if seed == 0 else f"{row}_seed{seed}" for seed in (0, 1, 2)}


SIZE_STUDENTS = size_students(SIZE_STUDENT)
# Issue 38's target (set beforehand): AoI at most this many percent above the planner's.
ABOVE_PLANNER_TARGET_PCT = 15


def read(results: Path) -> pd.DataFrame:
    """The sizing study's rows, ``zero_shot`` as a bool."""
    frame = pd.read_csv(results / CSV)
    frame["zero_shot"] = [zero_shot(r) for r in frame.to_dict("records")]
    return frame


def _methods(frame: pd.DataFrame, methods: str) -> list[str]:
    """The methods named (comma-separated), or every one in the CSV's order."""
    return methods.split(",") if methods else list(dict.fromkeys(frame["method"]))


def _grid(frame: pd.DataFrame, methods: list[str], cell: Any) -> str:
    """A method x SNs by UAVs table, each cell ``cell(row)`` or ``-`` (not measured)."""
    fleets = sorted(frame["n_uav"].unique())
    lines = [
        "| method | SNs | " + " | ".join(f"{u} UAVs" for u in fleets) + " |",
        "|---|---:|" + "---:|" * len(fleets),
    ]
    for method in methods:
        mine = frame[frame["method"] == method]
        for n_sn in sorted(mine["n_sn"].unique()):
            cells = []
            for n_uav in fleets:
                row = mine[(mine["n_sn"] == n_sn) & (mine["n_uav"] == n_uav)]
                cells.append(cell(row.iloc[0]) if len(row) else "-")
            lines.append(f"| {method} | {n_sn} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def grid(
    results: Path,
    metric: str = "time_avg_aoi",
    digits: str = "2",
    interval: str = "true",
    beamforming: str = "coherent",
    methods: str = "",
) -> str:
    """``metric`` of every method (or the comma-separated ``methods``) at every size of one
    ``beamforming`` mode, at ``digits`` decimals; ``± ci95`` when ``interval`` is
    ``true``; ``*`` marks a zero-shot size."""
    frame = read(results)
    frame = frame[frame["beamforming"] == beamforming]
    places = int(digits)

    def cell(row: pd.Series) -> str:
        text = f"{row[metric]:.{places}f}"
        ci = float(row[f"{metric}_ci95"])
        if interval == "true" and math.isfinite(ci):
            text += f" ± {ci:.{places}f}"
        return text + ("*" if row["zero_shot"] else "")

    return _grid(frame, _methods(frame, methods), cell)


def gains(frame: pd.DataFrame) -> pd.DataFrame:
    """Per method and size with both modes: ``gain``, the AoI with the best single UAV
    minus the AoI with coherent beamforming (the same episodes: a paired difference)."""
    keys = ["method", "n_uav", "n_sn"]
    coherent = frame[frame["beamforming"] == "coherent"].set_index(keys)["time_avg_aoi"]
    single = frame[frame["beamforming"] == "single"].set_index(keys)["time_avg_aoi"]
    both = single.index.intersection(coherent.index)
    gain = (single[both] - coherent[both]).rename("gain").reset_index()
    order = {m: i for i, m in enumerate(dict.fromkeys(frame["method"]))}
    return gain.sort_values(keys, key=lambda c: c.map(order) if c.name == "method" else c)


def gain(results: Path, methods: str = "") -> str:
    """Coherent beamforming's gain (:func:`gains`) of every method measured both ways (or
    the comma-separated ``methods``), signed, at 2 decimals."""
    table = gains(read(results))
    return _grid(table, _methods(table, methods), lambda row: f"{row['gain']:+.2f}")


def _range(values: pd.Series) -> dict[str, float]:
    return {"min": float(values.min()), "max": float(values.max())}


def _size_student(
    frame: pd.DataFrame, aoi: pd.DataFrame, energy: pd.DataFrame, method: str, near: pd.DataFrame
) -> dict[str, Any]:
    """A size-trained student's figures against greedy and the planner (coherent rows)."""
    mine, greedy = aoi[method], aoi["greedy"]
    rows = frame[(frame["method"] == method) & (frame["beamforming"] == "coherent")]
    coherent = frame[frame["beamforming"] == "coherent"]
    returns = coherent.pivot_table(index=["n_sn", "n_uav"], columns="method", values="return_mean")
    near_return = returns.loc[near.index]  # the reward's objective where AoI is near zero
    trained = rows.loc[~rows["zero_shot"], ["n_sn", "n_uav"]].itertuples(index=False)
    above = {
        f"{u}x{n}": 100 * float(mine[(n, u)] / aoi["mppi_16x30x1"][(n, u)] - 1) for n, u in trained
    }
    return {
        "below_greedy": int((mine < greedy).sum()),
        "energy_at_or_below_greedy": int((energy[method] <= energy["greedy"]).sum()),
        "near_zero_max": float(near[["greedy", "mppi_16x30x1"]].max().max()),
        "near_zero_above_greedy_max": float((near[method] - near["greedy"]).max()),
        "near_zero_return_over_greedy_min": float(
            (near_return[method] - near_return["greedy"]).min()
        ),
        "ratio_6x100": float(mine[(100, 6)] / greedy[(100, 6)]),
        "ratio_2x30": float(mine[(30, 2)] / greedy[(30, 2)]),
        "trained_sizes": len(above),
        "trained_above_planner_pct": above,
        "trained_within_planner_target": sum(v <= ABOVE_PLANNER_TARGET_PCT for v in above.values()),
    }


def _above_fixed(board: pd.DataFrame, row: pd.Series) -> dict[str, float]:
    """A leaderboard row (the mean's or one seed's) against the fixed-size set student's mean,
    in percent: on the paper layout and on the unseen layouts."""
    fixed = board.loc[FIXED_STUDENT]
    return {
        f"{where}_above_fixed_pct": 100 * float(row[f"{where}_aoi"] / fixed[f"{where}_aoi"] - 1)
        for where in ("paper", "unseen")
    }


def derived(results: Path) -> dict[str, Any]:
    """The page's figures that no single cell of ``sizes.csv`` holds, coherent rows."""
    frame = read(results)
    coherent = frame[frame["beamforming"] == "coherent"]
    aoi = coherent.pivot_table(index=["n_sn", "n_uav"], columns="method", values="time_avg_aoi")
    energy = coherent.pivot_table(index=["n_sn", "n_uav"], columns="method", values="energy_kj")
    per_uav = energy.div(energy.index.get_level_values("n_uav"), axis=0)
    fleet = energy.index.get_level_values("n_uav")
    heuristics = energy[["greedy", "static"]]
    student, planner = energy["dagger_set_layouts"], energy["mppi_16x30x1"]
    saving = 100 * (1 - student / energy["greedy"])
    gain = gains(frame).set_index(["method", "n_sn", "n_uav"])["gain"]
    near = aoi.loc[[(30, 4), (30, 6), (30, 8)]]  # greedy's and the planner's near-zero cells
    study = aoi[list(STUDY)]
    board = pd.read_csv(results / "leaderboard.csv").set_index("name")
    seeds = pd.read_csv(results / "leaderboard_seeds.csv").set_index(["name", "seed"])
    return {
        "source": f"{CSV}, coherent rows unless named; python -m marl_uav.results.pages.sizing",
        "energy": {
            "heuristics_per_uav_kj": float(per_uav[["greedy", "static"]].to_numpy().mean()),
            "student_per_uav_kj": float(per_uav["dagger_set_layouts"].mean()),
            "heuristics_2uav_kj": _range(heuristics[fleet == 2].stack()),
            "heuristics_8uav_kj": _range(heuristics[fleet == 8].stack()),
            "student_2uav_kj": _range(student[fleet == 2]),
            "student_8uav_kj": _range(student[fleet == 8]),
            "planner_2uav_kj": _range(planner[fleet == 2]),
            "planner_8uav_kj": _range(planner[fleet == 8]),
            "student_below_greedy_pct": _range(saving),
        },
        "gain": {
            "30sn_max_abs": float(gain.xs(30, level="n_sn").abs().max()),
            "60_100sn_4uav_up": _range(
                gain[
                    gain.index.get_level_values("n_sn").isin([60, 100])
                    & (gain.index.get_level_values("n_uav") >= 4)
                ]
            ),
            "greedy_200sn_8uav_pct": 100
            * float(gain[("greedy", 200, 8)] / aoi["greedy"][(200, 8)]),
            **{
                f"{m}_200sn_{u}uav": float(gain[(m, 200, u)])
                for m in ("greedy", "dagger_set_layouts")
                for u in (2, 4, 8)
            },
        },
        "planner": {
            "lowest_of_study": int((study.idxmin(axis=1) == "mppi_16x30x1").sum()),
            "greedy_edge_max": float((near["mppi_16x30x1"] - near["greedy"]).max()),
            "student_within_tenth": int(
                ((study["dagger_set_layouts"] - study["mppi_16x30x1"]) <= 0.1).sum()
            ),
        },
        "zero_shot": {"near_zero_max": float(near[["greedy", "dagger_set_layouts"]].max().max())},
        "sizes_student": _size_student(frame, aoi, energy, SIZE_STUDENT, near)
        | _above_fixed(board, board.loc[SIZE_STUDENT]),
        "sizes_student_seeds": _seeds(frame, aoi, energy, near, board, seeds, SIZE_STUDENT),
        "sizes_144k_seeds": _seeds(frame, aoi, energy, near, board, seeds, SIZE_STUDENT_144K),
        "sizes_144k_wide_seeds": _seeds(frame, aoi, energy, near, board, seeds, SIZE_STUDENT_WIDE),
    }


def _seeds(
    frame: pd.DataFrame,
    aoi: pd.DataFrame,
    energy: pd.DataFrame,
    near: pd.DataFrame,
    board: pd.DataFrame,
    seeds: pd.DataFrame,
    row: str,
) -> dict[str, dict[str, Any]]:
    """:func:`_size_student` and :func:`_above_fixed` of each seed of leaderboard row ``row``
    that both the study and the leaderboard hold."""
    return {
        f"seed{seed}": _size_student(frame, aoi, energy, method, near)
        | _above_fixed(board, seeds.loc[(row, seed)])
        for seed, method in size_students(row).items()
        if method in aoi.columns and (row, seed) in seeds.index
    }
