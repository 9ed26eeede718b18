"""Config overrides, validation, serialisation, and the command line's refusals."""

from __future__ import annotations

import dataclasses
import json

import pytest

from composer import cli
from composer import config as C
from envs_mjx import registry


def test_overrides_convert_types_on_nested_fields():
    cfg = C.apply_overrides(C.Config(), [
        "sac.batch_size=64",  # int
        "train.buffer_size=1e4",  # int written as a float
        "sac.learning_rate=1e-3",  # float
        "sac.value_network=true",  # bool
        "sac.learn_alpha=no",
        "sac.hidden=32,16",  # tuple
        "composite.decoder_layers=(8, 4)",
        "sac.target_entropy=-1.5",  # Optional[float]
        "train.episode_length=none",  # Optional[int] back to None
        "skills=up,left",  # Optional[tuple[str, ...]]
        "composite.architecture=no_brnn",  # str
        "run_name=abc",
    ])
    assert cfg.sac.batch_size == 64 and isinstance(cfg.sac.batch_size, int)
    assert cfg.train.buffer_size == 10_000 and isinstance(cfg.train.buffer_size, int)
    assert cfg.sac.learning_rate == 1e-3 and isinstance(cfg.sac.learning_rate, float)
    assert cfg.sac.value_network is True and cfg.sac.learn_alpha is False
    assert cfg.sac.hidden == (32, 16) and cfg.composite.decoder_layers == (8, 4)
    assert cfg.sac.target_entropy == -1.5
    assert cfg.train.episode_length is None
    assert cfg.skills == ("up", "left")
    assert cfg.composite.architecture == "no_brnn" and cfg.run_name == "abc"
    # untouched fields keep their defaults, and the input config is unchanged (frozen dataclasses)
    assert cfg.sac.tau == C.SACConfig().tau and C.Config().sac.batch_size == 256
    assert C.apply_overrides(C.Config(), ["train.episode_length=7"]).train.episode_length == 7


@pytest.mark.parametrize("word,pattern", [
    ("sac.batch_size=abc", "expected a value of type int"),
    ("sac.batch_size=2.5", "expected a value of type int"),
    ("sac.learning_rate=fast", "expected a value of type float"),
    ("sac.value_network=maybe", "expected a value of type bool"),
    ("sac.hidden=32,x", "expected a value of type int"),
    ("sac.batch_size", "not of the form"),
    ("sac=1", "is a section"),
    ("env.name=x", "has no sub-fields"),
])
def test_bad_override_values(word, pattern):
    with pytest.raises(C.ConfigError, match=pattern):
        C.apply_overrides(C.Config(), [word])


def test_unknown_fields_name_the_available_ones():
    with pytest.raises(C.ConfigError) as err:
        C.apply_overrides(C.Config(), ["sac.learnig_rate=1e-3"])
    msg = str(err.value)
    assert "sac.learnig_rate" in msg
    for name in ("learning_rate", "discount", "tau", "batch_size", "value_network"):
        assert name in msg
    with pytest.raises(C.ConfigError) as err:
        C.apply_overrides(C.Config(), ["trian.seeds=2"])
    for name in ("env", "policy", "sac", "composite", "train", "run_name"):
        assert name in str(err.value)


def _with(**changes):
    cfg = C.Config()
    for path, value in changes.items():
        section, name = path.split("__")
        cfg = dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section), **{name: value})})
    return cfg


@pytest.mark.parametrize("changes,pattern", [
    ({"sac__batch_size": 0}, r"sac.batch_size must be > 0"),
    ({"sac__batch_size": -4}, r"sac.batch_size must be > 0"),
    ({"composite__temperature": 0.0}, r"composite.temperature must be > 0"),
    ({"composite__temperature": -0.5}, r"composite.temperature must be > 0"),
    ({"sac__learning_rate": 0.0}, r"sac.learning_rate must be > 0"),
    ({"train__buffer_size": 100}, r"train.buffer_size \(100\) is smaller than one batch \(sac.batch_size=256\)"),
    ({"sac__discount": 1.5}, r"sac.discount must be in \[0, 1\]"),
    ({"sac__tau": 0.0}, r"sac.tau"),
    ({"train__steps_per_epoch": 8}, r"at least train.num_envs"),
    ({"train__episode_length": 0}, r"episode_length"),
    ({"sac__hidden": (64, 0)}, r"positive"),
])
def test_validate_refuses(changes, pattern):
    with pytest.raises(C.ConfigError, match=pattern):
        C.validate(_with(**changes))


def test_validate_names_accepted_values():
    with pytest.raises(C.ConfigError) as err:
        C.validate(_with(composite__architecture="transformer"))
    assert "'transformer'" in str(err.value)
    assert all(a in str(err.value) for a in C.ARCHITECTURES)
    with pytest.raises(C.ConfigError) as err:
        C.validate(_with(composite__variant="mine"))
    assert all(v in str(err.value) for v in C.VARIANTS)
    with pytest.raises(C.ConfigError, match="composite, flat"):
        C.validate(dataclasses.replace(C.Config(), policy="hiro"))


def test_validate_accepts_defaults_and_experiments():
    from experiments import configs

    for cfg in (C.Config(), *configs.EXPERIMENTS.values(), *configs.SKILLS.values()):
        assert C.validate(cfg) is cfg


def test_dict_round_trip():
    cfg = C.apply_overrides(C.Config(), ["skills=up,down", "sac.hidden=8,8", "sac.target_entropy=-2",
                                         "composite.variant=released", "train.episode_length=30"])
    assert C.from_dict(C.to_dict(cfg)) == cfg
    # through JSON, where tuples become lists
    back = C.from_dict(json.loads(C.dumps(cfg)))
    assert back == cfg
    assert isinstance(back.sac.hidden, tuple) and isinstance(back.skills, tuple)
    assert isinstance(back.composite.decoder_layers, tuple)
    assert C.from_dict(json.loads(C.dumps(C.Config()))) == C.Config()


def test_from_dict_keeps_defaults_for_missing_fields():
    cfg = C.from_dict({"env": "pointmass", "sac": {"batch_size": 32}})
    assert cfg.sac.batch_size == 32 and cfg.sac.tau == C.SACConfig().tau and cfg.train == C.TrainConfig()


def test_from_dict_refuses_unknown_keys():
    with pytest.raises(C.ConfigError, match="batchsize.*fields: .*batch_size"):
        C.from_dict({"sac": {"batchsize": 32}})
    with pytest.raises(C.ConfigError, match="trian"):
        C.from_dict({"trian": {}})


def test_a_removed_field_loads_only_at_the_behaviour_kept_and_cannot_be_set():
    # runs saved while sac.fused_policy_pass and sac.flat_optimizer existed hold them at False
    saved = json.loads(C.dumps(C.Config()))
    saved["sac"].update(fused_policy_pass=False, flat_optimizer=False)
    assert C.from_dict(saved) == C.Config()
    assert saved["sac"]["fused_policy_pass"] is False  # the caller's dict is left as it was
    saved["sac"]["flat_optimizer"] = True
    with pytest.raises(C.ConfigError, match=r"^SACConfig.flat_optimizer=True can no longer be loaded: .*"
                                            r"results/PERF.md\); only False, the behaviour kept, loads$"):
        C.from_dict(saved)
    with pytest.raises(C.ConfigError, match=r"^'sac.fused_policy_pass' was removed: one policy pass .*H200"):
        C.apply_overrides(C.Config(), ["sac.fused_policy_pass=false"])


# ---- the command line -----------------------------------------------------------------


@pytest.fixture
def no_training(monkeypatch):
    """Fails the test if the CLI gets as far as building or running anything."""
    from composer import runner

    def refuse(*args, **kwargs):
        raise AssertionError("the CLI should have refused before building anything")

    monkeypatch.setattr(runner, "run", refuse)
    monkeypatch.setattr(runner, "build", refuse)


def test_cli_unknown_env(capsys, no_training):
    assert cli.main(["train", "--env", "nope", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "pointmass" in err and "ant_push" in err
    assert cli.main(["skills", "--env", "ant_push"]) == 2  # a task, not a skill family
    assert "ant_low_torque" in capsys.readouterr().err


def test_cli_scene_without_a_tuned_config_gets_the_defaults():
    from experiments import configs

    assert cli._experiment("pointmass", configs.EXPERIMENTS, registry.known_scenes()) is configs.POINTMASS
    cfg = cli._experiment("ant_maze_low_torque", configs.EXPERIMENTS, registry.known_scenes())
    assert cfg == C.Config(env="ant_maze_low_torque")
    # Table 1's scenes have theirs
    assert cli._experiment("ant_cross_maze", configs.EXPERIMENTS, registry.known_scenes()) == \
        dataclasses.replace(configs.TABLE1, env="ant_cross_maze",
                            sac=dataclasses.replace(configs.TABLE1.sac, target_entropy=-16.0))
    # HIRO's scenes have theirs, under the names users type too
    assert cli._experiment("antpush", configs.EXPERIMENTS, registry.known_scenes()) is configs.EXPERIMENTS["ant_push"]
    assert cli._experiment("ant", configs.SKILLS, registry.known_skill_families()) is configs.ANT_SKILLS
    # every skill family has its config
    for family in registry.known_skill_families():
        assert cli._experiment(family, configs.SKILLS, registry.known_skill_families()).env == family


@pytest.mark.parametrize("argv,pattern", [
    (["train", "sac.batch_size=abc"], "expected a value of type int"),
    (["train", "sac.bach_size=64"], "unknown config field"),
    (["train", "composite.architecture=transformer"], "attention"),
    (["train", "train.seeds=0"], "train.seeds must be > 0"),
    (["skills", "sac.learning_rate=-1"], "sac.learning_rate must be > 0"),
])
def test_cli_bad_override_exits_2_before_compiling(capsys, no_training, argv, pattern):
    assert cli.main(argv + ["--no-progress"] if argv[0] == "train" else argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and pattern in err


def test_cli_refuses_a_scene_parameter_the_scene_lacks_before_writing(capsys, tmp_path):
    argv = ["train", "--env", "pusher", "--no-progress", f"runs_dir={tmp_path}", "run_name=r"]
    assert cli.main(argv + ["scene.distance_reward=progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: scene.distance_reward=progress: scene 'pusher' takes no parameter distance_reward; "
                   "its parameters: none"]
    assert cli.main(["train", "--env", "ant_random_goal", "--no-progress", f"runs_dir={tmp_path}", "run_name=r",
                     "scene.distance_reward=cubed"]) == 2
    assert "'cubed' is not one of: squared, progress" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_cli_scenes(capsys):
    assert cli.main(["scenes"]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = dict(line.split(" skills: ") for line in lines)
    assert {k.strip(): v for k, v in listed.items()}["pointmass"] == "pointmass"
    assert {k.strip(): v for k, v in listed.items()}["ant_fall_low_torque"] == "ant_low_torque"
    assert {k.strip(): v for k, v in listed.items()}["halfcheetah_hurdle"] == "halfcheetah"
    assert len(lines) == len(registry.known_scenes())


# ---- every value typed, finite and in range ---------------------------------------------


def _float_fields():
    return [(name, hint) for name, _, hint in C._fields(C.Config()) if hint is float or hint == C.Optional[float]]


@pytest.mark.parametrize("bad", [float("inf"), float("-inf"), float("nan")])
def test_every_float_field_must_be_finite(bad):
    names = [name for name, _ in _float_fields()]
    assert {"sac.learning_rate", "sac.discount", "sac.tau", "sac.reward_scale", "sac.init_alpha",
            "sac.target_entropy", "composite.temperature"} <= set(names)
    for name in names:
        with pytest.raises(C.ConfigError, match=rf"^{name} must be a finite number"):
            C.validate(C.apply_overrides(C.Config(), [f"{name}={bad}"]))


@pytest.mark.parametrize("field,value,pattern", [
    ("sac", {"batch_size": "16"}, r"sac.batch_size='16': expected a value of type int"),
    ("sac", {"batch_size": True}, r"sac.batch_size=True: expected a value of type int"),
    ("sac", {"learning_rate": "fast"}, r"sac.learning_rate='fast': expected a value of type float"),
    ("sac", {"learn_alpha": 1}, r"sac.learn_alpha=1: expected a value of type bool"),
    ("sac", {"hidden": [16, 1.5]}, r"sac.hidden=\(16, 1.5\): expected a value of type tuple"),
    ("train", {"episode_length": 2.5}, r"train.episode_length=2.5: expected a value of type Optional"),
    (None, {"env": 3}, r"env=3: expected a value of type str"),
    ("train", {"seed": -1}, r"train.seed must be in \[0, "),
    ("train", {"seed": 2**31}, r"train.seed must be in \[0, "),
    ("train", {"epochs": 10**7, "steps_per_epoch": 10**3}, r"must be at most 2,147,483,647 env steps per trial"),
    (None, {"skills": []}, r"skills must name at least one skill"),
    ("sac", {"hidden": []}, r"sac.hidden must be one or more positive layer widths"),
])
def test_validate_refuses_hand_edited_configs(field, value, pattern):
    """A config.json edited by hand reaches from_dict with any JSON value; validate names it."""
    data = {field: value} if field else value
    with pytest.raises(C.ConfigError, match=pattern):
        C.validate(C.from_dict(data))


def test_from_dict_refuses_a_section_that_is_not_a_mapping():
    with pytest.raises(C.ConfigError, match="expected a mapping of SACConfig fields, got int 3"):
        C.from_dict({"sac": 3})


def test_check_resume_allows_training_knobs_and_refuses_what_fixes_the_state():
    saved = C.Config()
    for word in ("train.epochs=40", "sac.learning_rate=1e-3", "sac.batch_size=64", "train.updates_per_step=4",
                 "train.eval_episodes=10", "composite.temperature=1.0", "train.devices=1", "tensorboard=false"):
        C.check_resume(saved, C.apply_overrides(saved, [word]))  # accepted
    for name in C.FIXED_ON_RESUME:
        value = {"env": "ant_push", "policy": "flat", "skills": "up", "skill_dir": "/elsewhere",
                 "sac.hidden": "8", "sac.value_network": "true", "composite.architecture": "no_brnn",
                 "composite.variant": "released", "composite.decoder_layers": "8", "runs_dir": "elsewhere",
                 "run_name": "other"}.get(name, "7")
        with pytest.raises(C.ConfigError, match=rf"^cannot resume with {name}=.*: the run was trained with {name}="):
            C.check_resume(saved, C.apply_overrides(saved, [f"{name}={value}"]))
