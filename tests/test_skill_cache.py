"""The composite's skill outputs cached in the replay (train.cache_skill_outputs): the same
updates as recomputing them, the right rows stored, and the "auto" rule."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import replay, runner


def _config(cache: str, **train) -> C.Config:
    return C.Config(
        env="pointmass", policy="composite", sac=C.SACConfig(batch_size=16, hidden=(16, 16)),
        composite=C.CompositeConfig(lstm_units=8, decoder_layers=(8,), attention_units=8),
        train=C.TrainConfig(num_envs=4, epochs=1, steps_per_epoch=40, updates_per_step=2, buffer_size=400,
                            warmup_steps=40, eval_episodes=4, seeds=1, cache_skill_outputs=cache, **train),
    )


@pytest.fixture(scope="module")
def trained():
    """One epoch from the same key with the cache on and off."""
    out = {}
    for cache in ("on", "off"):
        _, skill_set, learner, trainer = runner.build(_config(cache))
        ts = jax.jit(trainer.init)(jax.random.key(3))
        after, metrics = jax.jit(trainer.epoch)(ts)
        out[cache] = (learner, ts, after, metrics)
    return out


def test_cached_replay_holds_the_skills_outputs_at_obs_and_next_obs(trained):
    learner, ts, after, _ = trained["on"]
    data = after.buffer.data
    filled = int(after.buffer.size)
    obs = data.obs[:filled].reshape(-1, data.obs.shape[-1])
    next_obs = data.next_obs[:filled].reshape(-1, data.next_obs.shape[-1])
    for stored, observed in ((data.obs_features, obs), (data.next_obs_features, next_obs)):
        means, log_stds = jax.tree.map(lambda x: x[:filled].reshape((-1,) + x.shape[2:]), stored)
        want_means, want_log_stds = learner.features(observed)
        assert means.shape == want_means.shape and means.shape[-2] == 4  # four skills
        np.testing.assert_allclose(means, want_means, atol=1e-5)
        np.testing.assert_allclose(log_stds, want_log_stds, atol=1e-5)


def test_uncached_replay_stores_nothing_extra(trained):
    _, _, after, _ = trained["off"]
    assert after.buffer.data.obs_features == () and after.buffer.data.next_obs_features == ()
    on = replay.nbytes(trained["on"][2].buffer)
    assert on > replay.nbytes(after.buffer)


def test_an_update_from_cached_outputs_equals_one_that_runs_the_skills(trained):
    learner, ts, _, _ = trained["on"]
    batch = replay.sample(ts.buffer, jax.random.key(5), 16)
    keys = jax.random.split(jax.random.key(6), 16)
    update = jax.jit(learner.update)
    cached_state, cached = update(ts.learner, batch, keys)
    plain_state, plain = update(ts.learner, batch._replace(obs_features=(), next_obs_features=()), keys)
    for name in cached:
        np.testing.assert_allclose(cached[name], plain[name], rtol=1e-5, atol=1e-6, err_msg=name)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6),
                 cached_state.policy_params, plain_state.policy_params)


def test_an_epoch_with_the_cache_trains_as_one_without(trained):
    on, off = trained["on"], trained["off"]
    for name in ("q_loss", "policy_loss", "alpha", "reward"):
        np.testing.assert_allclose(on[3][name], off[3][name], rtol=1e-4, atol=1e-5, err_msg=name)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-5),
                 on[2].learner.policy_params, off[2].learner.policy_params)
    np.testing.assert_allclose(on[2].buffer.data.obs, off[2].buffer.data.obs, atol=1e-5)


@pytest.mark.parametrize("policy,num_envs,updates,want", [
    ("composite", 128, 32, "on"),  # 128 rows at insert against 2 x 256 x 32 in the updates
    ("composite", 4096, 1, "off"),  # 4,096 against 512
    ("composite", 512, 1, "off"),  # equal: no gain, the replay would only grow
    ("flat", 128, 32, "off"),  # nothing to cache
])
def test_auto_caches_where_the_skills_then_run_on_fewer_rows(policy, num_envs, updates, want):
    config = dataclasses.replace(C.Config(policy=policy), sac=C.SACConfig(batch_size=256),
                                 train=C.TrainConfig(num_envs=num_envs, updates_per_step=updates))
    assert config.train.cache_skill_outputs == "auto"
    assert C.resolve(config).train.cache_skill_outputs == want
    fixed = dataclasses.replace(config, train=dataclasses.replace(config.train, cache_skill_outputs="off"))
    assert C.resolve(fixed) == fixed  # a choice made is kept


def test_a_bad_cache_value_and_a_changed_one_on_resume_are_refused():
    with pytest.raises(C.ConfigError, match="cache_skill_outputs 'yes' is not one of: auto, on, off"):
        C.validate(_config("yes"))
    with pytest.raises(C.ConfigError, match="cannot resume with train.cache_skill_outputs=off.*replay's contents"):
        C.check_resume(_config("on"), _config("off"))


def test_a_new_run_records_the_choice_auto_made(tmp_path):
    config = dataclasses.replace(_config("auto"), runs_dir=str(tmp_path), run_name="r", tensorboard=False)
    runner.run(config, progress=False, log=lambda line: None)
    saved = runner.read_run_config(tmp_path / "r")
    assert saved.train.cache_skill_outputs == "on"  # 4 envs < 2 x 16 x 2
    restored = runner.load_run(tmp_path / "r", log=lambda line: None)
    assert restored.train_state.buffer.data.obs_features != ()
    assert jnp.all(jnp.isfinite(restored.train_state.buffer.data.next_obs_features[0]))
