"""The seed's plain-PPO anchor, measured here: SB3's PPO with the RL Zoo's HalfCheetah settings.

    python -m benchmarks.sb3_learning --sb3-python .venv-sb3/bin/python [--seeds 3]
        [--steps 1000000] [--eval-episodes 20]

The issue's goal for `halfcheetah-seed` (3-seed mean >= 5,800) comes from the RL Zoo's
`benchmark.md`: one run, 5,819 +- 664 at 1M steps on HalfCheetah-v3. This trains that same
PPO (SB3, torch on the CPU, one Gymnasium HalfCheetah-v5 env on MuJoCo C, obs and reward
normalisation with VecNormalize, the Zoo's hyperparameters including `ortho_init=False`)
for `--seeds` seeds, one subprocess per seed, all at once (`--threads` torch threads each),
then evaluates each with its deterministic policy for `--eval-episodes` fresh episodes
(normalisation statistics frozen, rewards unnormalised), recording per episode the return,
the mean torque (mean |clipped action|, this library's cost) and the share of steps upside
down (cos of the torso's pitch below 0), as `flip_check` does for this library's policies.
SB3 needs torch, so it runs in its own venv (`--sb3-python`; install line in
benchmarks/NOTES.md). This is a learning benchmark: wall times are of runs sharing the CPU.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time

import numpy as np

from benchmarks.common import table, write

SB3_CHILD = """
import json, sys, time
import gymnasium as gym, numpy as np, torch
import stable_baselines3
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize
seed, steps, threads, episodes = (int(a) for a in sys.argv[1:5])
torch.set_num_threads(threads)
env = VecNormalize(make_vec_env("HalfCheetah-v5", n_envs=1, seed=seed), gamma=0.98)
model = PPO("MlpPolicy", env, n_steps=512, batch_size=64, n_epochs=20, gamma=0.98,
            learning_rate=2.0633e-05, ent_coef=0.000401762, clip_range=0.1, gae_lambda=0.92,
            max_grad_norm=0.8, vf_coef=0.58096, seed=seed, device="cpu",
            policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=torch.nn.ReLU,
                               net_arch=dict(pi=[256, 256], vf=[256, 256])))
start = time.perf_counter()
model.learn(steps)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sb3-python", required=True)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per seed")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    if args.seeds < 1 or args.steps < 512 or args.eval_episodes < 1 or args.threads < 1:
        raise SystemExit("--seeds, --threads and --eval-episodes must be >= 1, --steps >= 512")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    start = time.perf_counter()
    procs = [
        subprocess.Popen(
            [
                args.sb3_python,
                "-c",
                SB3_CHILD,
                str(seed),
                str(args.steps),
                str(args.threads),
                str(args.eval_episodes),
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
        line = [x for x in stdout.splitlines() if x.startswith("RESULT ")][-1]
        runs.append(json.loads(line[len("RESULT ") :]))
    rows = [summarize(run) for run in runs]
    means = [row["return_mean"] for row in rows]
    payload = {
        "args": vars(args),
        "wall_s": time.perf_counter() - start,
        "seed_mean": float(np.mean(means)),
        "seed_std": float(np.std(means)),
        "rows": rows,
        "runs": runs,
        "sb3_versions": {k: runs[0][k] for k in ("torch", "sb3", "gymnasium", "threads")},
    }
    path = write("sb3_learning", payload, args.out)
    print(table(rows, list(rows[0])))
    print(f"seed mean {np.mean(means):,.0f} +- {np.std(means):,.0f}")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
