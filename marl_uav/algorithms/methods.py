"""The methods the results compare: one record each, read by ``marl_uav.results.runs``
(which methods are learners, heuristics, ablations), ``marl_uav.results.claims`` (through
``runs``), ``marl_uav.results.plots`` (labels, colours, order) and the tests.

A *method* is an algorithm name plus the suffixes of ``VARIANTS`` its config sets
(``method_of``): ``sac_tla_no_window`` is a method of its own, trained with
``+experiment/ablation=no_window``. ``scenario.beamforming=single`` adds ``_single_bf`` to
any method; it needs no record. The trainer and the evaluation app call ``method_of`` once,
when a run starts, and record the result (``run.json``, ``evaluation.json``'s ``method``);
the results group runs by what was recorded and never derive it again.
The order of ``METHOD_RECORDS`` within a kind is the display order of tables and figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

Kind = Literal["learner", "heuristic", "planner", "ablation"]


@dataclass(frozen=True)
class Method:
    """One method of the comparison.

    Attributes:
        name: the method (``summary.csv``'s ``algorithm`` column).
        label: its name in legends.
        color: its matplotlib colour, the same in every figure.
        kind: ``learner`` (trained), ``heuristic`` / ``planner`` (evaluation only) or
            ``ablation`` (a trained variant of SAC-TLA).
        config: the overrides that make it from ``conf/`` (``python -m marl_uav.train ...``).
        compared: a row of the paper's comparison (``runs.LEARNERS``); ``masac`` is the
            registry's worked example, drawn if present but not compared.
    """

    name: str
    label: str
    color: str
    kind: Kind
    config: str
    compared: bool = True

    @property
    def needs_checkpoint(self) -> bool:
        """Whether evaluating it needs trained weights (a checkpoint or a policy export)."""
        return self.kind in ("learner", "ablation")


METHOD_RECORDS: tuple[Method, ...] = (
    Method("sac_tla", "SAC-TLA", "tab:red", "learner", "algorithm=sac_tla"),
    Method("sac_critic_ln", "SAC + critic LN", "teal", "learner", "algorithm=sac_critic_ln"),
    Method("sac", "SAC", "tab:blue", "learner", "algorithm=sac"),
    Method("td3", "TD3", "tab:green", "learner", "algorithm=td3"),
    Method("tqc", "TQC", "tab:purple", "learner", "algorithm=tqc"),
    Method("ppo", "PPO", "tab:orange", "learner", "algorithm=ppo"),
    Method("masac", "MASAC", "C7", "learner", "algorithm=masac", compared=False),
    # On-policy at scale (docs/onpolicy.md): results of their own, not the 200k comparison.
    Method("mappo", "MAPPO", "darkgoldenrod", "learner", "algorithm=mappo", compared=False),
    Method("ippo", "IPPO", "mediumvioletred", "learner", "algorithm=ippo", compared=False),
    Method(
        "mappo_set",
        "MAPPO (set)",
        "goldenrod",
        "learner",
        "algorithm=mappo model.obs_encoder=set scenario=paper_resample",
        compared=False,
    ),
    # Distillation from the planner (docs/distillation.md): students and fine-tunes.
    Method("dagger", "DAgger student", "navy", "learner", "algorithm=dagger", compared=False),
    Method(
        "dagger_tla",
        "DAgger student (tla)",
        "mediumorchid",
        "learner",
        "algorithm=dagger model=tla",
        compared=False,
    ),
    Method(
        "dagger_set",
        "DAgger student (set)",
        "slateblue",
        "learner",
        "algorithm=dagger model.obs_encoder=set scenario=paper_resample",
        compared=False,
    ),
    Method(
        "sac_tla_finetune",
        "SAC-TLA from the student",
        "lightcoral",
        "learner",
        "algorithm=sac_tla_finetune",
        compared=False,
    ),
    Method(
        "sac_critic_ln_finetune",
        "SAC + critic LN from the student",
        "mediumturquoise",
        "learner",
        "algorithm=sac_critic_ln_finetune",
        compared=False,
    ),
    Method("static", "Static", "0.55", "heuristic", "algorithm=static"),
    Method("greedy", "Greedy", "tab:brown", "heuristic", "algorithm=greedy"),
    Method("random", "Random", "0.8", "heuristic", "algorithm=random"),
    Method("mppi", "mppi", "C8", "planner", "algorithm=mppi"),
    Method(
        "sac_tla_no_window",
        "w/o window",
        "tab:cyan",
        "ablation",
        "experiment=ablations +experiment/ablation=no_window",
    ),
    Method(
        "sac_tla_no_layer_norm",
        "w/o layer norm",
        "tab:olive",
        "ablation",
        "experiment=ablations +experiment/ablation=no_layer_norm",
    ),
    Method(
        "sac_tla_no_attention",
        "w/o attention",
        "tab:pink",
        "ablation",
        "experiment=ablations +experiment/ablation=no_attention",
    ),
)
METHODS_BY_NAME: dict[str, Method] = {m.name: m for m in METHOD_RECORDS}


def methods_of(*kinds: Kind, compared_only: bool = True) -> tuple[str, ...]:
    """The names of the methods of ``kinds``, in display order (``compared_only``: leave
    out the ones not in the paper's comparison)."""
    return tuple(
        m.name for m in METHOD_RECORDS if m.kind in kinds and (m.compared or not compared_only)
    )


@dataclass(frozen=True)
class Variant:
    """A config value that makes a method of its own: ``_<suffix>`` after the algorithm.

    Attributes:
        suffix: what it adds to the method's name.
        key: the dotted key of the resolved config (``model.window``).
        value: the value that makes the variant.
        default: the key's value when the config lacks it.
        encoder: only for this ``model.encoder`` (an MLP's window is 1 by design).
        algorithms: only for these algorithms (empty: any).
    """

    suffix: str
    key: str
    value: Any
    default: Any
    encoder: str | None = None
    algorithms: tuple[str, ...] = ()


# In the order their suffixes are written (the planner's budget goes after the first).
VARIANTS: tuple[Variant, ...] = (
    Variant("tla", "model.encoder", "tla", None, algorithms=("dagger",)),  # an mlp by default
    Variant("no_window", "model.window", 1, 8, encoder="tla"),
    Variant("no_layer_norm", "model.layer_norm", False, True, encoder="tla"),
    Variant("no_attention", "model.attention", False, True, encoder="tla"),
    Variant("set", "model.obs_encoder", "set", "flat"),
    Variant("single_bf", "scenario.beamforming", "single", "coherent"),
)
# The planner's budget keys: away from MPPIConfig's defaults a method of its own
# (``mppi_64x30x1``), and so is a student proposal (``_student``).
PLANNER_BUDGET = ("samples", "horizon", "iterations")


def _value(config: Mapping[str, Any], key: str, default: Any) -> Any:
    section, _, name = key.partition(".")
    return (config.get(section) or {}).get(name, default)


def _planner_suffixes(algorithm: Mapping[str, Any]) -> list[str]:
    from marl_uav.algorithms.heuristic import MPPIConfig

    defaults = {f.name: f.default for f in fields(MPPIConfig)}
    budget = [int(algorithm.get(k, defaults[k])) for k in PLANNER_BUDGET]
    suffixes = []
    if budget != [defaults[k] for k in PLANNER_BUDGET]:
        suffixes.append("x".join(map(str, budget)))
    if algorithm.get("proposal") is not None:
        suffixes.append("student")
    return suffixes


def _matches(value: Any, wanted: Any) -> bool:
    if isinstance(wanted, bool):  # a flag: only the flag itself, not 0 or None
        return value is wanted
    if isinstance(wanted, int):  # a window may be written as "1"
        return int(value) == wanted
    return value == wanted


def method_of(config: Mapping[str, Any]) -> str:
    """The method a run's resolved config stands for: the algorithm and its variants'
    suffixes (``VARIANTS``; the planner's budget away from its defaults, and ``_student``).

    Called once when a run starts (the trainer's ``run.json``, the evaluation app's
    ``evaluation.json``); the results read what was recorded.

    Args:
        config: the resolved config as a mapping (``algorithm.name`` at least).
    """
    name = str(config["algorithm"]["name"])
    encoder = _value(config, "model.encoder", None)
    suffixes = []
    for i, variant in enumerate(VARIANTS):
        if i == 1 and name == "mppi":  # the budget after DAgger's encoder, as ever
            suffixes += _planner_suffixes(config["algorithm"])
        if variant.algorithms and name not in variant.algorithms:
            continue
        if variant.encoder is not None and encoder != variant.encoder:
            continue
        if _matches(_value(config, variant.key, variant.default), variant.value):
            suffixes.append(variant.suffix)
    return "_".join([name, *suffixes])
