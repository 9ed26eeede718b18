"""The hand-set weights of experiments/oracle_weights.py: Ant Maze's route round its wall, and
the weights' smoothing."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer.policies import smoothed_weights
from experiments import oracle_weights

GOAL = jnp.array([0.0, 16.0])


def test_the_maze_route_goes_right_then_up_then_left():
    xy = jnp.array([[0.0, 0.0],     # start: along the bottom corridor to its far end
                    [10.0, 1.0],    # still short of the right-hand column
                    [15.0, 2.0],    # in the column: up it
                    [16.0, 11.0],   # not yet level with the top corridor
                    [16.0, 13.0],   # in the top corridor: the goal
                    [3.0, 15.0]])
    want = np.array([[16.0, 0.0], [16.0, 0.0], [16.0, 16.0], [16.0, 16.0], [0.0, 16.0], [0.0, 16.0]])
    got = jax.jit(jax.vmap(oracle_weights._maze_target, in_axes=(0, None)))(xy, GOAL)
    np.testing.assert_allclose(got, want)


class _Scene:  # what _ant_weights reads of a scene: the observation's split and the torso's xy
    class split:
        skill = 3

    @staticmethod
    def path_xy(obs):
        return obs[..., 3:5]


def test_pointing_weights_favour_the_skill_along_the_route():
    names = ("up", "down", "left", "right")
    weigh = oracle_weights._ant_weights(names, "ant_maze")
    # torso at the start, then in the column, then in the top corridor; goal (0, 16) after it
    xy = np.array([[0.0, 0.0], [16.0, 4.0], [10.0, 16.0]])
    obs = np.concatenate([np.zeros((3, 3)), xy, np.tile(np.asarray(GOAL), (3, 1))], axis=-1)
    w = np.asarray(weigh(_Scene, jnp.asarray(obs)))
    assert [names[i] for i in w.argmax(axis=-1)] == ["right", "up", "left"]
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, rtol=1e-6)


def test_smoothed_weights_are_the_exponential_average_from_the_first_steps():
    steps = jnp.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])  # one skill, then the other

    def follow(smoothing):
        def step(previous, w):  # as oracle_weights.run follows them, from no weights at t = 0
            now = smoothed_weights(previous, w, smoothing)
            return now, now
        return jax.lax.scan(step, jnp.zeros(2), steps)[1]

    got = jax.jit(jax.vmap(follow))(jnp.array([1.0, 0.5]))
    np.testing.assert_allclose(got[0], steps)  # 1: no smoothing
    np.testing.assert_allclose(got[1, :, 1], [0.0, 0.5, 0.75, 0.875])  # halfway to the new skill each step
    np.testing.assert_allclose(got.sum(axis=-1), 1.0)


def test_bad_smoothing_is_refused_in_one_line():
    with pytest.raises(SystemExit, match=r"--smoothing must be in \(0, 1\] \(1: none\), got 1.5"):
        oracle_weights.run("ant_maze", 1, smoothing=1.5)
