"""Flax modules: MLPs, the tanh-Gaussian head, critics, and the composite policy.

Modules here only map inputs to distribution parameters or values; sampling and
densities live in ``distributions`` and the policies that combine both in ``policies``.
"""

from __future__ import annotations

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from composer.config import ARCHITECTURES
from composer.distributions import clip_log_std


def polyak(target, online, tau: float):
    """Target parameters moved a fraction ``tau`` towards the online ones."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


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
    """Bidirectional LSTM over the skills' axis, both directions fused into one module.

    Input x: (B, N, E), N skills (static). Returns ``(forward, backward, last_forward,
    last_backward)``: the per-skill states (B, N, H) of each direction, where
    ``forward[:, i]`` has read skills 0..i and ``backward[:, i]`` skills N-1..i, and the
    last state of each direction (B, H): ``forward[:, -1]`` and ``backward[:, 0]``.

    Each direction is a standard LSTM (as flax's ``LSTMCell``): gates
    ``z = x W_in + h W_h + b`` split as (i, f, g, o), ``c' = sig(f) c + sig(i) tanh(g)``,
    ``h' = sig(o) tanh(c')``, zero initial carry. Params: ``input_kernel`` (E, 2, 4H),
    ``recurrent_kernel`` (2, H, 4H), ``bias`` (2, 4H); index 0 is the forward direction,
    1 the backward one, and the last axis holds the gates in order i, f, g, o.
    """

    units: int = 128

    @nn.compact
    def __call__(self, x):
        # Fused for speed on a GPU, where the encoder (and its backward pass) was a long
        # chain of small kernel launches: one matmul projects every skill for both
        # directions, then each unrolled step advances both directions (forward on skill
        # t, backward on skill N-1-t) with one batched matmul, so half the sequential
        # steps of two separate passes and a fraction of the kernel launches.
        # Recurrent kernels start lecun-normal, not orthogonal: a batched QR under vmap
        # (trials initialised side by side) deadlocked XLA:CPU (jax 0.10, 2 cores). The
        # direction axis is a batch axis for the fan-in, so each direction's kernel is
        # scaled as one cell's would be (std 1/sqrt(E) and 1/sqrt(H)).
        batch, n, features = x.shape
        hidden = self.units
        w_in = self.param(
            "input_kernel",
            nn.initializers.lecun_normal(in_axis=0, out_axis=-1, batch_axis=1),
            (features, 2, 4 * hidden),
        )
        w_h = self.param(
            "recurrent_kernel",
            nn.initializers.lecun_normal(in_axis=-2, out_axis=-1, batch_axis=0),
            (2, hidden, 4 * hidden),
        )
        bias = self.param("bias", nn.initializers.zeros_init(), (2, 4 * hidden))
        # (B*N, E) @ (E, 2*4H), bias folded in once: (B, N, 2, 4H).
        proj = (x.reshape(batch * n, features) @ w_in.reshape(features, 8 * hidden) + bias.reshape(-1)).reshape(
            batch, n, 2, 4 * hidden
        )
        # Step t reads skill t forward and skill N-1-t backward: (N, 2, B, 4H).
        steps = jnp.stack([proj[:, :, 0], proj[:, ::-1, 1]], axis=0).transpose(2, 0, 1, 3)
        hs = []
        h = c = None
        for t in range(n):
            z = steps[t] if t == 0 else steps[t] + jnp.einsum("dbh,dhk->dbk", h, w_h)
            i, f, g, o = jnp.split(z, 4, axis=-1)
            ig = jax.nn.sigmoid(i) * jnp.tanh(g)
            # zero initial carry: the first step has no recurrent term and c = i * g
            c = ig if t == 0 else jax.nn.sigmoid(f) * c + ig
            h = jax.nn.sigmoid(o) * jnp.tanh(c)
            hs.append(h)
        states = jnp.stack(hs, axis=2)  # (2, B, N, H); the backward row in step order
        forward, backward = states[0], states[1, :, ::-1]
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

    ``__call__(obs, encodings) = decide(obs, encode_skills(encodings))``, split where the
    goal enters: ``encode_skills`` reads only the skills' encodings, so one context serves
    every goal pursued from a state (HIRO's off-policy correction scores many candidate
    goals per state), and ``decide`` does the rest. Apply either alone with
    ``net.apply(params, ..., method=CompositeNetwork.encode_skills)`` (or ``.decide``).
    """

    action_size: int
    architecture: str = "attention"
    lstm_units: int = 128
    decoder_layers: Sequence[int] = (128,)
    attention_units: int = 128

    def setup(self):
        # encode_skills's submodules, declared here so that either half can be applied alone
        # with the same parameters. decide is the (one) compact method and declares its own
        # where it uses them: the gate's width is the number of skills, known only from an input.
        if self.architecture not in ARCHITECTURES:
            raise ValueError(f"unknown architecture {self.architecture!r}; known: {', '.join(ARCHITECTURES)}")
        if self.architecture in ("attention", "no_attention"):
            self.encoder = BiLSTMEncoder(self.lstm_units)
        if self.architecture == "attention":
            self.W_f = self._score_projection()
            self.W_b = self._score_projection()

    def __call__(self, obs, skill_encodings):
        return self.decide(obs, self.encode_skills(skill_encodings))

    def encode_skills(self, skill_encodings):
        """The part that does not read the observation, (B, ...) arrays by name: the encoder's
        last states [h^f, h^b] ("last", B x 2H) and, for attention, W_f h_i^f + W_b h_i^b
        ("per_skill", B x N x U); the flattened encodings ("flat") without the encoder; for
        no_brnn, which reads no encoding, a zero-width (B, N, 0) "skills" that only carries N."""
        if self.architecture in ("attention", "no_attention"):
            per_f, per_b, last_f, last_b = self.encoder(skill_encodings)
            context = {"last": jnp.concatenate([last_f, last_b], axis=-1)}
            if self.architecture == "attention":
                context["per_skill"] = self.W_f(per_f) + self.W_b(per_b)
            return context
        if self.architecture == "no_brnn":
            return {"skills": skill_encodings[..., :0]}
        return {"flat": skill_encodings.reshape(skill_encodings.shape[:-2] + (-1,))}

    @nn.compact
    def decide(self, obs, context):
        """The output from the observation and ``encode_skills``'s context."""
        decoder = MLP(tuple(self.decoder_layers), activate_last=True, name="decoder")
        if self.architecture in ("attention", "no_attention"):
            h = decoder(jnp.concatenate([obs, context["last"]], axis=-1))
            if self.architecture == "no_attention":
                return self._gaussian(h)
            scores = jnp.tanh(context["per_skill"] + self._score_projection(name="W_d")(h)[:, None, :])
            return {"logits": nn.Dense(1, use_bias=False, name="W")(scores)[..., 0]}
        if self.architecture == "no_brnn":
            return {"logits": nn.Dense(context["skills"].shape[-2], name="gate")(decoder(obs))}
        return self._gaussian(decoder(jnp.concatenate([obs, context["flat"]], axis=-1)))

    def _score_projection(self, name=None):
        return nn.Dense(self.attention_units, use_bias=False, name=name)

    def _gaussian(self, h):
        mean, log_std = jnp.split(nn.Dense(2 * self.action_size, name="action")(h), 2, axis=-1)
        return {"mean": mean, "log_std": clip_log_std(log_std)}


def flatten_batch(x: jax.Array, event_dims: int):
    """Reshapes to (B, *event) and returns the function that restores the batch shape."""
    batch_shape = x.shape[: x.ndim - event_dims]
    # the size spelled out, not -1: a zero-width event (no_brnn's context) leaves -1 undefined
    flat = x.reshape((math.prod(batch_shape),) + x.shape[x.ndim - event_dims :])
    return flat, lambda y: y.reshape(batch_shape + y.shape[1:])
