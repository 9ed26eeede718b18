"""Runs that never lose work: kill -9 at planted and random moments, then resume; and every
bad input refused in one line with exit code 2, leaving the run folder as it was.

The kills run the real command line in subprocesses (tests/fault_driver.py). A run killed
inside an epoch, between its log line and its checkpoint, in the middle of a checkpoint
save and at random moments, and resumed each time, must end bit for bit where the same run
uninterrupted ends: every array of its final checkpoint, its log (less the timings) and
its final evaluation.
"""

from __future__ import annotations

import json
import os
import pathlib
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from composer import cli
from composer.checkpoint import Checkpointer
from conftest import run_log

HERE = pathlib.Path(__file__).parent
DRIVER = HERE / "fault_driver.py"
EPOCHS = 8
TINY = ["--env", "pointmass", "policy=flat", "sac.batch_size=16", "sac.hidden=16,16", "train.num_envs=4",
        f"train.epochs={EPOCHS}", "train.steps_per_epoch=16", "train.buffer_size=256", "train.warmup_steps=16",
        "train.eval_episodes=4", "train.seeds=2", "train.episode_length=10"]
TIMINGS = ("seconds", "env_steps_per_s")


def _env():
    env = dict(os.environ, PYTHONPATH=f"{HERE.parent}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    env.setdefault("JAX_COMPILATION_CACHE_DIR", str(pathlib.Path.home() / ".cache" / "composer" / "jax"))
    return env


def _start(point: str, epoch: int, args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(DRIVER), point, str(epoch), "--", *args], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _finish(proc: subprocess.Popen, timeout: float = 600) -> tuple[int, str]:
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


def _run(point: str, epoch: int, args: list[str]) -> tuple[int, str]:
    return _finish(_start(point, epoch, args))


def _untimed(log):
    return [{k: v for k, v in r.items() if k not in TIMINGS} for r in log]


def _final_arrays(run_dir):
    ckpt = Checkpointer(run_dir / "checkpoints")
    step = ckpt.latest_step()
    stored = ckpt._manager.restore(step)["state"]  # raw arrays, as saved
    ckpt.close()
    return step, {k: np.asarray(v) for k, v in stored.items()}


def _lines(run_dir) -> int:
    path = run_dir / "log.jsonl"
    return len(path.read_text().splitlines()) if path.exists() else 0


class Reference:
    """The uninterrupted run, started at once in the background (tracing a program leaves the
    second core idle, so it runs beside the first killed run almost for free)."""

    def __init__(self, runs: pathlib.Path):
        self.dir = runs / "reference"
        self._proc = _start("none", 0, TINY + [f"runs_dir={runs}", "run_name=reference"])

    def folder(self) -> pathlib.Path:
        if self._proc is not None:
            code, out = _finish(self._proc)
            assert code == 0, out
            self._proc = None
        return self.dir


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return Reference(tmp_path_factory.mktemp("reference"))


@pytest.mark.slow  # make test-all only; make test keeps test_runner's resume-after-kill and exact-resume tests
def test_kill_9_anywhere_then_resume_equals_the_uninterrupted_run(reference, tmp_path):
    run_dir = tmp_path / "killed"
    resume = ["--resume", str(run_dir)]
    died = []

    # Planted: inside epoch 2's program; after epoch 3's log line; in the middle of epoch 4's save.
    code, out = _run("in_epoch", 2, TINY + [f"runs_dir={tmp_path}", "run_name=killed"])
    died.append(code)
    assert [r["epoch"] for r in run_log(run_dir)] == [1], out
    code, out = _run("after_log", 3, resume)
    died.append(code)
    assert [r["epoch"] for r in run_log(run_dir)] == [1, 2, 3], out
    assert Checkpointer(run_dir / "checkpoints").latest_step() == 2
    code, out = _run("in_save", 4, resume)
    died.append(code)
    assert any(".orbax-checkpoint-tmp" in p.name for p in (run_dir / "checkpoints").iterdir()), out
    assert Checkpointer(run_dir / "checkpoints").latest_step() == 3
    assert died == [-signal.SIGKILL] * 3, out

    # A random moment (seeded): kill -9 from outside, within two epochs of training restarting.
    before = _lines(run_dir)
    proc = _start("none", 0, resume)
    while proc.poll() is None and _lines(run_dir) <= before:
        time.sleep(0.005)
    time.sleep(random.Random(19).uniform(0.0, 0.6))  # an epoch and its save take about 0.3 s
    proc.send_signal(signal.SIGKILL)
    code, out = _finish(proc)
    assert code == -signal.SIGKILL, out  # it was still running

    for _ in range(3):  # resume until finished
        code, out = _run("none", 0, resume)
        if code == 0:
            break
    assert code == 0, out

    reference = reference.folder()
    assert _untimed(run_log(run_dir)) == _untimed(run_log(reference))
    ref_step, ref_arrays = _final_arrays(reference)
    step, arrays = _final_arrays(run_dir)
    assert step == ref_step == EPOCHS and arrays.keys() == ref_arrays.keys()
    for k in ref_arrays:
        assert np.array_equal(arrays[k], ref_arrays[k]), f"state leaf {k} differs"
    final = json.loads((run_dir / "summary.json").read_text())["final"]
    assert final == json.loads((reference / "summary.json").read_text())["final"]


# ---- bad input: one line, exit code 2, nothing of the run changed ------------------------


def _snapshot(root: pathlib.Path) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(root.rglob("*")) if p.is_file()} | {
            str(p.relative_to(root)) + "/": None for p in root.rglob("*") if p.is_dir()}


def _edit_config(run_dir, section, field, value):
    data = json.loads((run_dir / "config.json").read_text())
    (data[section] if section else data)[field] = value
    (run_dir / "config.json").write_text(json.dumps(data))


def _truncate_checkpoints(run_dir):
    for step in (run_dir / "checkpoints").iterdir():
        for f in (step / "state").rglob("*"):
            if f.is_file() and f.parent.name == "d" and f.stat().st_size > 1000:
                f.write_bytes(f.read_bytes()[:100])


def _break_json(run_dir):
    (run_dir / "config.json").write_text((run_dir / "config.json").read_text()[:-5])


NEW = ["train", "--no-progress", "--env", "pointmass"]
RESUME = ["train", "--no-progress", "--resume", "{run}"]
BAD_INPUTS = [
    # (what, argv, damage done to the run folder first, expected text of the one line)
    ("unknown scene", ["train", "--env", "nope"], None, "unknown ENV 'nope'; known: "),
    ("infinite temperature", NEW + ["composite.temperature=inf"], None, "composite.temperature must be a finite number"),
    ("nan learning rate", NEW + ["sac.learning_rate=nan"], None, "sac.learning_rate must be a finite number"),
    ("discount out of range", NEW + ["sac.discount=1.5"], None, "sac.discount must be in [0, 1], got 1.5"),
    ("negative seed", NEW + ["train.seed=-1"], None, "train.seed must be in [0, "),
    ("no seeds", NEW + ["train.seeds=0"], None, "train.seeds must be > 0, got 0"),
    ("more env steps than the counter holds", NEW + ["train.epochs=1e9"], None, "env steps per trial"),
    ("not a number", NEW + ["sac.hidden=64,x"], None, "sac.hidden='x': expected a value of type int"),
    ("unknown field", NEW + ["sac.bach_size=64"], None, "unknown config field 'sac.bach_size'"),
    ("unknown skill", NEW + ["skills=up,sideways"], None, "sideways"),
    ("more devices than the host has", NEW + ["train.devices=2"], None, "train.devices=2, but jax sees 1 device(s)"),
    ("run folder exists", NEW + ["runs_dir={runs}", "run_name={name}"], None, "exists; resume it with --resume"),
    ("--overwrite with a bad value keeps the old run", NEW + ["--overwrite", "runs_dir={runs}", "run_name={name}",
                                                              "sac.learning_rate=-1"], None,
     "sac.learning_rate must be > 0"),
    ("resume: another network shape", RESUME + ["sac.hidden=64,64"], None,
     "cannot resume with sac.hidden=64,64: the run was trained with sac.hidden=16,16, which sets the networks' shapes"),
    ("resume: more envs", RESUME + ["train.num_envs=8"], None, "cannot resume with train.num_envs=8"),
    ("resume: another scene", RESUME + ["env=ant_push"], None, "cannot resume with env=ant_push"),
    ("resume: another policy", RESUME + ["policy=composite"], None, "cannot resume with policy=composite"),
    ("resume: another architecture", RESUME + ["composite.architecture=no_brnn"], None,
     "cannot resume with composite.architecture=no_brnn"),
    ("resume: zero epochs", RESUME + ["train.epochs=0"], None, "train.epochs must be > 0"),
    ("resume: not a run folder", ["train", "--resume", "{runs}/nothing-here"], None, "has no config.json"),
    ("resume: config.json cut short", RESUME, _break_json, "is not valid JSON"),
    ("resume: config.json with a text for a number", RESUME, lambda d: _edit_config(d, "sac", "batch_size", "16"),
     "sac.batch_size='16': expected a value of type int"),
    ("resume: config.json with an unknown field", RESUME, lambda d: _edit_config(d, "train", "epochz", 3),
     "unknown TrainConfig field(s) epochz"),
    ("resume: every checkpoint damaged", RESUME, _truncate_checkpoints, "restores: 8: ValueError: OUT_OF_RANGE"),
    ("negative time limit", NEW + ["--time-limit", "-5"], None, "--time-limit must be a positive number of seconds"),
    ("report of a folder that is no run", ["report", "{runs}"], None, "config.json"),
]


def test_a_run_whose_checkpoints_are_all_damaged_says_so_in_one_line_from_the_shell(reference, tmp_path):
    """As a real process (not in pytest's, which catches what orbax's unfinished reads
    report): the error is the only line on stderr, and the exit code is 2."""
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(reference.folder(), run_dir)
    _truncate_checkpoints(run_dir)
    proc = subprocess.run([sys.executable, "-m", "composer", "train", "--no-progress", "--resume", str(run_dir)],
                          env=_env(), capture_output=True, text=True, timeout=300)
    err = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(err) == 1 and err[0].startswith("error: no checkpoint in"), proc.stderr[-3000:]


@pytest.mark.parametrize("what,argv,damage,expected", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_one_line_exit_2_nothing_changed(reference, tmp_path, capsys, what, argv, damage, expected):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(reference.folder(), run_dir)
    if damage is not None:
        damage(run_dir)
    before = _snapshot(tmp_path)
    argv = [a.format(run=run_dir, runs=tmp_path, name="run") for a in argv]
    assert cli.main(argv) == 2, what
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("error: ") and expected in err[0], err
    assert _snapshot(tmp_path) == before, "the command changed files before failing"
