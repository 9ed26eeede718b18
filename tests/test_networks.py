"""Shapes and dtypes of the Flax modules, for each composite architecture and skill count."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer.config import ARCHITECTURES, WEIGHTED_ARCHITECTURES
from composer.distributions import LOG_STD_MAX, LOG_STD_MIN
from composer.networks import MLP, CompositeNetwork, Critic, GaussianHead, ValueNetwork, flatten_batch

BATCH, OBS, ACT = 5, 6, 2


def _obs(key=0, scale=1.0):
    return scale * jax.random.normal(jax.random.key(key), (BATCH, OBS))


def test_gaussian_head_shapes_and_clipping():
    net = GaussianHead(action_size=ACT, hidden=(16, 16))
    params = net.init(jax.random.key(0), _obs())
    mean, log_std = net.apply(params, _obs())
    assert mean.shape == (BATCH, ACT) and log_std.shape == (BATCH, ACT)
    assert mean.dtype == jnp.float32 and log_std.dtype == jnp.float32
    # huge inputs drive the raw log-std far outside the range: it is clipped to [-20, 2]
    big = jax.random.normal(jax.random.key(1), (256, OBS)) * 1e6
    _, log_std = net.apply(params, big)
    assert float(log_std.min()) == LOG_STD_MIN == -20.0
    assert float(log_std.max()) == LOG_STD_MAX == 2.0


def test_critic_two_heads_stacked_on_axis_0():
    net = Critic(hidden=(16, 16), n=2)
    action = jnp.ones((BATCH, ACT))
    params = net.init(jax.random.key(0), _obs(), action)
    q = net.apply(params, _obs(), action)
    assert q.shape == (2, BATCH) and q.dtype == jnp.float32
    assert not np.allclose(q[0], q[1]), "the two heads must be initialised independently"
    # a leading batch of any rank
    q3 = net.apply(params, jnp.zeros((3, 4, OBS)), jnp.zeros((3, 4, ACT)))
    assert q3.shape == (2, 3, 4)


def test_value_network():
    net = ValueNetwork(hidden=(16, 16))
    params = net.init(jax.random.key(0), _obs())
    v = net.apply(params, _obs())
    assert v.shape == (BATCH,) and v.dtype == jnp.float32


def test_mlp_last_layer_linear():
    net = MLP((8, 3))
    params = net.init(jax.random.key(0), _obs())
    out = net.apply(params, _obs(scale=10.0))
    assert out.shape == (BATCH, 3)
    assert float(out.min()) < 0.0  # no ReLU after the last layer
    out = MLP((8, 3), activate_last=True).apply(params, _obs(scale=10.0))
    assert float(out.min()) >= 0.0


@pytest.mark.parametrize("n_skills", [2, 3, 5])
@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_composite_network_shapes(architecture, n_skills):
    net = CompositeNetwork(action_size=ACT, architecture=architecture, lstm_units=8, decoder_layers=(16,),
                           attention_units=8)
    enc = jax.random.normal(jax.random.key(2), (BATCH, n_skills, 2 * ACT))

    def run(key, obs, enc):  # eager: cheaper on CPU than a jit per combination
        params = net.init(key, obs, enc)
        return params, net.apply(params, obs, enc)

    params, out = run(jax.random.key(0), _obs(), enc)
    if architecture in WEIGHTED_ARCHITECTURES:
        assert set(out) == {"logits"}
        assert out["logits"].shape == (BATCH, n_skills) and out["logits"].dtype == jnp.float32
    else:
        assert set(out) == {"mean", "log_std"}
        for v in out.values():
            assert v.shape == (BATCH, ACT) and v.dtype == jnp.float32
        assert jnp.all(out["log_std"] >= LOG_STD_MIN) and jnp.all(out["log_std"] <= LOG_STD_MAX)
    assert all(x.dtype == jnp.float32 for x in jax.tree.leaves(params))
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(out))
    if architecture in ("attention", "no_attention"):
        # two 8-wide LSTM directions; the decoder reads [obs, last forward, last backward]
        enc_params = params["params"]["encoder"]
        assert enc_params["recurrent_kernel"].shape == (2, 8, 4 * 8)
        assert enc_params["input_kernel"].shape == (2 * ACT, 2, 4 * 8)
        assert params["params"]["decoder"]["Dense_0"]["kernel"].shape == (OBS + 16, 16)


# Each architecture's parameters by name and shape (lstm 8, decoder 16, attention 8, 3 skills
# of 2 x ACT): checkpoints and the tests that read parameters by name rely on these.
H, D, U, N, E = 8, 16, 8, 3, 2 * ACT
ENCODER = {"input_kernel": (E, 2, 4 * H), "recurrent_kernel": (2, H, 4 * H), "bias": (2, 4 * H)}
PARAMETERS = {
    "attention": {"encoder": ENCODER, "decoder": {"Dense_0": {"kernel": (OBS + 2 * H, D), "bias": (D,)}},
                  "W_f": {"kernel": (H, U)}, "W_b": {"kernel": (H, U)}, "W_d": {"kernel": (D, U)},
                  "W": {"kernel": (U, 1)}},
    "no_attention": {"encoder": ENCODER, "decoder": {"Dense_0": {"kernel": (OBS + 2 * H, D), "bias": (D,)}},
                     "action": {"kernel": (D, 2 * ACT), "bias": (2 * ACT,)}},
    "no_brnn": {"decoder": {"Dense_0": {"kernel": (OBS, D), "bias": (D,)}}, "gate": {"kernel": (D, N), "bias": (N,)}},
    "no_attention_no_brnn": {"decoder": {"Dense_0": {"kernel": (OBS + N * E, D), "bias": (D,)}},
                             "action": {"kernel": (D, 2 * ACT), "bias": (2 * ACT,)}},
}


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_composite_network_parameters_and_its_two_halves(architecture):
    """The parameter tree by name and shape; ``decide(obs, encode_skills(enc))`` is the network,
    and the context ``encode_skills`` returns keeps the batch as its first axis."""
    net = CompositeNetwork(action_size=ACT, architecture=architecture, lstm_units=H, decoder_layers=(D,),
                           attention_units=U)
    enc = jax.random.normal(jax.random.key(4), (BATCH, N, E))
    params = net.init(jax.random.key(0), _obs(), enc)
    assert jax.tree.map(np.shape, params) == {"params": PARAMETERS[architecture]}
    context = net.apply(params, enc, method=CompositeNetwork.encode_skills)
    assert all(x.shape[0] == BATCH for x in jax.tree.leaves(context))
    halves = net.apply(params, _obs(1), context, method=CompositeNetwork.decide)
    jax.tree.map(np.testing.assert_array_equal, halves, net.apply(params, _obs(1), enc))


def test_composite_network_unknown_architecture():
    net = CompositeNetwork(action_size=ACT, architecture="transformer")
    with pytest.raises(ValueError, match="attention"):
        net.init(jax.random.key(0), _obs(), jnp.zeros((BATCH, 3, 4)))


def test_attention_logits_depend_on_skill_order():
    """The attention weights read each skill through the BiLSTM: permuting the skills permutes
    the inputs, and the logits are not simply permuted copies (the encoder sees context)."""
    net = CompositeNetwork(action_size=ACT, architecture="attention", lstm_units=8, decoder_layers=(16,),
                           attention_units=8)
    enc = jax.random.normal(jax.random.key(3), (BATCH, 3, 2 * ACT))
    params = net.init(jax.random.key(0), _obs(), enc)
    logits = net.apply(params, _obs(), enc)["logits"]
    flipped = net.apply(params, _obs(), enc[:, ::-1])["logits"]
    assert logits.shape == flipped.shape == (BATCH, 3)
    assert not np.allclose(logits, flipped[:, ::-1], atol=1e-6)


def test_flatten_batch():
    x = jnp.zeros((2, 3, 4, 5))
    flat, restore = flatten_batch(x, 2)
    assert flat.shape == (6, 4, 5)
    assert restore(jnp.zeros((6, 7))).shape == (2, 3, 7)
    flat, restore = flatten_batch(jnp.zeros((5,)), 1)
    assert flat.shape == (1, 5) and restore(jnp.zeros((1, 2))).shape == (2,)
