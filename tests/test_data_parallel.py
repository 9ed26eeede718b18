"""Data parallelism: 4 devices compute what one device computes, for the same global batch.

The CPU fakes 4 devices with ``XLA_FLAGS=--xla_force_host_platform_device_count=4``, which
must be set before jax starts: the first test re-runs this file in a fresh process with the
flag set, where the others run and the first is skipped.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import replay, runner
from composer.parallel import REPLICATED, DataParallel, split
from composer.types import Transition
from conftest import TINY_COMPOSITE

DEVICES = 4
needs_devices = pytest.mark.skipif(jax.device_count() < DEVICES, reason="runs in its own process with 4 CPU devices")

# Composite SAC on the point mass, tiny: 8 envs (2 a device), batches of 16 (4 a device).
CONFIG = C.Config(
    env="pointmass",
    policy="composite",
    composite=TINY_COMPOSITE,
    sac=C.SACConfig(batch_size=16, hidden=(16, 16)),
    train=C.TrainConfig(num_envs=8, epochs=2, steps_per_epoch=24, updates_per_step=2, buffer_size=256,
                        warmup_steps=16, eval_episodes=8, seeds=2, episode_length=10),
)


_CHILD: dict = {}


def start_four_device_run() -> None:
    """Starts this file's tests in a fresh process with 4 CPU devices, if not started yet.

    conftest calls it as soon as the suite is collected and moves the test that waits for it
    to the end, so the few minutes of compiling in the child overlap the rest of the suite
    instead of adding to it."""
    if "process" in _CHILD or jax.device_count() >= DEVICES:
        return
    env = {**os.environ, "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} "
                                      f"--xla_force_host_platform_device_count={DEVICES}".strip()}
    _CHILD["process"] = subprocess.Popen(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__], env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.skipif(jax.device_count() >= DEVICES, reason="this process already has the devices")
def test_on_four_cpu_devices():
    start_four_device_run()
    try:
        output, _ = _CHILD["process"].communicate(timeout=1200)
    except subprocess.TimeoutExpired:
        _CHILD["process"].kill()
        raise
    assert _CHILD["process"].returncode == 0, output[-8000:]
    assert " passed" in output and "failed" not in output, output[-2000:]


def _buffer(num_envs=8, rows=5):
    example = Transition(jnp.zeros(3), jnp.zeros(2), jnp.zeros(()), jnp.zeros(()), jnp.zeros(3))
    buf = replay.init(example, rows * num_envs, num_envs)
    for r in range(rows - 1):  # one row left empty
        ids = 100.0 * r + jnp.arange(num_envs, dtype=jnp.float32)
        buf = replay.insert(buf, Transition(jnp.tile(ids[:, None], (1, 3)), jnp.tile(ids[:, None], (1, 2)), ids, ids,
                                            jnp.tile(ids[:, None], (1, 3))))
    return buf


@needs_devices
def test_sharded_sample_is_the_whole_batch():
    buf, key, batch = _buffer(), jax.random.key(3), 32
    whole = replay.sample(buf, key, batch)
    dp = DataParallel(DEVICES)
    specs = replay.ReplayBuffer(split(1), REPLICATED, REPLICATED)  # (rows, envs, ...)
    sharded = jax.jit(dp.shard(lambda b, k: replay.sample(b, k, batch, dp.axis_name, DEVICES),
                               (specs, REPLICATED), split(0)))(buf, key)
    np.testing.assert_array_equal(sharded.reward, whole.reward)
    np.testing.assert_array_equal(sharded.obs, whole.obs)
    assert len(set(np.asarray(whole.reward).tolist())) > 8  # drawn from many slots


def _train(devices: int):
    """Two epochs of composite SAC (2 trials), the programs runner.run builds, on ``devices``."""
    config = dataclasses.replace(CONFIG, train=dataclasses.replace(CONFIG.train, devices=devices))
    env, _, learner, _ = runner.build(config)
    from composer.training import over_trials

    trials = over_trials(env, learner, config.train, config.sac.batch_size, DataParallel(devices))
    keys = jax.random.split(jax.random.key(0), 2)
    ts = jax.jit(trials.init)(keys, {})
    out = []
    epoch = jax.jit(trials.epoch)
    for _ in range(2):
        ts, metrics = epoch(ts, {})
        out.append(metrics)
    evaluation = jax.jit(trials.evaluate)(ts.learner, keys, {})
    return jax.device_get((ts, out, evaluation)), ts


@pytest.fixture(scope="module")
def one_and_four():
    return _train(1), _train(DEVICES)


@needs_devices
def test_four_devices_train_as_one(one_and_four):
    (one, _), (four, sharded) = one_and_four
    ts1, metrics1, eval1 = one
    ts4, metrics4, eval4 = four
    close = lambda a, b: np.testing.assert_allclose(a, b, rtol=2e-4, atol=2e-5)  # noqa: E731
    # the learner after 2 x 3 vector steps x 2 updates, every parameter and optimiser moment
    jax.tree.map(close, ts1.learner, ts4.learner)
    # the same envs and the same replay, column for column
    jax.tree.map(close, ts1.buffer.data, ts4.buffer.data)
    close(ts1.env_state.obs, ts4.env_state.obs)
    for m1, m4 in zip(metrics1, metrics4):
        jax.tree.map(close, m1, m4)
    jax.tree.map(close, eval1, eval4)
    assert int(np.asarray(ts4.learner.steps)[0]) == 2 * 3 * 2
    # the trials learnt something different from each other (not a trivially equal state)
    assert not np.allclose(ts4.learner.log_alpha[0], ts4.learner.log_alpha[1])
    # and the state really lies split over the 4 devices
    assert len(sharded.env_state.obs.sharding.device_set) == DEVICES
    assert sharded.buffer.data.obs.addressable_shards[0].data.shape[2] == CONFIG.train.num_envs // DEVICES


@needs_devices
def test_runner_on_four_devices_and_resume_on_one(tmp_path):
    config = dataclasses.replace(CONFIG, runs_dir=str(tmp_path), run_name="dp",
                                 train=dataclasses.replace(CONFIG.train, devices=DEVICES, epochs=1))
    summary = runner.run(config, progress=False, log=lambda *_: None)
    assert summary["devices"] == DEVICES and summary["epochs"] == 1
    # the checkpoint holds whole arrays: the run goes on with one device
    resumed = runner.run(None, resume=str(tmp_path / "dp"), overrides=("train.devices=1", "train.epochs=2"),
                         progress=False, log=lambda *_: None)
    assert resumed["devices"] == 1 and resumed["epochs"] == 2
    assert np.all(np.isfinite(resumed["final"]["eval_return"]["per_seed"]))
    assert json.loads((tmp_path / "dp" / "config.json").read_text())["train"]["devices"] == 1


@needs_devices
def test_refuses_sizes_that_do_not_split():
    bad = dataclasses.replace(CONFIG, train=dataclasses.replace(CONFIG.train, devices=3))
    with pytest.raises(C.ConfigError, match=r"train.num_envs \(8\) must split evenly over train.devices=3"):
        C.validate(bad)
    too_many = dataclasses.replace(CONFIG, train=dataclasses.replace(CONFIG.train, devices=8, num_envs=8,
                                                                     eval_episodes=8))
    with pytest.raises(C.ConfigError, match="train.devices=8, but jax sees 4 device"):
        runner.build(too_many)
