"""MJX's two implementations side by side: raw stepping of this library's MJX models with
`impl="jax"` (what the library runs) and `impl="warp"` (MuJoCo Warp through MJX), and
their one-step parity against each other and against MuJoCo C (issue 28).

    python -m benchmarks.mjx_warp [--envs halfcheetah ant_velocity humanoid_velocity]
        [--batch 256 4096] [--steps 100] [--repeats 3] [--parity-steps 10]
        [--train-members 1 8] [--train-updates 20]

Per env and batch size B: the env's MjModel (its Gymnasium MJCF with the library's solver
settings, `env.mj_model`) put on the device with each implementation, B worlds reset with
the library's noise (uniform +-0.1 on qpos and qvel), then `--steps` env steps of
`frame_skip` physics steps each with uniform random controls in one jitted `lax.scan` over
a vmap over worlds; compile timed apart, one warm-up call, the median of `--repeats` timed
calls (each blocked until ready). Both implementations step the library's own models
(`rcpo_jax.envs.make(name, impl=...)`); on Warp with the contact buffer, shared by all
worlds of a call, sized for the env's default `warp_max_worlds` (32,768 worlds, what
`envs.make(name, impl="warp")` gives a user who steps the env directly; `env.fresh_data`)
and sized for the B worlds alone (what the library's training and
evaluation do: `acting.make_env(..., worlds=...)`). Training: the env's preset
(`halfcheetah-fast`, `NAME-velocity-fast`) trained by `rcpo_jax.sweep` with
`mjx_impl="jax"` and `"warp"`, `--train-members` seeds for `--train-updates` updates,
compile time apart (Result.compile_seconds). Parity: 8 worlds from the same starts under
the same controls, the largest |qpos| and |qvel| difference after 1 and after
`--parity-steps` env steps, JAX against Warp and each against MuJoCo C's `mj_step`
(float64) from the same state.

`warp-lang` (mujoco-mjx's `warp` extra, 1.18.0 for mujoco-mjx 3.17) must be importable;
Warp runs on a CUDA GPU or, slowly, on the CPU. Without it the script stops before any
work, saying so. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import rcpo_jax
from benchmarks.common import rewrite, table, timed

IMPLS = ("jax", "warp")
# Issue 28's three: HalfCheetah (the headline env), Ant and Humanoid (contact-rich).
DEFAULT_ENVS = ("halfcheetah", "ant_velocity", "humanoid_velocity")


def warp_version() -> str | None:
    """warp-lang's version (its per-module load lines quiet, as the library keeps them), or
    None when it is not installed."""
    from rcpo_jax.envs.locomotion import warp_module

    try:
        return warp_module().__version__
    except ModuleNotFoundError:
        return None


def _put(env_name: str, impl: str, max_worlds: int | None = None):
    """(env, mjx.Model, a fresh Data) as the library steps `env_name` on `impl`: the env's
    own model (its solver settings; on Warp its options, `locomotion.load_model`) and on Warp
    its buffers, sized for `max_worlds` worlds (the env's `warp_max_worlds` default when
    None)."""
    sizes = {} if max_worlds is None or impl == "jax" else {"warp_max_worlds": max_worlds}
    env = rcpo_jax.envs.make(env_name, impl=impl, **sizes)
    return env, env.model, env.fresh_data()


def _starts(env, batch: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel of `batch` starts: qpos0 and zero velocity plus uniform(-0.1, 0.1)."""
    mj_model = env.mj_model
    rng = np.random.default_rng(seed)
    qpos = mj_model.qpos0 + rng.uniform(-0.1, 0.1, (batch, mj_model.nq))
    qvel = rng.uniform(-0.1, 0.1, (batch, mj_model.nv))
    return qpos.astype(np.float32), qvel.astype(np.float32)


def _controls(env, steps: int, batch: int, seed: int) -> np.ndarray:
    """`[steps, batch, nu]` uniform random controls inside the actuators' ranges."""
    low, high = env.mj_model.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    return rng.uniform(low, high, (steps, batch, len(low))).astype(np.float32)


def _roll_fn(env, model, template, trace: bool = False):
    """jit(roll(qpos, qvel, ctrls) -> (qpos, qvel)): the worlds from these starts under these
    controls, `frame_skip` physics steps per control; with `trace`, `[steps, ...]` of every
    env step's, else the last."""
    from mujoco import mjx

    def world_step(data, ctrl):
        data = data.replace(ctrl=ctrl)
        return jax.lax.fori_loop(0, env.frame_skip, lambda _, d: mjx.step(model, d), data)

    def body(data, ctrl):
        data = jax.vmap(world_step)(data, ctrl)
        return data, (data.qpos, data.qvel) if trace else None

    @jax.jit
    def roll(qpos, qvel, ctrls):
        data = jax.vmap(lambda q, v: template.replace(qpos=q, qvel=v))(qpos, qvel)
        data, states = jax.lax.scan(body, data, ctrls)
        return states if trace else (data.qpos, data.qvel)

    return roll


def rate(env_name: str, impl: str, batch: int, args, max_worlds: int | None = None) -> dict:
    """Raw env steps/s of `batch` worlds on `impl` (see the module docstring)."""
    env, model, template = _put(env_name, impl, max_worlds)
    roll = _roll_fn(env, model, template)
    qpos, qvel = (jnp.asarray(x) for x in _starts(env, batch, 0))
    ctrls = jnp.asarray(_controls(env, args.steps, batch, 1))
    start = time.perf_counter()
    compiled = roll.lower(qpos, qvel, ctrls).compile()
    compile_s = time.perf_counter() - start
    _, warmup_s = timed(lambda: compiled(qpos, qvel, ctrls))
    times = [timed(lambda: compiled(qpos, qvel, ctrls))[1] for _ in range(args.repeats)]
    seconds = sorted(times)[len(times) // 2]
    label = impl if max_worlds is None or impl == "jax" else f"{impl}, buffers for {batch}"
    return {
        "env": env_name,
        "impl": label,
        "batch": batch,
        "warp_max_worlds": None if impl == "jax" else (max_worlds or env.warp_max_worlds),
        "compile_s": compile_s,
        "warmup_s": warmup_s,
        "steps_per_s": batch * args.steps / seconds,
        "ms_per_env_step": 1e3 * seconds / args.steps,
    }


def training_rate(env_name: str, impl: str, members: int, args) -> dict:
    """Training env steps/s (all members together) of the env's preset on `impl`: one
    `rcpo_jax.sweep` of `members` seeds for `--train-updates` updates, compile apart."""
    from rcpo_jax.presets import ENV_DEFAULTS

    config = rcpo_jax.Config.preset(ENV_DEFAULTS[env_name], mjx_impl=impl)
    config = config.replace(total_timesteps=args.train_updates * config.batch_size)
    result = rcpo_jax.sweep(config, seed=list(range(members)))
    steps = members * config.num_updates * config.batch_size
    return {
        "env": env_name,
        "impl": impl,
        "members": members,
        "envs_per_member": config.num_envs,
        "updates": config.num_updates,
        "compile_s": result.compile_seconds,
        "run_s": result.run_seconds,
        "steps_per_s": steps / result.run_seconds,
    }


def _mujoco_c(env, qpos: np.ndarray, qvel: np.ndarray, ctrls: np.ndarray) -> tuple:
    """MuJoCo C's (float64) `[steps, worlds, ...]` qpos and qvel after each control."""
    import mujoco

    mj_model = env.mj_model
    data = mujoco.MjData(mj_model)
    out_q = np.zeros((ctrls.shape[0], *qpos.shape))
    out_v = np.zeros((ctrls.shape[0], *qvel.shape))
    for w in range(qpos.shape[0]):
        mujoco.mj_resetData(mj_model, data)
        data.qpos[:], data.qvel[:] = qpos[w], qvel[w]
        for t, ctrl in enumerate(ctrls[:, w]):
            data.ctrl[:] = ctrl
            for _ in range(env.frame_skip):
                mujoco.mj_step(mj_model, data)
            out_q[t, w], out_v[t, w] = data.qpos, data.qvel
    return out_q, out_v


def parity(env_name: str, args, worlds: int = 8) -> list[dict]:
    """Largest |qpos| / |qvel| differences between JAX, Warp and MuJoCo C after 1 and after
    `--parity-steps` env steps from the same starts under the same controls (one program
    per implementation, every step's state kept)."""
    env = rcpo_jax.envs.make(env_name)
    qpos, qvel = _starts(env, worlds, 10)
    ctrls = _controls(env, args.parity_steps, worlds, 11)
    states = {}
    for impl in IMPLS:
        _, model, template = _put(env_name, impl)
        out = _roll_fn(env, model, template, trace=True)(qpos, qvel, ctrls)
        states[impl] = tuple(np.asarray(x, np.float64) for x in out)
    states["mujoco_c"] = _mujoco_c(env, qpos, qvel, ctrls)
    rows = []
    for t in sorted({0, args.parity_steps - 1}):
        for a, b in (("jax", "warp"), ("jax", "mujoco_c"), ("warp", "mujoco_c")):
            (qa, va), (qb, vb) = states[a], states[b]
            rows.append(
                {
                    "env": env_name,
                    "env_steps": t + 1,
                    "pair": f"{a} vs {b}",
                    "max_abs_qpos": float(np.abs(qa[t] - qb[t]).max()),
                    "max_abs_qvel": float(np.abs(va[t] - vb[t]).max()),
                    "finite": bool(np.isfinite(qa[t]).all() and np.isfinite(qb[t]).all()),
                }
            )
    return rows


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="MJX's JAX and Warp implementations side by side: raw stepping rates "
        "and their parity with MuJoCo C (issue 28)"
    )
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS),
                   choices=rcpo_jax.envs.names(), metavar="ENV",
                   help="MJX envs of this library (%(default)s)")  # fmt: skip
    p.add_argument("--batch", nargs="+", type=int, default=[256, 4096],
                   help="worlds per batch (%(default)s)")  # fmt: skip
    p.add_argument("--steps", type=int, default=100, help="env steps per timed call (%(default)s)")
    p.add_argument("--repeats", type=int, default=3, help="timed calls, median kept (%(default)s)")
    p.add_argument("--parity-steps", type=int, default=10,
                   help="env steps of the longer parity check (%(default)s)")  # fmt: skip
    p.add_argument("--train-members", nargs="*", type=int, default=[1, 8],
                   help="sweep sizes whose training rate is measured on each impl "
                        "(%(default)s; none: raw stepping only)")  # fmt: skip
    p.add_argument("--train-updates", type=int, default=20,
                   help="updates per training measurement (%(default)s)")  # fmt: skip
    p.add_argument("--out", default=None, help="folder for the JSON (benchmarks/results/)")
    return p


def main() -> None:
    args = parser().parse_args()
    for name in args.envs:
        if getattr(rcpo_jax.envs.make(name), "simulator", None) != "mjx":
            raise SystemExit(f"--envs: {name} is not an MJX env")
    numbers = [*args.batch, *args.train_members, args.steps, args.repeats, args.parity_steps]
    if min(numbers) < 1 or args.train_updates < 1:
        raise SystemExit(
            "--batch, --steps, --repeats, --parity-steps, --train-members, --train-updates: "
            "must be positive"
        )
    version = warp_version()
    if version is None:
        raise SystemExit(
            "warp-lang is not installed: pip install 'mujoco-mjx[warp]' (warp-lang 1.18.0)"
        )
    rates, checks, training, path = [], [], [], None

    def save() -> str:  # after every measurement (common.rewrite)
        payload = {
            "args": vars(args),
            "warp_lang": version,
            "rates": rates,
            "parity": checks,
            "training": training,
        }
        return rewrite("mjx_warp", payload, args.out, path)

    for name in args.envs:
        checks.extend(parity(name, args))
        print(table(checks[-6:], list(checks[-1])), flush=True)
        # Training first: raw stepping at these sizes is measured (mjx_warp-nvidia_h200-
        # 20261222T002158 / T002526), training on Warp on a GPU is not, and a GPU call may be
        # cut at its budget.
        for members in args.train_members:
            pair = [training_rate(name, impl, members, args) for impl in IMPLS]
            pair[1]["warp_over_jax"] = pair[1]["steps_per_s"] / pair[0]["steps_per_s"]
            training.extend(pair)
            print(table(pair, list(pair[1])), flush=True)
            path = save()
        for batch in args.batch:
            # The library's Warp buffers (sized for warp_max_worlds) and buffers sized for
            # the batch alone: what the library's default costs against the least it could.
            runs = [rate(name, "jax", batch, args), rate(name, "warp", batch, args)]
            runs.append(rate(name, "warp", batch, args, max_worlds=batch))
            for run in runs[1:]:
                run["warp_over_jax"] = run["steps_per_s"] / runs[0]["steps_per_s"]
            rates.extend(runs)
            print(table(runs, list(runs[1])), flush=True)
            path = save()
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
