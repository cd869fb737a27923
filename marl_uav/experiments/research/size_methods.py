"""What plays a row of the sizing study (``marl_uav.experiments.research.sizes``): a
heuristic, the planner at a budget, or a policy export or checkpoint at a size."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

HEURISTIC_NAMES = ("greedy", "static", "random")


@dataclass
class Method:
    """What plays a row: ``name`` (the CSV's ``method``), ``kind`` (``heuristic``,
    ``planner`` or ``policy``), the export or checkpoint ``source`` of a policy, and the
    planner's ``budget``."""

    name: str
    kind: str
    source: str | None = None
    budget: tuple[int, int, int] | None = None


def resolve_methods(names: Sequence[str], budget: tuple[int, int, int]) -> list[Method]:
    """The methods named, in order, each once.

    Raises:
        ValueError: a name that is no heuristic, no ``mppi`` and no export or checkpoint.
    """
    from marl_uav.training.checkpoint import load_source

    out: dict[str, Method] = {}
    for name in names:
        if name in HEURISTIC_NAMES:
            method = Method(name, "heuristic")
        elif name == "mppi":
            method = Method("mppi_{}x{}x{}".format(*budget), "planner", budget=budget)
        else:
            try:
                _, path = load_source(name)
            except (FileNotFoundError, OSError, ValueError) as error:
                raise ValueError(f"--methods/--policy: {name!r}: {error}") from None
            method = Method(path.stem, "policy", source=name)
        out.setdefault(method.name, method)
    return list(out.values())


def player(method: Method, scenario: Any, seed: int) -> tuple[Any, bool]:
    """What ``evaluate`` plays for ``method`` at ``scenario``, and whether it is zero-shot.

    Raises:
        ValueError: a fixed-size policy at a size it cannot take (``check_sizes``).
    """
    if method.kind == "heuristic":
        return method.name, False
    if method.kind == "planner":
        from marl_uav.policies.mppi import MPPIPlanner

        samples, horizon, iterations = method.budget
        planner = MPPIPlanner(
            scenario, samples=samples, horizon=horizon, iterations=iterations, seed=seed
        )
        return planner, False
    import dataclasses

    from marl_uav.algorithms.config import ModelConfig
    from marl_uav.experiments.evaluate import check_sizes, size_record
    from marl_uav.training.checkpoint import is_policy_export, load_source, policy_sizes
    from marl_uav.training.factory import load_trained

    state, path = load_source(method.source)
    sizes = policy_sizes(state)
    known = {f.name for f in dataclasses.fields(ModelConfig)}
    model = ModelConfig(**{k: v for k, v in state["config"]["model"].items() if k in known})
    check_sizes(
        sizes, dataclasses.asdict(scenario), model, str(path) if is_policy_export(state) else None
    )
    played, _ = load_trained(state, "cpu", scenario=scenario, compile=False)
    return played, bool(size_record(sizes, scenario)["zero_shot"])
