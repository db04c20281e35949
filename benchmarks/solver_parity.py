"""HalfCheetah: MJX solver iteration counts against Gymnasium's HalfCheetah-v5 (MuJoCo C).

    python -m benchmarks.solver_parity

From the same initial state and 100 random actions, the largest observation and reward gap
to Gymnasium after 1, 5, 10, 20 and 100 steps, for several (iterations, ls_iterations). The
gap of the open loop grows by contact chaos (float32 MJX against float64 MuJoCo); equal rows
mean equal trajectories.
"""

from __future__ import annotations

import argparse

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import table, write
from rcpo_jax import envs

SETTINGS = [(100, 50), (4, 8), (4, 4), (2, 4), (1, 1)]
HORIZONS = (1, 5, 10, 20, 100)


def gaps(iterations: int, ls_iterations: int) -> dict:
    env = envs.make("halfcheetah", solver_iterations=iterations, solver_ls_iterations=ls_iterations)
    step = jax.jit(env.step)
    ts = jax.jit(env.reset)(jax.random.PRNGKey(0))
    gym_env = gymnasium.make("HalfCheetah-v5").unwrapped
    gym_env.reset(seed=0)
    gym_env.set_state(
        np.asarray(ts.env_state.qpos, np.float64), np.asarray(ts.env_state.qvel, np.float64)
    )
    rng = np.random.default_rng(0)
    obs_gap, reward_gap = [], []
    for _ in range(max(HORIZONS)):
        action = rng.uniform(-1, 1, 6).astype(np.float32)
        ts = step(ts, jnp.asarray(action))
        obs, reward, *_ = gym_env.step(action.astype(np.float64))
        obs_gap.append(float(np.abs(np.asarray(ts.final_obs) - obs).max()))
        reward_gap.append(abs(float(ts.reward) - reward))
    row = {"iterations": iterations, "ls_iterations": ls_iterations}
    for h in HORIZONS:
        row[f"obs_gap_{h}"] = max(obs_gap[:h])
        row[f"reward_gap_{h}"] = max(reward_gap[:h])
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder for the JSON (benchmarks/results/)")
    args = parser.parse_args()
    rows = [gaps(*s) for s in SETTINGS]
    path = write("solver_parity", {"horizons": HORIZONS, "rows": rows}, args.out)
    cols = ["iterations", "ls_iterations"] + [f"obs_gap_{h}" for h in HORIZONS]
    print(table(rows, cols))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
