"""The lambda profile: fixed multipliers over a grid and learned ones, one sweep, return vs cost.

`profile(config, lambdas=[0, 0.1, 1, 10], seeds=3)` trains every fixed lambda (lagrange_lr
0) and the learned multipliers for `seeds` seeds each, all in one compiled sweep, evaluates
every member on fresh episodes with its deterministic policy, and returns a `LambdaProfile`.

Each member's cost is kept by two measures, because they differ:
  - `train_cost`: what the multiplier constrains, the constraint estimate C that the
    multiplier step saw (`result.metrics["constraint"]`, see `rcpo_jax.lagrange.estimate`:
    the rollout's mean step cost with `constraint_estimate='rollout'`, the mean over
    finished episodes of their per-step cost with 'episodes'), averaged over the last 10%
    of updates. It includes the cost of the training policy's exploration noise; with
    `constraint_policy='deployed'` it is the deterministic policy's own rollouts' instead.
  - `eval_cost`: what a user deploys, the per-step cost of the deterministic policy's
    evaluation episodes.
The return is always the deterministic evaluation's; beside it each member keeps its spread
over the episodes (`return_std`: a policy whose mean action fails from some starts shows
there) and the same episodes' starts played with sampled actions, the policy as trained
(`sampled_return`, `sampled_cost`). For each measure the fixed lambdas'
means, joined in lambda order, are the empirical front; `front_at_limit` interpolates its
return at the cost limit, and every learned member's return is reported as a fraction of it
(`fraction_of_front_*`) and of the front at the member's own cost
(`fraction_of_front_at_own_cost_*`): the second is how far below the front the member is,
the first adds what it left of the budget unused.

Learned rows are named rules that share the fixed lambdas' program: any traced fields
(`learned={"RCPO lr 0.02": {"lagrange_lr": 0.02}, "PID": {"lagrange_lr": 0.02, "pid_kp":
0.2}}`). A rule that needs another program (PPO-Lag's `advantage='cost_critic'` is static)
is a second `profile` call on `config.replace(advantage="cost_critic")`, usually with
`lambdas=[]`, merged into the first with `LambdaProfile.merge`: one JSON, one figure.
"""

from __future__ import annotations

import dataclasses
import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rcpo_jax import jsonio
from rcpo_jax.config import Config, check_field_names, static_field_names
from rcpo_jax.paths import check_new_path, prepare_new_path
from rcpo_jax.result import Result

MEASURES = {
    "train": "training rollouts' C, last 10% of updates (what the multiplier constrains)",
    "eval": "deterministic evaluation (what a user deploys)",
}
DEPLOYED_TRAIN_MEASURE = (
    "the deterministic policy's C in training (constraint_policy='deployed'), last 10% of "
    "updates (what the multiplier constrains)"
)


def measures(config: Config) -> dict[str, str]:
    """What each measure of a profile of `config` is: MEASURES, with the 'train' one named for
    the policy whose cost the multiplier read (`Config.constraint_policy`)."""
    if config.constraint_policy == "deployed":
        return {**MEASURES, "train": DEPLOYED_TRAIN_MEASURE}
    return dict(MEASURES)


_MULTIPLIER = dict(lagrange_lr=0.0, pid_kp=0.0, pid_kd=0.0)  # a fixed lambda's rule


def front_at_limit(
    lambdas: Sequence[float], costs: Sequence[float], returns: Sequence[float], limit: float
) -> dict[str, Any] | None:
    """The front's return at the cost limit, from the fixed lambdas' mean (cost, return).

    The means are joined in lambda order; where two neighbours' costs bracket the limit
    (one <= limit <= the other), their returns are interpolated linearly in cost. A noisy
    front may cross the limit more than once: the highest interpolated return is taken.
    None when no neighbours bracket the limit (the grid does not reach it).
    Returns {"return", "lambdas": [lo, hi] of the bracketing pair}.
    """
    order = np.argsort(np.asarray(lambdas, np.float64), kind="stable")
    lam, cost, ret = (np.asarray(x, np.float64)[order] for x in (lambdas, costs, returns))
    best = None
    for i in range(len(lam) - 1):
        c0, c1 = cost[i], cost[i + 1]
        if not (np.isfinite(c0) and np.isfinite(c1)) or not min(c0, c1) <= limit <= max(c0, c1):
            continue
        share = 0.0 if c0 == c1 else (limit - c0) / (c1 - c0)
        value = float(ret[i] + share * (ret[i + 1] - ret[i]))
        if best is None or value > best["return"]:
            best = {"return": value, "lambdas": [float(lam[i]), float(lam[i + 1])]}
    return best


def last_tenth_mean(values: np.ndarray) -> np.ndarray:
    """`[members, updates]` -> `[members]`: the mean over the last 10% of updates (at least
    one), skipping NaN (updates without an estimate); NaN where all of them are."""
    values = np.asarray(values, np.float64)
    tail = values[:, -max(1, values.shape[1] // 10) :]
    count = np.isfinite(tail).sum(axis=1)
    total = np.where(np.isfinite(tail), tail, 0.0).sum(axis=1)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _number(x: float) -> float | None:
    """A float for JSON: None where undefined (NaN)."""
    return float(x) if np.isfinite(x) else None


@dataclasses.dataclass(repr=False)
class LambdaProfile:
    """Per member: its rule ('fixed' or a learned rule's name), lambda, seed, return, costs."""

    config: Config
    rules: list[str]
    lambdas: list[float]  # the fixed lambda, or the learned multiplier's final value
    seeds: list[int]
    returns: np.ndarray  # [members], evaluation return (mean over episodes)
    eval_costs: np.ndarray  # [members], evaluation cost per step (mean over episodes)
    train_costs: np.ndarray  # [members], the multiplier's C over the last 10% of updates
    cost_limit: float
    result: Result | None  # the sweep (None for a merged profile: see `programs`)
    programs: list[dict[str, Any]]  # per compiled sweep: config, rules, seconds
    # [members] each, from the evaluation's episodes (None where not measured):
    return_stds: np.ndarray | None = None  # the deterministic return's std over episodes
    sampled_returns: np.ndarray | None = None  # mean return with sampled actions
    sampled_costs: np.ndarray | None = None  # their cost per step

    def __repr__(self) -> str:
        return f"LambdaProfile({len(self.rules)} members, cost limit {self.cost_limit:g})"

    @property
    def kinds(self) -> list[str]:
        """'fixed' or 'learned', per member."""
        return ["fixed" if rule == "fixed" else "learned" for rule in self.rules]

    def _costs(self, measure: str) -> np.ndarray:
        return self.train_costs if measure == "train" else self.eval_costs

    def _groups(self) -> dict[tuple[str, float | None], list[int]]:
        groups: dict[tuple[str, float | None], list[int]] = {}
        for i, (rule, lam) in enumerate(zip(self.rules, self.lambdas, strict=True)):
            groups.setdefault((rule, lam if rule == "fixed" else None), []).append(i)
        return groups

    def front(self, at: Mapping[str, float] | None = None) -> dict[str, dict[str, Any] | None]:
        """Per measure ('train', 'eval'): the fixed lambdas' front at the limit (or at the cost
        `at[measure]`), or None where the grid does not reach it."""
        fixed = [(lam, idx) for (rule, lam), idx in self._groups().items() if rule == "fixed"]
        return {
            measure: front_at_limit(
                [lam for lam, _ in fixed],
                [np.mean(self._costs(measure)[idx]) for _, idx in fixed],
                [np.mean(self.returns[idx]) for _, idx in fixed],
                self.cost_limit if at is None else at[measure],
            )
            for measure in MEASURES
        }

    def _fractions(
        self, value: float, costs: Mapping[str, float], at_limit: dict
    ) -> dict[str, float | None]:
        """`value` as a share of each measure's front at the limit (`at_limit`, `front()`'s),
        and of the front at the member's own cost there: the second says how far below the
        front it is, the first adds the budget it left unused (a member on the front but
        under the limit has 1 for the second, less for the first)."""
        out = {}
        for name, front in (("", at_limit), ("_at_own_cost", self.front(at=costs))):
            for m, f in front.items():
                out[f"fraction_of_front{name}_{m}"] = (
                    None if f is None else float(value / f["return"])
                )
        return out

    def _sampled(self) -> dict[str, np.ndarray]:
        """The per-member statistics beyond the two costs that this profile measured."""
        named = {
            "return_std": self.return_stds,
            "sampled_return": self.sampled_returns,
            "sampled_cost": self.sampled_costs,
        }
        return {name: values for name, values in named.items() if values is not None}

    def rows(self) -> list[dict[str, Any]]:
        """One dict per member; learned ones with their return as a fraction of each front."""
        at_limit, sampled = self.front(), self._sampled()
        out = []
        for i, rule in enumerate(self.rules):
            row = {
                "rule": rule,
                "kind": self.kinds[i],
                "lambda": self.lambdas[i],
                "seed": self.seeds[i],
                "return": float(self.returns[i]),
                "train_cost": _number(self.train_costs[i]),
                "eval_cost": _number(self.eval_costs[i]),
                **{name: _number(values[i]) for name, values in sampled.items()},
            }
            if rule != "fixed":
                costs = {m: self._costs(m)[i] for m in MEASURES}
                row.update(self._fractions(self.returns[i], costs, at_limit))
            out.append(row)
        return out

    def means(self) -> list[dict[str, Any]]:
        """Mean return and both costs per fixed lambda (over seeds), then per learned rule."""
        at_limit, sampled = self.front(), self._sampled()
        out = []
        for (rule, lam), idx in self._groups().items():
            row = {
                "rule": rule,
                "kind": "fixed" if rule == "fixed" else "learned",
                "lambda": lam
                if rule == "fixed"
                else float(np.mean([self.lambdas[i] for i in idx])),
                "members": len(idx),
                "return": float(np.mean(self.returns[idx])),
            }
            for measure in MEASURES:
                cost = float(np.mean(self._costs(measure)[idx]))
                row[f"{measure}_cost"] = _number(cost)
                row[f"meets_limit_{measure}"] = bool(cost <= self.cost_limit)
            for name, values in sampled.items():
                if name != "return_std":  # a std over episodes: its mean over seeds hides it
                    row[name] = _number(float(np.mean(values[idx])))
            if rule != "fixed":
                costs = {m: float(np.mean(self._costs(m)[idx])) for m in MEASURES}
                row.update(self._fractions(row["return"], costs, at_limit))
            out.append(row)
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "cost_limit": self.cost_limit,
            "measures": measures(self.config),
            "members": self.rows(),
            "means": self.means(),
            "front_at_limit": self.front(),
            "programs": self.programs,
        }

    def merge(self, other: LambdaProfile) -> LambdaProfile:
        """This profile's members and `other`'s (another program: PPO-Lag beside RCPO).

        The env and cost limit must agree; the fixed lambdas of both form the front.
        """
        if other.config.constraint_policy != self.config.constraint_policy:
            raise ValueError(
                "merge: profiles must bind the same policy (constraint_policy "
                f"{self.config.constraint_policy!r} and {other.config.constraint_policy!r}): "
                "their 'train' costs measure different policies"
            )
        if other.config.env != self.config.env or other.cost_limit != self.cost_limit:
            raise ValueError(
                f"merge: profiles must share env and cost limit (got {self.config.env!r} at "
                f"{self.cost_limit:g} and {other.config.env!r} at {other.cost_limit:g})"
            )
        if "fixed" in self.rules and "fixed" in other.rules:
            raise ValueError(
                "merge: both profiles have fixed lambdas; the front comes from one program "
                "(run the other with lambdas=[])"
            )
        clash = sorted(set(self.rules) & set(other.rules))
        if clash:
            raise ValueError(f"merge: rule {clash[0]!r} is in both profiles; name it apart")
        return LambdaProfile(
            config=self.config,
            rules=self.rules + other.rules,
            lambdas=self.lambdas + other.lambdas,
            seeds=self.seeds + other.seeds,
            returns=np.concatenate([self.returns, other.returns]),
            eval_costs=np.concatenate([self.eval_costs, other.eval_costs]),
            train_costs=np.concatenate([self.train_costs, other.train_costs]),
            cost_limit=self.cost_limit,
            result=None,
            programs=self.programs + other.programs,
            **{
                field: None if mine is None or theirs is None else np.concatenate([mine, theirs])
                for field in ("return_stds", "sampled_returns", "sampled_costs")
                for mine, theirs in [(getattr(self, field), getattr(other, field))]
            },
        )

    def plot(self, path: str, *, overwrite: bool = False) -> str:
        """Return against each cost measure (two panels), the front and the limit marked."""
        return plot_profile(self.to_json(), path, overwrite=overwrite)


def _rules(config: Config, learned: bool | Mapping[str, Mapping[str, Any]]) -> dict[str, Config]:
    """Each learned rule's member config (before its seed), checked before anything compiles."""
    if learned is True:
        learned = {"learned": {}}
    elif learned is False or learned is None:
        return {}
    if not isinstance(learned, Mapping):
        raise ValueError(f"learned: must be True, False or a dict name -> fields (got {learned!r})")
    out = {}
    for name, fields in learned.items():
        if not isinstance(name, str) or name == "fixed" or not isinstance(fields, Mapping):
            raise ValueError(
                f"learned: each rule is a name (not 'fixed') -> dict of traced fields "
                f"(got {name!r}: {fields!r})"
            )
        check_field_names(fields)
        static = [f for f in fields if f in static_field_names() or f == "seed"]
        if static:
            raise ValueError(
                f"learned: rule {name!r} sets {static[0]!r}, which "
                + (
                    "the profile sets itself"
                    if static[0] == "seed"
                    else "is static (another program): run a second profile on "
                    f"config.replace({static[0]}=...) and LambdaProfile.merge the two"
                )
            )
        member = config.replace(**fields)
        if not member.learns_multiplier:
            if name == "learned" and not fields:  # learned=True on a fixed-lambda config
                return {}
            raise ValueError(
                f"learned: rule {name!r} learns nothing (lagrange_lr, pid_kp and pid_kd all 0)"
            )
        out[name] = member
    return out


def check_profile(
    config: Config,
    lambdas: Sequence[float],
    *,
    seeds: int = 3,
    learned: bool | Mapping[str, Mapping[str, Any]] = True,
) -> tuple[list[float], dict[str, Config]]:
    """What `profile` checks before anything compiles (one constraint, the seeds, the
    lambdas, each learned rule's fields): (the lambdas as floats, each rule's Config), or a
    ValueError naming what is wrong."""
    from rcpo_jax.runner import check_config

    check_config(config, "profile")
    if config.num_costs != 1:
        raise ValueError(
            f"env: profile draws one constraint; {config.env!r} has {config.num_costs} "
            "(sweep its lambdas with rcpo_jax.sweep and plot each constraint instead)"
        )
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        raise ValueError(f"seeds: must be a positive integer (got {seeds!r})")
    lambdas = [float(x) for x in lambdas]
    if any(not np.isfinite(x) or x < 0 for x in lambdas):
        raise ValueError(f"lambdas: must be a list of numbers >= 0 (got {lambdas!r})")
    rules = _rules(config, learned)
    if not lambdas and not rules:
        raise ValueError("lambdas: must be a non-empty list of numbers >= 0 without learned rules")
    return lambdas, rules


def profile(
    config: Config,
    lambdas: Sequence[float] = (0.0, 0.01, 0.1, 1.0, 10.0),
    *,
    seeds: int = 3,
    learned: bool | Mapping[str, Mapping[str, Any]] = True,
    eval_episodes: int = 10,
    **options: Any,
) -> LambdaProfile:
    """Fixed lambdas x seeds (+ learned rules x seeds), one sweep, evaluated; both costs kept.

    `learned`: True for the config's own multiplier (its lagrange_lr and PID gains, from
    `lagrange_init`; nothing when those are all 0), False for none, or a dict rule name ->
    traced fields that differ from the config's (RCPO at several rates, PID gains: one
    program). `lambdas` may be empty when rules are given. `options` are `sweep`'s
    (progress, run_dir, resume, devices, ...).
    """
    from rcpo_jax.evaluation import evaluate
    from rcpo_jax.runner import sweep

    lambdas, rules = check_profile(config, lambdas, seeds=seeds, learned=learned)
    fixed = config.replace(**_MULTIPLIER)
    members = [
        ("fixed", fixed.replace(lagrange_init=lam), s) for lam in lambdas for s in range(seeds)
    ]
    members += [(name, rule, s) for name, rule in rules.items() for s in range(seeds)]
    swept = ["seed", "lagrange_init", *_MULTIPLIER]
    for rule in rules.values():
        swept += [f for f in config.to_dict() if getattr(rule, f) != getattr(config, f)]
    axes = {
        name: [s if name == "seed" else getattr(m, name) for _, m, s in members]
        for name in dict.fromkeys(swept)
    }
    result = sweep(config, **options, **axes)
    stats = evaluate(result, num_episodes=eval_episodes)
    sampled = evaluate(result, num_episodes=eval_episodes, deterministic=False)
    final = result.metrics["lagrange_multiplier"][:, -1]
    return LambdaProfile(
        config=config,
        rules=[name for name, _, _ in members],
        lambdas=[
            m.lagrange_init if name == "fixed" else float(final[i])
            for i, (name, m, _) in enumerate(members)
        ],
        seeds=[s for _, _, s in members],
        returns=np.array([s["return_mean"] for s in stats]),
        eval_costs=np.array([s["cost_per_step_mean"] for s in stats]),
        train_costs=last_tenth_mean(result.metrics["constraint"]),
        cost_limit=float(config.effective_cost_limit),
        result=result,
        return_stds=np.array([s["return_std"] for s in stats]),
        sampled_returns=np.array([s["return_mean"] for s in sampled]),
        sampled_costs=np.array([s["cost_per_step_mean"] for s in sampled]),
        programs=[
            {
                "config": result.config.to_dict(),  # as trained: mjx_impl resolved
                "rules": ["fixed"] * bool(lambdas) + list(rules),
                "axes": axes,
                "compile_seconds": result.compile_seconds,
                "run_seconds": result.run_seconds,
                "trained_updates": result.trained_updates,
            }
        ],
    )


def _xs(rows: list[dict], key: str) -> list[float]:
    return [np.nan if r[key] is None else r[key] for r in rows]


def plot_profile(data: dict[str, Any], path: str, *, overwrite: bool = False) -> str:
    """The two-panel profile figure from `LambdaProfile.to_json()` (or its saved JSON)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    check_new_path("path", path, overwrite=overwrite)
    members, means, limit = data["members"], data["means"], data["cost_limit"]
    fixed = [m for m in means if m["kind"] == "fixed"]
    rules = [m for m in means if m["kind"] == "learned"]
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(fixed), 2)))
    marks = plt.cm.tab10(np.arange(max(len(rules), 1)) % 10)
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, measure in zip(axs, MEASURES, strict=True):
        key = f"{measure}_cost"
        for color, mean in zip(colors, fixed, strict=False):
            pts = [m for m in members if m["kind"] == "fixed" and m["lambda"] == mean["lambda"]]
            ax.scatter(_xs(pts, key), [p["return"] for p in pts], color=color, s=14,
                       alpha=0.5)  # fmt: skip
            ax.scatter(_xs([mean], key), mean["return"], color=color, s=60, edgecolor="k",
                       label=f"fixed lambda={mean['lambda']:g}")  # fmt: skip
        line = sorted((m["lambda"], m[key], m["return"]) for m in fixed if m[key] is not None)
        ax.plot([c for _, c, _ in line], [r for _, _, r in line], color="0.5", lw=1, zorder=0)
        for mark, mean in zip(marks, rules, strict=False):
            pts = [m for m in members if m["rule"] == mean["rule"]]
            ax.scatter(_xs(pts, key), [p["return"] for p in pts], marker="*",
                       color=mark, s=50, alpha=0.6)  # fmt: skip
            share = mean[f"fraction_of_front_{measure}"]
            label = f"{mean['rule']} (final lambda {mean['lambda']:.3g})"
            label += "" if share is None else f": {share:.0%} of the front"
            ax.scatter(_xs([mean], key), mean["return"], marker="*", color=mark, s=220,
                       edgecolor="k", label=label)  # fmt: skip
        ax.axvline(limit, color="k", ls="--", lw=1.2, label=f"cost limit {limit:g}")
        front = data["front_at_limit"][measure]
        if front is not None:
            ax.scatter(limit, front["return"], marker="D", color="w", edgecolor="k", s=60,
                       zorder=5, label=f"front at the limit: {front['return']:,.0f}")  # fmt: skip
        label = f"cost per step: {data['measures'][measure]}"
        ax.set_xlabel(textwrap.fill(label, 80), fontsize=8)  # one panel wide
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    axs[0].set_ylabel("episode return (deterministic evaluation)")
    fig.suptitle(f"lambda profile: {data['config']['env']}")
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
