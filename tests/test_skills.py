"""The shipped point-mass skill files: manifests, recorded and actual behaviour, and errors."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import skills as skill_files
from envs_mjx import pointmass as pm

NAMES = ("up", "down", "left", "right")
MANIFEST_KEYS = {"format", "name", "scene", "task", "observation", "network", "training", "versions", "evaluation"}


@pytest.mark.parametrize("name", NAMES)
def test_shipped_skill_manifest(name, pointmass):
    skill = skill_files.load("pointmass", name)
    m = skill.manifest
    assert set(m) >= MANIFEST_KEYS
    assert m["format"] == skill_files.FORMAT_VERSION
    assert m["name"] == skill.name == name
    assert m["scene"] == "pointmass" and m["task"] == f"pointmass_{name}"
    assert m["observation"]["size"] == pointmass.split.skill == 4
    assert m["observation"]["slice"] == [0, 4]
    assert m["network"]["kind"] in skill_files.NETWORK_KINDS
    assert m["network"]["observation_size"] == 4 and m["network"]["action_size"] == pointmass.action_size == 2
    assert set(m["versions"]) >= {"jax", "mujoco", "flax"}
    assert m["training"]["algorithm"] == "sac"
    # the recorded evaluation: the skill moves along its direction at nearly the top speed 1
    assert m["evaluation"]["eval_velocity_along"] > 0.9
    mean, log_std = skill.distribution(jnp.zeros((3, 4)))
    assert mean.shape == (3, 2) and log_std.shape == (3, 2)


@pytest.mark.parametrize("name", NAMES)
def test_skill_moves_the_mass_in_its_direction(name, skill_tasks):
    task = skill_tasks(name)
    final, traj = task.rollout()
    direction = np.array(pm.DIRECTIONS[name])
    start = traj["obs"][0, :2]
    moved = np.asarray(final.pipeline_state.qpos) - start
    along = moved @ direction
    across = abs(moved @ np.array([-direction[1], direction[0]]))
    # 10 steps of 0.25 s at up to speed 1 (the velocity actuator needs a step to get going)
    assert along > 0.7 * task.steps * task.env.dt, f"{name}: moved {moved}"
    assert across < 0.5 * along  # mostly along its direction (sideways drift costs the skill little)
    assert np.mean(traj["metrics"]["velocity_along"][2:]) > 0.9
    assert np.all(traj["reward"][2:] > 0.7)


def test_missing_skill_names_the_directory(tmp_path):
    with pytest.raises(skill_files.SkillError) as err:
        skill_files.load("pointmass", "jump")
    msg = str(err.value)
    assert "'jump'" in msg and str(skill_files.SHIPPED_DIR / "pointmass") in msg
    assert "down, left, right, up" in msg  # the skills that are there
    with pytest.raises(skill_files.SkillError) as err:
        skill_files.load("pointmass", "up", root=tmp_path)
    assert str(tmp_path / "pointmass") in str(err.value) and "none" in str(err.value)


def test_check_scene_mismatch_names_both_shapes(skill_set):
    skill_set.check_scene("pointmass", 4, 2)  # fits: no error
    with pytest.raises(skill_files.SkillError) as err:
        skill_set.check_scene("ant", 27, 8)
    msg = str(err.value)
    assert "size 4" in msg and "in 2 dimensions" in msg  # the skills' shapes
    assert "size 27" in msg and "actions of size 8" in msg and "'ant'" in msg  # the scene's


def test_save_load_round_trip(tmp_path):
    up = skill_files.load("pointmass", "up")
    path = skill_files.save(skill_files.Skill(dict(up.manifest, name="up_copy"), up.params), tmp_path / "pointmass")
    assert path == tmp_path / "pointmass" / "up_copy.json"
    assert (tmp_path / "pointmass" / "up_copy.msgpack").exists()
    assert not list((tmp_path / "pointmass").glob(".*")), "no temporary files left behind"
    back = skill_files.load("pointmass", "up_copy", root=tmp_path)
    assert back.manifest == dict(up.manifest, name="up_copy")
    jax.tree.map(np.testing.assert_array_equal, back.params, up.params)
    obs = jax.random.normal(jax.random.key(0), (5, 4))
    jax.tree.map(np.testing.assert_array_equal, back.distribution(obs), up.distribution(obs))
    assert skill_files.load_set("pointmass", ["up_copy"], root=tmp_path).names == ["up_copy"]


def test_load_refuses_bad_manifests(tmp_path):
    up = skill_files.load("pointmass", "up")
    skill_files.save(skill_files.Skill(dict(up.manifest, name="wrong_scene", scene="ant"), up.params), tmp_path / "pointmass")
    with pytest.raises(skill_files.SkillError, match="trained for scene 'ant'"):
        skill_files.load("pointmass", "wrong_scene", root=tmp_path)
    skill_files.save(skill_files.Skill(dict(up.manifest, name="old", format=0), up.params), tmp_path / "pointmass")
    with pytest.raises(skill_files.SkillError, match="format"):
        skill_files.load("pointmass", "old", root=tmp_path)
    # parameters that do not fit the manifest's network
    net = dict(up.manifest["network"], hidden=[8, 8])
    skill_files.save(skill_files.Skill(dict(up.manifest, name="bad_net", network=net), up.params), tmp_path / "pointmass")
    with pytest.raises(skill_files.SkillError, match="do not match|differ"):
        skill_files.load("pointmass", "bad_net", root=tmp_path)


def test_manifest_is_json(tmp_path):
    m = skill_files.make_manifest(name="x", scene="pointmass", task="t", observation_size=4, action_size=2,
                                  hidden=(8,), training={"algorithm": "sac"}, evaluation={"eval_return": 1.0})
    assert set(m) == MANIFEST_KEYS
    assert json.loads(json.dumps(m)) == m
    assert m["network"]["hidden"] == [8]
