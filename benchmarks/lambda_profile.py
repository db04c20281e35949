"""The lambda profile: fixed lambdas against learned multipliers, return against both costs.

    python -m benchmarks.lambda_profile [--preset cartpole-seed] [--lambdas 0 0.1 1 10]
        [--seeds 3] [--rcpo-lr 0.02 0.1] [--pid KI KP KD ...] [--rule NAME=VALUE,... ...]
        [--ppo-lag-lr 0.02] [--set NAME=VALUE ...] [--run-dir DIR [--chunk-updates N]]

One sweep (`rcpo_jax.profile`): every fixed lambda and the learned rules (RCPO at each
`--rcpo-lr`, the PID rule of each `--pid`, any traced fields of each `--rule`, such as
`lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0`; with none of them, the preset's own
multiplier), `--seeds` seeds each. `--ppo-lag-lr` adds PPO-Lag (advantage='cost_critic' is
static, so another program) as a second profile merged into the first. Each member's cost by
both measures (the multiplier's C over the last 10% of updates; the deterministic
evaluation), the front's return interpolated at the limit on each, and each learned member's
return as a fraction of it. With `--run-dir` each program checkpoints into DIR/<advantage>
and the same command again resumes it. JSON and the two-panel figure go to
benchmarks/results/.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import rcpo_jax
from benchmarks.common import preset_config, table, write
from rcpo_jax.config import field_names, refusal
from rcpo_jax.lambda_profile import check_profile, plot_profile


def parse_rule(spec: str) -> tuple[str, dict]:
    """`--rule NAME=VALUE,NAME=VALUE`: (its name in the tables, the fields); VALUE is JSON."""
    fields = {}
    for part in spec.split(","):
        name, sep, text = part.partition("=")
        try:
            value = json.loads(text) if sep and name.strip() else None
        except json.JSONDecodeError:
            value = None
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(_not_a_number(name.strip() if sep else "", text, spec))
        if name.strip() in fields:
            raise ValueError(f"--rule: {name.strip()} given twice (in {spec!r})")
        fields[name.strip()] = value
    return " ".join(f"{k}={v:g}" for k, v in fields.items()), fields


def _not_a_number(name: str, text: str, spec: str) -> str:
    """The refusal of a --rule part whose value is no number: the Config's own (naming the
    field and what it takes) where NAME is a field, else the form --rule expects."""
    why = refusal(name, text) if name in field_names() else None
    if why:
        return f"--rule: {why} (in {spec!r})"
    return (
        "--rule: expected NAME=NUMBER[,NAME=NUMBER...] of traced Config fields, "
        f"e.g. lagrange_lr=0.05,pid_kp=1 (got {spec!r})"
    )


def learned_rules(rcpo_lrs, pids, specs=()) -> dict[str, dict] | bool:
    """The rules sharing the fixed lambdas' program; True (the preset's) when none given."""
    rules = {f"RCPO lr={lr:g}": {"lagrange_lr": lr} for lr in rcpo_lrs}
    for ki, kp, kd in pids or ():
        rules[f"PID K_i={ki:g} K_p={kp:g} K_d={kd:g}"] = dict(lagrange_lr=ki, pid_kp=kp, pid_kd=kd)
    for spec in specs:
        name, fields = parse_rule(spec)
        if name in rules:
            raise ValueError(f"--rule {name}: given twice (the same members would train twice)")
        rules[name] = fields
    return rules or True


def prepare(args: argparse.Namespace):
    """(the Config, the learned rules) from the command line, checked before anything
    compiles: the preset and `--set` by the Config, the rest by `check_profile` (the
    seeds, the lambdas, each rule's fields: a misspelt, static or out-of-range field named,
    a rule that learns nothing). ValueError otherwise."""
    config = preset_config(args)
    rules = learned_rules(args.rcpo_lr, args.pid, args.rule)
    check_profile(config, args.lambdas, seeds=args.seeds, learned=rules)
    return config, rules


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.lambda_profile", description=__doc__.splitlines()[0]
    )
    p.add_argument(
        "--preset", default="cartpole-seed", choices=rcpo_jax.presets.names(),
        help="the Config (%(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--lambdas", type=float, nargs="+", default=[0, 0.1, 0.3, 1, 3, 10],
        help="the fixed lambdas of the front (%(default)s)",
    )  # fmt: skip
    p.add_argument("--seeds", type=int, default=3, help="seeds per lambda and rule (%(default)s)")
    p.add_argument(
        "--rcpo-lr", type=float, nargs="*", default=[],
        help="an RCPO rule at each of these multiplier rates (none: the preset's own rule "
        "unless --pid is given)",
    )  # fmt: skip
    p.add_argument(
        "--pid", type=float, nargs=3, action="append", default=None, metavar=("KI", "KP", "KD"),
        help="a PID rule (repeatable: several gains in the one program)",
    )  # fmt: skip
    p.add_argument(
        "--rule", action="append", default=[], metavar="NAME=VALUE,...",
        help="a learned rule by its traced fields, e.g. lagrange_lr=0.05,pid_kp=1,"
        "pid_delta_p_ema_alpha=0 (repeatable: several rules in the one program)",
    )  # fmt: skip
    p.add_argument("--ppo-lag-lr", type=float, default=None, help="add PPO-Lag at this lr")
    p.add_argument(
        "--eval-episodes", type=int, default=10, help="evaluation episodes per member (%(default)s)"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="a Config field over the preset, e.g. total_timesteps=1000000 (the preset's "
        "otherwise; repeatable)",
    )  # fmt: skip
    p.add_argument("--run-dir", default=None, help="checkpoint (and resume) here")
    p.add_argument("--chunk-updates", type=int, default=None, help="updates per checkpoint")
    p.add_argument("--out", default=None, help="folder for the JSON and PNG (benchmarks/results/)")
    return p


def main() -> None:
    p = parser()
    args = p.parse_args()
    try:
        config, rules = prepare(args)
    except ValueError as e:  # one line, before anything compiles
        p.error(str(e))

    def run(config, lambdas, learned):
        run_dir = args.run_dir and os.path.join(args.run_dir, config.advantage)
        return rcpo_jax.profile(
            config, lambdas, seeds=args.seeds, learned=learned, eval_episodes=args.eval_episodes,
            progress=True, run_dir=run_dir, resume=run_dir is not None,
            chunk_updates=args.chunk_updates,
        )  # fmt: skip

    start = time.perf_counter()
    prof = run(config, args.lambdas, rules)
    if args.ppo_lag_lr is not None:
        lag = config.replace(advantage="cost_critic", pid_kp=0.0, pid_kd=0.0)
        rule = {f"PPO-Lag lr={args.ppo_lag_lr:g}": {"lagrange_lr": args.ppo_lag_lr}}
        prof = prof.merge(run(lag, [], rule))
    data = {"preset": args.preset, "wall_s": time.perf_counter() - start, **prof.to_json()}
    path = write(f"lambda_profile-{args.preset}", data, args.out)
    print(table(prof.means(), list(prof.means()[-1])))
    front = {m: f and round(f["return"], 1) for m, f in data["front_at_limit"].items()}
    print(f"the front's return at the limit, by measure (None: no fixed lambda each side): {front}")
    print(f"wrote {path}")
    print(f"wrote {plot_profile(data, os.path.splitext(path)[0] + '.png')}")


if __name__ == "__main__":
    main()
