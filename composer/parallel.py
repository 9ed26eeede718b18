"""Data parallelism over the devices of one host: a mesh with one axis, ``data``.

The parallel envs, and the replay's columns that hold their transitions, are split over
the devices; parameters and optimiser states are replicated, and every device applies the
same update, its gradients averaged with ``pmean``. Everything random is drawn from keys
that every device holds, one key per env or per transition, and a device uses the keys of
its own share: a run on D devices computes what the same run computes on one, up to the
order of float sums.

``DataParallel(devices=1)`` is the plain single-device program: no mesh, no collectives.
"""

from __future__ import annotations

import dataclasses

import jax
from jax.sharding import Mesh, PartitionSpec

from composer.config import ConfigError

AXIS = "data"


@dataclasses.dataclass(frozen=True)
class DataParallel:
    devices: int = 1

    @property
    def axis_name(self) -> str | None:
        return AXIS if self.devices > 1 else None

    def share(self, total: int, what: str) -> int:
        """This device's share of ``total`` items (envs, a batch, episodes)."""
        if total % self.devices:
            raise ValueError(f"{what} ({total}) must split evenly over {self.devices} devices")
        return total // self.devices

    def local(self, x: jax.Array) -> jax.Array:
        """This device's consecutive share of the leading axis of ``x`` (the same on every device)."""
        if self.devices == 1:
            return x
        n = self.share(x.shape[0], "a leading axis")
        return jax.lax.dynamic_slice_in_dim(x, jax.lax.axis_index(AXIS) * n, n)

    def mean(self, tree):
        return tree if self.devices == 1 else jax.lax.pmean(tree, AXIS)

    def sum(self, tree):
        return tree if self.devices == 1 else jax.lax.psum(tree, AXIS)

    def mesh(self) -> Mesh:
        available = jax.device_count()
        if self.devices > available:
            raise ConfigError(f"train.devices={self.devices}, but jax sees {available} device(s): "
                             f"{[d.device_kind for d in jax.devices()]}")
        return Mesh(jax.devices()[: self.devices], (AXIS,))

    def shard(self, fn, in_specs, out_specs):
        """``fn`` run on every device of the mesh (itself when there is one device)."""
        if self.devices == 1:
            return fn
        # check_vma=False: MJX's physics scans start from constant (device-invariant) carries
        # that become per-device, which the checker refuses. What must agree across devices
        # is made to by pmean, and tests/test_data_parallel.py checks it against one device.
        return jax.shard_map(fn, mesh=self.mesh(), in_specs=in_specs, out_specs=out_specs, check_vma=False)


REPLICATED = PartitionSpec()


def split(axis: int) -> PartitionSpec:
    """Arrays whose axis ``axis`` is split over the devices."""
    return PartitionSpec(*([None] * axis), AXIS)


def keys_for(key: jax.Array, n: int, dp: DataParallel) -> jax.Array:
    """One key per item of ``n`` (envs, transitions), this device's share of them."""
    return dp.local(jax.random.split(key, n))


def uniform_for(key: jax.Array, shape: tuple, dp: DataParallel) -> jax.Array:
    """Uniform values in [-1, 1) for all ``shape[0]`` items, this device's share of them."""
    return dp.local(jax.random.uniform(key, shape, minval=-1.0, maxval=1.0))


__all__ = ["AXIS", "DataParallel", "REPLICATED", "split", "keys_for", "uniform_for"]
