"""Atomic checkpoints that load safely, policy-only exports, the one loader of trained
algorithms, a lock on a run directory, and a ``metrics.csv`` that survives a crash without
duplicated rows.

A checkpoint holds only tensors and plain containers (dicts, lists, tuples, ints, floats, str,
bool, None), so ``load_checkpoint`` reads it with ``torch.load(weights_only=True)``: opening a
checkpoint someone shared cannot run code hidden in its pickle. A checkpoint saved before that
(numpy arrays in its RNG state) is refused with the command that converts it once (``convert``
is the only place that may load with ``weights_only=False``, and only with ``--unsafe``):

    python -m marl_uav.training.checkpoint convert outputs/<date>/<time>/checkpoints/last.pt

A **policy export** is what a result keeps of a run: the policy's weights, the run's config
and its final evaluation, without the critics, optimiser or RNG state (a few hundred kB
instead of 4-9 MB). ``export`` writes one, ``load_policy_export`` reads one by path or by
name (``docs/results/policies/<name>.pt``):

    python -m marl_uav.training.checkpoint export RUN_DIR docs/results/policies/NAME.pt

``load_trained`` is the one way from a checkpoint, a run directory, an export or an
export's name to a ready algorithm: ``marl_uav.evaluate``, ``marl_uav.results.runs`` and the
generalisation bench all call it.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import io
import os
import pickle
import random
import sys
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from marl_uav.checks import ConfigError

CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"
CONVERT_COMMAND = "python -m marl_uav.training.checkpoint convert"
# What ``export_policy`` writes: ``EXPORT_FORMAT`` in its ``format`` key, and where named
# exports live (``load_policy_export("sac_tla_paper")``).
EXPORT_FORMAT = "marl_uav.policy_export"
EXPORT_VERSION = 1
EXPORT_DIR = Path(__file__).resolve().parents[2] / "docs" / "results" / "policies"
# The lock file ``lock_run_dir`` holds while a process trains in a run directory.
LOCK_FILE = ".train.lock"


class UnsafeCheckpointError(pickle.UnpicklingError):
    """A checkpoint holds objects that ``torch.load(weights_only=True)`` does not rebuild."""


class CorruptCheckpointError(ConfigError):
    """A checkpoint file is empty, truncated or not a torch file (the message names it); an
    input error, so the entry points print it as one line."""


class RunDirLockedError(FileExistsError):
    """Another process is training in the run directory (it is occupied: the entry points
    print it as one line)."""


def atomic_torch_save(obj: Any, path: Path) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``.

    A crash (even SIGKILL) leaves either the old file or the new one, never half a file.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def plain_rng_state(state: dict[str, Any]) -> dict[str, Any]:
    """RNG states as tensors and plain containers, from ours or the raw ``getstate()`` values.

    Raw values (numpy's ``get_state()`` tuple holds an ndarray) are what checkpoints saved
    before safe loading carry, so ``convert`` and ``rng_state`` share this one conversion.
    """
    numpy_state, python_state = state["numpy"], state["python"]
    if not isinstance(numpy_state, dict):
        name, key, pos, has_gauss, gauss = numpy_state
        numpy_state = {
            "bit_generator": str(name),
            "key": torch.from_numpy(np.asarray(key, dtype=np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "gauss": float(gauss),
        }
    if not isinstance(python_state, dict):
        version, internal, gauss_next = python_state
        python_state = {"version": version, "internal": list(internal), "gauss_next": gauss_next}
    cuda = state.get("cuda")
    return {
        "torch": state["torch"],
        "numpy": numpy_state,
        "python": python_state,
        "cuda": None if cuda is None else list(cuda),
    }


def rng_state() -> dict[str, Any]:
    """The global torch, numpy, python ``random`` and CUDA RNG states, safe to checkpoint."""
    return plain_rng_state(
        {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),  # noqa: NPY002  the global RNG is what needs saving
            "python": random.getstate(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        }
    )


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what ``rng_state`` returned (raw ``getstate()`` values are accepted too)."""
    state = plain_rng_state(state)
    numpy_state, python_state = state["numpy"], state["python"]
    torch.set_rng_state(state["torch"])
    np.random.set_state(  # noqa: NPY002
        (
            numpy_state["bit_generator"],
            np.asarray(numpy_state["key"], dtype=np.int64).astype(np.uint32),
            numpy_state["pos"],
            numpy_state["has_gauss"],
            numpy_state["gauss"],
        )
    )
    random.setstate(
        (python_state["version"], tuple(python_state["internal"]), python_state["gauss_next"])
    )
    if state["cuda"] is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def find_checkpoint(run_dir: Path) -> Path | None:
    path = run_dir / CHECKPOINT_DIR / LAST
    return path if path.exists() else None


def _checkpoint_path(path: str | Path) -> Path:
    """``path`` itself, or a run directory's ``checkpoints/last.pt``."""
    path = Path(path)
    if path.is_dir():
        found = find_checkpoint(path)
        if found is None:
            raise FileNotFoundError(f"no checkpoint in {path / CHECKPOINT_DIR}")
        path = found
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint file or a run directory's last one, on the CPU, running no pickled code.

    Raises:
        FileNotFoundError: no such file, or no checkpoint in the run directory.
        UnsafeCheckpointError: the file holds other objects than tensors and plain
            containers (an old checkpoint, or a tampered one); the message says how to convert.
    """
    path = _checkpoint_path(path)
    try:
        return _torch_load(path)
    except pickle.UnpicklingError as error:
        raise UnsafeCheckpointError(
            f"{path} holds objects other than tensors and plain containers, so it was not "
            "loaded: unpickling them could run arbitrary code. A checkpoint saved by an older "
            "marl_uav (numpy arrays in its RNG state) can be converted once with\n"
            f"    {CONVERT_COMMAND} {path}\n"
            "which allows numpy arrays besides tensors and nothing else."
        ) from error


def _torch_load(path: Path, **kwargs: Any) -> Any:
    """``torch.load`` on the CPU (``weights_only=True`` unless given), with an empty,
    truncated or foreign file reported as ``CorruptCheckpointError`` naming ``path``."""
    if path.stat().st_size == 0:
        raise CorruptCheckpointError(
            f"checkpoint {path} is empty (0 bytes): it was not written to the end; "
            "use another checkpoint or start the run again"
        )
    kwargs.setdefault("weights_only", True)
    try:
        return torch.load(path, map_location="cpu", **kwargs)
    except pickle.UnpicklingError as error:
        if "Weights only load failed" in str(error) or zipfile.is_zipfile(path):
            raise  # whole, but holding more than tensors: the caller says what to do
        corrupt = error  # not a zip and not a pickle: garbage
    except Exception as error:  # noqa: BLE001  EOFError, a zip without its central directory,
        corrupt = error  # the legacy loader's KeyError on garbage, ...: all a broken file
    # torch's first sentence ("... failed finding central directory."), not its advice
    first = (str(corrupt).strip().splitlines() or [""])[0].split(". ")[0]
    raise CorruptCheckpointError(
        f"checkpoint {path} is corrupt or truncated ({path.stat().st_size:,} bytes; torch: "
        f"{type(corrupt).__name__} {first}): use another checkpoint or start the run again"
    ) from corrupt


def _numpy_globals() -> list[Callable | tuple[Callable, str]]:
    """What unpickling numpy arrays and scalars calls, under numpy 2's and numpy 1's names."""
    multiarray = np._core.multiarray if hasattr(np, "_core") else np.core.multiarray
    # A dtype's class rebuilds its state (byte order, ...): allow one class per type code.
    dtypes = {type(np.dtype(code)) for code in np.typecodes["All"]}
    allowed: list[Callable | tuple[Callable, str]] = [np.ndarray, np.dtype, *dtypes]
    for module in ("numpy._core.multiarray", "numpy.core.multiarray"):
        allowed += [
            (multiarray._reconstruct, f"{module}._reconstruct"),
            (multiarray.scalar, f"{module}.scalar"),
        ]
    return allowed


def _without_numpy(obj: Any) -> Any:
    """Arrays as tensors and numpy scalars as Python numbers, through dicts, lists and tuples."""
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(obj.copy())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return type(obj)((k, _without_numpy(v)) for k, v in obj.items())
    if type(obj) in (list, tuple):  # exact types: a namedtuple takes no iterable
        return type(obj)(_without_numpy(v) for v in obj)
    return obj


def convert_checkpoint(
    path: str | Path, output: str | Path | None = None, unsafe: bool = False
) -> Path:
    """Rewrite an old checkpoint so that ``load_checkpoint`` reads it (a one-off per file).

    Args:
        path: the checkpoint, or a run directory (its ``checkpoints/last.pt``).
        output: where to write; default over ``path`` (atomically).
        unsafe: load with ``weights_only=False``, which runs whatever code the file holds:
            only for a file you saved yourself that the numpy-only load refused.

    Returns:
        The path written (``path`` unchanged when it already loads safely).

    Raises:
        UnsafeCheckpointError: the file holds more than numpy arrays besides tensors (without
            ``unsafe``), or still does after conversion.
    """
    path = _checkpoint_path(path)
    output = path if output is None else Path(output)
    try:
        checkpoint = load_checkpoint(path)
        if output == path:
            return path
    except UnsafeCheckpointError:
        if unsafe:  # the only weights_only=False in the package
            checkpoint = _torch_load(path, weights_only=False)
        else:
            try:
                with torch.serialization.safe_globals(_numpy_globals()):
                    checkpoint = _torch_load(path)
            except pickle.UnpicklingError as error:
                raise UnsafeCheckpointError(
                    f"{path} holds objects other than tensors, plain containers and numpy "
                    "arrays, so it was not converted. Only if you saved it yourself, pass "
                    "--unsafe (it runs whatever code the file holds)."
                ) from error
    if isinstance(checkpoint, dict) and "rng" in checkpoint:
        checkpoint["rng"] = plain_rng_state(checkpoint["rng"])
    checkpoint = _without_numpy(checkpoint)
    buffer = io.BytesIO()  # check before writing: never replace a file with one that is refused
    torch.save(checkpoint, buffer)
    buffer.seek(0)
    try:
        torch.load(buffer, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise UnsafeCheckpointError(
            f"{path} still holds objects other than tensors and plain containers after "
            "conversion; it was left as it is"
        ) from error
    atomic_torch_save(checkpoint, output)
    return output


# ----------------------------------------------------------------- policy exports


def is_policy_export(state: Any) -> bool:
    """Whether a loaded file is a policy export (else a training checkpoint)."""
    return isinstance(state, dict) and state.get("format") == EXPORT_FORMAT


def export_path(name_or_path: str | Path) -> Path:
    """A ``.pt`` path as it is, or a bare name as ``EXPORT_DIR/<name>.pt``."""
    text = str(name_or_path)
    if text.endswith(".pt") or os.sep in text or "/" in text:
        return Path(text)
    return EXPORT_DIR / f"{text}.pt"


def exported_policies() -> list[str]:
    """The names of the exports in ``EXPORT_DIR``."""
    return sorted(p.stem for p in EXPORT_DIR.glob("*.pt"))


def load_policy_export(name_or_path: str | Path) -> dict[str, Any]:
    """A policy export, by name (``sac_tla_paper``: ``docs/results/policies/sac_tla_paper.pt``)
    or by path, loaded with ``weights_only=True``.

    Returns:
        ``{"format", "version", "name", "config", "frames", "policy", "evaluation", "check",
        "source"}``: ``policy`` is the policy module's ``state_dict``, ``config`` the run's,
        ``evaluation`` its ``evaluation.json`` and ``check`` a short evaluation made when it
        was exported (``episodes``, ``seed``, ``time_avg_aoi``, ``energy_kj``).

    Raises:
        FileNotFoundError: no such export (the known names are listed).
        CorruptCheckpointError: an empty or cut-off file.
        ValueError: the file is a training checkpoint, not an export.
    """
    path = export_path(name_or_path)
    if not path.exists():
        raise FileNotFoundError(
            f"no policy export {path}; the committed ones are {exported_policies()}"
        )
    state = _torch_load(path)
    if not is_policy_export(state):
        raise ValueError(
            f"{path} is not a policy export (no format={EXPORT_FORMAT!r}); a training "
            "checkpoint loads with checkpoint=PATH"
        )
    return state


def find_export(run_dir: str | Path) -> Path | None:
    """The export made from ``run_dir`` (its ``source.run``), or ``None``."""
    wanted = Path(run_dir).resolve()
    repo = EXPORT_DIR.parents[2]
    for path in sorted(EXPORT_DIR.glob("*.pt")):
        source = load_policy_export(path)["source"]["run"]
        if (repo / source).resolve() == wanted:
            return path
    return None


def load_source(source: str | Path) -> tuple[dict[str, Any], Path]:
    """Load what ``source`` names, once: a checkpoint file, a run directory (its last
    checkpoint), an export file or an export's bare name. Returns ``(state, path)``.

    Raises:
        FileNotFoundError: nothing there (a bare name: the known exports are listed).
        CorruptCheckpointError: an empty or cut-off file, or one that is neither kind.
        UnsafeCheckpointError: the file holds more than tensors and plain containers.
    """
    text = str(source)
    bare = "/" not in text and os.sep not in text and not text.endswith(".pt")
    if bare and not Path(source).exists():  # a bare name: an export in EXPORT_DIR
        return load_policy_export(text), export_path(text)
    path = _checkpoint_path(source)
    state = load_checkpoint(path)
    if not (is_policy_export(state) or (isinstance(state, dict) and "algorithm" in state)):
        raise CorruptCheckpointError(
            f"checkpoint {path} holds neither a training checkpoint nor a policy export"
        )
    return state, path


def load_trained(
    source: str | Path | dict[str, Any],
    device: str = "cpu",
    scenario: Any = None,
    compile: bool | None = None,
) -> tuple[Any, Any]:
    """A trained algorithm, ready to evaluate, from a checkpoint or a policy export.

    The one loader: ``marl_uav.evaluate``, ``marl_uav.results.runs.load_algorithm`` and the
    generalisation bench call it.

    Args:
        source: a checkpoint file, a run directory, an export file, an export's name, or
            what ``load_source`` returned already (``state``: nothing is read again).
        device: where the networks go (the run may have trained elsewhere).
        scenario: a ``ScenarioConfig`` to evaluate on instead of the run's own (same
            ``n_sn`` / ``n_uav`` for networks whose sizes depend on them).
        compile: ``False`` turns off ``model.compile`` / ``algorithm.compile`` (the weights
            and keys are the same; a short evaluation does not repay compiling); ``None``
            keeps the run's.

    Returns:
        ``(algorithm, settings)``, ``settings`` the run's validated config; the run's frame
        count is ``algorithm.frames``. An export rebuilds the whole algorithm but loads only
        its policy (the critics stay at their initial weights).
    """
    from marl_uav.training.config import validate_config
    from marl_uav.training.trainer import build_algorithm

    state = source if isinstance(source, dict) else load_source(source)[0]
    config = {**state["config"], "device": device}
    if scenario is not None:
        config["scenario"] = dataclasses.asdict(scenario)
    if compile is False:
        config["model"] = {**config.get("model", {}), "compile": False}
        config["algorithm"] = {**config["algorithm"], "compile": False}
    settings = validate_config(config)
    algo = build_algorithm(settings)
    if is_policy_export(state):
        algo.policy.load_state_dict(state["policy"])
    else:
        algo.load_state_dict(state["algorithm"])
    algo.frames = int(state["frames"])
    return algo, settings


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
    equal the full checkpoint's score on the same episodes.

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
    import json

    from marl_uav.training.trainer import evaluate_policy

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
    if (run_dir / "evaluation.json").exists():
        export["evaluation"] = json.loads((run_dir / "evaluation.json").read_text())
    if (run_dir / "git.json").exists():
        export["source"]["commit"] = json.loads((run_dir / "git.json").read_text())["commit"]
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


# ----------------------------------------------------------------- the run-directory lock


@contextlib.contextmanager
def lock_run_dir(run_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``run_dir`` (``.train.lock``) while a process trains there.

    Two processes on one run directory (say two ``resume=true`` launches) would both train
    and both append to ``metrics.csv``; the second one is refused instead. The OS releases
    the lock when the process ends, even on SIGKILL, so a stale lock file never blocks.

    Raises:
        RunDirLockedError: another process holds the lock (the directory is named).
    """
    try:
        import fcntl
    except ImportError:  # no flock (Windows): no lock
        yield
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / LOCK_FILE, "a+") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunDirLockedError(
                f"another process is training in {run_dir} (it holds {run_dir / LOCK_FILE}); "
                "wait for it to finish or stop it before resuming this run"
            ) from None
        # Nothing is written into the file: a finished run's files keep their mtimes.
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def main(argv: list[str] | None = None) -> None:
    """``python -m marl_uav.training.checkpoint convert PATH [--output OUT] [--unsafe]`` or
    ``... export SOURCE OUTPUT [--episodes N]``; a bad file is one line on stderr."""
    parser = argparse.ArgumentParser(prog="python -m marl_uav.training.checkpoint")
    commands = parser.add_subparsers(dest="command", required=True)
    convert = commands.add_parser(
        "convert", help="rewrite an old checkpoint so that it loads with weights_only=True"
    )
    convert.add_argument("path", type=Path, help="a checkpoint file or a run directory")
    convert.add_argument("--output", type=Path, default=None, help="default: over PATH")
    convert.add_argument(
        "--unsafe",
        action="store_true",
        help="load with weights_only=False, running any code the file holds: only for a "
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
        if args.command == "convert":
            written = convert_checkpoint(args.path, args.output, unsafe=args.unsafe)
            print(f"{written} loads with weights_only=True")
        else:
            done = export_policy(args.source, args.output, args.episodes, run=args.run)
            size = args.output.stat().st_size
            print(f"{args.output}: {size / 1e6:.2f} MB, check {done['check']}")
    except (OSError, ValueError, pickle.UnpicklingError) as error:
        sys.exit(f"error: {error}")


class MetricsCSV:
    """``metrics.csv``: one row per logging step; columns fixed by the first row.

    On resume, rows past the checkpoint's frame count are dropped (they were written after
    the checkpoint and will be produced again), so no row appears twice.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.columns: list[str] | None = None
        if path.exists():
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = reader.fieldnames
                self._rows = list(reader)
        else:
            self._rows = []

    def truncate_after(self, frames: int, source: Path | None = None) -> None:
        """Keep rows with ``frames <= frames`` (from ``source``'s csv when given)."""
        if source is not None and source != self.path and source.exists():
            other = MetricsCSV(source)
            self.columns, self._rows = other.columns, other._rows
        self._rows = [r for r in self._rows if int(float(r["frames"])) <= frames]
        self._rewrite()

    def _rewrite(self) -> None:
        if self.columns is None:
            return
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.columns)
            writer.writeheader()
            writer.writerows(self._rows)
        os.replace(tmp, self.path)

    def append(self, row: dict[str, float]) -> None:
        if self.columns is None:
            self.columns = list(row)
            self._rewrite_header()
        extra = [k for k in row if k not in self.columns]
        if extra:  # a new metric appeared (e.g. losses after warm-up): widen the file
            self.columns += extra
            self._rewrite()
        full = {k: row.get(k, "") for k in self.columns}
        self._rows.append(full)
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow(full)
            f.flush()
            os.fsync(f.fileno())

    def _rewrite_header(self) -> None:
        with open(self.path, "w", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writeheader()


if __name__ == "__main__":
    main()
