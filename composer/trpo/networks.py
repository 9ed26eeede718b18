"""TRPO's networks: a diagonal Gaussian policy (an MLP for the mean and one state-independent
log-std per action dimension, as in the TRPO paper's continuous-control policies) and a
state-value MLP.

Hidden layers use ``TRPOConfig.activation``: tanh by default, common practice for on-policy
methods (Andrychowicz et al. 2021, "What matters in on-policy RL") and faster to learn here,
or ReLU, the paper's Table 4 for its TRPO and PPO baselines. Weights start from
flax's default lecun-normal (not orthogonal: a batched QR under vmap over seeds has
deadlocked XLA:CPU here, see ``composer.networks.BiLSTMEncoder``); the policy's last layer
is scaled down 100x so that the initial mean is ~0 in every state and the initial policy is
close to N(0, exp(init_log_std)^2) everywhere (Andrychowicz et al.'s recommendation).
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp


ACTIVATIONS = {"relu": nn.relu, "tanh": jnp.tanh}


class MLP(nn.Module):
    """Dense layers with ``activation`` (a key of ACTIVATIONS) between them, none after the last."""

    layers: Sequence[int]
    last_scale: float = 1.0  # variance scale of the last layer's initial weights
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x):
        for width in self.layers[:-1]:
            x = ACTIVATIONS[self.activation](nn.Dense(width)(x))
        last = nn.initializers.variance_scaling(self.last_scale, "fan_in", "truncated_normal")
        return nn.Dense(self.layers[-1], kernel_init=last)(x)


class GaussianPolicy(nn.Module):
    """``obs -> (mean, log_std)``, both (..., action_size); log_std is one learned parameter
    vector broadcast over the batch."""

    action_size: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = 0.0
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs):
        mean = MLP(tuple(self.hidden) + (self.action_size,), last_scale=1e-4, activation=self.activation,
                   name="mean")(obs)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_size,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


class ValueFunction(nn.Module):
    """``obs -> V(obs)``, shape (...)."""

    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs):
        return MLP(tuple(self.hidden) + (1,), activation=self.activation, name="value")(obs)[..., 0]
