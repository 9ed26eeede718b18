"""composer/runlog.py: a run's log.jsonl reads as the whole records written before any line a
kill cut short, for every reader (the runner, the comparisons, TRPO's method, the report)."""

from __future__ import annotations

import json

from composer import runlog
from experiments import comparison


def _log(path, records, tail=""):
    path.write_text("".join(json.dumps(r) + "\n" for r in records) + tail)


def test_whole_records_before_a_cut_line(tmp_path):
    path = tmp_path / "log.jsonl"
    records = [{"epoch": 1, "x": [0.5]}, {"epoch": 2, "x": [0.25]}]
    _log(path, records, tail='{"epoch": 3, "x": [0.1')
    assert runlog.read(path) == (records, 1)
    _log(path, records, tail="12\n")  # a cut that still parses, as a number
    assert runlog.read(path) == (records, 1)
    _log(path, records, tail="\n\n")  # blank lines are not records and not left unread
    assert runlog.read(path) == (records, 0)
    # a record after a damaged line is not read: the log is a prefix of what was written
    _log(path, records[:1], tail='{"epo\n' + json.dumps(records[1]) + "\n")
    assert runlog.read(path) == (records[:1], 2)
    assert runlog.read(tmp_path / "missing.jsonl") == ([], 0)


def test_append_and_rewrite(tmp_path):
    path = tmp_path / "log.jsonl"
    _log(path, [{"epoch": 1}], tail='{"epoch": 2, "cut')
    runlog.rewrite(path, runlog.read(path)[0])
    runlog.append(path, {"epoch": 2})
    assert runlog.read(path) == ([{"epoch": 1}, {"epoch": 2}], 0)
    assert not (tmp_path / "log.jsonl.tmp").exists()


def test_a_comparison_counts_the_whole_epochs_of_a_cut_log(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    _log(run_dir / "log.jsonl", [{"epoch": 1}, {"epoch": 2}], tail='{"epoch": 3, "env_st')
    assert comparison.history(run_dir) == [{"epoch": 1}, {"epoch": 2}]
