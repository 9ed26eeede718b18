"""The device replay buffer: insert, wrap-around, sampling, and batching over seeds."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import replay
from composer.types import Transition

OBS, ACT = 3, 2


def example():
    return Transition(jnp.zeros(OBS), jnp.zeros(ACT), jnp.zeros(()), jnp.zeros(()), jnp.zeros(OBS))


def batch(start: int, n: int) -> Transition:
    """n transitions whose every field carries its index start..start+n-1."""
    ids = jnp.arange(start, start + n, dtype=jnp.float32)
    return Transition(
        jnp.tile(ids[:, None], (1, OBS)), jnp.tile(ids[:, None], (1, ACT)), ids, ids, jnp.tile(ids[:, None], (1, OBS)) + 0.5
    )


def test_init():
    buf = replay.init(example(), 5)
    assert replay.capacity(buf) == 5
    assert buf.data.obs.shape == (5, OBS) and buf.data.action.shape == (5, ACT) and buf.data.reward.shape == (5,)
    assert buf.data.obs.dtype == jnp.float32
    assert int(buf.position) == 0 and int(buf.size) == 0
    assert replay.nbytes(buf) == 5 * (OBS + ACT + 1 + 1 + OBS) * 4
    with pytest.raises(ValueError, match="positive"):
        replay.init(example(), 0)


def test_insert_and_wrap_around_overwrites_oldest():
    buf = replay.init(example(), 5)
    buf = replay.insert(buf, batch(0, 3))
    assert int(buf.position) == 3 and int(buf.size) == 3
    np.testing.assert_array_equal(buf.data.reward, [0, 1, 2, 0, 0])
    buf = replay.insert(buf, batch(3, 4))  # 3, 4 fill the end, 5, 6 overwrite 0, 1
    assert int(buf.position) == 2 and int(buf.size) == 5
    np.testing.assert_array_equal(buf.data.reward, [5, 6, 2, 3, 4])
    np.testing.assert_array_equal(buf.data.obs[:, 0], [5, 6, 2, 3, 4])
    np.testing.assert_array_equal(buf.data.next_obs[:, 1], [5.5, 6.5, 2.5, 3.5, 4.5])
    buf = replay.insert(buf, batch(7, 5))  # exactly one capacity: everything replaced, position unchanged
    assert int(buf.position) == 2 and int(buf.size) == 5
    np.testing.assert_array_equal(buf.data.reward, [10, 11, 7, 8, 9])


def test_insert_more_than_capacity_raises():
    buf = replay.init(example(), 5)
    with pytest.raises(ValueError, match="capacity 5"):
        replay.insert(buf, batch(0, 6))


def test_sample_only_returns_filled_slots():
    buf = replay.insert(replay.init(example(), 100), batch(10, 7))
    out = replay.sample(buf, jax.random.key(0), 2000)
    assert out.obs.shape == (2000, OBS) and out.reward.shape == (2000,)
    ids = set(np.asarray(out.reward).tolist())
    assert ids == set(range(10, 17))  # only filled slots, and all of them
    # the fields of one sampled item belong together
    np.testing.assert_array_equal(out.obs[:, 0], out.reward)
    np.testing.assert_array_equal(out.next_obs[:, 0], out.reward + 0.5)


def test_jit():
    insert = jax.jit(replay.insert)
    sample = jax.jit(replay.sample, static_argnums=2)
    buf = replay.init(example(), 4)
    buf = insert(buf, batch(0, 3))
    buf = insert(buf, batch(3, 3))
    assert int(buf.position) == 2 and int(buf.size) == 4
    np.testing.assert_array_equal(buf.data.reward, [4, 5, 2, 3])
    out = sample(buf, jax.random.key(1), 64)
    assert set(np.asarray(out.reward).tolist()) <= {2.0, 3.0, 4.0, 5.0}
    expected = replay.sample(buf, jax.random.key(1), 64)
    np.testing.assert_array_equal(out.reward, expected.reward)


def test_vmap_over_seeds():
    """Two seeds' buffers side by side, as the trainer vmaps them."""
    bufs = jax.vmap(lambda _: replay.init(example(), 4))(jnp.arange(2))
    assert bufs.data.obs.shape == (2, 4, OBS) and bufs.position.shape == (2,)
    batches = jax.tree.map(lambda a, b: jnp.stack([a, b]), batch(0, 3), batch(100, 3))
    insert = jax.jit(jax.vmap(replay.insert))
    bufs = insert(insert(bufs, batches), batches)
    np.testing.assert_array_equal(bufs.position, [2, 2])
    np.testing.assert_array_equal(bufs.size, [4, 4])
    np.testing.assert_array_equal(bufs.data.reward, [[1, 2, 2, 0], [101, 102, 102, 100]])
    keys = jax.random.split(jax.random.key(2), 2)
    out = jax.jit(jax.vmap(lambda b, k: replay.sample(b, k, 16)))(bufs, keys)
    assert out.reward.shape == (2, 16)
    for seed in range(2):
        one = jax.tree.map(lambda x: x[seed], bufs)
        np.testing.assert_array_equal(out.reward[seed], replay.sample(one, keys[seed], 16).reward)
    assert set(np.asarray(out.reward[0]).tolist()) <= {0.0, 1.0, 2.0}
    assert set(np.asarray(out.reward[1]).tolist()) <= {100.0, 101.0, 102.0}
