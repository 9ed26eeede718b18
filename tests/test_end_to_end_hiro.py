"""The whole pipeline for HIRO: standard HIRO (a flat TD3 low level) learns the point-mass maze
through runner.run, on a 2-core CPU (the composite's end to end is test_end_to_end.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import train_quietly
from experiments.configs import POINTMASS_MAZE

# HIRO's CPU stand-in (issue 17): standard HIRO (flat TD3 low level) through the same runner
# on the point-mass maze, evaluated at the far goal. As experiments/configs.py's POINTMASS_MAZE
# (there, over 3 seeds, success reached 1.0 between 12k and 24k env steps per seed), two
# seeds, 14 epochs (here seed 0 succeeded from epoch 7, seed 1 from epoch 11 or 12), fewer
# evaluation episodes. results/hiro_pointmass_maze.md compares it with composite HIRO.
HIRO_E2E = dataclasses.replace(POINTMASS_MAZE, policy="flat",
                               train=dataclasses.replace(POINTMASS_MAZE.train, epochs=14, seeds=2, eval_episodes=8))


@pytest.mark.slow  # make test-all only; make test keeps test_hiro's goal, reward, correction and loop checks
@pytest.mark.optimized
def test_hiro_learns_the_pointmass_maze(tmp_path):
    final, log = train_quietly(HIRO_E2E, tmp_path, "hiro")
    assert final["eval_success"]["mean"] >= 0.5, final["eval_success"]
    assert final["eval_normalized_distance"]["mean"] < 0.5, final["eval_normalized_distance"]
    # the maze's dead end holds a policy that heads straight for the goal at about 0.8
    assert np.mean(log[0]["eval_success"]) == 0 and np.mean(log[0]["eval_normalized_distance"]) > 0.7
