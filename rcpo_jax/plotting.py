"""Figures: return, cost (limit dashed) and lambda against timesteps, with bands over seeds."""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from rcpo_jax.paths import check_new_path, prepare_new_path


def _g(value: Any) -> str:
    """A number as %g; a per-constraint tuple as a/b; anything else as str."""
    if isinstance(value, tuple):
        return "/".join(_g(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def group_labels(config: Any, axes: dict[str, list] | None, num_members: int) -> list[str]:
    """A label per member saying what it is: a fixed lambda, RCPO (lr, start) or PID (gains).

    Seeds are left out so that a member's seeds share one label (one line and band);
    other swept fields are named. `config` is the sweep's base Config.
    """
    labels = []
    for i in range(num_members):
        member = config.member(axes, i)
        lr, start = _g(member.lagrange_lr), _g(member.lagrange_init)
        learned = np.any(np.asarray(member.lagrange_lr) > 0)
        pid = np.any(np.asarray(member.pid_kp) > 0) or np.any(np.asarray(member.pid_kd) > 0)
        if pid:
            kp, kd = _g(member.pid_kp), _g(member.pid_kd)
            parts = [f"PID (K_p={kp}, K_i={lr}, K_d={kd}, from lambda={start})"]
        elif learned:
            parts = [f"RCPO (lr_lambda={lr}, from lambda={start})"]
        else:
            parts = [f"fixed lambda={start}"]
        parts += [
            f"{k}={_g(v[i])}"
            for k, v in (axes or {}).items()
            if k not in ("seed", "lagrange_init", "lagrange_lr", "pid_kp", "pid_kd")
        ]
        labels.append(", ".join(parts))
    return labels


def plot_panels(
    timesteps: np.ndarray,
    panels: Sequence[tuple[str, np.ndarray]] | Sequence[Sequence[tuple[str, np.ndarray]]],
    labels: Sequence[str],
    path: str,
    *,
    limits: dict[str, float] | None = None,
    safe_below: bool = False,
    title: str | None = None,
    overwrite: bool = False,
) -> str:
    """Panels of (ylabel, values [M, U]), one row or a list of rows; equal labels share a line.

    Members with equal labels (seeds) share a mean line and a min..max band. A panel named in
    `limits` gets that cost limit dashed, and with `safe_below` the region under it shaded.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    check_new_path("path", path, overwrite=overwrite)
    rows = [list(panels)] if isinstance(panels[0][0], str) else [list(r) for r in panels]
    limits = limits or {}
    timesteps = np.atleast_2d(timesteps)
    order = list(dict.fromkeys(labels))
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(order), 2)))
    ncols = max(len(r) for r in rows)
    fig, axs = plt.subplots(len(rows), ncols, figsize=(5.2 * ncols, 3.8 * len(rows)), squeeze=False)
    for r, row in enumerate(rows):
        for ax, (ylabel, values) in zip(axs[r], row, strict=False):
            values = np.atleast_2d(values)
            for color, label in zip(colors, order, strict=False):
                idx = [i for i, lab in enumerate(labels) if lab == label]
                x = timesteps[idx[0]]
                group = values[idx]
                if np.all(np.isnan(group)):
                    continue
                with warnings.catch_warnings():  # steps before any member's first episode
                    warnings.simplefilter("ignore", RuntimeWarning)
                    mean = np.nanmean(group, axis=0)
                    lo, hi = np.nanmin(group, 0), np.nanmax(group, 0)
                ax.plot(x, mean, color=color, label=label, lw=1.6)
                if len(idx) > 1:
                    ax.fill_between(
                        x,
                        lo,
                        hi,
                        color=color,
                        alpha=0.18,
                        lw=0,
                        label="band: min..max over seeds, line: their mean",
                    )
            if ylabel in limits:
                limit = limits[ylabel]
                ax.axhline(limit, color="k", ls="--", lw=1.2, label=f"cost limit {limit:g}")
                if safe_below:
                    lo = min(ax.get_ylim()[0], limit - 0.5)
                    ax.axhspan(lo, limit, color="tab:green", alpha=0.12, lw=0)
                    ax.axhspan(limit, ax.get_ylim()[1], color="tab:red", alpha=0.06, lw=0)
            ax.set_xlabel("environment steps")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        for ax in axs[r][len(row) :]:
            ax.axis("off")
    handles, names = [], []
    for ax in axs.flat:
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
    bottom = (0.12 if len(names) > 5 else 0.08) / len(rows)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    prepare_new_path("path", path, overwrite=overwrite)
    fig.savefig(path, dpi=140, bbox_inches="tight")
    plt.close(fig)
    return path


def plot(result: Any, path: str, *, overwrite: bool = False) -> str:
    """Return, cost (cost limit dashed) and lambda of a train or sweep Result, as a PNG (a run
    directory's: `plot(rcpo_jax.load_run(run_dir), path)`).

    `path` must not exist unless `overwrite=True`; missing parent folders are created (the
    rule of every path the library writes: `rcpo_jax.paths`).

    Before any episode has ended, the rollouts' per-step reward and cost stand in for the
    episodes' return and cost (the panel titles say which).

    With several constraints, one row of panels per constraint, each with its own limit.
    """
    if isinstance(result, (str, os.PathLike)):  # load_run from here: a cycle (Result.plot)
        raise TypeError(
            f"result: plot takes a Result; for a run directory, "
            f"plot(rcpo_jax.load_run({os.fspath(result)!r}), ...) (got a path)"
        )
    if not hasattr(result, "metrics"):
        raise TypeError(
            f"result: plot takes a Result (what train and sweep return) (got "
            f"{type(result).__name__})"
        )
    m = result.metrics
    labels = group_labels(result.config, result.axes, result.num_members)
    limits = [
        np.broadcast_to(np.asarray(c.effective_cost_limit, np.float64), (c.num_costs,))
        for c in map(result.member_config, range(result.num_members))
    ]
    num_costs = result.config.num_costs
    # A run shorter than an episode (HalfCheetah's 1000 steps) has no episode totals yet:
    # its rollouts' per-step means are shown instead, and the panel says so.
    episodes = bool(np.isfinite(np.asarray(m["episode_return"])).any())
    source = "episodes" if episodes else "rollouts"
    ret = m["episode_return"] if episodes else m["rollout_reward"]
    cost = np.asarray(m["episode_cost"] if episodes else m["rollout_cost"])
    lam = np.asarray(m["lagrange_multiplier"])
    if num_costs == 1:
        cost, lam = cost[..., None], lam[..., None]
    rows, panel_limits = [], {}
    for i in range(num_costs):
        name = f"per-step cost ({source})" + (f", constraint {i + 1}" if num_costs > 1 else "")
        same = {float(lim[i]) for lim in limits}
        if len(same) == 1:
            panel_limits[name] = same.pop()
        rows.append(
            [
                ("episode return" if episodes else "per-step reward (rollouts)", ret),
                (name, cost[..., i]),
                ("lambda" + (f" {i + 1}" if num_costs > 1 else ""), lam[..., i]),
            ]
        )
    return plot_panels(
        m["timesteps"],
        rows,
        labels,
        path,
        limits=panel_limits,
        title=result.config.env,
        overwrite=overwrite,
    )
