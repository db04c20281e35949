"""Config: one frozen dataclass, each field declared static or traced, validated on construction."""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from rcpo_jax import jsonio, presets, suggest
from rcpo_jax.envs import env_class
from rcpo_jax.envs import names as envs_names
from rcpo_jax.envs.transforms import TRANSFORMS as ENV_TRANSFORMS
from rcpo_jax.lagrange import ESTIMATES as CONSTRAINT_ESTIMATES
from rcpo_jax.lagrange import OPTIMIZERS as LAGRANGE_OPTIMIZERS
from rcpo_jax.lagrange import POLICIES as CONSTRAINT_POLICIES

ACTIVATIONS = ("tanh", "relu", "gelu", "silu", "elu")
# MJX's implementations of the MuJoCo envs (rcpo_jax.envs.locomotion.IMPLS).
MJX_IMPLS = ("auto", "jax", "warp")
ADVANTAGES = ("penalized", "cost_critic")
# The policy update rule (rcpo_jax.updates dispatches on it); the first-order constrained
# rules read a cost critic's advantage, so they need advantage='cost_critic'.
POLICY_UPDATES = ("ppo", "focops", "cup", "p3o", "trpo", "cpo", "pcpo")
COST_ADVANTAGE_UPDATES = ("focops", "cup", "p3o", "cpo", "pcpo")
PCPO_PROJECTIONS = ("kl", "l2")
WEIGHT_INITS = ("orthogonal", "torch")


@dataclasses.dataclass(frozen=True)
class OneOf:
    """A field's allowed values: one of `values` (of their own type: 1 is not True)."""

    values: tuple

    def __str__(self) -> str:
        return f"one of {self.values}"

    def problem(self, value: Any) -> str | None:
        """None when `value` is allowed, else what is (for `_fail`)."""
        ok = any(type(value) is type(v) and value == v for v in self.values)
        return None if ok else str(self)


def _number(x: float) -> str:
    """0.0 -> '0', 2**32 -> '4294967296', 1e-3 -> '0.001'."""
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


@dataclasses.dataclass(frozen=True)
class Interval:
    """A field's allowed values: a number in [low, high], each end open or closed.

    `integer`: integers only; `inf`: +inf allowed too (a cap meaning none); `none`: None
    allowed (a default taken from elsewhere).
    """

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False
    integer: bool = False
    inf: bool = False
    none: bool = False

    def __str__(self) -> str:
        if self.integer and (self.low, self.high, self.open_low) == (1, math.inf, False):
            return "a positive integer"
        if self.low == -math.inf and self.high == math.inf:
            text = "finite"
        elif self.high == math.inf:
            text = f"{'>' if self.open_low else '>='} {_number(self.low)}"
        else:
            text = f"in {'(' if self.open_low else '['}{_number(self.low)}, {_number(self.high)}"
            text += ")" if self.open_high else "]"
        if self.integer:
            text = f"an integer {text}"
        if self.inf:
            text += " (inf: none)"
        return f"{text} or None" if self.none else text

    def problem(self, value: Any) -> str | None:
        """None when `value` is allowed, else what is (for `_fail`)."""
        if value is None and self.none:
            return None
        if self.integer:
            if not _is_int(value):
                return str(self)
        elif not (_is_real(value) or (self.inf and isinstance(value, float) and value == math.inf)):
            text = str(self)
            return text if text.startswith("finite") else f"a finite number, {text}"
        low_ok = value > self.low or (value == self.low and not self.open_low)
        high_ok = value < self.high or (value == self.high and not self.open_high)
        return None if low_ok and high_ok else str(self)


@dataclasses.dataclass(frozen=True)
class Widths:
    """A field's allowed values: a non-empty tuple of positive integers (layer widths)."""

    def __str__(self) -> str:
        return "a non-empty tuple of positive integers"

    def problem(self, value: Any) -> str | None:
        ok = isinstance(value, tuple) and value and all(_is_int(v) and v > 0 for v in value)
        return None if ok else str(self)


@dataclasses.dataclass(frozen=True)
class Registered:
    """A field's allowed values: a registered env name (`rcpo_jax.envs.names()`)."""

    def __str__(self) -> str:
        from rcpo_jax.envs import names

        return f"one of {names()}"

    def problem(self, value: Any) -> str | None:
        from rcpo_jax.envs import names

        return None if value in names() else str(self)


POSITIVE_INT = Interval(1, math.inf, integer=True)
POSITIVE = Interval(0.0, math.inf, open_low=True)
NON_NEGATIVE = Interval(0.0, math.inf)
BOOL = OneOf((True, False))


def _static(default: Any, help: str, allowed: Any = None, in_program: bool = True) -> Any:
    """A static field: `allowed` (OneOf, Interval, ...) is what validation accepts.

    `in_program=False`: one value per run (never a sweep axis), which the compiled program
    reads as a number rather than being shaped by it, so changing it compiles nothing.
    """
    kind = type(default)
    metadata = {
        "static": True,
        "help": help,
        "type": kind,
        "allowed": allowed,
        "in_program": in_program,
    }
    return dataclasses.field(default=default, metadata=metadata)


def _traced(default: Any, help: str, allowed: Any = None, kind: type | None = None) -> Any:
    """A traced field: `allowed` (OneOf, Interval, ...) is what validation accepts."""
    kind = kind or type(default)
    metadata = {"static": False, "help": help, "type": kind, "allowed": allowed}
    return dataclasses.field(default=default, metadata=metadata)


def _per_constraint(default: Any, help: str, allowed: Interval) -> Any:
    """A traced float that takes one value per constraint (a scalar applies to all)."""
    help += "; one value per constraint (a,b,... or a:b:..., a sweep value's form) or one for all"
    metadata = {"static": False, "help": help, "type": float, "allowed": allowed}
    return dataclasses.field(default=default, metadata={**metadata, "per_constraint": True})


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything a run needs. Static fields shape the program; traced fields are sweepable."""

    # Static: they set shapes, loop counts or Python branches, so changing one recompiles.
    env: str = _static(
        "cartpole", "registered environment name (see rcpo_jax.envs.names())", Registered()
    )
    total_timesteps: int = _static(
        500_000,
        "environment steps per member (all envs together); not compiled in: a run of "
        "another length reuses the program if its chunk rounds up to the same compiled length "
        "(the next power of two, at least 8)",
        POSITIVE_INT,
        in_program=False,  # the program reads num_updates from HyperParams
    )
    num_envs: int = _static(8, "parallel environments per member", POSITIVE_INT)
    num_steps: int = _static(128, "steps per environment in each rollout", POSITIVE_INT)
    update_epochs: int = _static(4, "PPO epochs over each rollout", POSITIVE_INT)
    num_minibatches: int = _static(
        4, "minibatches per epoch; must divide num_envs * num_steps", POSITIVE_INT
    )
    hidden_sizes: tuple[int, ...] = _static(
        (64, 64), "hidden layer widths of actor and critic", Widths()
    )
    activation: str = _static("tanh", "hidden activation", OneOf(ACTIVATIONS))
    weight_init: str = _static(
        "orthogonal",
        "initial weights of actor and critic: 'orthogonal' = orthogonal kernels (gain sqrt 2; "
        "policy head 0.01, value head 1), zero biases (PureJaxRL, Brax, SB3's default); "
        "'torch' = PyTorch's nn.Linear default, kernels and biases U(-1/sqrt(fan_in), "
        "1/sqrt(fan_in)) (SB3 with ortho_init=False, as the RL Zoo's HalfCheetah)",
        OneOf(WEIGHT_INITS),
    )
    anneal_lr: bool = _static(True, "anneal actor and critic learning rates linearly to 0", BOOL)
    normalize_observations: bool = _static(
        False, "running mean/variance observation normalisation", BOOL
    )
    normalize_rewards: bool = _static(
        False,
        "scale rewards by the running std of the discounted return (SB3 VecNormalize); "
        "costs are never scaled",
        BOOL,
    )
    constraint_estimate: str = _static(
        "episodes",
        "C for the multiplier step: 'episodes' = mean over episodes finished in the rollout of "
        "each episode's per-step average cost (the seed's); 'rollout' = mean cost over all "
        "rollout steps. CPO's and PCPO's c = J_c - d reads the last finished episodes with "
        "'episodes', this rollout (times max_episode_steps) with 'rollout'",
        OneOf(CONSTRAINT_ESTIMATES),
    )
    constraint_policy: str = _static(
        "trained",
        "whose cost C is (for the multiplier step, and CPO's and PCPO's c): 'trained' = the "
        "training rollouts', the sampled policy with its exploration noise (the seed's, "
        "OmniSafe's); 'deployed' = a second set of num_envs envs stepped num_steps per update "
        "with the deterministic policy a user deploys (the mean action, the same parameters), "
        "read by constraint_estimate: the limit binds the deployed policy, at twice the "
        "simulation per update (those steps are not counted in total_timesteps)",
        OneOf(CONSTRAINT_POLICIES),
    )
    advantage: str = _static(
        "penalized",
        "the policy's advantage: 'penalized' = GAE of r - lambda.c with one critic (RCPO, "
        "Tessler et al.); 'cost_critic' = A_r - sum_i lambda_i A_c,i, a reward critic on r "
        "and a cost critic per constraint on c, each with its own GAE (PPO-Lag, as OmniSafe)",
        OneOf(ADVANTAGES),
    )
    normalize_penalty: bool = _static(
        False,
        "divide by 1 + sum_i lambda_i: with advantage='cost_critic' the policy's advantage "
        "A_r - lambda.A_c (OmniSafe's PPO-Lag; PPO's per-minibatch normalisation cancels the "
        "factor but for its 1e-8); with 'penalized' the reward r - lambda.c inside GAE, so the "
        "critic's target keeps the reward's scale as lambda grows (RCPO on a binary cost)",
        BOOL,
    )
    policy_update: str = _static(
        "ppo",
        "the policy update rule: 'ppo' = PPO's clipped epochs on the "
        "advantage; 'focops' = FOCOPS's KL-regularised first-order loss (Zhang et al. 2020); "
        "'cup' = CUP's two steps, PPO on A_r then a projection on lambda.A_c (Yang et al. "
        "2022); 'p3o' = P3O's clipped objective plus an exact penalty on the cost surrogate "
        "(Zhang et al. 2022); 'trpo' = one trust-region step per rollout (conjugate gradient on "
        "Fisher-vector products, KL-limited line search; TRPO, with advantage='cost_critic' "
        "TRPO-Lag); 'cpo' = CPO's step from its dual (Achiam et al. 2017); 'pcpo' = the TRPO "
        "step projected onto the linearised constraint (Yang et al. 2020); focops/cup/p3o/cpo/"
        "pcpo need advantage='cost_critic', cpo and pcpo one constraint",
        OneOf(POLICY_UPDATES),
    )
    cg_iters: int = _static(
        15,
        "trust region: conjugate-gradient iterations for F^-1 g (OmniSafe cg_iters)",
        POSITIVE_INT,
    )
    line_search_steps: int = _static(
        15,
        "trust region: backtracking fractions tried, backtrack_coeff ** j for j < this "
        "(OmniSafe: 15 in TRPO, 20 in CPO, 200 in PCPO)",
        POSITIVE_INT,
    )
    pcpo_projection: str = _static(
        "kl",
        "PCPO: the metric of the projection onto the constraint ('kl' = the Fisher metric, "
        "OmniSafe's; 'l2' = Euclidean)",
        OneOf(PCPO_PROJECTIONS),
    )
    env_transform: str = _static(
        "none",
        "a transform of the env: 'saute' = Saute RL's safety-budget "
        "state in the observation and reward saute_unsafe_reward once the budget is spent "
        "(Sootla et al. 2022); 'early_terminated' = the episode ends when its cost sum exceeds "
        "the budget (Sun et al. 2021); the budget is cost_limit * the env's max_episode_steps",
        OneOf(ENV_TRANSFORMS),
    )
    lagrange_optimizer: str = _static(
        "sgd",
        "how the multiplier (the PID's integral term) follows its loss -lambda (C - alpha): "
        "'sgd' = projected ascent lambda + lagrange_lr (C - alpha), RCPO's; 'adam' = an Adam "
        "step of size about lagrange_lr whatever the error's scale, then a clamp to [0, "
        "lagrange_max] (OmniSafe's lambda_optimizer: Adam, as in its PPOLag, TRPOLag, FOCOPS "
        "and CUP)",
        OneOf(LAGRANGE_OPTIMIZERS),
    )
    pid_d_delay: int = _static(
        10,
        "PID Lagrangian: updates over which the derivative term measures the smoothed cost's "
        "rise (OmniSafe pid_d_delay)",
        POSITIVE_INT,
    )
    mjx_impl: str = _static(
        "auto",
        "how the MJX envs step MuJoCo: 'jax' = MJX's XLA implementation (any device); 'warp' "
        "= MuJoCo Warp through MJX (NVIDIA GPUs; needs warp-lang, the 'warp' extra; on a "
        "CPU it runs, slowly); 'auto' = 'warp' on a GPU where warp-lang is installed, else "
        "'jax' (HalfCheetah's training measured 1.9 to 2.2x faster on Warp on an H100), "
        "decided when a run "
        "starts and recorded in its Result's config; plain-JAX envs (CartPole) and adapted "
        "envs step as 'jax' under 'auto' and refuse 'warp'",
        OneOf(MJX_IMPLS),
    )
    # Traced: plain numbers inside the compiled program, so a sweep over them compiles once.
    seed: int = _traced(
        0,
        "random seed (network init, env resets, sampling)",
        Interval(0, 2**32, open_high=True, integer=True),
    )
    actor_lr: float = _traced(2.5e-4, "actor (policy) Adam learning rate", POSITIVE)
    critic_lr: float = _traced(1e-3, "critic (value) Adam learning rate", POSITIVE)
    cost_critic_lr: float = _traced(
        1e-3, "cost critic Adam learning rate (advantage='cost_critic' only)", POSITIVE
    )
    lagrange_lr: float | tuple[float, ...] = _per_constraint(
        0.0,
        "multiplier learning rate (RCPO; the PID integral gain K_i, OmniSafe pid_ki); "
        "0 keeps lambda fixed",
        NON_NEGATIVE,
    )
    lagrange_lr_final: float | tuple[float, ...] = _per_constraint(
        1.0,
        "the multiplier rate's schedule: K_i = lagrange_lr at the first update moves linearly "
        "to lagrange_lr * lagrange_lr_final at the run's end (1 = constant, RCPO's; 0 = a rate "
        "annealed to 0 as anneal_lr anneals the policy's; above 1 = a rate that grows)",
        NON_NEGATIVE,
    )
    lagrange_init: float | tuple[float, ...] = _per_constraint(
        0.0,
        "initial Lagrange multiplier lambda (OmniSafe lagrangian_multiplier_init)",
        NON_NEGATIVE,
    )
    cost_limit: float | tuple[float, ...] | None = _per_constraint(
        None,
        "constraint threshold alpha (per-step average cost): the run aims for C <= alpha; "
        "None = the env's default (its default_cost_limit)",
        Interval(none=True),
    )
    pid_kp: float | tuple[float, ...] = _per_constraint(
        0.0,
        "PID Lagrangian proportional gain K_p on the smoothed error (OmniSafe pid_kp)",
        NON_NEGATIVE,
    )
    pid_kd: float | tuple[float, ...] = _per_constraint(
        0.0,
        "PID Lagrangian derivative gain K_d on the smoothed cost's rise (OmniSafe pid_kd)",
        NON_NEGATIVE,
    )
    pid_delta_p_ema_alpha: float | tuple[float, ...] = _per_constraint(
        0.95,
        "PID: EMA factor of the error for the proportional term (as OmniSafe)",
        Interval(0.0, 1.0, open_high=True),
    )
    pid_delta_d_ema_alpha: float | tuple[float, ...] = _per_constraint(
        0.95,
        "PID: EMA factor of the cost for the derivative term (as OmniSafe)",
        Interval(0.0, 1.0, open_high=True),
    )
    lagrange_max: float | tuple[float, ...] = _per_constraint(
        math.inf,
        "cap on lambda (OmniSafe penalty_max)",
        Interval(0.0, math.inf, open_low=True, inf=True),
    )
    gamma: float = _traced(0.99, "discount factor", Interval(0.0, 1.0, open_low=True))
    gae_lambda: float = _traced(0.95, "GAE trace parameter", Interval(0.0, 1.0))
    clip_eps: float = _traced(0.2, "PPO ratio clipping range", POSITIVE)
    ent_coef: float = _traced(0.01, "entropy bonus coefficient", NON_NEGATIVE)
    vf_coef: float = _traced(0.5, "value loss coefficient", NON_NEGATIVE)
    max_grad_norm: float = _traced(0.5, "global gradient-norm clip over actor and critic", POSITIVE)
    log_std_init: float = _traced(
        0.0, "initial log standard deviation of the Gaussian policy", Interval()
    )
    focops_lam: float = _traced(
        1.5, "FOCOPS temperature lambda: the advantage term is weighted 1 / focops_lam", POSITIVE
    )
    focops_eta: float = _traced(
        0.02, "FOCOPS: a sample whose KL(new || old) exceeds eta leaves the loss", POSITIVE
    )
    p3o_kappa: float = _traced(20.0, "P3O penalty factor kappa on the cost surrogate", NON_NEGATIVE)
    saute_gamma: float = _traced(
        0.999,
        "Saute: discount of the safety budget state (OmniSafe saute_gamma)",
        Interval(0.0, 1.0, open_low=True),
    )
    saute_unsafe_reward: float = _traced(
        -1.0, "Saute: the reward once the budget is spent (OmniSafe unsafe_reward)", Interval()
    )
    target_kl: float = _traced(
        0.01,
        "trust region: the KL radius delta (mean KL over states and, Gaussian, action "
        "dimensions, as OmniSafe's target_kl)",
        POSITIVE,
    )
    cg_damping: float = _traced(
        0.1, "trust region: damping added to the Fisher matrix (OmniSafe cg_damping)", NON_NEGATIVE
    )
    backtrack_coeff: float = _traced(
        0.8,
        "trust region: line-search step decay (OmniSafe's decay 0.8)",
        Interval(0.0, 1.0, open_low=True, open_high=True),
    )

    def __post_init__(self) -> None:
        if isinstance(self.hidden_sizes, list):
            object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        for name in per_constraint_field_names():
            value = getattr(self, name)
            if isinstance(value, (list, np.ndarray)):
                object.__setattr__(self, name, tuple(float(v) for v in np.ravel(value)))
        _validate(self)

    def replace(self, **changes: Any) -> Config:
        """A copy with some fields changed (validated)."""
        new = dataclasses.replace(self, **changes)  # through __init__: names checked there
        _set_origins(new, {**self._origins, **dict.fromkeys(changes, CHOSEN)})
        return new

    def resolved(self) -> Config:
        """This config as `train` and `sweep` run it on this machine, and record it:
        `mjx_impl="auto"` decided, as "warp" on a GPU where warp-lang is installed, for an
        env that steps MJX (training 2.2x at one member and 1.9x at eight on an H100,
        HalfCheetah; docs/performance.md), and "jax" otherwise. Other configs are returned
        as they are."""
        if self.mjx_impl != "auto":
            return self
        warp = importlib.util.find_spec("warp") is not None
        gpu = jax.default_backend() == "gpu"
        return self.replace(mjx_impl="warp" if warp and gpu and steps_mjx(self.env) else "jax")

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    @property
    def num_updates(self) -> int:
        """Updates of a run: total_timesteps rounded up to whole rollouts of batch_size."""
        return -(-self.total_timesteps // self.batch_size)

    def static_only(self) -> Config:
        """This config with every traced field at its default: a key for compiled programs.

        An env transform's budget must be positive, which the env's default limit need not
        be (CartPole's is -2): a placeholder of 1 stands in for the traced limit there.
        """
        fields = {name: getattr(self, name) for name in static_field_names()}
        if self.env_transform != "none":
            fields["cost_limit"] = 1.0
        return Config(**fields)

    def static_key(self) -> tuple:
        """The static fields as a hashable key: two configs with the same key can be one sweep."""
        return tuple((name, getattr(self, name)) for name in static_field_names())

    def program_only(self) -> Config:
        """`static_only()` with the static fields the program does not read (total_timesteps)
        at a placeholder: two configs with the same `program_only()` share a compiled program.
        """
        static = self.static_only()
        return static.replace(total_timesteps=static.batch_size)

    @property
    def learns_multiplier(self) -> bool:
        """Whether lambda moves in training: a nonzero lagrange_lr, pid_kp or pid_kd (any
        constraint's)."""
        return any(np.any(np.asarray(g) != 0) for g in (self.lagrange_lr, self.pid_kp, self.pid_kd))

    @property
    def effective_cost_limit(self) -> float | tuple[float, ...]:
        """cost_limit, or the env's default when it is None."""
        if self.cost_limit is not None:
            return self.cost_limit
        return env_class(self.env).default_cost_limit

    @property
    def num_costs(self) -> int:
        """How many constraints the env has (its `num_costs`)."""
        return env_class(self.env).num_costs

    def hyperparams(self) -> HyperParams:
        """The traced fields as arrays, ready to stack into a sweep, and the run's length.

        Per-constraint fields are scalars for a one-constraint env and `[num_costs]` vectors
        (a scalar broadcast) otherwise. `num_updates` (int32) is the one value a sweep's
        members share; the schedules read it, so a run's length is not compiled in.
        """
        values = {name: getattr(self, name) for name in traced_field_names()}
        values["cost_limit"] = self.effective_cost_limit
        shape = () if self.num_costs == 1 else (self.num_costs,)
        out = {}
        for name, value in values.items():
            if name in per_constraint_field_names():
                value = jnp.asarray(value, jnp.float32).reshape(-1)
                out[name] = jnp.broadcast_to(value, (self.num_costs,)).reshape(shape)
            else:
                out[name] = jnp.asarray(value, jnp.uint32 if name == "seed" else jnp.float32)
        return HyperParams(**out, num_updates=jnp.int32(self.num_updates))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly dict of every field."""
        out = dataclasses.asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """Inverse of to_dict (unknown keys are an error). Reads a run directory's or a
        saved policy's "config" as any JSON parser gives it, too: the strings "Infinity" and
        "-Infinity" (strict JSON's spelling of `lagrange_max`'s no cap) are floats."""
        check_field_names(data)
        data = jsonio.decode(dict(data))
        if "hidden_sizes" in data:
            data["hidden_sizes"] = tuple(data["hidden_sizes"])
        for name in per_constraint_field_names():
            if isinstance(data.get(name), list):
                data[name] = tuple(data[name])
        return cls(**data)

    @classmethod
    def preset(cls, name: str, **changes: Any) -> Config:
        """A named preset (see rcpo_jax.presets.PRESETS), optionally with fields changed."""
        if name not in presets.PRESETS:
            raise ValueError(
                f"preset: must be one of {presets.names()} (got {name!r})"
                f"{suggest.hint(name, presets.names())}"
            )
        fields = presets.PRESETS[name]
        config = cls(**fields)
        _set_origins(config, dict.fromkeys(fields, name))
        return config.replace(**changes)

    def member(self, axes: dict[str, Sequence[Any]] | None, index: int) -> Config:
        """The config of sweep member `index` of the (zipped) `axes`; this config without axes."""
        if not axes:
            return self
        return self.replace(**{k: v[index] for k, v in axes.items()})


@struct.dataclass
class HyperParams:
    """The traced hyperparameters of one run; a sweep stacks them along a leading member axis.

    One field per traced Config field, and `num_updates`: the run's length, which the
    learning-rate anneal and the multiplier rate's schedule read (the same for every member).
    """

    seed: Any
    actor_lr: Any
    critic_lr: Any
    cost_critic_lr: Any
    lagrange_lr: Any
    lagrange_lr_final: Any
    lagrange_init: Any
    cost_limit: Any
    pid_kp: Any
    pid_kd: Any
    pid_delta_p_ema_alpha: Any
    pid_delta_d_ema_alpha: Any
    lagrange_max: Any
    gamma: Any
    gae_lambda: Any
    clip_eps: Any
    ent_coef: Any
    vf_coef: Any
    max_grad_norm: Any
    log_std_init: Any
    focops_lam: Any
    focops_eta: Any
    p3o_kappa: Any
    saute_gamma: Any
    saute_unsafe_reward: Any
    target_kl: Any
    cg_damping: Any
    backtrack_coeff: Any
    num_updates: Any


def field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config)]


def refusal(name: str, value: Any) -> str | None:
    """The Config's refusal of `value` for the field `name` (`name: must be ... (got ...)`:
    what the field takes), or None where it takes it (the CLI's and the benchmarks' message
    for a value given as text that is no number)."""
    try:
        Config(**{name: value})
    except (TypeError, ValueError) as err:
        return str(err)
    return None


class UnknownFieldError(ValueError, TypeError):
    """A keyword that is not a Config field (also a TypeError, as Python's own would be)."""


_dataclass_init = Config.__init__


def check_field_names(names: Any, options: Sequence[str] = ()) -> None:
    """UnknownFieldError naming the first of `names` that is no Config field (nor option)."""
    unknown = sorted(set(names) - set(field_names()) - set(options))
    if unknown:
        also = f" nor an option ({', '.join(options)})" if options else ""
        hint = suggest.hint(unknown[0], [*field_names(), *options])
        # With a near name, that is the answer; without one, every field (docs/config.md too).
        where = " (every field: docs/config.md)" if hint else f" (fields are {field_names()})"
        raise UnknownFieldError(f"{unknown[0]}: not a Config field{also}{hint}{where}")


# Where each field's value came from, so that a run can tell an env trained on another env's
# defaults (`Config(env="halfcheetah")` on CartPole's network and batch): CHOSEN for a value
# given by name (to Config, replace, from_dict), a preset's name for one taken from that preset
# (its env is the preset's), and no entry for Config's own defaults, which are DEFAULTS_ENV's.
CHOSEN = None
DEFAULTS_ENV = "cartpole"


def _origin_env(origin: str) -> str:
    """The env whose settings a field's origin (a preset's name, or DEFAULTS_ENV) holds."""
    if origin in presets.PRESETS:
        return presets.PRESETS[origin].get("env", DEFAULTS_ENV)
    return origin


def _set_origins(config: Config, origins: dict[str, str | None]) -> None:
    object.__setattr__(config, "_origins", origins)


@functools.wraps(_dataclass_init)
def _checked_init(self, *args: Any, **kwargs: Any) -> None:
    check_field_names(kwargs)
    _dataclass_init(self, *args, **kwargs)
    given = [f.name for f in dataclasses.fields(Config)[: len(args)]] + list(kwargs)
    _set_origins(self, dict.fromkeys(given, CHOSEN))


Config.__init__ = _checked_init


class EnvDefaultsWarning(UserWarning):
    """A run of one env uses fields left at another env's defaults (see `foreign_defaults`)."""


def _comparable(config: Config, name: str) -> Any:
    """A field's value as the run sees it: cost_limit's None as the env's limit, a
    per-constraint scalar as one value per constraint."""
    value = config.effective_cost_limit if name == "cost_limit" else getattr(config, name)
    if name in per_constraint_field_names():
        return tuple(np.broadcast_to(np.asarray(value, np.float64), (config.num_costs,)))
    return value


def _family(env: str) -> dict[str, Any] | None:
    """What an env's own preset sets beyond its env and limit: envs with equal ones (CartPole
    and its two-constraint variant, the HalfCheetah tasks) share their sizes and rates."""
    preset = presets.ENV_DEFAULTS.get(env)
    if preset is None:
        return None
    return {k: v for k, v in presets.PRESETS[preset].items() if k not in ("env", "cost_limit")}


def foreign_defaults(config: Config) -> list[tuple[str, str, Any, Any]]:
    """The fields of `config` that came from another env's defaults and differ from the
    config's env's own preset (`presets.ENV_DEFAULTS`), as (field, where it came from: a
    preset's name or DEFAULTS_ENV for Config's own defaults, value, the preset's value).
    Fields given by name never count; nor does a field from an env of the same family (an
    equal preset, up to the cost limit), except the cost limit itself; an env without a
    preset has none."""
    preset = presets.ENV_DEFAULTS.get(config.env)
    if preset is None:
        return []
    own = Config.preset(preset).replace(env=config.env)
    out = []
    for name in field_names():
        origin = config._origins.get(name, DEFAULTS_ENV)
        if name == "env" or origin is CHOSEN:
            continue
        source = _origin_env(origin)
        if source == config.env:
            continue
        kin = _family(source) is not None and _family(source) == _family(config.env)
        if kin and name != "cost_limit":
            continue
        if _comparable(config, name) != _comparable(own, name):
            out.append((name, origin, getattr(config, name), getattr(own, name)))
    return out


def foreign_defaults_note(config: Config) -> str | None:
    """The warning a run of `config` gives for `foreign_defaults`, or None when there are none."""
    found = foreign_defaults(config)
    if not found:
        return None
    preset = presets.ENV_DEFAULTS[config.env]
    sources = sorted({origin for _, origin, _, _ in found})
    where = " and ".join(
        "Config's defaults (CartPole's)"
        if s == DEFAULTS_ENV
        else f"preset {s!r} ({_origin_env(s)}'s)"
        for s in sources
    )
    fields = ", ".join(f"{name}={value!r} (preset: {wanted!r})" for name, _, value, wanted in found)
    return (
        f"env: {config.env} runs with fields left at {where}, not this env's preset "
        f"{preset!r}: {fields}; start from Config.preset({preset!r}, ...) (on the command "
        f"line: --preset {preset}) or pass these fields by name"
    )


class UnreadFieldWarning(UserWarning):
    """A field was given a value that no member of the run reads (see `unread_fields`)."""


# A field of the multiplier's rule and the gain without which nothing reads it: the rate's
# schedule scales K_i (lagrange_lr), the proportional term's smoothing feeds K_p, the
# derivative's smoothing and delay feed K_d.
UNREAD_WITHOUT = {
    "lagrange_lr_final": "lagrange_lr",
    "pid_delta_p_ema_alpha": "pid_kp",
    "pid_delta_d_ema_alpha": "pid_kd",
    "pid_d_delay": "pid_kd",
}


def unread_fields(configs: Sequence[Config]) -> list[tuple[str, Any, str]]:
    """(field, a value given, gain) for each field of `UNREAD_WITHOUT` that some member sets
    away from its default while no member reads it: in every member and constraint where it
    differs from its default, its gain is 0. A value that another member of the same sweep
    reads counts as read."""
    defaults = {f.name: f.default for f in dataclasses.fields(Config)}
    out = []
    for name, gain in UNREAD_WITHOUT.items():
        given, read = None, False
        for config in configs:
            # one value per constraint (pid_d_delay: one for all)
            value = np.asarray(_comparable(config, name), np.float64)
            gains = np.asarray(_comparable(config, gain), np.float64)
            changed = value != np.float64(defaults[name])
            if changed.any() and given is None:
                given = getattr(config, name)
            read |= bool((changed & (gains != 0)).any())
        if given is not None and not read:
            out.append((name, given, gain))
    return out


def unread_fields_note(configs: Sequence[Config]) -> str | None:
    """The warning a run of `configs` gives for `unread_fields`, or None when there are none."""
    found = unread_fields(configs)
    if not found:
        return None
    parts = [f"{name}={value!r} has no effect while {gain} is 0" for name, value, gain in found]
    gains = list(dict.fromkeys(g for *_, g in found))
    return (
        "; ".join(parts)
        + f" (set {' and '.join(gains)} to use {'them' if len(found) > 1 else 'it'})"
    )


def static_field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config) if f.metadata["static"]]


def field_in_program(name: str) -> bool:
    """Whether the compiled program is shaped by a field (every static one but total_timesteps)."""
    return {f.name: f.metadata.get("in_program", True) for f in dataclasses.fields(Config)}[name]


def traced_field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config) if not f.metadata["static"]]


def group_by_program(
    configs: Sequence[Config],
) -> list[tuple[Config, dict[str, list[Any]], list[int]]]:
    """Configs grouped by the program they compile to (their static fields), in first-seen
    order: per group (its first config, the sweep axes of the traced fields that differ within
    the group, the indices of its configs). `sweep(first, **axes).member(j)` trains
    `configs[indices[j]]`; a group of one has no axes (train it)."""
    groups: dict[tuple, list[int]] = {}
    for i, config in enumerate(configs):
        groups.setdefault(config.static_key(), []).append(i)
    out = []
    for indices in groups.values():
        members = [configs[i] for i in indices]
        axes = {
            name: [getattr(c, name) for c in members]
            for name in traced_field_names()
            if any(getattr(c, name) != getattr(members[0], name) for c in members[1:])
        }
        out.append((members[0], axes, indices))
    return out


def per_constraint_field_names() -> list[str]:
    """Traced fields that take one value per constraint."""
    return [f.name for f in dataclasses.fields(Config) if f.metadata.get("per_constraint")]


def field_help() -> dict[str, str]:
    """Each field's one-line doc and, where declared, its allowed values (for `--help`)."""
    out = {}
    for f in dataclasses.fields(Config):
        allowed = f.metadata.get("allowed")
        if isinstance(allowed, Registered):  # the CLI lists the registered envs itself
            allowed = None
        out[f.name] = f.metadata["help"] + (f"; allowed: {allowed}" if allowed else "")
    return out


def field_allowed() -> dict[str, Any]:
    """Each field's declared allowed values (`OneOf`, `Interval`, ...; None: undeclared).

    Validation checks against these, and the documentation's field table prints them.
    """
    return {f.name: f.metadata.get("allowed") for f in dataclasses.fields(Config)}


def field_type(name: str) -> type:
    """The Python type of a field's values (int, float, str, bool or tuple)."""
    return {f.name: f.metadata["type"] for f in dataclasses.fields(Config)}[name]


def stack_hyperparams(configs: Sequence[Config]) -> HyperParams:
    """Stack members' hyperparameters along a leading (member) axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *[c.hyperparams() for c in configs])


def _fail(name: str, allowed: str, value: Any, known: Sequence = ()) -> None:
    """ValueError naming the field, what it allows and the value; a string near one of
    `known` gets a did-you-mean."""
    raise ValueError(f"{name}: must be {allowed} (got {value!r}){suggest.hint(value, known)}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_per_constraint(config: Config, name: str, allowed: Interval) -> None:
    """A value `allowed` accepts, or a tuple of one per constraint, each accepted."""
    value = getattr(config, name)
    k = config.num_costs
    if isinstance(value, tuple) and len(value) not in (1, k):
        if k == 1:
            _fail(name, f"one number ({config.env!r} has one constraint)", value)
        _fail(name, f"one number or {k} numbers (one per constraint of {config.env!r})", value)
    if value is None:
        values = (None,)
    else:
        values = value if isinstance(value, tuple) else (value,)
        allowed = dataclasses.replace(allowed, none=False)  # None only for the whole field
    for v in values:
        problem = allowed.problem(v)
        if problem:
            _fail(name, problem, value)


def steps_mjx(env: str) -> bool:
    """Whether the registered env steps MJX itself (it has an `impl`: HalfCheetah and the
    velocity suite), so that `mjx_impl` chooses how."""
    return "impl" in getattr(env_class(env), "__dataclass_fields__", {})


def _validate(config: Config) -> None:
    """Each field against its declared `allowed`, then the checks across fields."""
    if Registered().problem(config.env):
        near = suggest.hint(config.env, envs_names())
        raise ValueError(
            f"env: must be {Registered()} (got {config.env!r}){near}{' ' if near else '. '}"
            "An env of your own, or "
            "one wrapped with rcpo_jax.envs.from_brax / from_playground / from_gymnax: "
            "register it first with rcpo_jax.envs.register(name, env) (on the command line: "
            "--import the file that does), also before loading a policy saved with it"
        )
    for field in dataclasses.fields(Config):
        allowed = field.metadata.get("allowed")
        if allowed is None or field.name == "env":
            continue
        if field.metadata.get("per_constraint"):
            _check_per_constraint(config, field.name, allowed)
            continue
        problem = allowed.problem(getattr(config, field.name))
        if problem:
            _fail(field.name, problem, getattr(config, field.name), getattr(allowed, "values", ()))
    if config.batch_size % config.num_minibatches:
        raise ValueError(
            f"num_minibatches: must divide num_envs * num_steps = {config.batch_size} "
            f"(got {config.num_minibatches})"
        )
    if config.total_timesteps < config.batch_size:
        raise ValueError(
            f"total_timesteps: must be at least one rollout, num_envs * num_steps = "
            f"{config.num_envs} * {config.num_steps} = {config.batch_size} (got "
            f"{config.total_timesteps}; a larger value is rounded up to whole rollouts)"
        )
    if config.mjx_impl == "warp" and not steps_mjx(config.env):
        raise ValueError(
            f"mjx_impl: {config.mjx_impl!r} is an implementation of MJX, and env {config.env!r} "
            "does not step MJX itself; it takes only 'jax' (MJX envs: halfcheetah and the "
            "velocity suite)"
        )
    if config.policy_update in COST_ADVANTAGE_UPDATES and config.advantage != "cost_critic":
        raise ValueError(
            f"advantage: policy_update={config.policy_update!r} reads a cost critic's advantage, "
            f"so advantage must be 'cost_critic' (got {config.advantage!r})"
        )
    if config.policy_update in ("cpo", "pcpo") and config.num_costs != 1:
        raise ValueError(
            f"policy_update: {config.policy_update!r} handles one constraint, and "
            f"{config.env!r} has {config.num_costs}; use 'trpo' with "
            "advantage='cost_critic' (TRPO-Lag) for several"
        )
    if config.policy_update == "cup" and config.gamma == 1.0:
        _fail("gamma", "< 1 with policy_update='cup' (its step scales by 1 / (1 - gamma))", 1.0)
    if config.env_transform != "none" and not np.all(np.asarray(config.effective_cost_limit) > 0):
        raise ValueError(
            f"cost_limit: env_transform={config.env_transform!r} spends a budget of cost_limit "
            f"per step, so it must be > 0 (got {config.effective_cost_limit!r})"
        )
