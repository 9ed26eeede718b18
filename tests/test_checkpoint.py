"""Orbax checkpoints of a whole vmapped training state, and exact resumption."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer.checkpoint import Checkpointer


def _leaves(tree):
    """Leaves with typed PRNG keys as their raw data, so they compare as numbers."""
    return [np.asarray(jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x)
            for x in jax.tree.leaves(tree)]


def assert_trees_equal(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(_leaves(a), _leaves(b), strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape
        np.testing.assert_array_equal(x, y)


def test_round_trip_and_exact_resume(tiny_trainer, tmp_path):
    t = tiny_trainer
    ts0 = t.init(t.keys)
    assert ts0.env_steps.shape == (2,)  # two seeds side by side
    assert jnp.issubdtype(ts0.key.dtype, jax.dtypes.prng_key)
    ts1, _ = t.epoch(ts0)

    ckpt = Checkpointer(tmp_path / "ckpt", max_to_keep=2)
    path = ckpt.save(1, ts1, {"epoch": 1})
    assert path == (tmp_path / "ckpt" / "1").absolute() and path.exists()
    assert ckpt.latest_step() == 1

    # uninterrupted: the next epoch straight away
    ts2, metrics2 = t.epoch(ts1)
    # interrupted: a fresh process would rebuild the template from init and restore into it
    restored, meta = ckpt.restore(t.init(t.keys))
    assert meta == {"epoch": 1}
    assert_trees_equal(restored, ts1)
    assert jnp.issubdtype(restored.key.dtype, jax.dtypes.prng_key)
    ts2r, metrics2r = t.epoch(restored)
    assert_trees_equal(ts2r, ts2)
    assert_trees_equal(metrics2r, metrics2)
    assert int(ts2r.epoch[0]) == 2
    ckpt.close()


def test_keeps_the_latest(tiny_trainer, tmp_path):
    t = tiny_trainer
    ts = t.init(t.keys)
    ckpt = Checkpointer(tmp_path / "ckpt", max_to_keep=2)
    for step in (1, 2, 3):
        ckpt.save(step, ts, {"epoch": step})
    assert ckpt.latest_step() == 3
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir() if p.name.isdigit()) == ["2", "3"]
    _, meta = ckpt.restore(ts, step=2)
    assert meta == {"epoch": 2}
    ckpt.close()
    empty = Checkpointer(tmp_path / "empty")
    assert empty.latest_step() is None
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        empty.restore(ts)
    empty.close()


def test_a_background_save_holds_the_state_as_it_was_while_its_buffers_are_donated_on(tmp_path):
    """``wait=False`` returns before the write: training goes on with the state's buffers
    donated to the next epoch (the runner's ``epoch_fn``), so the save must hold its own copy."""
    state = {"replay": jnp.arange(1 << 20, dtype=jnp.float32), "step": jnp.int32(5)}
    expected = jax.tree.map(np.asarray, jax.device_get(state))
    expected = jax.tree.map(np.copy, expected)
    ckpt = Checkpointer(tmp_path / "ckpt")
    ckpt.save(1, state, {"epoch": 1}, wait=False)
    overwrite = jax.jit(lambda s: jax.tree.map(lambda x: x * 0 - 1, s), donate_argnums=0)
    state = overwrite(state)  # the old buffers may now hold the new values
    assert float(state["replay"][3]) == -1.0
    assert ckpt.latest_step() == 1  # (waits for the write)
    restored, meta = ckpt.restore(jax.tree.map(jnp.zeros_like, state))
    assert meta == {"epoch": 1}
    assert_trees_equal(restored, expected)
    ckpt.close()


def test_a_save_without_wait_returns_before_its_write_is_on_disk(tmp_path, monkeypatch):
    import threading

    from orbax.checkpoint._src.path import atomicity

    release, finalized = threading.Event(), []
    finalize = atomicity.AtomicRenameTemporaryPath.finalize

    async def held_back(self, *args, **kwargs):  # the write's last step waits for the test
        release.wait(timeout=60)
        finalized.append(True)
        return await finalize(self, *args, **kwargs)

    monkeypatch.setattr(atomicity.AtomicRenameTemporaryPath, "finalize", held_back)
    ckpt = Checkpointer(tmp_path / "ckpt")
    ckpt.save(1, {"w": jnp.ones(8)}, {"epoch": 1}, wait=False)
    assert not finalized  # back with the write still going on
    release.set()
    assert ckpt.latest_step() == 1 and finalized  # waited for it
    ckpt.close()
