"""Render the simulator's state as an RGB frame (matplotlib, Agg).

The episode GIF and PNG of a policy are ``marl_uav.training.gif`` (they play a policy).

A frame shows the SNs coloured by AoI (served SNs ringed and linked to their UAV), the
UAVs with their DPAM discs (radius ``comm_radius``) and trails, an arrow toward the BS
labelled with the current beamforming rate, and a text box with the slot, mean AoI,
forwarded fraction Q and the energy of the last slot.

The figure is drawn off screen through ``FigureCanvasAgg`` (no pyplot, so the caller's
backend is left alone) and reused between frames: only the artists' data change.
``HumanWindow`` puts those frames on screen for ``render_mode="human"`` (pyplot, only then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import matplotlib
import numpy as np
import torch
from matplotlib.backend_bases import FigureManagerBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from torch import Tensor

from marl_uav.core.config import ScenarioConfig
from marl_uav.core.simulator import Simulator, SlotResult

DEFAULT_FIG_SIZE = (7.2, 6.4)
DEFAULT_DPI = 100
AOI_CMAP = "RdYlGn_r"


@dataclass
class FrameData:
    """What one frame shows, for one environment (numpy, metres, slots).

    Attributes:
        t: the slot counter (0 right after a reset).
        uav_pos: ``(U, 2)``; sn_pos: ``(S, 2)``; aoi: ``(S,)``.
        serving: ``(S,)`` index of the serving UAV, ``-1`` for an unserved SN.
        rate_bs: beamforming rate to the BS at the UAVs' positions, in bit/s.
        aoi_mean: mean AoI over the SNs.
        q_fraction: Q of the last slot (``None`` before the first slot).
        energy: ``(U,)`` energy of the last slot in J (``None`` before the first slot).
    """

    t: int
    uav_pos: np.ndarray
    sn_pos: np.ndarray
    aoi: np.ndarray
    serving: np.ndarray
    rate_bs: float
    aoi_mean: float
    q_fraction: float | None = None
    energy: np.ndarray | None = None


def frame_data(sim: Simulator, env_index: int = 0, result: SlotResult | None = None) -> FrameData:
    """Snapshot environment ``env_index`` of ``sim`` for drawing.

    Args:
        sim: the simulator.
        env_index: which environment of the batch.
        result: the last slot's result; default ``sim.last``. Ignored before the
            environment's first slot (``t = 0``): any result then is from the episode before.
    """
    i = int(env_index)
    t = int(sim.t[i])
    if t == 0:
        result = None
    elif result is None:
        result = sim.last
    uav_pos, sn_pos = sim.uav_pos[i : i + 1], sim.sn_pos[i : i + 1]
    # The slot associated at these same positions (move comes first), so the simulator's
    # DPAM gives each served SN's UAV; before any slot it shows who would be served.
    serving, served, _ = sim.associate(sn_pos, uav_pos)
    if result is not None:
        served = result.sn_served[i : i + 1]
        rate_bs = float(result.rate_bs[i])
    else:
        rate_bs = float(sim.bs_rate(uav_pos)[0])
    aoi = sim.aoi[i].detach().cpu().numpy()
    return FrameData(
        t=t,
        uav_pos=uav_pos[0].detach().cpu().numpy().astype(np.float64),
        sn_pos=sn_pos[0].detach().cpu().numpy().astype(np.float64),
        aoi=aoi,
        serving=torch.where(served, serving, -1)[0].cpu().numpy(),
        rate_bs=rate_bs,
        aoi_mean=float(aoi.mean()),
        q_fraction=None if result is None else float(result.q_fraction[i]),
        energy=None if result is None else result.energy[i].detach().cpu().numpy(),
    )


class FrameRenderer:
    """One reusable figure for a scenario; ``draw`` updates the artists and rasterises.

    Args:
        config: the scenario (sizes, area, DPAM radius, BS position).
        fig_size: figure size in inches.
        dpi: dots per inch (pixels = ``fig_size * dpi``).
        blit: draw the static parts (axes, ticks, colorbar, BS arrow) once and only the
            moving artists per frame (several times faster). ``savefig`` leaves out
            blitted artists: use ``False`` to save ``fig`` yourself.
    """

    def __init__(
        self,
        config: ScenarioConfig,
        fig_size: tuple[float, float] = DEFAULT_FIG_SIZE,
        dpi: int = DEFAULT_DPI,
        blit: bool = True,
    ) -> None:
        self.config = c = config
        size = c.area_size
        self.fig = Figure(figsize=fig_size, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        # Fixed axes rectangles: no layout engine to rerun, and frames of a GIF line up.
        ax = self.ax = self.fig.add_axes((0.09, 0.07, 0.70, 0.77))
        cax = self.fig.add_axes((0.83, 0.07, 0.03, 0.77))
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.add_patch(Rectangle((0.0, 0.0), size, size, edgecolor="0.4", facecolor="none", zorder=0))
        self._draw_bs_arrow()

        colors = [f"C{j % 10}" for j in range(c.n_uav)]
        self.colors = colors
        self.links = LineCollection([], linewidths=0.8, alpha=0.45, zorder=2)
        ax.add_collection(self.links)
        self.discs = []
        for color in colors:
            disc = Circle((0.0, 0.0), c.comm_radius, facecolor=color, alpha=0.10, zorder=1)
            rim = Circle(
                (0.0, 0.0),
                c.comm_radius,
                facecolor="none",
                edgecolor=color,
                linewidth=1.0,
                linestyle="--",
                zorder=1,
            )
            ax.add_patch(disc)
            ax.add_patch(rim)
            self.discs.append((disc, rim))
        self.trails = [
            ax.plot([], [], color=col, linewidth=1.4, alpha=0.8, zorder=3)[0] for col in colors
        ]
        self.norm = PowerNorm(gamma=0.5, vmin=0.0, vmax=float(c.episode_length))
        self.sns = ax.scatter(
            np.zeros(c.n_sn),
            np.zeros(c.n_sn),
            c=np.zeros(c.n_sn),
            cmap=AOI_CMAP,
            norm=self.norm,
            s=34,
            linewidths=0.6,
            edgecolors="0.35",
            zorder=4,
        )
        self.uavs = ax.scatter(
            np.zeros(c.n_uav),
            np.zeros(c.n_uav),
            marker="^",
            s=150,
            c=colors,
            edgecolors="black",
            linewidths=1.2,
            zorder=6,
        )
        self.uav_labels = [
            ax.text(
                0.0,
                0.0,
                f"uav_{j}",
                fontsize=8,
                color="black",
                zorder=7,
                ha="left",
                va="bottom",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
            )
            for j in range(c.n_uav)
        ]
        cbar = self.fig.colorbar(self.sns, cax=cax)
        cbar.set_label("SN AoI [slots]   (black ring: served this slot)")
        self.fig.text(
            0.09,
            0.965,
            f"scenario '{c.name}': {c.n_sn} SNs, {c.n_uav} UAVs, r_c = {c.comm_radius:g} m",
            fontsize=10,
            weight="bold",
            va="top",
        )
        self.status = self.fig.text(
            0.09,
            0.925,
            "",
            fontsize=9.5,
            va="top",
            family="monospace",
            bbox={"boxstyle": "round,pad=0.35", "fc": "0.95", "ec": "0.6"},
        )
        self.blit = blit
        self._background: Any = None
        dynamic = [self.links, *(p for pair in self.discs for p in pair), *self.trails, self.sns]
        dynamic += [self.uavs, *self.uav_labels, self.bs_label, self.status]
        self.dynamic = sorted(dynamic, key=lambda artist: artist.get_zorder())
        for artist in self.dynamic:
            artist.set_animated(blit)

    def _draw_bs_arrow(self) -> None:
        """Arrow from the area centre toward the BS, its head and label just outside the area.

        Also sets the axis limits: a wider margin on the sides facing the BS makes room
        for the label without covering SNs.
        """
        c = self.config
        size = c.area_size
        bs = c.bs_position
        centre = np.array([size / 2, size / 2])
        direction = np.asarray(bs[:2], dtype=float) - centre
        dist = float(np.linalg.norm(direction))
        low, high = [-0.04 * size] * 2, [1.04 * size] * 2
        if all(0.0 <= v <= size for v in bs[:2]):
            # A BS inside the area is drawn where it is.
            self.ax.scatter(bs[0], bs[1], marker="s", s=90, c="black", zorder=5)
            head, unit = np.asarray(bs[:2], dtype=float), np.zeros(2)
            offset = (0.0, 8.0)
        else:
            unit = direction / dist
            to_border = min((size / 2) / abs(u) if abs(u) > 1e-12 else math.inf for u in unit)
            head = centre + unit * min(dist, to_border + 0.05 * size)
            self.ax.annotate(
                "",
                xy=tuple(head),
                xytext=tuple(centre),
                zorder=0,
                arrowprops={
                    "arrowstyle": "-|>,head_width=0.45,head_length=0.9",
                    "lw": 2.0,
                    "color": "0.45",
                    "alpha": 0.55,
                    "shrinkA": 0,
                    "shrinkB": 0,
                },
            )
            offset = tuple(4.0 * unit)
            for axis in range(2):
                if unit[axis] > 0.3:
                    high[axis] = 1.17 * size
                elif unit[axis] < -0.3:
                    low[axis] = -0.17 * size
        self.ax.set_xlim(low[0], high[0])
        self.ax.set_ylim(low[1], high[1])
        # Beyond the head along the arrow: left/right only for a mostly horizontal arrow.
        ux, uy = unit
        ha = ("left" if ux > 0 else "right") if abs(uy) < 0.38 else "center"
        va = "center" if abs(uy) < 0.38 else ("bottom" if uy > 0 else "top")
        self.bs_title = f"BS ({bs[0]:g}, {bs[1]:g})"
        self.bs_label = self.ax.annotate(
            self.bs_title,
            xy=tuple(head),
            xytext=offset,
            textcoords="offset points",
            fontsize=8.5,
            ha=ha,
            va=va,
            zorder=8,
            multialignment="center",
            bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.55", "alpha": 0.9},
        )

    def update(self, frame: FrameData, trails: np.ndarray | Tensor | None = None) -> None:
        """Set every artist from ``frame``; ``trails`` is ``(T_hist, U, 2)`` past positions."""
        c = self.config
        served = frame.serving >= 0
        self.sns.set_offsets(frame.sn_pos)
        self.sns.set_array(frame.aoi)
        self.sns.set_linewidths(np.where(served, 1.6, 0.5))
        self.sns.set_edgecolors(np.where(served[:, None], [[0, 0, 0, 1]], [[0.45, 0.45, 0.45, 1]]))
        segments = np.stack([frame.sn_pos[served], frame.uav_pos[frame.serving[served]]], 1)
        self.links.set_segments(segments)
        self.links.set_colors([self.colors[j] for j in frame.serving[served]])
        self.uavs.set_offsets(frame.uav_pos)
        for j, (disc, rim) in enumerate(self.discs):
            xy = (float(frame.uav_pos[j, 0]), float(frame.uav_pos[j, 1]))
            disc.center = xy
            rim.center = xy
            self.uav_labels[j].set_position(
                (xy[0] + 0.015 * c.area_size, xy[1] + 0.015 * c.area_size)
            )
        if trails is not None:
            trails = trails.detach().cpu().numpy() if isinstance(trails, Tensor) else trails
        for j, line in enumerate(self.trails):
            if trails is None:
                line.set_data([], [])
            else:
                line.set_data(trails[:, j, 0], trails[:, j, 1])
        self.bs_label.set_text(f"{self.bs_title}\n{frame.rate_bs / 1e6:.2f} Mbit/s")
        q = "  -  " if frame.q_fraction is None else f"{frame.q_fraction:5.3f}"
        energy = (
            "  -  "
            if frame.energy is None
            else f"{frame.energy.sum():6.1f} J (max UAV {frame.energy.max():5.1f} J)"
        )
        self.status.set_text(
            f"slot t = {frame.t:3d}/{c.episode_length}   mean AoI = {frame.aoi_mean:6.2f}   "
            f"served SNs = {int(served.sum()):3d}/{c.n_sn}\n"
            f"Q = {q}   last-slot energy = {energy}"
        )

    def rgb(self) -> np.ndarray:
        """Rasterise the figure as ``(H, W, 3)`` uint8."""
        if not self.blit:
            self.canvas.draw()
        else:
            if self._background is None:
                self.canvas.draw()
                self._background = self.canvas.copy_from_bbox(self.fig.bbox)
            self.canvas.restore_region(self._background)
            for artist in self.dynamic:
                self.fig.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def draw(self, frame: FrameData, trails: np.ndarray | Tensor | None = None) -> np.ndarray:
        """``update`` then ``rgb``."""
        self.update(frame, trails)
        return self.rgb()


_RENDERERS: dict[tuple, FrameRenderer] = {}


def get_renderer(
    config: ScenarioConfig,
    fig_size: tuple[float, float] = DEFAULT_FIG_SIZE,
    dpi: int = DEFAULT_DPI,
) -> FrameRenderer:
    """A cached ``FrameRenderer`` for this scenario and figure size (built on first use)."""
    key = (repr(config), tuple(fig_size), int(dpi))
    if key not in _RENDERERS:
        if len(_RENDERERS) >= 8:
            _RENDERERS.pop(next(iter(_RENDERERS)))
        _RENDERERS[key] = FrameRenderer(config, fig_size, dpi)
    return _RENDERERS[key]


def render_frame(
    sim: Simulator,
    env_index: int = 0,
    trails: Tensor | np.ndarray | None = None,
    result: SlotResult | None = None,
    fig_size: tuple[float, float] = DEFAULT_FIG_SIZE,
    dpi: int = DEFAULT_DPI,
) -> np.ndarray:
    """Draw environment ``env_index`` of ``sim`` as an RGB image.

    Args:
        sim: the simulator.
        env_index: which environment of the batch.
        trails: ``(T_hist, U, 2)`` past UAV positions in metres, drawn as lines.
        result: the last slot's result (Q, energy); default ``sim.last`` if a slot has run.
        fig_size: figure size in inches.
        dpi: dots per inch.

    Returns:
        ``(H, W, 3)`` uint8 array, ``H = fig_size[1] * dpi``, ``W = fig_size[0] * dpi``.
    """
    renderer = get_renderer(sim.config, fig_size, dpi)
    return renderer.draw(frame_data(sim, env_index, result), trails)


def _inline_backend() -> bool:
    """Whether figures go to a notebook's output (Jupyter's default ``inline`` backend)."""
    return "inline" in matplotlib.get_backend()


class HumanWindow:
    """Shows RGB frames for ``render_mode="human"``, one figure replaced frame by frame.

    With a GUI backend it is a pyplot window (``plt.show(block=False)``, then the event loop
    runs ``1 / fps`` s per frame); in a notebook (inline backend) it is one output image that
    each frame updates; with a non-interactive backend (``MPLBACKEND=Agg``, no screen) the
    frame is only drawn into ``fig``, so headless runs work.

    Args:
        fps: frames per second a window holds each frame for.
    """

    def __init__(self, fps: float = 8.0) -> None:
        self.fps = fps
        self.fig: Figure | None = None
        self._image: Any = None
        self._notebook: Any = None  # IPython's display handle

    def show(self, frame: np.ndarray) -> None:
        """Put ``frame`` (``(H, W, 3)`` uint8) on screen; opens the figure on first use."""
        import matplotlib.pyplot as plt

        # The first frame, or the user closed the window: (re)open it.
        if self.fig is None or (self._notebook is None and not plt.fignum_exists(self.fig.number)):
            self._open(frame)
            return
        self._image.set_data(frame)
        if self._notebook is not None:
            self._notebook.update(self.fig)
        elif self._has_window():
            self.fig.canvas.draw_idle()
            self.fig.canvas.start_event_loop(1.0 / self.fps)
        else:
            self.fig.canvas.draw()

    def _open(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        height, width = frame.shape[:2]
        # pyplot, not a bare Figure: the backend's window belongs to a pyplot figure.
        self.fig = plt.figure(figsize=(width / DEFAULT_DPI, height / DEFAULT_DPI), dpi=DEFAULT_DPI)
        screen = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        screen.set_axis_off()
        self._image = screen.imshow(frame, interpolation="none")
        if _inline_backend():
            from IPython.display import display

            # Closed for pyplot, so the cell does not show it a second time when it ends.
            plt.close(self.fig)
            self._notebook = display(self.fig, display_id=True)
        elif self._has_window():
            plt.show(block=False)
            self.fig.canvas.start_event_loop(1.0 / self.fps)
        else:
            self.fig.canvas.draw()

    def _has_window(self) -> bool:
        # GUI backends' managers override show(); Agg's base manager has no window.
        manager = self.fig.canvas.manager
        return manager is not None and type(manager).show is not FigureManagerBase.show

    def close(self) -> None:
        """Close the window (a notebook's output image stays)."""
        if self.fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self.fig)
        self.fig, self._image, self._notebook = None, None, None
