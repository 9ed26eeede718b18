"""Skill training: task parameters, one program per family, behaviour checks, results files,
and every shipped skill file loaded and checked against its scene."""

from __future__ import annotations

import dataclasses
import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from composer import config as C
from composer import runner
from composer import skill_training as ST
from composer import skills as skill_files
from envs_mjx import registry

from conftest import TINY_FLAT


# ---- task parameters ------------------------------------------------------------------------
@pytest.mark.parametrize("family", registry.known_skill_families())
def test_family_tasks_differ_only_in_task_parameters(family):
    """What lets a family's skills train in one vmapped program."""
    tasks, groups, together = ST._tasks(family, registry.skill_names(family))
    assert together and groups == [registry.skill_names(family)], family
    base = tasks[groups[0][0]]
    for name, task in tasks.items():
        clone = base.with_task_params(task.task_params)
        for k, v in task.task_params.items():
            np.testing.assert_array_equal(np.asarray(getattr(clone, k)), np.asarray(v))
        assert clone.mj_model is base.mj_model  # same physics, no copy


def test_with_task_params_refuses_unknown_names():
    env = registry.make_skill_task("pointmass", "up")
    with pytest.raises(ValueError, match="direction"):
        env.with_task_params({"speed": jnp.ones(())})


def test_task_parameters_change_the_reward_under_vmap(pm_reset):
    """pointmass 'up' given 'right''s direction pays like 'right', traced under jit and vmap."""
    up, right = registry.make_skill_task("pointmass", "up"), registry.make_skill_task("pointmass", "right")
    params = jax.tree.map(lambda *x: jnp.stack(x), up.task_params, right.task_params)
    state = up.reset(jax.random.key(0))

    def reward(p):
        return up.with_task_params(p).step(state, jnp.array([1.0, 0.0])).reward

    got = jax.jit(jax.vmap(reward))(params)
    np.testing.assert_allclose(got[1], right.step(state, jnp.array([1.0, 0.0])).reward, rtol=1e-6)
    assert got[1] > got[0]  # pushing right pays the right skill, not the up skill


def test_trial_params_are_task_major():
    params, labels = runner.trial_params({"a": {"x": np.zeros(2)}, "b": {"x": np.ones(2)}}, seeds=3)
    assert labels == ["a/seed0", "a/seed1", "a/seed2", "b/seed0", "b/seed1", "b/seed2"]
    np.testing.assert_array_equal(params["x"][:, 0], [0, 0, 0, 1, 1, 1])
    assert runner.trial_params(None, 2) == ({}, ["seed0", "seed1"])


# ---- checks ---------------------------------------------------------------------------------
def test_checks_absolute_and_relative():
    figures = {"eval_mean_velocity_along": 1.2, "eval_drift_across": 0.3, "eval_episode_fraction": 0.95}
    ok = ST.check("ant", "up", figures)
    assert [c["passed"] for c in ok] == [True, True, True]
    assert ok[1]["threshold"] == pytest.approx(0.4)  # a third of 1.2
    bad = ST.check("ant", "up", {"eval_mean_velocity_along": 0.9, "eval_drift_across": 0.5,
                                 "eval_episode_fraction": 0.5})
    assert [c["passed"] for c in bad] == [False, False, False]
    assert ST._score(ok) > ST._score(bad)
    # among trials failing the same check, the one nearest to passing it wins, not the fastest
    fast = ST.check("ant", "up", {"eval_mean_velocity_along": 1.6, "eval_drift_across": 0.1,
                                  "eval_episode_fraction": 0.55})
    steady = ST.check("ant", "up", {"eval_mean_velocity_along": 1.1, "eval_drift_across": 0.1,
                                    "eval_episode_fraction": 0.85})
    assert ST._score(steady) > ST._score(fast)
    assert ST.check("pusher", "down", {"eval_distance": 0.05})[0]["passed"]
    run = ST.check("halfcheetah", "run", {"eval_mean_velocity_x": 11.0, "eval_mean_upright": 0.06})
    assert [c["passed"] for c in run] == [True, False]  # fast, but on its back


def test_evaluation_overrides_are_task_parameters():
    """The evaluation's end rule (a hop is no fall) must name real task parameters of every skill."""
    for family, overrides in ST.EVALUATION_PARAMS.items():
        for name in registry.skill_names(family):
            task = registry.make_skill_task(family, name)
            assert set(overrides) <= set(task.task_param_names), (family, name)
            params = ST.evaluation_params(family, task)
            assert set(params) == set(task.task_params) and all(params[k] == v for k, v in overrides.items())


def test_every_skill_has_checks():
    for family in registry.known_skill_families():
        for name in registry.skill_names(family):
            assert ST.CHECKS[family][name], (family, name)


# ---- a whole family in one program, on the CPU --------------------------------------------------
@pytest.mark.slow  # make test-all only; make test keeps task parameters under vmap, the shipped skills' checks
def test_train_skills_one_program_saves_checked_files(tmp_path):
    cfg = dataclasses.replace(TINY_FLAT, runs_dir=str(tmp_path / "runs"),
                              train=dataclasses.replace(TINY_FLAT.train, seeds=1, epochs=1))
    saved = ST.train_skills("pointmass", cfg, names=["up", "left"], out_dir=tmp_path / "skills",
                            results=tmp_path / "results", log=lambda *_: None)
    assert [p.name for p in saved] == ["up.json", "left.json"]
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1  # both skills in one run, one program
    for name in ("up", "left"):
        skill = skill_files.load("pointmass", name, tmp_path / "skills")
        m = skill.manifest
        assert m["training"]["trained_with"] == ["up", "left"]
        assert m["evaluation"]["episodes"] == ST.FINAL_EPISODES
        assert [c["figure"] for c in m["evaluation"]["checks"]] == ["eval_mean_velocity_along",
                                                                     "eval_drift_across"]
        assert m["evaluation"]["passed"] == all(c["passed"] for c in m["evaluation"]["checks"])
    data = json.loads((tmp_path / "results" / "skills.json").read_text())
    assert set(data["skills"]) == {"pointmass/up", "pointmass/left"}
    assert "pointmass/left" in (tmp_path / "results" / "skills.md").read_text()
    # a fresh evaluation of the saved files reproduces the recorded one (same key, same program)
    again = ST.evaluate_skills("pointmass", [skill_files.load("pointmass", n, tmp_path / "skills")
                                             for n in ("up", "left")])
    for name, figures in zip(("up", "left"), again):
        recorded = skill_files.load("pointmass", name, tmp_path / "skills").manifest["evaluation"]
        assert figures["eval_return"] == pytest.approx(recorded["eval_return"], rel=1e-5)


# ---- every shipped skill, loaded on the CPU and checked against its scene ------------------------
SHIPPED = [(f, n) for f in registry.known_skill_families() for n in registry.skill_names(f)
           if (skill_files.SHIPPED_DIR / f / f"{n}.json").exists()]


@pytest.mark.parametrize("family,name", SHIPPED, ids=[f"{f}/{n}" for f, n in SHIPPED])
def test_shipped_skill_matches_its_scene(family, name):
    skill = skill_files.load(family, name)
    task = registry.make_skill_task(family, name)
    m = skill.manifest
    assert m["scene"] == family and m["task"] == task.name and m["name"] == name
    assert m["network"]["observation_size"] == task.split.skill == m["observation"]["size"]
    assert m["network"]["action_size"] == task.action_size
    mean, log_std = skill.distribution(jnp.zeros((2, task.split.skill)))
    assert mean.shape == (2, task.action_size) and bool(jnp.all(jnp.isfinite(mean)))
    for composite in [t for t in registry.known_scenes() if registry.skill_family(t) == family]:
        env = _composite_scene(composite)  # every task that composes this family takes the skill
        skill_files.SkillSet([skill]).check_scene(composite, env.split.skill, env.action_size)


@functools.lru_cache(maxsize=None)
def _composite_scene(name):
    return registry.make(name)


def test_shipped_skills_cover_every_family_with_results():
    """Every family the issue names ships its skills, and results/skills.json records them."""
    import pathlib

    results = pathlib.Path(__file__).parent.parent / "results" / "skills.json"
    data = json.loads(results.read_text())
    for family, name in SHIPPED:
        entry = data["skills"][f"{family}/{name}"]
        assert entry["evaluation"]["checks"], (family, name)
        assert entry["device"]


def test_a_skill_that_missed_its_checks_loads_with_a_warning(tmp_path):
    skill = skill_files.load("pointmass", "up")
    checks = [{"figure": "eval_mean_velocity_along", "value": 0.5, "op": ">=", "threshold": 0.9, "passed": False}]
    bad = dict(skill.manifest, evaluation={"checks": checks, "passed": False})
    skill_files.save(skill_files.Skill(bad, skill.params), tmp_path / "pointmass")
    with pytest.warns(skill_files.SkillQualityWarning, match=r"eval_mean_velocity_along = 0.500 \(needs >= 0.900\)"):
        skill_files.load("pointmass", "up", tmp_path)


def test_manifest_for_another_scene_is_refused(tmp_path):
    skill = skill_files.load("pointmass", "up")
    bad = dict(skill.manifest, scene="ant")
    skill_files.save(skill_files.Skill(bad, skill.params), tmp_path / "pointmass")
    with pytest.raises(skill_files.SkillError, match="trained for scene 'ant'"):
        skill_files.load("pointmass", "up", tmp_path)
    C.validate(TINY_FLAT)  # the shared tiny config is untouched


def test_sweep_grid():
    from experiments import skill_sweep

    task = registry.make_skill_task("ant", "up")
    grid = skill_sweep.parse_grid(["survive_reward=0.25,1", "control_cost=0.01,0.5"], task)
    assert grid == {"survive_reward": [0.25, 1.0], "control_cost": [0.01, 0.5]}
    chosen = skill_sweep.settings(grid)
    assert len(chosen) == 4 and {"survive_reward": 1.0, "control_cost": 0.01} in chosen
    assert skill_sweep.label(chosen[0]) == "survive_reward=0.25,control_cost=0.01"
    for bad, message in ((["direction=1,2"], "not direction"), (["speed=1"], "sweeps"),
                         (["survive_reward=a"], "comma-separated numbers"), ([], "at least one")):
        with pytest.raises(SystemExit, match=message):
            skill_sweep.parse_grid(bad, task)
    # A config override written after --grid (argparse gives it to --grid) is a config override.
    assert skill_sweep.split_overrides(["min_upright=0,0.5", "train.seeds=2", "tilt_cost=0.5"]) == (
        ["min_upright=0,0.5", "tilt_cost=0.5"], ["train.seeds=2"])
    with pytest.raises(SystemExit) as exit_info:  # and a bad one is refused there, before training
        skill_sweep.main(["--env", "ant", "--grid", "min_upright=0,0.5", "train.bogus=1"])
    assert exit_info.value.code == 2


@pytest.mark.slow  # make test-all only; make test keeps the shipped skills' checks
def test_ant_falls_merges_its_figures(tmp_path):
    """The fall diagnosis runs on the shipped low-torque skills and keeps the file's other keys."""
    from experiments import ant_falls

    out = tmp_path / "attempts.json"
    out.write_text(json.dumps({"attempts": ["kept"]}))
    args = ["--family", "ant_low_torque", "--skills", "up", "--label", "G", "--episodes", "2", "--out", str(out)]
    assert ant_falls.main(args) == 0
    data = json.loads(out.read_text())
    assert data["attempts"] == ["kept"] and list(data["falls"]["G"]["skills"]) == ["up"]
    f = data["falls"]["G"]["skills"]["up"]
    assert 0 <= f["upside_down"] <= f["falls"] <= f["episodes"] == 2 and len(f["detail"]) == f["falls"]
    assert 0 < f["mean_abs_action"] <= 1 and 0 <= f["fraction_of_actions_beyond_0.9"] <= 1
    assert 0 < f["fraction_of_episode_up"] <= 1 and (f["falls"] > 0 or f["fraction_of_episode_up"] == 1)
