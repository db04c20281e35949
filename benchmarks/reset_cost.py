"""What a fresh reset state at every step costs HalfCheetah, against a reset state cached once.

    python -m benchmarks.reset_cost [--num-envs 64] [--steps 200] [--repeats 5]

`Env.step` builds a fresh reset state (`init(reset_key)`, for MJX a whole `mjx.Data`) at
every step and selects it where an episode ended, so every episode starts from its own
random state (as Gymnasium's). Brax's training wrapper instead keeps each env's first reset
state and restarts every episode from it. The `cached` variant here is an upper bound on
what caching can save: its `init` returns one state computed ahead of time (a constant
to XLA), so no reset is computed at all, while the per-step select stays. Measured, side
by side and interleaved: raw env steps/s (`--steps` steps of `--num-envs` vmapped envs)
and training steps/s of the halfcheetah-seed preset (chunks of `--chunk-updates`).
"""

from __future__ import annotations

import argparse
import dataclasses

import jax
import numpy as np

from benchmarks.common import table, time_chunks, timed, write
from rcpo_jax import Config, envs
from rcpo_jax.envs.halfcheetah import HalfCheetah


@dataclasses.dataclass(frozen=True)
class CachedResetHalfCheetah(HalfCheetah):
    """HalfCheetah whose reset state is computed once (upper bound on caching it)."""

    def init(self, key):
        with jax.ensure_compile_time_eval():
            return super().init(jax.random.PRNGKey(0))


NAMES = {"fresh": "halfcheetah", "cached": "halfcheetah_cached_reset"}


def raw_steps(env_name: str, num_envs: int, steps: int):
    env = envs.make(env_name)

    @jax.jit
    def run(timestep, key):
        def body(ts, k):
            action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1, maxval=1)
            return jax.vmap(env.step)(ts, action), None

        return jax.lax.scan(body, timestep, jax.random.split(key, steps))[0]

    timestep = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    compiled_run, compile_s = timed(lambda: run.lower(timestep, jax.random.PRNGKey(1)).compile())
    return compiled_run, timestep, compile_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--chunk-updates", type=int, default=4)
    parser.add_argument("--presets", nargs="+", default=["halfcheetah-seed", "halfcheetah-fast"])
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    envs.register(NAMES["cached"], CachedResetHalfCheetah)

    programs = {k: raw_steps(name, args.num_envs, args.steps) for k, name in NAMES.items()}
    raw = {k: [] for k in NAMES}
    for repeat in range(args.repeats + 1):  # interleaved; the first round is a warm-up
        for variant, (run, timestep, _) in programs.items():
            _, seconds = timed(lambda r=run, t=timestep, i=repeat: r(t, jax.random.PRNGKey(i)))
            if repeat:
                raw[variant].append(args.num_envs * args.steps / seconds)

    rows = [
        {
            "what": f"raw env, {args.num_envs} envs",
            "variant": variant,
            "compile_s": programs[variant][2],
            "steps_per_s": float(np.median(raw[variant])),
        }
        for variant in NAMES
    ]
    trained = {}
    for preset in args.presets:
        base = Config.preset(preset)
        for variant, name in NAMES.items():
            timing = time_chunks(base.replace(env=name), 1, args.chunk_updates, args.repeats)
            samples = [timing["steps_per_chunk"] / s for s in timing["chunk_s"]]
            trained[f"{preset}/{variant}"] = samples
            rows.append(
                {
                    "what": f"training, {preset}",
                    "variant": variant,
                    "compile_s": timing["compile_s"],
                    "steps_per_s": float(np.median(samples)),
                }
            )
    for fresh, cached in zip(rows[::2], rows[1::2], strict=True):
        fresh["vs_fresh"] = 1.0
        cached["vs_fresh"] = cached["steps_per_s"] / fresh["steps_per_s"]
    payload = {"args": vars(args), "rows": rows, "raw_samples": raw, "train_samples": trained}
    path = write("reset_cost", payload, args.out)
    print(table(rows, list(rows[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
