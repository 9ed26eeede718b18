"""Evaluation's per-goal figures for scenes with a fixed set of goals (Cross Maze, the point mass)."""

import jax
import jax.numpy as jnp
import numpy as np

from composer.training import goal_shares, per_goal_means

GOALS = jnp.array([[6.0, -6.0], [6.0, 6.0], [12.0, 0.0]])


def _figures(episode_goal, success, distance):
    return per_goal_means(goal_shares(episode_goal, GOALS, {"success": success, "normalized_distance": distance}))


def test_each_goal_gets_the_mean_of_its_own_episodes_and_its_share():
    goal = jnp.array([[6.0, -6.0], [12.0, 0.0], [6.0, -6.0], [12.0, 0.0]])
    f = jax.jit(_figures)(goal, jnp.array([1.0, 0.0, 1.0, 1.0]), jnp.array([0.10, 0.90, 0.12, 0.08]))
    np.testing.assert_allclose([f[f"eval_goal{i}_fraction"] for i in range(3)], [0.5, 0.0, 0.5])
    np.testing.assert_allclose(f["eval_goal0_success"], 1.0)
    np.testing.assert_allclose(f["eval_goal0_normalized_distance"], 0.11, rtol=1e-6)
    np.testing.assert_allclose(f["eval_goal2_success"], 0.5)
    np.testing.assert_allclose(f["eval_goal2_normalized_distance"], 0.49, rtol=1e-6)
    # a goal no episode had reads 0, and its share says so
    assert float(f["eval_goal1_success"]) == 0.0 and float(f["eval_goal1_fraction"]) == 0.0
    assert not any(k.startswith("weighted") for k in f)


def test_the_shares_weighted_by_episodes_give_the_overall_mean_back():
    key = jax.random.key(0)
    goal = GOALS[jax.random.randint(key, (32,), 0, 3)]
    distance = jax.random.uniform(jax.random.key(1), (32,))
    f = _figures(goal, jnp.zeros(32), distance)
    overall = sum(f[f"eval_goal{i}_fraction"] * f[f"eval_goal{i}_normalized_distance"] for i in range(3))
    np.testing.assert_allclose(overall, jnp.mean(distance), rtol=1e-5)


def test_an_episode_belongs_to_the_goal_nearest_its_own_and_higher_goal_dims_are_cut():
    goals3 = jnp.concatenate([GOALS, jnp.zeros((3, 1))], axis=1)  # a set with a z column
    goal = jnp.array([[6.01, 5.99], [11.9, 0.1]])
    f = per_goal_means(goal_shares(goal, goals3, {"success": jnp.array([1.0, 0.0])}))
    np.testing.assert_allclose([f[f"eval_goal{i}_fraction"] for i in range(3)], [0.0, 0.5, 0.5])


def test_under_vmap_over_trials():
    goal = jnp.stack([GOALS[jnp.array([0, 1])], GOALS[jnp.array([2, 2])]])
    success = jnp.array([[1.0, 0.0], [1.0, 1.0]])
    f = jax.jit(jax.vmap(_figures))(goal, success, jnp.ones((2, 2)))
    np.testing.assert_allclose(f["eval_goal0_success"], [1.0, 0.0])
    np.testing.assert_allclose(f["eval_goal1_success"], [0.0, 0.0])
    np.testing.assert_allclose(f["eval_goal2_success"], [0.0, 1.0])
    np.testing.assert_allclose(f["eval_goal2_fraction"], [0.0, 1.0])


def test_the_registry_names_the_goals_of_every_scene_that_has_a_fixed_set_and_no_other():
    from envs_mjx import registry

    for name in registry.known_scenes():
        scene, named = registry.make(name), registry.fixed_goals(name)
        if hasattr(scene, "goals"):
            np.testing.assert_allclose(np.asarray(scene.goals), np.asarray(named), err_msg=name)
        else:
            assert named is None, name


def test_the_table_shows_each_goal_of_the_rows_that_carry_them():
    from experiments.comparison import fallen_line, goal_rows, saturation_line

    def figure(mean, std=0.0):
        return {"mean": mean, "std": std}

    final = {"eval_goal0_fraction": figure(0.5), "eval_goal0_success": figure(1.0),
             "eval_goal0_normalized_distance": figure(0.11, 0.01),
             "eval_goal1_fraction": figure(0.5), "eval_goal1_success": figure(0.8, 0.1),
             "eval_goal1_normalized_distance": figure(0.2, 0.05)}
    rows = [{"method": "composite SAC (ours)", "complete": True, "final": final},
            {"method": "flat SAC", "complete": True, "final": {}},  # measured before rows carried them
            {"method": "TRPO", "complete": False, "epochs_done": 3, "epochs": 20}]
    lines = goal_rows(rows, [(6.0, -6.0), (6.0, 6.0)])
    assert lines[0] == "| method | goal (6, -6) | goal (6, 6) |"
    assert lines[2:] == ["| composite SAC (ours) | 1.00 ± 0.00 success, 0.11 ± 0.01 distance (50% of episodes) | "
                         "0.80 ± 0.10 success, 0.20 ± 0.05 distance (50% of episodes) |"]
    assert goal_rows(rows[1:], [(6.0, -6.0)]) == [] and goal_rows(rows, []) == []
    # an ant scene's rows also say how many of each goal's episodes ended with the ant fallen
    final.update(eval_goal0_fallen=figure(0.0), eval_goal1_fallen=figure(0.15, 0.05), eval_fallen=figure(0.08, 0.02))
    assert goal_rows(rows, [(6.0, -6.0), (6.0, 6.0)])[2] == (
        "| composite SAC (ours) | 1.00 ± 0.00 success, 0.11 ± 0.01 distance, 0.00 ± 0.00 fallen (50% of episodes) | "
        "0.80 ± 0.10 success, 0.20 ± 0.05 distance, 0.15 ± 0.05 fallen (50% of episodes) |")
    assert fallen_line(rows) == ["Evaluation episodes that ended with the ant fallen (it cannot reach the goal "
                                 "then): composite SAC (ours) 0.08 ± 0.02."]
    assert fallen_line(rows[1:]) == []
    final.update(eval_action_saturation=figure(0.31, 0.04))
    assert saturation_line(rows) == ["Evaluation action components at their bound (|a| > 0.99: how near "
                                     "bang-bang the policy acts): composite SAC (ours) 0.31 ± 0.04."]
    assert saturation_line(rows[1:]) == []


def test_an_ant_goal_task_names_fallen_for_its_episodes_and_evaluation_reports_it_per_goal():
    """The scene lists the figures kept per episode (``episode_metrics``): Cross Maze's
    evaluation gives each goal's share of falls; a scene that lists none keeps success only."""
    from composer.training import make_evaluation
    from composer.types import Learner
    from envs_mjx import registry

    scene = registry.make_evaluation("ant_cross_maze")
    assert scene.episode_metrics == ("success", "fallen")
    # a learner that only stands still: evaluation reads act_deterministic alone
    still = Learner(init=None, act=None, update=None,
                    act_deterministic=lambda state, obs: (jnp.zeros((obs.shape[0], scene.action_size)), {}))
    _, evaluate = make_evaluation(scene, still, episode_length=2, eval_episodes=6)
    figures = jax.jit(evaluate)((), jax.random.key(0))
    shares = [float(figures[f"eval_goal{i}_fraction"]) for i in range(3)]
    np.testing.assert_allclose(sum(shares), 1.0, rtol=1e-6)
    for i in range(3):  # standing still, no ant falls in two steps, at any goal
        assert float(figures[f"eval_goal{i}_fallen"]) == 0.0
    assert float(figures["eval_fallen"]) == 0.0
    assert float(figures["eval_action_saturation"]) == 0.0  # zeros are nowhere near the bound
    assert not hasattr(registry.make_evaluation("pusher"), "episode_metrics")


def test_evaluation_reports_the_share_of_actions_at_their_bound():
    """eval_action_saturation: the share of action components beyond ±0.99, over live steps."""
    from composer.training import make_evaluation
    from composer.types import Learner
    from envs_mjx import registry

    scene = registry.make_evaluation("pointmass")  # two action components
    assert scene.action_size == 2
    half = Learner(init=None, act=None, update=None,
                   act_deterministic=lambda state, obs: (jnp.tile(jnp.array([1.0, -0.5]), (obs.shape[0], 1)), {}))
    _, evaluate = make_evaluation(scene, half, episode_length=3, eval_episodes=4)
    np.testing.assert_allclose(jax.jit(evaluate)((), jax.random.key(0))["eval_action_saturation"], 0.5, rtol=1e-6)
    both = half._replace(act_deterministic=lambda state, obs: (jnp.tile(jnp.array([-1.0, 0.995]), (obs.shape[0], 1)), {}))
    _, evaluate = make_evaluation(scene, both, episode_length=3, eval_episodes=4)
    np.testing.assert_allclose(jax.jit(evaluate)((), jax.random.key(0))["eval_action_saturation"], 1.0, rtol=1e-6)
