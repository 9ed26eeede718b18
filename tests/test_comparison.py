"""experiments/comparison.py: a sitting for some methods (``--methods``) trains only those and
keeps every other method's row in the result files."""

from __future__ import annotations

import dataclasses
import json

from composer import config as C
from experiments.comparison import Comparison, Method, use_persistent_compile_cache

SHOWN = ("eval_normalized_distance",)
# 100 env steps per epoch, as fake_trainer logs them
CONFIG = C.Config(env="pointmass", train=dataclasses.replace(C.Config().train, steps_per_epoch=100))


def fake_trainer(distance: float, trained: list, seconds: float = 1.0):
    """A method's ``train`` that logs all its epochs at once, with ``distance`` for both seeds,
    each epoch taking ``seconds`` by its record (none in fact)."""

    def train(config, run_dir, epochs, time_limit_s):
        trained.append(run_dir.name)
        run_dir.mkdir(parents=True, exist_ok=True)
        lines = [json.dumps({"epoch": e + 1, "env_steps": 100 * (e + 1), "seconds": seconds,
                             "eval_normalized_distance": [distance, distance + 0.5]}) + "\n" for e in range(epochs)]
        (run_dir / "log.jsonl").write_text("".join(lines))
        return True

    return train


def comparison(tmp_path, trained, train_only, seconds=1.0):
    methods = [Method("first", "first", (), train=fake_trainer(0.25, trained, seconds)),
               Method("second", "second", (), train=fake_trainer(0.5, trained, seconds))]
    return Comparison(prefix="scene", run_prefix="test-scene", title="scene", methods=methods,
                      configs=[CONFIG] * 2, budget_epochs=2, extra_epochs=0, shown=SHOWN,
                      describe=lambda result: "".join(f"{r['method']}\n" for r in result["rows"]),
                      runs_dir=tmp_path / "runs", out=tmp_path / "results", result_fields={},
                      train_only=train_only)


def rows(tmp_path):
    result = json.loads((tmp_path / "results" / "scene.json").read_text())
    return {r["slug"]: (r["complete"], r.get("final", {}).get("eval_normalized_distance", {}).get("mean"))
            for r in result["rows"]}


def test_a_sitting_for_one_method_keeps_the_others_rows(tmp_path):
    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    assert [name.split("-")[2] for name in trained] == ["second"]
    # the method not trained yet is listed, as not done
    assert rows(tmp_path) == {"first": (False, None), "second": (True, 0.75)}
    comparison(tmp_path, trained, frozenset({"first"})).run(None)
    assert [name.split("-")[2] for name in trained] == ["second", "first"]
    # the second sitting trained the first method alone and the second's row is still there
    assert rows(tmp_path) == {"first": (True, 0.5), "second": (True, 0.75)}
    assert (tmp_path / "results" / "scene.md").read_text() == "first\nsecond\n"


def test_without_a_choice_every_method_trains(tmp_path):
    trained = []
    comparison(tmp_path, trained, None).run(None)
    assert [name.split("-")[2] for name in trained] == ["first", "second"]
    assert rows(tmp_path) == {"first": (True, 0.5), "second": (True, 0.75)}


def test_a_method_starts_only_with_time_left_for_a_first_epoch_as_long_as_the_last_ones(tmp_path):
    """Its first epoch, compile included, always runs: the first method's (50 s by its log)
    stands for it, so with less left than that the sitting stops and a next one goes on."""
    trained = []
    result, finished = comparison(tmp_path, trained, None, seconds=50.0).run(30.0)
    assert [name.split("-")[2] for name in trained] == ["first"] and not finished
    assert rows(tmp_path) == {"first": (True, 0.5), "second": (False, None)}
    result, finished = comparison(tmp_path, trained, None, seconds=50.0).run(100.0)
    # (the done first method is handed to its train again, which a real one returns from at once)
    assert [name.split("-")[2] for name in trained] == ["first", "first", "second"] and finished
    assert rows(tmp_path) == {"first": (True, 0.5), "second": (True, 0.75)}


def test_a_row_measured_on_another_machine_is_kept_from_the_result_file(tmp_path, monkeypatch):
    import shutil

    from composer import runner
    from experiments import comparison as comparison_module

    trained = []
    monkeypatch.setattr(runner, "device_name", lambda: "GPU one")
    monkeypatch.setattr(comparison_module, "commit", lambda: "aaaaaaa")
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    first = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"][1]
    assert first["device"] == "GPU one" and first["commit"] == "aaaaaaa" and not first["carried"]
    assert [h["eval_normalized_distance"] for h in first["history"]] == [[0.5, 1.0]] * 2
    # a fresh machine: the run folders are gone, the result file came along with the checkout
    shutil.rmtree(tmp_path / "runs")
    monkeypatch.setattr(runner, "device_name", lambda: "GPU two")
    monkeypatch.setattr(comparison_module, "commit", lambda: "bbbbbbb")
    comparison(tmp_path, trained, frozenset({"first"})).run(None)
    assert [name.split("-")[2] for name in trained] == ["second", "first"]  # nothing retrained
    result = json.loads((tmp_path / "results" / "scene.json").read_text())
    kept = {r["slug"]: (r["device"], r["commit"], r["carried"], r["final"]["eval_normalized_distance"]["mean"])
            for r in result["rows"]}
    assert kept == {"first": ("GPU two", "bbbbbbb", False, 0.5), "second": ("GPU one", "aaaaaaa", True, 0.75)}
    # kept again by a third sitting, still with its first machine's device
    comparison(tmp_path, trained, frozenset()).run(None)
    again = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"]
    assert [(r["slug"], r["device"], r["carried"]) for r in again] == [("first", "GPU two", False),
                                                                         ("second", "GPU one", True)]
    assert [name.split("-")[2] for name in trained] == ["second", "first"]  # and nothing trained
    # a sitting for every method trains none that the file holds from elsewhere
    comparison(tmp_path, trained, None).run(None)
    assert [name.split("-")[2] for name in trained].count("second") == 1


def test_a_carried_row_keeps_its_diagnostics_and_per_goal_figures(tmp_path):
    """A row kept from the result file (its run folder on a host given back) is rebuilt from
    its history: the final epoch's record must hold the share fallen and the per-goal figures
    too, or the second sitting's file drops them (it did, 2026-12-23: Cross Maze's released
    variant and composer.ppo lost theirs), while the earlier epochs keep only the shown ones."""
    import shutil

    def train(config, run_dir, epochs, time_limit_s):
        run_dir.mkdir(parents=True, exist_ok=True)
        lines = [json.dumps({"epoch": e + 1, "env_steps": 100 * (e + 1), "seconds": 1.0,
                             "eval_normalized_distance": [0.25, 0.75], "eval_fallen": [0.0, 0.5 * e],
                             "eval_goal0_success": [1.0, 0.0], "eval_reward_survive": [0.05, 0.05]}) + "\n"
                 for e in range(epochs)]
        (run_dir / "log.jsonl").write_text("".join(lines))
        return True

    def sitting(only):
        methods = [Method("measured", "measured", (), train=train),
                   Method("other", "other", (), train=fake_trainer(0.5, []))]
        return Comparison(prefix="scene", run_prefix="test-scene", title="scene", methods=methods,
                          configs=[CONFIG] * 2, budget_epochs=2, extra_epochs=0, shown=SHOWN,
                          describe=lambda result: "", runs_dir=tmp_path / "runs", out=tmp_path / "results",
                          result_fields={}, train_only=only)

    sitting(frozenset({"measured"})).run(None)
    first = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"][0]
    assert sorted(first["final"]) == ["eval_fallen", "eval_goal0_success", "eval_normalized_distance"]
    # only the final epoch's record holds more than the curves need
    assert [sorted(h) for h in first["history"]] == [["env_steps", "eval_normalized_distance", "seconds"],
                                                     ["env_steps", "eval_fallen", "eval_goal0_success",
                                                      "eval_normalized_distance", "seconds"]]
    shutil.rmtree(tmp_path / "runs")  # a fresh host: the row is carried from the file
    sitting(frozenset({"other"})).run(None)
    carried = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"][0]
    assert carried["carried"] and carried["final"] == first["final"]
    assert carried["final"]["eval_fallen"]["mean"] == 0.25


def test_a_measured_row_the_code_no_longer_names_is_not_dropped_unnoticed(tmp_path, capsys):
    import shutil

    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    shutil.rmtree(tmp_path / "runs")  # a fresh machine
    capsys.readouterr()
    # the config changed since (here: more envs), so the second method's run has another name
    changed = comparison(tmp_path, trained, frozenset())
    changed.configs = [dataclasses.replace(CONFIG, train=dataclasses.replace(CONFIG.train, num_envs=7))] * 2
    changed.run(None)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"warning: {tmp_path / 'results' / 'scene.json'}: the measured row "
                                                "'second' is not kept: no method here has its run's config "
                                                "(test-scene-second-")
    assert rows(tmp_path) == {"first": (False, None), "second": (False, None)}
    # a sitting that keeps it says nothing
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    capsys.readouterr()
    comparison(tmp_path, trained, frozenset()).run(None)
    assert capsys.readouterr().err == ""


def test_the_table_says_where_a_kept_row_was_measured():
    from experiments.comparison import markdown_rows

    row = {"method": "flat SAC", "complete": True, "carried": True, "device": "NVIDIA H100", "commit": "abc1234",
           "env_steps_per_seed": 1000, "training_s": 3.0,
           "final": {"eval_normalized_distance": {"mean": 0.5, "std": 0.1}}}
    line = markdown_rows([row], SHOWN)[-1]
    assert line.startswith("| flat SAC (NVIDIA H100, commit abc1234) | 0.500 ± 0.100 |")
    assert markdown_rows([{**row, "carried": False}], SHOWN)[-1].startswith("| flat SAC | 0.500")
    # a row this sitting finished from seeds of two cards names them, though not carried
    mixed = {**row, "carried": False, "device": "NVIDIA H100 + NVIDIA H200"}
    assert markdown_rows([mixed], SHOWN, "NVIDIA H200")[-1].startswith(
        "| flat SAC (NVIDIA H100 + NVIDIA H200, commit abc1234) | 0.500")
    assert markdown_rows([{**row, "carried": False}], SHOWN, "NVIDIA H100")[-1].startswith("| flat SAC | 0.500")


def test_a_kept_row_without_per_epoch_figures_stays_as_it_was(tmp_path):
    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    path = tmp_path / "results" / "scene.json"
    result = json.loads(path.read_text())
    for row in result["rows"]:  # as a file written before rows carried their figures
        row.pop("history", None)
    path.write_text(json.dumps(result))
    import shutil

    shutil.rmtree(tmp_path / "runs")
    comparison(tmp_path, trained, frozenset()).run(None)
    assert rows(tmp_path) == {"first": (False, None), "second": (True, 0.75)}
    assert [r.get("carried") for r in json.loads(path.read_text())["rows"]] == [None, True]


def test_more_epochs_of_a_kept_run_train_here(tmp_path):
    import shutil

    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    shutil.rmtree(tmp_path / "runs")
    longer = comparison(tmp_path, trained, frozenset({"second"}))
    longer.budget_epochs = 3  # the same run folder's name: epochs are not part of it
    longer.run(None)
    assert [name.split("-")[2] for name in trained] == ["second", "second"]
    assert rows(tmp_path)["second"] == (True, 0.75)
    result = json.loads((tmp_path / "results" / "scene.json").read_text())
    assert [len(r["history"]) for r in result["rows"] if r["complete"]] == [3]


def _as_before_the_scene_section(tmp_path):
    """The result file's run names rewritten as a commit before 22c6d1f named them (its config
    had no ``scene`` section, so its hash had none), its run folders gone with their machine."""
    import shutil

    from experiments.comparison import config_hash

    path = tmp_path / "results" / "scene.json"
    result = json.loads(path.read_text())
    for row in result["rows"]:
        if row.get("run"):
            row["run"] = f"test-scene-{row['slug']}-{config_hash(CONFIG, before_scene=True)}"
    path.write_text(json.dumps(result))
    shutil.rmtree(tmp_path / "runs")


def test_a_row_named_before_the_scene_section_is_kept(tmp_path):
    from experiments.comparison import config_hash

    # the section changed every run's hash: a later sitting dropped the rows it could not match
    assert config_hash(CONFIG) != config_hash(CONFIG, before_scene=True)
    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    _as_before_the_scene_section(tmp_path)
    comparison(tmp_path, trained, frozenset({"first"})).run(None)
    assert [name.split("-")[2] for name in trained] == ["second", "first"]
    assert rows(tmp_path) == {"first": (True, 0.5), "second": (True, 0.75)}
    second = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"][1]
    assert second["carried"] and second["run"].endswith(config_hash(CONFIG, before_scene=True))
    # kept by its old name, it is not trained again by a sitting for every method either
    comparison(tmp_path, trained, None).run(None)
    assert [name.split("-")[2] for name in trained].count("second") == 1


def test_a_row_from_before_the_scene_section_is_not_kept_for_a_set_task(tmp_path):
    trained = []
    comparison(tmp_path, trained, frozenset({"second"})).run(None)
    _as_before_the_scene_section(tmp_path)
    progress = comparison(tmp_path, trained, frozenset({"second"}))
    progress.configs = [C.apply_overrides(CONFIG, ["scene.distance_reward=progress"])] * 2
    progress.run(None)  # another task than the old rows': the method trains again
    assert [name.split("-")[2] for name in trained] == ["second", "second"]
    second = json.loads((tmp_path / "results" / "scene.json").read_text())["rows"][1]
    assert not second["carried"]


def test_render_writes_the_markdown_and_curves_from_the_json_alone(tmp_path, monkeypatch):
    from composer import runner
    from experiments import comparison as comparison_module

    trained = []
    monkeypatch.setattr(runner, "device_name", lambda: "GPU one")
    comparison(tmp_path, trained, None).run(None)
    path = tmp_path / "results" / "scene.json"
    result = json.loads(path.read_text())
    result["rows"][0]["method"] = "first, renamed"  # an edit the run folders do not hold
    path.write_text(json.dumps(result))
    (tmp_path / "results" / "scene_curves.png").unlink()
    monkeypatch.setattr(runner, "device_name", lambda: "cpu")
    monkeypatch.setattr(comparison_module, "commit", lambda: "ccccccc")
    comparison(tmp_path, trained, None).render()
    assert (tmp_path / "results" / "scene.md").read_text() == "first, renamed\nsecond\n"
    assert (tmp_path / "results" / "scene_curves.png").stat().st_size > 0
    assert json.loads(path.read_text()) == result  # the card and commit untouched
    assert len(trained) == 2


def test_a_row_at_the_budget_is_written_while_its_pretrained_row_is_still_training(tmp_path):
    """HIRO's pretrained rows read the same run ``extra_epochs`` further on: with the budget's
    epochs logged and the extra ones not yet, the first row is complete, the second not."""
    trained = []

    def partly(config, run_dir, epochs, time_limit_s):  # logs the budget's 2 epochs of its 3
        fake_trainer(0.25, trained)(config, run_dir, 2, time_limit_s)
        return False

    method = Method("hiro", "hiro", (), pretrained_label="hiro, pretrained", train=partly)
    result, finished = Comparison(
        prefix="scene", run_prefix="test-scene", title="scene", methods=[method], configs=[CONFIG],
        budget_epochs=2, extra_epochs=1, shown=SHOWN, describe=lambda result: "", runs_dir=tmp_path / "runs",
        out=tmp_path / "results", result_fields={}).run(None)
    assert not finished
    first, pretrained = result["rows"]
    assert first["complete"] and first["env_steps_per_seed"] == 200 and len(first["history"]) == 2
    assert first["device"] and not first["carried"]
    assert (pretrained["method"], pretrained["complete"], pretrained["epochs_done"]) == ("hiro, pretrained", False, 2)


def test_a_field_added_later_enters_the_hash_only_once_set():
    # While at its default (the behaviour from before it), such a field leaves the hash of the
    # rows measured before it existed: the committed Table 1 rows, all measured before these
    # fields, check that against their runs' names (test_table1's
    # test_every_measured_row_of_a_committed_table1_file_is_still_named_by_the_code).
    # Set, it names another run (another behaviour), and each value its own.
    from experiments.comparison import ADDED_LATER, config_hash

    for (section, field), off in ADDED_LATER.items():
        assert getattr(getattr(CONFIG, section), field) == off
        values = ("true",) if isinstance(off, bool) else (0.2, 0.3)
        set_to = [config_hash(C.apply_overrides(CONFIG, [f"{section}.{field}={v}"])) for v in values]
        assert config_hash(CONFIG) not in set_to and len(set(set_to)) == len(values)


def test_a_sitting_caches_every_compiled_program_unless_a_cache_is_set(jax_cache_settings):
    """brax PPO compiles some 110 programs per seed, nearly all under jax's default 1 s
    threshold, and a run that goes on in a later sitting compiles its programs again: a
    sitting's cache keeps them all; one the caller set is left as it is."""
    config = jax_cache_settings
    config.update("jax_compilation_cache_dir", None)
    config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    use_persistent_compile_cache()
    assert config.jax_compilation_cache_dir.endswith("composer/jax")
    assert config.jax_persistent_cache_min_compile_time_secs == 0.0
    config.update("jax_compilation_cache_dir", "/elsewhere")
    config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    use_persistent_compile_cache()
    assert (config.jax_compilation_cache_dir, config.jax_persistent_cache_min_compile_time_secs) == ("/elsewhere", 1.0)
