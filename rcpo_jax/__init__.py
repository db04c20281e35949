"""rcpo_jax: PPO under a constraint with Reward Constrained Policy Optimization, in pure JAX."""

from rcpo_jax import envs
from rcpo_jax.config import Config, HyperParams
from rcpo_jax.evaluate import evaluate, make_policy
from rcpo_jax.runner import Result, sweep, train
from rcpo_jax.train import make_program, make_train

__version__ = "0.1.0"

__all__ = [
    "Config",
    "HyperParams",
    "Result",
    "envs",
    "evaluate",
    "make_policy",
    "make_program",
    "make_train",
    "sweep",
    "train",
]
