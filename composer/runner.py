"""Runs a training job into its own folder: config, log, checkpoints, summary and pictures.

Python only runs between epochs here: the epoch itself is one jitted program, vmapped
over the trials (seeds). Layout of a run folder::

    runs/<name>/config.json   the full config
               log.jsonl      one line per epoch, every metric per seed
               checkpoints/   orbax checkpoints of the whole training state
               summary.json   final evaluation, mean and spread over seeds
               learning_curve.png, attention.png
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import sys
import time
from typing import Any, NamedTuple

import jax
import numpy as np

from composer import plots, replay, runlog, time_limit
from composer import config as C
from composer import skills as skill_files
from composer.checkpoint import Checkpointer
from composer.tensorboard_log import TensorBoard
from composer.parallel import DataParallel
from composer import hiro, sac, td3
from composer.policies import composite_policy, flat_policy
from composer.training import make_train, over_trials
from envs_mjx import registry


class NonFiniteLossError(RuntimeError):
    pass


class RunExistsError(FileExistsError):
    pass


def make_policy(config: C.Config, env, skill_set=None):
    """The composite over ``skill_set`` or, with ``config.policy == "flat"``, a flat policy
    (HIRO's low level, under ``learner=hiro``)."""
    if config.policy == "composite":
        return composite_policy(skill_set, env.split.skill, config.composite)
    return flat_policy(env.action_size, C.hidden(config))


def make_learner(config: C.Config, env, policy, axis_name=None):
    """The learner ``config.learner`` names, over ``policy``."""
    if config.learner == "hiro":
        if config.hiro.goal_space == "full" and not hasattr(env, "goal_state"):
            raise C.ConfigError(f"hiro.goal_space 'full' needs a scene with a full-state goal space (the ant's "
                                f"tasks); {config.env} has only 'xy'")
        return hiro.make_learner(env, policy, config, axis_name)
    if config.learner == "td3":
        return td3.make_learner(policy, env.observation_size, env.action_size, config.td3, axis_name)
    return sac.make_learner(policy, env.observation_size, env.action_size, config.sac, axis_name)


def evaluation_scene(config: C.Config, env):
    """The scene evaluation runs: the training scene ``env`` itself, unless the registry
    evaluates ``config.env`` otherwise (HIRO's tasks train on random goals and are evaluated
    at a fixed one)."""
    if registry.evaluated_as_trained(config.env):
        return env
    return registry.make_evaluation(config.env, **C.scene_params(config))


def make_scenes(config: C.Config):
    """``config``'s training scene, with ``config.scene``'s parameters, and its evaluation
    scene; a parameter the scene does not take, or a value it refuses, is a ConfigError."""
    params = C.scene_params(config)
    try:
        env = registry.make(config.env, **params)
        return env, evaluation_scene(config, env)
    except registry.UnknownSceneError as err:
        if not params:
            raise
        raise C.ConfigError(f"{' '.join(f'scene.{k}={v}' for k, v in params.items())}: {err}") from None


def build(config: C.Config, scene=None):
    """Scene, skills, policy, learner and trainer for ``config``; refuses bad input first.
    ``scene`` replaces the registry's scene (for training and evaluation both)."""
    config = C.resolve(C.validate(config))
    env, eval_env = (scene, scene) if scene is not None else make_scenes(config)
    skill_set = None
    if config.policy == "composite":
        family = registry.skill_family(config.env)
        names = config.skills or tuple(registry.skill_names(family))
        skill_set = skill_files.load_set(family, names, config.skill_dir)
        skill_set.check_scene(config.env, env.split.skill, env.action_size)
    policy = make_policy(config, env, skill_set)
    dp = DataParallel(config.train.devices)
    if dp.devices > 1:
        dp.mesh()  # refuses more devices than this host has, before anything is written
    learner = make_learner(config, env, policy, dp.axis_name)
    trainer = make_train(env, learner, config.train, C.batch_size(config), dp, eval_env)
    return env, skill_set, learner, trainer


def _host(tree):
    return jax.tree.map(lambda x: np.asarray(x).tolist(), jax.device_get(tree))


def _write_atomic(path: pathlib.Path, text: str) -> None:
    """Replaces ``path`` with ``text`` in one rename, so a kill leaves the old file or the new one."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _append_log(path: pathlib.Path, record: dict) -> None:
    runlog.append(path, record)


def _read_log(path: pathlib.Path, epochs: int, log=print) -> list[dict]:
    """The first ``epochs`` records of a run's log. A line cut short by a kill, or lines lost,
    end the history there (with one line saying so): the resumed run redoes nothing, but its
    curves miss those epochs."""
    history = runlog.read(path)[0][:epochs]
    if len(history) < epochs:
        log(f"{path} holds {len(history)} whole line(s) for the checkpoint's {epochs} epochs; "
            f"the learning curves will miss the rest")
    return history


def read_run_config(run_dir: str | pathlib.Path) -> C.Config:
    """A run folder's saved config; refuses a folder that is not a run, or a damaged config.json."""
    path = pathlib.Path(run_dir) / "config.json"
    if not path.exists():
        raise FileNotFoundError(f"{run_dir} has no config.json: not a run folder")
    return C.from_dict(C.read_json(path))


def _new_run_dir(config: C.Config, overwrite: bool) -> pathlib.Path:
    name = config.run_name or f"{config.env}-{config.policy}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir = pathlib.Path(config.runs_dir) / name
    if run_dir.exists():
        if not overwrite:
            raise RunExistsError(f"run folder {run_dir} exists; resume it with --resume {run_dir}, "
                                 f"pick another run_name=..., or pass --overwrite to replace it")
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    _write_atomic(run_dir / "config.json", C.dumps(config) + "\n")
    return run_dir


def _refuse_existing(config: C.Config, overwrite: bool) -> None:
    """Refuses a new run whose folder exists, before anything is compiled."""
    if config.run_name and not overwrite and (pathlib.Path(config.runs_dir) / config.run_name).exists():
        _new_run_dir(config, overwrite)  # raises RunExistsError


class RestoredRun(NamedTuple):
    """A run folder's newest good checkpoint with everything built to use it."""

    config: C.Config
    env: Any
    skill_set: Any
    learner: Any
    trainer: Any
    train_state: Any  # trial-stacked: leading axis = trials
    params: dict  # each trial's task parameters
    labels: list[str]
    epoch: int


def load_run(run_dir: str | pathlib.Path, log=print) -> RestoredRun:
    """Rebuilds a run from its folder and restores its newest checkpoint that restores, only
    reading the folder: for evaluating, rendering or reporting a trained policy."""
    run_dir = pathlib.Path(run_dir)
    config = C.resolve(C.validate(read_run_config(run_dir)))
    env, skill_set, learner, trainer = build(config)
    tasks_path = run_dir / "tasks.json"
    params, labels = trial_params(json.loads(tasks_path.read_text()) if tasks_path.exists() else None,
                                  config.train.seeds)
    t = config.train
    trials = over_trials(env, learner, t, C.batch_size(config), DataParallel(t.devices), trainer.eval_env)
    # Shapes only: restoring needs no warm-up of the envs.
    template = jax.eval_shape(trials.init, jax.random.split(jax.random.key(t.seed), len(labels)), params)
    checkpointer = Checkpointer(run_dir / "checkpoints")
    try:
        ts, meta, _ = checkpointer.restore_newest(template, log)
    finally:
        checkpointer.close()
    return RestoredRun(config, env, skill_set, learner, trainer, ts, params, labels, int(meta["epoch"]))


def run(config: C.Config, resume: str | None = None, overwrite: bool = False, scene=None, progress: bool = True,
        log=print, overrides: tuple[str, ...] = (), tasks: dict | None = None,
        time_limit_s: float | None = None) -> dict:
    """Trains ``config.train.seeds`` trials side by side; returns the summary.

    With ``resume``, the config is the run folder's own, with ``overrides``
    (``section.field=value`` words, e.g. ``train.epochs=40`` to train on) applied and
    recorded in its config.json; ``config`` is then not used.

    ``tasks`` (``{name: task parameters}``, see ``MjxScene.with_task_params``) trains
    ``seeds`` trials of each task of one scene family in the same program, task-major:
    trial ``i`` is task ``i // seeds``. ``time_limit_s`` stops before an epoch that would end
    past it (``composer.time_limit``; the summary says so), for jobs that must fit a time slot;
    a run so stopped draws no attention picture until it finishes. The limit counts from this
    call: building, compiling and restoring are part of what it bounds.
    """
    entered = time.time()  # (a resumed GPU sitting spends a minute or more before its first epoch)
    saved = None
    if resume is not None:  # nothing in the run folder is written until its checkpoint has restored
        run_dir = pathlib.Path(resume)
        saved = read_run_config(run_dir)
        config = C.resolve(C.validate(C.apply_overrides(saved, list(overrides))))
        saved = C.resolve(saved)  # (a run saved before a choice was recorded)
        C.check_resume(saved, config)
    else:
        _refuse_existing(config, overwrite)
        config = C.resolve(C.validate(config))  # the run's config.json records the choices made
    env, skill_set, learner, trainer = build(config, scene)
    t = config.train
    if resume is not None and (run_dir / "tasks.json").exists():
        tasks = json.loads((run_dir / "tasks.json").read_text())
    params, labels = trial_params(tasks, t.seeds)
    trials = over_trials(env, learner, t, C.batch_size(config), DataParallel(t.devices), trainer.eval_env)
    keys = jax.random.split(jax.random.key(t.seed), len(labels))
    eval_keys = jax.random.split(jax.random.key(t.seed + C.EVAL_SEED_OFFSET), len(labels))
    init = jax.jit(trials.init)
    epoch_fn = jax.jit(trials.epoch, donate_argnums=0)  # the replay is updated in place, not copied
    eval_fn = jax.jit(trials.evaluate)

    history, start = [], 0
    if resume is not None:
        checkpointer = Checkpointer(run_dir / "checkpoints")
        if checkpointer.steps():
            # Shapes only: the state comes from the checkpoint, so init's warm-up (and, without a
            # compile cache, its compile) is not spent on a state that would be thrown away.
            ts, meta, step = checkpointer.restore_newest(jax.eval_shape(init, keys, params), log)
            for damaged in [s for s in checkpointer.steps() if s > step]:
                log(f"set aside the damaged checkpoint {damaged} as "
                    f"{checkpointer.set_aside(damaged, run_dir / 'damaged_checkpoints')}")
            start = int(meta["epoch"])
            history = _read_log(run_dir / "log.jsonl", start, log)
        else:
            ts = init(keys, params)
        if config != saved:  # recorded only once the new config has built and the state restored
            _write_atomic(run_dir / "config.json", C.dumps(config) + "\n")
            log(f"resuming with changed config: {' '.join(overrides)}")
        log(f"resumed from epoch {start}")
    else:  # an --overwrite replaces the old folder only once the new run has built and started
        ts = init(keys, params)
        run_dir = _new_run_dir(config, overwrite)
        checkpointer = Checkpointer(run_dir / "checkpoints")
        if tasks is not None:
            _write_atomic(run_dir / "tasks.json", json.dumps({k: _host(v) for k, v in tasks.items()}) + "\n")
    log(f"run folder: {run_dir}  (device: {device_name()}{f' x {t.devices}' if t.devices > 1 else ''}, "
        f"jax {jax.__version__})")
    log(f"replay: {t.buffer_size:,} transitions per trial x {len(labels)} trials = "
        f"{replay.nbytes(ts.buffer) / 2**20:.1f} MiB on {jax.devices()[0].platform}")
    # Lines past the checkpoint (a kill between logging and saving) are dropped, not repeated.
    runlog.rewrite(run_dir / "log.jsonl", history)
    board = (TensorBoard(run_dir / "tensorboard", labels, purge_step=history[-1]["env_steps"] + 1 if history else 0)
             if config.tensorboard else None)

    bar = _progress(range(start, t.epochs), progress)
    warnings: list[str] = []
    # for the time limit: how long an epoch takes (earlier sittings' from the log, this one's as
    # they end), and the last checkpoint's save, which stopping costs (Table 1's replays are
    # gigabytes, saved every 5 epochs but always on a stop)
    epoch_seconds = time_limit.logged_seconds(history)
    save_seconds, timed_save = 0.0, False
    started = time.time()
    for e in bar:
        tic = time.time()
        new_ts, metrics = epoch_fn(ts, params)
        metrics = jax.device_get(metrics)
        bad = np.asarray(metrics["first_nonfinite_step"])
        if np.any(bad >= 0):
            trial = int(np.argmax(bad >= 0))
            last = checkpointer.latest_step()
            where = checkpointer.path(last) if last is not None else "none (no epoch finished yet)"
            raise NonFiniteLossError(f"non-finite loss at env step {int(bad[trial])} (trial {labels[trial]}) in "
                                     f"epoch {e + 1}; "
                                     f"training stopped. Last good checkpoint: {where}")
        ts = new_ts
        evaluation = jax.device_get(
            eval_fn(ts.learner, jax.vmap(jax.random.fold_in, (0, None))(eval_keys, e), params))
        seconds = time.time() - tic
        record = {"epoch": e + 1, "env_steps": int(np.asarray(ts.env_steps)[0]), "seconds": seconds,
                  "env_steps_per_s": len(labels) * trainer.vec_steps_per_epoch * t.num_envs / seconds}
        record.update(_host(metrics))
        record.update(_host(evaluation))
        history.append(record)
        _append_log(run_dir / "log.jsonl", record)
        if board is not None:
            board.write(record)
        epoch_seconds.append(seconds)
        out_of_time = e + 1 < t.epochs and not time_limit.next_fits(
            time_limit_s, time.time() - entered + save_seconds, epoch_seconds)
        if out_of_time or (e + 1) % t.checkpoint_every == 0 or e + 1 == t.epochs:
            # A periodic save is written while the next epochs train; the sitting's first save
            # waits, so its time is what a stop (which waits for its save) is known to cost.
            wait = out_of_time or e + 1 == t.epochs or not timed_save
            saving = time.time()
            checkpointer.save(e + 1, ts, {"epoch": e + 1}, wait=wait)
            if wait:
                save_seconds, timed_save = time.time() - saving, True
        _postfix(bar, record)
        warning = None if warnings else unreached_entropy_warning(config, history, env.action_size)
        if warning is not None:  # said once a run
            warnings.append(warning)
            log(warning)
        diverged = np.asarray(metrics.get("unstable_episodes", 0))
        if np.any(diverged > 0):  # the scene ended them and zeroed their last observation and reward
            trials = ", ".join(str(labels[i]) for i in np.flatnonzero(diverged > 0))
            log(f"epoch {e + 1}: {int(np.sum(diverged))} episode(s) ended on a diverged physics state "
                f"(trial(s) {trials})")
        if out_of_time:
            log(f"time limit of {time_limit_s:.0f} s: another epoch (about {min(epoch_seconds):.0f} s, and "
                f"{save_seconds:.0f} s to save it) would end past it after {time.time() - entered:.0f} s; "
                f"stopping after epoch {e + 1} of {t.epochs}")
            break
    checkpointer.close()
    if board is not None:
        board.close()

    summary = summarize(config, history, time.time() - started)
    summary["trials"] = labels
    summary["stopped_by_time_limit"] = len(history) < t.epochs
    summary["warnings"] = warnings
    _write_atomic(run_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    if history:
        plots.learning_curve(history, run_dir / "learning_curve.png",
                             keys=[k for k in ("eval_success", "eval_normalized_distance", "eval_return")
                                   if k in history[-1]])
    # drawn once the run is done: drawing compiles a rollout, which a sitting stopped by its time
    # limit has no time left for (on Ant Cross Maze it outlasted a device call's margin)
    if (skill_set is not None and draws_paths(env) and config.composite.architecture in C.WEIGHTED_ARCHITECTURES
            and not summary["stopped_by_time_limit"]):
        depict_attention(env, trainer, ts, skill_set.names, run_dir / "attention.png")
    summary["run_dir"] = str(run_dir)
    summary["final_state"] = ts
    return summary


def trial_params(tasks: dict | None, seeds: int) -> tuple[dict, list[str]]:
    """Each trial's task parameters (leading axis: trials, task-major) and its label."""
    if not tasks:
        return {}, [f"seed{s}" for s in range(seeds)]
    names = list(tasks)
    stacked = jax.tree.map(lambda *x: np.repeat(np.stack([np.asarray(v, np.float32) for v in x]), seeds, axis=0),
                           *[tasks[n] for n in names])
    return stacked, [f"{n}/seed{s}" for n in names for s in range(seeds)]


# How far a learned alpha must have grown, and over how many epochs of entropy under target,
# before a run says its target entropy looks out of the policy's reach.
ALPHA_GROWTH_WARNING = 100.0
ENTROPY_WARNING_EPOCHS = 3


def unreached_entropy_warning(config: C.Config, history: list[dict], action_size: int) -> str | None:
    """A one-line warning when SAC's learned alpha has grown ``ALPHA_GROWTH_WARNING`` times over
    its start while every one of the last ``ENTROPY_WARNING_EPOCHS`` epochs' mean log pi stayed
    above -target_entropy (entropy under target) and alpha rose in each, for any trial; else None.
    Under Adam log alpha then climbs by up to the learning rate per update, without end: the
    paper variant's composite over near-deterministic skills cannot reach SAC's -|A| on the
    ant scenes (results/composite_entropy.md)."""
    if config.learner != "sac" or not config.sac.learn_alpha or len(history) < ENTROPY_WARNING_EPOCHS:
        return None
    recent = history[-ENTROPY_WARNING_EPOCHS:]
    if any("alpha" not in h or "log_prob" not in h for h in recent):
        return None
    target = sac.target_entropy(config.sac, action_size)
    alpha = np.asarray([np.atleast_1d(h["alpha"]) for h in recent], dtype=float)  # (epochs, trials)
    log_prob = np.asarray([np.atleast_1d(h["log_prob"]) for h in recent], dtype=float)
    rising = np.all(np.diff(alpha, axis=0) > 0, axis=0) if len(recent) > 1 else np.ones(alpha.shape[1], bool)
    flagged = (np.all(log_prob > -target, axis=0) & rising
               & (alpha[-1] >= ALPHA_GROWTH_WARNING * config.sac.init_alpha))
    if not np.any(flagged):
        return None
    trial = int(np.argmax(alpha[-1] * flagged))
    return (f"warning: alpha grew from {config.sac.init_alpha:g} to {alpha[-1, trial]:.3g} (trial {trial}) while "
            f"log pi stayed above {-target:g} for {ENTROPY_WARNING_EPOCHS} epochs: the policy does not reach "
            f"sac.target_entropy={target:g}, so the entropy bonus grows without end "
            f"(experiments/composite_entropy.py measures a composite's reach); lower sac.target_entropy "
            f"or set sac.learn_alpha=false")


def seed_figures(record: dict) -> dict:
    """An epoch record's evaluation metrics (per-seed lists), each as mean, std, min, max and per seed."""
    figures = {}
    for key, value in record.items():
        if key.startswith("eval_"):
            v = np.asarray(value, dtype=float)
            figures[key] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
                            "max": float(v.max()), "per_seed": v.tolist()}
    return figures


def summarize(config: C.Config, history: list[dict], wall_s: float) -> dict:
    last = history[-1] if history else {}
    figures = seed_figures(last)
    steady = [h["env_steps_per_s"] for h in history[1:]] or [h["env_steps_per_s"] for h in history]
    return {
        "env": config.env,
        "learner": config.learner,
        "policy": config.policy,
        "seeds": config.train.seeds,
        "eval_episodes_per_seed": config.train.eval_episodes,
        "env_steps_per_seed": last.get("env_steps"),
        "epochs": len(history),
        "wall_clock_s": wall_s,
        "env_steps_per_s_steady": float(np.median(steady)) if steady else None,
        "device": device_name(),
        "devices": config.train.devices,
        "versions": _versions(),
        "final": figures,
    }


def device_name() -> str:
    """The card's name, or the CPU's model and core count when jax runs on the CPU."""
    device = jax.devices()[0]
    if device.platform != "cpu":
        return device.device_kind
    import os

    model = "cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"CPU: {model}, {os.cpu_count()} cores"


def _versions() -> dict:
    import flax
    import mujoco

    return {"jax": jax.__version__, "mujoco": mujoco.__version__, "flax": flax.__version__,
            "python": sys.version.split()[0]}


def release_compiled_programs() -> None:
    """Drops jax's in-memory compiled programs; a program needed again comes back from the
    persistent cache. On XLA:CPU each kept program holds its own memory mappings, and a long
    process outgrows the kernel's limit on them (vm.max_map_count, 65,530 here): a PPO tuning
    sweep of 8 settings x 3 seeds crashed in its 23rd seed (LLVM "Cannot allocate memory",
    then a segfault), the test suite late in its run. Comparisons call it between methods
    (brax PPO between seeds, whose programs brax builds afresh), the tests between files."""
    import gc

    jax.clear_caches()
    gc.collect()


def draws_paths(env) -> bool:
    """Whether the scene says where its observations put the agent (``path_xy``)."""
    try:
        env.path_xy(np.zeros((env.observation_size,), np.float32))
    except NotImplementedError:
        return False
    return True


def draw_attention(run_dir: str | pathlib.Path, out: str | pathlib.Path | None = None, log=print) -> pathlib.Path:
    """Draws a run's attention picture afresh from its newest checkpoint (default
    ``RUN/attention.png``): for runs that predate a scene's picture, or a later checkpoint.
    A run without weights to draw is a ConfigError, raised before anything is written."""
    restored = load_run(run_dir, log)
    config = restored.config
    if restored.skill_set is None or config.composite.architecture not in C.WEIGHTED_ARCHITECTURES:
        raise C.ConfigError(f"{run_dir} has no skill weights to draw: it needs policy=composite with one of "
                            f"the architectures {', '.join(C.WEIGHTED_ARCHITECTURES)}")
    if not draws_paths(restored.env):
        raise C.ConfigError(f"{config.env} does not say where its agent is (path_xy): no picture to draw")
    path = pathlib.Path(out) if out else pathlib.Path(run_dir) / "attention.png"
    return depict_attention(restored.env, restored.trainer, restored.train_state, restored.skill_set.names, path)


def depict_attention(env, trainer, ts, skill_names, path, episodes: int = 32, shown: int = 3):
    """Deterministic paths from the first seed's policy, with their weights: one per goal
    where the scene has a fixed set (``env.goals``), else its first ``shown`` episodes, each
    with its own goal where that is a point of the path's plane."""
    learner_state = jax.tree.map(lambda x: x[0], ts.learner)
    final, traj = jax.jit(trainer.rollout, static_argnums=2)(learner_state, jax.random.key(7), episodes)
    final, traj = jax.device_get((final, traj))
    fixed = hasattr(env, "goals")
    goals = np.asarray(final.info["goal"]) if "goal" in final.info else None
    axes = getattr(env, "path_axes", ("x", "y"))
    paths, seen = [], []
    for ep in range(episodes):
        if fixed and any(np.allclose(goals[ep], g) for g in seen):
            continue
        if not fixed and len(paths) == shown:
            break
        steps = int(np.asarray(traj["alive"])[:, ep].sum())
        obs = np.asarray(traj["obs"])[: steps + 1, ep]
        paths.append({"xy": np.asarray(env.path_xy(obs)), "weights": np.asarray(traj["policy"]["weights"])[:steps, ep]})
        if getattr(getattr(env, "layout", None), "blocks", ()):  # where the ant pushed them
            paths[-1]["blocks_xy"] = np.asarray(env.block_path_xy(obs))
        if fixed:
            seen.append(goals[ep])
        if goals is not None and axes == ("x", "y") and goals.shape[-1] == 2:
            paths[-1]["goal"] = goals[ep]  # a star on it, in the path's colour
    walls, blocks = scene_rectangles(env)
    if not fixed:
        return plots.attention_paths(paths, skill_names, path, axes=axes, marks_x=getattr(env, "path_marks_x", None),
                                     walls=walls, blocks=blocks)
    cost = lambda X, Y: np.min([np.hypot(X - g[0], Y - g[1]) for g in np.asarray(env.goals)], axis=0)  # noqa: E731
    return plots.attention_paths(paths, skill_names, path, goals=np.asarray(env.goals), position_cost=cost,
                                 walls=walls, blocks=blocks)


def scene_rectangles(env) -> tuple[list | None, list | None]:
    """A scene's walls and its movable blocks (where they start) as (x_low, y_low, x_high,
    y_high) rectangles of the plane, each None where it has none: the ant scenes keep them
    in ``env.layout``, the point-mass maze its walls in ``env.walls``."""
    layout = getattr(env, "layout", None)
    walls = getattr(layout, "walls", None) or getattr(env, "walls", None) or ()
    blocks = [b.box for b in getattr(layout, "blocks", ())]
    rectangle = lambda box: (*box.lower()[:2], *box.upper()[:2])  # noqa: E731
    return [rectangle(w) for w in walls] or None, [rectangle(b) for b in blocks] or None


def _progress(iterable, enabled: bool):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, desc="epochs", unit="epoch", dynamic_ncols=True)


def _postfix(bar, record):
    if not hasattr(bar, "set_postfix"):
        return
    shown = {"steps/s": f"{record['env_steps_per_s']:.0f}"}
    for key in ("eval_success", "eval_return", "eval_velocity_along"):
        if key in record:
            shown[key.replace("eval_", "")] = f"{np.mean(record[key]):.2f}"
    bar.set_postfix(shown)
