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
    buf = replay.init(example(), 11, num_envs=2)  # 5 rows of 2 envs; the odd item does not fit
    assert replay.capacity(buf) == 10 and replay.rows(buf) == 5 and replay.columns(buf) == 2
    assert buf.data.obs.shape == (5, 2, OBS) and buf.data.action.shape == (5, 2, ACT) and buf.data.reward.shape == (5, 2)
    assert buf.data.obs.dtype == jnp.float32
    assert int(buf.position) == 0 and int(buf.size) == 0
    assert replay.nbytes(buf) == 10 * (OBS + ACT + 1 + 1 + OBS) * 4
    with pytest.raises(ValueError, match="one row of 4 envs"):
        replay.init(example(), 3, num_envs=4)
    with pytest.raises(ValueError, match="at least one env"):
        replay.init(example(), 4, num_envs=0)


def test_insert_and_wrap_around_overwrites_oldest_row():
    buf = replay.init(example(), 6, num_envs=2)  # 3 rows
    for start in (0, 2, 4):
        buf = replay.insert(buf, batch(start, 2))
    assert int(buf.position) == 0 and int(buf.size) == 3
    np.testing.assert_array_equal(buf.data.reward, [[0, 1], [2, 3], [4, 5]])
    buf = replay.insert(buf, batch(6, 2))  # overwrites the oldest row
    assert int(buf.position) == 1 and int(buf.size) == 3
    np.testing.assert_array_equal(buf.data.reward, [[6, 7], [2, 3], [4, 5]])
    np.testing.assert_array_equal(buf.data.obs[..., 0], [[6, 7], [2, 3], [4, 5]])
    np.testing.assert_array_equal(buf.data.next_obs[..., 1], [[6.5, 7.5], [2.5, 3.5], [4.5, 5.5]])


def test_insert_needs_one_item_per_env():
    buf = replay.init(example(), 6, num_envs=2)
    with pytest.raises(ValueError, match="holds 2 items"):
        replay.insert(buf, batch(0, 3))


def test_sample_only_returns_filled_slots():
    buf = replay.init(example(), 100, num_envs=4)
    buf = replay.insert(replay.insert(buf, batch(10, 4)), batch(14, 4))
    out = replay.sample(buf, jax.random.key(0), 2000)
    assert out.obs.shape == (2000, OBS) and out.reward.shape == (2000,)
    ids = set(np.asarray(out.reward).tolist())
    assert ids == set(range(10, 18))  # only filled slots, and all of them
    # the fields of one sampled item belong together
    np.testing.assert_array_equal(out.obs[:, 0], out.reward)
    np.testing.assert_array_equal(out.next_obs[:, 0], out.reward + 0.5)


def test_jit():
    insert = jax.jit(replay.insert)
    sample = jax.jit(replay.sample, static_argnums=2)
    buf = replay.init(example(), 4, num_envs=2)
    buf = insert(buf, batch(0, 2))
    buf = insert(buf, batch(2, 2))
    buf = insert(buf, batch(4, 2))
    assert int(buf.position) == 1 and int(buf.size) == 2
    np.testing.assert_array_equal(buf.data.reward, [[4, 5], [2, 3]])
    out = sample(buf, jax.random.key(1), 64)
    assert set(np.asarray(out.reward).tolist()) <= {2.0, 3.0, 4.0, 5.0}
    expected = replay.sample(buf, jax.random.key(1), 64)
    np.testing.assert_array_equal(out.reward, expected.reward)


def test_vmap_over_seeds():
    """Two seeds' buffers side by side, as the trainer vmaps them."""
    bufs = jax.vmap(lambda _: replay.init(example(), 6, num_envs=3))(jnp.arange(2))
    assert bufs.data.obs.shape == (2, 2, 3, OBS) and bufs.position.shape == (2,)
    rows = jax.tree.map(lambda a, b: jnp.stack([a, b]), batch(0, 3), batch(100, 3))
    insert = jax.jit(jax.vmap(replay.insert))
    bufs = insert(bufs, rows)
    np.testing.assert_array_equal(bufs.position, [1, 1])
    np.testing.assert_array_equal(bufs.size, [1, 1])
    np.testing.assert_array_equal(bufs.data.reward[:, 0], [[0, 1, 2], [100, 101, 102]])
    keys = jax.random.split(jax.random.key(2), 2)
    out = jax.jit(jax.vmap(lambda b, k: replay.sample(b, k, 16)))(bufs, keys)
    assert out.reward.shape == (2, 16)
    for seed in range(2):
        one = jax.tree.map(lambda x: x[seed], bufs)
        np.testing.assert_array_equal(out.reward[seed], replay.sample(one, keys[seed], 16).reward)
    assert set(np.asarray(out.reward[0]).tolist()) <= {0.0, 1.0, 2.0}
    assert set(np.asarray(out.reward[1]).tolist()) <= {100.0, 101.0, 102.0}
