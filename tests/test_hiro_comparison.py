"""The HIRO comparison (experiments/hiro_comparison.py, `make reproduce ENV=antpush`): its
methods, the pretrained row read from the same run, and a run that spans two sittings."""

from __future__ import annotations

import json

import pytest

from composer import config as C
from composer.hiro.learner import steps_per_goal
from envs_mjx import registry
from experiments import hiro_comparison as H
from experiments import reproduce
from experiments.configs import EXPERIMENTS


def test_the_ant_scenes_compare_the_papers_four_methods_and_the_smoothed_composite():
    rows = [m.label for m in H.methods("ant_push")] + [m.pretrained_label for m in H.methods("ant_push")
                                                        if m.pretrained_label]
    assert rows == ["composite HIRO, 150-torque ant", "HIRO, 150-torque ant", "HIRO, low-torque ant",
                    "composite HIRO, weights smoothed over 1 s", "HIRO, low-torque ant, pretrained"]
    configs = {m.slug: C.validate(C.apply_overrides(EXPERIMENTS["ant_push"], list(m.overrides)))
               for m in H.methods("ant_push")}
    assert {s: (c.policy, c.env, c.hiro.weight_time_constant) for s, c in configs.items()} == {
        "composite": ("composite", "ant_push", None), "flat": ("flat", "ant_push", None),
        "flat-low-torque": ("flat", "ant_push_low_torque", None),
        "composite-smoothed": ("composite", "ant_push", 1.0)}
    # one goal per second of simulated time on either ant: 50 steps of 0.02 s, 10 of 0.1 s
    assert steps_per_goal(registry.make("ant_push"), configs["composite"].hiro.high_level_seconds) == 50
    assert steps_per_goal(registry.make("ant_push_low_torque"), configs["flat-low-torque"].hiro.high_level_seconds) == 10


def test_pretraining_is_the_ant_skills_training_steps():
    # four skills of 20 epochs x 12,160 steps: the paper's Appendix C.1 says about 1M
    assert H.skill_training_steps("ant_maze") == 4 * 20 * 12_160
    assert H.skill_training_steps("pointmass_maze") == 4 * 5 * 1600


def _record(epoch, success):
    return {"epoch": epoch, "env_steps": 100 * epoch, "seconds": 2.0, "eval_success": success,
            "eval_normalized_distance": [1.0 - s for s in success]}


def test_the_pretrained_row_is_the_same_run_further_on():
    method = H.Method("flat", "flat", (), pretrained_label="flat, pretrained")
    history = [_record(e, [0.1 * e, 0.0]) for e in range(1, 6)]
    budget, pretrained = H.rows_of(method, history, budget_epochs=3, extra_epochs=2, shown=H.SHOWN)
    assert budget["final"]["eval_success"]["per_seed"] == pytest.approx([0.3, 0.0])
    assert (budget["env_steps_per_seed"], budget["training_s"]) == (300, 6.0)
    assert pretrained["final"]["eval_success"]["mean"] == pytest.approx(0.25)
    assert pretrained["env_steps_per_seed"] == 500
    short = H.rows_of(method, history[:4], budget_epochs=3, extra_epochs=2, shown=H.SHOWN)
    assert short[0]["complete"] and not short[1]["complete"] and short[1]["epochs_done"] == 4


TINY = ["train.num_envs=4", "train.steps_per_epoch=200", "train.epochs=1", "train.warmup_steps=100",
        "train.seeds=2", "train.eval_episodes=4", "train.updates_per_step=1"]


def test_a_sitting_trains_with_the_persistent_compile_cache(tmp_path, monkeypatch, jax_cache_settings):
    """A run continued in a later sitting (same host) finds its programs compiled: the
    sitting turns jax's persistent cache on before it trains."""
    config, seen = jax_cache_settings, []
    monkeypatch.setattr(H.Comparison, "run_and_print",
                        lambda self, limit: seen.append(config.jax_compilation_cache_dir))
    config.update("jax_compilation_cache_dir", None)
    argv = ["--env", "pointmass_maze", "--methods", "flat", "--out", str(tmp_path / "results"),
            "--runs", str(tmp_path / "runs"), *TINY]
    assert H.main(argv) == 0
    assert len(seen) == 1 and seen[0].endswith("composer/jax")


@pytest.mark.slow  # make test-all only; make test keeps test_table1's sittings and test_comparison
def test_make_reproduce_runs_the_comparison_and_a_second_sitting_goes_on(tmp_path):
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--env", "pointmass_maze", "--methods", "flat", "--out", str(out), "--runs", str(runs), *TINY]
    # the first sitting stops after its first epoch (the time limit has passed by then)
    assert reproduce.main(argv + ["--pretrain-steps", "200", "--time-limit", "0"]) == 0
    (run_dir,) = runs.iterdir()
    first = json.loads((out / "hiro_pointmass_maze.json").read_text())
    assert [r["complete"] for r in first["rows"] if r["slug"] == "flat"] == [True, False]
    assert reproduce.main(argv + ["--pretrain-steps", "200"]) == 0  # resumes the same folder
    assert list(runs.iterdir()) == [run_dir]
    logged = (run_dir / "log.jsonl").read_text().splitlines()
    assert len(logged) == 2
    result = json.loads((out / "hiro_pointmass_maze.json").read_text())
    flat = [r for r in result["rows"] if r["slug"] == "flat"]
    assert [r["method"] for r in flat] == ["HIRO (flat low level)", "HIRO (flat), pretrained"]
    assert [r["env_steps_per_seed"] for r in flat] == [json.loads(x)["env_steps"] for x in logged]
    assert sorted(p.name for p in out.iterdir()) == ["hiro_pointmass_maze.json", "hiro_pointmass_maze.md",
                                                     "hiro_pointmass_maze_curves.png"]
    assert "| HIRO (flat), pretrained |" in (out / "hiro_pointmass_maze.md").read_text()
    # a third sitting finds both rows done and trains nothing
    assert reproduce.main(argv + ["--pretrain-steps", "200"]) == 0
    assert (run_dir / "log.jsonl").read_text().splitlines() == logged


@pytest.mark.parametrize("argv, message", [
    (["--env", "pointmass"], "is not one of HIRO's scenes"),
    (["--env", "antpush", "--methods", "flat,nope"], "unknown method(s) nope for ant_push; known: composite"),
    (["--env", "antpush", "--pretrain-steps", "-1"], "--pretrain-steps must be at least 0"),
    (["--env", "antpush", "td3.batch_size=0"], "td3.batch_size"),
    (["--env", "antpush", "--tag", "1M"], "--tag '1M' must be lower-case letters, digits and '-'"),
])
def test_bad_input_is_refused_in_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        H.main(argv + ["--out", str(tmp_path / "results"), "--runs", str(tmp_path / "runs")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_a_shorter_budget_has_its_own_files_beside_the_paper_budgets(tmp_path, capsys):
    """A sitting with other overrides than those the scene's result file's rows were measured
    with is refused (it would drop them), and goes with a --tag, whose files are its own."""
    out = tmp_path / "results"
    out.mkdir()
    row = {"method": "HIRO, composite low level", "slug": "composite", "complete": True, "run": "hiro-ant_push-x"}
    (out / "hiro_ant_push.json").write_text(json.dumps({"overrides": [], "rows": [row]}))
    argv = ["--env", "antpush", "--out", str(out), "--runs", str(tmp_path / "runs"), "--check", "train.epochs=10"]
    with pytest.raises(SystemExit) as exit_info:
        H.main(argv)
    assert exit_info.value.code == 2
    assert "give --tag NAME (results to hiro_<scene>_<NAME>.*)" in capsys.readouterr().err
    assert H.main(argv + ["--tag", "1m"]) == 0
    assert H.prefix("ant_push", "1m") == "hiro_ant_push_1m"
    assert sorted(p.name for p in out.iterdir()) == ["hiro_ant_push.json"]


def test_the_table_says_how_many_evaluation_episodes_ended_fallen():
    # a committed GPU result's rows (they carry eval_fallen): the table gains one line of it per method
    result = json.loads((H.RESULTS / "hiro_ant_maze_1m.json").read_text())
    table = H.table(result)
    line = next(x for x in table.splitlines() if x.startswith("Evaluation episodes that ended with the ant fallen"))
    for row in result["rows"]:
        fallen = row["final"]["eval_fallen"]
        assert f"{row['method']} {fallen['mean']:.2f} ± {fallen['std']:.2f}" in line
    # the point-mass stand-in has no fallen figure, and no such line
    assert "fallen" not in H.table(json.loads((H.RESULTS / "hiro_pointmass_maze.json").read_text()))


@pytest.mark.parametrize("path", sorted(H.RESULTS.glob("hiro_*.json")), ids=lambda p: p.stem)
def test_every_measured_row_of_a_committed_hiro_file_is_still_named_by_the_code(path):
    # A row measured on a GPU host long gone is kept by its run's name, a hash of the method's
    # config: a new config field renames every run unless it is left out while unset
    # (comparison.ADDED_LATER), and the next sitting would refuse to drop those rows. --check
    # makes that refusal (exit 2) without training anything.
    result = json.loads(path.read_text())
    scene = result["env"]
    tag = path.stem[len(H.prefix(scene)) + 1:] or None
    argv = ["--env", scene, "--check", "--out", str(path.parent)] + (["--tag", tag] if tag else [])
    assert H.main(argv + list(result.get("overrides", []))) == 0


def _figure(mean, std):
    return {"mean": mean, "std": std, "per_seed": [mean - std, mean + std]}


def _row(method, slug, distance, success, steps=1_000, seconds=120.0):
    history = [{"env_steps": s, "seconds": 1.0, "eval_normalized_distance": [distance[0]] * 2,
                "eval_success": [success[0]] * 2} for s in (500, steps)]
    return {"method": method, "slug": slug, "complete": True, "env_steps_per_seed": steps, "training_s": seconds,
            "final": {"eval_normalized_distance": _figure(*distance), "eval_success": _figure(*success)},
            "history": history}


def _scene_result(composite, low_torque, tag_overrides=("train.epochs=10",)):
    """A HIRO result file's fields with the paper's four rows; the composite's and the plain
    low-torque row's (distance, success) pairs of (mean, std) given."""
    rows = [_row("composite HIRO, 150-torque ant", "composite", *composite),
            _row("HIRO, 150-torque ant", "flat", (0.95, 0.02), (0.0, 0.0)),
            _row("HIRO, low-torque ant", "flat-low-torque", *low_torque),
            _row("HIRO, low-torque ant, pretrained", "flat-low-torque", (0.80, 0.01), (0.05, 0.01), steps=2_000,
                 seconds=240.0),
            {"method": "composite HIRO, weights smoothed over 1 s", "slug": "composite-smoothed", "complete": False,
             "epochs_done": 0, "epochs": 10}]
    return {"device": "card X", "budget_env_steps": 900, "pretrain_env_steps": 1_000,
            "overrides": list(tag_overrides), "rows": rows}


def test_the_gathered_figure_checks_both_targets_per_scene(tmp_path):
    # Maze: the composite leads every variant in distance and success, and beats HIRO's paper's
    # 0.99; Push: the plain low-torque ant is nearer the goal (by less than the spreads), so the
    # first target fails there; Fall has no file and gets no verdict
    (tmp_path / "hiro_ant_maze_1m.json").write_text(json.dumps(_scene_result(((0.10, 0.02), (0.995, 0.01)),
                                                                             ((0.84, 0.01), (0.0, 0.0)))))
    (tmp_path / "hiro_ant_push_1m.json").write_text(json.dumps(_scene_result(((0.50, 0.05), (0.30, 0.1)),
                                                                             ((0.48, 0.05), (0.1, 0.1)))))
    text = H.gather(tmp_path)
    lines = text.splitlines()
    assert "## tag 1m (overrides: `train.epochs=10`)" in lines
    composite = next(x for x in lines if x.startswith("| composite HIRO, 150-torque ant |"))
    assert composite.split(" | ")[1] == "0.100 ± 0.020; success 0.995 ± 0.010 (0.00M steps, 2.0 min, card X)"
    assert composite.rstrip(" |").endswith("| —")  # no Fall file
    pretrained = next(x for x in lines if x.startswith("| HIRO, low-torque ant, pretrained |"))
    assert "(0.00M steps, 4.0 min, card X)" in pretrained
    maze = next(x for x in lines if x.startswith("- ant_maze "))
    assert "first target met" in maze and "Second target met" in maze
    assert "ahead of «HIRO, low-torque ant» (0.840, clear)" in maze
    push = next(x for x in lines if x.startswith("- ant_push "))
    assert "first target not met" in push
    assert "behind «HIRO, low-torque ant» (0.480, within spread)" in push
    assert "Second target not met: 0.300 against HIRO's paper's 0.92" in push
    assert not any(x.startswith("- ant_fall ") for x in lines)
    # the smoothed row is not measured anywhere: its cells say so
    smoothed = next(x for x in lines if x.startswith("| composite HIRO, weights smoothed over 1 s |"))
    assert smoothed.count("—") == 3


def test_gather_writes_the_table_and_the_curves_and_refuses_a_folder_without_files(tmp_path, capsys):
    (tmp_path / "hiro_ant_fall_1m.json").write_text(json.dumps(_scene_result(((0.7, 0.1), (0.0, 0.0)),
                                                                             ((0.6, 0.1), (0.0, 0.0)))))
    assert H.main(["--gather", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "hiro_curves.png").stat().st_size > 10_000
    assert (tmp_path / "hiro.md").read_text() == H.gather(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hiro.md", "hiro_ant_fall_1m.json", "hiro_curves.png"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit) as stop:
        H.main(["--gather", "--out", str(empty)])
    assert stop.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: no HIRO result files (hiro_ant_maze*.json, hiro_ant_push*.json, hiro_ant_fall*.json) in {empty}"]
    assert list(empty.iterdir()) == []


def test_the_committed_gathered_figure_is_the_committed_files(tmp_path):
    # results/hiro.md is regenerated whenever a scene's file changes (collect_gpu does it)
    assert (H.RESULTS / "hiro.md").read_text() == H.gather(H.RESULTS)


def test_collecting_a_hiro_file_gathers_the_figure_again(tmp_path):
    from experiments import collect_gpu

    call, results = tmp_path / "call", tmp_path / "results"
    call.mkdir()
    (call / "hiro_ant_push_1m.json").write_text((H.RESULTS / "hiro_ant_push_1m.json").read_text())
    (call / "card.txt").write_text("card X\n")
    lines = []
    collect_gpu.collect(call, results, log=lines.append)
    assert sorted(p.name for p in results.iterdir()) == ["hiro.md", "hiro_ant_push_1m.json", "hiro_curves.png"]
    assert "0.468 ± 0.051" in (results / "hiro.md").read_text()
    assert lines[-1].endswith("hiro.md and hiro_curves.png gathered again")
