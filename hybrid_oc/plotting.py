"""Figures of a hybrid arc in the paper's style: one panel per quantity."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_arc"]


def plot_arc(arc: Any, path: str | Path | None = None, *, n_points: int = 4000):
    """States with the command, control signals, edge weights and an event raster.

    Parameters
    ----------
    arc : HybridArc
        The arc to draw.
    path : str or Path, optional
        Where to write the figure (PNG by suffix).
    n_points : int
        Dense samples per panel (jump instants are added so that jumps in ``u`` show).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    net = arc.network
    T = arc.t_final
    t = np.union1d(np.linspace(0.0, T, n_points), arc.jump_times)
    x = arc.x(t)
    u = arc.u(t)
    a = arc.weights(t)
    c = arc.c(t)
    labels = [f"N{i + 1}" for i in range(net.n)]
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(t, c, "k--", lw=1.2, label="c(t)")
    for i in range(net.n):
        ax.plot(t, x[:, i], lw=1.0, label=labels[i])
    ax.set_ylabel("state x_i")
    ax.legend(ncol=min(net.n + 1, 7), fontsize=8, loc="upper right")
    ax.set_title(f"{arc.scenario_name or ''} {arc.law.label()}, delta = {arc.delta:g} ({arc.engine} engine)")
    ax = axes[1]
    for i in range(net.n):
        ax.plot(t, u[:, i], lw=0.8, label=labels[i])
    ax.set_ylabel("control u_i")
    ax.legend(ncol=min(net.n, 7), fontsize=8, loc="upper right")
    ax = axes[2]
    show = np.arange(net.m) if net.m <= 24 else np.arange(24)
    for e in show:
        ax.plot(t, a[:, e], lw=0.8, label=f"a{net.src[e] + 1}{net.dst[e] + 1}")
    ax.set_ylabel("edge weight a_ij")
    ax.legend(ncol=6, fontsize=7, loc="upper right")
    ax = axes[3]
    ev = arc.events
    for i in range(net.n):
        ti = ev.for_node(i)
        ax.vlines(ti, i + 0.6, i + 1.4, lw=0.6)
    ax.set_yticks(np.arange(1, net.n + 1), labels)
    ax.set_ylabel("events")
    ax.set_xlabel("time t [s]")
    counts = arc.counts()
    ax.set_title(f"broadcasts per node: {counts.tolist()} (total {int(counts.sum())})", fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
