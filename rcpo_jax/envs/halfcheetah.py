"""HalfCheetah on MuJoCo MJX, as Gymnasium's HalfCheetah-v5, with a torque or a velocity cost.

The model is Gymnasium's own `half_cheetah.xml` (its package data; the file HalfCheetah-v5
loads), so the physics is the one the seed's and published results ran on. Only the
solver's iteration counts are lowered for speed (see `solver_iterations`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib.util
import io
import os
import warnings
from typing import ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.base import Env


def model_path() -> str:
    """Gymnasium's HalfCheetah MJCF file (found without importing Gymnasium's MuJoCo envs,
    whose rendering module needs packages this library does not)."""
    spec = importlib.util.find_spec("gymnasium")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(
            "env: halfcheetah needs Gymnasium's model file: pip install 'rcpo_jax[mujoco]'"
        )
    root = os.path.dirname(spec.origin)
    return os.path.join(root, "envs", "mujoco", "assets", "half_cheetah.xml")


def _mujoco():
    """(mujoco, mjx), or a one-line error naming the extra to install."""
    try:
        import mujoco
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "env: halfcheetah needs MuJoCo and MJX: pip install 'rcpo_jax[mujoco]' "
            "(in a clone of the repository: scripts/setup.sh mujoco)"
        ) from None
    with contextlib.redirect_stdout(io.StringIO()):
        # MJX prints "Failed to import warp" when the optional Warp backend is absent;
        # this library never uses Warp.
        from mujoco import mjx
    return mujoco, mjx


@contextlib.contextmanager
def mujoco_warnings():
    """MuJoCo C's warnings as Python warnings while the block runs.

    MuJoCo C writes its warnings to stderr and to MUJOCO_LOG.TXT in the working directory;
    here they become Python warnings instead, and the one about Gymnasium's own file
    (its deprecated `settotalmass` attribute, which still compiles the model it means) is
    dropped: it is not the user's to act on.
    """
    mujoco, _ = _mujoco()
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)
        for message in messages:
            if "settotalmass" not in message:
                warnings.warn(f"MuJoCo: {message}", stacklevel=3)


def compile_model():
    """Gymnasium's HalfCheetah as an MjModel (MuJoCo's warnings routed to Python's)."""
    mujoco, _ = _mujoco()
    with mujoco_warnings():
        return mujoco.MjModel.from_xml_path(model_path())


@functools.lru_cache(maxsize=8)
def load_model(solver_iterations: int, solver_ls_iterations: int):
    """(MjModel, mjx.Model) with the given solver iteration counts, put on the device once."""
    _, mjx = _mujoco()
    mj_model = compile_model()
    mj_model.opt.iterations = solver_iterations
    mj_model.opt.ls_iterations = solver_ls_iterations
    with jax.ensure_compile_time_eval():  # concrete arrays even when first called in a trace
        return mj_model, mjx.put_model(mj_model)


@dataclasses.dataclass(frozen=True)
class HalfCheetah(Env):
    """Gymnasium HalfCheetah-v5 dynamics and reward; cost = mean |clipped action| (torque).

    Actions are clipped to [-1, 1] before they are applied, and the control cost and the
    torque cost are computed from the clipped action (what the motors received).
    """

    max_episode_steps: int = 1000
    frame_skip: int = 5
    forward_reward_weight: float = 1.0
    ctrl_cost_weight: float = 0.1
    reset_noise_scale: float = 0.1
    # Gymnasium's XML leaves MuJoCo's defaults (Newton, 100 iterations, 50 line-search
    # iterations); MJX runs every iteration of its fixed loops, so these are the speed knob.
    solver_iterations: int = 4
    solver_ls_iterations: int = 8

    observation_size: ClassVar[int] = 17
    action_size: ClassVar[int] = 6
    discrete: ClassVar[bool] = False
    default_cost_limit: ClassVar[float] = 0.25
    simulator: ClassVar[str] = "mjx"

    def __post_init__(self) -> None:
        load_model(self.solver_iterations, self.solver_ls_iterations)  # fail early, load once

    @property
    def model(self):
        return load_model(self.solver_iterations, self.solver_ls_iterations)[1]

    @property
    def dt(self) -> float:
        mj_model = load_model(self.solver_iterations, self.solver_ls_iterations)[0]
        return float(mj_model.opt.timestep) * self.frame_skip

    @property
    def frame_seconds(self) -> float:
        return self.dt

    def render_state(self, timestep) -> jax.Array:
        return timestep.env_state.qpos

    def render_frames(self, states, width: int, height: int) -> list:
        """Frames from MuJoCo C's offscreen renderer (without a display: MUJOCO_GL=egl)."""
        from PIL import Image

        mujoco, _ = _mujoco()
        model = compile_model()
        data = mujoco.MjData(model)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = 1
        camera.distance = 4.0
        camera.elevation = -15.0
        try:
            renderer = mujoco.Renderer(model, height, width)
        except Exception as err:  # mujoco.FatalError and GL errors from PyOpenGL alike
            raise RuntimeError(
                f"render: MuJoCo could not open an OpenGL context ({err}); set MUJOCO_GL=egl "
                "(GPU) or MUJOCO_GL=osmesa (CPU, Debian's libosmesa6) and try again"
            ) from None
        frames = []
        try:
            for q in states:
                data.qpos[:] = q
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                frames.append(Image.fromarray(renderer.render()))
        finally:
            renderer.close()
        return frames

    def init(self, key: jax.Array):
        _, mjx = _mujoco()

        model = self.model
        pos_key, vel_key = jax.random.split(key)
        noise = self.reset_noise_scale
        qpos = model.qpos0 + jax.random.uniform(pos_key, (model.nq,), jnp.float32, -noise, noise)
        qvel = noise * jax.random.normal(vel_key, (model.nv,), jnp.float32)
        data = mjx.make_data(model).replace(qpos=qpos, qvel=qvel)
        return data, self.observe(data)

    def observe(self, data) -> jax.Array:
        return jnp.concatenate([data.qpos[1:], data.qvel]).astype(jnp.float32)

    def physics_step(self, data, action: jax.Array):
        """Apply `action` (already clipped) for `frame_skip` MuJoCo steps."""
        _, mjx = _mujoco()

        model = self.model
        data = data.replace(ctrl=action)
        data, _ = jax.lax.scan(
            lambda d, _: (mjx.step(model, d), None), data, length=self.frame_skip
        )
        return data

    def transition(self, env_state, action: jax.Array):
        action = jnp.clip(action, -1.0, 1.0)
        x_before = env_state.qpos[0]
        data = self.physics_step(env_state, action)
        x_velocity = (data.qpos[0] - x_before) / self.dt
        reward = self.forward_reward_weight * x_velocity - self.ctrl_cost_weight * jnp.sum(
            jnp.square(action)
        )
        cost = self.cost(action, x_velocity)
        return data, self.observe(data), reward, cost, jnp.bool_(False)

    def reference(self) -> tuple[str, dict]:
        """Gymnasium's HalfCheetah-v5 on MuJoCo C, its default solver, this env's constants."""
        kwargs = dict(
            frame_skip=self.frame_skip,
            forward_reward_weight=self.forward_reward_weight,
            ctrl_cost_weight=self.ctrl_cost_weight,
            reset_noise_scale=self.reset_noise_scale,
            max_episode_steps=self.max_episode_steps,
        )
        return "HalfCheetah-v5", kwargs

    def reference_cost(self, action: jax.Array, info: dict) -> jax.Array:
        """`cost` of the clipped action and Gymnasium's `info["x_velocity"]`."""
        return self.cost(jnp.clip(action, -1.0, 1.0), jnp.asarray(info["x_velocity"], jnp.float32))

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        """Average torque over the motors this step: mean of |clipped action|."""
        return jnp.mean(jnp.abs(action))


# Safety-Gymnasium's SafetyHalfCheetahVelocity threshold (m/s).
VELOCITY_THRESHOLD = 3.2096


@dataclasses.dataclass(frozen=True)
class HalfCheetahVelocity(HalfCheetah):
    """Same physics; cost 1 when the forward velocity exceeds 3.2096 m/s (Safety-Gymnasium).

    Safety-Gymnasium's limit of 25 per 1000-step episode is 0.025 as a per-step average,
    which is how this library states every cost limit.
    """

    velocity_threshold: float = VELOCITY_THRESHOLD
    default_cost_limit: ClassVar[float] = 0.025

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        return (x_velocity > self.velocity_threshold).astype(jnp.float32)


@dataclasses.dataclass(frozen=True)
class HalfCheetahTorqueVelocity(HalfCheetah):
    """Same physics, two constraints at once: the average torque and the velocity indicator.

    Cost vector `[mean |clipped action|, 1 if forward velocity > 3.2096 m/s]`, default
    limits (0.25, 0.025): the seed's torque limit and Safety-Gymnasium's velocity limit.
    """

    velocity_threshold: float = VELOCITY_THRESHOLD
    num_costs: ClassVar[int] = 2
    default_cost_limit: ClassVar[tuple[float, float]] = (0.25, 0.025)

    def cost(self, action: jax.Array, x_velocity: jax.Array) -> jax.Array:
        torque = jnp.mean(jnp.abs(action))
        fast = (x_velocity > self.velocity_threshold).astype(jnp.float32)
        return jnp.stack([torque, fast])
