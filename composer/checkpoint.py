"""Orbax checkpoints of a whole training state (parameters, optimiser states, replay,
envs, counters and keys), so a killed run resumes exactly where its last epoch ended.

Writes are atomic (orbax writes into a temporary folder and renames it), so a kill
mid-save leaves the previous checkpoint intact. A checkpoint damaged afterwards (a
truncated or lost file) is found when it fails to restore: ``restore_newest`` then
falls back to the next older one and says so. Typed PRNG keys are stored as their raw
key data and rewrapped on restore.
"""

from __future__ import annotations

import logging
import math
import pathlib
import re
import sys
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


def _abstract(tree) -> dict:
    """What ``_to_storable`` makes of ``tree``, as shapes and dtypes only; ``tree`` may itself
    be abstract (``jax.eval_shape``'s output), so a state need not be computed to be restored."""
    leaves = jax.tree.leaves(tree)
    out = {}
    for i, x in enumerate(leaves):
        x = jax.eval_shape(jax.random.key_data, x) if _is_key(x) else x
        if math.prod(x.shape) > 0:
            out[str(i)] = jax.ShapeDtypeStruct(tuple(x.shape), np.dtype(x.dtype))
    return out


def _key_impl(template_leaf):
    try:
        return jax.random.key_impl(template_leaf)
    except TypeError:  # an abstract key (ShapeDtypeStruct) carries its implementation in its dtype
        return template_leaf.dtype._impl


def _from_storable(stored: dict, template):
    leaves, treedef = jax.tree.flatten(template)
    out = []
    for i, t in enumerate(leaves):
        if str(i) not in stored:
            # zero-size leaf: nothing was stored
            out.append(jnp.zeros(t.shape, t.dtype) if isinstance(t, jax.ShapeDtypeStruct) else t)
        elif _is_key(t):
            out.append(jax.random.wrap_key_data(jnp.asarray(stored[str(i)]), impl=_key_impl(t)))
        else:
            out.append(jnp.asarray(stored[str(i)]))
    return jax.tree.unflatten(treedef, out)


class CheckpointError(RuntimeError):
    """No checkpoint of a run restores; the message says what is left."""


class CheckpointMismatchError(ValueError):
    """A checkpoint holds a state of other shapes than the config builds."""


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}"[:300]


def _unretrieved_read(record: logging.LogRecord) -> bool:
    """asyncio's log filter: False (drop) for a never-retrieved task or future that failed
    with a tensorstore error (a status code such as ``OUT_OF_RANGE:`` first)."""
    err = record.exc_info[1] if record.exc_info else None
    return not (re.match(r"(Task|Future) exception was never retrieved", record.getMessage())
                and err is not None and re.match(r"[A-Z_]+: ", str(err)) is not None)


def _drop_closed_loop_reports() -> None:
    """Orbax reads a checkpoint's arrays in parallel asyncio tasks. When one read fails, the
    others still finish, into a loop orbax has already closed: each reports "Event loop is
    closed" as an unraisable exception, and each failed task or future is logged at exit as
    "Task (or Future) exception was never retrieved": hundreds of tracebacks on stderr
    around the one-line error. From the first restore that may fail on, those two reports
    are dropped: the first only with that message, the second only for tensorstore's errors
    (a status code such as ``OUT_OF_RANGE:`` first), which the restore has reported."""
    asyncio_log = logging.getLogger("asyncio")
    if _unretrieved_read not in asyncio_log.filters:
        asyncio_log.addFilter(_unretrieved_read)
    previous = sys.unraisablehook
    if getattr(previous, "drops_closed_loop_reports", False):
        return

    def hook(unraisable):
        err = unraisable.exc_value
        if isinstance(err, RuntimeError) and str(err) == "Event loop is closed":
            return
        previous(unraisable)

    hook.drops_closed_loop_reports = True
    sys.unraisablehook = hook


def leaf_names(tree) -> list[str]:
    """Readable paths of a tree's leaves, in ``jax.tree.leaves`` order."""
    return [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]


class Checkpointer:
    """Keeps the latest ``max_to_keep`` checkpoints of one run under ``directory``.

    ``save(..., wait=False)`` writes in the background: the state is copied to host memory
    first, then written while training goes on (Table 1's replays are gigabytes: 7 s a save on
    Ant Cross Maze's GPU host, every 5 epochs of about 10 s). A later save, ``wait`` and
    ``close`` wait for it; until it is done the checkpoint before it is the newest on disk."""

    def __init__(self, directory: str | pathlib.Path, max_to_keep: int = 2):
        self.directory = pathlib.Path(directory).absolute()
        options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, enable_async_checkpointing=True, create=True)
        # Handlers named up front, so reading a checkpoint's metadata needs no restore args.
        handlers = {"state": ocp.StandardCheckpointHandler(), "meta": ocp.JsonCheckpointHandler()}
        self._manager = ocp.CheckpointManager(self.directory, options=options, item_handlers=handlers)

    def save(self, step: int, state: Any, meta: dict, wait: bool = True) -> pathlib.Path:
        """Saves ``state`` as ``step``; with ``wait`` False returns once it is copied to host
        memory, the write going on in the background. The caller may hand the device buffers
        on, donated, to the next epoch: the host arrays are the save's own (a device's are
        copied off it; on the CPU, jax does not reuse a donated buffer numpy still views)."""
        self._manager.wait_until_finished()  # one write at a time
        state = _to_storable(state)
        self._manager.save(
            step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta))
        )
        if wait:
            self._manager.wait_until_finished()
        return self.path(step)

    def wait(self) -> None:
        """Returns once a background save is on disk (raises what it failed with)."""
        self._manager.wait_until_finished()

    def path(self, step: int) -> pathlib.Path:
        return self.directory / str(step)

    def latest_step(self) -> int | None:
        self._manager.wait_until_finished()
        return self._manager.latest_step()

    def steps(self) -> list[int]:
        """The saved steps, newest first."""
        self._manager.wait_until_finished()
        return sorted(self._manager.all_steps(), reverse=True)

    def check_fits(self, template: Any, step: int) -> None:
        """Refuses a checkpoint whose stored shapes differ from ``template``'s, naming the first
        leaf that differs, before anything is read. Unreadable metadata is left to ``restore``."""
        try:
            stored = self._manager.item_metadata(step)["state"].tree
        except Exception:  # noqa: BLE001 - a damaged checkpoint; restore() names the problem
            return
        expected = _abstract(template)
        names = dict(zip(map(str, range(len(jax.tree.leaves(template)))), leaf_names(template)))
        for key in sorted(set(stored) | set(expected), key=int):
            want, have = expected.get(key), stored.get(key)
            if want is None or have is None or tuple(have.shape) != want.shape or np.dtype(have.dtype) != want.dtype:
                describe = lambda x: "nothing" if x is None else f"{tuple(x.shape)} {np.dtype(x.dtype)}"  # noqa: E731
                raise CheckpointMismatchError(
                    f"checkpoint {self.path(step)} does not fit this config: the training state's "
                    f"{names.get(key, 'leaf ' + key)} is stored as {describe(have)}, the config makes {describe(want)}")

    def restore(self, template: Any, step: int | None = None) -> tuple[Any, dict]:
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint in {self.directory}")
        abstract = _abstract(template)
        out = self._manager.restore(
            step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
        )
        return _from_storable(out["state"], template), out["meta"]

    def restore_newest(self, template: Any, log=print) -> tuple[Any, dict, int]:
        """The newest checkpoint that restores: (state, meta, step). A damaged one is named in
        one line and skipped; where none restores, ``CheckpointError`` says which failed how.
        A checkpoint of other shapes (``CheckpointMismatchError``) is a config problem and is
        raised at once, as every older one would fail the same way."""
        failures = []
        _drop_closed_loop_reports()  # before the first read: a failing one reports at once
        for step in self.steps():
            self.check_fits(template, step)
            try:
                state, meta = self.restore(template, step)
            except Exception as err:  # noqa: BLE001 - orbax and tensorstore raise many kinds
                failures.append((step, _first_line(err)))
                log(f"checkpoint {self.path(step)} does not restore ({failures[-1][1]}); trying an older one")
                continue
            return state, meta, step
        if not failures:
            raise FileNotFoundError(f"no checkpoint in {self.directory}")
        raise CheckpointError(f"no checkpoint in {self.directory} restores: "
                              + "; ".join(f"{s}: {why}" for s, why in failures))

    def set_aside(self, step: int, folder: str | pathlib.Path) -> pathlib.Path:
        """Moves a damaged checkpoint out of the manager's way (a later save of the same step
        would refuse it) into ``folder``, kept for inspection rather than deleted."""
        folder = pathlib.Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        dest = folder / str(step)
        n = 1
        while dest.exists():
            dest, n = folder / f"{step}.{n}", n + 1
        self.path(step).rename(dest)
        self._manager.reload()
        return dest

    def close(self) -> None:
        self._manager.wait_until_finished()
        self._manager.close()
