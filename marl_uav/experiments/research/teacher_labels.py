"""Do a cheap teacher's labels give the same student as the default planner's?

    python -m marl_uav.experiments.research.teacher_labels RUN_DIR --out DIR [--states 8192]
        [--teachers 256x30x3 run 64x30x1 64x30x1@8] [--steps 3000]
        [--student-seeds 0 1 2] [--episodes 64] [--seed 999]

Takes ``--states`` states (a fixed random subset) of a DAgger run's labelled states
(``RUN_DIR/labels``: those the run's rounds visited), labels the same states again with
each ``KxHxI`` teacher (candidates, horizon, iterations; greedy as the only proposal, the
planner's defaults otherwise; ``@SEED`` gives a teacher its own noise seed, so the same
setting twice measures the teacher's own label noise) into resumable shards under
``--out`` (outside git), and trains fresh students of the run's model per teacher on the
same states: one per ``--student-seeds`` seed (its initialisation and minibatches), the
same seeds for every teacher, ``--steps`` steps of 256, the run's loss. ``run`` is the
labels the run itself trained on (its teacher, with its student's proposal). Each student
is scored on ``--episodes`` deterministic held-out episodes (seed ``--seed``, the standard
evaluation's 64 from seed 999 by default). The labels' distance to the first teacher's
(mean L2 norm of the action difference per UAV) says how far the teachers disagree; the
students' AoI says whether the disagreement matters. One intra-op thread.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from marl_uav.bench.labeller import parse_settings
from marl_uav.experiments.research.dagger_loss import BATCH, run_labels, train_student
from marl_uav.policies.labeller import (
    LABEL_ACTION,
    SNAPSHOT_KEYS,
    Labeller,
    PlannerSettings,
    label_states,
)
from marl_uav.training.episodes import evaluate

RUN = "run"  # the labels the DAgger run trained on


def subset(data: TensorDict, n: int, seed: int = 0) -> TensorDict:
    """``n`` rows of ``data`` drawn without replacement (all of them if it has fewer)."""
    order = torch.randperm(data.shape[0], generator=torch.Generator().manual_seed(seed))
    return data[order[: min(n, data.shape[0])].sort().values]


def parse_teacher(text: str) -> tuple[PlannerSettings, int | None]:
    """``KxHxI`` or ``KxHxI@SEED`` (a noise seed of its own, e.g. the same teacher twice)."""
    setting, _, seed = text.partition("@")
    return parse_settings(setting), (int(seed) if seed else None)


def teacher_labels(
    states: TensorDict, teacher: str, out: Path, scenario, seed: int
) -> tuple[torch.Tensor, float]:
    """``states``' labels by ``teacher`` (``RUN``: the stored ones) and its labels/s (0 for
    ``RUN``; measured when the shards were written, kept in ``rate.json`` beside them)."""
    if teacher == RUN:
        return states.get(LABEL_ACTION), 0.0
    settings, own_seed = parse_teacher(teacher)
    seed = seed if own_seed is None else own_seed
    labeller = Labeller(scenario, settings, chunk=64, seed=seed, num_threads=1)
    folder = out / f"labels_{teacher.replace('@', '_seed')}"
    rate_file = folder / "rate.json"
    done = len(list(folder.glob("shard_*"))) if folder.exists() else 0
    start = time.perf_counter()
    labels = label_states(states.select(*SNAPSHOT_KEYS), folder, labeller)
    fresh = states.shape[0] - done * labeller.chunk
    if fresh > 0:  # a resumed job's rate counts the states it labelled itself
        rate = fresh / (time.perf_counter() - start)
        rate_file.write_text(json.dumps({"labels_per_second": rate, "states": fresh}))
    return labels.get(LABEL_ACTION), json.loads(rate_file.read_text())["labels_per_second"]


def student_result(settings, data, scenario, teacher: str, seed: int, args) -> dict:
    """One student's scores, kept under ``--out/students`` so that a killed or repeated
    call trains only the students it has not (keyed by everything that decides them)."""
    key = {k: getattr(args, k) for k in ("states", "steps", "episodes", "seed")}
    key.update(teacher=teacher, student_seed=seed)
    path = args.out / "students" / f"{teacher.replace('@', '_seed')}_student{seed}.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved["key"] == key:
            return saved["result"]
    algo, metrics = train_student(settings, data, args.steps, seed)
    result = evaluate(algo, scenario, episodes=args.episodes, seed=args.seed)
    out = {
        "student_seed": seed,
        "action_error": float(metrics["action_error"]),
        **{k: float(result[k]) for k in ("time_avg_aoi", "energy_kj", "return_mean")},
    }
    path.parent.mkdir(exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"key": key, "result": out}))
    tmp.replace(path)
    return out


def main(argv: list[str] | None = None) -> None:
    from marl_uav.training.factory import load_trained

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="label shards and results")
    parser.add_argument("--states", type=int, default=8192)
    parser.add_argument("--teachers", nargs="+", default=["256x30x3", RUN, "64x30x1"])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--student-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=999)
    parser.add_argument("--label-seed", type=int, default=7, help="the teachers' noise seed")
    args = parser.parse_args(argv)
    for teacher in args.teachers:
        if teacher != RUN:
            try:
                parse_teacher(teacher)
            except ValueError:
                parser.error(
                    f"--teachers: {teacher!r} is neither {RUN!r} nor KxHxI[@SEED] (e.g. 64x30x1)"
                )
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)

    trained, settings = load_trained(args.run_dir)
    keys = [*trained.input_keys, *SNAPSHOT_KEYS, LABEL_ACTION]
    states = subset(run_labels(args.run_dir, keys), args.states)
    scenario = settings.scenario
    print(
        f"# {states.shape[0]} of the states of {args.run_dir.name} ({scenario.name}); students: "
        f"{args.steps} steps of {BATCH}, loss {settings.algorithm.loss}, seeds "
        f"{args.student_seeds}; {args.episodes} episodes from seed {args.seed}; "
        f"{platform.processor() or 'cpu'}"
    )
    labels = {
        t: teacher_labels(states, t, args.out, scenario, args.label_seed) for t in args.teachers
    }
    reference = labels[args.teachers[0]][0]
    # every pair: the same setting under two noise seeds is the teachers' own label noise
    distances = {
        a: {b: (labels[a][0] - labels[b][0]).norm(dim=-1).mean().item() for b in labels}
        for a in labels
    }
    print("| label distance | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    for a, row in distances.items():
        print(f"| {a} | " + " | ".join(f"{d:.3f}" for d in row.values()) + " |")
    print()
    print(
        f"| teacher | labels/s | label distance to {args.teachers[0]} | student action error | "
        "time-avg AoI (mean; per student seed) | energy kJ | return |"
    )
    print("|---|---|---|---|---|---|---|")
    rows = []
    for teacher, (action, rate) in labels.items():
        data = states.select(*trained.input_keys).set(LABEL_ACTION, action)
        students = [
            student_result(settings, data, scenario, teacher, seed, args)
            for seed in args.student_seeds
        ]
        row = {
            "teacher": teacher,
            "labels_per_second": rate,
            "label_distance": (action - reference).norm(dim=-1).mean().item(),
            **{
                k: sum(s[k] for s in students) / len(students)
                for k in ("action_error", "time_avg_aoi", "energy_kj", "return_mean")
            },
            "students": students,
        }
        rows.append(row)
        per_seed = " / ".join(f"{s['time_avg_aoi']:.2f}" for s in students)
        print(
            f"| {teacher} | {rate:.1f} | {row['label_distance']:.3f} | {row['action_error']:.3f} | "
            f"{row['time_avg_aoi']:.2f} ({per_seed}) | {row['energy_kj']:.1f} | "
            f"{row['return_mean']:.1f} |",
            flush=True,
        )
    # names, not this machine's paths: the JSON is committed beside the table
    meta = {**vars(args), "run_dir": args.run_dir.name, "out": args.out.name}
    meta["states"] = states.shape[0]
    (args.out / "teacher_labels.json").write_text(
        json.dumps({"settings": meta, "rows": rows, "label_distances": distances}, indent=2)
    )


if __name__ == "__main__":
    main()
