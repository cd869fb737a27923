"""``python -m marl_uav.results.reproduce [ROW ...|all] [--dry-run] [--jobs N] [LAUNCHER]``.

Every reported row (``marl_uav.experiments.records``) from one command: it trains what is
missing, resumes what is partial from its checkpoint, skips what is finished, runs a row's
dependencies first, then turns each finished run into results as data (the run folder
without checkpoints, logs or locks, machine paths made relative, under ``docs/results``),
runs the evaluations that score it and writes the leaderboard again (one runner at a time,
in a fresh process: ``leaderboard.tabulate``).

Training goes through Hydra's multirun, one sweep per row over its missing seeds with
``resume=true`` (a finished job is skipped, an interrupted one resumes), so the engine is
Hydra's launcher: any ``hydra/launcher=...`` (``joblib_2``, ``slurm``, ``submitit_local``)
or ``hydra.launcher.*`` argument is handed to it. A row pinned to a commit trains in a git
work tree of that commit under ``<runs>/trees/``. A row that fails leaves the others going;
the rows that depend on it are reported as blocked, and the end lists each failure with
its log. A chain row (``Record.chain``: a stage of an expert-iteration chain) runs the chain
app up to its stage instead, one process per seed, ``--jobs N`` seeds side by side.

``--dry-run`` runs nothing: each row's state (done, done but unscored, finished but not
yet results, partial at N frames, missing, or a run folder that does not match its record)
and the compute left, estimated from the recorded wall times of its finished seeds. It
reads the run folders only (no torch), in a few seconds for every row.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import math
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from marl_uav.experiments.record_sets import load_records, records_by_name, with_dependencies
from marl_uav.experiments.records import EXPORTS, RECORDS, Record, read_json, run_commit
from marl_uav.results.chains import stage_finished, stage_problems, train_chain_row
from marl_uav.results.snapshots import relative_paths as _relative_paths
from marl_uav.results.snapshots import snapshot

REPO = Path(__file__).resolve().parents[2]
DEFAULT_RESULTS = REPO / "docs" / "results"
DEFAULT_RUNS = REPO / "multirun" / "results"
# Keys whose value never changes a run's result (or is the runner's own), left out when a
# run folder's overrides are checked against its record.
IGNORED_KEYS = {
    "seed",
    "resume",
    "trainer.progress",
    "trainer.num_threads",
    "trainer.max_wall_seconds",
    "device",
}
# Keys that hold a path: only the last part is compared (the folders move when committed).
PATH_KEYS = {"algorithm.init_actor", "algorithm.proposal"}


@dataclass
class SeedState:
    """Where one seed of a row stands."""

    seed: int
    state: str  # done | finished | partial | missing | mismatch
    frames: float = 0.0
    total_frames: float = 0.0
    wall_seconds: float = math.nan
    commit: str = ""
    problems: list[str] = field(default_factory=list)
    # evaluations that score the row but are not there yet: "paper", "unseen"
    unscored: list[str] = field(default_factory=list)


@dataclass
class RowState:
    record: Record
    seeds: list[SeedState]

    @property
    def done(self) -> bool:
        return all(s.state == "done" and not s.unscored for s in self.seeds)

    def estimate_seconds(self) -> float:
        """Compute left: the mean wall time of the finished seeds for each seed to train
        (for a partial one, the fraction of its budget left). NaN when no seed finished."""
        known = [s.wall_seconds for s in self.seeds if s.state in ("done", "finished")]
        known = [w for w in known if math.isfinite(w)]
        per_seed = sum(known) / len(known) if known else math.nan
        left = 0.0
        for s in self.seeds:
            if s.state in ("missing", "mismatch"):
                left += per_seed
            elif s.state == "partial" and s.total_frames:
                left += per_seed * max(0.0, 1 - s.frames / s.total_frames)
        return left

    def line(self) -> str:
        """One line: the row, its seeds' states, the commit(s) and the compute left."""
        r = self.record
        done = [s for s in self.seeds if s.state == "done"]
        commits = sorted({s.commit for s in done if s.commit})
        parts = [f"{r.name}: {len(done)}/{len(self.seeds)} seeds done"]
        if commits:
            parts[0] += f" ({', '.join(commits)})"
        for s in self.seeds:
            if s.state == "partial":
                parts.append(f"seed {s.seed} partial at {s.frames:,.0f} of {s.total_frames:,.0f}")
            elif s.state == "finished":
                parts.append(f"seed {s.seed} finished, not yet results")
            elif s.state in ("missing", "mismatch"):
                parts.append(f"seed {s.seed} {s.state}")
            if s.unscored:
                parts.append(f"seed {s.seed} unscored on {'+'.join(s.unscored)}")
            parts.extend(f"seed {s.seed}: {p}" for p in s.problems)
        left = self.estimate_seconds()
        if not math.isfinite(left):
            parts.append("compute unknown (no finished seed)")
        elif left > 0:
            parts.append(f"~{left / 3600:.1f} h left")
        state = "done" if self.done else "todo"
        return f"[{state}] " + "; ".join(parts)


def _overrides(run_dir: Path) -> list[str] | None:
    import yaml

    path = run_dir / ".hydra" / "overrides.yaml"
    if not path.exists():
        return None
    return list(yaml.safe_load(path.read_text()) or [])


def _value(text: str) -> Any:
    """An override's value as Hydra reads it: a multirun writes ``true`` back as ``True``."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _as_dict(overrides: Sequence[str]) -> dict[str, Any]:
    out = {}
    for item in overrides:
        key, _, value = item.partition("=")
        key = key.lstrip("+~")
        if key in IGNORED_KEYS or key.startswith("hydra"):
            continue
        if key in PATH_KEYS and value not in ("null", ""):
            value = Path(value).name
        out[key] = _value(value)
    return out


def config_problems(record: Record, run_dir: Path, seed: int, runs: Path) -> list[str]:
    """How a run folder differs from its record: overrides, seed, pinned commit (a chain
    row's: its stage's config against the stage's overrides, ``results.chains``)."""
    problems = []
    if record.chain:
        problems = stage_problems(record, run_dir, seed, runs, IGNORED_KEYS, PATH_KEYS, _value)
    elif (saved := _overrides(run_dir)) is None:
        return [f"{run_dir} has no .hydra/overrides.yaml to check against its record"]
    else:
        want, have = _as_dict(record.train_overrides(runs, seed)), _as_dict(saved)
        for key in sorted(set(want) | set(have)):
            if want.get(key) != have.get(key):
                problems.append(f"{key}: run {have.get(key)!r}, record {want.get(key)!r}")
        seeds = [o.partition("=")[2] for o in saved if o.partition("=")[0] == "seed"]
        if seeds and int(seeds[0]) != seed:
            problems.append(f"seed: run {seeds[0]}, record {seed}")
    git = read_json(run_dir / "git.json")
    if record.commit and git.get("commit") and not git["commit"].startswith(record.commit[:7]):
        problems.append(f"commit: run {git['commit'][:10]}, record {record.commit[:10]}")
    return problems


def _last_metrics(run_dir: Path) -> dict[str, str]:
    path = run_dir / "metrics.csv"
    if not path.exists():
        return {}
    rows = list(csv.DictReader(path.open()))
    return rows[-1] if rows else {}


def _total_frames(run_dir: Path) -> float:
    import yaml

    try:
        config = yaml.safe_load((run_dir / "config.yaml").read_text()) or {}
        return float((config.get("trainer") or {}).get("total_frames", 0))
    except (OSError, ValueError, AttributeError):
        return 0.0


def _checkpoint_progress(run_dir: Path) -> tuple[float, float]:
    """Frames and wall seconds of a run's last checkpoint (torch is imported only here)."""
    import torch

    state = torch.load(
        run_dir / "checkpoints" / "last.pt", map_location="cpu", weights_only=True, mmap=True
    )
    return float(state.get("frames", 0)), float(state.get("wall_seconds") or "nan")


def _finished(record: Record, run_dir: Path, last: dict[str, str] | None = None) -> bool:
    """``results.runs.Run.finished`` without loading the run (that reader imports torch
    through the algorithms' package; the dry run stays at plain files): the final evaluation
    written at the budget (a heuristic's at frame 0; a chain stage's: the chain is past it).
    ``last``: the metrics row, if read."""
    if record.chain:
        return stage_finished(record, run_dir)
    if not (run_dir / "evaluation.json").exists():
        return False
    frames = float((_last_metrics(run_dir) if last is None else last).get("frames") or 0)
    return frames == 0 or frames >= _total_frames(run_dir)


def scored(record: Record, results: Path, seed: int) -> list[str]:
    """The evaluations that score the row and are missing for ``seed``."""
    missing = []
    if record.paper and not (results / record.paper.format(seed=seed)).exists():
        missing.append("paper")
    if record.unseen:
        path = record.unseen.split("#")[0].format(seed=seed)
        if not (results / path).exists():
            missing.append("unseen")
    return missing


def seed_state(record: Record, seed: int, results: Path, runs: Path) -> SeedState:
    """One seed's state: its committed folder first, else its folder under the runs root."""
    committed, running = record.committed(results, seed), record.running(runs, seed)
    for folder, finished_state in ((committed, "done"), (running, "finished")):
        if not (folder / "config.yaml").exists():
            continue
        last = _last_metrics(folder)
        state = SeedState(
            seed,
            "missing",
            frames=float(last.get("frames") or 0),
            total_frames=_total_frames(folder),
            wall_seconds=float(last.get("wall_seconds") or "nan"),
            commit=run_commit(folder),
        )
        state.problems = config_problems(record, folder, seed, runs)
        if state.problems:
            state.state = "mismatch"
        elif _finished(record, folder, last):
            state.state = finished_state
        elif folder == running and (folder / "checkpoints" / "last.pt").exists():
            state.state = "partial"
            state.frames, state.wall_seconds = _checkpoint_progress(folder)
        else:
            continue
        if state.state == "done":
            state.unscored = scored(record, results, seed)
        return state
    return SeedState(seed, "missing")


def row_state(record: Record, results: Path, runs: Path) -> RowState:
    return RowState(record, [seed_state(record, s, results, runs) for s in record.seeds])


# --- running ---------------------------------------------------------------------------


def _worktree(commit: str, runs: Path) -> Path:
    """A git work tree of ``commit`` under ``<runs>/trees`` (made once)."""
    tree = runs / "trees" / commit[:10]
    if not tree.exists():
        tree.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), commit],
            check=True,
            capture_output=True,
        )
    return tree


def _run_logged(cmd: list[str], log: Path, cwd: Path, env: dict[str, str]) -> int:
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as out:
        out.write(f"\n$ {' '.join(cmd)}\n")
        out.flush()
        return subprocess.run(
            cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT
        ).returncode


def _env(tree: Path | None) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return env


def train_row(
    record: Record,
    seeds: Sequence[int],
    runs: Path,
    launcher: Sequence[str],
    log: Path,
    jobs: int = 1,
) -> int:
    """One Hydra multirun over ``seeds`` with ``resume=true``: missing jobs start, partial
    ones resume from their checkpoints, finished ones are skipped. A chain row runs its
    chain up to its stage per seed, ``jobs`` seeds at a time (``results.chains``)."""
    tree = _worktree(record.commit, runs) if record.commit else None
    if record.chain:
        cwd = tree or REPO
        run = functools.partial(_run_logged, cwd=cwd, env=_env(tree))
        return train_chain_row(record, seeds, runs, log, run, cwd, jobs)
    cmd = [
        sys.executable,
        "-m",
        "marl_uav.train",
        "-m",
        # a path with {seed} (a fine-tune's student) follows each job's seed
        *(o.replace("{seed}", "${seed}") for o in record.train_overrides(runs)),
        f"seed={','.join(map(str, seeds))}",
        f"hydra.sweep.dir={runs / record.sweep}",
        "hydra.sweep.subdir=" + record.subdir.replace("{seed}", "${seed}"),
        "resume=true",
        *launcher,
    ]
    return _run_logged(cmd, log, tree or REPO, _env(tree))


def score(record: Record, seed: int, results: Path, runs: Path, log: Path) -> int:
    """Run the evaluations that score ``seed`` and are missing; 0 when all are there."""
    run_dir = record.running(runs, seed)
    status = 0
    if "paper" in scored(record, results, seed):
        out = runs / "eval" / f"{record.name}_seed{seed}"
        cmd = [
            sys.executable,
            "-m",
            "marl_uav.evaluate",
            f"checkpoint={run_dir}",
            "scenario.resample_sns=false",
            "episodes=64",
            "seed=999",
            "gif=false",
            f"hydra.run.dir={out}",
        ]
        status |= _run_logged(cmd, log, REPO, _env(None))
        if (out / "evaluation.json").exists():
            dest = results / record.paper.format(seed=seed)
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(_relative_paths((out / "evaluation.json").read_text(), runs))
    if "unseen" in scored(record, results, seed):
        path, _, key = record.unseen.partition("#")
        dest = results / path.format(seed=seed)
        dest.parent.mkdir(parents=True, exist_ok=True)
        which = ["--scenario", "paper", "--methods", key] if key else []
        source = [] if key else ["--checkpoint", str(run_dir), "--methods", "checkpoint"]
        cmd = [
            sys.executable,
            "-m",
            "marl_uav.experiments.research.generalisation",
            *source,
            *which,
            "--episodes",
            "8",
            "--threads",
            "1",
            "--no-progress",
            "--json",
            str(dest),
            *record.unseen_args,
        ]
        table = dest.with_suffix(".txt")
        with table.open("w") as out:
            status |= subprocess.run(cmd, cwd=REPO, env=_env(None), stdout=out).returncode
        table.write_text(_relative_paths(table.read_text(), runs))
    return status


def export(record: Record, seed: int, results: Path, runs: Path, log: Path) -> int:
    """Write the policy exports (``EXPORTS``) made from ``seed`` of ``record`` that are missing."""
    status = 0
    for name, (row, from_seed) in EXPORTS.items():
        out = results / "policies" / f"{name}.pt"
        if row != record.name or from_seed != seed or out.exists():
            continue
        run_dir = record.running(runs, seed)
        committed = record.committed(results, seed)
        source = os.path.relpath(committed, REPO) if committed.is_relative_to(REPO) else committed
        cmd = [sys.executable, "-m", "marl_uav.training.checkpoint", "export", str(run_dir)]
        cmd += [str(out), "--run", str(source)]
        out.parent.mkdir(parents=True, exist_ok=True)
        status |= _run_logged(cmd, log, REPO, _env(None))
    return status


@dataclass
class Outcome:
    record: Record
    status: str  # done | failed | blocked
    detail: str = ""


def reproduce(
    names: Sequence[str],
    records: Sequence[Record],
    results: Path,
    runs: Path,
    launcher: Sequence[str] = (),
    figures: bool = True,
    jobs: int = 1,
    seeds: Sequence[int] | None = None,
) -> list[Outcome]:
    """Bring ``names`` (and what they depend on) to done, or their ``seeds`` only; one
    progress line per row."""
    table = records_by_name(records)
    order = with_dependencies(names, table)
    outcomes: dict[str, Outcome] = {}
    for full in order:
        failed = [d for d in full.depends if outcomes[d].status != "done"]
        if failed:
            outcomes[full.name] = Outcome(full, "blocked", f"by {', '.join(failed)}")
            print(f"[blocked] {full.name}: its dependency {', '.join(failed)} did not finish")
            continue
        chosen = tuple(s for s in full.seeds if seeds is None or s in seeds)
        if not chosen:
            done = row_state(full, results, runs).done
            outcomes[full.name] = Outcome(full, "done" if done else "skipped", "no seed asked")
            print(f"[skip] {full.name}: none of its seeds {list(full.seeds)} is in --seeds")
            continue
        record = dataclasses.replace(full, seeds=chosen)  # the row, at the asked seeds
        state = row_state(record, results, runs)
        log = runs / "logs" / f"{record.name}.log"
        start = time.monotonic()
        mismatched = [s for s in state.seeds if s.state == "mismatch"]
        if mismatched:
            detail = "; ".join(f"seed {s.seed}: {', '.join(s.problems)}" for s in mismatched)
            outcomes[record.name] = Outcome(record, "failed", f"run folder differs: {detail}")
            print(f"[failed] {record.name}: a run folder does not match its record: {detail}")
            continue
        # A dependency's students are read from the runs root: a done row still trains
        # there when a row that depends on it needs its checkpoint.
        needed = any(record.name in r.depends for r in order)
        to_train = [
            s.seed
            for s in state.seeds
            if s.state in ("missing", "partial")
            or (needed and not (record.running(runs, s.seed) / "checkpoints").exists())
            or (s.unscored and not (record.running(runs, s.seed) / "checkpoints").exists())
        ]
        status = 0
        if to_train:
            print(f"[run] {record.name}: training seeds {to_train} (log {log})", flush=True)
            status = train_row(record, to_train, runs, launcher, log, jobs)
        for seed in record.seeds:
            running = record.running(runs, seed)
            if seed_state(record, seed, results, runs).state == "finished" or (
                seed in to_train and _finished(record, running)
            ):
                snapshot(running, record.committed(results, seed), runs, bool(record.chain))
            if (record.committed(results, seed) / "evaluation.json").exists():
                status |= score(record, seed, results, runs, log)
            if _finished(record, running):
                status |= export(record, seed, results, runs, log)
        final = row_state(record, results, runs)
        minutes = (time.monotonic() - start) / 60
        if final.done and status == 0:
            outcomes[record.name] = Outcome(full, "done")
            print(f"[done] {record.name} ({minutes:.1f} min)", flush=True)
        else:
            outcomes[record.name] = Outcome(full, "failed", f"see {log}")
            print(f"[failed] {record.name} ({minutes:.1f} min): {final.line()}; log {log}")
    if any(o.status == "done" for o in outcomes.values()):
        from marl_uav.results.leaderboard import tabulate

        tabulate(results, records, REPO, runs / ".tabulate.lock")
        if figures and results == DEFAULT_RESULTS:
            subprocess.run(
                [sys.executable, "-m", "marl_uav.results.plots", f"results={results}"],
                cwd=REPO,
                check=False,
            )
    return list(outcomes.values())


def _parse(argv: Sequence[str]) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.results.reproduce",
        description="Train, resume, score and tabulate the reported rows (docs/results.md).",
    )
    parser.add_argument("rows", nargs="*", help="row names, or 'all' (default: all)")
    parser.add_argument("--dry-run", action="store_true", help="list each row's state only")
    parser.add_argument("--records", type=Path, help="a yaml file of records (default: built-in)")
    parser.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="results folder")
    parser.add_argument("--runs", type=Path, default=DEFAULT_RUNS, help="where runs train")
    parser.add_argument("--no-figures", action="store_true", help="skip redrawing the figures")
    parser.add_argument(
        "--jobs", type=int, default=1, help="chain rows: seeds run side by side (default 1)"
    )
    parser.add_argument(
        "--seeds", default=None, help="comma-separated: only these seeds of each row (0,1)"
    )
    args, rest = parser.parse_known_args(list(argv))
    # Hydra's key=value arguments land among the rows (a positional list): take them back.
    rest += [a for a in args.rows if "=" in a]
    args.rows = [a for a in args.rows if "=" not in a]
    launcher = [a for a in rest if a.startswith(("hydra/launcher=", "hydra.launcher."))]
    unknown = [a for a in rest if a not in launcher]
    if unknown:
        parser.error(f"unknown arguments {unknown}; Hydra's launcher is hydra/launcher=NAME")
    return args, launcher


def main(argv: Sequence[str] | None = None) -> int:
    args, launcher = _parse(sys.argv[1:] if argv is None else argv)
    try:
        records = load_records(args.records) if args.records else RECORDS
        table = records_by_name(records)
        names = list(table) if not args.rows or args.rows == ["all"] else args.rows
        order = with_dependencies(names, table)
    except (KeyError, ValueError, OSError) as err:
        message = err.args[0] if isinstance(err, KeyError) else err
        print(f"marl_uav.results.reproduce: error: {message}", file=sys.stderr)
        return 2
    results, runs = args.results.resolve(), args.runs.resolve()
    if args.dry_run:
        states = [row_state(r, results, runs) for r in order]
        for state in states:
            print(state.line())
        estimates = [s.estimate_seconds() for s in states if not s.done]
        left = sum(e for e in estimates if math.isfinite(e))
        unknown = sum(not math.isfinite(e) for e in estimates)
        more = f" and {unknown} rows with no finished seed to estimate from" if unknown else ""
        print(
            f"{len(states) - len(estimates)} of {len(states)} rows done; "
            f"~{left / 3600:.1f} h of compute left{more}"
        )
        return 0
    try:
        seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",")]
    except ValueError:
        seeds = []
    if args.jobs < 1 or seeds == []:
        message = f"--jobs must be >= 1 (got {args.jobs}) and --seeds integers like 0,1"
        print(f"marl_uav.results.reproduce: error: {message}, got {args.seeds!r}", file=sys.stderr)
        return 2
    outcomes = reproduce(
        names, records, results, runs, launcher, not args.no_figures, args.jobs, seeds
    )
    bad = [o for o in outcomes if o.status != "done"]
    print(f"{len(outcomes) - len(bad)} of {len(outcomes)} rows done")
    for o in bad:
        print(f"  {o.status}: {o.record.name} {o.detail}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
