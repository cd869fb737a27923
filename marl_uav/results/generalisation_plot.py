"""The generalisation figure: AoI and energy on the training layout and on unseen layouts.

    python -m marl_uav.results.generalisation_plot OUT.png LABEL=FILE[:METHOD] ...

Each entry is one method of one ``marl_uav.experiments.research.generalisation`` JSON file
(``METHOD`` defaults to ``checkpoint``). Entries with the same label are seeds of one
method: the bar is their mean, the error bar their standard deviation over seeds (none for
one seed). Labels keep the order of their first entry; a label containing "privileged" is
hatched (the planner). The table of the plotted values is printed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from marl_uav.experiments.research.generalisation import LAYOUT_GROUPS
from marl_uav.training.metrics import axis_label
from marl_uav.training.metrics import metric as metric_row

# The figure's axes: the metric table's label for the AoI; the energy's is worded for these
# panels (the committed figures say it so) rather than the table's "UAV energy per episode".
METRICS = {"time_avg_aoi": axis_label("time_avg_aoi"), "energy_kj": "UAV energy (kJ / episode)"}
GROUP_NAMES = {"training_layout": "training layout", "unseen_layouts": "unseen layouts"}


def parse_entry(text: str) -> tuple[str, Path, str]:
    """``LABEL=FILE[:METHOD]`` as ``(label, path, method)``.

    Raises:
        ValueError: no ``=`` or an empty label.
    """
    label, sep, rest = text.partition("=")
    if not sep or not label:
        raise ValueError(f"an entry is LABEL=FILE[:METHOD], got {text!r}")
    path, _, method = rest.partition(":")
    return label, Path(path), method or "checkpoint"


def collect(entries: Sequence[str]) -> dict[str, list[Mapping]]:
    """Each label's results (one per seed) from the bench JSON files.

    Raises:
        KeyError: a file without the method (its methods are listed).
    """
    results: dict[str, list[Mapping]] = {}
    for text in entries:
        label, path, method = parse_entry(text)
        data = json.loads(path.read_text())
        if method not in data:
            raise KeyError(f"{path} has no method {method!r}; it has {sorted(data)}")
        results.setdefault(label, []).append(data[method])
    return results


def mean_and_spread(runs: Sequence[Mapping], group: str, metric: str) -> tuple[float, float]:
    """Mean over seeds and their standard deviation (0 for one seed)."""
    values = [float(run[group][metric]) for run in runs]
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return statistics.fmean(values), spread


def plot_generalisation(results: Mapping[str, Sequence[Mapping]]) -> Figure:
    """Two panels (AoI, energy); per label a bar for each kind of layout."""
    fig = Figure(figsize=(5.5 * len(METRICS), 4.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(METRICS)))
    labels = list(results)
    x = np.arange(len(labels))
    width = 0.8 / len(LAYOUT_GROUPS)
    for ax, (metric, ylabel) in zip(axes, METRICS.items(), strict=True):
        for k, group in enumerate(LAYOUT_GROUPS):
            stats = [mean_and_spread(results[name], group, metric) for name in labels]
            bars = ax.bar(
                x + (k - (len(LAYOUT_GROUPS) - 1) / 2) * width,
                [m for m, _ in stats],
                width=width,
                yerr=[s for _, s in stats],
                capsize=3,
                color=f"C{k}",
                edgecolor="black",
                linewidth=0.6,
                label=GROUP_NAMES[group],
            )
            for bar, name in zip(bars, labels, strict=True):
                if "privileged" in name:
                    bar.set_hatch("//")
            ax.bar_label(bars, fmt="%.3g", fontsize="x-small", label_type="center")
        ax.set_xticks(x, labels, rotation=25, ha="right")
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize="small")
    return fig


def format_table(results: Mapping[str, Sequence[Mapping]]) -> str:
    """Markdown: per label, seeds and mean (+- std over seeds) of each metric and layout."""
    head = [f"{metric_row(m).short}, {GROUP_NAMES[g]}" for m in METRICS for g in LAYOUT_GROUPS]
    lines = ["| method | seeds | " + " | ".join(head) + " |", "|---|---:|" + "---:|" * len(head)]
    for name, runs in results.items():
        cells = []
        for metric in METRICS:
            for group in LAYOUT_GROUPS:
                mean, spread = mean_and_spread(runs, group, metric)
                cells.append(f"{mean:.2f}" + (f" +- {spread:.2f}" if len(runs) > 1 else ""))
        lines.append(f"| {name} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict[str, list[Mapping]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("entries", nargs="+", help="LABEL=FILE[:METHOD] (repeat a label per seed)")
    parser.add_argument("--dpi", type=int, default=150)
    args = parser.parse_args(argv)
    results = collect(args.entries)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_generalisation(results).savefig(args.out, dpi=args.dpi)
    print(format_table(results))
    return results


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
