"""Render a policy's episode to a GIF: the env draws its own frames and knows its frame time.

The episode is simulated in JAX by the same unroll as training and evaluation; the env's
`render_state` picks what each frame needs and `render_frames` draws them (PIL for
CartPole; MuJoCo's offscreen renderer for HalfCheetah, which needs an OpenGL context without
a display: `MUJOCO_GL=egl`, which worked on a CPU machine where osmesa failed).
The output is a GIF.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np

from rcpo_jax import acting
from rcpo_jax.paths import check_new_path, prepare_new_path


def default_headless_gl(environ: Any = os.environ) -> bool:
    """`MUJOCO_GL=egl` where MuJoCo's default (GLFW) cannot open a context: on Linux with no
    display, MUJOCO_GL unset and MuJoCo not imported yet (it reads MUJOCO_GL on import).
    The CLI's `render` calls it first; returns whether it set it."""
    import platform
    import sys

    headless = not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))
    if platform.system() != "Linux" or "MUJOCO_GL" in environ or not headless:
        return False
    if "mujoco" in sys.modules:
        return False
    environ["MUJOCO_GL"] = "egl"
    return True


def rollout_states(policy: Any, env: Any, steps: int, seed: int = 0) -> tuple[Any, dict]:
    """Per-step render states `[steps, ...]` (arrays or a pytree of them) of the policy's
    deterministic episode, and its totals."""
    apply = acting.policy_apply(policy.config, env)

    @jax.jit
    def run(params, key):
        reset_key, act_key = jax.random.split(key)
        timestep = jax.vmap(env.reset)(reset_key[None])
        act = acting.acting_policy(apply, params, deterministic=True)
        _, traj = acting.unroll(env, act, timestep, act_key, steps, record=env.render_state)
        first = jax.tree.map(lambda x: x[:, 0], traj.record)
        return first, traj.reward[:, 0], traj.cost[:, 0], traj.done[:, 0]

    out = run(policy.params, jax.random.PRNGKey(seed))
    states = jax.tree.map(np.asarray, out[0])  # an array, or a wrapped env's State pytree
    rewards, costs, dones = (np.asarray(x) for x in out[1:])
    end = int(np.argmax(dones)) + 1 if dones.any() else steps
    totals = {
        "steps": end,
        "return": float(rewards[:end].sum()),
        "cost_per_step": float(costs[:end].mean()),
    }
    return jax.tree.map(lambda x: x[:end], states), totals


def check_gif_path(name: str, path: str, *, overwrite: bool = False) -> None:
    """ValueError unless `path` ends in .gif (render writes GIF only), then `check_new_path`."""
    if not str(path).lower().endswith(".gif"):
        suffix = os.path.splitext(str(path))[1] or "no suffix"
        raise ValueError(
            f"{name}: render writes a GIF, so the path must end in .gif (got {suffix})"
        )
    check_new_path(name, path, overwrite=overwrite)


def render(
    policy: Any,
    path: str,
    *,
    steps: int = 300,
    every: int = 2,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Write a GIF of one episode (up to `steps` steps, every `every`-th frame) of a Policy.

    `policy` is what `rcpo_jax.load` returns (or `Policy(config, params)`); the GIF plays at
    the env's real-time rate. Returns the episode's totals, `frames` (drawn), `gif_frames`
    (stored: the GIF encoder merges identical consecutive frames, keeping their time) and the
    path. `path` must not
    exist unless `overwrite=True`; missing parent folders are created (`rcpo_jax.paths`); it
    must end in .gif.
    """
    check_gif_path("path", path, overwrite=overwrite)
    for name, value in (("steps", steps), ("every", every), ("width", width), ("height", height)):
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            raise ValueError(f"{name}: must be a positive integer (got {value!r})")
    env = policy.env
    env.check_render(width, height)  # no OpenGL context: say so before the rollout
    states, totals = rollout_states(policy, env, steps, seed)
    frames = env.render_frames(jax.tree.map(lambda x: x[::every], states), width, height)
    prepare_new_path("path", path, overwrite=overwrite)
    frames = [f.quantize(colors=64) for f in frames]  # small files for READMEs
    frames[0].save(
        path,
        save_all=True,
        append_images=frames[1:],
        loop=0,
        duration=int(1000 * env.frame_seconds * every),
        optimize=True,
    )
    # the GIF encoder merges identical consecutive frames (their time kept): say both counts
    from PIL import Image

    with Image.open(path) as gif:
        stored = gif.n_frames
    return {**totals, "frames": len(frames), "gif_frames": stored, "path": path}


__all__ = ["render", "rollout_states"]
