"""One table of every reported row: ``docs/results/leaderboard.csv`` and its rendering.

Each row of the experiment records (``marl_uav.experiments.records``) once, from the committed
run folders and evaluation files only (nothing is run): for the paper layout (64 held-out
episodes from seed 999) and for the 16 unseen layouts of the generalisation bench, the
time-averaged AoI, the energy and the return, each a mean over seeds with its 95 %
interval; the interquartile mean and its stratified-bootstrap interval (rliable) beside the
paper layout's return and AoI; the decision cost where it was measured
(``docs/results/bench/decision_cost.json``); training frames, wall hours and the commits.
Rows are sorted by the paper layout's return, the objective the reward defines.

The interval: over seeds (percentile bootstrap, ``runs.mean_ci``) when a row has two seeds
or more; for one seed, the normal interval of the mean over its episodes (``ci_over`` says
which). With 3-5 seeds, read it as a spread, not a test; ``leaderboard_seeds.csv`` holds each seed's
scores (what the docs quote per seed); ``leaderboard_pairs.csv`` holds the
probability that the top learner's seed beats the next learner's (rliable), with its
interval.

    python -m marl_uav.results.leaderboard [--results docs/results]   # tables and README
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import math
import re
import subprocess
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from marl_uav.experiments.records import LEADERBOARD, RECORDS, Record, read_json, run_commit
from marl_uav.results.quotes import SEEDS, pages, refresh_pages

PAIRS = "leaderboard_pairs.csv"
RENDERED = "leaderboard.md"
DECISION_COST = "bench/decision_cost.json"
# The evaluations and the metrics each reports.
EVALUATIONS = ("paper", "unseen")
METRICS = {"aoi": "time_avg_aoi", "energy_kj": "energy_kj", "return": "return_mean"}
# Bootstrap resamples of the stratified intervals (a fixed seed: the table regenerates equal).
REPS = 1000
Z95 = 1.959963984540054
# The README shows the top rows of this many; docs/results.md shows all.
SHORT_ROWS = 8
# The tables in the docs live between these markers, written by write_leaderboard.
MARKER = "<!-- leaderboard:{which} (python -m marl_uav.results.leaderboard writes it) -->"
END = "<!-- /leaderboard -->"
BLOCK = re.compile(re.escape(MARKER).replace(re.escape("{which}"), r"(\S+)"))
# The rows of the paper's comparison block: the learners, heuristics and ablations at 200k frames.
COMPARISON_KINDS = ("comparison", "ablation")


def paper_scores(record: Record, results: Path, seed: int) -> dict[str, Any]:
    """The paper layout's evaluation of one seed (``{}`` when not scored there)."""
    if record.paper == "":
        return {}
    if record.paper is None:
        return read_json(record.committed(results, seed) / "evaluation.json")
    return read_json(results / record.paper.format(seed=seed))


def unseen_scores(record: Record, results: Path, seed: int) -> dict[str, Any]:
    """The generalisation bench's mean over the unseen layouts of one seed (or ``{}``)."""
    if not record.unseen:
        return {}
    path, _, key = record.unseen.partition("#")
    data = read_json(results / path.format(seed=seed))
    return (data.get(key or "checkpoint") or {}).get("unseen_layouts", {})


def _interval(values: np.ndarray, stds: np.ndarray, episodes: np.ndarray) -> tuple[float, ...]:
    """Mean and 95 % interval: over seeds, else over one seed's episodes."""
    from marl_uav.results.runs import mean_ci

    if values.size >= 2:
        return mean_ci(values)
    if values.size == 1 and np.isfinite(stds[0]) and episodes[0] > 0:
        half = Z95 * stds[0] / math.sqrt(episodes[0])
        return float(values[0]), float(values[0] - half), float(values[0] + half)
    return (float(values[0]) if values.size else math.nan), math.nan, math.nan


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """rliable 1.2 draws its resamples from NumPy's global RNG (``np.random.choice`` in
    ``StratifiedBootstrap.update_indices``), whatever ``random_state`` says: seed it here so
    the table regenerates equal, and give the caller's RNG state back. Also quiets arch's
    notice that ``random_state`` is on its way out."""
    state = np.random.get_state()  # noqa: NPY002  (what rliable reads)
    np.random.seed(seed)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def iqm_interval(values: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """rliable's interquartile mean over seeds and its stratified-bootstrap 95 % interval."""
    from rliable import library as rly
    from rliable import metrics

    values = values[np.isfinite(values)]
    if values.size < 2:
        return (float(values[0]) if values.size else math.nan), math.nan, math.nan
    if np.ptp(values) == 0:  # a deterministic method: every seed the same
        return float(values[0]), float(values[0]), float(values[0])
    with _seeded(seed):
        point, interval = rly.get_interval_estimates(
            {"row": values.reshape(-1, 1)},
            lambda x: np.array([metrics.aggregate_iqm(x)]),
            reps=REPS,
            random_state=np.random.RandomState(seed),
        )
    return float(point["row"][0]), float(interval["row"][0, 0]), float(interval["row"][1, 0])


def _metrics(record: Record, results: Path, seed: int) -> pd.DataFrame:
    path = record.committed(results, seed) / "metrics.csv"
    return pd.read_csv(path) if path.exists() else pd.DataFrame()


def _frames_and_hours_of(metrics: pd.DataFrame) -> tuple[float, float]:
    """One run's training frames and wall hours from its ``metrics.csv`` (NaN if empty)."""
    if not len(metrics):
        return math.nan, math.nan
    frames = float(metrics["frames"].max()) if "frames" in metrics else 0.0
    seconds = metrics["wall_seconds"].iloc[-1] if "wall_seconds" in metrics else math.nan
    return frames, float(seconds) / 3600


def _frames_and_hours(record: Record, results: Path, seeds: Sequence[int]) -> tuple[float, float]:
    """Mean training frames and wall hours over the seeds' ``metrics.csv`` (NaN if none)."""
    pairs = [_frames_and_hours_of(_metrics(record, results, s)) for s in seeds]
    frames = [f for f, _ in pairs if not math.isnan(f)]
    hours = [h for _, h in pairs if not math.isnan(h)]
    return (
        float(np.mean(frames)) if frames else math.nan,
        float(np.mean(hours)) if hours else math.nan,
    )


def _commits(record: Record, results: Path, seeds: Sequence[int]) -> str:
    names = sorted({run_commit(record.committed(results, s)) for s in seeds})
    return "+".join(n for n in names if n != "?") or "?"


def record_row(record: Record, results: Path, costs: dict[str, float]) -> dict[str, Any] | None:
    """The leaderboard row of one record, from the seeds whose runs are committed."""
    seeds = [s for s in record.seeds if (record.committed(results, s) / "config.yaml").exists()]
    if not seeds:
        return None
    row: dict[str, Any] = {"name": record.name, "label": record.label, "kind": record.kind}
    row["seeds"] = len(seeds)
    for which, read in (("paper", paper_scores), ("unseen", unseen_scores)):
        per_seed = [read(record, results, s) for s in seeds]
        per_seed = [p for p in per_seed if p]
        row[f"{which}_seeds"] = len(per_seed)
        row[f"{which}_ci_over"] = "seeds" if len(per_seed) > 1 else "episodes" if per_seed else ""
        for short, key in METRICS.items():
            values = np.array([p.get(key, math.nan) for p in per_seed], dtype=float)
            stds = np.array([p.get(f"{key}_std", math.nan) for p in per_seed], dtype=float)
            episodes = np.array([p.get("episodes", 0) for p in per_seed], dtype=float)
            mean, low, high = _interval(values, stds, episodes)
            row[f"{which}_{short}"] = mean
            row[f"{which}_{short}_ci_low"], row[f"{which}_{short}_ci_high"] = low, high
            if which == "paper" and short in ("aoi", "return"):
                iqm, ilow, ihigh = iqm_interval(values)
                row[f"paper_{short}_iqm"] = iqm
                row[f"paper_{short}_iqm_ci_low"], row[f"paper_{short}_iqm_ci_high"] = ilow, ihigh
        if which == "paper":
            row["paper_episodes"] = int(per_seed[0].get("episodes", 0)) if per_seed else 0
    row["ms_per_slot"] = costs.get(record.name, math.nan)
    row["frames"], row["wall_hours"] = _frames_and_hours(record, results, seeds)
    row["commit"] = _commits(record, results, seeds)
    return row


def seed_rows(results: Path, records: Sequence[Record] = RECORDS) -> pd.DataFrame:
    """One row per committed seed of every record: its scores on both evaluations (and the
    paper layout's coverage and Q), the AoI averaged over training (``Run.aoi_over_training``),
    frames, wall hours and commit (``leaderboard_seeds.csv``, what the docs quote per seed)."""
    from marl_uav.results.runs import Run

    rows = []
    for record in records:
        for seed in record.seeds:
            if not (record.committed(results, seed) / "config.yaml").exists():
                continue
            row: dict[str, Any] = {"name": record.name, "seed": seed}
            for which, read in (("paper", paper_scores), ("unseen", unseen_scores)):
                scores = read(record, results, seed)
                for short, key in METRICS.items():
                    row[f"{which}_{short}"] = scores.get(key, math.nan)
                if which == "paper":
                    row["paper_coverage"] = scores.get("coverage", math.nan)
                    row["paper_q_fraction"] = scores.get("q_fraction", math.nan)
            curve = _metrics(record, results, seed)  # read once: the curve, frames, hours
            folder = record.committed(results, seed)
            row["aoi_over_training"] = Run(folder, {}, curve).aoi_over_training()
            row["frames"], row["wall_hours"] = _frames_and_hours_of(curve)
            row["commit"] = run_commit(record.committed(results, seed))
            rows.append(row)
    return pd.DataFrame(rows)


def leaderboard(results: Path, records: Sequence[Record] = RECORDS) -> pd.DataFrame:
    """Every record with committed runs, sorted by the paper layout's return (best first);
    rows never scored on the paper layout last, by their unseen return."""
    costs = read_json(results / DECISION_COST).get("ms_per_slot", {})
    rows = [r for r in (record_row(rec, results, costs) for rec in records) if r is not None]
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    table["_paper"] = table["paper_return"].fillna(-math.inf)
    table["_unseen"] = table["unseen_return"].fillna(-math.inf)
    table = table.sort_values(["_paper", "_unseen", "name"], ascending=[False, False, True])
    table["frames"] = table["frames"].round().astype("Int64")  # exact in the CSV
    return table.drop(columns=["_paper", "_unseen"]).reset_index(drop=True)


def top_pair(table: pd.DataFrame, results: Path, records: Sequence[Record]) -> pd.DataFrame:
    """P(a seed of the top learner has a higher paper-layout return than one of the next),
    rliable's probability of improvement with its stratified-bootstrap interval."""
    from rliable import library as rly
    from rliable import metrics

    by_name = {r.name: r for r in records}
    learners = table[
        (table["kind"] != "planner") & (table["paper_seeds"] >= 2) & table["frames"].gt(0)
    ]
    rows = []
    if len(learners) >= 2:
        x, y = (by_name[n] for n in learners["name"].iloc[:2])
        scores = {}
        for record in (x, y):
            values = [paper_scores(record, results, s).get("return_mean") for s in record.seeds]
            scores[record.name] = np.array([v for v in values if v is not None]).reshape(-1, 1)
        pair = {f"{x.name},{y.name}": (scores[x.name], scores[y.name])}
        with _seeded(0):
            point, interval = rly.get_interval_estimates(
                pair,
                metrics.probability_of_improvement,
                reps=REPS,
                random_state=np.random.RandomState(0),
            )
        key = f"{x.name},{y.name}"
        low, high = np.ravel(interval[key])[:2]
        rows.append(
            {
                "x": x.name,
                "y": y.name,
                "metric": "paper_return",
                "probability": float(point[key]),
                "ci_low": float(low),
                "ci_high": float(high),
                "x_seeds": len(scores[x.name]),
                "y_seeds": len(scores[y.name]),
            }
        )
    columns = ["x", "y", "metric", "probability", "ci_low", "ci_high", "x_seeds", "y_seeds"]
    return pd.DataFrame(rows, columns=columns)


def _cell(row: pd.Series, key: str, digits: int) -> str:
    value = row.get(key, math.nan)
    if value is None or not np.isfinite(value):
        return ""
    text = f"{value:.{digits}f}"
    low, high = row.get(f"{key}_ci_low", math.nan), row.get(f"{key}_ci_high", math.nan)
    if np.isfinite(low) and np.isfinite(high) and high > low:
        text += f" [{low:.{digits}f}, {high:.{digits}f}]"
    return text


def render(table: pd.DataFrame, rows: int | None = None) -> str:
    """A Markdown table of the leaderboard (its first ``rows`` rows, or all)."""
    head = (
        "| # | method | seeds | return (paper) | AoI (paper) | energy kJ (paper) "
        "| AoI (unseen) | return (unseen) | ms/slot | frames | hours |"
    )
    lines = [head, "|" + "---|" * 11]
    shown = table if rows is None else table.head(rows)
    for i, row in shown.iterrows():
        frames = row["frames"]
        lines.append(
            "| "
            + " | ".join(
                [
                    str(i + 1),
                    row["label"],
                    str(int(row["seeds"])),
                    _cell(row, "paper_return", 1),
                    _cell(row, "paper_aoi", 2),
                    _cell(row, "paper_energy_kj", 1),
                    _cell(row, "unseen_aoi", 2),
                    _cell(row, "unseen_return", 1),
                    "" if not np.isfinite(row["ms_per_slot"]) else f"{row['ms_per_slot']:.1f}",
                    "" if not np.isfinite(frames) or frames == 0 else f"{frames:,.0f}",
                    "" if not np.isfinite(frames) or frames == 0 else f"{row['wall_hours']:.1f}",
                ]
            )
            + " |"
        )
    return "\n".join(lines)


def render_pairs(pairs: pd.DataFrame) -> str:
    lines = []
    for _, p in pairs.iterrows():
        lines.append(
            f"P({p['x']} > {p['y']}) on the paper layout's return, over their "
            f"{p['x_seeds']} x {p['y_seeds']} seeds: {p['probability']:.2f} "
            f"[{p['ci_low']:.2f}, {p['ci_high']:.2f}] (rliable, stratified bootstrap)."
        )
    return "\n".join(lines)


def replace_block(text: str, which: str, block: str) -> str:
    """``text`` with the marked leaderboard block ``which`` replaced by ``block``.

    Raises:
        ValueError: ``text`` has no such marked block.
    """
    start = MARKER.format(which=which)
    pattern = re.compile(re.escape(start) + r"\n.*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise ValueError(f"no {start} ... {END} block")
    return pattern.sub(lambda _: f"{start}\n{block}\n{END}", text)


def blocks(table: pd.DataFrame, pairs: pd.DataFrame) -> dict[str, str]:
    """The docs' blocks: the README's top rows, docs/results.md's whole table and its
    standard-budget comparison (the paper's learners, heuristics and ablations)."""
    short = render(table, SHORT_ROWS)
    full = render(table) + "\n\n" + render_pairs(pairs)
    comparison = table[table["kind"].isin(COMPARISON_KINDS)].reset_index(drop=True)
    return {"short": short, "full": full.strip(), "comparison": render(comparison)}


def block(which: str, table: pd.DataFrame, pairs: pd.DataFrame) -> str:
    """One marked block: ``short``, ``full``, ``comparison``, or ``rows=NAME,NAME,...`` (those
    rows in the leaderboard's order, for a page that discusses them).

    Raises:
        ValueError: an unknown block, or a row the leaderboard does not have.
    """
    if which.startswith("rows="):
        names = which.removeprefix("rows=").split(",")
        missing = sorted(set(names) - set(table["name"]))
        if missing:
            raise ValueError(f"leaderboard:{which}: no row {', '.join(missing)}")
        return render(table[table["name"].isin(names)].reset_index(drop=True))
    named = blocks(table, pairs)
    if which not in named:
        raise ValueError(f"leaderboard:{which}: not one of {', '.join(named)} or rows=NAME,...")
    return named[which]


def render_blocks(text: str, table: pd.DataFrame, pairs: pd.DataFrame) -> str:
    """``text`` with every marked leaderboard block rendered again from the data."""
    for which in BLOCK.findall(text):
        text = replace_block(text, which, block(which, table, pairs))
    return text


def read_leaderboard(results: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The committed leaderboard and its pairs (``leaderboard.csv``, ``leaderboard_pairs.csv``)."""
    table = pd.read_csv(results / LEADERBOARD, keep_default_na=False, na_values=[""])
    return table, pd.read_csv(results / PAIRS)


def write_leaderboard(
    results: Path, records: Sequence[Record] = RECORDS, docs_root: Path | None = None
) -> pd.DataFrame:
    """Write ``leaderboard.csv``, ``leaderboard_pairs.csv``, ``leaderboard.md`` into
    ``results`` and, given ``docs_root`` (the checkout, for its own results), the marked
    blocks and the quoted numbers of its README.md and docs/*.md."""
    table = leaderboard(results, records)
    if table.empty:
        return table
    pairs = top_pair(table, results, records)
    table.to_csv(results / LEADERBOARD, index=False, float_format="%.6g")
    pairs.to_csv(results / PAIRS, index=False, float_format="%.6g")
    seed_rows(results, records).to_csv(results / SEEDS, index=False, float_format="%.6g")
    # Rendered from the files just written: the docs show what the data holds, digit for digit.
    written, written_pairs = read_leaderboard(results)
    text = blocks(written, written_pairs)
    (results / RENDERED).write_text(
        "# Leaderboard\n\nEvery reported row, sorted by the paper layout's return "
        "(`python -m marl_uav.results.leaderboard` writes this page from "
        f"`{LEADERBOARD}`).\n\n" + text["full"] + "\n"
    )
    if docs_root is not None:  # every page's blocks, then the numbers quoted in prose
        for path in pages(docs_root):
            old = path.read_text()
            new = render_blocks(old, written, written_pairs) if BLOCK.search(old) else old
            if new != old:
                path.write_text(new)
        refresh_pages(docs_root, results)
    return table


def tabulate(results: Path, records: Sequence[Record], repo: Path, lock: Path) -> None:
    """``write_leaderboard`` as a finishing runner calls it, one runner at a time (``lock``,
    a file outside the results). For the checkout's own results and its built-in records,
    in a fresh ``python -m marl_uav.results.leaderboard``: a runner imported the records when
    it started, hours ago, and a row committed since (and quoted in the docs) would be
    dropped from the table, or fail the docs' quotes.

    Raises:
        RuntimeError: the fresh process failed (its command, to run again by hand).
    """
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # released when the file closes
        checkout = results == repo / "docs" / "results"
        if checkout and records is RECORDS:
            command = [sys.executable, "-m", "marl_uav.results.leaderboard"]
            done = subprocess.run(command, cwd=repo, stdout=subprocess.DEVNULL, check=False)
            if done.returncode != 0:
                raise RuntimeError(f"the leaderboard failed: run {' '.join(command[1:])} in {repo}")
            return
        board = records
        if checkout:  # the committed table keeps every built-in row
            own = {r.name for r in records}
            board = (*records, *(r for r in RECORDS if r.name not in own))
        write_leaderboard(results, board, docs_root=repo if checkout else None)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m marl_uav.results.leaderboard")
    parser.add_argument("--results", type=Path, default=Path("docs/results"))
    args = parser.parse_args(argv)
    results = args.results.resolve()
    repo = Path(__file__).resolve().parents[2]
    table = write_leaderboard(results, docs_root=repo if results == repo / "docs/results" else None)
    print(render(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
