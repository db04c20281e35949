"""The velocity suite on MJX against Gymnasium's v4 classes on MuJoCo C, per solver setting.

    python -m benchmarks.velocity_parity [--envs hopper_velocity ...] \
        [--settings 4,8 1,4 ...] [--steps 30]

For each env at its own (iterations, ls_iterations), or at each `--settings`: the largest
observation and reward gap (MJX float32 at those iterations, MuJoCo C float64 at the XML's
own solver) of one step from the same state, over `--steps` steps of an MJX trajectory
under random actions in [-1.5, 1.5] (auto-resets included), and of an open loop of up to
`--steps` steps from the same reset, after 1, 5, 10 and all steps; with the count of steps
whose cost or termination disagreed, and the seconds the step took to compile.
Before that, for each env, MuJoCo C alone at several iteration counts against its own
solver (`mujoco_c_gaps`): what the iteration count costs, without float32.

    python -m benchmarks.velocity_parity --float64 ant_velocity [--substeps 150]

instead steps the env's XML itself on both simulators in float64 (`jax_enable_x64`), substep
by substep from one state under the same controls, 8 Newton iterations and tolerance 0 on
both, in variants of the model (as the XML has it; friction cone elliptic; Euler; both;
contacts and joint limits off): the first substep whose qpos gap passes 1e-6 and the gap
after 25, 50 and all substeps. Where the float32 gap comes from (docs/velocity-suite.md).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import rewrite, table, write
from rcpo_jax import envs, reference

HORIZONS = (1, 5, 10)
C_SETTINGS = ((1, 4), (2, 4), (4, 8), (8, 8), (16, 16))


def _compare(env, sim, step, ts, action) -> tuple:
    """One step of both simulators: (timestep, obs gap, reward gap, disagreed, terminated)."""
    sent = np.asarray(env.reference_action(jnp.asarray(action)), np.float64)
    obs, reward, terminated, _, info = sim.unwrapped.step(sent)
    cost = float(env.reference_cost(jnp.asarray(action), info))
    ts = step(ts, jnp.asarray(action))
    obs_gap = float(np.abs(np.asarray(ts.final_obs, np.float64) - obs).max())
    disagreed = bool(ts.terminated) != terminated or float(ts.cost) != cost
    return ts, obs_gap, abs(float(ts.reward) - reward), int(disagreed), terminated


def gaps(name: str, iterations: int, ls_iterations: int, steps: int) -> dict:
    env = envs.make(name, solver_iterations=iterations, solver_ls_iterations=ls_iterations)
    sim = reference.make_env_reference(env)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    start = time.perf_counter()
    ts = reset(jax.random.PRNGKey(0))
    jax.block_until_ready(step(ts, jnp.zeros(env.action_size)))
    compile_s = time.perf_counter() - start
    row = {"env": name, "iterations": iterations, "ls_iterations": ls_iterations}
    rng = np.random.default_rng(0)
    one_step = []
    for _ in range(steps):  # one step from the same state
        reference.copy_state(sim, ts.env_state)
        action = rng.uniform(-1.5, 1.5, env.action_size).astype(np.float32)
        ts, *out = _compare(env, sim, step, ts, action)
        one_step.append(out)
    obs_gap, reward_gap, disagree, _ = zip(*one_step, strict=True)
    row["one_step_obs_gap"], row["one_step_reward_gap"] = max(obs_gap), max(reward_gap)
    row["one_step_disagree"] = sum(disagree)
    ts = reset(jax.random.PRNGKey(1))  # open loop from the same reset
    reference.copy_state(sim, ts.env_state)
    open_loop = []
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_size).astype(np.float32)
        ts, *out = _compare(env, sim, step, ts, action)
        open_loop.append(out)
        if out[3] or bool(ts.terminated):
            break
    obs_gap, reward_gap, disagree, _ = zip(*open_loop, strict=True)
    for h in (*HORIZONS, len(obs_gap)):
        row[f"open_loop_obs_gap_{h}"] = max(obs_gap[:h])
        row[f"open_loop_reward_gap_{h}"] = max(reward_gap[:h])
    row.update(open_loop_steps=len(obs_gap), open_loop_disagree=sum(disagree), compile_s=compile_s)
    return row


def mujoco_c_gaps(name: str, iterations: int, ls_iterations: int, steps: int) -> dict:
    """MuJoCo C alone (float64, Newton at these iterations) against the XML's own solver.

    Separates what the iteration count costs from what float32 MJX adds: the same
    Gymnasium env, reset and actions, once as shipped and once with its solver set to what
    the MJX env runs; the largest observation gap after 1, 5, 10 and all steps.
    """
    import mujoco

    env = envs.make(name)

    def trajectory(solver_settings):
        sim = reference.make_env_reference(env).unwrapped
        sim.reset(seed=0)
        if solver_settings:
            sim.model.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
            sim.model.opt.iterations, sim.model.opt.ls_iterations = solver_settings
        rng = np.random.default_rng(0)
        out = []
        for _ in range(steps):
            action = rng.uniform(-1, 1, env.action_size)
            obs, _, terminated, _, _ = sim.step(np.asarray(env.reference_action(action)))
            out.append(obs)
            if terminated:
                break
        return np.array(out)

    shipped, ours = trajectory(None), trajectory((iterations, ls_iterations))
    n = min(len(shipped), len(ours))
    gap = np.abs(shipped[:n] - ours[:n]).max(axis=1)
    row = {"env": name, "iterations": iterations, "ls_iterations": ls_iterations, "steps": n}
    for h in (*HORIZONS, n):
        row[f"c_obs_gap_{h}"] = float(gap[:h].max())
    return row


VARIANTS = {  # name: (integrator, cone, contacts and limits on)
    "as the XML": (None, None, True),
    "elliptic cone": (None, "elliptic", True),
    "Euler": ("euler", None, True),
    "Euler, elliptic cone": ("euler", "elliptic", True),
    "no contacts or limits": (None, None, False),
    "Euler, no contacts or limits": ("euler", None, False),
}


def float64_gaps(name: str, substeps: int) -> list[dict]:
    """Per VARIANTS entry, MJX against MuJoCo C on `name`'s XML in float64 (module doc)."""
    jax.config.update("jax_enable_x64", True)
    from rcpo_jax.envs.locomotion import compile_model, mujoco_modules

    mujoco, mjx = mujoco_modules()
    rows = []
    for variant, (integrator, cone, constrained) in VARIANTS.items():
        m = compile_model(envs.make(name).xml_file)
        if integrator == "euler":
            m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        if cone == "elliptic":
            m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        if not constrained:
            m.jnt_limited[:] = 0
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        m.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
        m.opt.iterations, m.opt.ls_iterations, m.opt.tolerance = 8, 8, 0.0
        d = mujoco.MjData(m)
        rng = np.random.default_rng(0)
        d.qpos[:] = m.qpos0 + rng.uniform(-0.1, 0.1, m.nq)
        d.qvel[:] = rng.normal(0.0, 0.1, m.nv)
        mujoco.mj_forward(m, d)
        mx, dx = mjx.put_model(m), mjx.put_data(m, d)
        step = jax.jit(mjx.step)
        gap, contacts = [], []
        for ctrl in rng.uniform(-1.0, 1.0, (substeps, m.nu)):
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
            dx = step(mx, dx.replace(ctrl=jnp.asarray(ctrl)))
            gap.append(float(np.abs(np.asarray(dx.qpos) - d.qpos).max()))
            contacts.append(int(d.ncon))
        first = next((i for i, g in enumerate(gap) if g > 1e-6), None)
        rows.append({"env": name, "variant": variant, "first_substep_over_1e-6": first,
                     "first_contact_substep": next((i for i, c in enumerate(contacts) if c), None),
                     "gap_25": gap[min(24, substeps - 1)], "gap_50": gap[min(49, substeps - 1)],
                     "gap_all": gap[-1]})  # fmt: skip
        print(table(rows[-1:], list(rows[-1])), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=list(envs.VELOCITY_SUITE))
    parser.add_argument(
        "--settings", nargs="+", default=None, metavar="ITER,LS", help="default: each env's"
    )
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--float64", default=None, metavar="ENV", choices=envs.VELOCITY_SUITE,
                        help="the XML itself in float64 on both, in variants")  # fmt: skip
    parser.add_argument("--substeps", type=int, default=150, help="with --float64")
    parser.add_argument("--out", default=None, help="folder for the JSON (benchmarks/results/)")
    args = parser.parse_args()
    if args.float64:
        rows = float64_gaps(args.float64, args.substeps)
        print(table(rows, list(rows[0])))
        payload = {"substeps": args.substeps, "rows": rows}
        print(f"wrote {write('velocity_parity_float64', payload, args.out)}")
        return
    given = [tuple(int(x) for x in s.split(",")) for s in args.settings or []]

    def settings(name: str) -> list[tuple[int, int]]:
        env = envs.make(name)
        return given or [(env.solver_iterations, env.solver_ls_iterations)]

    c_rows = [
        mujoco_c_gaps(name, it, ls, args.steps)
        for name in args.envs
        for it, ls in sorted({*settings(name), *C_SETTINGS})
    ]
    print(table(c_rows, list(c_rows[0])), flush=True)
    rows, path = [], None
    for name in args.envs:
        for it, ls in settings(name):
            rows.append(gaps(name, it, ls, args.steps))
            print(table(rows[-1:], list(rows[-1])), flush=True)
            payload = {"steps": args.steps, "mujoco_c_rows": c_rows, "rows": rows}
            path = rewrite("velocity_parity", payload, args.out, path)  # after every row
    cols = ["env", "iterations", "ls_iterations", "one_step_obs_gap", "one_step_reward_gap"]
    cols += ["open_loop_obs_gap_10", "open_loop_steps", "compile_s"]
    print(table(rows, cols))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
