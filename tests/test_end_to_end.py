"""The whole pipeline: composite SAC (attention, paper variant) learns the multi-goal point
mass from the shipped skills, through runner.run, on a 2-core CPU (test_end_to_end_hiro.py:
standard HIRO learns the point-mass maze; a file of its own, so make test-all's two workers
train both at once)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from composer import config as C
from conftest import train_quietly
from experiments.configs import POINTMASS

# The paper's model at a quarter of its width, a higher learning rate, shorter horizon and
# more gradient updates per env step than experiments/configs.py: the smallest job found to
# reach the goals reliably. Over 12 trials (train.seed 0-3, 3 seeds each) success reached
# 1.0 by epoch 5-8 in every trial; at epoch 10 the worst trial had 0.82 (normalised distance
# 0.45, the others 0.17-0.18), hence 12 epochs and the margins below.
E2E = dataclasses.replace(
    POINTMASS,
    sac=dataclasses.replace(POINTMASS.sac, learning_rate=1e-3, batch_size=64, discount=0.9, hidden=(64, 64)),
    composite=C.CompositeConfig(architecture="attention", variant="paper", lstm_units=32, attention_units=32,
                                decoder_layers=(64,)),
    train=dataclasses.replace(POINTMASS.train, num_envs=16, epochs=12, steps_per_epoch=800, updates_per_step=8,
                              warmup_steps=500, buffer_size=20_000, eval_episodes=50, seeds=2),
)


@pytest.mark.slow  # make test-all only; make test keeps test_sac's learners learn the one-step problem; test_runner trains composites
@pytest.mark.optimized
def test_composite_learns_pointmass(tmp_path):
    final, log = train_quietly(E2E, tmp_path, "e2e")
    assert final["eval_success"]["mean"] >= 0.8, final["eval_success"]
    # the success radius is 1 of the 5 to the goal: a run that reaches every goal scores about 0.18
    assert final["eval_normalized_distance"]["mean"] < 0.4, final["eval_normalized_distance"]
    assert np.all(np.asarray(final["eval_success"]["per_seed"]) >= 0.5)
    # learning, not luck: the first epoch's policy was far worse
    assert np.mean(log[0]["eval_success"]) < final["eval_success"]["mean"]
    assert (tmp_path / "e2e" / "attention.png").stat().st_size > 10_000
    assert (tmp_path / "e2e" / "learning_curve.png").exists()
