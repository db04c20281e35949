"""MJX's two implementations side by side: raw stepping of this library's MJX models with
`impl="jax"` (what the library runs) and `impl="warp"` (MuJoCo Warp through MJX), and
their one-step parity against each other and against MuJoCo C (issue 28).

    python -m benchmarks.mjx_warp [--envs halfcheetah ant_velocity humanoid_velocity]
        [--batch 256 4096] [--steps 100] [--repeats 3] [--parity-steps 10]

Per env and batch size B: the env's MjModel (its Gymnasium MJCF with the library's solver
settings, `env.mj_model`) put on the device with each implementation, B worlds reset with
the library's noise (uniform +-0.1 on qpos and qvel), then `--steps` env steps of
`frame_skip` physics steps each with uniform random controls in one jitted `lax.scan` over
a vmap over worlds; compile timed apart, one warm-up call, the median of `--repeats` timed
calls (each blocked until ready). Warp's contact and constraint buffers are shared by all
worlds of a batch: `naconmax` = B x `--contacts-per-world` and `njmax` per world, as MJX's
own tests size them. Parity: 8 worlds from the same starts under the same controls, the
largest |qpos| and |qvel| difference after 1 and after `--parity-steps` env steps, JAX
against Warp and each against MuJoCo C's `mj_step` (float64) from the same state.

`warp-lang` (mujoco-mjx's `warp` extra, 1.18.0 for mujoco-mjx 3.17) must be importable;
Warp runs on a CUDA GPU or, slowly, on the CPU. Without it the script stops before any
work, saying so. JSON to benchmarks/results/.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import rcpo_jax
from benchmarks.common import table, timed, write

IMPLS = ("jax", "warp")
# Issue 28's three: HalfCheetah (the headline env), Ant and Humanoid (contact-rich).
DEFAULT_ENVS = ("halfcheetah", "ant_velocity", "humanoid_velocity")


def warp_version() -> str | None:
    """warp-lang's version, or None when it is not installed."""
    try:
        import warp
    except ImportError:
        return None
    return warp.__version__


def _put(env, impl: str, batch: int, contacts_per_world: int, njmax: int):
    """(mjx.Model, a Data template) of `env`'s MjModel on `impl`."""
    from mujoco import mjx

    mj_model = env.mj_model
    model = mjx.put_model(mj_model, impl=impl)
    if impl == "warp":
        template = mjx.make_data(
            mj_model, impl="warp", naconmax=batch * contacts_per_world, njmax=njmax
        )
    else:
        template = mjx.make_data(mj_model, impl="jax")
    return model, template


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


def rate(env_name: str, impl: str, batch: int, args) -> dict:
    """Raw env steps/s of `batch` worlds on `impl` (see the module docstring)."""
    env = rcpo_jax.envs.make(env_name)
    model, template = _put(env, impl, batch, args.contacts_per_world, args.njmax)
    roll = _roll_fn(env, model, template)
    qpos, qvel = (jnp.asarray(x) for x in _starts(env, batch, 0))
    ctrls = jnp.asarray(_controls(env, args.steps, batch, 1))
    start = time.perf_counter()
    compiled = roll.lower(qpos, qvel, ctrls).compile()
    compile_s = time.perf_counter() - start
    _, warmup_s = timed(lambda: compiled(qpos, qvel, ctrls))
    times = [timed(lambda: compiled(qpos, qvel, ctrls))[1] for _ in range(args.repeats)]
    seconds = sorted(times)[len(times) // 2]
    return {
        "env": env_name,
        "impl": impl,
        "batch": batch,
        "compile_s": compile_s,
        "warmup_s": warmup_s,
        "steps_per_s": batch * args.steps / seconds,
        "ms_per_env_step": 1e3 * seconds / args.steps,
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
        model, template = _put(env, impl, worlds, args.contacts_per_world, args.njmax)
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
    p.add_argument("--contacts-per-world", type=int, default=32,
                   help="Warp's contact buffer per world (naconmax / B) (%(default)s)")  # fmt: skip
    p.add_argument("--njmax", type=int, default=256,
                   help="Warp's constraint rows per world (%(default)s)")  # fmt: skip
    p.add_argument("--out", default=None, help="folder for the JSON (benchmarks/results/)")
    return p


def main() -> None:
    args = parser().parse_args()
    for name in args.envs:
        if getattr(rcpo_jax.envs.make(name), "simulator", None) != "mjx":
            raise SystemExit(f"--envs: {name} is not an MJX env")
    if min(args.batch) < 1 or args.steps < 1 or args.repeats < 1 or args.parity_steps < 1:
        raise SystemExit("--batch, --steps, --repeats, --parity-steps: must be positive")
    version = warp_version()
    if version is None:
        raise SystemExit(
            "warp-lang is not installed: pip install 'mujoco-mjx[warp]' (warp-lang 1.18.0)"
        )
    rates, checks, path = [], [], None
    for name in args.envs:
        checks.extend(parity(name, args))
        print(table(checks[-6:], list(checks[-1])), flush=True)
        for batch in args.batch:
            pair = [rate(name, impl, batch, args) for impl in IMPLS]
            pair[1]["warp_over_jax"] = pair[1]["steps_per_s"] / pair[0]["steps_per_s"]
            rates.extend(pair)
            print(table(pair, list(pair[1])), flush=True)
        # After every env, so that a run cut short keeps what it finished; each write
        # replaces this run's previous one (whose results are a subset of the new one's).
        if path:
            os.remove(path)
        payload = {"args": vars(args), "warp_lang": version, "rates": rates, "parity": checks}
        path = write("mjx_warp", payload, args.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
