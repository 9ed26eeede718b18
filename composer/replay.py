"""A circular replay buffer that lives on the device: a pytree, jittable insert and sample."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class ReplayBuffer(NamedTuple):
    data: Any  # pytree of arrays with leading axis ``capacity``
    position: jax.Array  # next slot to write
    size: jax.Array  # filled slots, at most capacity


def init(example: Any, capacity: int) -> ReplayBuffer:
    """An empty buffer whose items look like ``example`` (one unbatched item)."""
    if capacity <= 0:
        raise ValueError(f"replay capacity must be positive, got {capacity}")
    data = jax.tree.map(lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.result_type(x)), example)
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def capacity(buffer: ReplayBuffer) -> int:
    return jax.tree.leaves(buffer.data)[0].shape[0]


def nbytes(buffer: ReplayBuffer) -> int:
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(buffer.data))


def insert(buffer: ReplayBuffer, batch: Any) -> ReplayBuffer:
    """Writes a batch (leading axis n <= capacity) at the write position, wrapping around."""
    cap = capacity(buffer)
    n = jax.tree.leaves(batch)[0].shape[0]
    if n > cap:
        raise ValueError(f"cannot insert {n} items into a buffer of capacity {cap}")
    index = (buffer.position + jnp.arange(n)) % cap
    data = jax.tree.map(lambda store, x: store.at[index].set(x), buffer.data, batch)
    return ReplayBuffer(data, (buffer.position + n) % cap, jnp.minimum(buffer.size + n, cap))


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Any:
    """Uniform sample with replacement from the filled slots."""
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree.map(lambda store: store[index], buffer.data)
