"""The seed's own setup: SB3's PPO with the RL Zoo's HalfCheetah settings, timed and trained.

    python -m benchmarks.sb3 speed --sb3-python .venv-sb3/bin/python [--steps 20480]
    python -m benchmarks.sb3 learning --sb3-python .venv-sb3/bin/python [--seeds 3]
        [--steps 1000000] [--eval-episodes 20]

SB3 (torch on the CPU, one Gymnasium HalfCheetah-v5 env on MuJoCo C, VecNormalize, the Zoo's
hyperparameters `ZOO` including `ortho_init=False`) needs torch, so it runs in its own venv
(`--sb3-python`; install line in benchmarks/NOTES.md), one subprocess per seed.
  speed:    SB3's steps/s over `--steps` steps after a first rollout and update, beside
            rcpo_jax's `halfcheetah-seed` (the same hyperparameters, 64 envs x 8 steps) as one
            member and a `--members` sweep, after compiling; both turned into the seed's
            1M-step experiment's hours. Rates, not 1M-step runs: say so when quoting.
  learning: `--seeds` seeds at once (`--threads` torch threads each), `--steps` steps each,
            then `--eval-episodes` deterministic episodes per seed from fresh resets
            (normalisation frozen, rewards unnormalised): per episode the return, the mean
            torque (mean |clipped action|, this library's cost) and the share of steps upside
            down (cos of the torso's pitch below 0). The Zoo's `benchmark.md` gives one run,
            5,819 +- 664 at 1M steps (HalfCheetah-v3): the issue's goal for halfcheetah-seed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time

import numpy as np

from benchmarks.common import result_line, sweep_rate, table, write

# The RL Zoo's PPO for HalfCheetah (hyperparams/ppo.yml), as SB3's PPO keyword arguments.
ZOO = dict(
    n_steps=512, batch_size=64, n_epochs=20, gamma=0.98, learning_rate=2.0633e-05,
    ent_coef=0.000401762, clip_range=0.1, gae_lambda=0.92, max_grad_norm=0.8, vf_coef=0.58096,
    policy_kwargs=dict(
        log_std_init=-2, ortho_init=False, net_arch=dict(pi=[256, 256], vf=[256, 256])
    ),
)  # fmt: skip

CHILD = """
import json, sys, time
import gymnasium as gym, numpy as np, torch
import stable_baselines3
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize
mode, zoo = sys.argv[1], json.loads(sys.argv[2])
seed, steps, threads, episodes = (int(a) for a in sys.argv[3:7])
torch.set_num_threads(threads)
zoo["policy_kwargs"]["activation_fn"] = torch.nn.ReLU
env = VecNormalize(make_vec_env("HalfCheetah-v5", n_envs=1, seed=seed), gamma=zoo["gamma"])
model = PPO("MlpPolicy", env, seed=seed, device="cpu", **zoo)
if mode == "speed":
    model.learn(zoo["n_steps"])  # warm-up: the first rollout and update, outside the timing
start = time.perf_counter()
model.learn(steps, reset_num_timesteps=mode != "speed")
train_s = time.perf_counter() - start
env.training, env.norm_reward = False, False
raw = gym.make("HalfCheetah-v5")
out = []
for episode in range(episodes):
    obs, _ = raw.reset(seed=10_000 + 100 * seed + episode)
    ret, torque, flipped, n, done = 0.0, 0.0, 0, 0, False
    while not done:
        action, _ = model.predict(env.normalize_obs(obs[None]), deterministic=True)
        action = np.clip(action[0], -1.0, 1.0)
        obs, reward, terminated, truncated, _ = raw.step(action)
        ret += reward
        torque += float(np.mean(np.abs(action)))
        flipped += int(np.cos(raw.unwrapped.data.qpos[2]) < 0)
        n += 1
        done = terminated or truncated
    out.append({"return": ret, "torque": torque / n, "upside_down": flipped / n, "length": n})
print("RESULT " + json.dumps({"seed": seed, "steps": steps, "train_s": train_s,
      "episodes": out, "torch": torch.__version__, "sb3": stable_baselines3.__version__,
      "gymnasium": gym.__version__, "threads": torch.get_num_threads()}))
"""


def run_seeds(args, mode: str, seeds, episodes: int) -> list[dict]:
    """One SB3 child per seed, all at once; each child's RESULT."""
    procs = [
        subprocess.Popen(
            [
                args.sb3_python,
                "-c",
                CHILD,
                mode,
                json.dumps(ZOO),
                str(seed),
                str(args.steps),
                str(args.threads),
                str(episodes),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for seed in seeds
    ]
    runs = []
    for proc in procs:
        stdout, stderr = proc.communicate()
        if proc.returncode:
            raise SystemExit(stderr[-3000:])
        runs.append(result_line(stdout))
    return runs


def summarize(run: dict) -> dict:
    """One seed's row: deterministic evaluation return, torque and flips."""
    episodes = run["episodes"]
    returns = np.array([e["return"] for e in episodes])
    flipped = np.array([e["upside_down"] > 0.5 for e in episodes])
    return {
        "seed": run["seed"],
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "return_min": float(returns.min()),
        "torque": float(np.mean([e["torque"] for e in episodes])),
        "flipped_episodes": f"{int(flipped.sum())}/{len(episodes)}",
        "return_upright": float(returns[~flipped].mean()) if (~flipped).any() else None,
        "train_hours": run["train_s"] / 3600,
    }


def speed(args) -> tuple[dict, list[dict]]:
    (sb3,) = run_seeds(args, "speed", [0], 0)
    sb3_sps = sb3["steps"] / sb3["train_s"]
    import rcpo_jax

    config = rcpo_jax.Config.preset("halfcheetah-seed")
    updates = max(1, args.steps // config.batch_size)
    rows = [{"what": "SB3 PPO, 1 env, MuJoCo C", "members": 1, "steps_per_s": sb3_sps}]
    for members in (1, args.members):
        timing = sweep_rate(config, members, updates, 1)
        rows.append(
            {
                "what": f"rcpo_jax halfcheetah-seed, {members} member(s)",
                "members": members,
                "steps_per_s": timing["steps_per_s"],
                "compile_s": timing["compile_s"],
            }
        )
    for row in rows:
        # wall time of the seed's experiment for all of the row's members (1M steps each)
        row["hours_for_1M_each"] = 1e6 * row["members"] / row["steps_per_s"] / 3600
        row["vs_sb3"] = row["steps_per_s"] / sb3_sps
    return {"sb3": sb3, "config": config.resolved().to_dict()}, rows


def learning(args) -> tuple[dict, list[dict]]:
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    runs = run_seeds(args, "learning", seeds, args.eval_episodes)
    rows = [summarize(run) for run in runs]
    means = [row["return_mean"] for row in rows]
    print(f"seed mean {np.mean(means):,.0f} +- {np.std(means):,.0f}")
    return {
        "seed_mean": float(np.mean(means)),
        "seed_std": float(np.std(means)),
        "runs": runs,
        "sb3_versions": {k: runs[0][k] for k in ("torch", "sb3", "gymnasium", "threads")},
    }, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=["speed", "learning"])
    parser.add_argument("--sb3-python", required=True)
    parser.add_argument("--seeds", type=int, default=3, help="learning: seeds at once")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="20480 (speed), 1M (learning)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (2; 1 per seed)")
    parser.add_argument("--members", type=int, default=8, help="speed: rcpo_jax's sweep size")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    args.steps = args.steps or (20480 if args.mode == "speed" else 1_000_000)
    args.threads = args.threads or (2 if args.mode == "speed" else 1)
    if args.seeds < 1 or args.steps < 512 or args.eval_episodes < 1 or args.threads < 1:
        raise SystemExit("--seeds, --threads and --eval-episodes must be >= 1, --steps >= 512")
    start = time.perf_counter()
    payload, rows = (speed if args.mode == "speed" else learning)(args)
    data = {"args": vars(args), "zoo": ZOO, "wall_s": time.perf_counter() - start, **payload}
    path = write(f"sb3_{args.mode}", {**data, "rows": rows}, args.out)
    print(table(rows, list(rows[-1])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
