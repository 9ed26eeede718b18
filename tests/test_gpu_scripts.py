"""experiments/gpu_comparison.sh, the script every GPU call of a comparison runs, end to end on
the CPU with a tiny TRPO: GPU time is scarce, so a script broken here must not be found there.
It must bring back the card, the log, the scene's result files (the checkout's file having gone
in first) and the first method's per-epoch log, and refuse a wrong first argument in one line."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "experiments" / "gpu_comparison.sh"
TINY = ["--trpo", "num_envs=4", "--trpo", "rollout_length=8", "--trpo", "hidden=8,8", "--trpo", "value_epochs=2",
        "train.seeds=2", "train.epochs=1", "train.steps_per_epoch=64", "train.eval_episodes=4",
        "train.episode_length=20"]


def _run(args, out):
    # the script calls `python`: this interpreter's
    env = {**os.environ, "OUT": str(out), "PATH": f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}"}
    return subprocess.run(["bash", str(SCRIPT), *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)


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


def test_a_wrong_comparison_is_refused_in_one_line(tmp_path):
    done = _run(["bench", "pointmass", "trpo", "60"], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == "error: first argument must be table1, tune or hiro, got 'bench'"
    assert list(tmp_path.iterdir()) == []


def test_a_composite_calls_picture_is_the_one_its_run_drew(tmp_path):
    # drawing it afresh restores the whole checkpoint and compiles a rollout: on Cross Maze that
    # outlasted a call; the run's own picture, drawn as it finished, is the same policy's
    out, runs = tmp_path / "out", tmp_path / "runs"
    out.mkdir()
    tiny_sac = ["train.num_envs=4", "train.seeds=1", "train.epochs=1", "train.steps_per_epoch=32",
                "train.warmup_steps=32", "train.eval_episodes=2", "train.episode_length=16", "sac.batch_size=16"]
    done = _run(["table1", "pointmass", "composite", "60", "--runs", str(runs), *tiny_sac], out)
    assert done.returncode == 0, done.stderr
    (run_dir,) = runs.iterdir()
    assert (out / "pointmass_attention.png").read_bytes() == (run_dir / "attention.png").read_bytes()
    assert "pointmass_attention.png" not in (out / "comparison.log").read_text()  # not drawn again
