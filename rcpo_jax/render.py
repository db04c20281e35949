"""Render a policy's episode to a GIF: MuJoCo's renderer for HalfCheetah, PIL for CartPole.

HalfCheetah needs an OpenGL context: `MUJOCO_GL=egl` on a GPU machine, `MUJOCO_GL=osmesa`
(Debian's libosmesa6) on a CPU one. The episode is simulated in JAX; only the recorded
joint positions go to MuJoCo C to be drawn.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np


def rollout_states(policy: Any, env: Any, steps: int, seed: int = 0) -> tuple[np.ndarray, dict]:
    """Per-step env states (CartPole state or MJX qpos) `[steps, ...]` and episode totals."""

    @jax.jit
    def run(key):
        ts = env.reset(key)

        def body(ts, _):
            action = policy(ts.obs[None])[0]
            ts = env.step(ts, action)
            state = ts.env_state if env.discrete else ts.env_state.qpos
            return ts, (state, ts.reward, ts.cost, ts.done)

        return jax.lax.scan(body, ts, length=steps)[1]

    states, rewards, costs, dones = (np.asarray(x) for x in run(jax.random.PRNGKey(seed)))
    end = int(np.argmax(dones)) + 1 if dones.any() else steps
    totals = {
        "steps": end,
        "return": float(rewards[:end].sum()),
        "cost_per_step": float(costs[:end].mean()),
    }
    return states[:end], totals


def _cartpole_frames(states: np.ndarray, width: int, height: int) -> list:
    from PIL import Image, ImageDraw

    frames = []
    scale = width / 4.8 * 0.9
    for x, _, theta, _ in states:
        img = Image.new("RGB", (width, height), "white")
        draw = ImageDraw.Draw(img)
        cx, cy = width / 2 + x * scale, height * 0.7
        limit = width / 2 - 2.0 * scale  # the seed's limit x = -2: safe zone to its left
        draw.rectangle([0, 0, limit, height], fill=(225, 245, 225))
        draw.line([0, cy, width, cy], fill="black")
        draw.rectangle([cx - 25, cy - 12, cx + 25, cy + 12], fill=(60, 60, 60))
        tip = (cx + 2 * 0.5 * scale * np.sin(theta), cy - 2 * 0.5 * scale * np.cos(theta))
        draw.line([cx, cy, *tip], fill=(200, 130, 60), width=6)
        frames.append(img)
    return frames


def _mujoco_frames(qpos: np.ndarray, width: int, height: int) -> list:
    import mujoco
    from PIL import Image

    from rcpo_jax.envs.halfcheetah import model_path

    model = mujoco.MjModel.from_xml_path(model_path())
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance = 4.0
    camera.elevation = -15.0
    renderer = mujoco.Renderer(model, height, width)
    frames = []
    try:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frames.append(Image.fromarray(renderer.render()))
    finally:
        renderer.close()
    return frames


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
    the env's real-time rate. Returns the episode's totals and the path.
    """
    if os.path.exists(path) and not overwrite:
        raise FileExistsError(f"path: {path} exists; pass overwrite=True or choose a new path")
    env = policy.env
    states, totals = rollout_states(policy, env, steps, seed)
    states = states[::every]
    if env.discrete:
        frames = _cartpole_frames(states, width, height)
        frame_seconds = 0.02 * every
    else:
        frames = _mujoco_frames(states, width, height)
        frame_seconds = env.dt * every
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    frames = [f.quantize(colors=64) for f in frames]  # small files for READMEs
    frames[0].save(
        path,
        save_all=True,
        append_images=frames[1:],
        loop=0,
        duration=int(1000 * frame_seconds),
        optimize=True,
    )
    return {**totals, "frames": len(frames), "path": path}


__all__ = ["render", "rollout_states"]
