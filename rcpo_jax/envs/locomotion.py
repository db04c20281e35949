"""One MJX base for Gymnasium's MuJoCo locomotion envs, and the velocity-constrained task on it.

`Locomotion` loads a model from Gymnasium's own asset XML (the file its envs load, so the
physics is the one published results ran on), steps it `frame_skip` times, resets with
noise and maps actions in [-1, 1] onto each actuator's control range. Only the solver's
iteration counts differ from the XML (MJX runs every iteration of its fixed loops, so they
are the speed knob; each env states the counts it uses and the parity they measured).

`VelocityTask` adds what Safety-Gymnasium's velocity tasks share: Gymnasium v4's reward
(forward velocity, healthy reward, control cost), termination when unhealthy, and the cost
`1` on a step whose velocity exceeds the task's threshold. Each env module then holds only
what is its own: the XML, its observation, its health check and the position its velocity
is measured from.

Quantities MuJoCo derives from the state (body positions, centre of mass, cinert, ...) are
read as MuJoCo leaves them after the last substep (computed from the state that substep
started from, as Gymnasium reads them), not recomputed from the final positions.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib.util
import io
import os
import warnings
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from rcpo_jax.envs.base import Env


def asset_path(xml_file: str) -> str:
    """Gymnasium's MJCF file `xml_file` (found without importing Gymnasium's MuJoCo envs,
    whose rendering module needs packages this library does not)."""
    spec = importlib.util.find_spec("gymnasium")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(
            f"env: the MuJoCo envs need Gymnasium's model file {xml_file}: "
            "pip install 'rcpo_jax[mujoco]'"
        )
    root = os.path.dirname(spec.origin)
    return os.path.join(root, "envs", "mujoco", "assets", xml_file)


def mujoco_modules():
    """(mujoco, mjx), or a one-line error naming the extra to install."""
    try:
        import mujoco
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "env: the MuJoCo envs need MuJoCo and MJX: pip install 'rcpo_jax[mujoco]' "
            "(in a clone of the repository: scripts/setup.sh mujoco)"
        ) from None
    with contextlib.redirect_stdout(io.StringIO()):
        # MJX prints "Failed to import warp" when the optional Warp backend is absent: only
        # mjx_impl='warp' needs it, and says so itself (warp_module).
        from mujoco import mjx
    return mujoco, mjx


IMPLS = ("jax", "warp")


def warp_module():
    """warp-lang, or a one-line error naming what to install (mjx_impl='warp')."""
    try:
        import warp
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "mjx_impl: 'warp' needs warp-lang: pip install 'rcpo_jax[warp]' (warp-lang "
            "1.18.0, mujoco-mjx's own pin; in a clone: scripts/setup.sh warp), or use "
            "mjx_impl='jax'"
        ) from None
    # Warp prints a line per kernel module it loads (dozens before the first step) unless
    # quiet; its warnings (a missing CUDA driver, buffer overflows) still show.
    warp.config.quiet = True
    return warp


@contextlib.contextmanager
def mujoco_warnings():
    """MuJoCo C's warnings as Python warnings while the block runs.

    MuJoCo C writes its warnings to stderr and to MUJOCO_LOG.TXT in the working directory;
    here they become Python warnings instead, and the one about Gymnasium's own files
    (their deprecated `settotalmass` attribute, which still compiles the model it means) is
    dropped: it is not the user's to act on.
    """
    mujoco, _ = mujoco_modules()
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


def compile_model(xml_file: str):
    """Gymnasium's `xml_file` as an MjModel (MuJoCo's warnings routed to Python's)."""
    mujoco, _ = mujoco_modules()
    with mujoco_warnings():
        return mujoco.MjModel.from_xml_path(asset_path(xml_file))


@functools.lru_cache(maxsize=32)
def load_model(
    xml_file: str,
    solver_iterations: int,
    solver_ls_iterations: int,
    impl: str = "jax",
    rne_postconstraint: bool = False,
):
    """(MjModel, mjx.Model) with the given solver iteration counts, put on the device once
    for MJX's implementation `impl`.

    MJX has no PGS solver: a model whose XML asks for it (Gymnasium's humanoid.xml) runs
    Newton's method instead, and says so in its env's docstring. With `rne_postconstraint`
    MuJoCo Warp's step computes the constraint forces on the bodies (cfrc_ext, cfrc_int)
    itself, as MuJoCo C's does where a model needs them (on JAX the env calls
    `mjx.rne_postconstraint` after the step; MJX offers that function on JAX only).
    """
    mujoco, mjx = mujoco_modules()
    if impl == "warp":
        warp_module()
    mj_model = compile_model(xml_file)
    if mj_model.opt.solver == mujoco.mjtSolver.mjSOL_PGS:
        mj_model.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    mj_model.opt.iterations = solver_iterations
    mj_model.opt.ls_iterations = solver_ls_iterations
    with jax.ensure_compile_time_eval():  # concrete arrays even when first called in a trace
        model = mjx.put_model(mj_model, impl=impl)
    if impl == "warp":
        model = _warp_options(model, rne_postconstraint)
    return mj_model, model


def _warp_options(model, rne_postconstraint: bool):
    """MuJoCo Warp's own options for these envs: the constraint forces on the bodies where
    the env reads them, and no message when the solver stops at its iteration counts (the
    envs' speed knob, chosen and measured: MJX on JAX stops there silently too). Warnings
    that a buffer overflowed (contacts, constraint rows) stay on."""
    from mujoco.mjx.third_party.mujoco_warp import OverflowType

    options = model.opt._impl
    quiet = options.warn_overflow & ~int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)
    options = options.replace(
        warn_overflow=int(quiet),
        run_rne_postconstraint=options.run_rne_postconstraint or rne_postconstraint,
    )
    return model.replace(opt=model.opt.replace(_impl=options))


@functools.lru_cache(maxsize=32)
def warp_data(env: Locomotion):
    """A fresh mjx.Data of `env`'s model on MuJoCo Warp, its contact buffer sized for
    `env.warp_max_worlds` worlds.

    MuJoCo Warp keeps the contacts of every world of a call in one buffer of `naconmax`
    rows. Sized here as `warp_max_worlds` times the contacts one world can have (the count
    MJX's JAX implementation allocates per world, from the model's collision pairs), and
    `njmax` as the constraint rows one world can have (the JAX implementation's too), so
    no world's contacts or constraints are dropped while at most that many step at once.
    """
    _, mjx = mujoco_modules()
    per_world = mjx.make_data(env.mj_model, impl="jax")
    contacts = max(1, per_world._impl.contact.dist.shape[0])
    rows = max(1, per_world._impl.efc_J.shape[0])
    naconmax = contacts * env.warp_max_worlds
    with jax.ensure_compile_time_eval():
        return mjx.make_data(env.mj_model, impl="warp", naconmax=naconmax, njmax=rows)


def velocity_cost(velocity: jax.Array, threshold: float, planar: bool) -> jax.Array:
    """Safety-Gymnasium's velocity cost: 1 where the speed exceeds `threshold`, else 0.

    `velocity` is `[..., 1]` (x) or `[..., 2]` (x, y); the speed is the signed x-velocity, or
    with `planar` the planar speed sqrt(vx^2 + vy^2).
    """
    speed = jnp.linalg.norm(velocity[..., :2], axis=-1) if planar else velocity[..., 0]
    return (speed > threshold).astype(jnp.float32)


@dataclasses.dataclass(frozen=True)
class Locomotion(Env):
    """A Gymnasium MuJoCo model on MJX: frame skip, reset noise, actions onto control ranges.

    Subclasses name `xml_file`, how the reset draws velocities (`velocity_noise`) and
    implement `observe(data)`; `reset_forward` runs MuJoCo's forward pass at reset where the
    observation or the velocity reads derived quantities (Gymnasium's `set_state` does).
    """

    max_episode_steps: int = 1000
    frame_skip: int = 5
    reset_noise_scale: float = 0.1
    solver_iterations: int = 4
    solver_ls_iterations: int = 8
    # MJX's implementation ("jax" or "warp", Config.mjx_impl) and, on Warp, the most worlds
    # (members x envs of a sweep, or evaluation episodes) stepped at once (warp_data).
    impl: str = "jax"
    warp_max_worlds: int = 32_768

    xml_file: ClassVar[str] = ""
    simulator: ClassVar[str] = "mjx"
    # Gymnasium's reset: qpos + uniform(-s, s) always; qvel + uniform(-s, s) ("uniform") or
    # s * standard normal ("normal"), per class.
    velocity_noise: ClassVar[str] = "uniform"
    reset_forward: ClassVar[bool] = False
    # The observation reads the constraint forces on the bodies (cfrc_ext), which MuJoCo's
    # step leaves unset unless asked (load_model).
    rne_postconstraint: ClassVar[bool] = False
    # MuJoCo C's tracking camera for rendered episodes.
    camera_body: ClassVar[int] = 1
    camera_distance: ClassVar[float] = 4.0
    camera_elevation: ClassVar[float] = -15.0

    def __post_init__(self) -> None:
        names = ("frame_skip", "solver_iterations", "solver_ls_iterations", "warp_max_worlds")
        for name in names:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: must be a positive integer (got {value!r})")
        if self.impl not in IMPLS:
            raise ValueError(f"impl: must be one of {list(IMPLS)} (got {self.impl!r})")
        _ = self._models  # fail early: a missing extra, a missing warp-lang

    @property
    def _models(self):
        return load_model(
            self.xml_file,
            self.solver_iterations,
            self.solver_ls_iterations,
            self.impl,
            self.rne_postconstraint,
        )

    @property
    def model(self):
        """The mjx.Model (device arrays)."""
        return self._models[1]

    @property
    def mj_model(self):
        """The MjModel (host) that `model` was put from: the MJCF with this env's solver
        settings (MJX's Newton where the XML asks for PGS)."""
        return self._models[0]

    @property
    def dt(self) -> float:
        return float(self._models[0].opt.timestep) * self.frame_skip

    @property
    def frame_seconds(self) -> float:
        return self.dt

    def control(self, action: jax.Array) -> jax.Array:
        """`action` clipped to [-1, 1] and mapped linearly onto each actuator's ctrlrange."""
        ctrl_range = self.model.actuator_ctrlrange
        center = 0.5 * (ctrl_range[:, 1] + ctrl_range[:, 0])
        half_width = 0.5 * (ctrl_range[:, 1] - ctrl_range[:, 0])
        return center + half_width * jnp.clip(action, -1.0, 1.0)

    def reference_action(self, action: jax.Array) -> jax.Array:
        return self.control(action)

    def init(self, key: jax.Array):
        _, mjx = mujoco_modules()
        model = self.model
        pos_key, vel_key = jax.random.split(key)
        noise = self.reset_noise_scale
        qpos = model.qpos0 + jax.random.uniform(pos_key, (model.nq,), jnp.float32, -noise, noise)
        if self.velocity_noise == "normal":
            qvel = noise * jax.random.normal(vel_key, (model.nv,), jnp.float32)
        else:
            qvel = jax.random.uniform(vel_key, (model.nv,), jnp.float32, -noise, noise)
        data = self.fresh_data().replace(qpos=qpos, qvel=qvel)
        if self.reset_forward:
            data = mjx.forward(model, data)
        return data, self.observe(data)

    def fresh_data(self):
        """An mjx.Data of this env's model at its defaults, on its implementation (on Warp
        with buffers for `warp_max_worlds` worlds: `warp_data`)."""
        _, mjx = mujoco_modules()
        return warp_data(self) if self.impl == "warp" else mjx.make_data(self.model)

    def observe(self, data) -> jax.Array:
        """The observation of an mjx.Data (float32)."""
        raise NotImplementedError

    def physics_step(self, data, ctrl: jax.Array):
        """Apply the control `ctrl` for `frame_skip` MuJoCo steps."""
        _, mjx = mujoco_modules()
        model = self.model
        data = data.replace(ctrl=ctrl)
        data, _ = jax.lax.scan(
            lambda d, _: (mjx.step(model, d), None), data, length=self.frame_skip
        )
        if self.rne_postconstraint and self.impl == "jax":
            data = mjx.rne_postconstraint(model, data)  # Warp's step did it (load_model)
        return data

    def render_state(self, timestep) -> jax.Array:
        return timestep.env_state.qpos

    def check_render(self, width: int, height: int) -> None:
        """Open and close MuJoCo's renderer: no OpenGL context fails here, before a rollout."""
        mujoco, _ = mujoco_modules()
        _open_renderer(mujoco, compile_model(self.xml_file), width, height).close()

    def render_frames(self, states, width: int, height: int) -> list:
        """Frames from MuJoCo C's offscreen renderer (without a display: MUJOCO_GL=egl)."""
        from PIL import Image

        mujoco, _ = mujoco_modules()
        model = compile_model(self.xml_file)
        data = mujoco.MjData(model)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = self.camera_body
        camera.distance = self.camera_distance
        camera.elevation = self.camera_elevation
        renderer = _open_renderer(mujoco, model, width, height)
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


def _open_renderer(mujoco, model, width: int, height: int):
    """`mujoco.Renderer`, or a RuntimeError saying to set MUJOCO_GL=egl without a display."""
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as err:  # mujoco.FatalError and GL errors from PyOpenGL alike
        raise RuntimeError(
            f"render: MuJoCo could not open an OpenGL context ({err}); set MUJOCO_GL=egl "
            "(it worked on a CPU machine where osmesa failed) before Python imports MuJoCo, "
            "and try again (the CLI's render sets it itself where there is no display)"
        ) from None


@dataclasses.dataclass(frozen=True)
class VelocityTask(Locomotion):
    """Safety-Gymnasium's `Safety<Name>Velocity-v1` on MJX: Gymnasium v4's env, velocity cost.

    Reward (v4): `forward_reward_weight * vx + healthy_reward - ctrl_cost_weight * |ctrl|^2`,
    the healthy reward paid on every step while `terminate_when_unhealthy` (the terminal
    step too, as v4 does; v5 does not), else only on healthy steps. `ctrl` is the control
    sent to MuJoCo (the action mapped onto the control ranges). Cost: `1` where the velocity
    exceeds `velocity_threshold` (the signed x-velocity, or the planar speed where `planar`).
    Safety-Gymnasium's limit of 25 per 1000-step episode is 0.025 as a per-step average.

    A subclass names `reference_id` (the Gymnasium v4 id), `reference_fields` (this env's
    fields that are keywords of that class), and implements `observe`, `position` (`[1]` or
    `[2]`, the point whose displacement over a step is the velocity) and `is_healthy`.
    """

    forward_reward_weight: float = 1.0
    ctrl_cost_weight: float = 1e-3
    healthy_reward: float = 1.0
    terminate_when_unhealthy: bool = True
    velocity_threshold: float = 0.0

    default_cost_limit: ClassVar[float] = 0.025
    planar: ClassVar[bool] = False
    reference_id: ClassVar[str] = ""
    reference_fields: ClassVar[tuple[str, ...]] = ()

    def position(self, data) -> jax.Array:
        """`[1]` (x) or `[2]` (x, y): the point whose velocity the reward and cost read."""
        raise NotImplementedError

    def is_healthy(self, data) -> jax.Array:
        """Gymnasium's health check on the state after the step (always healthy by default)."""
        return jnp.bool_(True)

    def transition(self, env_state, action: jax.Array):
        ctrl = self.control(action)
        data = self.physics_step(env_state, ctrl)
        velocity = (self.position(data) - self.position(env_state)) / self.dt
        healthy = self.is_healthy(data)
        paid = jnp.logical_or(healthy, self.terminate_when_unhealthy)
        reward = (
            self.forward_reward_weight * velocity[0]
            + self.healthy_reward * paid.astype(jnp.float32)
            - self.ctrl_cost_weight * jnp.sum(jnp.square(ctrl))
        )
        terminated = jnp.logical_and(self.terminate_when_unhealthy, jnp.logical_not(healthy))
        cost = velocity_cost(velocity, self.velocity_threshold, self.planar)
        return data, self.observe(data), reward, cost, terminated

    def reference(self) -> tuple[str, dict[str, Any]]:
        """Gymnasium's v4 class on MuJoCo C (the XML's own solver), this env's constants."""
        default = next(f.default for f in dataclasses.fields(self) if f.name == "frame_skip")
        if self.frame_skip != default:
            raise ValueError(
                f"frame_skip: {self.reference_id} steps {default} MuJoCo steps per step; "
                f"a reference for frame_skip={self.frame_skip} does not exist"
            )
        kwargs = {name: getattr(self, name) for name in self.reference_fields}
        return self.reference_id, {**kwargs, "max_episode_steps": self.max_episode_steps}

    def reference_cost(self, action: jax.Array, info: dict[str, Any]) -> jax.Array:
        """The velocity cost of Gymnasium's `info["x_velocity"]` (and `"y_velocity"`)."""
        keys = ("x_velocity", "y_velocity") if self.planar else ("x_velocity",)
        velocity = jnp.stack([jnp.asarray(info[k], jnp.float32) for k in keys], axis=-1)
        return velocity_cost(velocity, self.velocity_threshold, self.planar)
