"""Figures of a hybrid arc in the paper's style: one panel per quantity.

Node numbering (the project's one rule): figures and printed tables label nodes
``N1..Nn`` (1-based, as in the paper) and edge weights ``a_ij`` with 1-based ``i, j``;
arrays, ``result.json``, ``arc.npz`` and CSV files use 0-based indices (index 0 is ``N1``).

Up to :data:`MAX_LINES` nodes every node gets its own line and legend entry. Larger
networks (tested up to 10^4 nodes) are drawn as quantile bands instead: the median and
the 5-95 % and 25-75 % bands of ``x_i`` and ``u_i`` over the nodes, the same bands of the
edge weights ``a_ij`` over the edges, and the events as a density map (events per node
group and time bin). Samples are evaluated in chunks, so memory stays
``O(chunk x (n + m))``.

A run that blew up (``state_not_finite``) is drawn up to its last finite sample and the
figure says so; an arc with nothing finite to draw raises :class:`SimulationError`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_oc.errors import SimulationError

__all__ = ["MAX_LINES", "node_label", "plot_arc"]

#: Largest network drawn with one line and legend entry per node.
MAX_LINES = 8
#: Beyond this many events the events panel is an event density map, not one tick per
#: event (whatever the network's size).
MAX_EVENT_TICKS = 20_000
_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def node_label(i: int) -> str:
    """Figure/table label of the 0-based node index ``i``: ``node_label(0) == "N1"``."""
    return f"N{int(i) + 1}"


def _times(arc: Any, n_points: int, jumps: bool = True) -> np.ndarray:
    T = float(arc.t_final)
    jt = np.asarray(arc.jump_times, float)
    t = np.linspace(0.0, T, max(2, n_points))
    if jumps and jt.size <= 4 * n_points:
        t = np.union1d(t, jt[(jt >= 0) & (jt <= T)])
    return t


#: Samples whose state exceeds this magnitude count as blown up (matplotlib cannot scale them).
DRAWABLE = 1e15


class _Samples:
    """``x``, ``u`` and the effective weights at the figure's times, from one forward pass.

    Small networks keep every column; large ones only the quantiles over nodes / edges.
    ``finite`` is the number of leading samples whose state is finite (and below
    :data:`DRAWABLE`).
    """

    def __init__(self, arc: Any, t: np.ndarray, chunk: int, bands: bool, weight_bands: bool) -> None:
        net = arc.network
        n, m = net.n, net.m
        evaluator = arc.trajectory.evaluator()
        roles = arc.automaton.roles
        q = len(_QUANTILES)
        self.x = np.empty((q, t.size) if bands else (t.size, n))
        self.u = np.empty((q, t.size) if bands else (t.size, n))
        self.w = np.empty((q, t.size) if weight_bands else (t.size, m))
        self.finite = t.size
        for lo in range(0, t.size, chunk):
            tc = t[lo : lo + chunk]
            with np.errstate(all="ignore"):
                y = evaluator.evaluate(tc)
                ok = np.all(np.isfinite(y) & (np.abs(y) < DRAWABLE), axis=1)
                if not ok.all():
                    self.finite = lo + int(np.argmin(ok))
                x = y[:, :n]
                w = roles.effective(y[:, n : n + m])
                u = arc.control_from(w, arc.xs(tc), np.asarray(arc.command.value(tc), float))
                for name, v, band in (("x", x, bands), ("u", u, bands), ("w", w, weight_bands)):
                    target = getattr(self, name)
                    if band:
                        target[:, lo : lo + chunk] = np.quantile(v, _QUANTILES, axis=1)
                    else:
                        target[lo : lo + chunk] = v
            if self.finite < t.size:
                break

    def upto(self, k: int, bands: bool, weight_bands: bool) -> None:
        """Keep the first ``k`` samples."""
        self.x = self.x[:, :k] if bands else self.x[:k]
        self.u = self.u[:, :k] if bands else self.u[:k]
        self.w = self.w[:, :k] if weight_bands else self.w[:k]


def _band_plot(ax: Any, t: np.ndarray, q: np.ndarray, colour: str, what: str) -> None:
    ax.fill_between(t, q[0], q[4], color=colour, alpha=0.18, lw=0, label=f"{what} 5-95 %")
    ax.fill_between(t, q[1], q[3], color=colour, alpha=0.35, lw=0, label=f"{what} 25-75 %")
    ax.plot(t, q[2], color=colour, lw=1.0, label=f"{what} median")


def plot_arc(
    arc: Any,
    path: str | Path | None = None,
    *,
    n_points: int = 4000,
    max_lines: int = MAX_LINES,
    notes: list[str] | None = None,
):
    """States with the command, control signals, edge weights and the events.

    Parameters
    ----------
    arc : HybridArc
        The arc to draw.
    path : str or Path, optional
        Where to write the figure (PNG by suffix).
    n_points : int
        Dense samples per panel (jump instants are added so that jumps in ``u`` show);
        reduced for large networks to keep the figure fast.
    max_lines : int
        Networks of at most this many nodes get one line per node; larger ones quantile
        bands and an event density map (module docstring).
    notes : list, optional
        Receives a sentence for each thing the figure leaves out (samples after the
        state became non-finite).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    SimulationError
        When not a single finite sample exists (nothing to draw).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    net = arc.network
    n, m = net.n, net.m
    many = n > max_lines
    # Keep about 2e7 evaluated floats per figure whatever the size.
    size = n + 3 * m
    pts = int(min(n_points, max(200, 2e7 // max(size, 1))))
    if many:  # bands need no per-jump detail; 1000 samples resolve them on a 9-inch axis
        pts = min(pts, 1000)
    chunk = int(max(16, min(4096, 4e6 // max(size, 1))))
    t = _times(arc, pts, jumps=not many)
    weight_bands = many or m > 24
    samples = _Samples(arc, t, chunk, many, weight_bands)
    k = samples.finite
    if k < t.size:
        if k < 2:
            raise SimulationError(
                f"nothing to draw: the state is not finite from t = {float(t[min(k, t.size - 1)]):g} s on."
            )
        msg = (
            f"drawn up to t = {float(t[k - 1]):.6g} s, the last finite sample "
            f"(the state is not finite, or above {DRAWABLE:g}, after it)"
        )
        if notes is not None:
            notes.append(msg)
        t = t[:k]
        samples.upto(k, many, weight_bands)
    else:
        msg = ""
    T = float(t[-1])
    c = arc.c(t)

    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    fig.subplots_adjust(left=0.09, right=0.88 if many else 0.97, top=0.95, bottom=0.05, hspace=0.28)
    title = (
        f"{arc.scenario_name or ''} {arc.law.label()}, delta = {arc.delta:g} ({arc.engine} engine, n = {n})"
    )
    axes[0].set_title(title + (f"\n{msg}" if msg else ""), fontsize=10)
    ax = axes[0]
    ax.plot(t, c, "k--", lw=1.2, label="c(t)")
    if many:
        _band_plot(ax, t, samples.x, "C0", "x")
        ax.legend(fontsize=8, loc="upper right")
    else:
        x = samples.x
        for i in range(n):
            ax.plot(t, x[:, i], lw=1.0, label=node_label(i))
        ax.legend(ncol=min(n + 1, 7), fontsize=8, loc="upper right")
    ax.set_ylabel("state x_i")

    ax = axes[1]
    if many:
        _band_plot(ax, t, samples.u, "C1", "u")
        ax.legend(fontsize=8, loc="upper right")
    else:
        u = samples.u
        for i in range(n):
            ax.plot(t, u[:, i], lw=0.8, label=node_label(i))
        ax.legend(ncol=min(n, 7), fontsize=8, loc="upper right")
    ax.set_ylabel("control u_i")

    ax = axes[2]
    if weight_bands:
        _band_plot(ax, t, samples.w, "C2", "a_ij")
        ax.legend(fontsize=8, loc="upper right", title=f"{m} directed weights", title_fontsize=8)
    else:
        a = samples.w
        for e in range(m):
            ax.plot(t, a[:, e], lw=0.8, label=f"a{net.src[e] + 1}{net.dst[e] + 1}")
        ax.legend(ncol=6, fontsize=7, loc="upper right")
    ax.set_ylabel("edge weight a_ij")

    ax = axes[3]
    ev = arc.events
    sel = ev.time <= T
    ev_t, ev_n = ev.time[sel], ev.node[sel]
    counts = np.bincount(ev_n, minlength=n)
    if many or ev_t.size > MAX_EVENT_TICKS:  # one tick per event would be a solid bar
        groups = min(n, 200)
        bins_t = int(min(400, max(20, t.size // 4)))
        edges_t = np.linspace(0.0, T if T > 0 else 1.0, bins_t + 1)
        edges_n = np.linspace(-0.5, n - 0.5, groups + 1)
        hist, _, _ = np.histogram2d(ev_t, ev_n, bins=(edges_t, edges_n))
        dt = edges_t[1] - edges_t[0]
        per = n / groups
        rate = hist.T / (dt * per)  # events per second per node
        img = ax.imshow(
            rate,
            aspect="auto",
            origin="lower",
            extent=(edges_t[0], edges_t[-1], 0.5, n + 0.5),
            cmap="viridis",
            interpolation="nearest",
        )
        fig.colorbar(img, ax=ax, label="events / s / node", pad=0.01)
        ax.set_ylabel("node (N1 at the bottom)")
        ax.set_title(
            f"event density: {int(counts.sum())} events, per node min {int(counts.min())}, "
            f"median {float(np.median(counts)):g}, max {int(counts.max())}",
            fontsize=9,
        )
    else:
        for i in range(n):
            ax.vlines(ev_t[ev_n == i], i + 0.6, i + 1.4, lw=0.6)
        ax.set_yticks(np.arange(1, n + 1), [node_label(i) for i in range(n)])
        ax.set_ylabel("events")
        ax.set_title(
            "broadcasts per node: "
            + ", ".join(f"{node_label(i)} {int(v)}" for i, v in enumerate(counts))
            + f" (total {int(counts.sum())})",
            fontsize=9,
        )
    ax.set_xlabel("time t [s]")
    ax.set_xlim(0.0, T if T > 0 else 1.0)
    if path is not None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        try:  # written beside and renamed: an interruption leaves no truncated figure
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".").lower() or "png")
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
            plt.close(fig)
    return fig
