"""Initial weights: Config.weight_init reaches every layer of actor, critic and cost critic.

The reference for 'torch' is PyTorch's documented nn.Linear default (kernel and bias both
U(-k, k) with k = 1 / sqrt(in_features)); for 'orthogonal' the definition itself.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rcpo_jax import Config, acting


def _layers(params):
    """(kernel, bias) of every Dense layer, in order."""
    mlp = params["params"]["MLP_0"]
    return [(np.asarray(mlp[n]["kernel"]), np.asarray(mlp[n]["bias"])) for n in sorted(mlp)]


def _modules(weight_init):
    config = Config(
        env="halfcheetah",
        hidden_sizes=(256, 64),
        activation="relu",
        weight_init=weight_init,
        advantage="cost_critic",
    )
    env = acting.make_env(config)
    actor, critic = acting.make_networks(config, env)
    cost_critic = acting.make_cost_critic(config, env)
    obs = jnp.zeros((env.observation_size,))
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    return [m.init(k, obs) for m, k in zip((actor, critic, cost_critic), keys, strict=True)]


@pytest.mark.timeout(60)
def test_torch_init_is_pytorchs_linear_default_in_every_layer():
    for params in _modules("torch"):
        layers = _layers(params)
        assert [k.shape[0] for k, _ in layers] == [17, 256, 64]
        for kernel, bias in layers:
            bound = 1.0 / math.sqrt(kernel.shape[0])
            for w in (kernel, bias):
                assert np.abs(w).max() <= bound
                # U(-k, k) has std k / sqrt(3); the largest layer's sample pins it within 2%
                if w.size >= 4096:
                    assert abs(w.std() / (bound / math.sqrt(3)) - 1) < 0.02
            assert np.abs(bias).max() > 0.5 * bound  # biases drawn, not zero


@pytest.mark.timeout(60)
def test_orthogonal_init_has_orthogonal_kernels_and_zero_biases():
    actor, critic, _ = _modules("orthogonal")
    for params, out_gain in ((actor, 0.01), (critic, 1.0)):
        layers = _layers(params)
        gains = [math.sqrt(2), math.sqrt(2), out_gain]
        for (kernel, bias), gain in zip(layers, gains, strict=True):
            small = min(kernel.shape)
            gram = kernel.T @ kernel if kernel.shape[0] >= kernel.shape[1] else kernel @ kernel.T
            np.testing.assert_allclose(gram, gain**2 * np.eye(small), atol=1e-4 * max(1, gain**2))
            assert not bias.any()
