"""Policy-only exports of trained runs, checked against their checkpoint, and the command
line of checkpoint files (``main``): ``convert`` an old checkpoint, ``export`` a run.

    python -m marl_uav.training.checkpoint convert outputs/<date>/<time>/checkpoints/last.pt
    python -m marl_uav.training.checkpoint export RUN_DIR docs/results/policies/NAME.pt

(``python -m marl_uav.training.export`` is the same command.)
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
from pathlib import Path
from typing import Any

from marl_uav.training.checkpoint import (
    EXPORT_FORMAT,
    EXPORT_VERSION,
    atomic_torch_save,
    convert_checkpoint,
    is_policy_export,
    load_source,
    policy_sizes,
)
from marl_uav.training.factory import evaluate_policy, load_trained
from marl_uav.training.rundir import EVALUATION, GIT


def export_policy(
    source: str | Path,
    output: str | Path,
    check_episodes: int = 4,
    check_seed: int | None = None,
    run: str | None = None,
) -> dict[str, Any]:
    """Write a policy-only export of a trained run, checked against the full checkpoint.

    The export keeps the policy's ``state_dict``, the run's config and frames, its
    ``evaluation.json`` (when the run directory has one) and ``git.json``'s commit, and a
    ``check``: ``check_episodes`` deterministic episodes from ``check_seed`` (default the
    run's ``trainer.final_eval_seed``) scored with the export's policy alone, which must
    equal the full checkpoint's score on the same episodes; and its ``sizes``
    (``policy_sizes``): the ``n_uav`` and ``n_sn`` it trained on and whether it is
    ``size_free`` (runs at any other).

    Args:
        source: a checkpoint file or a run directory.
        output: the ``.pt`` to write.
        check_episodes: episodes of the stored check.
        check_seed: their seed.
        run: what to record as the run's folder (default ``source`` as given).

    Returns:
        The export as written.

    Raises:
        ValueError: the policy alone scores differently from the checkpoint (something the
            policy needs is outside its ``state_dict``).
    """
    state, path = load_source(source)
    if is_policy_export(state):
        raise ValueError(f"{path} is an export already")
    run_dir = path.parent.parent
    full, settings = load_trained(state)
    seed = settings.trainer.final_eval_seed if check_seed is None else check_seed
    export = {
        "format": EXPORT_FORMAT,
        "version": EXPORT_VERSION,
        "name": Path(output).stem,
        "config": state["config"],
        "frames": int(state["frames"]),
        "policy": full.policy.state_dict(),
        "evaluation": None,
        "check": None,
        "source": {"run": str(run or source), "commit": None},
    }
    # The sizes it trained on (one per run, also across layouts) and whether it takes others.
    export["sizes"] = policy_sizes({**export, "trained_sizes": state.get("trained_sizes")})
    if (run_dir / EVALUATION).exists():
        export["evaluation"] = json.loads((run_dir / EVALUATION).read_text())
    if (run_dir / GIT).exists():
        export["source"]["commit"] = json.loads((run_dir / GIT).read_text())["commit"]
    keys = ("time_avg_aoi", "energy_kj")
    expected = evaluate_policy(full, settings, check_episodes, seed)
    alone, _ = load_trained(export)
    got = evaluate_policy(alone, settings, check_episodes, seed)
    if any(got[k] != expected[k] for k in keys):
        raise ValueError(
            f"the policy of {path} alone scores {[got[k] for k in keys]} but the checkpoint "
            f"{[expected[k] for k in keys]} on the same episodes; not exported"
        )
    export["check"] = {"episodes": check_episodes, "seed": seed, **{k: got[k] for k in keys}}
    atomic_torch_save(export, Path(output))
    return export


def main(argv: list[str] | None = None) -> None:
    """``python -m marl_uav.training.checkpoint convert PATH [--output OUT] [--unsafe]`` or
    ``... export SOURCE OUTPUT [--episodes N]``, with ``plugins=[MODULE]`` anywhere for an
    algorithm from outside marl_uav; a bad file or plugin is one line on stderr."""
    from marl_uav.console.plugins import PLUGINS_HELP, load_plugins, take_plugins

    plugins, argv = take_plugins(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.training.checkpoint", epilog=PLUGINS_HELP
    )
    commands = parser.add_subparsers(dest="command", required=True)
    convert = commands.add_parser(
        "convert", help="rewrite an old checkpoint so that it loads with weights_only=True"
    )
    convert.add_argument("path", type=Path, help="a checkpoint file or a run directory")
    convert.add_argument("--output", type=Path, default=None, help="default: over PATH")
    convert.add_argument(
        "--unsafe",
        action="store_true",
        help="load without weights_only, running any code the file holds: only for a "
        "checkpoint you saved yourself that the numpy-only load refused",
    )
    export = commands.add_parser(
        "export", help="write a policy-only export (weights + config) of a trained run"
    )
    export.add_argument("source", type=Path, help="a checkpoint file or a run directory")
    export.add_argument("output", type=Path, help="the .pt to write")
    export.add_argument("--episodes", type=int, default=4, help="episodes of the stored check")
    export.add_argument("--run", default=None, help="the run's folder as recorded in the export")
    args = parser.parse_args(argv)
    try:
        load_plugins(plugins)
        if args.command == "convert":
            written = convert_checkpoint(args.path, args.output, unsafe=args.unsafe)
            print(f"{written} loads with weights_only=True")
        else:
            done = export_policy(args.source, args.output, args.episodes, run=args.run)
            size = args.output.stat().st_size
            print(f"{args.output}: {size / 1e6:.2f} MB, check {done['check']}")
    except (OSError, ValueError, pickle.UnpicklingError) as error:
        sys.exit(f"error: {error}")


if __name__ == "__main__":
    main()
