"""Where a CPU-only user stands: SB3's PPO on Gymnasium's HalfCheetah-v5 against rcpo_jax, same CPU.

    python -m benchmarks.sb3_comparison --sb3-python .venv-sb3/bin/python [--steps 20480]

The seed's experiment is PPO with the RL Zoo's HalfCheetah hyperparameters (512-step
rollouts, minibatch 64, 20 epochs, 256x256 ReLU networks, obs and reward normalisation) for
1M steps. SB3 (torch, MuJoCo C, one env, as the seed ran it) needs torch, so it runs in its
own venv (`--sb3-python`; see benchmarks/NOTES.md for the install line), in a subprocess,
timed over `--steps` steps after its setup. rcpo_jax runs `halfcheetah-seed` (the same
hyperparameters; 64 envs x 8 steps per rollout) over the same steps after compiling, one
member and a `--members` sweep. Both rates are turned into the time the 1M-step experiment
takes; the ratio is the headline. Measured rates, not full 1M runs: say so when quoting.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time

from benchmarks.common import table, time_chunks, write
from rcpo_jax import Config

SB3_CHILD = """
import json, sys, time
import gymnasium as gym, torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize
steps = int(sys.argv[1])
torch.set_num_threads(int(sys.argv[2]))
env = VecNormalize(make_vec_env("HalfCheetah-v5", n_envs=1, seed=0), gamma=0.98)
model = PPO("MlpPolicy", env, n_steps=512, batch_size=64, n_epochs=20, gamma=0.98,
            learning_rate=2.0633e-05, ent_coef=0.000401762, clip_range=0.1, gae_lambda=0.92,
            max_grad_norm=0.8, vf_coef=0.58096, seed=0, device="cpu",
            policy_kwargs=dict(log_std_init=-2, ortho_init=False, activation_fn=torch.nn.ReLU,
                               net_arch=dict(pi=[256, 256], vf=[256, 256])))
model.learn(512)  # warm-up: first rollout and update outside the timing
start = time.perf_counter()
model.learn(steps, reset_num_timesteps=False)
seconds = time.perf_counter() - start
import stable_baselines3
print("RESULT " + json.dumps({"seconds": seconds, "steps": steps, "torch": torch.__version__,
      "sb3": stable_baselines3.__version__, "threads": torch.get_num_threads()}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sb3-python", required=True)
    parser.add_argument("--steps", type=int, default=20480)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    proc = subprocess.run(
        [args.sb3_python, "-c", SB3_CHILD, str(args.steps), str(args.threads)],
        capture_output=True, text=True,
    )  # fmt: skip
    if proc.returncode:
        raise SystemExit(proc.stderr[-3000:])
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    sb3 = json.loads(line[len("RESULT ") :])
    sb3_sps = sb3["steps"] / sb3["seconds"]
    config = Config.preset("halfcheetah-seed")
    updates = max(1, args.steps // config.batch_size)
    rows = [{"what": "SB3 PPO, 1 env, MuJoCo C", "members": 1, "steps_per_s": sb3_sps}]
    for members in (1, args.members):
        start = time.perf_counter()
        timing = time_chunks(config, members, updates, 1)
        seconds = timing["chunk_s"][0]
        rows.append(
            {
                "what": f"rcpo_jax halfcheetah-seed, {members} member(s)",
                "members": members,
                "steps_per_s": timing["steps_per_chunk"] / seconds,
                "compile_s": timing["compile_s"],
                "wall_s": time.perf_counter() - start,
            }
        )
    for row in rows:
        # wall time of the seed's experiment for all of the row's members (1M steps each)
        row["hours_for_1M_each"] = 1e6 * row["members"] / row["steps_per_s"] / 3600
        row["vs_sb3"] = row["steps_per_s"] / sb3_sps
    payload = {"args": vars(args), "sb3": sb3, "config": config.to_dict(), "rows": rows}
    path = write("sb3_comparison", payload, args.out)
    print(table(rows, ["what", "members", "steps_per_s", "hours_for_1M_each", "vs_sb3"]))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
