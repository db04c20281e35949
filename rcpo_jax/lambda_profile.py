"""The lambda profile: fixed multipliers over a grid and learned ones, one sweep, return vs cost.

`profile(config, lambdas=[0, 0.1, 1, 10], seeds=3)` trains every fixed lambda (lagrange_lr
0) and the config's learned multiplier (its lagrange_lr and PID gains, started at
`lagrange_init`) for `seeds` seeds each, all in one compiled sweep, evaluates every member
on fresh episodes with its deterministic policy, and returns a `LambdaProfile`: one point
(cost per step, return) per member and the mean per lambda. Plotted with the cost limit
marked, it is the empirical trade-off curve: which limits are reachable, at what return,
and where the learned multiplier lands on it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from rcpo_jax import jsonio
from rcpo_jax.config import Config
from rcpo_jax.paths import check_new_path, prepare_new_path
from rcpo_jax.result import Result


@dataclasses.dataclass(repr=False)
class LambdaProfile:
    """Per member: what it is, its evaluated return and cost; the sweep's Result."""

    config: Config
    kinds: list[str]  # "fixed" or "learned"
    lambdas: list[float]  # the fixed lambda, or the learned multiplier's final value
    seeds: list[int]
    returns: np.ndarray  # [members], evaluation return (mean over episodes)
    costs: np.ndarray  # [members], evaluation cost per step (mean over episodes)
    cost_limit: float
    result: Result

    def __repr__(self) -> str:
        return f"LambdaProfile({len(self.kinds)} members, cost limit {self.cost_limit:g})"

    def rows(self) -> list[dict[str, Any]]:
        """One dict per member."""
        return [
            {"kind": k, "lambda": lam, "seed": s, "return": float(r), "cost": float(c)}
            for k, lam, s, r, c in zip(
                self.kinds, self.lambdas, self.seeds, self.returns, self.costs, strict=True
            )
        ]

    def means(self) -> list[dict[str, Any]]:
        """Mean return and cost per fixed lambda (over seeds), then of the learned members."""
        groups: dict[tuple[str, float | None], list[int]] = {}
        for i, (kind, lam) in enumerate(zip(self.kinds, self.lambdas, strict=True)):
            groups.setdefault((kind, lam if kind == "fixed" else None), []).append(i)
        out = []
        for (kind, lam), idx in groups.items():
            out.append(
                {
                    "kind": kind,
                    "lambda": lam if kind == "fixed" else float(np.mean(self.lambdas_of(idx))),
                    "members": len(idx),
                    "return": float(np.mean(self.returns[idx])),
                    "cost": float(np.mean(self.costs[idx])),
                    "meets_limit": bool(np.mean(self.costs[idx]) <= self.cost_limit),
                }
            )
        return out

    def lambdas_of(self, idx: Sequence[int]) -> list[float]:
        return [self.lambdas[i] for i in idx]

    def to_json(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "cost_limit": self.cost_limit,
            "members": self.rows(),
            "means": self.means(),
            "compile_seconds": self.result.compile_seconds,
            "run_seconds": self.result.run_seconds,
        }

    def plot(self, path: str, *, overwrite: bool = False) -> str:
        """Return against cost per step, a point per member, the mean per lambda joined."""
        return plot_profile(self.to_json(), path, overwrite=overwrite)


def profile(
    config: Config,
    lambdas: Sequence[float] = (0.0, 0.01, 0.1, 1.0, 10.0),
    *,
    seeds: int = 3,
    learned: bool = True,
    eval_episodes: int = 10,
    **options: Any,
) -> LambdaProfile:
    """Fixed lambdas x seeds (+ the config's learned multiplier x seeds), one sweep, evaluated.

    `options` are `sweep`'s (progress, run_dir, devices, ...). The learned members use the
    config's lagrange_lr and PID gains; with `learned=False`, or a config whose lagrange_lr
    and gains are all 0, only the fixed lambdas run.
    """
    from rcpo_jax.evaluation import evaluate
    from rcpo_jax.runner import check_config, sweep

    check_config(config, "profile")
    if config.num_costs != 1:
        raise ValueError(
            f"env: profile draws one constraint; {config.env!r} has {config.num_costs} "
            "(sweep its lambdas with rcpo_jax.sweep and plot each constraint instead)"
        )
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        raise ValueError(f"seeds: must be a positive integer (got {seeds!r})")
    lambdas = [float(x) for x in lambdas]
    if not lambdas or any(not np.isfinite(x) or x < 0 for x in lambdas):
        raise ValueError(f"lambdas: must be a non-empty list of numbers >= 0 (got {lambdas!r})")
    can_learn = config.lagrange_lr > 0 or config.pid_kp > 0 or config.pid_kd > 0
    rows = [("fixed", lam, s) for lam in lambdas for s in range(seeds)]
    if learned and can_learn:
        rows += [("learned", float(config.lagrange_init), s) for s in range(seeds)]
    zero = dict(lagrange_lr=0.0, pid_kp=0.0, pid_kd=0.0)
    axes: dict[str, list] = {name: [] for name in ("seed", "lagrange_init", *zero)}
    for kind, lam, s in rows:
        axes["seed"].append(s)
        axes["lagrange_init"].append(lam)
        for name, value in zero.items():
            axes[name].append(value if kind == "fixed" else float(getattr(config, name)))
    result = sweep(config, **options, **axes)
    stats = evaluate(result, num_episodes=eval_episodes)
    final = result.metrics["lagrange_multiplier"][:, -1]
    return LambdaProfile(
        config=config,
        kinds=[k for k, _, _ in rows],
        lambdas=[lam if k == "fixed" else float(final[i]) for i, (k, lam, _) in enumerate(rows)],
        seeds=[s for _, _, s in rows],
        returns=np.array([s["return_mean"] for s in stats]),
        costs=np.array([s["cost_per_step_mean"] for s in stats]),
        cost_limit=float(config.effective_cost_limit),
        result=result,
    )


def plot_profile(data: dict[str, Any], path: str, *, overwrite: bool = False) -> str:
    """The profile figure from `LambdaProfile.to_json()` (or its saved JSON)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    check_new_path("path", path, overwrite=overwrite)
    members, means, limit = data["members"], data["means"], data["cost_limit"]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    fixed = [m for m in means if m["kind"] == "fixed"]
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(fixed), 2)))
    for color, mean in zip(colors, fixed, strict=False):
        pts = [m for m in members if m["kind"] == "fixed" and m["lambda"] == mean["lambda"]]
        ax.scatter([p["cost"] for p in pts], [p["return"] for p in pts], color=color, s=18,
                   alpha=0.6)  # fmt: skip
        ax.scatter(mean["cost"], mean["return"], color=color, s=70, edgecolor="k",
                   label=f"fixed lambda={mean['lambda']:g}")  # fmt: skip
    ax.plot([m["cost"] for m in fixed], [m["return"] for m in fixed], color="0.5", lw=1, zorder=0)
    for mean in (m for m in means if m["kind"] == "learned"):
        pts = [m for m in members if m["kind"] == "learned"]
        ax.scatter([p["cost"] for p in pts], [p["return"] for p in pts], marker="*",
                   color="tab:red", s=60, alpha=0.6)  # fmt: skip
        ax.scatter(mean["cost"], mean["return"], marker="*", color="tab:red", s=220,
                   edgecolor="k", label=f"learned (final lambda {mean['lambda']:.3g})")  # fmt: skip
    ax.axvline(limit, color="k", ls="--", lw=1.2, label=f"cost limit {limit:g}")
    ax.set_xlabel("cost per step (evaluation)")
    ax.set_ylabel("episode return (evaluation)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"lambda profile: {data['config']['env']}")
    fig.tight_layout()
    prepare_new_path("path", path, overwrite=overwrite)
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return path


def write_json(prof: LambdaProfile, path: str) -> str:
    """Save the profile's numbers (never over an existing file; see rcpo_jax.paths)."""
    with open(prepare_new_path("path", path), "x") as f:
        jsonio.dump(prof.to_json(), f, indent=1)
    return path
