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
import pathlib
import shutil
import sys
import time

import jax
import numpy as np

from composer import plots, replay
from composer import config as C
from composer import skills as skill_files
from composer.checkpoint import Checkpointer
from composer.parallel import DataParallel
from composer.policies import composite_policy, flat_policy
from composer.sac import make_learner
from composer.training import make_train, over_trials
from envs_mjx import registry


class NonFiniteLossError(RuntimeError):
    pass


class RunExistsError(FileExistsError):
    pass


def build(config: C.Config, scene=None):
    """Scene, skills, policy, learner and trainer for ``config``; refuses bad input first."""
    C.validate(config)
    env = scene if scene is not None else registry.make(config.env)
    skill_set = None
    if config.policy == "composite":
        family = registry.skill_family(config.env)
        names = config.skills or tuple(registry.skill_names(family))
        skill_set = skill_files.load_set(family, names, config.skill_dir)
        skill_set.check_scene(config.env, env.split.skill, env.action_size)
        policy = composite_policy(skill_set, env.split.skill, config.composite)
    else:
        policy = flat_policy(env.action_size, config.sac.hidden)
    dp = DataParallel(config.train.devices)
    if dp.devices > 1:
        dp.mesh()  # refuses more devices than this host has, before anything is written
    learner = make_learner(policy, env.observation_size, env.action_size, config.sac, dp.axis_name)
    trainer = make_train(env, learner, config.train, config.sac.batch_size, dp)
    return env, skill_set, learner, trainer


def _host(tree):
    return jax.tree.map(lambda x: np.asarray(x).tolist(), jax.device_get(tree))


def _prepare_dir(config: C.Config, resume: str | None, overwrite: bool) -> pathlib.Path:
    if resume is not None:  # run() has already read its config.json
        return pathlib.Path(resume)
    name = config.run_name or f"{config.env}-{config.policy}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir = pathlib.Path(config.runs_dir) / name
    if run_dir.exists():
        if not overwrite:
            raise RunExistsError(f"run folder {run_dir} exists; resume it with --resume {run_dir}, "
                                 f"pick another run_name=..., or pass --overwrite to replace it")
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(C.dumps(config) + "\n")
    return run_dir


def run(config: C.Config, resume: str | None = None, overwrite: bool = False, scene=None, progress: bool = True,
        log=print, overrides: tuple[str, ...] = (), tasks: dict | None = None,
        time_limit_s: float | None = None) -> dict:
    """Trains ``config.train.seeds`` trials side by side; returns the summary.

    With ``resume``, the config is the run folder's own, with ``overrides``
    (``section.field=value`` words, e.g. ``train.epochs=40`` to train on) applied and
    recorded in its config.json; ``config`` is then not used.

    ``tasks`` (``{name: task parameters}``, see ``MjxScene.with_task_params``) trains
    ``seeds`` trials of each task of one scene family in the same program, task-major:
    trial ``i`` is task ``i // seeds``. ``time_limit_s`` stops after the first epoch that
    ends past it (the summary says so), for jobs that must fit a time slot.
    """
    if resume is not None:
        config_path = pathlib.Path(resume) / "config.json"
        if not config_path.exists():
            raise FileNotFoundError(f"cannot resume {resume}: it has no config.json")
        saved = C.from_dict(json.loads(config_path.read_text()))
        config = C.validate(C.apply_overrides(saved, list(overrides)))
    env, skill_set, learner, trainer = build(config, scene)
    if resume is not None and config != saved:  # recorded only once the new config has built
        config_path.write_text(C.dumps(config) + "\n")
        log(f"resuming with changed config: {' '.join(overrides)}")
    run_dir = _prepare_dir(config, resume, overwrite)
    tasks_path = run_dir / "tasks.json"
    if resume is not None and tasks_path.exists():
        tasks = json.loads(tasks_path.read_text())
    elif tasks is not None:
        tasks_path.write_text(json.dumps({k: _host(v) for k, v in tasks.items()}) + "\n")
    t = config.train
    params, labels = trial_params(tasks, t.seeds)
    trials = over_trials(env, learner, t, config.sac.batch_size, DataParallel(t.devices))
    keys = jax.random.split(jax.random.key(t.seed), len(labels))
    eval_keys = jax.random.split(jax.random.key(t.seed + 1_000_003), len(labels))
    init = jax.jit(trials.init)
    epoch_fn = jax.jit(trials.epoch)
    eval_fn = jax.jit(trials.evaluate)

    log(f"run folder: {run_dir}  (device: {device_name()}{f' x {t.devices}' if t.devices > 1 else ''}, "
        f"jax {jax.__version__})")
    ts = init(keys, params)
    log(f"replay: {t.buffer_size:,} transitions per trial x {len(labels)} trials = "
        f"{replay.nbytes(ts.buffer) / 2**20:.1f} MiB on {jax.devices()[0].platform}")
    checkpointer = Checkpointer(run_dir / "checkpoints")
    history, start = [], 0
    if resume is not None and checkpointer.latest_step() is not None:
        ts, meta = checkpointer.restore(ts)
        start = int(meta["epoch"])
        history = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()][:start]
        log(f"resumed from epoch {start}")
    # Lines past the checkpoint (a kill between logging and saving) are dropped, not repeated.
    (run_dir / "log.jsonl").write_text("".join(json.dumps(h) + "\n" for h in history))

    bar = _progress(range(start, t.epochs), progress)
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
        with open(run_dir / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        out_of_time = time_limit_s is not None and time.time() - started > time_limit_s and e + 1 < t.epochs
        if out_of_time or (e + 1) % t.checkpoint_every == 0 or e + 1 == t.epochs:
            checkpointer.save(e + 1, ts, {"epoch": e + 1})
        _postfix(bar, record)
        if out_of_time:
            log(f"time limit of {time_limit_s:.0f} s reached after epoch {e + 1} of {t.epochs}; stopping")
            break
    checkpointer.close()

    summary = summarize(config, history, time.time() - started)
    summary["trials"] = labels
    summary["stopped_by_time_limit"] = len(history) < t.epochs
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if history:
        plots.learning_curve(history, run_dir / "learning_curve.png",
                             keys=[k for k in ("eval_success", "eval_normalized_distance", "eval_return")
                                   if k in history[-1]])
    if skill_set is not None and hasattr(env, "goals") and config.composite.architecture in C.WEIGHTED_ARCHITECTURES:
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


def summarize(config: C.Config, history: list[dict], wall_s: float) -> dict:
    last = history[-1] if history else {}
    figures = {}
    for key, value in last.items():
        if key.startswith("eval_"):
            v = np.asarray(value, dtype=float)
            figures[key] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
                            "max": float(v.max()), "per_seed": v.tolist()}
    steady = [h["env_steps_per_s"] for h in history[1:]] or [h["env_steps_per_s"] for h in history]
    return {
        "env": config.env,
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


def depict_attention(env, trainer, ts, skill_names, path, episodes: int = 32):
    """One deterministic path per goal from the first seed's policy, with its weights."""
    learner_state = jax.tree.map(lambda x: x[0], ts.learner)
    final, traj = jax.jit(trainer.rollout, static_argnums=2)(learner_state, jax.random.key(7), episodes)
    final, traj = jax.device_get((final, traj))
    goals = np.asarray(final.info["goal"])
    paths, seen = [], []
    for ep in range(episodes):
        if any(np.allclose(goals[ep], g) for g in seen):
            continue
        seen.append(goals[ep])
        steps = int(np.asarray(traj["alive"])[:, ep].sum())
        xy = np.asarray(traj["obs"])[: steps + 1, ep, :2]
        paths.append({"xy": xy, "weights": np.asarray(traj["policy"]["weights"])[:steps, ep]})
    cost = lambda X, Y: np.min([np.hypot(X - g[0], Y - g[1]) for g in np.asarray(env.goals)], axis=0)  # noqa: E731
    return plots.attention_paths(paths, skill_names, path, goals=np.asarray(env.goals), position_cost=cost)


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
