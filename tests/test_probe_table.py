"""experiments/probe_table.py: a probe's variants in one table, told apart by their configs."""

from __future__ import annotations

import json

import pytest

from experiments import probe_table


def summary(run_dir, per_seed, steps=1000):
    mean = sum(per_seed) / len(per_seed)
    std = (sum((v - mean) ** 2 for v in per_seed) / len(per_seed)) ** 0.5
    return {"env": "ant_random_goal", "env_steps_per_seed": steps, "wall_clock_s": 12.0, "device": "cpu",
            "run_dir": str(run_dir), "stopped_by_time_limit": False,
            "final": {"eval_normalized_distance": {"mean": mean, "std": std, "per_seed": per_seed}}}


def variant(tmp_path, name, sac, per_seed):
    run_dir = tmp_path / "runs" / name
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"env": "ant_random_goal", "run_name": name, "sac": sac}))
    folder = tmp_path / "probe"
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(summary(run_dir, per_seed)))
    return folder


def test_each_variant_is_a_row_with_the_fields_it_differs_in(tmp_path):
    variant(tmp_path, "paper", {"init_alpha": 0.1, "batch_size": 256}, [0.5, 0.25])
    folder = variant(tmp_path, "fixed", {"init_alpha": 0.2, "batch_size": 256}, [0.75, 0.75])
    assert probe_table.main([str(folder), "--commit", "abc1234"]) == 0
    text = (tmp_path / "probe.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| fixed") or line.startswith("| paper")]
    # sorted by name; the run names differ too but are not a difference between variants
    assert rows == ["| fixed | sac.init_alpha=0.2 | 0.750 ± 0.000 [0.75, 0.75] | — | 1,000 | 12 | cpu |",
                    "| paper | sac.init_alpha=0.1 | 0.375 ± 0.125 [0.50, 0.25] | — | 1,000 | 12 | cpu |"]
    assert "commit abc1234" in text


def test_an_empty_or_missing_folder_is_refused_and_nothing_is_written(tmp_path, capsys):
    with pytest.raises(SystemExit) as missing:
        probe_table.main([str(tmp_path / "nope")])
    assert missing.value.code == 2
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as empty:
        probe_table.main([str(tmp_path / "empty")])
    assert empty.value.code == 2
    assert capsys.readouterr().err.count("is not a folder of run summaries") == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_a_run_folder_joins_as_a_variant_and_a_bad_one_is_refused(tmp_path, capsys):
    folder = variant(tmp_path, "fixed", {"init_alpha": 0.2}, [0.75, 0.75])
    table1_run = tmp_path / "runs" / "table1-composite"
    table1_run.mkdir()
    (table1_run / "config.json").write_text(json.dumps({"env": "ant_random_goal", "sac": {"init_alpha": 0.1}}))
    (table1_run / "summary.json").write_text(json.dumps(summary(table1_run, [0.5, 0.5])))
    assert probe_table.main([str(folder), "--run", f"paper={table1_run}"]) == 0
    text = (tmp_path / "probe.md").read_text()
    assert "| paper | sac.init_alpha=0.1 | 0.500 ± 0.000 [0.50, 0.50] |" in text
    assert "| fixed | sac.init_alpha=0.2 |" in text
    (tmp_path / "probe.md").unlink()
    with pytest.raises(SystemExit) as bad:
        probe_table.main([str(folder), "--run", f"paper={tmp_path / 'nowhere'}"])
    assert bad.value.code == 2 and "expected NAME=RUN_DIR" in capsys.readouterr().err
    assert not (tmp_path / "probe.md").exists()
