"""The fused BiLSTMEncoder against plain per-direction LSTM loops and flax's own cell."""

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer.networks import BiLSTMEncoder

B, E, H = 5, 6, 8


def _params(n, key=0):
    return BiLSTMEncoder(H).init(jax.random.key(key), jnp.zeros((B, n, E)))


def _randomize(params, key=1):
    """Nonzero biases too, so a misplaced bias would show (the init zeros them)."""
    leaves, tree = jax.tree.flatten(params)
    keys = jax.random.split(jax.random.key(key), len(leaves))
    return jax.tree.unflatten(tree, [0.5 * jax.random.normal(k, x.shape) for k, x in zip(keys, leaves)])


def _lstm(xs, w_in, w_h, b):
    """One direction over xs (B, T, E) in reading order, zero carry; returns (B, T, H)."""
    c = h = jnp.zeros((xs.shape[0], w_h.shape[0]))
    out = []
    for t in range(xs.shape[1]):
        z = xs[:, t] @ w_in + h @ w_h + b
        i, f, g, o = jnp.split(z, 4, axis=-1)
        c = jax.nn.sigmoid(f) * c + jax.nn.sigmoid(i) * jnp.tanh(g)
        h = jax.nn.sigmoid(o) * jnp.tanh(c)
        out.append(h)
    return jnp.stack(out, axis=1)


def _reference(params, x):
    p = params["params"]
    direction = lambda d, xs: _lstm(xs, p["input_kernel"][:, d], p["recurrent_kernel"][d], p["bias"][d])  # noqa: E731
    forward = direction(0, x)
    backward = direction(1, x[:, ::-1])[:, ::-1]
    return forward, backward, forward[:, -1], backward[:, 0]


def _close(a, b):
    jax.tree.map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-5, atol=1e-5), a, b)


def test_param_shapes_and_init():
    p = _params(3)["params"]
    assert {k: v.shape for k, v in p.items()} == {
        "input_kernel": (E, 2, 4 * H),
        "recurrent_kernel": (2, H, 4 * H),
        "bias": (2, 4 * H),
    }
    assert all(v.dtype == jnp.float32 for v in p.values())
    assert float(jnp.abs(p["bias"]).max()) == 0.0
    # lecun fan-in per direction: the two directions start different, not tied
    assert not np.allclose(p["recurrent_kernel"][0], p["recurrent_kernel"][1])


@pytest.mark.parametrize("n", [1, 2, 4])
def test_matches_reference_jit(n):
    params = _randomize(_params(n))
    x = jax.random.normal(jax.random.key(2), (B, n, E))
    out = jax.jit(BiLSTMEncoder(H).apply)(params, x)
    assert [o.shape for o in out] == [(B, n, H), (B, n, H), (B, H), (B, H)]
    _close(out, _reference(params, x))


@pytest.mark.parametrize("n", [1, 2, 4])
def test_matches_reference_vmap(n):
    params = _randomize(_params(n))
    x = jax.random.normal(jax.random.key(3), (3, B, n, E))
    out = jax.jit(jax.vmap(BiLSTMEncoder(H).apply, in_axes=(None, 0)))(params, x)
    assert [o.shape for o in out] == [(3, B, n, H), (3, B, n, H), (3, B, H), (3, B, H)]
    _close(out, jax.vmap(_reference, in_axes=(None, 0))(params, x))


def test_matches_flax_lstm_cells():
    """Cross-check the gate order and math against flax's OptimizedLSTMCell run by nn.RNN."""
    n = 3
    params = _randomize(_params(n))
    p = params["params"]
    x = jax.random.normal(jax.random.key(4), (B, n, E))

    def cell_params(d):
        k_in = jnp.split(p["input_kernel"][:, d], 4, axis=-1)
        k_h = jnp.split(p["recurrent_kernel"][d], 4, axis=-1)
        b = jnp.split(p["bias"][d], 4, axis=-1)
        cell = {f"i{g}": {"kernel": k_in[j]} for j, g in enumerate("ifgo")}
        cell.update({f"h{g}": {"kernel": k_h[j], "bias": b[j]} for j, g in enumerate("ifgo")})
        return {"params": {"cell": cell}}

    forward = nn.RNN(nn.OptimizedLSTMCell(H)).apply(cell_params(0), x)
    backward = nn.RNN(nn.OptimizedLSTMCell(H), reverse=True, keep_order=True).apply(cell_params(1), x)
    _close(BiLSTMEncoder(H).apply(params, x), (forward, backward, forward[:, -1], backward[:, 0]))


def test_backward_direction_reads_in_reverse():
    n = 4
    params = _randomize(_params(n))
    x = jax.random.normal(jax.random.key(5), (B, n, E))
    x2 = x.at[:, -1].add(1.0)
    apply = jax.jit(BiLSTMEncoder(H).apply)
    f1, b1, lf1, lb1 = apply(params, x)
    f2, b2, lf2, lb2 = apply(params, x2)
    np.testing.assert_array_equal(f1[:, :-1], f2[:, :-1])  # forward states before the last skill
    assert float(jnp.abs(lf1 - lf2).min()) > 0  # forward ends on the last skill
    assert float(jnp.abs(b1[:, 0] - b2[:, 0]).min()) > 0  # backward's last state has read it
    assert float(jnp.abs(b1 - b2).min()) > 0  # every backward state has (it reads it first)
    np.testing.assert_array_equal(lb1, b1[:, 0])
    # and symmetrically: the first skill only reaches backward[:, 0]
    x3 = x.at[:, 0].add(1.0)
    _, b3, _, _ = apply(params, x3)
    np.testing.assert_array_equal(b1[:, 1:], b3[:, 1:])


def test_gradients_reach_every_param():
    n = 3
    params = _randomize(_params(n))
    x = jax.random.normal(jax.random.key(6), (B, n, E))

    def loss(p):
        f, b, lf, lb = BiLSTMEncoder(H).apply(p, x)
        return jnp.sum(jnp.sin(f)) + jnp.sum(b**2) + jnp.sum(lf * lb)

    grads = jax.jit(jax.grad(loss))(params)["params"]
    assert set(grads) == {"input_kernel", "recurrent_kernel", "bias"}
    for name, g in grads.items():
        assert bool(jnp.all(jnp.isfinite(g))), name
        assert float(jnp.abs(g).max()) > 0, name
    # each direction's slice gets its own gradient
    for name in ("recurrent_kernel", "bias"):
        assert float(jnp.abs(grads[name][0]).max()) > 0 and float(jnp.abs(grads[name][1]).max()) > 0, name
    assert float(jnp.abs(grads["input_kernel"][:, 0]).max()) > 0
    assert float(jnp.abs(grads["input_kernel"][:, 1]).max()) > 0
