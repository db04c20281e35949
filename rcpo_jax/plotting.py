"""Figures: return, cost (limit dashed) and lambda against timesteps, with bands over seeds."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np


def group_labels(config: Any, axes: dict[str, list] | None, num_members: int) -> list[str]:
    """A label per member saying what it is: a fixed lambda, or RCPO with its lr and start.

    Seeds are left out so that a member's seeds share one label (one line and band);
    other swept fields are named. `config` is the sweep's base Config.
    """
    labels = []
    for i in range(num_members):
        member = config.member(axes, i)
        if member.lagrange_lr > 0:
            parts = [
                f"RCPO (lr_lambda={member.lagrange_lr:g}, from lambda={member.lagrange_init:g})"
            ]
        else:
            parts = [f"fixed lambda={member.lagrange_init:g}"]
        parts += [
            f"{k}={v[i]:g}" if isinstance(v[i], float) else f"{k}={v[i]}"
            for k, v in (axes or {}).items()
            if k not in ("seed", "lagrange_init", "lagrange_lr")
        ]
        labels.append(", ".join(parts))
    return labels


def plot_panels(
    timesteps: np.ndarray,
    panels: Sequence[tuple[str, np.ndarray]],
    labels: Sequence[str],
    path: str,
    *,
    cost_limit: float | None = None,
    cost_panel: str | None = None,
    safe_below: bool = False,
    title: str | None = None,
    overwrite: bool = False,
) -> str:
    """One panel per (ylabel, values [M, U]); members with equal labels share a mean line and band.

    The band spans min..max over the group's members (seeds). On the panel named `cost_panel`
    the cost limit is dashed, and with `safe_below` the region under it is shaded green.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if os.path.exists(path) and not overwrite:
        raise FileExistsError(f"path: {path} exists; pass overwrite=True or choose a new path")
    timesteps = np.atleast_2d(timesteps)
    order = list(dict.fromkeys(labels))
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(order), 2)))
    fig, axs = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 3.8), squeeze=False)
    for ax, (ylabel, values) in zip(axs[0], panels, strict=True):
        values = np.atleast_2d(values)
        for color, label in zip(colors, order, strict=False):
            idx = [i for i, lab in enumerate(labels) if lab == label]
            x = timesteps[idx[0]]
            group = values[idx]
            if np.all(np.isnan(group)):
                continue
            with np.errstate(all="ignore"):
                mean = np.nanmean(group, axis=0)
            ax.plot(x, mean, color=color, label=label, lw=1.6)
            if len(idx) > 1:
                ax.fill_between(
                    x, np.nanmin(group, 0), np.nanmax(group, 0), color=color, alpha=0.18, lw=0
                )
        if ylabel == cost_panel and cost_limit is not None:
            ax.axhline(cost_limit, color="k", ls="--", lw=1.2, label=f"cost limit {cost_limit:g}")
            if safe_below:
                lo = min(ax.get_ylim()[0], cost_limit - 0.5)
                ax.axhspan(lo, cost_limit, color="tab:green", alpha=0.12, lw=0)
                ax.axhspan(cost_limit, ax.get_ylim()[1], color="tab:red", alpha=0.06, lw=0)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    handles, names = axs[0][0].get_legend_handles_labels()
    for ax in axs[0][1:]:
        for h, n in zip(*ax.get_legend_handles_labels(), strict=True):
            if n not in names:
                handles.append(h)
                names.append(n)
    fig.legend(
        handles,
        names,
        loc="lower center",
        ncol=min(len(names), 5),
        fontsize=8,
        frameon=False,
        bbox_to_anchor=(0.5, -0.02),
    )
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.12 if len(names) > 5 else 0.08, 1, 1))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def plot(result: Any, path: str, *, overwrite: bool = False) -> str:
    """Return, cost (cost limit dashed) and lambda of a train or sweep Result, as a PNG."""
    m = result.metrics
    labels = group_labels(result.config, result.axes, result.num_members)
    cost_name = "per-step cost (episodes)"
    panels = [
        ("episode return", m["episode_return"]),
        (cost_name, m["episode_cost"]),
        ("lambda", m["lagrange_multiplier"]),
    ]
    limits = {c.effective_cost_limit for c in map(result.member_config, range(result.num_members))}
    limit = limits.pop() if len(limits) == 1 else None
    return plot_panels(
        m["timesteps"],
        panels,
        labels,
        path,
        cost_limit=limit,
        cost_panel=cost_name,
        title=result.config.env,
        overwrite=overwrite,
    )
