"""A circular replay buffer that lives on the device: a pytree, jittable insert and sample.

The buffer keeps one column per parallel env: ``data`` has leading axes ``(rows, envs)``
and each vectorised env step writes one row. A device that steps some of the envs keeps
their columns (``data`` sharded along the env axis), so inserting never leaves the
device. Sampling draws uniformly from the filled (row, env) slots: with ``axis_name``
(inside ``shard_map`` over the env axis) each device gathers the draws that fall in its
own columns and a ``psum_scatter`` hands each device its share of the batch, so the batch
is the same as one device would draw, whatever the number of devices.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class ReplayBuffer(NamedTuple):
    data: Any  # pytree of arrays with leading axes (rows, envs)
    position: jax.Array  # next row to write
    size: jax.Array  # filled rows, at most ``rows``


def init(example: Any, capacity: int, num_envs: int = 1) -> ReplayBuffer:
    """An empty buffer for ``capacity`` items like ``example`` (one unbatched item), written
    ``num_envs`` at a time: ``capacity // num_envs`` rows of ``num_envs`` columns."""
    if num_envs <= 0:
        raise ValueError(f"replay needs at least one env column, got {num_envs}")
    if capacity < num_envs:
        raise ValueError(f"replay capacity must hold one row of {num_envs} envs, got {capacity}")
    rows = capacity // num_envs
    data = jax.tree.map(lambda x: jnp.zeros((rows, num_envs) + jnp.shape(x), jnp.result_type(x)), example)
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def rows(buffer: ReplayBuffer) -> int:
    return jax.tree.leaves(buffer.data)[0].shape[0]


def columns(buffer: ReplayBuffer) -> int:
    """Env columns held here (on one device: its share of the envs)."""
    return jax.tree.leaves(buffer.data)[0].shape[1]


def capacity(buffer: ReplayBuffer) -> int:
    return rows(buffer) * columns(buffer)


def nbytes(buffer: ReplayBuffer) -> int:
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(buffer.data))


def insert(buffer: ReplayBuffer, row: Any) -> ReplayBuffer:
    """Writes one item per env column (leading axis ``columns``) at the write row, wrapping around."""
    n = jax.tree.leaves(row)[0].shape[0]
    if n != columns(buffer):
        raise ValueError(f"a replay row holds {columns(buffer)} items (one per env), got {n}")
    data = jax.tree.map(lambda store, x: store.at[buffer.position].set(x), buffer.data, row)
    total = rows(buffer)
    return ReplayBuffer(data, (buffer.position + 1) % total, jnp.minimum(buffer.size + 1, total))


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int, axis_name: str | None = None,
           devices: int = 1) -> Any:
    """Uniform sample with replacement from the filled slots.

    With ``axis_name`` (under ``shard_map``, the buffer's env columns split over ``devices``
    devices), ``key`` must be the same on every device; each returns its
    ``batch_size // devices`` consecutive items of the one batch that ``key`` draws.
    """
    local = columns(buffer)
    row, env = sample_slots(buffer, key, batch_size, devices)
    if axis_name is None:
        return jax.tree.map(lambda store: store[row, env], buffer.data)
    if batch_size % devices:
        raise ValueError(f"batch size {batch_size} does not split over {devices} devices")
    mine = env - jax.lax.axis_index(axis_name) * local
    here = (mine >= 0) & (mine < local)
    column = jnp.clip(mine, 0, local - 1)

    def share(store):
        picked = store[row, column]
        picked = jnp.where(here.reshape(here.shape + (1,) * (picked.ndim - 1)), picked, jnp.zeros_like(picked))
        return jax.lax.psum_scatter(picked, axis_name, scatter_dimension=0, tiled=True)

    return jax.tree.map(share, buffer.data)


def sample_slots(buffer: ReplayBuffer, key: jax.Array, n: int, devices: int = 1) -> tuple[jax.Array, jax.Array]:
    """``n`` (row, env column) slots drawn uniformly, with replacement, from the filled ones:
    the draws ``sample`` makes. With ``devices``, the columns are those of all the devices
    (this one holds ``columns(buffer)`` of them)."""
    k_row, k_env = jax.random.split(key)
    row = jax.random.randint(k_row, (n,), 0, jnp.maximum(buffer.size, 1))
    env = jax.random.randint(k_env, (n,), 0, columns(buffer) * devices)
    return row, env


def window(buffer: ReplayBuffer, start: jax.Array, env: jax.Array, length: int) -> tuple[Any, jax.Array]:
    """The ``length`` consecutive items of env column ``env`` from row ``start`` on (one
    vectorised step after another), for each of the ``n`` (start, env) pairs: ``(items with
    leading axes (n, length), written (n, length))``. ``written`` is False for the rows not
    yet written since ``start`` (past the newest row, where the buffer holds older data or
    nothing); a caller that needs one episode's steps checks that itself."""
    total = rows(buffer)
    offsets = jnp.arange(length)
    at = (start[:, None] + offsets) % total
    # Age order of the rows: 0 is the oldest held, size - 1 the newest.
    rank = (start - buffer.position + buffer.size) % total
    written = rank[:, None] + offsets < buffer.size
    return jax.tree.map(lambda store: store[at, env[:, None]], buffer.data), written
