"""Table 1's comparison (experiments/table1.py, `make reproduce ENV=ant_random_goal`): its
methods and configs on the four scenes, the settings of brax's PPO and TRPO, brax's PPO
through our evaluation, TRPO across two sittings, the gathered table, and bad input."""

from __future__ import annotations

import dataclasses
import json
import pathlib

import pytest

from composer import config as C
from composer import runlog, runner
from composer import ppo as composer_ppo
from composer.trpo import TRPOConfig
from experiments import brax_ppo, result_names, table1, tune_baselines
from experiments.comparison import commit, config_hash
from experiments.configs import EXPERIMENTS, TABLE1_SCENES


@pytest.mark.parametrize("scene", TABLE1_SCENES)
def test_every_scene_has_the_papers_methods_and_valid_configs(scene):
    slugs = [m.slug for m in table1.methods(scene)]
    ablations = ["no-attention", "no-brnn", "no-attention-no-brnn", "released"]
    assert slugs == ["composite"] + (ablations if scene != "halfcheetah_hurdle" else []) + ["flat", "ppo", "composer-ppo", "trpo"]
    for method in table1.methods(scene):
        config = C.validate(C.apply_overrides(EXPERIMENTS[scene], list(method.overrides)))
        assert config.env == scene and config.train.seeds == 10
        assert config.train.epochs * config.train.steps_per_epoch <= 3_000_000  # the paper's budget per trial
    assert {slug: scene in table1.PAPER[slug] for slug in table1.PAPER} == dict.fromkeys(table1.PAPER, True)


@pytest.mark.parametrize("scene", table1.SCENES)
def test_the_baselines_defaults_make_enough_policy_iterations_in_each_scenes_budget(scene):
    # on-policy learners spend their budget in batches: too large a batch for a scene's budget
    # leaves them a handful of updates, an unfair baseline
    ppo, trpo, own_ppo = brax_ppo.PPOConfig(), TRPOConfig(), composer_ppo.PPOConfig()
    budget = EXPERIMENTS[scene].train.epochs * EXPERIMENTS[scene].train.steps_per_epoch
    assert budget // (ppo.batch_size * ppo.num_minibatches * ppo.unroll_length) >= 30
    assert budget // (own_ppo.num_envs * own_ppo.rollout_length) >= 30
    # our PPO's defaults are the batch brax's PPO was tuned to (experiments/brax_ppo.PPOConfig)
    assert (own_ppo.num_envs * own_ppo.rollout_length, own_ppo.num_minibatches, own_ppo.update_epochs) == (
        ppo.batch_size * ppo.num_minibatches * ppo.unroll_length, ppo.num_minibatches, ppo.num_updates_per_batch)
    assert budget // (trpo.num_envs * trpo.rollout_length) >= 30
    assert (ppo.batch_size * ppo.num_minibatches) % ppo.num_envs == 0  # brax's requirement


def test_settings_parse_and_bad_ones_are_named():
    ppo = table1._settings(brax_ppo.PPOConfig(), "--ppo", ["num_envs=16", "hidden=32,32", "normalize_observations=false"])
    assert (ppo.num_envs, ppo.hidden, ppo.normalize_observations) == (16, (32, 32), False)
    with pytest.raises(ValueError, match="FIELD one of: num_envs"):
        table1._settings(brax_ppo.PPOConfig(), "--ppo", ["num_env=3"])
    with pytest.raises(ValueError, match="expected a value of type float"):
        table1._settings(brax_ppo.PPOConfig(), "--ppo", ["learning_rate=fast"])
    # a known field with no value, or the wrong kind, is told what it takes
    with pytest.raises(ValueError, match=r"^--ppo 'hidden=': expected comma-separated integers after '='$"):
        table1._settings(brax_ppo.PPOConfig(), "--ppo", ["hidden="])
    with pytest.raises(ValueError, match=r"^--ppo 'hidden=64,x': expected comma-separated integers$"):
        table1._settings(brax_ppo.PPOConfig(), "--ppo", ["hidden=64,x"])
    with pytest.raises(ValueError, match=r"'max_grad_norm=big': expected a value of type float or none$"):
        table1._settings(composer_ppo.PPOConfig(), "--composer-ppo", ["max_grad_norm=big"])
    assert table1._settings(composer_ppo.PPOConfig(), "--composer-ppo", ["max_grad_norm=0.5"]).max_grad_norm == 0.5


def test_flat_sac_tuning_applies_its_grid_after_table1s_flat_overrides():
    base = EXPERIMENTS["pointmass"]
    combinations = tune_baselines.grid(["sac.target_entropy=-1.5,null", "sac.hidden=64,64;32"])
    methods, configs, settings, fixed, settings_class = tune_baselines._flat_sac(
        "pointmass", base, combinations, ["train.seeds=2"])
    assert [c.policy for c in configs] == ["flat"] * 4
    # Table 1's flat SAC sets target_entropy=null; the grid comes after it and wins
    assert [(c.sac.target_entropy, c.sac.hidden) for c in configs] == [
        (-1.5, (64, 64)), (-1.5, (32,)), (None, (64, 64)), (None, (32,))]
    assert settings[1] == {"sac.target_entropy": -1.5, "sac.hidden": [32]}
    assert methods[3].label == "flat SAC: sac.target_entropy=null, sac.hidden=32"
    assert fixed == ["train.seeds=2", "policy=flat", "sac.target_entropy=null"]
    assert settings_class == "EXPERIMENTS['pointmass']"


@pytest.mark.slow  # make test-all only; make test keeps the grid's order test above and the refusals
def test_tuning_flat_sac_shares_table1s_run_for_its_default_setting(tmp_path):
    out, runs = tmp_path / "results", tmp_path / "runs"
    default = EXPERIMENTS["pointmass"].sac.reward_scale
    argv = ["--env", "pointmass", "--out", str(out), "--runs", str(runs), *TINY]
    assert tune_baselines.main(argv + ["--method", "flat", "--grid", f"sac.reward_scale={default},{default * 4}"]) == 0
    result = json.loads((out / "pointmass_comparison_flat_tuning.json").read_text())
    assert [r["complete"] for r in result["rows"]] == [True, True]
    assert [s["sac.reward_scale"] for s in result["settings"]] == [default, default * 4]
    assert len(list(runs.iterdir())) == 2
    # Table 1's flat SAC is the grid's default setting: its run is done, nothing trains again
    logs = sorted((d / "log.jsonl").read_text() for d in runs.iterdir())
    assert table1.main(argv + ["--methods", "flat"]) == 0
    assert sorted((d / "log.jsonl").read_text() for d in runs.iterdir()) == logs


@pytest.mark.parametrize("argv, message", [
    (["--env", "ant_maze"], "is not one of Table 1's scenes"),
    (["--env", "pusher", "--methods", "flat,nope"], "unknown method(s) nope for pusher; known: composite"),
    (["--env", "pusher", "--trpo", "max_kl=big"], "--trpo 'max_kl=big': expected a value of type float"),
    (["--env", "pusher", "--trpo", "max_kl=-1"], "trpo.max_kl must be positive, got -1.0"),
    (["--env", "pusher", "--ppo", "num_envs=3"], "ppo.num_envs (3) must divide batch_size x num_minibatches (32)"),
    (["--env", "pusher", "--ppo", "seeds_at_once=0"], "ppo.seeds_at_once must be a positive integer, got 0"),
    (["--env", "pusher", "--ppo", "activation=softplus"], "ppo.activation must be one of tanh, relu"),
    (["--env", "pusher", "sac.batch_size=0"], "sac.batch_size"),
    (["--env", "pusher", "--render"], "--render needs"),
    (["--env", "pusher", "--paper-budget", "train.epochs=3"], "--paper-budget sets train.epochs"),
])
def test_bad_input_is_refused_in_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        table1.main(argv + ["--out", str(tmp_path / "results"), "--runs", str(tmp_path / "runs")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


TINY = ["train.num_envs=4", "train.steps_per_epoch=64", "train.epochs=2", "train.warmup_steps=64",
        "train.seeds=2", "train.eval_episodes=4", "train.episode_length=20"]
TINY_TRPO = ["--trpo", "num_envs=4", "--trpo", "rollout_length=8", "--trpo", "hidden=8,8", "--trpo", "value_epochs=2"]
TINY_COMPOSER_PPO = ["--composer-ppo", "num_envs=4", "--composer-ppo", "rollout_length=8", "--composer-ppo",
                     "hidden=8,8", "--composer-ppo", "value_hidden=8,8", "--composer-ppo", "update_epochs=2"]


@pytest.mark.parametrize("slug, settings", [("trpo", TINY_TRPO), ("composer-ppo", TINY_COMPOSER_PPO)])
def test_an_on_policy_method_spans_two_sittings_and_a_third_trains_nothing(tmp_path, slug, settings):
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--env", "pointmass", "--methods", slug, "--out", str(out), "--runs", str(runs), *settings, *TINY]
    assert table1.main(argv + ["--time-limit", "0"]) == 0  # stops after its first epoch
    (run_dir,) = runs.iterdir()
    first = json.loads((out / "pointmass_comparison.json").read_text())
    assert [(r["complete"], r.get("epochs_done")) for r in first["rows"] if r["slug"] == slug] == [(False, 1)]
    # the methods this sitting does not train are listed, as not started
    assert {r["slug"]: r.get("epochs_done") for r in first["rows"] if r["slug"] != slug} == {
        m.slug: 0 for m in table1.methods("pointmass") if m.slug != slug}
    with open(run_dir / "log.jsonl", "a") as f:
        f.write('{"epoch": 2, "env_st')  # a line cut short by a kill: read past, then replaced
    assert table1.main(argv) == 0  # goes on from its checkpoint
    logged = (run_dir / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["epoch"] for x in logged] == [1, 2]
    # 64 steps an epoch at 32 an iteration (4 envs x 8 steps): 2 iterations an epoch
    assert [json.loads(x)["env_steps"] for x in logged] == [64, 128]
    (row,) = [r for r in json.loads((out / "pointmass_comparison.json").read_text())["rows"] if r["slug"] == slug]
    assert row["complete"] and row["env_steps_per_seed"] == 128
    assert len(row["final"]["eval_normalized_distance"]["per_seed"]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["pointmass_comparison.json", "pointmass_comparison.md",
                                                     "pointmass_comparison_curves.png"]
    assert table1.main(argv) == 0
    assert (run_dir / "log.jsonl").read_text().splitlines() == logged
    # the names experiments/gpu_comparison.sh looks for are those the comparison wrote
    scene, stem, run_prefix = result_names.names("table1", "pointmass", slug)
    assert scene == "pointmass" and (out / f"{stem}.json").exists() and run_dir.name.startswith(f"{run_prefix}-{slug}-")


TINY_PPO = ["--ppo", "num_envs=4", "--ppo", "batch_size=4", "--ppo", "num_minibatches=2", "--ppo", "unroll_length=2",
            "--ppo", "hidden=8,8"]


def test_brax_ppo_trains_our_scene_reports_our_evaluation_and_goes_on_from_its_seeds_elsewhere(tmp_path):
    """brax's train cannot stop inside a seed: a sitting with a limit trains one, then starts
    another only if one as long as the quickest so far still fits. The result file carries the
    finished seeds, so the next sitting, on a host without the run folder, trains only the rest."""
    out = tmp_path / "results"
    argv = ["--env", "pointmass", "--methods", "ppo", "--out", str(out), *TINY_PPO, *TINY]
    assert table1.main(argv + ["--runs", str(tmp_path / "gone"), "--time-limit", "0"]) == 0
    (gone,) = (tmp_path / "gone").iterdir()
    assert sorted(p.name for p in gone.glob("seed_*.jsonl")) == ["seed_0.jsonl"]
    first = (gone / "seed_0.jsonl").read_text()
    (row,) = [r for r in json.loads((out / "pointmass_comparison.json").read_text())["rows"] if r["slug"] == "ppo"]
    assert not row["complete"] and row["run"] == gone.name
    assert (row["progress"]["done"], row["progress"]["of"], row["progress"]["unit"]) == (1, 2, "seeds")
    assert "| PPO (brax) | not yet run (1 of 2 seeds) |" in (out / "pointmass_comparison.md").read_text()
    # the carried seed says it trained on another card at another commit
    assert {r["commit"] for r in row["progress"]["logs"]["0"]} == {commit()}
    result = json.loads((out / "pointmass_comparison.json").read_text())
    for r in result["rows"]:
        for records in r.get("progress", {}).get("logs", {}).values():
            for record in records:
                record.update(device="Card A", commit="aaa1111")
    (out / "pointmass_comparison.json").write_text(json.dumps(result))
    first = "".join(json.dumps({**json.loads(x), "device": "Card A", "commit": "aaa1111"}) + "\n"
                    for x in first.splitlines())
    runs = tmp_path / "runs"  # another host's: the first run folder is not there
    assert table1.main(argv + ["--runs", str(runs)]) == 0
    (run_dir,) = runs.iterdir()
    assert run_dir.name == gone.name
    assert [json.loads(x) for x in (run_dir / "seed_0.jsonl").read_text().splitlines()] == [
        json.loads(x) for x in first.splitlines()]  # carried, not trained again (its seconds too)
    records = [json.loads(x) for x in (run_dir / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in records] == [1, 2]
    assert records[-1]["env_steps"] >= 128 and records[0]["env_steps"] < records[-1]["env_steps"]
    for key in ("eval_normalized_distance", "eval_success", "eval_return"):
        assert len(records[-1][key]) == 2  # a figure per seed
    assert all(0.0 <= x <= 1.0 for x in records[-1]["eval_success"])
    assert all(x > 0.0 for x in records[-1]["eval_normalized_distance"])
    (row,) = [r for r in json.loads((out / "pointmass_comparison.json").read_text())["rows"] if r["slug"] == "ppo"]
    assert row["complete"] and "progress" not in row
    assert row["final"]["eval_normalized_distance"]["per_seed"] == records[-1]["eval_normalized_distance"]
    # the row joined from the two sittings' seeds names both cards and both commits
    here = runner.device_name()
    assert (row["device"], row["commit"]) == (" + ".join(sorted({"Card A", here})), " + ".join(sorted({"aaa1111", commit()})))
    assert f"| PPO (brax) ({row['device']}, commit {row['commit']}) |" in (out / "pointmass_comparison.md").read_text()
    before = (run_dir / "log.jsonl").read_text()
    assert table1.main(argv + ["--runs", str(runs)]) == 0  # its seeds are done: nothing trains
    assert (run_dir / "log.jsonl").read_text() == before


def _learnt(path):
    """A brax PPO seed's records without what says when or beside what it trained."""
    return [{k: v for k, v in json.loads(line).items() if k not in ("seconds", "ended_at", "seeds_at_once")}
            for line in path.read_text().splitlines()]


# brax's PPO at TINY_PPO's settings, called directly rather than through the command line
TINY_BRAX_PPO = brax_ppo.PPOConfig(num_envs=4, batch_size=4, num_minibatches=2, unroll_length=2, hidden=(8, 8))


def _tiny_pointmass(seeds: int):
    return C.apply_overrides(EXPERIMENTS["pointmass"], TINY + [f"train.seeds={seeds}", "policy=flat"])


def test_brax_ppo_seeds_side_by_side_learn_what_they_learn_one_at_a_time(tmp_path):
    """Threads change when seeds train, not what: each seed's records equal its records
    trained alone (a seed's training does not depend on how many there are). A sitting with
    no time left still trains its first seeds at once, then no more. (Processes: the slow
    test below; make test keeps their time-limit test above.)"""
    config, two, ppo = _tiny_pointmass(3), _tiny_pointmass(2), TINY_BRAX_PPO
    alone, together = tmp_path / "alone", tmp_path / "together"
    assert brax_ppo.train_ppo(two, ppo, alone, 2, None, log=lambda *_: None)
    side_by_side = dataclasses.replace(ppo, seeds_at_once=2)
    assert not brax_ppo.train_ppo(config, side_by_side, together, 2, 0.0, log=lambda *_: None)
    assert sorted(p.name for p in together.glob("seed_*.jsonl")) == ["seed_0.jsonl", "seed_1.jsonl"]
    for seed in range(2):
        assert _learnt(together / f"seed_{seed}.jsonl") == _learnt(alone / f"seed_{seed}.jsonl")
    # records say how many seeds their sitting trained at once
    assert {r["seeds_at_once"] for r in runlog.read(together / "seed_0.jsonl")[0]} == {2}
    assert {r["seeds_at_once"] for r in runlog.read(alone / "seed_0.jsonl")[0]} == {1}
    # a seed, the sitting's first too, starts only if one as long as the quickest finished
    # fits: here the finished one says it took 10^6 s, so none starts within 1,000 s
    log = together / "seed_0.jsonl"
    runlog.rewrite(log, [{**r, "seconds": 5e5} for r in runlog.read(log)[0]])
    (together / "seed_1.jsonl").unlink()
    assert not brax_ppo.train_ppo(config, side_by_side, together, 2, 1000.0, log=lambda *_: None)
    assert sorted(p.name for p in together.glob("seed_*.jsonl")) == ["seed_0.jsonl"]
    # the run's folder is named by what it learns: seeds_at_once is not part of it
    assert brax_ppo.run_settings(side_by_side) == brax_ppo.run_settings(ppo)
    assert "seeds_at_once" not in brax_ppo.run_settings(ppo)
    with pytest.raises(ValueError, match="ppo.side_by_side must be one of threads, processes, got 'fork'"):
        brax_ppo.check(dataclasses.replace(ppo, side_by_side="fork"))


@pytest.mark.slow  # make test-all only; make test keeps the processes' time-limit test above
def test_brax_ppo_seeds_in_processes_learn_what_they_learn_one_at_a_time(tmp_path):
    """side_by_side="processes": each seed in a process that reads the run folder's
    config.json learns what it learns alone, in the same run folder; a seed left for a later
    sitting says it trained alone; a seed's process that fails is named with its last line."""
    config, two, ppo = _tiny_pointmass(3), _tiny_pointmass(2), TINY_BRAX_PPO
    alone, in_processes_dir = tmp_path / "alone", tmp_path / "processes"
    assert brax_ppo.train_ppo(two, ppo, alone, 2, None, log=lambda *_: None)
    in_processes = dataclasses.replace(ppo, seeds_at_once=2, side_by_side="processes")
    assert brax_ppo.train_ppo(two, in_processes, in_processes_dir, 2, None, log=lambda *_: None)
    for seed in range(2):
        assert _learnt(in_processes_dir / f"seed_{seed}.jsonl") == _learnt(alone / f"seed_{seed}.jsonl")
    assert brax_ppo.run_settings(in_processes) == brax_ppo.run_settings(ppo)
    # the two above trained 2 at once, and a third seed left alone in a later sitting 1,
    # whatever the setting (a plan reads batches by it)
    assert {r["seeds_at_once"] for r in runlog.read(in_processes_dir / "seed_0.jsonl")[0]} == {2}
    assert brax_ppo.train_ppo(config, in_processes, in_processes_dir, 2, None, log=lambda *_: None)
    assert {r["seeds_at_once"] for r in runlog.read(in_processes_dir / "seed_2.jsonl")[0]} == {1}
    with pytest.raises(RuntimeError, match=r"seed 7 in its own process exited with status 2: error: --seed must lie"):
        brax_ppo._train_seed_in_process(in_processes_dir, 7)


def test_a_brax_ppo_seed_that_would_end_past_its_deadline_says_so_from_its_steady_epochs():
    """Hand-computed: the first two epochs (tracing, compiles) are left out of the rate; two
    epochs are not enough to tell; a finished seed never stops; no deadline, never."""
    # epochs ended at 100 (compile), 130 (more compiling), 140, 150: 10 s each after the
    # second, 6 more of 10 -> ends at 210 (from the first two's pace it would be past 300)
    assert not brax_ppo.ends_past([100.0, 130.0, 140.0, 150.0], 10, 210.0)
    assert brax_ppo.ends_past([100.0, 130.0, 140.0, 150.0], 10, 209.0)
    assert not brax_ppo.ends_past([100.0, 130.0], 10, 0.0)  # two epochs: no rate yet
    assert not brax_ppo.ends_past([100.0, 130.0, 140.0], 3, 0.0)  # done
    assert not brax_ppo.ends_past([100.0, 130.0, 140.0, 150.0], 10, None)


@pytest.mark.parametrize("side_by_side", ["threads", "processes"])
def test_brax_ppo_seeds_begun_stop_when_they_would_end_past_the_limit(tmp_path, side_by_side):
    """A sitting out of time still starts its first seeds (none finished says how long one
    takes), but each stops after its third epoch, its rate then known, writing no log: the
    sitting ends within its call rather than being killed with every seed in it."""
    config = _tiny_pointmass(2)
    ppo = dataclasses.replace(TINY_BRAX_PPO, seeds_at_once=2, side_by_side=side_by_side)
    lines = []
    assert not brax_ppo.train_ppo(config, ppo, tmp_path / "run", 4, 0.0, log=lines.append)
    assert list((tmp_path / "run").glob("seed_*.jsonl")) == []
    assert sorted(line.split(": ", 1)[1] for line in lines if "stopped" in line) == [
        f"brax PPO, seed {k} stopped: it would have ended past the time limit" for k in (1, 2)]


def test_brax_ppo_training_seconds_count_seeds_side_by_side_once():
    """The row's training seconds from its seeds' records: seeds one after another add up,
    seeds side by side count their shared time once, and records without clock times (logged
    before seeds carried them) add their own seconds. Hand-computed spans."""
    def seed(ends, seconds):
        return [{"seconds": s, "ended_at": e} for e, s in zip(ends, seconds)]

    one_after_another = [seed([110.0, 130.0], [10.0, 20.0]), seed([150.0, 160.0], [20.0, 10.0])]
    assert brax_ppo.wall_seconds(one_after_another) == [30.0, 30.0]  # the sum: 10 + 20, 20 + 10
    # two seeds started together at t = 100: [100, 110], [110, 130] and [100, 112], [112, 125]
    side_by_side = [seed([110.0, 130.0], [10.0, 20.0]), seed([112.0, 125.0], [12.0, 13.0])]
    assert brax_ppo.wall_seconds(side_by_side) == [12.0, 18.0]  # union [100, 112], then to 130
    assert sum(brax_ppo.wall_seconds(side_by_side)) == 30.0
    unstamped = [seed([110.0, 130.0], [10.0, 20.0]), [{"seconds": 7.0}, {"seconds": 8.0}]]
    assert brax_ppo.wall_seconds(unstamped) == [17.0, 28.0]


def test_the_gathered_table_puts_ours_beside_the_papers(tmp_path):
    row = {"method": "composite SAC (ours)", "slug": "composite", "complete": True, "env_steps_per_seed": 100,
           "training_s": 1.0, "final": {"eval_normalized_distance": {"mean": 0.5, "std": 0.1, "per_seed": [0.4, 0.6]}}}
    (tmp_path / "pusher.json").write_text(json.dumps({"device": "NVIDIA H100", "rows": [row]}))
    text = table1.gather(tmp_path)
    line = next(x for x in text.splitlines() if x.startswith("| composite SAC (ours)"))
    cells = [c.strip() for c in line.split("|")[2:-1]]
    assert cells[TABLE1_SCENES.index("pusher")] == "0.50 ± 0.10 (2 seeds, NVIDIA H100); paper 0.14 ± 0.02"
    assert cells[TABLE1_SCENES.index("ant_random_goal")] == "—; paper 0.11 ± 0.05"
    assert ("- pusher (100 env steps per seed, NVIDIA H100): composite 0.500 against the paper's 0.14: short by 0.360; "
            "flat SAC not yet run.") in text.splitlines()
    # a flat SAC stopped by a time limit is named as incomplete, with its epochs
    partial = {"method": "flat SAC", "slug": "flat", "complete": False, "epochs_done": 5, "epochs": 20}
    (tmp_path / "pusher.json").write_text(json.dumps({"device": "NVIDIA H100", "rows": [row, partial]}))
    assert table1.gather(tmp_path).splitlines()[-1].endswith("flat SAC not yet complete (5 of 20 epochs).")


def test_the_lead_over_flat_sac_is_over_its_best_tuning_at_the_same_budget(tmp_path):
    """Where a setting of flat SAC's tuning record did better than Table 1's flat row at the
    same budget and seeds, the composite's lead is measured against that setting (and says so);
    a better setting at another budget, with fewer seeds, or unfinished, does not count."""
    def row(slug, mean, std, steps=1000, method=None, complete=True, seeds=2):
        return {"method": method or slug, "slug": slug, "complete": complete, "env_steps_per_seed": steps,
                "training_s": 1.0,
                "final": {"eval_normalized_distance": {"mean": mean, "std": std, "per_seed": [mean] * seeds}}}

    (tmp_path / "halfcheetah_hurdle.json").write_text(json.dumps(
        {"device": "H100", "rows": [row("composite", 0.10, 0.02), row("flat", 0.50, 0.10)]}))
    tuning = {"rows": [row("flat", 0.40, 0.05, method="flat SAC: sac.reward_scale=1"),
                       row("flat", 0.20, 0.05, steps=3000, method="flat SAC: train.epochs=60"),
                       row("flat", 0.15, 0.05, method="flat SAC: sac.reward_scale=20", complete=False),
                       row("flat", 0.12, 0.05, method="flat SAC: sac.reward_scale=2", seeds=1)]}
    (tmp_path / "halfcheetah_hurdle_flat_tuning.json").write_text(json.dumps(tuning))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- halfcheetah_hurdle")]
    # 0.40 - 0.10 = 0.30 against 0.05 + 0.02, not Table 1's 0.40 against 0.12
    assert line.endswith("ahead of flat SAC at its best tuning, sac.reward_scale=1 (0.400; Table 1's row 0.500; "
                         "`results/halfcheetah_hurdle_flat_tuning.md`) by 0.300 against a spread of 0.070: met.")
    # a tuning that did worse than Table 1's row leaves the lead over that row
    tuning["rows"][0]["final"]["eval_normalized_distance"]["mean"] = 0.60
    (tmp_path / "halfcheetah_hurdle_flat_tuning.json").write_text(json.dumps(tuning))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- halfcheetah_hurdle")]
    assert line.endswith("ahead of flat SAC (0.500 at Table 1's setting; its tuning tried sac.reward_scale=1 0.600: "
                         "`results/halfcheetah_hurdle_flat_tuning.md`) by 0.400 against a spread of 0.120: met.")
    # a flat SAC tuned past the composite puts it behind, not "ahead by" a negative figure
    tuning["rows"][0]["final"]["eval_normalized_distance"]["mean"] = 0.08
    (tmp_path / "halfcheetah_hurdle_flat_tuning.json").write_text(json.dumps(tuning))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- halfcheetah_hurdle")]
    assert "; behind flat SAC at its best tuning, sac.reward_scale=1 (0.080; Table 1's row 0.500; " in line
    assert line.endswith(" by 0.020 against a spread of 0.070: not met.")


def test_a_tagged_flat_tuning_record_counts_and_its_file_is_named(tmp_path):
    """A second tuning grid goes into its own record (``--tag``); flat SAC's best is the best
    row of every record, and the target line names the record it came from."""
    def row(slug, mean, std, method=None):
        return {"method": method or slug, "slug": slug, "complete": True, "env_steps_per_seed": 1000,
                "training_s": 1.0,
                "final": {"eval_normalized_distance": {"mean": mean, "std": std, "per_seed": [mean] * 2}}}

    (tmp_path / "pusher.json").write_text(json.dumps(
        {"device": "H100", "rows": [row("composite", 0.10, 0.02), row("flat", 0.50, 0.10)]}))
    (tmp_path / "pusher_flat_tuning.json").write_text(json.dumps(
        {"rows": [row("flat", 0.45, 0.05, method="flat SAC: train.updates_per_step=128")]}))
    (tmp_path / "pusher_flat_tuning_reward-scale.json").write_text(json.dumps(
        {"rows": [row("flat", 0.30, 0.05, method="flat SAC: sac.reward_scale=1")]}))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- pusher")]
    assert ("ahead of flat SAC at its best tuning, sac.reward_scale=1 (0.300; Table 1's row 0.500; "
            "`results/pusher_flat_tuning_reward-scale.md`) by 0.200 against a spread of 0.070") in line
    # the untagged record's setting where it is the better one
    (tmp_path / "pusher_flat_tuning.json").write_text(json.dumps(
        {"rows": [row("flat", 0.25, 0.05, method="flat SAC: train.updates_per_step=128")]}))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- pusher")]
    assert "train.updates_per_step=128 (0.250; Table 1's row 0.500; `results/pusher_flat_tuning.md`)" in line
    # where Table 1's setting stays best, the line names what its tuning tried, at the same budget
    # and seeds only (a row of another budget was not compared)
    other_budget = {**row("flat", 0.05, 0.01, method="flat SAC: sac.reward_scale=20"), "env_steps_per_seed": 99}
    (tmp_path / "pusher_flat_tuning.json").write_text(json.dumps(
        {"rows": [row("flat", 0.55, 0.05, method="flat SAC: train.updates_per_step=128"), other_budget]}))
    (tmp_path / "pusher_flat_tuning_reward-scale.json").write_text(json.dumps(
        {"rows": [row("flat", 0.60, 0.05, method="flat SAC: sac.reward_scale=1")]}))
    (line,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- pusher")]
    assert ("ahead of flat SAC (0.500 at Table 1's setting; its tuning tried train.updates_per_step=128 0.550, "
            "sac.reward_scale=1 0.600: `results/pusher_flat_tuning.md`, `results/pusher_flat_tuning_reward-scale.md`) "
            "by 0.400 against a spread of 0.120") in line


def test_a_tuning_grid_that_would_drop_a_recorded_row_is_refused_and_a_tag_takes_it(tmp_path, capsys):
    """Rewriting a record with another grid would lose the rows of the settings it leaves out:
    refused in one line, nothing written; under --tag the grid has its own record."""
    out = tmp_path / "r"
    out.mkdir()
    argv = ["--env", "pusher", "--method", "flat", "--out", str(out), "--runs", str(tmp_path / "x"), "--check"]
    # the run folder setting 20 trains in (as Comparison.run_name names it)
    methods, configs, *_ = tune_baselines._flat_sac("pusher", EXPERIMENTS["pusher"], [["sac.reward_scale=20"]], [])
    twenty = f"{table1.run_prefix('pusher')}-flat-{config_hash(configs[0], methods[0].settings)}"
    record = {"settings": [{"sac.reward_scale": 20.0}],
              "rows": [{"method": "flat SAC: sac.reward_scale=20", "slug": "flat", "complete": True, "run": twenty}]}
    (out / "pusher_flat_tuning.json").write_text(json.dumps(record))
    with pytest.raises(SystemExit) as exit_info:
        tune_baselines.main(argv + ["--grid", "sac.reward_scale=1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert f"holds 1 measured row(s) of runs no method of this sitting names ('flat SAC: sac.reward_scale=20' ({twenty}))" in err
    assert "--tag NAME" in err
    # other overrides give the same setting another run: refused as well
    with pytest.raises(SystemExit):
        tune_baselines.main(argv + ["--grid", "sac.reward_scale=1,20", "train.seeds=3"])
    assert "would drop them" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"] and list(out.iterdir()) == [out / "pusher_flat_tuning.json"]
    # a grid that keeps the recorded setting, or one under its own tag, passes
    assert tune_baselines.main(argv + ["--grid", "sac.reward_scale=1,20"]) == 0
    assert tune_baselines.main(argv + ["--grid", "sac.reward_scale=1", "--tag", "scale-one"]) == 0
    assert tune_baselines.prefix("pusher", "flat", "scale-one") == "pusher_flat_tuning_scale-one"
    with pytest.raises(SystemExit):
        tune_baselines.main(argv + ["--grid", "sac.reward_scale=1", "--tag", "Bad_Tag"])
    assert "--tag 'Bad_Tag' must be lower-case letters" in capsys.readouterr().err


def test_the_target_lines_name_files_in_the_folder_gathered():
    """results/cpu's table names results/cpu's files; a folder outside results/ keeps results/."""
    assert table1._shown(table1.RESULTS / "cpu") == "results/cpu"
    assert table1._shown(table1.RESULTS) == "results"
    assert table1._shown(pathlib.Path("/somewhere/else")) == "results"


def test_the_gathered_targets_need_the_papers_figure_and_a_lead_over_flat_beyond_both_spreads(tmp_path):
    def row(slug, mean, std):
        return {"method": slug, "slug": slug, "complete": True, "env_steps_per_seed": 1000, "training_s": 1.0,
                "final": {"eval_normalized_distance": {"mean": mean, "std": std, "per_seed": [mean]}}}

    # the paper's composite on Cross Maze: 0.11 ± 0.02 (its SAC 0.78 ± 0.06); Hurdle 0.27 ± 0.22
    # (SAC 0.79 ± 0.01); Pusher 0.14 ± 0.02 (SAC 0.17 ± 0.02: a lead within the two spreads)
    (tmp_path / "ant_cross_maze.json").write_text(json.dumps(
        {"device": "H100", "rows": [row("composite", 0.10, 0.05), row("flat", 0.30, 0.10)]}))
    (tmp_path / "halfcheetah_hurdle.json").write_text(json.dumps(
        {"device": "H100", "rows": [row("composite", 0.30, 0.05), row("flat", 0.40, 0.06)]}))
    (tmp_path / "halfcheetah_hurdle_flat_tuning.json").write_text("{}")
    (tmp_path / "pusher.json").write_text(json.dumps(
        {"device": "H100", "rows": [row("composite", 0.15, 0.05), row("flat", 0.16, 0.06)]}))
    (tmp_path / "pusher_flat_tuning.json").write_text("{}")
    lines = table1.gather(tmp_path).splitlines()
    assert ("- ant_cross_maze (1,000 env steps per seed, H100): composite 0.100 against the paper's 0.11: met; "
            "ahead of flat SAC (0.300) by 0.200 against a spread of 0.150: met (flat SAC not tuned at this budget: "
            "no ant_cross_maze_flat_tuning.json yet).") in lines
    assert ("- halfcheetah_hurdle (1,000 env steps per seed, H100): composite 0.300 against the paper's 0.27: "
            "short by 0.030; ahead of flat SAC (0.400) by 0.100 against a spread of 0.110: not met.") in lines
    assert ("- pusher (1,000 env steps per seed, H100): composite 0.150 against the paper's 0.14: short by 0.010; "
            "ahead of flat SAC (0.160) by 0.010 against a spread of 0.110: no target (the paper's lead, 0.03, "
            "is within its spread, 0.04).") in lines
    # a composite short of the paper's names the scene's other records of it: the other budget's
    # file, probes and CPU-sized runs, not the baselines' tunings nor videos
    (tmp_path / "cpu").mkdir()
    for name in ("pusher_3M.md", "pusher_video.md", "pusher_ppo_tuning.md", "cpu/pusher.md",
                 "cpu/pusher_target_entropy.md", "cpu/pusher_flat_tuning.md", "cpu/halfcheetah_hurdle.md",
                 "cpu/pusher_composer-ppo_tuning.md", "cpu/pusher_trpo_tuning.md"):
        (tmp_path / name).write_text("x")
    (pusher,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- pusher")]
    assert ("short by 0.010 (tried besides: `results/pusher_3M.md`, `results/cpu/pusher.md`, "
            "`results/cpu/pusher_target_entropy.md`); ahead of flat SAC") in pusher
    (cross,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- ant_cross_maze")]
    assert "tried besides" not in cross  # met: nothing to explain
    # flat SAC untuned at this budget, but probed at the CPU's: the line names the probe
    (tmp_path / "cpu" / "ant_cross_maze_flat_tuning.md").write_text("x")
    (cross,) = [x for x in table1.gather(tmp_path).splitlines() if x.startswith("- ant_cross_maze")]
    assert cross.endswith("met (flat SAC not tuned at this budget: no ant_cross_maze_flat_tuning.json yet; "
                          "a CPU-sized probe of it: `results/cpu/ant_cross_maze_flat_tuning.md`).")


def test_make_reproduce_runs_table1_on_its_scenes(tmp_path, capsys):
    from experiments import reproduce

    with pytest.raises(SystemExit) as exit_info:
        reproduce.main(["--env", "ant_random_goal", "--methods", "nope", "--out", str(tmp_path / "r")])
    assert exit_info.value.code == 2
    assert "unknown method(s) nope for ant_random_goal" in capsys.readouterr().err


@pytest.mark.slow  # make test-all only; make test keeps the grid's own test and the refusals
def test_tuning_a_baseline_tries_every_combination_once(tmp_path):
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--env", "pointmass", "--method", "trpo", "--grid", "max_kl=0.01,0.05", "--out", str(out),
            "--runs", str(runs), "--trpo", "num_envs=4", "--trpo", "rollout_length=8", "--trpo", "value_epochs=2",
            "--trpo", "hidden=4", *TINY]
    assert tune_baselines.main(argv + ["--time-limit", "0"]) == 0  # one epoch of the first combination
    result = json.loads((out / "pointmass_comparison_trpo_tuning.json").read_text())
    # every combination has its row from the first write on, saying how far it got
    assert [(r["complete"], r["epochs_done"]) for r in result["rows"]] == [(False, 1), (False, 0)]
    assert "not yet run (0 of 2 epochs)" in (out / "pointmass_comparison_trpo_tuning.md").read_text()
    assert tune_baselines.main(argv) == 0
    result = json.loads((out / "pointmass_comparison_trpo_tuning.json").read_text())
    assert [(s["max_kl"], s["hidden"]) for s in result["settings"]] == [(0.01, [4]), (0.05, [4])]
    assert [r["complete"] for r in result["rows"]] == [True] * 2 and len(list(runs.iterdir())) == 2
    assert "Best by normalized final distance: TRPO: " in (out / "pointmass_comparison_trpo_tuning.md").read_text()
    logs = sorted((d / "log.jsonl").read_text() for d in runs.iterdir())
    assert tune_baselines.main(argv) == 0  # every combination is done: nothing trains again
    assert sorted((d / "log.jsonl").read_text() for d in runs.iterdir()) == logs
    # the combination Table 1 runs by itself is the same run folder
    assert table1.main(["--env", "pointmass", "--methods", "trpo", "--out", str(out), "--runs", str(runs),
                        "--trpo", "num_envs=4", "--trpo", "rollout_length=8", "--trpo", "value_epochs=2",
                        "--trpo", "hidden=4", *TINY]) == 0
    assert len(list(runs.iterdir())) == 2


def test_a_grid_is_every_combination_with_the_first_field_slowest():
    assert tune_baselines.grid(["max_kl=0.01,0.05", "hidden=8,8;4"]) == [
        ["max_kl=0.01", "hidden=8,8"], ["max_kl=0.01", "hidden=4"], ["max_kl=0.05", "hidden=8,8"],
        ["max_kl=0.05", "hidden=4"]]


@pytest.mark.parametrize("argv, message", [
    (["--method", "sac", "--grid", "max_kl=1"], "--method 'sac': expected one of flat, ppo, composer-ppo, trpo"),
    (["--method", "flat", "--grid", "train.seeds=2,3"], "--grid train.seeds: a tuning grid keeps env, policy"),
    (["--method", "flat", "--grid", "sac.nope=1,2"], "unknown config field 'sac.nope'"),
    (["--method", "flat", "--grid", "sac.reward_scale=1,big"], "expected a value of type float"),
    (["--method", "flat", "--ppo", "learning_rate=1e-3", "--grid", "sac.reward_scale=1"],
     "--ppo, --composer-ppo and --trpo do not apply to flat SAC"),
    (["--method", "trpo"], "give at least one --grid"),
    (["--method", "trpo", "--grid", "max_kl"], "--grid 'max_kl': expected FIELD=V1,V2"),
    (["--method", "trpo", "--grid", "max_kl=0.1,big"], "expected a value of type float"),
    (["--method", "ppo", "--grid", "kl=0.1"], "FIELD one of: num_envs"),
])
def test_tuning_refuses_bad_input_in_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        tune_baselines.main(["--env", "pointmass", *argv, "--out", str(tmp_path / "r"), "--runs", str(tmp_path / "x")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("scene", table1.TABLE1_SCENES)
def test_the_papers_budget_is_the_most_whole_epochs_within_3m_env_steps(scene):
    train = EXPERIMENTS[scene].train
    epochs = table1.paper_budget_epochs(EXPERIMENTS[scene])
    assert epochs * train.steps_per_epoch + train.warmup_steps <= 3_000_000
    assert (epochs + 1) * train.steps_per_epoch + train.warmup_steps > 3_000_000
    assert epochs > train.epochs  # Table 1's own configs train less


def test_a_sitting_at_the_papers_budget_writes_its_own_files_and_continues_the_shorter_run(tmp_path, monkeypatch):
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--env", "pointmass", "--methods", "trpo", "--out", str(out), "--runs", str(runs), *TINY_TRPO,
            *[o for o in TINY if not o.startswith("train.epochs=")]]
    assert table1.main(argv + ["train.epochs=1"]) == 0
    one = json.loads((out / "pointmass_comparison.json").read_text())
    # a budget of three of TINY's 64-step epochs with its 64 warm-up steps
    monkeypatch.setattr(table1, "PAPER_ENV_STEPS", 4 * 64 + 10)
    assert table1.main(argv + ["--paper-budget"]) == 0
    longer = json.loads((out / "pointmass_comparison_3M.json").read_text())
    assert longer["budget_env_steps"] == 3 * 64
    (run_dir,) = runs.iterdir()  # the same run folder, gone on from its first epochs
    assert len(runlog.read(run_dir / "log.jsonl")[0]) == 3
    row = next(r for r in longer["rows"] if r["slug"] == "trpo")
    assert row["complete"] and row["env_steps_per_seed"] == 3 * 64
    assert json.loads((out / "pointmass_comparison.json").read_text()) == one  # the shorter file untouched


def test_the_gathered_table_adds_the_papers_budget_where_measured(tmp_path):
    row = {"method": "composite SAC (ours)", "slug": "composite", "complete": True, "env_steps_per_seed": 3000,
           "training_s": 1.0, "final": {"eval_normalized_distance": {"mean": 0.1, "std": 0.01, "per_seed": [0.1]}}}
    assert "At the paper's budget" not in table1.gather(tmp_path)
    (tmp_path / "ant_cross_maze_3M.json").write_text(json.dumps({"device": "H100", "rows": [row]}))
    text = table1.gather(tmp_path)
    longer = text[text.index("## At the paper's budget"):]
    assert ("| composite SAC (ours) | —; paper 0.11 ± 0.05 | 0.10 ± 0.01 (1 seeds, H100); paper 0.11 ± 0.02 |"
            in longer)
    assert ("- ant_cross_maze (3,000 env steps per seed, H100): composite 0.100 against the paper's 0.11: met; "
            "flat SAC not yet run.") in longer.splitlines()
    # a file that predates a method still shows the method's row, by its label, as not run
    labels = [line.split(" | ")[0][2:] for line in longer.splitlines() if line.startswith("| ")][1:]  # (the header)
    assert labels == [m.label for m in table1.methods("ant_cross_maze")]
    assert ("| PPO (composer.ppo) | —; paper 1.06 ± 0.11 | —; paper 0.95 ± 0.07 | —; paper 0.71 ± 0.06 | "
            "—; paper 0.88 ± 0.04 |") in longer.splitlines()


def test_result_names_for_the_gpu_script(capsys):
    """experiments/gpu_comparison.sh takes the files' names from result_names: those the slow
    sittings' tests find written (test_tuning_a_baseline..., test_hiro_comparison's), the
    registry's name for a name users type, and a one-line refusal of an unknown comparison."""
    assert result_names.names("tune", "pointmass", "trpo") == ("pointmass", "pointmass_comparison_trpo_tuning",
                                                               "table1-pointmass")
    assert result_names.names("hiro", "pointmass_maze") == ("pointmass_maze", "hiro_pointmass_maze",
                                                            "hiro-pointmass_maze")
    assert result_names.names("table1", "antpush") == ("ant_push", "ant_push", "table1-ant_push")
    # a shorter HIRO budget has its own files beside the paper budget's
    assert result_names.names("hiro", "antmaze", tag="1m") == ("ant_maze", "hiro_ant_maze_1m", "hiro-ant_maze")
    assert result_names.main(["tune", "pusher", "flat", "--tag", "x"]) == 0
    assert capsys.readouterr().out == "pusher pusher_flat_tuning_x table1-pusher\n"
    assert result_names.names("table1", "pusher", paper_budget=True) == ("pusher", "pusher_3M", "table1-pusher")
    assert result_names.main(["table1", "pusher", "composite", "--paper-budget"]) == 0
    assert capsys.readouterr().out == "pusher pusher_3M table1-pusher\n"
    assert result_names.main(["tune", "pusher", "flat", "--paper-budget"]) == 2
    assert capsys.readouterr().err == "error: --paper-budget is Table 1's option, not tune's\n"
    assert result_names.main(["tune", "pusher"]) == 2
    assert result_names.main(["bench", "pusher"]) == 2
    assert capsys.readouterr().err.splitlines() == ["error: tune needs the tuned method (flat, ppo, composer-ppo, trpo)",
                                                    "error: the comparison must be table1, tune or hiro, got 'bench'"]
    assert result_names.main(["hiro", "antfall"]) == 0
    assert capsys.readouterr().out == "ant_fall hiro_ant_fall hiro-ant_fall\n"
    assert result_names.main(["table1", "ant_cross_maze", "composite", "--paper-budget", "--tag", "progress"]) == 0
    assert capsys.readouterr().out == "ant_cross_maze ant_cross_maze_3M_progress table1-ant_cross_maze\n"
    assert result_names.main(["hiro", "antfall", "composite", "--tag", "x"]) == 0
    assert capsys.readouterr().out == "ant_fall hiro_ant_fall_x hiro-ant_fall\n"


def test_other_overrides_go_to_a_tagged_file_and_never_replace_the_rows_measured(tmp_path, capsys):
    """A sitting with other overrides than the result file's rows were measured with would
    drop them (their run names differ, so they are not kept): refused in one line before
    anything is written; with --tag its rows go to <scene>_<tag>.* and table1.md stays."""
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--env", "pointmass", "--methods", "trpo", "--out", str(out), "--runs", str(runs), *TINY_TRPO, *TINY]
    assert table1.main(argv) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(SystemExit) as exit_info:
        table1.main(argv + ["train.eval_episodes=8"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pointmass_comparison.json holds 1 measured row(s) of runs no " in err
    assert "('TRPO' (table1-pointmass-trpo-" in err and "would drop them" in err and "give --tag NAME" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and len(list(runs.iterdir())) == 1
    # the same overrides in another order are the same sitting
    assert table1.main(argv[:-len(TINY)] + TINY[::-1]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert table1.main(["--tag", "eight-episodes"] + argv + ["train.eval_episodes=8"]) == 0
    tagged = json.loads((out / "pointmass_comparison_eight-episodes.json").read_text())
    assert tagged["overrides"][-1] == "train.eval_episodes=8" and tagged["eval_episodes_per_seed"] == 8
    described = (out / "pointmass_comparison_eight-episodes.md").read_text()
    assert "Config overrides, for every method: `" in described and "train.eval_episodes=8`." in described
    assert {name: (out / name).read_bytes() for name in before} == before  # table1.md too
    for bad in ("Bad", "-x", "a b"):
        with pytest.raises(SystemExit):
            table1.main([f"--tag={bad}"] + argv)
        assert "must be lower-case letters, digits and '-'" in capsys.readouterr().err


def _committed_results():
    for scene in table1.SCENES:
        for paper_budget in (False, True):
            path = table1.RESULTS / f"{table1.prefix(scene, paper_budget)}.json"
            if path.exists():
                yield scene, paper_budget, path


@pytest.mark.parametrize("scene, paper_budget, path", list(_committed_results()),
                         ids=lambda x: x.name if hasattr(x, "name") else str(x))
def test_every_measured_row_of_a_committed_table1_file_is_still_named_by_the_code(scene, paper_budget, path):
    # A comparison keeps a row measured on a GPU host long gone by its run's name, a hash of the
    # method's config and settings: a change to the config (a new field) or to a baseline's
    # settings renames every run, and the next sitting would leave those rows out of the file
    # (experiments/comparison.py says so on stderr). This makes such a change fail here first.
    from experiments.comparison import Comparison, _previous

    result = json.loads(path.read_text())
    base = C.apply_overrides(EXPERIMENTS[scene], result.get("overrides", []))
    if paper_budget:
        base = dataclasses.replace(base, train=dataclasses.replace(base.train,
                                                                   epochs=table1.paper_budget_epochs(base)))
    methods = table1.methods(scene)
    configs = [C.validate(C.apply_overrides(base, list(m.overrides))) for m in methods]
    comparison = Comparison(prefix=path.stem, run_prefix=table1.run_prefix(scene), title="", methods=methods,
                            configs=configs, budget_epochs=base.train.epochs, extra_epochs=0, shown=table1.SHOWN,
                            describe=table1.table, runs_dir=path.parent / "no-runs-here", out=path.parent,
                            result_fields={})
    kept, _ = _previous(path)
    names = {m.slug: comparison.kept_name(m, c, kept) for m, c in zip(methods, configs)}
    measured = [r for r in result["rows"] if r.get("complete")]
    assert measured
    for row in measured:
        assert row.get("run") == names.get(row["slug"]), (row["method"], row.get("run"), names.get(row["slug"]))


def test_seeds_in_processes_get_the_memory_this_process_does_not_take(monkeypatch):
    """With brax PPO's seeds in processes of their own, the sitting's process leaves jax's
    preallocation off (read when jax first touches the accelerator, after the settings);
    threads, one seed at a time, or a caller's own choice leave it as it is."""
    import os

    argv = ["--env", "pusher", "--methods", "ppo", "--check", "--ppo", "seeds_at_once=2"]
    monkeypatch.delenv("XLA_PYTHON_CLIENT_PREALLOCATE", raising=False)
    assert table1.main(argv) == 0
    assert "XLA_PYTHON_CLIENT_PREALLOCATE" not in os.environ  # threads
    assert table1.main(argv[:-2] + ["--ppo", "side_by_side=processes"]) == 0
    assert "XLA_PYTHON_CLIENT_PREALLOCATE" not in os.environ  # one seed at a time
    assert table1.main(argv + ["--ppo", "side_by_side=processes"]) == 0
    assert os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
    monkeypatch.setenv("XLA_PYTHON_CLIENT_PREALLOCATE", "true")
    assert table1.main(argv + ["--ppo", "side_by_side=processes"]) == 0
    assert os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] == "true"
