"""experiments/comparison.py: a sitting for some methods (``--methods``) trains only those and
keeps every other method's row in the result files."""

from __future__ import annotations

import json

from composer import config as C
from experiments.comparison import Comparison, Method

SHOWN = ("eval_normalized_distance",)


def fake_trainer(distance: float, trained: list):
    """A method's ``train`` that logs one epoch per call with ``distance`` for both seeds."""

    def train(config, run_dir, epochs, time_limit_s):
        trained.append(run_dir.name)
        run_dir.mkdir(parents=True, exist_ok=True)
        lines = [json.dumps({"epoch": e + 1, "env_steps": 100 * (e + 1), "seconds": 1.0,
                             "eval_normalized_distance": [distance, distance + 0.5]}) + "\n" for e in range(epochs)]
        (run_dir / "log.jsonl").write_text("".join(lines))
        return True

    return train


def comparison(tmp_path, trained, train_only):
    methods = [Method("first", "first", (), train=fake_trainer(0.25, trained)),
               Method("second", "second", (), train=fake_trainer(0.5, trained))]
    return Comparison(prefix="scene", run_prefix="test-scene", title="scene", methods=methods,
                      configs=[C.Config(env="pointmass")] * 2, budget_epochs=2, extra_epochs=0, shown=SHOWN,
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
