"""Sliding variables S = de + Λ e + β ∫e over time, one axis per joint, runs overlaid."""

from __future__ import annotations

from collections.abc import Sequence

from matplotlib.figure import Figure

from ..result import SimulationResult
from ._figure import (
    Runs,
    as_runs,
    color_of,
    finish,
    joint_axes,
    legend,
    shown,
    tail_start,
    template,
    zoom_limits,
)

__all__ = ["plot_sliding"]


def plot_sliding(
    results: SimulationResult | Runs,
    *,
    zoom: bool = False,
    colors: Sequence[str] | None = None,
    title: str = "Sliding variables",
) -> Figure:
    """S_j(t) for every joint [rad/s] (eqs. 4-5; zero for laws without one).

    Args:
        results: One result, or labelled results to overlay.
        zoom: Limit the y-axis to what the tail windows reach.
        colors: Colours of the runs, in order.
        title: Figure title.
    """
    every = as_runs(results)
    runs, notes = shown(every)
    first = template(every)
    names = first.joint_names
    fig, axes = joint_axes(len(names))
    tails = []
    for index, (label, result) in enumerate(runs.items()):
        tails.append(result.S[result.t >= tail_start(result)])
        for j, ax in enumerate(axes):
            ax.plot(result.t, result.S[:, j], color=color_of(index, colors), lw=0.9, label=label)
    for j, ax in enumerate(axes):
        if zoom and tails:
            ax.set_ylim(*zoom_limits([tail[:, j] for tail in tails]))
        ax.set_ylabel(f"S {names[j]} [rad/s]")
        ax.grid(alpha=0.3)
        legend(ax, len(runs))
    return finish(fig, title + (" (zoomed)" if zoom else ""), notes)
