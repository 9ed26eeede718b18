"""SAC's target entropy for the composite: what the paper variant's blend can reach
(experiments/composite_entropy.py), the Table 1 configs' targets, and the run's warning when a
learned alpha only grows because the target is out of reach."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import runner
from experiments import composite_entropy, table1
from experiments.configs import EXPERIMENTS, TABLE1_SCENES, TABLE1_TARGET_ENTROPY


def test_an_even_blend_of_two_equal_skills_loses_half_a_log_two_of_entropy_per_dimension():
    # two skills with the same small spread around 0, where tanh is nearly the identity: the
    # even blend's std is the skills' / sqrt(2), so log pi rises by (A / 2) log 2
    action_size, states = 3, 512
    means = jnp.zeros((states, 2, action_size))
    log_stds = jnp.full((states, 2, action_size), -4.0)
    key = jax.random.key(0)
    blend = jax.jit(composite_entropy.blend_log_prob, static_argnums=4)
    one_hot = float(jnp.mean(blend(key, jnp.array([1.0, 0.0]), means, log_stds, 4)))
    even = float(jnp.mean(blend(key, jnp.array([0.5, 0.5]), means, log_stds, 4)))
    gaussian = -action_size * (-4.0 + 0.5 * math.log(2 * math.pi * math.e))  # N(0, e^-4)'s log density, in mean
    assert one_hot == pytest.approx(gaussian, abs=0.02)
    assert even - one_hot == pytest.approx(0.5 * action_size * math.log(2.0), abs=0.02)


def test_blend_log_prob_maps_over_a_batch_of_weightings():
    means = jax.random.normal(jax.random.key(1), (64, 3, 2))
    log_stds = jnp.full((64, 3, 2), -1.0)
    weights = jax.random.dirichlet(jax.random.key(2), jnp.ones(3), (5,))
    batched = jax.vmap(lambda w: composite_entropy.blend_log_prob(jax.random.key(3), w, means, log_stds, 2))(weights)
    single = [composite_entropy.blend_log_prob(jax.random.key(3), w, means, log_stds, 2) for w in weights]
    np.testing.assert_allclose(batched, np.stack(single), rtol=1e-5, atol=1e-5)


def test_the_weightings_are_each_one_hot_and_the_even_blends():
    named = composite_entropy.weightings(["up", "down", "left", "right"])
    assert len(named) == 6
    for w in named.values():
        assert w.sum() == pytest.approx(1.0)
    assert named["one-hot left"].tolist() == [0.0, 0.0, 1.0, 0.0]
    assert named["even blend of up and down"].tolist() == [0.5, 0.5, 0.0, 0.0]


@pytest.mark.parametrize("scene", TABLE1_SCENES)
def test_table1_sets_its_target_for_the_blend_and_the_others_keep_sacs(scene):
    for method in table1.methods(scene):
        config = C.validate(C.apply_overrides(EXPERIMENTS[scene], list(method.overrides)))
        blends = (config.policy == "composite" and config.composite.variant == "paper"
                  and config.composite.architecture in C.WEIGHTED_ARCHITECTURES)
        assert config.sac.target_entropy == (TABLE1_TARGET_ENTROPY[scene] if blends else None), method.slug
    # out of the ant composite's reach, -|A| = -8 would only let alpha grow
    assert TABLE1_TARGET_ENTROPY["ant_random_goal"] < -8.5


def _history(alphas, log_probs):
    return [{"epoch": i + 1, "alpha": list(a), "log_prob": list(lp)} for i, (a, lp) in enumerate(zip(alphas, log_probs))]


SAC_CONFIG = dataclasses.replace(C.Config(env="ant_random_goal"),
                                 sac=dataclasses.replace(C.SACConfig(), init_alpha=0.1))


def test_a_growing_alpha_under_an_unreached_target_is_named_once_per_trial():
    # trial 1: alpha 0.1 -> 12 with log pi 8.5 above the default target's 8 (action size 8)
    history = _history([[0.2, 2.0], [0.3, 6.0], [0.3, 12.0]], [[7.0, 8.5], [7.5, 8.6], [7.2, 8.4]])
    warning = runner.unreached_entropy_warning(SAC_CONFIG, history, action_size=8)
    assert warning is not None and "\n" not in warning
    assert "trial 1" in warning and "12" in warning and "sac.target_entropy=-8" in warning


@pytest.mark.parametrize("change", ["log pi once under", "alpha fell once", "alpha grew less", "too few epochs",
                                    "fixed alpha", "td3", "a lower target"])
def test_no_warning_where_the_target_is_reached_or_alpha_is_not_learned(change):
    alphas, log_probs = [[2.0], [6.0], [12.0]], [[8.5], [8.6], [8.4]]
    config, size = SAC_CONFIG, 8
    if change == "log pi once under":
        log_probs[1] = [7.9]
    elif change == "alpha fell once":
        alphas[1] = [1.0]
    elif change == "alpha grew less":
        alphas[-1] = [9.0]  # under 100 x 0.1
    elif change == "too few epochs":
        alphas, log_probs = alphas[:2], log_probs[:2]
    elif change == "fixed alpha":
        config = dataclasses.replace(config, sac=dataclasses.replace(config.sac, learn_alpha=False))
    elif change == "td3":
        config = dataclasses.replace(config, learner="td3")
    elif change == "a lower target":  # log pi 8.5 is under -(-16): the target is reached
        config = dataclasses.replace(config, sac=dataclasses.replace(config.sac, target_entropy=-16.0))
    assert runner.unreached_entropy_warning(config, _history(alphas, log_probs), size) is None


def test_the_script_refuses_an_unknown_scene_in_one_line(capsys):
    assert composite_entropy.main(["--scene", "nowhere"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "nowhere" in err and "ant_random_goal" in err
