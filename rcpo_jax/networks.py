"""Actor and critic MLPs, and the two policy heads (categorical, diagonal Gaussian)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

_ACTIVATIONS = {
    "tanh": nn.tanh,
    "relu": nn.relu,
    "gelu": nn.gelu,
    "silu": nn.silu,
    "elu": nn.elu,
}


def _torch_uniform(fan_in: int):
    """PyTorch's nn.Linear default for kernels and biases: U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    bound = 1.0 / math.sqrt(fan_in)

    def init(key, shape, dtype=jnp.float32):
        return jax.random.uniform(key, shape, dtype, -bound, bound)

    return init


def _dense(width: int, fan_in: int, init: str, gain: float) -> nn.Dense:
    """One layer with the config's initialisation (`gain` is the orthogonal kernel's)."""
    if init == "torch":
        return nn.Dense(width, kernel_init=_torch_uniform(fan_in), bias_init=_torch_uniform(fan_in))
    return nn.Dense(width, kernel_init=nn.initializers.orthogonal(gain))


class MLP(nn.Module):
    """Dense layers, then a linear output of `out_size`.

    `weight_init` is Config.weight_init: 'orthogonal' (hidden gain sqrt 2, output gain
    `out_scale`, zero biases) or 'torch' (PyTorch's nn.Linear default; `out_scale` unused).
    """

    hidden_sizes: Sequence[int]
    activation: str
    out_size: int
    out_scale: float
    weight_init: str = "orthogonal"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = _ACTIVATIONS[self.activation]
        for width in self.hidden_sizes:
            x = act(_dense(width, x.shape[-1], self.weight_init, math.sqrt(2))(x))
        return _dense(self.out_size, x.shape[-1], self.weight_init, self.out_scale)(x)


class Actor(nn.Module):
    """Policy network: logits `[..., A]` when discrete, else (mean `[..., A]`, log_std `[A]`)."""

    hidden_sizes: Sequence[int]
    activation: str
    action_size: int
    discrete: bool
    weight_init: str = "orthogonal"

    @nn.compact
    def __call__(self, obs: jax.Array):
        out = MLP(self.hidden_sizes, self.activation, self.action_size, 0.01, self.weight_init)(obs)
        if self.discrete:
            return out
        # State-independent log-std; train.py sets its initial value from log_std_init.
        log_std = self.param("log_std", nn.initializers.zeros, (self.action_size,))
        return out, log_std


class Critic(nn.Module):
    """Value network: `[..., obs]` -> `[..., *value_shape]` (`[...]` by default).

    A cost critic has `value_shape = env.cost_shape`: one head per constraint.
    """

    hidden_sizes: Sequence[int]
    activation: str
    value_shape: tuple[int, ...] = ()
    weight_init: str = "orthogonal"

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        size = math.prod(self.value_shape)
        out = MLP(self.hidden_sizes, self.activation, size, 1.0, self.weight_init)(obs)
        return out.reshape(out.shape[:-1] + self.value_shape)


def sample(key: jax.Array, dist, discrete: bool) -> jax.Array:
    """Draw an action from the policy's output."""
    if discrete:
        return jax.random.categorical(key, dist)
    mean, log_std = dist
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)


def mode(dist, discrete: bool) -> jax.Array:
    """The most likely action (for deterministic evaluation)."""
    if discrete:
        return jnp.argmax(dist, axis=-1)
    return dist[0]


def log_prob(dist, action: jax.Array, discrete: bool) -> jax.Array:
    """Log-density of `action` under the policy output."""
    if discrete:
        logp = jax.nn.log_softmax(dist)
        return jnp.take_along_axis(logp, action[..., None].astype(jnp.int32), axis=-1)[..., 0]
    mean, log_std = dist
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi), axis=-1)


def entropy(dist, discrete: bool) -> jax.Array:
    """Entropy of the policy output."""
    if discrete:
        logp = jax.nn.log_softmax(dist)
        return -jnp.sum(jnp.exp(logp) * logp, axis=-1)
    mean, log_std = dist
    per_dim = 0.5 + 0.5 * math.log(2 * math.pi) + log_std
    return jnp.broadcast_to(jnp.sum(per_dim), mean.shape[:-1])


def kl_divergence(p, q, discrete: bool) -> jax.Array:
    """`KL(p || q)` per sample between two policy outputs (summed over a Gaussian's dims).

    A Gaussian's log-std may be shared `[A]` or per sample `[..., A]`.
    """
    if discrete:
        logp, logq = jax.nn.log_softmax(p), jax.nn.log_softmax(q)
        return jnp.sum(jnp.exp(logp) * (logp - logq), axis=-1)
    (mean_p, log_std_p), (mean_q, log_std_q) = p, q
    var_ratio = jnp.exp(2.0 * (log_std_p - log_std_q))
    shift = (mean_p - mean_q) * jnp.exp(-log_std_q)
    return jnp.sum(log_std_q - log_std_p + 0.5 * (var_ratio + shift**2) - 0.5, axis=-1)


def per_sample(dist, discrete: bool):
    """A policy output with a Gaussian's shared log-std broadcast to one row per sample."""
    if discrete:
        return dist
    mean, log_std = dist
    return mean, jnp.broadcast_to(log_std, mean.shape)
