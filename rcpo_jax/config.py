"""Config: one frozen dataclass, each field declared static or traced, validated on construction."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from rcpo_jax import presets
from rcpo_jax.envs import env_class
from rcpo_jax.lagrange import ESTIMATES as CONSTRAINT_ESTIMATES

ACTIVATIONS = ("tanh", "relu", "gelu", "silu", "elu")
ADVANTAGES = ("penalized", "cost_critic")
WEIGHT_INITS = ("orthogonal", "torch")
POLICY_UPDATES = ("ppo", "trpo", "cpo", "pcpo")
PCPO_PROJECTIONS = ("kl", "l2")


def _static(default: Any, help: str) -> Any:
    kind = type(default)
    return dataclasses.field(default=default, metadata={"static": True, "help": help, "type": kind})


def _traced(default: Any, help: str, kind: type | None = None) -> Any:
    kind = kind or type(default)
    return dataclasses.field(
        default=default, metadata={"static": False, "help": help, "type": kind}
    )


def _per_constraint(default: Any, help: str) -> Any:
    """A traced float that takes one value per constraint (a scalar applies to all)."""
    help += "; one value per constraint (a,b,...) or one for all"
    return dataclasses.field(
        default=default,
        metadata={"static": False, "help": help, "type": float, "per_constraint": True},
    )


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything a run needs. Static fields shape the program; traced fields are sweepable."""

    # Static: they set shapes, loop counts or Python branches, so changing one recompiles.
    env: str = _static("cartpole", "registered environment name (see rcpo_jax.envs.names())")
    total_timesteps: int = _static(500_000, "environment steps per member (all envs together)")
    num_envs: int = _static(8, "parallel environments per member")
    num_steps: int = _static(128, "steps per environment in each rollout")
    update_epochs: int = _static(4, "PPO epochs over each rollout")
    num_minibatches: int = _static(4, "minibatches per epoch; must divide num_envs * num_steps")
    hidden_sizes: tuple[int, ...] = _static((64, 64), "hidden layer widths of actor and critic")
    activation: str = _static("tanh", f"hidden activation, one of {ACTIVATIONS}")
    weight_init: str = _static(
        "orthogonal",
        "initial weights of actor and critic: 'orthogonal' = orthogonal kernels (gain sqrt 2; "
        "policy head 0.01, value head 1), zero biases (PureJaxRL, Brax, SB3's default); "
        "'torch' = PyTorch's nn.Linear default, kernels and biases U(-1/sqrt(fan_in), "
        "1/sqrt(fan_in)) (SB3 with ortho_init=False, as the RL Zoo's HalfCheetah)",
    )
    anneal_lr: bool = _static(True, "anneal actor and critic learning rates linearly to 0")
    normalize_observations: bool = _static(False, "running mean/variance observation normalisation")
    normalize_rewards: bool = _static(
        False,
        "scale rewards by the running std of the discounted return (SB3 VecNormalize); "
        "costs are never scaled",
    )
    constraint_estimate: str = _static(
        "episodes",
        "C for the multiplier step: 'episodes' = mean over episodes finished in the rollout of "
        "each episode's per-step average cost (the seed's); 'rollout' = mean cost over all "
        "rollout steps",
    )
    advantage: str = _static(
        "penalized",
        "the policy's advantage: 'penalized' = GAE of r - lambda.c with one critic (RCPO, "
        "Tessler et al.); 'cost_critic' = A_r - sum_i lambda_i A_c,i, a reward critic on r "
        "and a cost critic per constraint on c, each with its own GAE (PPO-Lag, as OmniSafe)",
    )
    normalize_penalty: bool = _static(
        False,
        "divide the policy's advantage by 1 + sum_i lambda_i (OmniSafe's PPO-Lag); PPO's "
        "per-minibatch advantage normalisation cancels a common factor, so this changes "
        "updates only through the 1e-8 of that normalisation",
    )
    policy_update: str = _static(
        "ppo",
        "the policy's update rule: 'ppo' = clipped surrogate over epochs and minibatches; "
        "'trpo' = one trust-region step per rollout (conjugate gradient on Fisher-vector "
        "products, KL-limited line search; TRPO, with advantage='cost_critic' TRPO-Lag); "
        "'cpo' = CPO's step from its dual (Achiam et al. 2017); 'pcpo' = the TRPO step "
        "projected onto the linearised constraint (Yang et al. 2020); 'cpo' and 'pcpo' need "
        "advantage='cost_critic' and one constraint (see docs/algorithms-trust-region.md)",
    )
    cg_iters: int = _static(
        15, "trust region: conjugate-gradient iterations for F^-1 g (OmniSafe cg_iters)"
    )
    line_search_steps: int = _static(
        15,
        "trust region: backtracking fractions tried, backtrack_coeff ** j for j < this "
        "(OmniSafe: 15 in TRPO, 20 in CPO, 200 in PCPO)",
    )
    pcpo_projection: str = _static(
        "kl",
        f"PCPO: the metric of the projection onto the constraint, one of {PCPO_PROJECTIONS} "
        "('kl' = the Fisher metric, OmniSafe's; 'l2' = Euclidean)",
    )
    pid_d_delay: int = _static(
        10,
        "PID Lagrangian: updates over which the derivative term measures the smoothed cost's "
        "rise (OmniSafe pid_d_delay)",
    )
    # Traced: plain numbers inside the compiled program, so a sweep over them compiles once.
    seed: int = _traced(0, "random seed (network init, env resets, sampling)")
    actor_lr: float = _traced(2.5e-4, "actor (policy) Adam learning rate")
    critic_lr: float = _traced(1e-3, "critic (value) Adam learning rate")
    cost_critic_lr: float = _traced(
        1e-3, "cost critic Adam learning rate (advantage='cost_critic' only)"
    )
    lagrange_lr: float | tuple[float, ...] = _per_constraint(
        0.0,
        "multiplier learning rate (RCPO; the PID integral gain K_i, OmniSafe pid_ki); "
        "0 keeps lambda fixed",
    )
    lagrange_init: float | tuple[float, ...] = _per_constraint(
        0.0, "initial Lagrange multiplier lambda (>= 0; OmniSafe lagrangian_multiplier_init)"
    )
    cost_limit: float | tuple[float, ...] | None = _per_constraint(
        None,
        "constraint threshold alpha (per-step average cost): the run aims for C <= alpha; "
        "None = the env's default (cartpole -2.0, halfcheetah 0.25, halfcheetah_velocity 0.025)",
    )
    pid_kp: float | tuple[float, ...] = _per_constraint(
        0.0, "PID Lagrangian proportional gain K_p on the smoothed error (OmniSafe pid_kp)"
    )
    pid_kd: float | tuple[float, ...] = _per_constraint(
        0.0, "PID Lagrangian derivative gain K_d on the smoothed cost's rise (OmniSafe pid_kd)"
    )
    pid_delta_p_ema_alpha: float | tuple[float, ...] = _per_constraint(
        0.95, "PID: EMA factor of the error for the proportional term, in [0, 1) (as OmniSafe)"
    )
    pid_delta_d_ema_alpha: float | tuple[float, ...] = _per_constraint(
        0.95, "PID: EMA factor of the cost for the derivative term, in [0, 1) (as OmniSafe)"
    )
    lagrange_max: float | tuple[float, ...] = _per_constraint(
        math.inf, "cap on lambda, > 0 (inf: none; OmniSafe penalty_max)"
    )
    gamma: float = _traced(0.99, "discount factor, in (0, 1]")
    gae_lambda: float = _traced(0.95, "GAE trace parameter, in [0, 1]")
    clip_eps: float = _traced(0.2, "PPO ratio clipping range (> 0)")
    ent_coef: float = _traced(0.01, "entropy bonus coefficient (>= 0)")
    vf_coef: float = _traced(0.5, "value loss coefficient (>= 0)")
    max_grad_norm: float = _traced(0.5, "global gradient-norm clip over actor and critic (> 0)")
    log_std_init: float = _traced(0.0, "initial log standard deviation of the Gaussian policy")
    target_kl: float = _traced(
        0.01,
        "trust region: the KL radius delta (mean KL over states and, Gaussian, action "
        "dimensions, as OmniSafe's target_kl); > 0",
    )
    cg_damping: float = _traced(
        0.1, "trust region: damping added to the Fisher matrix, >= 0 (OmniSafe cg_damping)"
    )
    backtrack_coeff: float = _traced(
        0.8, "trust region: line-search step decay, in (0, 1) (OmniSafe's decay 0.8)"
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
        return dataclasses.replace(self, **changes)  # through __init__: names checked there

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
        """This config with every traced field at its default: a key for compiled programs."""
        return Config(**{name: getattr(self, name) for name in static_field_names()})

    def static_key(self) -> tuple:
        """The static fields as a hashable key: two configs with the same key share a program."""
        return tuple((name, getattr(self, name)) for name in static_field_names())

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
        """The traced fields as arrays, ready to stack into a sweep.

        Per-constraint fields are scalars for a one-constraint env and `[num_costs]` vectors
        (a scalar broadcast) otherwise.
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
        return HyperParams(**out)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly dict of every field."""
        out = dataclasses.asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """Inverse of to_dict (unknown keys are an error)."""
        check_field_names(data)
        data = dict(data)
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
            raise ValueError(f"preset: must be one of {presets.names()} (got {name!r})")
        return cls(**presets.PRESETS[name]).replace(**changes)

    def member(self, axes: dict[str, Sequence[Any]] | None, index: int) -> Config:
        """The config of sweep member `index` of the (zipped) `axes`; this config without axes."""
        if not axes:
            return self
        return self.replace(**{k: v[index] for k, v in axes.items()})


@struct.dataclass
class HyperParams:
    """The traced hyperparameters of one run; a sweep stacks them along a leading member axis."""

    seed: Any
    actor_lr: Any
    critic_lr: Any
    cost_critic_lr: Any
    lagrange_lr: Any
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
    target_kl: Any
    cg_damping: Any
    backtrack_coeff: Any


def field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config)]


class UnknownFieldError(ValueError, TypeError):
    """A keyword that is not a Config field (also a TypeError, as Python's own would be)."""


_dataclass_init = Config.__init__


def check_field_names(names: Any, options: Sequence[str] = ()) -> None:
    """UnknownFieldError naming the first of `names` that is no Config field (nor option)."""
    unknown = sorted(set(names) - set(field_names()) - set(options))
    if unknown:
        also = f" nor an option ({', '.join(options)})" if options else ""
        raise UnknownFieldError(
            f"{unknown[0]}: not a Config field{also}; fields are {field_names()}"
        )


@functools.wraps(_dataclass_init)
def _checked_init(self, *args: Any, **kwargs: Any) -> None:
    check_field_names(kwargs)
    _dataclass_init(self, *args, **kwargs)


Config.__init__ = _checked_init


def static_field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config) if f.metadata["static"]]


def traced_field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(Config) if not f.metadata["static"]]


def per_constraint_field_names() -> list[str]:
    """Traced fields that take one value per constraint."""
    return [f.name for f in dataclasses.fields(Config) if f.metadata.get("per_constraint")]


def field_help() -> dict[str, str]:
    return {f.name: f.metadata["help"] for f in dataclasses.fields(Config)}


def field_type(name: str) -> type:
    """The Python type of a field's values (int, float, str, bool or tuple)."""
    return {f.name: f.metadata["type"] for f in dataclasses.fields(Config)}[name]


def stack_hyperparams(configs: Sequence[Config]) -> HyperParams:
    """Stack members' hyperparameters along a leading (member) axis."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *[c.hyperparams() for c in configs])


def _fail(name: str, allowed: str, value: Any) -> None:
    raise ValueError(f"{name}: must be {allowed} (got {value!r})")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_positive_int(config: Config, name: str) -> None:
    value = getattr(config, name)
    if not _is_int(value) or value <= 0:
        _fail(name, "a positive integer", value)


def _check_real(config: Config, name: str, low: float, high: float, allowed: str, open_low=False):
    value = getattr(config, name)
    if not _is_real(value):
        _fail(name, f"a finite number, {allowed}", value)
    if value < low or value > high or (open_low and value == low):
        _fail(name, allowed, value)


def _check_per_constraint(
    config: Config, name: str, low: float, high: float, allowed: str, open_low=False, inf=False
):
    """A number, or a tuple of one number per constraint, each in range."""
    value = getattr(config, name)
    k = config.num_costs
    values = value if isinstance(value, tuple) else (value,)
    if isinstance(value, tuple) and len(value) not in (1, k):
        if k == 1:
            _fail(name, f"one number ({config.env!r} has one constraint)", value)
        _fail(name, f"one number or {k} numbers (one per constraint of {config.env!r})", value)
    for v in values:
        ok = _is_real(v) or (inf and isinstance(v, float) and v == math.inf)
        if not ok:
            _fail(name, f"a finite number, {allowed}", value)
        if v < low or v > high or (open_low and v == low):
            _fail(name, allowed, value)


def _validate(config: Config) -> None:
    from rcpo_jax.envs import names as env_names

    if config.env not in env_names():
        raise ValueError(
            f"env: must be one of {env_names()} (got {config.env!r}); an env of your own or "
            "one wrapped with rcpo_jax.envs.from_brax / from_playground / from_gymnax: "
            "register it first with rcpo_jax.envs.register(name, env) (on the command line: "
            "--import the file that does), also before loading a policy saved with it"
        )
    for name in ("total_timesteps", "num_envs", "num_steps", "update_epochs", "num_minibatches"):
        _check_positive_int(config, name)
    if config.batch_size % config.num_minibatches:
        raise ValueError(
            f"num_minibatches: must divide num_envs * num_steps = {config.batch_size} "
            f"(got {config.num_minibatches})"
        )
    if config.total_timesteps < config.batch_size:
        raise ValueError(
            f"total_timesteps: must be at least num_envs * num_steps = {config.batch_size} "
            f"(got {config.total_timesteps})"
        )
    sizes = config.hidden_sizes
    if not isinstance(sizes, tuple) or not sizes or not all(_is_int(s) and s > 0 for s in sizes):
        _fail("hidden_sizes", "a non-empty tuple of positive integers", sizes)
    if config.activation not in ACTIVATIONS:
        _fail("activation", f"one of {ACTIVATIONS}", config.activation)
    if config.weight_init not in WEIGHT_INITS:
        _fail("weight_init", f"one of {WEIGHT_INITS}", config.weight_init)
    if config.advantage not in ADVANTAGES:
        _fail("advantage", f"one of {ADVANTAGES}", config.advantage)
    if config.policy_update not in POLICY_UPDATES:
        _fail("policy_update", f"one of {POLICY_UPDATES}", config.policy_update)
    if config.policy_update in ("cpo", "pcpo"):
        if config.advantage != "cost_critic":
            raise ValueError(
                f"advantage: must be 'cost_critic' with policy_update={config.policy_update!r} "
                f"(its step needs the cost advantage; got {config.advantage!r})"
            )
        if config.num_costs != 1:
            raise ValueError(
                f"policy_update: {config.policy_update!r} handles one constraint, and "
                f"{config.env!r} has {config.num_costs}; use 'trpo' with "
                "advantage='cost_critic' (TRPO-Lag) for several"
            )
    for name in ("cg_iters", "line_search_steps"):
        _check_positive_int(config, name)
    if config.pcpo_projection not in PCPO_PROJECTIONS:
        _fail("pcpo_projection", f"one of {PCPO_PROJECTIONS}", config.pcpo_projection)
    if config.constraint_estimate not in CONSTRAINT_ESTIMATES:
        _fail("constraint_estimate", f"one of {CONSTRAINT_ESTIMATES}", config.constraint_estimate)
    for name in ("anneal_lr", "normalize_observations", "normalize_rewards", "normalize_penalty"):
        if not isinstance(getattr(config, name), bool):
            _fail(name, "True or False", getattr(config, name))
    if not _is_int(config.seed) or not 0 <= config.seed < 2**32:
        _fail("seed", "an integer in [0, 2**32)", config.seed)
    inf = math.inf
    _check_real(config, "actor_lr", 0.0, inf, "> 0", open_low=True)
    _check_real(config, "critic_lr", 0.0, inf, "> 0", open_low=True)
    _check_real(config, "cost_critic_lr", 0.0, inf, "> 0", open_low=True)
    _check_per_constraint(config, "lagrange_lr", 0.0, inf, ">= 0")
    _check_per_constraint(config, "lagrange_init", 0.0, inf, ">= 0")
    if config.cost_limit is not None:
        _check_per_constraint(config, "cost_limit", -inf, inf, "finite or None")
    _check_per_constraint(config, "pid_kp", 0.0, inf, ">= 0")
    _check_per_constraint(config, "pid_kd", 0.0, inf, ">= 0")
    _check_per_constraint(config, "pid_delta_p_ema_alpha", 0.0, 0.999999, "in [0, 1)")
    _check_per_constraint(config, "pid_delta_d_ema_alpha", 0.0, 0.999999, "in [0, 1)")
    _check_per_constraint(config, "lagrange_max", 0.0, inf, "> 0 (inf: no cap)", True, inf=True)
    if not _is_int(config.pid_d_delay) or config.pid_d_delay < 1:
        _fail("pid_d_delay", "a positive integer", config.pid_d_delay)
    _check_real(config, "gamma", 0.0, 1.0, "in (0, 1]", open_low=True)
    _check_real(config, "gae_lambda", 0.0, 1.0, "in [0, 1]")
    _check_real(config, "clip_eps", 0.0, inf, "> 0", open_low=True)
    _check_real(config, "ent_coef", 0.0, inf, ">= 0")
    _check_real(config, "vf_coef", 0.0, inf, ">= 0")
    _check_real(config, "max_grad_norm", 0.0, inf, "> 0", open_low=True)
    _check_real(config, "log_std_init", -inf, inf, "finite")
    _check_real(config, "target_kl", 0.0, inf, "> 0", open_low=True)
    _check_real(config, "cg_damping", 0.0, inf, ">= 0")
    _check_real(config, "backtrack_coeff", 0.0, 0.999999, "in (0, 1)", open_low=True)
