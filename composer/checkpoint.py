"""Orbax checkpoints of a whole training state (parameters, optimiser states, replay,
envs, counters and keys), so a killed run resumes exactly where its last epoch ended.

Writes are atomic (orbax writes into a temporary folder and renames it), so a kill
mid-save leaves the previous checkpoint intact. Typed PRNG keys are stored as their raw
key data and rewrapped on restore.
"""

from __future__ import annotations

import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jax.dtypes.prng_key)


def _to_storable(tree) -> dict:
    """A flat dict of the non-empty leaves (orbax refuses zero-size arrays), keys as raw data."""
    leaves = jax.tree.leaves(tree)
    return {
        str(i): np.asarray(jax.device_get(jax.random.key_data(x) if _is_key(x) else x))
        for i, x in enumerate(leaves)
        if np.size(x) > 0
    }


def _from_storable(stored: dict, template):
    leaves, treedef = jax.tree.flatten(template)
    out = []
    for i, t in enumerate(leaves):
        if str(i) not in stored:
            out.append(t)  # zero-size leaf: nothing was stored
        elif _is_key(t):
            out.append(jax.random.wrap_key_data(jnp.asarray(stored[str(i)]), impl=jax.random.key_impl(t)))
        else:
            out.append(jnp.asarray(stored[str(i)]))
    return jax.tree.unflatten(treedef, out)


class Checkpointer:
    """Keeps the latest ``max_to_keep`` checkpoints of one run under ``directory``."""

    def __init__(self, directory: str | pathlib.Path, max_to_keep: int = 2):
        self.directory = pathlib.Path(directory).absolute()
        options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, enable_async_checkpointing=False, create=True)
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def save(self, step: int, state: Any, meta: dict) -> pathlib.Path:
        state = _to_storable(state)
        self._manager.save(
            step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta))
        )
        self._manager.wait_until_finished()
        return self.path(step)

    def path(self, step: int) -> pathlib.Path:
        return self.directory / str(step)

    def latest_step(self) -> int | None:
        return self._manager.latest_step()

    def restore(self, template: Any, step: int | None = None) -> tuple[Any, dict]:
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint in {self.directory}")
        abstract = {k: jax.ShapeDtypeStruct(v.shape, v.dtype) for k, v in _to_storable(template).items()}
        out = self._manager.restore(
            step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
        )
        return _from_storable(out["state"], template), out["meta"]

    def close(self) -> None:
        self._manager.close()
