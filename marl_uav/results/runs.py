"""Finding, loading and summarising runs: what ``marl_uav.results.plots`` draws and notebooks read.

A run directory holds ``config.yaml``, ``metrics.csv``, ``evaluation.json`` (the final
evaluation on held-out episodes), ``git.json`` and ``checkpoints/last.pt`` (a committed
run folder under ``docs/results`` keeps no checkpoint: its policy, where kept, is an
export) and ``run.json``. A run's *method* is what ``run.json`` recorded when it started
(``marl_uav.algorithms.methods.method_of``: the algorithm plus a suffix per variant of its
config), so ``sac_tla_no_window``, ``mappo_set``, ``mppi_64x30x1_student`` and
``greedy_single_bf`` are rows of their own; the results never derive it again. A folder
without ``run.json`` (made before runs recorded it) is skipped with a note naming it:
``python -m marl_uav.results.migrate_methods FOLDER`` writes the name it had then.

Statistics: a method's number is the mean over its seeds with a 95 % bootstrap confidence
interval (``scipy.stats.bootstrap``, percentile method, 10,000 resamples, a fixed RNG).
With three seeds the interval is the range the seeds' means can produce and understates
the uncertainty of the mean: read it as a spread, not a test.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from marl_uav.algorithms.methods import methods_of
from marl_uav.training.metrics import summary_metrics
from marl_uav.training.rundir import RUN_RECORD, read_run_record

log = logging.getLogger(__name__)

# From the method records (marl_uav.algorithms.methods), in display order.
LEARNERS = methods_of("learner")
# Evaluation-only methods (is_heuristic asks the algorithm registry for any other).
HEURISTICS = methods_of("heuristic", "planner")
METHODS = LEARNERS + HEURISTICS
ABLATIONS = ("sac_tla", *methods_of("ablation"))
SINGLE_BF = "_single_bf"
# summary.csv's metrics: the metric table's (marl_uav.training.metrics), named here for the
# readers of the results; summarize_runs reads the table when it runs.
METRICS = summary_metrics()
CONFIDENCE = 0.95
RUN_FILES = ("metrics.csv", "evaluation.json")
_SKIP_DIRS = {"checkpoints", "logs", "figures"}


def is_heuristic(method: str) -> bool:
    """An evaluation-only method (registered with ``trainable=False``), any suffix."""
    from marl_uav.algorithms import get_algorithm

    base = method.removesuffix(SINGLE_BF)
    try:
        return not get_algorithm(base).builder.trainable
    except KeyError:
        return base in HEURISTICS


@dataclass
class Run:
    """One run directory's outputs.

    Attributes:
        path: the run directory.
        config: its ``config.yaml`` (the resolved training config) as a mapping.
        metrics: ``metrics.csv``, one row per evaluation (a heuristic has one, at frame 0).
        evaluation: ``evaluation.json`` (the last deterministic evaluation); may be empty.
        record: ``run.json`` (method, algorithm, seed, written when the run started); empty
            for a folder made before runs recorded it.
    """

    path: Path
    config: dict[str, Any]
    metrics: pd.DataFrame
    evaluation: dict[str, float] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)

    @property
    def algorithm(self) -> str:
        return str(self.config["algorithm"]["name"])

    @property
    def method(self) -> str:
        """The method ``run.json`` recorded when the run started.

        Raises:
            MissingMethodError: the folder has no recorded method (it is named).
        """
        if "method" not in self.record:
            raise MissingMethodError(
                f"{self.path} records no method (no {RUN_RECORD}); it predates runs recording "
                f"it: python -m marl_uav.results.migrate_methods {self.path} writes it"
            )
        return str(self.record["method"])

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))

    @property
    def trained(self) -> bool:
        """Whether the run trained (a heuristic run only evaluates, at frame 0)."""
        return "frames" in self.metrics and bool((self.metrics["frames"] > 0).any())

    @property
    def n_uav(self) -> int:
        return int((self.config.get("scenario") or {}).get("n_uav", 0)) or len(
            per_agent_columns(self.metrics, "return")
        )

    @property
    def finished(self) -> bool:
        """Whether the run wrote its final evaluation at its frame budget."""
        if not self.evaluation:
            return False
        if not self.trained:
            return True
        budget = float((self.config.get("trainer") or {}).get("total_frames", 0))
        return float(self.metrics["frames"].max()) >= budget

    def final(self) -> dict[str, float]:
        """The run's final metrics: ``evaluation.json``, else the last ``metrics.csv`` row."""
        out: dict[str, float] = {}
        if len(self.metrics):
            out.update(self.metrics.iloc[-1].to_dict())
        out.update({k: v for k, v in self.evaluation.items() if isinstance(v, int | float)})
        return {k: float(v) for k, v in out.items() if isinstance(v, int | float)}

    def aoi_over_training(self) -> float:
        """The AoI of the periodic evaluations averaged over training frames: the area under
        the AoI learning curve (trapezoids over ``frames``) divided by the frames it spans.

        Lower is faster convergence, the paper's Fig. (a) claim as one number: two runs that
        end at the same AoI differ here by how soon they got there. A heuristic (one row)
        gives its AoI; NaN without rows.
        """
        if "time_avg_aoi" not in self.metrics or not len(self.metrics):
            return math.nan
        rows = self.metrics.sort_values("frames")
        frames = rows["frames"].to_numpy(dtype=float)
        aoi = rows["time_avg_aoi"].to_numpy(dtype=float)
        if len(aoi) == 1 or frames[-1] == frames[0]:
            return float(aoi.mean())
        return float(np.trapezoid(aoi, frames) / (frames[-1] - frames[0]))


class MissingMethodError(ValueError):
    """A run folder without a recorded method (``run.json``)."""


def load_config(path: Path) -> dict[str, Any]:
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(path)
    try:
        return OmegaConf.to_container(cfg, resolve=True)
    except Exception:  # an interpolation that needs Hydra (e.g. ${hydra:...}): keep it raw
        return OmegaConf.to_container(cfg, resolve=False)


def load_run(path: str | Path) -> Run:
    """Read one run directory (``config.yaml`` and ``metrics.csv`` / ``evaluation.json``).

    Raises:
        FileNotFoundError: ``path`` has no ``config.yaml`` or neither metrics file.
    """
    path = Path(path)
    if not (path / "config.yaml").exists():
        raise FileNotFoundError(f"{path} is not a run directory: no config.yaml")
    if not any((path / f).exists() for f in RUN_FILES):
        raise FileNotFoundError(f"{path} has no metrics.csv or evaluation.json (yet)")
    metrics = pd.DataFrame()
    if (path / "metrics.csv").exists() and (path / "metrics.csv").stat().st_size:
        metrics = pd.read_csv(path / "metrics.csv")
    evaluation = {}
    if (path / "evaluation.json").exists():
        evaluation = json.loads((path / "evaluation.json").read_text() or "{}")
    config = load_config(path / "config.yaml")
    return Run(path, config, metrics, evaluation, read_run_record(path))


def find_runs(root: str | Path, notes: list[str] | None = None) -> list[Run]:
    """Every run directory under ``root`` (``root`` itself may be one), sorted by path.

    Hydra's own ``.hydra/config.yaml`` (no metrics beside it) is not a run. A directory
    with a ``config.yaml`` but no readable metrics (a job still running, or one that
    failed at start) is skipped with a note.

    Args:
        root: a run directory, a multirun folder or any tree of them.
        notes: where the notes go (they are logged too).
    """
    root = Path(root)
    if not root.exists():
        raise FileNotFoundError(f"{root} does not exist")
    notes = notes if notes is not None else []
    runs = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in _SKIP_DIRS)
        if "config.yaml" not in filenames:
            continue
        try:
            run = load_run(dirpath)
            if not len(run.metrics) and not run.evaluation:
                raise ValueError("empty metrics")
            run.algorithm  # noqa: B018  (a config without algorithm.name is not a run)
            run.method  # noqa: B018  (nor is one without a recorded method: it is named)
        except (FileNotFoundError, ValueError, KeyError, TypeError, pd.errors.ParserError) as err:
            _note(notes, f"skipped {dirpath}: {err}")
            continue
        runs.append(run)
    return sorted(runs, key=lambda r: str(r.path))


def _note(notes: list[str], text: str) -> None:
    notes.append(text)
    log.warning(text)


def method_order(methods: Iterable[str]) -> list[str]:
    """``METHODS`` first, then the ablations, then any other method, alphabetically."""
    known = list(METHODS) + [m for m in ABLATIONS if m not in METHODS]
    methods = set(methods)
    bases = [m for m in known if m in methods]
    singles = [m + SINGLE_BF for m in known if m + SINGLE_BF in methods]
    return bases + singles + sorted(methods - set(bases) - set(singles))


def _std(values: np.ndarray) -> float:
    """Sample standard deviation (ddof 1); 0 for one value, like ``marl_uav.training.episodes``."""
    values = values[np.isfinite(values)]
    return float(np.std(values, ddof=1)) if values.size > 1 else 0.0


def mean_ci(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """Mean of the finite ``values`` and its bootstrap confidence interval.

    NaN bounds for fewer than two values; a constant sample gives a zero-width interval.
    """
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    if np.ptp(x) == 0:
        return mean, mean, mean
    res = bootstrap(
        (x,),
        np.mean,
        confidence_level=confidence,
        n_resamples=10_000,
        method="percentile",
        rng=np.random.default_rng(0),
    )
    return mean, float(res.confidence_interval.low), float(res.confidence_interval.high)


def run_commit(run: Run) -> str:
    """The commit(s) a run's code came from (``git.json``): short hashes, ``+``-joined
    when resumed on another one, ``-dirty`` for a tree with changes; ``?`` unknown."""
    from marl_uav.experiments.records import run_commit as folder_commit

    return folder_commit(run.path)


def group_runs(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs by method, in ``method_order``."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.method, []).append(run)
    return {m: groups[m] for m in method_order(groups)}


def summarize_runs(runs: Sequence[Run], notes: list[str] | None = None) -> pd.DataFrame:
    """One row per method: each metric's mean over runs (the final evaluation's, and
    ``Run.aoi_over_training`` of the learning curve), its ``*_std`` (ddof 1) and
    its 95 % bootstrap interval ``*_ci_low`` / ``*_ci_high`` (``mean_ci``).

    Columns: ``algorithm`` (the method), ``seeds`` (distinct seeds), ``runs``, ``frames``
    (mean final frame count), then for each ``summary`` metric of the table
    (``marl_uav.training.metrics``) the mean, ``<metric>_std``
    (spread over seeds, not the episode spread that ``metrics.csv``'s
    ``time_avg_aoi_std`` holds), ``<metric>_ci_low`` and ``<metric>_ci_high``, then
    ``episodes`` (of each final evaluation), ``commit`` (``run_commit`` of the runs) and
    ``scenario``.
    """
    notes = notes if notes is not None else []
    metrics = summary_metrics()
    rows = []
    for method, group in group_runs(runs).items():
        finals = [{**r.final(), "aoi_over_training": r.aoi_over_training()} for r in group]
        seeds = sorted({r.seed for r in group})
        if len(seeds) < len(group):
            _note(notes, f"{method}: {len(group)} runs but only seeds {seeds}; all averaged")
        scenarios = sorted({str((r.config.get("scenario") or {}).get("name", "?")) for r in group})
        if len(scenarios) > 1:
            _note(notes, f"{method}: runs on different scenarios {scenarios} averaged together")
        row: dict[str, Any] = {"algorithm": method, "seeds": len(seeds), "runs": len(group)}
        row["frames"] = float(np.mean([f.get("frames", 0.0) for f in finals]))
        for metric in metrics:
            values = np.array([f.get(metric, math.nan) for f in finals], dtype=float)
            mean, low, high = mean_ci(values)
            row[metric], row[f"{metric}_std"] = mean, _std(values)
            row[f"{metric}_ci_low"], row[f"{metric}_ci_high"] = low, high
        episodes = sorted({int(f.get("episodes", 0)) for f in finals})
        row["episodes"] = "+".join(map(str, episodes))
        row["commit"] = "+".join(sorted({run_commit(r) for r in group}))
        row["scenario"] = "+".join(scenarios)
        rows.append(row)
    columns = ["algorithm", "seeds", "runs", "frames"]
    columns += [f"{m}{s}" for m in metrics for s in ("", "_std", "_ci_low", "_ci_high")]
    columns += ["episodes", "commit", "scenario"]
    return pd.DataFrame(rows, columns=columns)


@dataclass
class Curve:
    """A metric against frames (or wall time) over a method's seeds: mean, std (ddof 1),
    95 % bootstrap interval of the mean; ``n`` seeds cover each point."""

    x: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray

    @property
    def frames(self) -> np.ndarray:
        return self.x


def learning_curve(
    runs: Sequence[Run], metric: str = "return_mean", x: str = "frames"
) -> Curve | None:
    """``metric`` from ``metrics.csv`` against ``x`` (``frames`` or ``wall_seconds``): the
    mean over runs, their std (ddof 1) and the bootstrap interval of the mean.

    Runs evaluated at different ``x`` (wall time always differs) are linearly interpolated
    onto the union of their points, each within its own range only; a point's statistics
    are over the runs that reach it (``Curve.n``). ``None`` when no run has the metric.
    """
    series = []
    for run in runs:
        if metric not in run.metrics or x not in run.metrics:
            continue
        df = run.metrics[[x, metric]].dropna().sort_values(x)
        if len(df):
            series.append((df[x].to_numpy(float), df[metric].to_numpy(float)))
    if not series:
        return None
    grid = np.unique(np.concatenate([px for px, _ in series]))
    values = np.full((len(series), grid.size), np.nan)
    for i, (px, py) in enumerate(series):
        inside = (grid >= px[0]) & (grid <= px[-1])
        values[i, inside] = np.interp(grid[inside], px, py)
    n = np.isfinite(values).sum(0)
    stats = np.array([mean_ci(values[:, j]) for j in range(grid.size)])
    std = np.array([_std(values[:, j]) for j in range(grid.size)])
    return Curve(grid, stats[:, 0], std, n, stats[:, 1], stats[:, 2])


def per_agent_columns(metrics: pd.DataFrame, prefix: str) -> list[str]:
    """``<prefix>_uav_0``, ``<prefix>_uav_1``, ... present in ``metrics``, by agent index."""
    pattern = re.compile(rf"^{re.escape(prefix)}_uav_(\d+)$")
    found = [(int(m.group(1)), c) for c in metrics.columns if (m := pattern.match(c))]
    return [c for _, c in sorted(found)]


def load_algorithm(path: str | Path, device: str = "cpu", scenario: Any = None) -> tuple[Any, Any]:
    """A trained algorithm rebuilt from a checkpoint (a ``.pt`` file or a run directory) or a
    policy export (its file or name): ``marl_uav.training.factory.load_trained``.

    Args:
        path: ``checkpoints/last.pt``, the run directory holding it, or an export.
        device: where the networks go (the run may have trained elsewhere).
        scenario: a ``ScenarioConfig`` to evaluate on instead of the run's own (same
            ``n_sn`` / ``n_uav`` for networks whose sizes depend on them).

    Returns:
        ``(algorithm, settings)``, ``settings`` the run's validated config; the
        checkpoint's frame count is ``algorithm.frames``.
    """
    from marl_uav.training.factory import load_trained

    return load_trained(path, device, scenario=scenario)


def load_policy(run: Run, device: str = "cpu") -> tuple[Any, Any]:
    """The run's deterministic policy and its validated settings.

    A trained run's policy is rebuilt from its ``checkpoints/last.pt`` (``load_algorithm``),
    or from the policy export made from it (a committed run folder keeps no checkpoint); a
    heuristic run's is the heuristic itself (it has no checkpoint).

    Returns:
        ``(policy, settings)``: an ``obs -> action`` callable for ``run_episodes`` and
        the run's ``marl_uav.training.config.Settings``.
    """
    from marl_uav.training.checkpoint import find_checkpoint, find_export
    from marl_uav.training.config import validate_config
    from marl_uav.training.trainer import build_algorithm

    if run.trained:
        source = find_checkpoint(run.path) or find_export(run.path)
        if source is None:
            raise FileNotFoundError(
                f"{run.path} trained but has no checkpoints/last.pt and no policy export "
                "in docs/results/policies was made from it"
            )
        algo, settings = load_algorithm(source, device)
    else:
        settings = validate_config({**run.config, "device": device})
        algo = build_algorithm(settings)
    return algo.evaluation_policy(deterministic=True), settings


@dataclass
class Episodes:
    """Evaluation episodes of a run's policy, for the per-agent views.

    Attributes:
        stats: ``EpisodeStats`` (per-agent rewards, energy, coverage, ``trajectories``).
        sn_pos: ``(K, S, 2)`` SN positions of the ``K`` episodes, in metres.
        scenario: the run's ``ScenarioConfig``.
    """

    stats: Any
    sn_pos: np.ndarray
    scenario: Any


def evaluation_episodes(
    run: Run, episodes: int = 1, seed: int | None = None, device: str = "cpu"
) -> Episodes:
    """Run the run's deterministic policy for ``episodes`` episodes side by side.

    Args:
        run: a run (trained: rebuilt from its checkpoint; or a heuristic run).
        episodes: episodes run at once.
        seed: simulator seed (default the run's ``trainer.eval_seed``, the episodes its
            evaluations saw).
        device: torch device.
    """
    from marl_uav.training.episodes import evaluation_policy, make_evaluation_env, run_episodes

    policy, settings = load_policy(run, device)
    seed = settings.trainer.eval_seed if seed is None else seed
    resolved = evaluation_policy(policy, settings.scenario)
    env = make_evaluation_env(resolved, settings.scenario, episodes, seed, device)
    stats = run_episodes(resolved, env)
    return Episodes(stats, stats.sn_pos.cpu().numpy(), settings.scenario)


def resolve_run_dir(env_var: str = "MARL_UAV_RUN_DIR") -> Path:
    """The run or sweep directory to look at: ``$MARL_UAV_RUN_DIR``, else the newest run
    under ``outputs/`` or ``multirun/`` of the working directory or of the repository.

    Raises:
        FileNotFoundError: neither is there.
    """
    if os.environ.get(env_var):
        return Path(os.environ[env_var]).expanduser()
    repo = Path(__file__).resolve().parents[1]
    roots = [base / name for base in (Path.cwd(), repo) for name in ("outputs", "multirun")]
    found = latest_run_dir(*roots)
    if found is None:
        raise FileNotFoundError(
            f"set {env_var} to a run or sweep directory, or make one first, e.g. "
            "python -m marl_uav.train scenario=small trainer=tiny"
        )
    return found


def latest_run_dir(*roots: str | Path) -> Path | None:
    """The most recently modified run directory under ``roots`` (default ``outputs`` and
    ``multirun`` of the working directory), or ``None``."""
    roots = roots or (Path("outputs"), Path("multirun"))
    found = []
    for root in map(Path, roots):
        if root.exists():
            found += [
                p.parent for p in root.rglob("metrics.csv") if (p.parent / "config.yaml").exists()
            ]
    return max(found, key=lambda p: (p / "metrics.csv").stat().st_mtime) if found else None


def pick_run(runs: Sequence[Run], method: str | None = None) -> Run:
    """The run to inspect: the lowest seed of ``method`` (default: ``sac_tla`` if there,
    else the first trained run, else the first run)."""
    if not runs:
        raise ValueError("no runs to pick from")
    if method is not None:
        chosen = [r for r in runs if r.method == method]
        if not chosen:
            raise ValueError(f"no run of {method!r}; have {sorted({r.method for r in runs})}")
    else:
        chosen = [r for r in runs if r.method == "sac_tla"] or [r for r in runs if r.trained]
        chosen = chosen or list(runs)
    return min(chosen, key=lambda r: (r.seed, str(r.path)))
