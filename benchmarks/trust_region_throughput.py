"""How much a trust-region step costs: training throughput of TRPO, CPO and PCPO against PPO.

    python -m benchmarks.trust_region_throughput [--updates 20] [--repeats 3]

Every rule trains the same env with the same rollouts (num_envs x num_steps) and the same
critic epochs and minibatches, so the difference is the policy update: PPO's clipped epochs
against one CG solve (two for CPO and PCPO), the Fisher-vector products and the line search.
Each program is compiled once (timed apart), then run `--repeats` times; the best run counts
(the machine is shared). Writes benchmarks/results/trust_region_throughput-<device>-<time>.json.
Self-contained: it needs only rcpo_jax.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time

import jax
import numpy as np

from rcpo_jax import Config, make_train
from rcpo_jax.algorithms import ALGORITHMS

TRUST_REGION = ("TRPO", "TRPOLag", "TRPOPID", "CPO", "PCPO")
TRUST_REGION_ALGORITHMS = {name: ALGORITHMS[name] for name in TRUST_REGION}

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")

# The trust-region entries' own fields, with the rollout and the critics' epochs kept PPO's.
_KEEP = ("update_epochs", "num_minibatches", "num_envs", "num_steps", "total_timesteps")


def _rule_config(base: Config, name: str | None) -> Config:
    if name is None:
        return base
    overrides = {k: v for k, v in TRUST_REGION_ALGORITHMS[name].items() if k not in _KEEP}
    return base.replace(**overrides)


def _time(config: Config, repeats: int) -> dict:
    fn = jax.jit(make_train(config))
    hp = config.hyperparams()
    start = time.perf_counter()
    compiled = fn.lower(hp).compile()
    compile_s = time.perf_counter() - start
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(hp))
        runs.append(time.perf_counter() - start)
    steps = config.num_updates * config.batch_size
    return dict(
        compile_s=compile_s,
        run_s=runs,
        best_run_s=min(runs),
        steps=steps,
        steps_per_s=steps / min(runs),
    )


def main(argv=None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="cartpole")
    parser.add_argument("--updates", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=RESULTS)
    args = parser.parse_args(argv)

    base = Config(env=args.env)
    base = base.replace(total_timesteps=args.updates * base.batch_size)
    rows = {}
    for name in ("PPO", "TRPO", "CPO", "PCPO"):
        config = _rule_config(base, None if name == "PPO" else name)
        rows[name] = _time(config, args.repeats)
        rows[name]["config"] = config.to_dict()
        print(
            f"{name:5s} {rows[name]['steps_per_s']:10.0f} steps/s "
            f"(best of {args.repeats}: {rows[name]['best_run_s']:.2f} s; "
            f"compile {rows[name]['compile_s']:.1f} s)",
            flush=True,
        )
    for row in rows.values():
        row["relative_to_ppo"] = row["steps_per_s"] / rows["PPO"]["steps_per_s"]
    device = jax.devices()[0]
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%S")
    out = dict(
        benchmark="trust_region_throughput",
        time=stamp,
        device=f"{device.platform} ({device.device_kind})",
        cpu_count=os.cpu_count(),
        nice=os.nice(0),
        load_average_at_end=os.getloadavg(),
        machine=platform.machine(),
        versions=dict(jax=jax.__version__, numpy=np.__version__, python=platform.python_version()),
        env=args.env,
        updates=args.updates,
        repeats=args.repeats,
        note="each rule: the same rollouts and critic epochs as PPO; best of the repeats",
        rows=rows,
    )
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"trust_region_throughput-{device.platform}-{stamp}.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2)
    for name, row in rows.items():
        print(f"{name:5s} {row['relative_to_ppo']:.2f} x PPO's throughput")
    print(path)
    return path


if __name__ == "__main__":
    main()
