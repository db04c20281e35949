"""rcpo_jax: PPO under a constraint with Reward Constrained Policy Optimization, in pure JAX."""

from rcpo_jax import _cache, envs
from rcpo_jax.config import Config, HyperParams
from rcpo_jax.evaluate import evaluate, make_policy
from rcpo_jax.plotting import plot
from rcpo_jax.policy_io import Policy, load
from rcpo_jax.render import render
from rcpo_jax.rundir import load_run
from rcpo_jax.runner import DivergenceError, Result, sweep, train
from rcpo_jax.train import make_program, make_train

__version__ = "0.1.0"

compilation_cache_dir = _cache.enable()

__all__ = [
    "Config",
    "DivergenceError",
    "HyperParams",
    "Policy",
    "Result",
    "envs",
    "evaluate",
    "load",
    "load_run",
    "make_policy",
    "make_program",
    "make_train",
    "plot",
    "render",
    "sweep",
    "train",
]
