"""The figures of the thesis (chapters 2–3) and a few more, with matplotlib (PNG).

:func:`make_figures` returns matplotlib Figure objects by file name, so that what was drawn can be
inspected; :func:`save_figures` writes them.  Kinematic figures draw the eight legs on one axes,
legs 1–4 solid and 5–8 dashed, as the thesis does.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .kinematics import ANGLES  # noqa: E402

__all__ = ["make_figures", "save_figures", "KINEMATIC_UNITS"]

_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")
KINEMATIC_UNITS = {"": ("angle", "θ{k}", "rad"), "_d": ("rate", "dθ{k}/dt", "rad/s"),
                   "_dd": ("acceleration", "d²θ{k}/dt²", "rad/s²")}


def _legs_axes(ax, t, series, ylabel, title):
    for i in range(8):
        ax.plot(t, series[i], linestyle="-" if i < 4 else "--", linewidth=1.0,
                label=f"leg {i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=4, fontsize="small", loc="best")


def _fig(size=(9, 4.8)):
    fig = plt.figure(figsize=size, layout="constrained")
    return fig, fig.add_subplot()


def make_figures(data: dict, gait=None, modes=("", "_static")) -> dict:
    """Figures by file name from the (decimated) results columns."""
    t = data["t"]
    figs = {}
    for k in ANGLES:
        num = k[1:]
        for suffix, (what, sym, unit) in KINEMATIC_UNITS.items():
            fig, ax = _fig()
            _legs_axes(ax, t, [data[f"leg{i}_{k}{suffix}"] for i in range(1, 9)],
                       f"{sym.format(k=num)} [{unit}]", f"θ{num}: joint {what} of the eight legs")
            figs[f"{k}{suffix}.png"] = fig
    for suffix in modes:
        if f"leg1_tau2{suffix}" not in data:
            continue
        name = "dynamic" if suffix == "" else "static"
        for k in (2, 6, 19):
            fig, ax = _fig()
            _legs_axes(ax, t, [data[f"leg{i}_tau{k}{suffix}"] for i in range(1, 9)],
                       f"τ{k} [N·m]", f"τ{k}: actuator torque, {name} analysis")
            figs[f"tau{k}_{name}.png"] = fig
        fig = plt.figure(figsize=(9, 8), layout="constrained")
        axes = fig.subplots(3, 1, sharex=True)
        for ax, c in zip(axes, "xyz"):
            _legs_axes(ax, t, [data[f"leg{i}_grf_{c}{suffix}"] for i in range(1, 9)],
                       f"F{c} [N]", f"ground force on the feet, {c}, {name} analysis")
        figs[f"grf_{name}.png"] = fig
    # gait diagram
    fig, ax = _fig((9, 4))
    for i in range(8):
        c = data[f"leg{i + 1}_contact"].astype(bool)
        edges = np.flatnonzero(np.diff(np.r_[0, c.astype(int), 0]))
        bars = [(t[a], t[min(b, len(t) - 1)] - t[a]) for a, b in zip(edges[::2], edges[1::2])]
        ax.broken_barh(bars, (i + 0.6, 0.8), color="C0" if i < 4 else "C1")
    ax.set_yticks(range(1, 9), [f"leg {i}" for i in range(1, 9)])
    ax.invert_yaxis()
    ax.set_xlabel("t [s]")
    ax.set_ylabel("leg (bar: foot on the ground)")
    ax.set_title("gait diagram: six of eight feet on the ground")
    figs["gait.png"] = fig
    # path, from above and from the side
    fig = plt.figure(figsize=(10, 7), layout="constrained")
    top, side = fig.subplots(2, 1)
    for j, style in ((1, "-"), (2, "--")):
        top.plot(data[f"m{j}_x"], data[f"m{j}_y"], style, label=f"module {j} centre of mass")
        side.plot(data[f"m{j}_x"], data[f"m{j}_z"], style, label=f"module {j} centre of mass")
    if gait is not None:
        F = np.concatenate(gait.footholds)
        top.plot(F[:, 0], F[:, 1], ".", color="k", markersize=3, label="footholds")
        side.plot(F[:, 0], F[:, 2], ".", color="k", markersize=3, label="footholds")
    for k in np.linspace(0, len(t) - 1, 6).round().astype(int):
        top.plot([data["m1_x"][k], data["m2_x"][k]], [data["m1_y"][k], data["m2_y"][k]], "-",
                 color="0.5", linewidth=4, alpha=0.5)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("path seen from above (grey: the two modules at six instants)")
    top.axis("equal")
    top.legend(fontsize="small")
    side.set_xlabel("x [m]")
    side.set_ylabel("z [m]")
    side.set_title("path seen from the side")
    side.legend(fontsize="small")
    figs["path.png"] = fig
    return figs


def save_figures(figs: dict, folder: Path, dpi=90):
    folder = Path(folder)
    for name, fig in figs.items():
        fig.savefig(folder / name, dpi=dpi)
        plt.close(fig)
    return sorted(figs)
