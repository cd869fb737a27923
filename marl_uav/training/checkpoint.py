"""Atomic checkpoints that load safely, and the reading of policy-only exports.

A checkpoint holds only tensors and plain containers (dicts, lists, tuples, ints, floats, str,
bool, None), so ``load_checkpoint`` reads it with ``torch.load(weights_only=True)``: opening a
checkpoint someone shared cannot run code hidden in its pickle. A checkpoint saved before that
(numpy arrays in its RNG state) is refused with the command that converts it once (``convert``
is the only place that may load with ``weights_only=False``, and only with ``--unsafe``):

    python -m marl_uav.training.checkpoint convert outputs/<date>/<time>/checkpoints/last.pt

A **policy export** is what a result keeps of a run: the policy's weights, the run's config
and its final evaluation, without the critics, optimiser or RNG state (a few hundred kB
instead of 4-9 MB). ``load_policy_export`` reads one by path or by name
(``docs/results/policies/<name>.pt``); ``marl_uav.training.export`` writes them and holds
the command line (``convert``, ``export``) this module's ``python -m`` runs.

``load_source`` reads what a checkpoint, a run directory, an export or an export's name
holds; ``marl_uav.training.factory.load_trained`` builds the ready algorithm from it.
"""

from __future__ import annotations

import io
import os
import pickle
import pickletools
import random
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

from marl_uav.checks import ConfigError

CHECKPOINT_DIR = "checkpoints"
LAST = "last.pt"
CONVERT_COMMAND = "python -m marl_uav.training.checkpoint convert"
# What ``export_policy`` writes: ``EXPORT_FORMAT`` in its ``format`` key, and where named
# exports live (``load_policy_export("sac_tla_paper")``).
EXPORT_FORMAT = "marl_uav.policy_export"
# 2: ``sizes`` (``policy_sizes``) recorded; 1 lacks it and loads the same.
EXPORT_VERSION = 2
EXPORT_DIR = Path(__file__).resolve().parents[2] / "docs" / "results" / "policies"


class UnsafeCheckpointError(pickle.UnpicklingError, ConfigError):
    """A checkpoint holds objects that ``torch.load(weights_only=True)`` does not rebuild; an
    input error too, so the entry points print it as one line."""


class CorruptCheckpointError(ConfigError):
    """A checkpoint file is empty, truncated or not a torch file (the message names it); an
    input error, so the entry points print it as one line."""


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
        CorruptCheckpointError: an empty, cut-off or foreign file (not a torch file at all).
        UnsafeCheckpointError: the file holds other objects than tensors and plain
            containers: an old checkpoint (numpy arrays; the message gives the command that
            converts it) or a foreign one (the message names what it holds).
    """
    return _load_safely(_checkpoint_path(path))


def _load_safely(path: Path, what: str = "checkpoint") -> Any:
    """``_torch_load(path)``, a refused pickle reported as ``UnsafeCheckpointError``: an old
    checkpoint (numpy arrays only) with the command that converts it, anything else with
    what it names (``what``: the kind of file, for the message)."""
    try:
        return _torch_load(path)
    except pickle.UnpicklingError as error:
        raise _refusal(path, what) from error


def _refusal(path: Path, what: str) -> UnsafeCheckpointError:
    """Why a whole pickle was refused, in one line: what it names outside torch's allowlist."""
    with open(path, "rb") as f:
        named = sorted(_pickled_globals(_pickle_stream(f)) or ())
    try:
        from torch import _weights_only_unpickler

        allowed = set(_weights_only_unpickler._get_allowed_globals())
    except (ImportError, AttributeError):  # a torch without it: name all but torch's own
        allowed = set()
    foreign = [name for name in named if name not in allowed and not name.startswith("torch.")]
    if foreign and all(name.split(".")[0] == "numpy" for name in foreign):
        return UnsafeCheckpointError(
            f"{what} {path} was saved by an older marl_uav (it holds numpy arrays), so it "
            "was not loaded; convert it once with "
            f"`{CONVERT_COMMAND} {path}`, which allows numpy arrays besides tensors and "
            "nothing else"
        )
    shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
    return UnsafeCheckpointError(
        f"{what} {path} was not loaded: it holds {shown or 'objects'} besides tensors and plain "
        "containers, and unpickling it could run code; it is not a file marl_uav wrote. Only "
        f"if you saved it yourself, `{CONVERT_COMMAND} {path} --unsafe` rewrites it (running "
        "that code once)"
    )


# The opcodes that push a string (a STACK_GLOBAL's module and name come from two of them).
_STRING_OPS = {
    "STRING",
    "BINSTRING",
    "SHORT_BINSTRING",
    "UNICODE",
    "SHORT_BINUNICODE",
    "BINUNICODE",
    "BINUNICODE8",
}


def _pickled_globals(stream: IO[bytes] | None) -> set[str] | None:
    """The classes and functions a pickle names (``module.name``), read statically with
    ``pickletools`` (nothing is imported or run); ``None`` unless ``stream`` starts with a
    whole pickle. Torch's legacy format is pickles in a row: the first few are read."""
    if stream is None:
        return None
    names: set[str] = set()
    for index in range(5):  # legacy: magic number, protocol, sys info, the object, storages
        strings: list[str] = []
        memo: dict[int, Any] = {}
        top: Any = None
        try:
            for opcode, arg, _ in pickletools.genops(stream):
                if opcode.name == "GLOBAL":
                    names.add(str(arg).replace(" ", "."))
                elif opcode.name == "STACK_GLOBAL":
                    names.add(".".join(strings[-2:]) if len(strings) >= 2 else "a global")
                if opcode.name in _STRING_OPS:
                    top = arg
                    strings.append(arg)
                elif opcode.name in ("PUT", "BINPUT", "LONG_BINPUT"):
                    memo[arg] = top
                elif opcode.name == "MEMOIZE":
                    memo[len(memo)] = top
                elif opcode.name in ("GET", "BINGET", "LONG_BINGET"):
                    top = memo.get(arg)
                    if isinstance(top, str):
                        strings.append(top)
                else:
                    top = None
        except Exception:  # noqa: BLE001  not a pickle (or cut off): genops says how, we say "not"
            if index == 0:
                return None
            break
        position = stream.tell()
        if stream.read(1) == b"":
            break  # nothing after it (pickle.dump writes one pickle)
        stream.seek(position)
    return names


def _pickle_stream(f: IO[bytes]) -> IO[bytes] | None:
    """Where the pickle of a torch file starts: a zip's ``data.pkl``, else the file itself
    (the legacy format, or a plain pickle); ``None`` for a zip without one."""
    if not zipfile.is_zipfile(f):
        f.seek(0)
        return f
    with zipfile.ZipFile(f) as archive:
        names = [n for n in archive.namelist() if n.rsplit("/", 1)[-1] == "data.pkl"]
        return io.BytesIO(archive.read(names[0])) if names else None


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
        with open(path, "rb") as f:
            if _pickled_globals(_pickle_stream(f)) is not None:
                raise  # a whole pickle holding more than tensors: the caller says what to do
        corrupt = error  # garbage, or a pickle cut off
    except Exception as error:  # noqa: BLE001  EOFError, a zip without its central directory,
        corrupt = error  # the legacy loader's KeyError on garbage, ...: all a broken file
    raise _unreadable(path, corrupt) from corrupt


def _unreadable(path: Path, error: Exception) -> CorruptCheckpointError:
    """A file torch could not read: not a checkpoint at all (neither a zip nor a pickle), or
    a torch file that is corrupt or cut off."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(4)
        foreign = zipfile.is_zipfile(f) and _pickle_stream(f) is None
    # torch.save writes a zip holding data.pkl (a legacy file: pickles, each starting with
    # PROTO, 0x80); a zip without data.pkl, or neither, is some other file
    if foreign or not (zipfile.is_zipfile(path) or head.startswith((b"PK", b"\x80"))):
        kind = "a zip archive without data.pkl" if foreign else "neither a zip archive nor a pickle"
        return CorruptCheckpointError(
            f"{path} is not a torch file ({kind}; {size:,} bytes starting {head.hex(' ')}), so "
            f"neither a checkpoint nor a policy export: give a run's checkpoints/{LAST} or an "
            "export"
        )
    # torch's first sentence ("... failed finding central directory."), not its advice
    first = (str(error).strip().splitlines() or [""])[0].split(". ")[0]
    return CorruptCheckpointError(
        f"checkpoint {path} is corrupt or truncated ({size:,} bytes; torch: "
        f"{type(error).__name__} {first}): use another checkpoint or start the run again"
    )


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
        "source", "sizes"}``: ``policy`` is the policy module's ``state_dict``, ``config`` the
        run's, ``evaluation`` its ``evaluation.json``, ``check`` a short evaluation made when
        it was exported (``episodes``, ``seed``, ``time_avg_aoi``, ``energy_kj``) and
        ``sizes`` what ``policy_sizes`` returns (filled in for a version 1 export).

    Raises:
        FileNotFoundError: no such export (the known names are listed).
        CorruptCheckpointError: an empty or cut-off file, or not a torch file at all.
        UnsafeCheckpointError: the file holds more than tensors and plain containers.
        ValueError: the file is a training checkpoint, not an export.
    """
    path = export_path(name_or_path)
    if not path.exists():
        raise FileNotFoundError(
            f"no policy export {path}; the committed ones are {exported_policies()}"
        )
    state = _load_safely(path, "policy export")
    if not is_policy_export(state):
        raise ValueError(
            f"{path} is not a policy export (no format={EXPORT_FORMAT!r}); a training "
            "checkpoint loads with checkpoint=PATH"
        )
    state.setdefault("sizes", policy_sizes(state))
    return state


def policy_sizes(state: dict[str, Any]) -> dict[str, Any]:
    """The sizes a checkpoint's or an export's policy trained on, and whether it takes others.

    An export written since ``EXPORT_VERSION`` 2 records them in its ``sizes``; for an older
    export or a checkpoint they follow from its config: the scenario's ``n_uav`` and
    ``n_sn`` (a run trained across layouts still has one size), and ``size_free`` from the
    model (``ModelConfig.policy_any_size`` for an export, which holds the policy alone;
    ``ModelConfig.any_size`` for a checkpoint, whose critics load too).

    Returns:
        ``{"size_free": bool, "n_uav": int, "n_sn": int, "trained_sizes": [[n_uav, n_sn],
        ...]}`` (the base size, and every size a run across sizes drew from).
    """
    import dataclasses

    from marl_uav.algorithms.config import ModelConfig

    export = is_policy_export(state)
    scenario = state["config"]["scenario"]
    # Trained across sizes (scenario.n_uav_choices / n_sn_choices): the sizes its batches
    # had, recorded since the checkpoint keeps them; an older one claims every pair it drew from.
    uavs = scenario.get("n_uav_choices") or [scenario["n_uav"]]
    sns = scenario.get("n_sn_choices") or [scenario["n_sn"]]
    pairs = state.get("trained_sizes") or [(u, n) for u in uavs for n in sns]
    trained = [[int(u), int(n)] for u, n in pairs]
    if export and "sizes" in state:
        return {"trained_sizes": trained, **state["sizes"]}
    known = {f.name for f in dataclasses.fields(ModelConfig)}
    model = ModelConfig(**{k: v for k, v in state["config"].get("model", {}).items() if k in known})
    return {
        "size_free": model.policy_any_size if export else model.any_size,
        "n_uav": int(scenario["n_uav"]),
        "n_sn": int(scenario["n_sn"]),
        "trained_sizes": trained,
    }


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


if __name__ == "__main__":  # the documented command; its code is marl_uav.training.export
    import runpy

    runpy.run_module("marl_uav.training.export", run_name="__main__")
