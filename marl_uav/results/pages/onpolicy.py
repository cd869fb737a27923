"""Derived figures of docs/onpolicy.md.

Quoted as ``marl_uav.results.pages.onpolicy:derived#KEY``: the update's share of the
training time in ``bench/onpolicy.json`` and the actors' multiply-adds counted from the
model configs (``conf/model``) at the paper scenario's sizes (``conf/scenario/paper.yaml``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from marl_uav.paths import conf_dir
from marl_uav.results.tables import TableError

# loc and scale of each of the action's 2 dimensions (docs/MODEL.md: Box(-1, 1, (2,)))
ACTOR_OUTPUTS = 4


def _conf(path: str) -> dict[str, Any]:
    return yaml.safe_load((conf_dir() / path).read_text())


def actor_macs(model: str, n_uav: int, n_sn: int) -> int:
    """Multiply-adds per UAV of one forward pass of ``conf/model/MODEL.yaml``'s flat MLP
    actor (its encoder's ``mlp_hidden``, then ``actor_hidden``, then loc and scale), on
    the ``2 n_uav + 3 n_sn`` observation."""
    conf = _conf(f"model/{model}.yaml")
    sizes = [2 * n_uav + 3 * n_sn, *conf["mlp_hidden"], *conf["actor_hidden"], ACTOR_OUTPUTS]
    return sum(a * b for a, b in zip(sizes, sizes[1:], strict=False))


def derived(results: Path) -> dict[str, Any]:
    """The shares and ratios the page's prose states, from the committed data."""
    path = results / "bench" / "onpolicy.json"
    if not path.is_file():
        raise TableError(f"onpolicy: no file bench/onpolicy.json under {results.name}/")
    bench = json.loads(path.read_text())
    shares = [bench[name]["2"]["update_share"] for name in ("ppo", "mappo", "ippo", "mappo_set")]
    paper = _conf("scenario/paper.yaml")
    n_uav, n_sn = paper["n_uav"], paper["n_sn"]
    return {
        "update_share_low_pct": 100 * min(shares),
        "update_share_high_pct": 100 * max(shares),
        "actor_macs_x_onpolicy": actor_macs("mlp", n_uav, n_sn)
        / actor_macs("mlp_mappo", n_uav, n_sn),
    }
