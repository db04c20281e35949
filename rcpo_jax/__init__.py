"""rcpo_jax: PPO under a constraint with Reward Constrained Policy Optimization, in pure JAX.

Importing the package changes nothing in JAX's configuration: the persistent compilation
cache is turned on by the first `train` or `sweep` (see `enable_compilation_cache`).
"""

from rcpo_jax import envs
from rcpo_jax.algorithms import ALGORITHMS
from rcpo_jax.compiling import enable_compilation_cache
from rcpo_jax.config import Config, HyperParams
from rcpo_jax.evaluation import evaluate, make_policy
from rcpo_jax.lambda_profile import LambdaProfile, profile
from rcpo_jax.plotting import plot
from rcpo_jax.policy_io import Policy, load
from rcpo_jax.program import make_program, make_train
from rcpo_jax.rendering import render
from rcpo_jax.result import Result, load_run
from rcpo_jax.runner import DivergenceError, RunOptions, grid, sweep, train

__version__ = "0.1.0"

__all__ = [
    "ALGORITHMS",
    "Config",
    "DivergenceError",
    "HyperParams",
    "LambdaProfile",
    "Policy",
    "Result",
    "RunOptions",
    "enable_compilation_cache",
    "envs",
    "evaluate",
    "grid",
    "load",
    "load_run",
    "make_policy",
    "make_program",
    "make_train",
    "plot",
    "profile",
    "render",
    "sweep",
    "train",
]
