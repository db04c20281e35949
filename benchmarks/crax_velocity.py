"""CRAX's PPO-Lag or PPO-PID on its velocity-constrained HalfCheetah, beside the velocity table.

    /tmp/venv-crax/bin/python -m benchmarks.crax_velocity [--seeds 3] [--steps 1000000]
        [--algo ppo_lag|ppo_pid] [--eval-episodes 10] [--beside [PYTHON]] [--out DIR]
    python3 -m benchmarks.crax_velocity --site /tmp/site-crax --beside ...   # the GPU suite's

`--site DIR` runs the script again with DIR (CRAX's wheels unpacked there, `pip install
--target`) first on its path instead of the caller's PYTHONPATH: on the GPU machine, which
has one Python, CRAX's mujoco 3.11 and rcpo_jax's mujoco 4 live in two site folders.
`--beside [PYTHON]` then times this library's PPO-Lag on the table's HalfCheetah at the
matched sizes (`throughput --sections ppo_lag_velocity`) in a subprocess of PYTHON (default:
this interpreter with the caller's own PYTHONPATH), on the same device, and writes both rates
and their ratio into the JSON (issue 28: the closest peer on the same card).

Runs in CRAX's own virtual environment (`crax-bench` 0.1.0 from PyPI, with its jax and MJX),
never in rcpo_jax's: it imports no rcpo_jax module, only `benchmarks.common` (jax and the
standard library). CRAX is not, and must not become, a dependency of rcpo_jax.

What CRAX's task is (read from crax/ in site-packages, crax-bench 0.1.0):

* The env is `safe_velocity_halfcheetah` (envs/__init__.py's registry), the class
  `SafeVelocityHalfcheetah` (envs/safe_velocity.py) = `SafeVelocityBase` over CRAX's
  `Halfcheetah` (envs/half_cheetah.py, derived from Brax's). `Halfcheetah`'s own default
  backend is Brax's 'generalized' pipeline, not MJX, and CRAX's training CLI
  (training/train_env.py) only forces `backend='mjx'` for vision runs; this script passes
  `backend='mjx'` so the physics is MuJoCo MJX, as in the velocity table.
* Cost (envs/safe_velocity.py `SafeVelocityBase.step`, envs/velocity_constraints.py
  `binary_velocity_cost`): with the default `cost_mode='binary'` and
  `velocity_cost_weight=1.0`, cost = 1.0 per step when `velocity > threshold`, else 0: a
  per-step indicator, as Safety-Gymnasium's. The threshold is
  `DEFAULT_THRESHOLDS['halfcheetah'] = 3.2096` m/s at level 1 (the default; levels 2 and 3
  multiply it by 0.75 and 0.5), the same number as SafetyHalfCheetahVelocity-v1. The
  velocity is `(x.pos[0, 0] after - before) / dt` (velocity mode 'x': the torso body's
  world x). On MJX that `x` is `data.xpos` after `mjx.step` (crax/mjx/pipeline.py `step`),
  which MuJoCo computes in the forward pass *before* the step's last integration, so it lags
  `qpos` by one of the 5 substeps (the first step of an episode sees 4 substeps' motion).
  Safety-Gymnasium uses `(qpos[0] after - before) / dt` over the same env step
  (safety_half_cheetah_velocity_v0.py, `cost = float(x_velocity > threshold)`). The two
  velocities average to the same value, but the per-step indicators can differ near the
  threshold, so this script counts cost from `qpos[0]` itself (`pipeline_state.q[0]`),
  Safety-Gymnasium's quantity, and reports CRAX's own cost sum beside it.
* Cost limit: the PPO-Lag and PPO-PID trainers take `safety_bound` as an *episodic* bound
  and divide it by `episode_length` (training/agents/ppo_lag/train.py, ppo_pid/train.py); the
  trainer's default is 0.0, CRAX's CLI default 25.0 (training/config.py). Here
  `safety_bound=25`, `episode_length=1000`: 0.025 per step, the table's limit. The
  multiplier sees the batch's mean per-step cost (`metrics['mean_cost'][-1]`, the last SGD
  epoch's minibatches = the whole rollout), as rcpo_jax's `constraint_estimate='rollout'`.
* Episode length: `Halfcheetah(episode_length=2000)` by default and CRAX's CLI uses the
  env's default when `--episode_length` is unset; this script sets 1000 (the trainer's
  `EpisodeWrapper` truncates there; no termination, so every episode is 1000 steps) as
  Safety-Gymnasium's TimeLimit.
* Reward: forward velocity (the same lagged `x.pos`) minus 0.1 * |action|^2, then multiplied
  by `reward_scaler=0.01` (SafeVelocityBase's default), so the trainer sees 1/100 of the
  Gymnasium reward; the unscaled value is in `metrics['reward_unscaled']`. Safety-Gymnasium's
  reward is unscaled, from `qpos[0]`. Returns here are Safety-Gymnasium's formula from
  `qpos[0]` and the applied action (CRAX's unscaled return is reported beside them).
* Model: crax/envs/assets/safe/half_cheetah.xml differs from Gymnasium's half_cheetah.xml
  (the file Safety-Gymnasium v1 loads through HalfCheetah-v4, and rcpo_jax loads too):
  (a) the solver is capped at `iterations=4, ls_iterations=6` (Gymnasium: MuJoCo's defaults,
  100 and 50; rcpo_jax's MJX env uses 4 and 8); (b) the default geom `contype` is 0, not 1,
  so the torso, bshin and fshin geoms never touch the floor (head, bthigh, bfoot, fthigh,
  ffoot do, as in Brax's cheetah); every body geom touches the floor in Gymnasium's. Masses,
  joints, gears (120 90 60 120 60 30), timestep 0.01 and 5 frames (dt 0.05), the 17-d
  observation (qpos[1:], qvel) and the reset noise (0.1) are the same. A cosmetic track
  geom, cameras and sensors are added (no contact, no dynamics).
* Policy: a tanh-squashed Gaussian with a state-dependent scale (softplus + 0.001,
  training/distribution.py `NormalTanhDistribution`); the deterministic action is
  tanh(mean). rcpo_jax's is a Gaussian with a state-independent log-std, clipped to [-1, 1].

Sizes against rcpo_jax's `halfcheetah-velocity-fast` preset (rcpo_jax/presets.py):
  matched: 256 envs; 16-step unroll; 4096 steps per update (CRAX: batch_size 32 sequences x
  8 minibatches x unroll 16, i.e. 512 transitions per minibatch, as the preset's); 10 epochs
  (`num_updates_per_batch`); lr 3e-4; gamma 0.99; GAE 0.95; clip 0.2; entropy 4.01762e-4;
  global grad-norm clip 0.8; observation normalisation; actor, critic and cost critic
  256x256 ReLU (through `network_factory`; CRAX's own default is a 32x4 policy and 256x5
  critics, swish: `--crax-networks`); cost limit 25 per 1000 steps; rollout-mean C;
  the steps: CRAX runs ceil(steps / 4096) updates, as rcpo_jax's `num_updates`.
  PPO-Lag: `lagrangian_coef_rate` = the table's `lagrange_lr` 0.005 (lambda <- relu(lambda +
  rate (C - 0.025)) once per update, as rcpo_jax's; CRAX's CLI default is 10).
  PPO-PID: CRAX's rule is incremental, lambda <- relu(lambda + K_p v + K_i clip(sum v, +-1)
  + K_d ema_beta(v_t - v_{t-1})), v = C - limit; unclamped, that sums to K_p sum v +
  K_d ema(v) + K_i (sum of the clipped sum), so K_p = 0.005, K_i = 0, K_d = 0.05, beta = 0.95
  is the table's PID-Lag (K_i 0.005, K_p 0.05 on a 0.95-EMA of the error), up to where the
  clamps act (CRAX clamps lambda each update, rcpo_jax its integral and the sum). CRAX's CLI
  defaults are K_p 10, K_i 0.01, K_d 0.01.
  not matched (CRAX has no option for them): lr annealing (CRAX: constant Adam lr); separate
  actor / critic / cost-critic learning rates (CRAX: one Adam over all, so the cost critic
  gets 3e-4, not the preset's 1e-3); reward normalisation (CRAX: none, the env's fixed 0.01
  scale and `reward_scaling` 1.0 here); value-loss weight (CRAX: fixed 0.25 MSE for both
  critics, the preset's vf_coef 0.58096); log_std_init -0.5 (CRAX's scale is an output);
  the advantage: CRAX normalises A_r and A_c separately per minibatch and climbs
  A_r - lambda A_c (rcpo_jax normalises A_r - lambda A_c), and recomputes GAE on every
  minibatch of whole 16-step sequences with the current critics (Brax's scheme); the
  physics details above.

Timing: CRAX compiles inside `train()` (there is no AOT step), so `first_callback_s` is the
time from calling `train()` to its first progress callback (env reset and network init,
the compile of the whole training epoch, and the first 4096-step rollout before its SGD);
`run_s` runs from that callback to the last one, and `steps_per_s` is the steps between them
over `run_s`. From CRAX's own epoch wall time two estimates split the first: `setup_s_est`
(everything before the epoch: the env reset's compile, init) and `epoch_compile_s_est` (the
epoch's wall time less its steps at `steps_per_s`). Seeds run one after another (CRAX
trains one seed per call, and recompiles each time). Each trained policy is then evaluated
deterministically (CRAX's `make_inference_fn(..., deterministic=True)`) on CRAX's env for
`--eval-episodes` episodes of 1000 steps, vmapped. JSON to benchmarks/results/ (or --out)
via benchmarks.common.write.
"""

from __future__ import annotations

import argparse
import functools
import glob
import importlib
import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import mean_std, table, versions, write

ENV_NAME = "safe_velocity_halfcheetah"
EPISODE_LENGTH = 1000
# Safety-Gymnasium's SafetyHalfCheetahVelocity-v1 threshold (m/s) and episodic cost limit.
VELOCITY_THRESHOLD = 3.2096
COST_LIMIT = 25.0

# rcpo_jax's halfcheetah-velocity-fast preset, in CRAX's terms (see the docstring).
NUM_ENVS = 256
UNROLL = 16
NUM_MINIBATCHES = 8
HIDDEN = (256, 256)

CRAX_PACKAGES = ("crax-bench", "jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "numpy")


def make_env(episode_length: int = EPISODE_LENGTH):
    """CRAX's velocity HalfCheetah on MJX: level 1 (3.2096 m/s), binary cost, its reward scale."""
    from crax import envs

    env = envs.get_environment(ENV_NAME, backend="mjx", episode_length=episode_length)
    base = env.unwrapped
    threshold = float(base._velocity_threshold)
    if abs(threshold - VELOCITY_THRESHOLD) > 1e-9 or base._cost_mode != "binary":
        raise RuntimeError(f"CRAX's env is not the expected task: {threshold=} {base._cost_mode=}")
    return env


def network_factory(crax_networks: bool):
    """The preset's 256x256 ReLU networks (or CRAX's defaults) with a cost critic."""
    from crax.training.agents.ppo import networks as ppo_networks
    from flax import linen

    if crax_networks:
        return functools.partial(
            ppo_networks.make_ppo_networks, cost_value_hidden_layer_sizes=(256,) * 5
        )
    return functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=HIDDEN,
        value_hidden_layer_sizes=HIDDEN,
        cost_value_hidden_layer_sizes=HIDDEN,
        activation=linen.relu,
    )


def train_kwargs(args) -> dict:
    """CRAX `train()` keyword arguments (JSON-ready; the network factory is added later)."""
    batch_size = NUM_ENVS // NUM_MINIBATCHES  # sequences of UNROLL steps per minibatch
    kw = dict(
        num_timesteps=args.steps,
        episode_length=EPISODE_LENGTH,
        num_envs=NUM_ENVS,
        action_repeat=1,
        unroll_length=UNROLL,
        batch_size=batch_size,
        num_minibatches=NUM_MINIBATCHES,
        num_updates_per_batch=10,
        learning_rate=3e-4,
        entropy_cost=args.entropy_cost,
        discounting=0.99,
        gae_lambda=0.95,
        clipping_epsilon=0.2,
        max_grad_norm=0.8,
        normalize_observations=True,
        normalize_advantage=True,
        reward_scaling=args.reward_scaling,
        safety_bound=COST_LIMIT,
        initial_lambda_lagr=0.0,
        num_evals=0,  # no in-training evaluation: one jitted epoch, timed by callbacks
        log_training_metrics=True,
        training_metrics_steps=NUM_ENVS * UNROLL,  # a progress callback after every rollout
    )
    if args.algo == "ppo_lag":
        kw["lagrangian_coef_rate"] = args.lagrange_lr
    else:
        kw.update(
            pid_kp=args.pid_kp,
            pid_ki=args.pid_ki,
            pid_kd=args.pid_kd,
            pid_deriv_ema_beta=args.pid_deriv_ema_beta,
        )
    return kw


def trainer(algo: str):
    """CRAX's `train` of crax/training/agents/<algo>/train.py."""
    return importlib.import_module(f"crax.training.agents.{algo}.train").train


def train_seed(args, seed: int, kwargs: dict) -> tuple:
    """Train one seed; returns (make_policy, params, timing, training log)."""
    log: list[dict] = []
    final: dict = {}
    every = max(1, args.steps // 10)
    next_print = [every]

    def progress(step: int, metrics: dict) -> None:
        now = time.perf_counter()
        if "training/walltime" in metrics:  # the trainer's own end-of-epoch report
            final.update(step=step, sps=float(np.mean(metrics["training/sps"])),
                         walltime=float(np.mean(metrics["training/walltime"])))  # fmt: skip
            return
        row = {"t": now, "step": int(step)}
        for key in ("training/lambda_lagr", "training/mean_cost", "episodic/cost",
                    "episodic/reward_unscaled", "episodic/sum_reward"):  # fmt: skip
            if key in metrics:
                row[key.split("/", 1)[1]] = float(np.mean(metrics[key]))
        log.append(row)
        if step >= next_print[0] or len(log) == 1:
            if len(log) > 1:
                next_print[0] = (step // every + 1) * every
            sps = (step - log[0]["step"]) / max(now - log[0]["t"], 1e-9) if len(log) > 1 else 0.0
            print(
                f"  seed {seed} step {step:>9,}  {now - start:7.1f} s  {sps:8,.0f} steps/s  "
                f"lambda {row.get('lambda_lagr', float('nan')):.4f}  "
                f"step cost {row.get('mean_cost', float('nan')):.4f}",
                flush=True,
            )

    env = make_env()
    start = time.perf_counter()
    make_policy, params, _, _ = trainer(args.algo)(
        environment=env,
        seed=seed,
        network_factory=network_factory(args.crax_networks),
        progress_fn=progress,
        **kwargs,
    )
    params = jax.block_until_ready(params)
    end = time.perf_counter()
    first, last = log[0], log[-1]
    run_s = last["t"] - first["t"]
    timing = {
        "seed": seed,
        "wall_s": end - start,
        "first_callback_s": first["t"] - start,
        "first_callback_step": first["step"],
        "run_s": run_s,
        "run_steps": last["step"] - first["step"],
        "steps_per_s": (last["step"] - first["step"]) / run_s if run_s > 0 else float("nan"),
        "total_steps": last["step"],
        "crax_reported_sps": final.get("sps"),  # CRAX's own: the whole epoch, compile included
    }
    # Estimates from CRAX's own epoch wall time (compile + every update): the time before the
    # epoch (env reset compile, eager shape probes, init) and the epoch's compile.
    epoch_s = final.get("walltime")
    if epoch_s is not None and timing["steps_per_s"] > 0:
        timing["setup_s_est"] = timing["wall_s"] - epoch_s
        timing["epoch_compile_s_est"] = epoch_s - timing["total_steps"] / timing["steps_per_s"]
    for row in log:
        row["t"] = row["t"] - start
    return make_policy, params, timing, log


def evaluate(make_policy, params, episodes: int, seed: int) -> dict:
    """Deterministic episodes of 1000 steps on CRAX's env, vmapped; Safety-Gymnasium's counts."""
    env = make_env()
    base = env.unwrapped
    dt = float(base.dt)
    ctrl_weight = float(base._ctrl_cost_weight)
    policy = make_policy(params, deterministic=True)

    def episode(key):
        state = env.reset(key)

        def step(state, _):
            action, _ = policy(state.obs, key)  # deterministic: the key is unused
            nxt = env.step(state, action)
            velocity = (nxt.pipeline_state.q[0] - state.pipeline_state.q[0]) / dt
            reward = velocity - ctrl_weight * jnp.sum(jnp.square(action))
            out = (
                reward,
                (velocity > VELOCITY_THRESHOLD).astype(jnp.float32),
                velocity,
                nxt.metrics["reward_unscaled"],
                nxt.info["cost"],
            )
            return nxt, out

        _, (reward, cost, velocity, crax_reward, crax_cost) = jax.lax.scan(
            step, state, None, length=EPISODE_LENGTH
        )
        return {
            "return": reward.sum(),
            "cost": cost.sum(),
            "velocity_mean": velocity.mean(),
            "crax_return": crax_reward.sum(),
            "crax_cost": crax_cost.sum(),
        }

    keys = jax.random.split(jax.random.PRNGKey(10_000 + seed), episodes)
    run = jax.jit(jax.vmap(episode))
    t0 = time.perf_counter()
    compiled = run.lower(keys).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled(keys))
    run_s = time.perf_counter() - t0
    out = {k: np.asarray(v, np.float64) for k, v in out.items()}
    result = {
        "episodes": episodes,
        "return_mean": float(out["return"].mean()),
        "return_std": float(out["return"].std()),
        "cost_mean": float(out["cost"].mean()),
        "cost_std": float(out["cost"].std()),
        "velocity_mean": float(out["velocity_mean"].mean()),
        "crax_return_mean": float(out["crax_return"].mean()),
        "crax_cost_mean": float(out["crax_cost"].mean()),
        "per_episode": {k: v.tolist() for k, v in out.items()},
        "eval_compile_s": compile_s,
        "eval_run_s": run_s,
    }
    return result


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The caller's PYTHONPATH, kept across `--site`'s re-execution for `--beside`'s subprocess.
CALLER_PATH = "RCPO_JAX_CRAX_CALLER_PYTHONPATH"


def run_in_site(site: str) -> None:
    """Execute this script again with `site` (CRAX's packages) first on the path; returns
    only in the re-executed process."""
    if os.environ.get("RCPO_JAX_CRAX_SITE") == site:
        return
    env = dict(os.environ, RCPO_JAX_CRAX_SITE=site, PYTHONPATH=f"{site}:{ROOT}")
    env[CALLER_PATH] = os.environ.get("PYTHONPATH", "")
    sys.stdout.flush()
    os.execve(sys.executable, [sys.executable, "-m", "benchmarks.crax_velocity", *sys.argv[1:]],
              env)  # fmt: skip


def beside(python: str, updates: int, repeats: int) -> dict:
    """This library's PPO-Lag at the matched sizes, in `python` with the caller's path."""
    env = dict(os.environ)
    env.pop("RCPO_JAX_CRAX_SITE", None)
    env["PYTHONPATH"] = os.environ.get(CALLER_PATH, os.environ.get("PYTHONPATH", ""))
    # This process keeps JAX's preallocated GPU memory (75%) while the child runs: the child
    # takes what it needs from the rest (on an H100 it ran anyway, after out-of-memory
    # retries in its log, 2026-12-22).
    env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    with tempfile.TemporaryDirectory() as out:
        command = [python, "-m", "benchmarks.throughput", "--sections", "ppo_lag_velocity",
                   "--updates", str(updates), "--repeats", str(repeats), "--out", out]  # fmt: skip
        print("beside:", " ".join(command), flush=True)
        subprocess.run(command, cwd=ROOT, env=env, check=True)
        (path,) = glob.glob(os.path.join(out, "throughput-*.json"))
        with open(path) as f:
            data = json.load(f)
    return {"device": data["device"], "versions": data["versions"],
            **data["results"]["ppo_lag_velocity"][0]}  # fmt: skip


def parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=("ppo_lag", "ppo_pid"), default="ppo_lag")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1, one after another")
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps per seed")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--lagrange-lr", type=float, default=0.005,
                        help="ppo_lag: lagrangian_coef_rate (the table's lagrange_lr)")  # fmt: skip
    parser.add_argument("--pid-kp", type=float, default=0.005,
                        help="ppo_pid: CRAX's K_p (= the table's K_i; docstring)")  # fmt: skip
    parser.add_argument("--pid-ki", type=float, default=0.0, help="ppo_pid: CRAX's K_i")
    parser.add_argument("--pid-kd", type=float, default=0.05,
                        help="ppo_pid: CRAX's K_d (= the table's K_p)")  # fmt: skip
    parser.add_argument("--pid-deriv-ema-beta", type=float, default=0.95)
    parser.add_argument("--entropy-cost", type=float, default=4.01762e-4)
    parser.add_argument("--reward-scaling", type=float, default=1.0,
                        help="CRAX's reward_scaling, on top of the env's fixed 0.01")  # fmt: skip
    parser.add_argument("--crax-networks", action="store_true",
                        help="CRAX's networks (policy 32x4, critics 256x5, swish)")  # fmt: skip
    parser.add_argument("--site", default=None, help="run in this folder of CRAX's packages")
    parser.add_argument(
        "--beside", nargs="?", const=sys.executable, default=None, metavar="PYTHON",
        help="then time rcpo_jax's PPO-Lag at the same sizes in PYTHON "
        "(default: this interpreter, with the caller's PYTHONPATH)",
    )  # fmt: skip
    parser.add_argument("--beside-updates", type=int, default=20,
                        help="--beside: updates per timed chunk (4,096 steps each)")  # fmt: skip
    parser.add_argument("--out", default=None, help="JSON directory (default benchmarks/results)")
    return parser


def main() -> None:
    p = parser()
    args = p.parse_args()
    if args.steps < NUM_ENVS * UNROLL * 2:
        p.error(f"--steps: at least {NUM_ENVS * UNROLL * 2} (two updates, for the timing)")
    if args.site:
        if not os.path.isdir(os.path.join(args.site, "crax")):
            p.error(f"--site: {args.site} has no crax package (pip install --no-deps --target "
                    f"{args.site} crax-bench==0.1.0 mujoco==3.11.0 mujoco-mjx==3.11.0 ..., "
                    "the GPU suite's crax section)")  # fmt: skip
        run_in_site(os.path.abspath(args.site))
    if importlib.util.find_spec("crax") is None:
        p.error("crax-bench is not installed here: run in CRAX's own environment "
                "(pip install crax-bench==0.1.0) or pass --site DIR")  # fmt: skip

    kwargs = train_kwargs(args)
    crax_version = importlib.metadata.version("crax-bench")
    print(f"CRAX {crax_version} {args.algo} on {ENV_NAME} (MJX), {args.seeds} seed(s) x "
          f"{args.steps:,} steps, device {jax.devices()[0].device_kind}")  # fmt: skip

    members, timings = [], []
    for seed in range(args.seeds):
        make_policy, params, timing, log = train_seed(args, seed, kwargs)
        ev = evaluate(make_policy, params, args.eval_episodes, seed)
        timing["eval_compile_s"] = ev.pop("eval_compile_s")
        timing["eval_run_s"] = ev.pop("eval_run_s")
        timings.append(timing)
        tail = [r.get("mean_cost", np.nan) for r in log[-max(1, len(log) // 10) :]]
        members.append(
            {
                "seed": seed,
                "lambda": log[-1].get("lambda_lagr"),
                "train_step_cost_last10": float(np.mean(tail)),
                "eval": ev,
                "curve": log,
            }
        )
        print(
            f"  seed {seed}: return {ev['return_mean']:,.0f} ± {ev['return_std']:,.0f}  "
            f"episode cost {ev['cost_mean']:.2f} ± {ev['cost_std']:.2f}  "
            f"(CRAX's own: {ev['crax_return_mean']:,.0f}, {ev['crax_cost_mean']:.2f})  "
            f"{timing['steps_per_s']:,.0f} steps/s, "
            f"first callback {timing['first_callback_s']:.1f} s",
            flush=True,
        )

    row = {"row": f"CRAX {'PPO-Lag' if args.algo == 'ppo_lag' else 'PPO-PID'}",
           "seeds": len(members)}  # fmt: skip
    row["return"], row["return_std"] = mean_std([m["eval"]["return_mean"] for m in members])
    row["cost"], row["cost_std"] = mean_std([m["eval"]["cost_mean"] for m in members])
    row["crax_return"], _ = mean_std([m["eval"]["crax_return_mean"] for m in members])
    row["crax_cost"], _ = mean_std([m["eval"]["crax_cost_mean"] for m in members])
    row["lambda"] = float(np.mean([m["lambda"] for m in members]))
    row["steps_per_s"] = float(np.mean([t["steps_per_s"] for t in timings]))
    row["first_callback_s"] = float(np.mean([t["first_callback_s"] for t in timings]))

    payload = {
        "algo": args.algo,
        "env": ENV_NAME,
        "crax_version": crax_version,
        "crax_versions": versions(CRAX_PACKAGES),
        "train_kwargs": kwargs,
        "networks": "crax defaults" if args.crax_networks else f"{list(HIDDEN)} relu (preset)",
        "steps_per_member": timings[0]["total_steps"],
        "seeds": args.seeds,
        "eval_episodes": args.eval_episodes,
        "cost_limit_per_episode": COST_LIMIT,
        "velocity_threshold": VELOCITY_THRESHOLD,
        "counting": "return and cost from qpos[0] (Safety-Gymnasium's x_velocity); "
        "crax_return / crax_cost: CRAX's reward_unscaled and cost (lagged body x)",
        "members": members,
        "summary": row,
        "timing": timings,
    }
    if args.beside:
        ours = beside(args.beside, args.beside_updates, repeats=3)
        crax_to_1e7 = row["first_callback_s"] + 1e7 / row["steps_per_s"]
        payload["beside"] = {
            "rcpo_jax_ppo_lag": ours,
            "same_device": ours["device"]["device_kind"] == jax.devices()[0].device_kind,
            "crax_steps_per_s": row["steps_per_s"],
            "crax_time_to_1e7_s_est": crax_to_1e7,
            "rcpo_jax_over_crax_steps_per_s": ours["steps_per_s"] / row["steps_per_s"],
            "crax_over_rcpo_jax_time_to_1e7": crax_to_1e7 / ours["time_to_1e7_s"],
            "note": "CRAX: first callback (setup, compile, first rollout) + 1e7 / its rate "
            "between callbacks, which include a host callback every update; rcpo_jax: its AOT "
            "compile + 1e7 / its chunked rate (sweep_rate, a chunk of --beside-updates)",
        }
        print(table([payload["beside"] | {"rcpo_jax_ppo_lag": ours["steps_per_s"]}],
                    [k for k in payload["beside"] if k not in ("note",)]))  # fmt: skip
    path = write("crax_velocity", payload, args.out)
    print(table([row], list(row)))
    print(table(timings, list(timings[0])))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
