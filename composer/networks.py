"""Flax modules: MLPs, the tanh-Gaussian head, critics, and the composite policy.

Modules here only map inputs to distribution parameters or values; sampling and
densities live in ``distributions`` and the policies that combine both in ``policies``.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from composer.config import ARCHITECTURES
from composer.distributions import clip_log_std


class MLP(nn.Module):
    layers: Sequence[int]
    activate_last: bool = False

    @nn.compact
    def __call__(self, x):
        for i, width in enumerate(self.layers):
            x = nn.Dense(width)(x)
            if i < len(self.layers) - 1 or self.activate_last:
                x = nn.relu(x)
        return x


class GaussianHead(nn.Module):
    """Hidden ReLU layers, then the mean and clipped log-std of a diagonal Gaussian."""

    action_size: int
    hidden: Sequence[int] = (256, 256)

    @nn.compact
    def __call__(self, x):
        x = MLP(tuple(self.hidden), activate_last=True)(x)
        out = nn.Dense(2 * self.action_size)(x)
        mean, log_std = jnp.split(out, 2, axis=-1)
        return mean, clip_log_std(log_std)


class Critic(nn.Module):
    """``n`` independent Q(s, a) heads, stacked on the first axis."""

    hidden: Sequence[int] = (256, 256)
    n: int = 2

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([obs, action], axis=-1)
        heads = nn.vmap(
            MLP,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=0,
            axis_size=self.n,
        )(tuple(self.hidden) + (1,))
        return heads(x)[..., 0]


class ValueNetwork(nn.Module):
    hidden: Sequence[int] = (256, 256)

    @nn.compact
    def __call__(self, obs):
        return MLP(tuple(self.hidden) + (1,))(obs)[..., 0]


class BiLSTMEncoder(nn.Module):
    """Bidirectional LSTM scanned over the skills' axis.

    Returns the per-skill forward and backward states (B, N, H) and the last state of
    each direction (B, H): the forward pass ends at the last skill, the backward at the
    first.
    """

    units: int = 128

    @nn.compact
    def __call__(self, x):
        # Recurrent kernels start lecun-normal, not flax's orthogonal default: a batched QR
        # under vmap (trials initialised side by side) deadlocked XLA:CPU (jax 0.10, 2 cores).
        cell = lambda name: nn.OptimizedLSTMCell(  # noqa: E731
            self.units, recurrent_kernel_init=nn.initializers.lecun_normal(), name=name
        )
        # The scan over skills is unrolled (the count is small and static): a GPU runs a
        # rolled loop one short iteration at a time, each with its own kernel launches.
        n = x.shape[-2]
        forward = nn.RNN(cell("forward_cell"), unroll=n, name="forward")(x)
        backward = nn.RNN(cell("backward_cell"), reverse=True, keep_order=True, unroll=n, name="backward")(x)
        return forward, backward, forward[:, -1], backward[:, 0]


class CompositeNetwork(nn.Module):
    """The paper's composition model and its three ablations, selected by ``architecture``.

    Inputs: the observation [s_hat, g] (B, S) and one encoding per skill (B, N, E); the
    number of skills N comes from the input. Output: ``{"logits": (B, N)}`` for the
    weighting architectures, ``{"mean", "log_std"}`` (B, A) for those that act directly.

    - attention: BiLSTM encoder, decoder on [s, h^f, h^b], q_i = v^T tanh(W_f h_i^f + W_b h_i^b + W_d h)
    - no_attention: the same encoder and decoder, the decoder outputs the action directly
    - no_brnn: a feed-forward gate on [s] outputs the weights (MCP-like)
    - no_attention_no_brnn: a feed-forward net on [s, skill encodings] outputs the action
    """

    action_size: int
    architecture: str = "attention"
    lstm_units: int = 128
    decoder_layers: Sequence[int] = (128,)
    attention_units: int = 128

    @nn.compact
    def __call__(self, obs, skill_encodings):
        n_skills = skill_encodings.shape[-2]
        decoder = MLP(tuple(self.decoder_layers), activate_last=True, name="decoder")
        if self.architecture in ("attention", "no_attention"):
            per_f, per_b, last_f, last_b = BiLSTMEncoder(self.lstm_units, name="encoder")(skill_encodings)
            h = decoder(jnp.concatenate([obs, last_f, last_b], axis=-1))
            if self.architecture == "no_attention":
                return self._gaussian(h)
            dense = lambda name: nn.Dense(self.attention_units, use_bias=False, name=name)  # noqa: E731
            scores = jnp.tanh(dense("W_f")(per_f) + dense("W_b")(per_b) + dense("W_d")(h)[:, None, :])
            return {"logits": nn.Dense(1, use_bias=False, name="W")(scores)[..., 0]}
        if self.architecture == "no_brnn":
            return {"logits": nn.Dense(n_skills, name="gate")(decoder(obs))}
        if self.architecture == "no_attention_no_brnn":
            flat = skill_encodings.reshape(skill_encodings.shape[:-2] + (-1,))
            return self._gaussian(decoder(jnp.concatenate([obs, flat], axis=-1)))
        raise ValueError(f"unknown architecture {self.architecture!r}; known: {', '.join(ARCHITECTURES)}")

    def _gaussian(self, h):
        mean, log_std = jnp.split(nn.Dense(2 * self.action_size, name="action")(h), 2, axis=-1)
        return {"mean": mean, "log_std": clip_log_std(log_std)}


def flatten_batch(x: jax.Array, event_dims: int):
    """Reshapes to (B, *event) and returns the function that restores the batch shape."""
    batch_shape = x.shape[: x.ndim - event_dims]
    flat = x.reshape((-1,) + x.shape[x.ndim - event_dims :])
    return flat, lambda y: y.reshape(batch_shape + y.shape[1:])
