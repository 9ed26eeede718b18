"""experiments/gpu_comparison.sh, the script every GPU call of a comparison runs, and
gpu_queue.sh, which runs several in one call, end to end on the CPU with a tiny TRPO: GPU time
is scarce, so a script broken here must not be found there. A call must bring back the card,
the log, the scene's result files (the checkout's file having gone in first) and the first
method's per-epoch log, a queue one archive per sitting; each refuses bad input in one line;
experiments/collect_gpu.py puts what came back into results/."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "experiments" / "gpu_comparison.sh"
TINY = ["--trpo", "num_envs=4", "--trpo", "rollout_length=8", "--trpo", "hidden=8,8", "--trpo", "value_epochs=2",
        "train.seeds=2", "train.epochs=1", "train.steps_per_epoch=64", "train.eval_episodes=4",
        "train.episode_length=20"]


def _env(out):
    # the script calls `python`: this interpreter's, with this checkout's code
    return {**os.environ, "OUT": str(out), "PATH": f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}",
            "PYTHONPATH": str(ROOT)}


def _workdir(out):
    """Where a call runs, as the GPU host runs it from a checkout: its own results/ (empty here,
    not this checkout's: a tiny sitting is not the committed rows' config) and runs/."""
    work = out.parent / f"{out.name}-work"  # beside OUT (which some tests make their tmp_path)
    (work / "results").mkdir(parents=True, exist_ok=True)
    return work


def _run(args, out):
    return subprocess.run(["bash", str(SCRIPT), *args], cwd=_workdir(out), env=_env(out), capture_output=True,
                          text=True, timeout=600)


def test_a_comparison_call_brings_back_its_files(tmp_path):
    out, runs = tmp_path / "out", tmp_path / "runs"
    out.mkdir()
    done = _run(["table1", "pointmass", "trpo", "60", "--runs", str(runs), *TINY], out)
    assert done.returncode == 0, done.stderr
    log = (out / "comparison.log").read_text()
    assert log.rstrip().endswith("rc=0"), log[-2000:]
    names = sorted(p.name for p in out.iterdir())
    assert names == ["card.txt", "comparison.log", "pointmass_comparison.json", "pointmass_comparison.md",
                     "pointmass_comparison_curves.png", "trpo_log.jsonl"]
    (run_dir,) = runs.iterdir()
    assert (out / "trpo_log.jsonl").read_text() == (run_dir / "log.jsonl").read_text()
    rows = {r["slug"]: r for r in json.loads((out / "pointmass_comparison.json").read_text())["rows"]}
    assert rows["trpo"]["complete"] and rows["trpo"]["env_steps_per_seed"] == 64
    assert len(out.joinpath("card.txt").read_text().splitlines()) >= 2  # the card, then jax's and mujoco's versions
    # a fresh host: the checkout's result file (here, this call's) goes in first, and its
    # complete row is kept, not trained again
    again = tmp_path / "again"
    again.mkdir()
    shutil.copy(out / "pointmass_comparison.json", _workdir(again) / "results")
    done = _run(["table1", "pointmass", "trpo", "60", "--runs", str(tmp_path / "fresh_runs"), *TINY], again)
    assert done.returncode == 0, done.stderr
    kept = {r["slug"]: r for r in json.loads((again / "pointmass_comparison.json").read_text())["rows"]}
    assert kept["trpo"]["complete"] and kept["trpo"]["history"] == rows["trpo"]["history"]
    assert not (tmp_path / "fresh_runs").exists() and not (again / "trpo_log.jsonl").exists()


def test_a_tagged_variants_call_brings_back_its_own_files(tmp_path):
    out, runs = tmp_path / "out", tmp_path / "runs"
    out.mkdir()
    done = _run(["table1", "pointmass", "trpo", "60", "--runs", str(runs), "--tag", "short", *TINY], out)
    assert done.returncode == 0, done.stderr
    assert (out / "comparison.log").read_text().rstrip().endswith("rc=0")
    assert sorted(p.name for p in out.iterdir()) == [
        "card.txt", "comparison.log", "pointmass_comparison_short.json", "pointmass_comparison_short.md",
        "pointmass_comparison_short_curves.png", "trpo_log.jsonl"]


def test_a_wrong_comparison_is_refused_in_one_line(tmp_path):
    done = _run(["bench", "pointmass", "trpo", "60"], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "error: first argument must be table1, tune or hiro, got 'bench'"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("method, tag, picture", [("composite", [], "pointmass_attention.png"),
                                                  ("no-brnn", [], "pointmass_no-brnn_attention.png"),
                                                  ("composite", ["--tag", "c01"], "pointmass_c01_attention.png")])
def test_a_composite_calls_picture_is_the_one_its_run_drew(method, tag, picture, tmp_path):
    # drawing it afresh restores the whole checkpoint and compiles a rollout: on Cross Maze that
    # outlasted a call; the run's own picture, drawn as it finished, is the same policy's. The
    # scene's picture is the paper variant's: an ablation's is named by its method, not over it,
    # and a tagged variant's by its tag (one tagged Push run once overwrote the untagged picture).
    out, runs = tmp_path / "out", tmp_path / "runs"
    out.mkdir()
    tiny_sac = ["train.num_envs=4", "train.seeds=1", "train.epochs=1", "train.steps_per_epoch=32",
                "train.warmup_steps=32", "train.eval_episodes=2", "train.episode_length=16", "sac.batch_size=16"]
    done = _run(["table1", "pointmass", method, "60", "--runs", str(runs), *tag, *tiny_sac], out)
    assert done.returncode == 0, done.stderr
    (run_dir,) = runs.iterdir()
    assert (out / picture).read_bytes() == (run_dir / "attention.png").read_bytes()
    assert [p.name for p in out.glob("*attention.png")] == [picture]
    assert picture not in (out / "comparison.log").read_text()  # not drawn again


QUEUE = ROOT / "experiments" / "gpu_queue.sh"


def _queue(args, out):
    return subprocess.run(["bash", str(QUEUE), *args], cwd=_workdir(out), env=_env(out), capture_output=True,
                          text=True, timeout=600)


def test_a_queue_runs_its_sittings_into_one_archive_each_and_collect_puts_them_in_results(tmp_path):
    from experiments import collect_gpu

    out, runs, results = tmp_path / "out", tmp_path / "runs", tmp_path / "results"
    out.mkdir()
    tiny = " ".join(TINY).replace("train.epochs=1", "train.epochs=2")
    # stopped by its limit after one epoch of two; the next sitting finishes the same run: the
    # later sitting's file is the one results keep
    first = f"table1 pointmass trpo 0 --runs {runs} {tiny}"
    second = f"table1 pointmass trpo 60 --runs {runs} {tiny}"
    done = _queue(["300", first, second], out)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["1-table1-pointmass.tar.gz", "2-table1-pointmass.tar.gz",
                                                     "card.txt", "queue.log"]
    log = (out / "queue.log").read_text().splitlines()
    assert [line.split(": rc=")[1].split(",")[0] for line in log] == ["0", "0"]
    # the log says which row the first left on the host half done; the second left none
    assert log[0].endswith("; begun, not finished: TRPO (1 of 2 epochs)") and "begun" not in log[1]
    lines = []
    copied = collect_gpu.collect(out, results, log=lines.append)
    assert lines == [f"{k}-table1-pointmass: rc=0; pointmass_comparison.json, pointmass_comparison.md, "
                     "pointmass_comparison_curves.png" for k in (1, 2)]
    assert copied == ["pointmass_comparison.json", "pointmass_comparison.md", "pointmass_comparison_curves.png"] * 2
    (row,) = [r for r in json.loads((results / "pointmass_comparison.json").read_text())["rows"] if r["complete"]]
    assert row["slug"] == "trpo" and len(row["history"]) == 2  # the second sitting's
    assert len(list(runs.iterdir())) == 1  # one run, gone on


def test_a_queue_past_its_seconds_starts_no_more_sittings(tmp_path):
    done = _queue(["0", "table1 pointmass trpo 60"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["card.txt", "queue.log"]
    assert (tmp_path / "queue.log").read_text() == "1 'table1 pointmass trpo 60': not started, the queue's 0 s were spent\n"


def test_a_queue_refuses_a_bad_sitting_before_running_any(tmp_path):
    done = _queue(["300", "table1 pointmass trpo 60", "tabel1 pusher flat 60"], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "error: sitting 'tabel1 pusher flat 60' must start with table1, tune or hiro"
    done = _queue(["300", "table1 pusher flat"], tmp_path)
    assert done.stderr.strip() == "error: sitting 'table1 pusher flat' must give WHAT SCENE METHODS SECONDS first"
    done = _queue(["soon", "table1 pusher flat 60"], tmp_path)
    assert done.stderr.strip() == "error: first argument must be the queue's seconds, got 'soon'"
    # a setting the comparison would refuse, in the last sitting: refused before the first runs
    done = _queue(["300", "table1 pointmass trpo 60", "table1 pointmass trpo 60 --trpo max_kll=0.1"], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().startswith("error: sitting 'table1 pointmass trpo 60 --trpo max_kll=0.1': "
                                          "--trpo 'max_kll=0.1': expected FIELD=VALUE with FIELD one of: ")
    assert list(tmp_path.iterdir()) == []


def test_checking_sittings_trains_and_writes_nothing(tmp_path, monkeypatch):
    """Every comparison's --check takes what its sitting would and stops there; check_sittings
    names each refused sitting with the comparison's own reason."""
    from experiments import check_sittings

    monkeypatch.chdir(tmp_path)
    runs = tmp_path / "runs"
    good = [f"table1 pusher composer-ppo 200 --runs {runs} --composer-ppo clip_epsilon=0.2",
            f"table1 ant_cross_maze composite 500 --paper-budget --runs {runs}",
            f"tune halfcheetah_hurdle flat 300 --grid sac.reward_scale=1,20 --runs {runs}",
            f"hiro ant_maze composite,flat 200 --runs {runs}",
            f"hiro ant_maze composite 200 --runs {runs} --tag 1m train.epochs=10"]
    assert check_sittings.main(good) == 0
    assert list(tmp_path.iterdir()) == []  # no run folder, no results
    assert check_sittings.check("table1 pusher composer-ppo 200 --composer-ppo clip=0.2").startswith(
        "--composer-ppo 'clip=0.2': expected FIELD=VALUE with FIELD one of: ")
    assert check_sittings.check("table1 pusher nope 200") == (
        "unknown method(s) nope for pusher; known: composite, no-attention, no-brnn, no-attention-no-brnn, "
        "released, flat, ppo, composer-ppo, trpo")
    assert check_sittings.check("tune pusher flat 200 --grid sac.rewardscale=1,20").startswith(
        "unknown config field 'sac.rewardscale'")
    assert check_sittings.check("tabel1 pusher flat 200") == (
        "must give WHAT SCENE METHODS SECONDS first, WHAT one of table1, tune, hiro")
    # the checkout's result file holds a row of another config: the sitting would drop it
    (tmp_path / "results").mkdir()
    row = {"method": "composite SAC (ours)", "slug": "composite", "complete": True, "run": "table1-pusher-composite-0"}
    (tmp_path / "results" / "pusher.json").write_text(json.dumps({"overrides": [], "rows": [row]}))
    assert check_sittings.check("table1 pusher composite 200 train.seeds=3").startswith(
        "results/pusher.json holds 1 measured row(s) of runs no method of this sitting names "
        "('composite SAC (ours)' (table1-pusher-composite-0)), and this sitting would drop them")
    # an unfinished row carrying finished seeds counts as measured; one without does not
    row.update(complete=False, progress={"done": 3})
    (tmp_path / "results" / "pusher.json").write_text(json.dumps({"rows": [row]}))
    assert "would drop them" in check_sittings.check("table1 pusher composite 200")
    del row["progress"]
    (tmp_path / "results" / "pusher.json").write_text(json.dumps({"rows": [row]}))
    assert check_sittings.check("table1 pusher composite 200") is None


def test_collect_takes_one_calls_files_and_leaves_its_records(tmp_path):
    from experiments import collect_gpu

    call, results = tmp_path / "call", tmp_path / "results"
    call.mkdir()
    for name in ("card.txt", "composite_log.jsonl", "table1.md"):
        (call / name).write_text("record\n")
    (call / "comparison.log").write_text("training\nrc=1\n")
    with pytest.raises(SystemExit) as exit_info:  # nothing but records: refused, nothing written
        collect_gpu.main([str(call), "--results", str(results)])
    assert exit_info.value.code == 2 and not results.exists()
    (call / "pusher_flat_tuning.json").write_text("{}\n")
    lines = []
    assert collect_gpu.collect(call, results, log=lines.append) == ["pusher_flat_tuning.json"]
    assert lines == ["the call: rc=1; pusher_flat_tuning.json"]  # a failed comparison is named
    assert sorted(p.name for p in results.iterdir()) == ["pusher_flat_tuning.json"]  # no table1.md: no scene file
    (call / "ant.tar.gz").write_bytes(b"")  # gpu_skills.sh's kind: refused before anything is copied
    (results / "pusher_flat_tuning.json").unlink()
    with pytest.raises(ValueError, match="ant.tar.gz: not a queue sitting's archive"):
        collect_gpu.collect(call, results)
    assert not list(results.iterdir())


def test_collect_merges_a_bench_call_into_the_committed_file_instead_of_copying_over_it(tmp_path):
    from experiments import collect_gpu

    def call(started, *trainers):
        return {"device": "GPU", "started": started, "commit": "abc", "versions": {"jax": "0", "brax": "0"},
                "rows": [{"trainer": t, "scene": "s", "num_envs": 128, "updates_per_vec_step": 8, "batch": 256,
                          "env_steps_per_s": 100.0, "updates_per_s": 10.0} for t in trainers]}

    old, cut = call("t0", "brax SAC (flat)"), call("t1", "brax SAC (flat)")
    results, first, second = tmp_path / "results", tmp_path / "1", tmp_path / "2"
    for folder, calls in ((results, [old, cut]), (first, [old, cut, call("t2", "composer SAC (flat)")]),
                          # the second call began from the committed file, not from the first's
                          (second, [old, {**cut, "rows": cut["rows"] * 2}, call("t3", "composer SAC (composite)")])):
        folder.mkdir()
        (folder / "bench_train.json").write_text(json.dumps({"calls": calls}))
    (first / "card.txt").write_text("GPU\n")
    (first / "command.log").write_text("rc=0\n")
    (first / "bench_train.md").write_text("the call's own table\n")
    lines = []
    assert collect_gpu.collect(first, results, log=lines.append) == ["GPU, t2"]
    assert collect_gpu.collect(second, results, log=lines.append) == ["GPU, t1", "GPU, t3"]
    merged = json.loads((results / "bench_train.json").read_text())["calls"]
    assert [(c["started"], len(c["rows"])) for c in merged] == [("t0", 1), ("t1", 2), ("t2", 1), ("t3", 1)]
    table = (results / "bench_train.md").read_text()
    assert table.index("GPU, t3") < table.index("GPU, t2") < table.index("GPU, t0")  # newest first
    assert sorted(p.name for p in results.iterdir()) == ["bench_train.json", "bench_train.md"]  # no records
    assert collect_gpu.collect(first, results, log=lines.append) == []  # again: nothing to add
    assert lines[-1].endswith("already holds every call in " + str(first / "bench_train.json"))
    (second / "bench_train.json").write_text('{"rows": []}')
    before = (results / "bench_train.json").read_text()
    with pytest.raises(SystemExit) as exit_info:
        collect_gpu.main([str(second), "--results", str(results)])
    assert exit_info.value.code == 2 and (results / "bench_train.json").read_text() == before
