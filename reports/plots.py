"""Figures of the reproduction report (matplotlib, Agg backend, one panel per quantity)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_config", "plot_pareto", "plot_robustness", "plot_tuning"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _edge_labels(arc: Any) -> list[str]:
    net = arc.network
    return [f"a{int(i) + 1}{int(j) + 1}" for i, j in zip(net.src, net.dst, strict=True)]


def plot_config(arc: Any, path: Path, title: str, *, n_points: int = 8000) -> Path:
    """Node states with the command, control signals, edge weights and the event raster."""
    plt = _plt()
    n = arc.network.n
    T = arc.t_final
    t = np.union1d(np.linspace(0.0, T, n_points), arc.jump_times)
    t = t[t <= T]
    x, u, a, c = arc.x(t), arc.u(t), arc.weights(t), arc.c(t)
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True, gridspec_kw={"height_ratios": [3, 3, 3, 2]})
    colors = plt.cm.tab10(np.arange(n) % 10)
    ax = axes[0]
    ax.plot(t, c, "k--", lw=1.4, label="c(t)")
    for i in range(n):
        ax.plot(t, x[:, i], color=colors[i], lw=1.0, label=f"N{i + 1}")
    ax.set_ylabel("state $x_i(t)$ [-]")
    ax.legend(ncol=n + 1, fontsize=8, loc="lower left")
    ax = axes[1]
    for i in range(n):
        ax.plot(t, u[:, i], color=colors[i], lw=0.8, label=f"N{i + 1}")
    ax.set_ylabel("control $u_i(t)$ [1/s]")
    ax.legend(ncol=n, fontsize=8, loc="lower left")
    ax = axes[2]
    labels = _edge_labels(arc)
    cmap = plt.cm.tab20(np.arange(len(labels)) % 20)
    for e, lab in enumerate(labels):
        ax.plot(t, a[:, e], color=cmap[e], lw=0.9, label=lab)
    ax.set_ylabel("edge weight $a_{ij}(t)$ [-]")
    ax.legend(ncol=min(len(labels), 6), fontsize=7, loc="upper right")
    ax = axes[3]
    for i in range(n):
        ti = arc.events.for_node(i)
        ax.vlines(ti, i + 0.6, i + 1.4, color=colors[i], lw=0.5)
    ax.set_yticks(np.arange(1, n + 1), [f"N{i + 1}" for i in range(n)])
    ax.set_ylim(0.4, n + 0.6)
    ax.set_ylabel("broadcasts")
    ax.set_xlabel("time t [s]")
    ax.set_xlim(0, T)
    counts = arc.counts()
    fig.suptitle(f"{title}  ({arc.engine} engine, {int(counts.sum())} events)", fontsize=11)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_pareto(
    example: str,
    setc: Sequence[Mapping[str, Any]],
    petc: Sequence[Mapping[str, Any]],
    paper: Mapping[str, Mapping[str, float]],
    path: Path,
) -> Path:
    """Events vs RMSE and effort vs RMSE for the SETC gain sweep and the PETC a_max sweep."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, key, ylab in ((axes[0], "events", "total events"), (axes[1], "effort", "control effort E")):
        for rows, mark, lab, par in (
            (setc, "o-", "SETC (constant a)", "a"),
            (petc, "s-", "PETC (a_max)", "a_max"),
        ):
            rows = [r for r in rows if r.get("status") == "ok"]
            if not rows:
                continue
            xs = [r["rmse"] for r in rows]
            ys = [r[key] for r in rows]
            ax.plot(xs, ys, mark, label=lab)
            for r, xv, yv in zip(rows, xs, ys, strict=True):
                ax.annotate(
                    f"{par}={r['p.' + par]:g}",
                    (xv, yv),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        for name, num in paper.items():
            ax.plot(num["rmse"], num[key], "k*", ms=9)
            ax.annotate(
                f"paper {name}",
                (num["rmse"], num[key]),
                fontsize=7,
                xytext=(3, -9),
                textcoords="offset points",
            )
        ax.set_xlabel("RMSE [-]")
        ax.set_ylabel(ylab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{example}: trade-off fronts (ours: lines; paper's tables: stars)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tuning(
    panels: Mapping[str, Mapping[str, Sequence[tuple[float, Mapping[str, Any]]]]],
    ranges: Mapping[str, tuple[float, float]],
    path: Path,
) -> Path:
    """Rows: tuned parameter; columns: RMSE, E, events; one line per PETC configuration.

    ``panels[param][config] = [(value, row), ...]``; ``ranges[param]`` is the footnote's interval.
    """
    plt = _plt()
    params = list(panels)
    fig, axes = plt.subplots(len(params), 3, figsize=(12, 3 * len(params)), squeeze=False)
    for r, param in enumerate(params):
        for c, (key, lab) in enumerate((("rmse", "RMSE"), ("effort", "E"), ("events", "total events"))):
            ax = axes[r, c]
            for cfg, pts in panels[param].items():
                pts = [(v, row) for v, row in pts if row.get("status") == "ok"]
                ax.plot([v for v, _ in pts], [row[key] for _, row in pts], "o-", ms=3, label=cfg)
            lo, hi = ranges[param]
            ax.axvspan(lo, hi, color="tab:green", alpha=0.12, label="paper's range")
            ax.set_xlabel(param)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_robustness(fractions: Mapping[str, Mapping[str, float]], path: Path) -> Path:
    """Grouped bars: fraction of reconstructions where each claim holds, per variant."""
    plt = _plt()
    variants = list(fractions)
    claims = list(next(iter(fractions.values())))
    fig, ax = plt.subplots(figsize=(9, 4))
    w = 0.8 / max(len(variants), 1)
    for k, v in enumerate(variants):
        ax.bar(np.arange(len(claims)) + k * w, [fractions[v][c] for c in claims], w, label=v)
    ax.set_xticks(np.arange(len(claims)) + 0.4 - w / 2, claims)
    ax.set_ylabel("fraction of cases where the claim holds")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
