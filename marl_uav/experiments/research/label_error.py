"""A DAgger student's fit to labels: those it trained on against those of states it never saw.

    python -m marl_uav.experiments.research.label_error --student SOURCE LABEL_RUN [LABEL_RUN ...]
        [--last-rounds N] [--batch-size 1024] [--json PATH]

DAgger's ``action_error`` in ``metrics.csv`` is the error on minibatches of the labels the
student trains on. A student behind its teacher either falls short of fitting what it saw
(its representation or its optimisation) or fits it and errs on the states it visits (it
generalises badly); the same error on labels it never trained on tells the two apart. Here
the student (``--student``: a DAgger run directory, checkpoint or export) is scored on every
label of each ``LABEL_RUN``'s rounds (a DAgger run directory; its ``labels/round_*`` are only
read): its own run's labels are the ones it trained on; a sibling run's (another seed with
the same teacher) are states a student like it visited and it never saw. Per round: the
labels, ``action_error`` (the squared distance of the student's deterministic action to the
label, summed over the action's two components, mean over labels and UAVs, as
``metrics.csv`` has it) and ``loss_bc`` (the labels' unweighted loss of the student's
``algorithm.loss``: the negative log-likelihood, or the squared error). No student fits a
teacher's labels closer than the teacher's own draws scatter: ``research.teacher_draws``'
spread squared times ``N / (N - 1)`` is one draw's variance, the floor of ``action_error``.
One intra-op thread.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any

import torch

from marl_uav.experiments.research.sizes import positive_int
from marl_uav.training.rundir import git_provenance


def load_student(source: str | Path, scratch: Path) -> tuple[Any, bool]:
    """The DAgger student ``source`` names, its label directory moved to ``scratch`` (so no
    file of its run is written) and its loss unweighted (``regret_weight=0``: the labels of
    another run need not carry the planner's values), and whether it is size-free."""
    from marl_uav.algorithms.dagger import DAgger
    from marl_uav.training.checkpoint import load_source, policy_sizes
    from marl_uav.training.factory import load_trained

    state, _ = load_source(source)
    config = {**state["config"]}
    if config["algorithm"].get("name") != "dagger":
        raise ValueError(f"{source} is not a DAgger student (algorithm.name is not 'dagger')")
    config["algorithm"] = {**config["algorithm"], "label_dir": str(scratch), "regret_weight": 0.0}
    algo, _ = load_trained({**state, "config": config}, compile=False)
    assert isinstance(algo, DAgger)
    return algo, bool(policy_sizes(state)["size_free"])


def round_error(algo: Any, size_free: bool, round_dir: Path, batch_size: int) -> dict[str, float]:
    """``labels``, ``action_error`` and ``loss_bc`` of ``algo``'s student on one round."""
    size = algo._round_size(round_dir)
    if size != (algo.built_scenario.n_uav, algo.built_scenario.n_sn) and not size_free:
        raise ValueError(
            f"{round_dir} holds labels at n_uav={size[0]}, n_sn={size[1]}; the student "
            f"trained at n_uav={algo.built_scenario.n_uav}, n_sn={algo.built_scenario.n_sn} "
            "and is not size-free"
        )
    algo.set_scenario(algo._scenario_at(size))
    parts = [algo._training_rows(p) for p in algo._load_round(round_dir) if p.shape[0]]
    rows = torch.cat(parts)
    errors = algo.label_error(rows, batch_size)
    algo.set_scenario(algo.built_scenario)
    return {"labels": float(rows.shape[0]), **errors}


def label_errors(
    algo: Any,
    size_free: bool,
    label_run: Path,
    batch_size: int,
    last_rounds: int | None = None,
) -> dict[str, Any]:
    """Every (or the last ``last_rounds``) finished round of ``label_run``: per round and over
    all. A round is finished when the run's last checkpoint counts it (a running run's
    current round is still being labelled)."""
    from marl_uav.training.checkpoint import find_checkpoint, load_checkpoint

    checkpoint = find_checkpoint(label_run)
    if checkpoint is None:
        raise FileNotFoundError(f"{label_run} has no checkpoint (is it a DAgger run directory?)")
    done = int(load_checkpoint(checkpoint)["algorithm"]["rounds"])
    rounds = sorted((label_run / "labels").glob("round_*"))[:done]
    rounds = rounds[-last_rounds:] if last_rounds else rounds
    if not rounds:
        raise ValueError(f"{label_run} has no finished round of labels")
    per_round = {r.name: round_error(algo, size_free, r, batch_size) for r in rounds}
    n = sum(row["labels"] for row in per_round.values())
    overall = {
        key: sum(row[key] * row["labels"] for row in per_round.values()) / n
        for key in ("action_error", "loss_bc")
    }
    return {"labels": n, **overall, "rounds": per_round}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--student", required=True, help="a DAgger run, checkpoint or export")
    parser.add_argument("label_runs", type=Path, nargs="+", help="DAgger run directories")
    parser.add_argument("--last-rounds", type=positive_int, default=None)
    parser.add_argument("--batch-size", type=positive_int, default=1024)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    out: dict[str, Any] = {
        "source": {
            "command": "python -m marl_uav.experiments.research.label_error --student "
            f"{args.student} LABEL_RUN"
            + (f" --last-rounds {args.last_rounds}" if args.last_rounds else ""),
            **git_provenance(),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, one thread",
        },
        "runs": {},
    }
    print("| labels of | rounds | labels | action_error | loss_bc |")
    print("|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory(prefix="label_error_") as scratch:
        algo, size_free = load_student(args.student, Path(scratch))
        for run in args.label_runs:
            row = label_errors(algo, size_free, run, args.batch_size, args.last_rounds)
            name = "_".join(run.resolve().parts[-2:])  # e.g. set_seed2_dagger (a chain's stage)
            out["runs"][name] = row
            print(
                f"| {name} | {len(row['rounds'])} | {row['labels']:.0f} | "
                f"{row['action_error']:.4f} | {row['loss_bc']:.4f} |",
                flush=True,
            )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
