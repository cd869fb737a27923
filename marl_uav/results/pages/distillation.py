"""Tables and derived figures of docs/distillation.md, written from docs/results.

The table writers (``labeller``, ``proposal``, ``teacher_labels``, ``loss``, ``chain``) fill
the page's table blocks; :func:`derived` computes the differences, ratios and ranges its
prose quotes, quoted as ``marl_uav.results.pages.distillation:derived#KEY`` (computed at
each refresh).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

LABELLER = "dagger/labeller_bench.json"
PROPOSAL = "dagger/proposal_4ep.json"
TEACHERS = "dagger/teacher_labels/flat_seed0.json"
LOSS = "dagger/loss.json"
SHORT_RUN = "dagger/short_run.json"
WALL = "dagger/planner_standard_wall_minutes.json"
SET_STEP = "dagger/finetune_set_step.json"
RUNS = "dagger/runs"
CHAIN_RUNS = "dagger/chain/runs"
LABEL_ERROR = "dagger/label_error_chain.json"
DRAWS = "dagger/teacher_draws_chain_8ep.json"
OWN_LABELS = "set_seed2_dagger"  # the export's own run (chain seed 2's DAgger stage)
# How the page names the labeller bench's settings and the teacher-label bench's teachers.
SETTING_NAMES = {"256x30x3": "256x30x3 (defaults)"}
TEACHER_NAMES = {
    "256x30x3": "256x30x3 (defaults)",
    "run": "run's labels (64x30x1 + student proposal)",
    "64x30x1@8": "64x30x1, second noise seed",
}
CHEAP_TEACHERS = ("64x30x1", "64x30x1@8")
DEFAULT_TEACHER = "256x30x3"
# The cheap planners of the 4-episode bench, each with and without the student proposal.
CHEAP_PLANNERS = ("mppi_64x30x1", "mppi_32x30x1", "mppi_16x30x1")
# The labels of a DAgger run (48,000 in 12 rounds), for its labelling time at the defaults.
RUN_LABELS = 48_000


def _read(results: Path, file: str) -> dict:
    return json.loads((results / file).read_text())


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _bold(text: str, on: bool) -> str:
    return f"**{text}**" if on else text


def labeller(results: Path, file: str = LABELLER, bold: str = "64x30x1:chunk_64") -> str:
    """Labelled states/s of the labeller bench by planner setting and chunk; ``bold`` is
    ``SETTING:COLUMN`` of the cell to set in bold."""
    rates = _read(results, file)["states_per_second"]
    setting, _, column = bold.partition(":")
    lines = [
        "| K x H x iterations | planner today (1 state/call) | labeller, chunk 1 | chunk 16 "
        "| chunk 64 |",
        "|---|---|---|---|---|",
    ]
    for name, row in rates.items():
        cells = [SETTING_NAMES.get(name, name)]
        for key in ("planner", "chunk_1", "chunk_16", "chunk_64"):
            cells.append(_bold(f"{row[key]:.1f}", (name, key) == (setting, column)))
        lines.append(_row(cells))
    return "\n".join(lines)


def _ms(row: dict) -> str:
    low, high = row["ms_per_slot_env"], row.get("ms_per_slot_env_high")
    text = f"{low:.1f}" if isinstance(low, float) else str(low)
    return f"{text}-{high}" if high is not None else text


def proposal(results: Path, file: str = PROPOSAL) -> str:
    """The 4-episode planner bench: AoI, energy, return and ms/slot/env of each policy."""
    rows = _read(results, file)["rows"]
    lines = [
        "| policy | time-avg AoI | energy kJ | return | ms/slot/env |",
        "|---|---|---|---|---|",
    ]
    for row in rows.values():
        lines.append(
            _row(
                [
                    row["label"],
                    f"{row['time_avg_aoi']:.2f}",
                    f"{row['energy_kj']:.1f}",
                    f"{row['return_mean']:.1f}",
                    _ms(row),
                ]
            )
        )
    return "\n".join(lines)


def teacher_labels(results: Path, file: str = TEACHERS, bold: str = "run") -> str:
    """Each teacher's labelling rate, label distance to the defaults' and its students' AoI
    (mean; each student seed) and energy; the ``bold`` teacher's mean AoI in bold."""
    data = _read(results, file)
    lines = [
        "| teacher | labels/s | label distance to the defaults' "
        "| student AoI (mean; seeds 0 / 1 / 2) | energy kJ |",
        "|---|---:|---:|---|---:|",
    ]
    for row in data["rows"]:
        name = row["teacher"]
        rate = row["labels_per_second"]
        distance = row["label_distance"]
        seeds = " / ".join(f"{s['time_avg_aoi']:.2f}" for s in row["students"])
        lines.append(
            _row(
                [
                    TEACHER_NAMES.get(name, name),
                    f"{rate:.1f}" if rate > 0 else "-",
                    f"{distance:.3f}" if distance > 0 else "0",
                    _bold(f"{row['time_avg_aoi']:.2f}", name == bold) + f" ({seeds})",
                    f"{row['energy_kj']:.1f}",
                ]
            )
        )
    return "\n".join(lines)


def loss(results: Path, file: str = LOSS) -> str:
    """The NLL and MSE students: last action error, AoI, energy, return and seconds."""
    rows = _read(results, file)["rows"]
    lines = [
        "| loss | action error (last step) | time-avg AoI | energy kJ | return | seconds |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        lines.append(
            _row(
                [
                    name,
                    f"{row['action_error']:.3f}",
                    f"{row['time_avg_aoi']:.2f}",
                    f"{row['energy_kj']:.1f}",
                    f"{row['return_mean']:.1f}",
                    f"{row['seconds']:.0f}",
                ]
            )
        )
    return "\n".join(lines)


# The chain table's score columns (leaderboard_seeds.csv) and their decimals.
CHAIN_SCORES = {
    "paper_aoi": 2,
    "paper_energy_kj": 1,
    "paper_return": 1,
    "unseen_aoi": 2,
    "unseen_energy_kj": 1,
}


def _stopped(why: str) -> str:
    """chain.json's reason, in a word: the stopping rule (flat) or the stage's budget."""
    return "flat" if why.startswith("flat") else "budget"


def chain(results: Path, runs: str = CHAIN_RUNS) -> str:
    """Issue 37's chain, a row per finished stage of each seed: its labels or frames, its
    wall time, what stopped it, and its scores on the paper layout's 64 held-out episodes
    and the unseen layouts (``leaderboard_seeds.csv``); each seed's chain wall time after."""
    scores = pd.read_csv(results / "leaderboard_seeds.csv").set_index(["name", "seed"])
    lines = [
        "| seed | stage | labels / frames | wall h | stopped by | AoI | energy kJ | return "
        "| unseen AoI | unseen energy kJ |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for record in sorted((results / runs).glob("set_seed*/chain.json")):
        seed = int(record.parent.name.removeprefix("set_seed"))
        stages = json.loads(record.read_text())
        for stage, done in stages.items():
            key = (f"chain_{stage}", seed)
            row = scores.loc[key] if key in scores.index else pd.Series(dtype=float)
            cells = [str(seed), stage, f"{done['frames']:,.0f}"]
            cells += [f"{done['wall_seconds'] / 3600:.2f}", _stopped(done["stopped_by"])]
            for column, digits in CHAIN_SCORES.items():
                value = row.get(column, float("nan"))
                cells.append("" if pd.isna(value) else f"{value:.{digits}f}")
            lines.append(_row(cells))
        hours = sum(done["wall_seconds"] for done in stages.values()) / 3600
        lines.append(_row([str(seed), "whole chain so far", "", f"{hours:.2f}"]))
    return "\n".join(lines)


def _rounded(value: object) -> object:
    """``value`` with every float rounded to 6 decimals (for a readable JSON)."""
    if isinstance(value, float):
        return round(value, 6)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def _span(values: list[float]) -> dict[str, float]:
    return {"low": min(values), "high": max(values)}


def _periodic_span(results: Path, run: str, seeds: int, from_frames: int) -> dict[str, float]:
    """The range of the periodic AoI of ``run``'s seeds from ``from_frames`` on."""
    values: list[float] = []
    for seed in range(seeds):
        metrics = pd.read_csv(results / RUNS / f"{run}_seed{seed}" / "metrics.csv")
        values += metrics.loc[metrics["frames"] >= from_frames, "time_avg_aoi"].tolist()
    return _span(values) | {"from_frames": from_frames}


def _bench_figures(results: Path) -> dict[str, dict]:
    bench = _read(results, PROPOSAL)["rows"]
    energy = [bench[p]["energy_kj"] - bench[f"{p}_student"]["energy_kj"] for p in CHEAP_PLANNERS]
    gain = [bench[f"{p}_student"]["return_mean"] - bench[p]["return_mean"] for p in CHEAP_PLANNERS]
    teachers = {r["teacher"]: r for r in _read(results, TEACHERS)["rows"]}

    def students(names: tuple[str, ...]) -> list[float]:
        return [s["time_avg_aoi"] for n in names for s in teachers[n]["students"]]

    bench_file = _read(results, LABELLER)
    rate = bench_file["states_per_second"][DEFAULT_TEACHER]["chunk_64"]
    step = bench_file["compiled_step"]
    decision = _read(results, SHORT_RUN)["decision_ms"]
    set_step = _read(results, SET_STEP)["eager"]
    return {
        "proposal_4ep": {
            "source": PROPOSAL,
            "energy_saving": _span(energy),
            "return_gain": _span(gain),
        },
        "teacher_labels": {
            "source": TEACHERS,
            "cheap_students_aoi": _span(students(CHEAP_TEACHERS)),
            "default_students_aoi": _span(students((DEFAULT_TEACHER,))),
            "rate_ratio": teachers["64x30x1"]["labels_per_second"]
            / teachers[DEFAULT_TEACHER]["labels_per_second"],
            "action_error": {n: r["action_error"] for n, r in teachers.items()},
        },
        "labeller_compile": {
            "source": LABELLER,
            "speedup": step["eager_ms"] / step["compiled_ms"],
        },
        "decision": {
            "source": SHORT_RUN,
            "planner_over_student": decision["planner_defaults"]
            / decision["student_learned_policy"],
            "planner_over_network": decision["planner_defaults"] / decision["student_network"],
        },
        "finetune_set_step": {
            "source": SET_STEP,
            "set_over_flat_eager": set_step["set_ms"] / set_step["flat_ms"],
        },
        "labelling_at_defaults": {
            "source": LABELLER,
            "states_per_second": rate,
            "hours_per_run": RUN_LABELS / rate / 3600,
        },
    }


def _standard_figures(results: Path) -> dict[str, dict]:
    board = pd.read_csv(results / "leaderboard.csv").set_index("name")
    seeds = pd.read_csv(results / "leaderboard_seeds.csv").set_index(["name", "seed"])

    def cell(name: str, column: str) -> float:
        return float(board.loc[name, column])

    def seed(name: str, n: int) -> float:
        return float(seeds.loc[(name, n), "paper_aoi"])

    minutes = _read(results, WALL)["minutes"]
    pairs = [("mppi_64x30x1", "mppi_64x30x1_student"), ("mppi_16x30x1", "mppi_16x30x1_student")]
    out: dict[str, dict] = {
        "standard_proposal": {
            "source": f"leaderboard.csv, {WALL}",
            "aoi_cost": _span([cell(s, "paper_aoi") - cell(p, "paper_aoi") for p, s in pairs]),
            "energy_saving": _span(
                [cell(p, "paper_energy_kj") - cell(s, "paper_energy_kj") for p, s in pairs]
            ),
            "return_gain": _span(
                [cell(s, "paper_return") - cell(p, "paper_return") for p, s in pairs]
            ),
            "cheap_over_default_energy": cell("mppi_16x30x1_student", "paper_energy_kj")
            - cell("mppi_student", "paper_energy_kj"),
            "default_over_cheap_wall": minutes["mppi_student"] / minutes["mppi_16x30x1_student"],
        }
    }
    for finetune, student in (
        ("sac_tla_finetune", "dagger_tla"),
        ("sac_critic_ln_finetune", "dagger"),
    ):
        out[finetune] = {
            "source": "leaderboard.csv, leaderboard_seeds.csv",
            "student_minus_finetuned": {
                f"seed{n}": seed(student, n) - seed(finetune, n) for n in range(3)
            },
            "finetuned_minus_student": {
                f"seed{n}": seed(finetune, n) - seed(student, n) for n in range(3)
            },
            "energy_below_greedy": cell("greedy", "paper_energy_kj")
            - cell(finetune, "paper_energy_kj"),
            "energy_above_students": cell(finetune, "paper_energy_kj")
            - cell(student, "paper_energy_kj"),
        }
    out["sac_tla_finetune"]["periodic"] = _periodic_span(
        results, "sac_tla_finetune_paper", 3, 60_000
    )
    out["sac_critic_ln_finetune"]["periodic"] = _periodic_span(
        results, "sac_critic_ln_finetune_paper", 3, 150_000
    )
    return out


def _chain_figures(results: Path) -> dict[str, dict]:
    """Issue 37's chain: the wall hours of each seed's whole chain (those with every stage)
    and the planner's lead in return over its DAgger stages' students."""
    records = [
        json.loads(p.read_text()) for p in sorted((results / CHAIN_RUNS).glob("*/chain.json"))
    ]
    hours = [sum(s["wall_seconds"] for s in r.values()) / 3600 for r in records if len(r) == 3]
    board = pd.read_csv(results / "leaderboard.csv").set_index("name")
    seeds = pd.read_csv(results / "leaderboard_seeds.csv")
    students = seeds[seeds["name"].isin(["chain_dagger", "chain_dagger2"])]["paper_return"]
    gaps = [float(board.loc["mppi", "paper_return"] - r) for r in students]
    chain = {"hours_low": min(hours), "hours_high": max(hours)} if hours else {}
    if gaps:
        chain |= {"return_gap_low": min(gaps), "return_gap_high": max(gaps)}
    if "mppi_64x30x3_chain_student" in board.index and "mppi_student" in board.index:
        # the quarter planner's return short of the full planner with the flat student's
        quarter = board.loc["mppi_64x30x3_chain_student", "paper_return"]
        chain["quarter_planner_gap"] = float(board.loc["mppi_student", "paper_return"] - quarter)
    return {"chain": chain}


def _label_error_figures(results: Path) -> dict[str, dict]:
    """The chain student's error on its own labels and on its sibling runs', against the
    floor no student passes: one teacher draw's variance, ``spread^2 N / (N - 1)`` from the
    draws' root mean square distance to their mean over ``N`` draws."""
    if not (results / LABEL_ERROR).exists() or not (results / DRAWS).exists():
        return {}
    runs = _read(results, LABEL_ERROR)["runs"]
    draws = _read(results, DRAWS)
    n = int(draws["source"]["draws"])
    floor = draws["rows"]["mean_of_4"]["spread"] ** 2 * n / (n - 1)
    own = runs[OWN_LABELS]["action_error"]
    others = [row["action_error"] for name, row in runs.items() if name != OWN_LABELS]
    sibling = sum(others) / len(others)
    board = pd.read_csv(results / "leaderboard.csv").set_index("name")
    mirror = {}
    if "dagger_set_mirror_strong" in board.index:
        gap = board.loc["dagger_set_mirror_strong", "unseen_aoi"] - board.loc["mppi", "unseen_aoi"]
        mirror = {"mirror": {"unseen_gap_to_planner": float(gap)}}
    return mirror | {
        "label_error": {
            "floor": floor,
            "own_x_floor": own / floor,
            "siblings_mean": sibling,
            "siblings_x_floor": sibling / floor,
            "siblings_x_own": sibling / own,
        }
    }


def derived(results: Path) -> dict[str, object]:
    """The page's derived figures (differences, ratios, ranges) from the committed data."""
    figures = {
        **_bench_figures(results),
        **_standard_figures(results),
        **_chain_figures(results),
        **_label_error_figures(results),
    }
    note = "written by python -m marl_uav.results.pages.distillation; do not edit"
    return {"note": note, **_rounded(figures)}
