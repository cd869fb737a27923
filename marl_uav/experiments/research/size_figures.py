"""The sizing study's figures: AoI and energy against the fleet, and the cost curves."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

LINESTYLES = ("-", "--", "-.", ":")


def _num(row: dict[str, Any], key: str) -> float:
    return float(row[key])


def zero_shot(row: dict[str, Any]) -> bool:
    """A sizing row of a size the student never trained on (its CSV writes the flag as text)."""
    return str(row["zero_shot"]).lower() == "true"


def seed_of(method: str) -> tuple[str, int]:
    """``("dagger_set_sizes", 1)`` for ``dagger_set_sizes_seed1``; ``(method, 0)`` else (the
    exports of a record's other seeds are named ``<name>_seed<k>``)."""
    base, sep, seed = method.rpartition("_seed")
    return (base, int(seed)) if sep and seed.isdigit() else (method, 0)


def plot_sizes(rows: Sequence[dict[str, Any]]):
    """Time-averaged AoI (top) and energy (bottom) against ``n_uav``: one column per field
    size, one line per method (its 95 % interval as error bars); a zero-shot point is drawn
    hollow. Rows of ``beamforming=single`` are dashed, beside the coherent ones. A record's
    other seeds (``<method>_seed<k>``) share its colour, fainter and out of the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = sorted({int(r["n_sn"]) for r in rows})
    methods = list(dict.fromkeys(str(r["method"]) for r in rows))
    bases = list(dict.fromkeys(seed_of(m)[0] for m in methods))
    modes = sorted({str(r["beamforming"]) for r in rows})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    labelled: set[str] = set()
    fig, axes = plt.subplots(
        2, len(fields), figsize=(3.6 * len(fields), 6.2), squeeze=False, sharex=True
    )
    for col, n_sn in enumerate(fields):
        for method in methods:
            for j, mode in enumerate(modes):
                mine = sorted(
                    (
                        r
                        for r in rows
                        if str(r["method"]) == method
                        and int(r["n_sn"]) == n_sn
                        and str(r["beamforming"]) == mode
                    ),
                    key=lambda r: int(r["n_uav"]),
                )
                if not mine:
                    continue
                base, seed = seed_of(method)
                label = base if mode == "coherent" else f"{base} ({mode})"
                first = label not in labelled and seed == 0
                if seed == 0:
                    labelled.add(label)
                alpha = 1.0 if seed == 0 else 0.45
                for row_i, metric in enumerate(("time_avg_aoi", "energy_kj")):
                    ax = axes[row_i][col]
                    x = [int(r["n_uav"]) for r in mine]
                    y = [_num(r, metric) for r in mine]
                    err = [_num(r, f"{metric}_ci95") for r in mine]
                    err = [0.0 if e != e else e for e in err]  # NaN: one episode
                    colour = colours[bases.index(base) % len(colours)]
                    ax.errorbar(
                        x,
                        y,
                        yerr=err,
                        color=colour,
                        capsize=2,
                        linestyle=LINESTYLES[j % len(LINESTYLES)],
                        linewidth=1.2 if seed == 0 else 0.8,
                        alpha=alpha,
                        label=label if first and row_i == 0 else None,
                    )
                    for xi, yi, r in zip(x, y, mine, strict=True):
                        hollow = zero_shot(r)
                        ax.plot(
                            xi,
                            yi,
                            "o",
                            color=colour,
                            markersize=5 if seed == 0 else 3.5,
                            alpha=alpha,
                            markerfacecolor="white" if hollow else colour,
                        )
        area = next(float(r["area_size"]) for r in rows if int(r["n_sn"]) == n_sn)
        axes[0][col].set_title(f"{n_sn} SNs ({area:.0f} m field)")
        axes[1][col].set_xlabel("UAVs")
    axes[0][0].set_ylabel("time-averaged AoI (slots)")
    axes[1][0].set_ylabel("energy per episode (kJ)")
    fig.legend(
        loc="lower center",
        ncol=min(len(bases) * len(modes), 5),
        frameon=False,
        bbox_to_anchor=(0.5, -0.06),
    )
    fig.suptitle("Sizing study (hollow marker: zero-shot size for a learned policy)")
    fig.tight_layout()
    return fig


def plot_cost(rows: Sequence[dict[str, Any]], orders: Sequence[dict[str, Any]]):
    """Log-log cost against ``n_uav``, one panel per timed thing, one line per field size;
    the title gives the fitted order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    whats = list(dict.fromkeys(r["what"] for r in rows))
    fig, axes = plt.subplots(1, len(whats), figsize=(4.2 * len(whats), 3.6), squeeze=False)
    for ax, what in zip(axes[0], whats, strict=True):
        mine = [r for r in rows if r["what"] == what]
        for j, n_sn in enumerate(sorted({int(r["n_sn"]) for r in mine})):
            line = sorted((r for r in mine if int(r["n_sn"]) == n_sn), key=lambda r: r["n_uav"])
            ax.plot(
                [int(r["n_uav"]) for r in line],
                [float(r["value"]) for r in line],
                "o",
                linestyle=LINESTYLES[j % len(LINESTYLES)],
                label=f"{n_sn} SNs",
            )
        order = next(o for o in orders if o["what"] == what)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("UAVs")
        ax.set_ylabel(mine[0]["unit"].replace("_", " "))
        ax.set_title(
            f"{what}\ntime ~ n_uav^{order['order_n_uav']:.2f} n_sn^{order['order_n_sn']:.2f}",
            fontsize=9,
        )
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
