"""Table writers of docs/results.md (:mod:`marl_uav.results.tables` blocks)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from marl_uav.results.tables import TableError

# quick/summary.csv's algorithm -> the row label of the quick-budget tables
QUICK_LABELS = {
    "sac_tla": "SAC-TLA",
    "sac": "SAC",
    "td3": "TD3",
    "tqc": "TQC",
    "ppo": "PPO",
    "greedy": "greedy",
    "static": "static",
    "random": "random",
    "sac_tla_no_window": "SAC-TLA w/o window (`model.window=1`)",
    "sac_tla_no_layer_norm": "SAC-TLA w/o layer norm",
    "sac_tla_no_attention": "SAC-TLA w/o attention",
    "sac_tla_single_bf": "SAC-TLA, single-UAV transmission",
    "greedy_single_bf": "greedy, single-UAV transmission",
    "static_single_bf": "static, single-UAV transmission",
}
# the generalisation bench's method -> its row label
LAYOUT_LABELS = {"mppi": "mppi (privileged)", "greedy": "greedy", "static": "static"}


def _json(results: Path, file: str) -> Any:
    path = results / file
    if not path.is_file():
        raise TableError(f"no file {file} under {results.name}/")
    return json.loads(path.read_text())


def _lines(header: list[str], align: str, rows: list[list[str]]) -> str:
    """A Markdown table; ``align`` has one ``l`` or ``r`` per column."""
    lines = ["| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join("---:" if a == "r" else "---" for a in align) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def planning(results: Path, file: str = "planning/mppi_grid.json") -> str:
    """The planning reference: MPPI at each samples x horizon (and the heuristics) on the
    same episodes, AoI +- its spread over the episodes; the default row in bold."""
    data = _json(results, file)
    rows = []
    for r in data["rows"]:
        bold = r["policy"] == data["default"]
        aoi = f"{r['time_avg_aoi']:.3f} +- {r['time_avg_aoi_std']:.2f}"
        energy = f"{r['energy_kj']:.2f}"
        rows.append(
            [
                f"**{r['policy']}**" if bold else r["policy"],
                str(r.get("samples", "")),
                str(r.get("horizon", "")),
                f"**{aoi}**" if bold else aoi,
                f"**{energy}**" if bold else energy,
                f"{r['return_mean']:.2f}",
                f"{r['coverage']:.3f}",
                f"{r['wall_s']:.1f} s",
            ]
        )
    header = ["policy", "samples K", "horizon H", "AoI", "energy kJ", "return", "coverage"]
    return _lines([*header, "wall"], "llllllll", rows)


def layouts(
    results: Path,
    file: str = "generalisation/heuristics_paper.json",
    methods: str = "mppi,greedy,static",
) -> str:
    """The generalisation bench's ``methods`` on the training layout and the unseen ones
    (mean over layouts +- std across them), with the unseen-minus-training AoI gap."""
    data = _json(results, file)
    rows = []
    for method in methods.split(","):
        if method not in data:
            raise TableError(f"{file} has no method {method}")
        train, unseen = data[method]["training_layout"], data[method]["unseen_layouts"]
        gap = unseen["time_avg_aoi"] - train["time_avg_aoi"]
        rows.append(
            [
                LAYOUT_LABELS.get(method, method),
                f"{train['time_avg_aoi']:.2f}",
                f"{unseen['time_avg_aoi']:.2f} +- {unseen['time_avg_aoi_layout_std']:.2f}",
                f"{gap:+.2f}",
                f"{unseen['energy_kj']:.1f}",
                f"{unseen['coverage']:.3f}",
            ]
        )
    header = [
        "method",
        "training layout AoI",
        "unseen layouts AoI (+- across layouts)",
        "unseen minus training",
        "energy kJ (unseen)",
        "coverage (unseen)",
    ]
    return _lines(header, "llllll", rows)


def quick(results: Path, rows: str, file: str = "quick/summary.csv") -> str:
    """The quick-budget ``rows`` (``algorithm`` names, comma-separated) of ``summary.csv``:
    AoI +- std over seeds (a deterministic heuristic's is 0, so left out), energy, Q,
    coverage, seeds, and frames (``heuristic`` for a method that does not train)."""
    path = results / file
    if not path.is_file():
        raise TableError(f"no file {file} under {results.name}/")
    summary = pd.read_csv(path).set_index("algorithm")
    out = []
    for name in rows.split(","):
        if name not in summary.index:
            raise TableError(f"{file} has no row {name}")
        r = summary.loc[name]
        aoi = f"{r['time_avg_aoi']:.2f}"
        if r["seeds"] > 1 and r["time_avg_aoi_std"] > 0:
            aoi += f" +- {r['time_avg_aoi_std']:.2f}"
        frames = f"{r['frames']:,.0f}" if r["frames"] > 0 else "heuristic"
        out.append(
            [
                QUICK_LABELS.get(name, name),
                aoi,
                f"{r['energy_kj']:.2f}",
                f"{r['q_fraction']:.3f}",
                f"{r['coverage']:.3f}",
                str(int(r["seeds"])),
                frames,
            ]
        )
    header = [
        "method",
        "time-averaged AoI (slots)",
        "energy (kJ / episode)",
        "Q",
        "coverage",
        "seeds",
        "frames",
    ]
    return _lines(header, "lllllll", out)


def export_drift(results: Path, export: str, check: str, run: str, processor: str) -> str:
    """``export`` scored on another processor (``check``, a key of ``exports/checks.json``)
    against its ``run``'s ``evaluation.json`` (a run folder under ``results``): AoI and
    energy, and how many standard errors of the run's mean each lies from the run's."""
    checks = _json(results, "exports/checks.json")["checks"]
    if check not in checks:
        raise TableError(f"exports/checks.json has no check {check}")
    evaluation = _json(results, f"{run}/evaluation.json")
    scored = checks[check]
    errors = [
        abs(scored[key] - evaluation[key])
        / (evaluation[f"{key}_std"] / evaluation["episodes"] ** 0.5)
        for key in ("time_avg_aoi", "energy_kj")
    ]
    row = [
        f"`{export}`",
        processor,
        f"{scored['time_avg_aoi']:.4f} / {scored['energy_kj']:.3f}",
        f"{evaluation['time_avg_aoi']:.4f} / {evaluation['energy_kj']:.3f}",
        f"{errors[0]:.1f} / {errors[1]:.1f}",
    ]
    header = [
        "export",
        "processor",
        "AoI / energy, 64 held-out episodes",
        "the run's `evaluation.json`",
        "standard errors of the mean apart",
    ]
    return _lines(header, "lllll", [row])


def derived(results: Path) -> dict[str, Any]:
    """The energy savings the page's prose states, in per cent of greedy's energy: the
    planning grid's MPPI rows from horizon 10 on (3 iterations, ``method=mppi``; lowest and
    highest) and the privileged planner on the training and the unseen layouts."""
    grid = _json(results, "planning/mppi_grid.json")["rows"]
    greedy = next(r for r in grid if r["policy"] == "greedy")["energy_kj"]
    saved = [
        100 * (1 - r["energy_kj"] / greedy)
        for r in grid
        if r.get("method") == "mppi" and r.get("iterations") == 3 and r.get("horizon", 0) >= 10
    ]
    bench = _json(results, "generalisation/heuristics_paper.json")
    layouts = {
        kind: 100 * (1 - bench["mppi"][kind]["energy_kj"] / bench["greedy"][kind]["energy_kj"])
        for kind in ("training_layout", "unseen_layouts")
    }
    return {
        "planning": {"energy_saved_low_pct": min(saved), "energy_saved_high_pct": max(saved)},
        "layouts": {f"mppi_energy_saved_{kind}_pct": v for kind, v in layouts.items()},
    }
