"""brax's own PPO (``brax.training.agents.ppo.train``, not rewritten) as a method of the
paper's comparisons: trained on our scene, evaluated by our evaluation.

Two things are ours: the envs brax trains on draw a fresh start and goal after each episode
(``envs_mjx.wrappers.brax_training_wrap``; brax's own auto-reset returns every env to its
first goal), and every evaluation is ``composer.training.make_evaluation``'s over brax's
deterministic policy, so PPO's rows report the figures the SAC rows do (the final distance
over the initial one at the end of ``eval_episodes`` deterministic episodes, success).

brax trains one seed per call; the seeds run one after another. Each seed's evaluations go
to ``seed_<k>.jsonl`` in the run folder as it finishes, so a sitting stopped by its time
limit goes on from the next seed; once every seed is done they are joined into the
``log.jsonl`` that ``experiments/comparison.py`` reads (one record per evaluation, each
figure a per-seed list). A result file's incomplete PPO row carries the finished seeds' logs
(``progress``), so a sitting on a fresh GPU host goes on from them too. ``seeds_at_once``
seeds train side by side, each brax's own program in a thread (or, with
``side_by_side="processes"``, a process of its own): on an H100 four of Pusher's in threads
took 35.5 s where one after another took 86.4 s (``results/bench_ppo_seeds_unroll32.json``).
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import functools
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import jax

from composer import config as C
from composer import runlog, runner, time_limit
from composer.training import make_evaluation
from composer.types import Learner
from envs_mjx.wrappers import brax_training_wrap


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """brax's PPO settings. Defaults: the paper's Table 4 where it says (discount 0.99, a batch
    of 1000 samples per policy iteration: here 8 x 4 minibatches x unroll 32 = 1,024 env
    steps, 32 envs), else brax's published ant settings (its training notebook: 4 passes,
    normalized observations), except what was tuned (below, each with its record).
    brax's batch counts unrolls; its ant notebook's 4,096 envs, batch 2,048 x 32 minibatches
    x unroll 5 spend 0.33M env steps on one iteration, 3 in Table 1's budget of 1M.

    Tuned on Pusher (CPU, 3 seeds each, Table 1's evaluation; 2026-12-23): the unroll was the
    setting that mattered. Over reward scaling 1/10 x entropy 1e-3/1e-2 x unroll 8/32 (128 envs),
    unroll 8 stayed at 0.82-0.98 normalized distance and unroll 32 with reward scaling 1 and
    entropy 1e-3 reached 0.480 +- 0.082 (results/cpu/pusher_ppo_unroll_tuning.md); learning
    rate 3e-4 there 0.748 +- 0.230 (pusher_ppo_unroll32_lr.md). But 128 envs x unroll 32 is
    4,096 samples per iteration, 4x the paper's batch, and brax rounds a budget up to whole
    iterations (294,912 env steps against unroll 8's 258,048). At one budget both divide
    (229,376): 128 envs (4,096 samples) 0.795 +- 0.052, 32 envs with batch 8 (1,024 samples,
    the paper's) 0.433 +- 0.245 (pusher_ppo_matched_budget_{128,32}envs.md): the defaults
    (at 258,048 env steps they reached 0.576 +- 0.275: pusher_ppo_unroll32_32envs.md). On the CPU-sized
    Hurdle (3 seeds x 81,920 env steps) they did 0.793 +- 0.009 against the old defaults' (unroll 8,
    reward scaling 10, entropy 1e-2) 0.825 +- 0.019 (halfcheetah_hurdle_ppo_unroll{32,8}.md); on
    the CPU-sized Random Goal neither learnt anything at that budget: 1.121 +- 0.066 against
    1.063 +- 0.074, within the spreads (ant_random_goal_ppo_unroll{32,8}.md)."""

    # At 32 envs each env contributes one unroll of 32 steps to an iteration's 1,024 samples
    # (unroll 8 at 128 envs, the default until the tuning above, gave GAE 8-step returns and
    # learnt nearly nothing). brax requires batch_size * num_minibatches to be a multiple of
    # num_envs. On a GPU brax trains one seed per program: a Pusher seed took about 20 s fixed
    # (its compile and tracing) and 0.8 s per 51k-step epoch at 128 envs x unroll 32 (H100,
    # results/bench_ppo_seeds_unroll32*.json); at 32 envs its env steps are 4x as sequential.
    num_envs: int = 32
    batch_size: int = 8
    num_minibatches: int = 4
    unroll_length: int = 32
    num_updates_per_batch: int = 4
    # brax's ant notebook uses 3e-4; 1e-3 was best in every tuning so far (with tanh, CPU):
    # point mass 0.177 +- 0.002 against 0.256 +- 0.057 (3 seeds x 32k env steps), Pusher
    # 0.849 +- 0.331 against 0.958 +- 0.240 (2 seeds x 77k) (results/*_ppo_tuning.md), and
    # with unroll 32 (above)
    learning_rate: float = 1e-3
    entropy_cost: float = 1e-3  # brax's notebook 1e-2 (the tuning above)
    discounting: float = 0.99
    reward_scaling: float = 1.0  # brax's notebook 10 (the tuning above)
    gae_lambda: float = 0.95
    clipping_epsilon: float = 0.3
    normalize_observations: bool = True
    hidden: tuple[int, ...] = (64, 64, 64, 64)  # brax's default policy MLP for PPO ant
    # between hidden layers. The paper's Table 4 says ReLU (brax's default is swish); tanh is
    # the default because with ReLU PPO learnt nothing on the point mass. One seed each, these
    # defaults otherwise with learning rate 3e-4, normalized distance of 32 deterministic episodes (CPU): ReLU 4x64
    # 1.04 at 41k env steps, 0.96 at 205k; ReLU 2x256 0.98 at 123k; tanh 4x64 0.57 at 25k,
    # 0.18 at 49k; tanh 2x64 0.17 at 41k. TRPO also did better with tanh, by less
    # (TRPOConfig.activation); results/*_ppo_tuning.* hold the seeded comparisons.
    activation: str = "tanh"
    # How many seeds train at once, each brax's own program in a thread of its own: brax's
    # train runs one seed, and at Table 1's 32 envs a seed leaves an accelerator mostly idle.
    # But at 32 envs threads did not help on an H100 (2026-12-23, Pusher, 1M env steps a seed):
    # one at a time a seed took about 85 s; five at once had not finished after 400 s.
    # How the run is executed, not what it learns: left out of the run's name (run_settings).
    seeds_at_once: int = 1
    # What runs seeds side by side: "threads" of this process, or "processes", one per seed
    # (``python -m experiments.brax_ppo --run-dir D --seed K``). Most of a seed's fixed cost is
    # host work that holds Python's lock (brax traces its program again for every seed: about
    # 20 s of a 1M-step seed's 36 s at 128 envs on an H100, as long on the CPU), which threads take
    # in turn and processes each on a core of their own. Also left out of the run's name.
    # Measured in Table 1's sittings (1M env steps a seed): on Ant Random Goal (H100) five
    # processes took 254-261 s a batch on a fresh host, about 190 s with the compile cache warm,
    # against about 101 s a seed one at a time (twice the throughput); on HalfCheetah Hurdle
    # (H200) five had not finished their batch after 460 s, against 106 s a seed one at a time
    # (no gain, and the batch was lost to its call's timeout). Measure a scene before relying on it.
    side_by_side: str = "threads"


ACTIVATIONS = ("tanh", "relu", "swish", "elu", "gelu", "sigmoid")  # of jax.nn, between hidden layers
SIDE_BY_SIDE = ("threads", "processes")  # what trains PPOConfig.seeds_at_once seeds at once


def check(ppo: PPOConfig) -> None:
    """Refuses, in one line naming the setting, what brax's train would fail on deep inside
    (its assertion on the batch) or train nonsense with."""
    for name in ("num_envs", "batch_size", "num_minibatches", "unroll_length", "num_updates_per_batch",
                 "seeds_at_once"):
        if getattr(ppo, name) < 1:
            raise ValueError(f"ppo.{name} must be a positive integer, got {getattr(ppo, name)!r}")
    if not ppo.hidden or min(ppo.hidden) < 1:
        raise ValueError(f"ppo.hidden must be one or more positive layer widths, got {ppo.hidden!r}")
    for name in ("learning_rate", "reward_scaling", "clipping_epsilon"):
        if not 0.0 < getattr(ppo, name) < float("inf"):
            raise ValueError(f"ppo.{name} must be positive and finite, got {getattr(ppo, name)!r}")
    if not 0.0 <= ppo.entropy_cost < float("inf"):
        raise ValueError(f"ppo.entropy_cost must be >= 0 and finite, got {ppo.entropy_cost!r}")
    for name in ("discounting", "gae_lambda"):
        if not 0.0 <= getattr(ppo, name) <= 1.0:
            raise ValueError(f"ppo.{name} must lie in [0, 1], got {getattr(ppo, name)!r}")
    if ppo.side_by_side not in SIDE_BY_SIDE:
        raise ValueError(f"ppo.side_by_side must be one of {', '.join(SIDE_BY_SIDE)}, got {ppo.side_by_side!r}")
    if ppo.activation not in ACTIVATIONS:
        raise ValueError(f"ppo.activation must be one of {', '.join(ACTIVATIONS)}, got {ppo.activation!r}")
    samples = ppo.batch_size * ppo.num_minibatches
    if samples % ppo.num_envs:
        raise ValueError(f"ppo.num_envs ({ppo.num_envs}) must divide batch_size x num_minibatches ({samples}): "
                         "brax's PPO collects whole unrolls of every env")


def run_settings(ppo: PPOConfig) -> dict:
    """The settings that decide what a PPO run learns (its folder's name hashes them)."""
    settings = dataclasses.asdict(ppo)
    del settings["seeds_at_once"], settings["side_by_side"]
    return settings


def leave_memory_to_seed_processes(ppo: PPOConfig) -> None:
    """Where seeds train in processes of their own (``side_by_side="processes"``), they share
    the accelerator with this process: called before jax first touches it (the comparisons'
    ``main`` does, once its settings are read), this process then takes the memory it uses
    instead of jax's 75% up front, which would leave the seeds' processes a quarter of the card."""
    if ppo.side_by_side == "processes" and ppo.seeds_at_once > 1:
        os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")


def _seed_log(run_dir: pathlib.Path, seed: int) -> pathlib.Path:
    return run_dir / f"seed_{seed}.jsonl"


def train_ppo(config: C.Config, ppo: PPOConfig, run_dir: pathlib.Path, epochs: int,
              time_limit_s: float | None, log=print) -> bool:
    """Trains ``config.train.seeds`` seeds of brax's PPO on ``config.env`` for
    ``epochs * config.train.steps_per_epoch`` env steps each, evaluating after each epoch's
    worth; True when every seed is done (a ``comparison.Method.train``). ``ppo.seeds_at_once``
    seeds train side by side, each in its own thread or process (``ppo.side_by_side``; brax's
    train is one seed's program). A sitting starts a seed (beside others or after them) only
    if one as long as the quickest finished so far, earlier sittings' included, still ends
    within ``time_limit_s`` (``composer.time_limit``): with nothing finished yet, the first
    seeds side by side start together whatever the limit. A seed begun stops, its epochs lost,
    once its third and later epochs say it would end past the limit (``ends_past``)."""
    from experiments.bench import _ensure_device_put_replicated

    _ensure_device_put_replicated()  # (brax calls what jax 0.10 removed)
    env, eval_env = runner.make_scenes(config)  # refuses scene parameters before the folder is written
    logged = [runlog.read(_seed_log(run_dir, s))[0] for s in range(config.train.seeds)]
    pending = [s for s, records in enumerate(logged) if len(records) < epochs]
    to_train = len(pending)
    side_by_side = min(ppo.seeds_at_once, to_train)
    # the seeds' records say how many trained at once, as this sitting does (fewer than the
    # setting where fewer are left): a plan reads a seed's seconds per batch of that many
    ppo = dataclasses.replace(ppo, seeds_at_once=max(side_by_side, 1))
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps({"config": C.to_dict(config), "ppo": dataclasses.asdict(ppo),
                                                     "epochs": epochs}, indent=2) + "\n")
    started = time.time()
    lock = threading.Lock()
    # each seed's whole training (brax's train cannot stop inside one): the finished seeds' own
    # from their logs (earlier sittings', carried ones), then this sitting's as they end
    seed_seconds = [sum(time_limit.logged_seconds(records)) for records in logged if len(records) >= epochs]
    stopped, failures = [], []
    evaluation = _shared_evaluation(config, eval_env)
    # a seed begun stops once its steady epochs say it would end past the limit (its epochs
    # are lost, but the call's timeout does not then kill the sitting and every seed with it)
    deadline = None if time_limit_s is None else started + time_limit_s
    one_at_a_time = side_by_side <= 1
    in_processes = not one_at_a_time and ppo.side_by_side == "processes"

    def next_seed() -> int | None:
        with lock:
            if stopped or failures or not pending:
                return None
            # a seed (the sitting's first too) starts only if one as long as the quickest finished
            # one ends within the limit; with none finished yet, the first seeds side by side do.
            # (else a sitting continuing a row starts a batch that its call's timeout then kills)
            if not time_limit.next_fits(time_limit_s, time.time() - started, seed_seconds):
                stopped.append(True)
                return None
            return pending.pop(0)

    def work() -> None:
        try:
            while (seed := next_seed()) is not None:
                seed_started = time.time()
                log(f"{run_dir}: brax PPO, seed {seed + 1} of {config.train.seeds}, "
                    f"{epochs * config.train.steps_per_epoch:,} env steps")
                try:
                    if in_processes:
                        _train_seed_in_process(run_dir, seed, deadline)  # (which writes the seed's log)
                    else:
                        _train_seed(config, ppo, env, epochs, seed, evaluation, run_dir, deadline)
                except SeedStopped:
                    log(f"{run_dir}: brax PPO, seed {seed + 1} stopped: it would have ended past the time limit")
                    with lock:
                        stopped.append(True)
                    return
                if one_at_a_time:
                    # (side by side, another seed may be compiling: the caches are dropped after all)
                    runner.release_compiled_programs()
                with lock:
                    seed_seconds.append(time.time() - seed_started)
        except BaseException as err:  # noqa: BLE001 (re-raised in the calling thread)
            with lock:
                failures.append(err)

    if one_at_a_time:
        work()
    else:
        threads = [threading.Thread(target=work, name=f"ppo-seeds-{k}")
                   for k in range(side_by_side)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        runner.release_compiled_programs()
    if failures:
        raise failures[0]
    if stopped or pending:
        return False
    _join(run_dir, config.train.seeds)
    return True


def _shared_evaluation(config: C.Config, eval_env):
    """``evaluate(make_policy, params, key) -> figures``: Table 1's evaluation of brax's
    deterministic policy, compiled once for every seed (and thread) of the sitting."""
    lock, compiled = threading.Lock(), []
    episode_length = config.train.episode_length or eval_env.episode_length

    def evaluate(make_policy, params, key):
        with lock:
            if not compiled:
                learner = Learner(init=None, act=None, update=None,
                                  act_deterministic=lambda p, obs: (make_policy(p, deterministic=True)(
                                      obs, jax.random.key(0))[0], {}))
                compiled.append(jax.jit(make_evaluation(eval_env, learner, episode_length,
                                                        config.train.eval_episodes)[1]))
        return jax.device_get(compiled[0](params, key))

    return evaluate


class SeedStopped(Exception):
    """A seed stopped before its end: it would have ended past its sitting's deadline."""


# A seed's process that stopped so exits with this status (its parent raises SeedStopped).
STOPPED_STATUS = 3


def ends_past(ended_at: list[float], epochs: int, deadline: float | None) -> bool:
    """Whether a seed whose first ``len(ended_at)`` epochs ended at those clock times would end
    past ``deadline``, its remaining epochs each as long as its epochs after the second took on
    average: its first two hold its tracing and compiles (on Pusher about 27 s more than its
    3.3 s steady epochs), so a rate from them would stop seeds that fit. Needs three epochs; a
    finished seed never stops."""
    done = len(ended_at)
    if deadline is None or done < 3 or done >= epochs:
        return False
    per_epoch = (ended_at[-1] - ended_at[1]) / (done - 2)
    return ended_at[-1] + per_epoch * (epochs - done) > deadline


def _train_seed(config: C.Config, ppo: PPOConfig, env, epochs: int, seed: int, evaluate,
                run_dir: pathlib.Path, deadline: float | None = None) -> None:
    """One seed of brax's PPO, its evaluation records (one per epoch's worth of env steps)
    written to ``seed_<k>.jsonl`` in ``run_dir`` once it is done. Raises ``SeedStopped``, having
    written nothing, once its epochs say it would end past ``deadline`` (a clock time)."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as brax_ppo

    from experiments.comparison import commit

    # (device, commit: a row joined from seeds of several sittings names every card and commit)
    records, last, device, code = [], [time.time()], runner.device_name(), commit()

    def evaluated(step, make_policy, params):
        if step == 0:
            return  # brax also evaluates the initial policy; the records start after training
        figures = evaluate(make_policy, params, jax.random.key(1000 * seed + len(records)))
        now = time.time()
        # (ended_at: the clock time, so seeds trained side by side count their shared time once;
        # seeds_at_once: how many the sitting trained at once, by which a plan reads the seconds)
        records.append({"epoch": len(records) + 1, "env_steps": int(step), "seconds": now - last[0],
                        "ended_at": now, "seeds_at_once": ppo.seeds_at_once, "device": device, "commit": code,
                        **{k: float(v) for k, v in figures.items()}})
        last[0] = now
        if ends_past([r["ended_at"] for r in records], epochs, deadline):
            raise SeedStopped(f"seed {seed}: {len(records)} of {epochs} epochs would end past the deadline")

    brax_ppo.train(
        environment=env, num_timesteps=epochs * config.train.steps_per_epoch,
        episode_length=config.train.episode_length or env.episode_length, wrap_env_fn=brax_training_wrap,
        num_envs=ppo.num_envs, batch_size=ppo.batch_size, num_minibatches=ppo.num_minibatches,
        unroll_length=ppo.unroll_length, num_updates_per_batch=ppo.num_updates_per_batch,
        learning_rate=ppo.learning_rate, entropy_cost=ppo.entropy_cost, discounting=ppo.discounting,
        reward_scaling=ppo.reward_scaling, gae_lambda=ppo.gae_lambda, clipping_epsilon=ppo.clipping_epsilon,
        normalize_observations=ppo.normalize_observations, num_evals=epochs + 1, run_evals=False,
        network_factory=functools.partial(ppo_networks.make_ppo_networks,
                                          policy_hidden_layer_sizes=tuple(ppo.hidden),
                                          activation=getattr(jax.nn, ppo.activation)),
        seed=config.train.seed + seed, policy_params_fn=evaluated,
    )
    runlog.rewrite(_seed_log(run_dir, seed), records)  # in one rename: a seed's log is whole or absent


def progress(run_dir: pathlib.Path) -> dict | None:
    """The run's finished seeds, for a result file's incomplete row
    (``comparison.Method.progress``): their logs, so a sitting on another machine trains only
    the others. None before any seed finished."""
    try:
        described = json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError):
        return None
    seeds, epochs = described["config"]["train"]["seeds"], described["epochs"]
    logs = {}
    for seed in range(seeds):
        records = runlog.read(_seed_log(run_dir, seed))[0]
        if len(records) >= epochs:
            logs[str(seed)] = records
    return {"done": len(logs), "of": seeds, "unit": "seeds", "epochs": epochs, "logs": logs} if logs else None


def restore(run_dir: pathlib.Path, carried: dict) -> None:
    """Writes the carried seeds' logs (``progress``) where the run folder lacks them."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for seed, records in carried["logs"].items():
        path = _seed_log(run_dir, int(seed))
        if len(runlog.read(path)[0]) < len(records):
            runlog.rewrite(path, records)


def _join(run_dir: pathlib.Path, seeds: int) -> None:
    """``log.jsonl`` from the seeds' logs: one record per evaluation, each figure a per-seed list."""
    per_seed = [runlog.read(_seed_log(run_dir, s))[0] for s in range(seeds)]
    length = min(len(records) for records in per_seed)
    joined = []
    for i, seconds in enumerate(wall_seconds([records[:length] for records in per_seed])):
        rows = [records[i] for records in per_seed]
        record = {"epoch": i + 1, "env_steps": rows[0]["env_steps"], "seconds": seconds}
        # seeds carried from another machine's sitting (progress) may have trained on another
        # card, at another commit
        for key in ("device", "commit"):
            values = sorted({r[key] for r in rows if r.get(key)})
            if values:
                record[key] = " + ".join(values)
        record.update({k: [r[k] for r in rows] for k in rows[0] if k.startswith("eval_")})
        joined.append(record)
    runlog.rewrite(run_dir / "log.jsonl", joined)


def wall_seconds(per_seed: list[list[dict]]) -> list[float]:
    """Per epoch, the seconds the run's training took, from its seeds' records (as long, one
    list a seed): seeds that trained side by side count their shared time once. A record that
    says when it ended (``ended_at``) spans [ended_at - seconds, ended_at]; epoch i's figure is
    how much the union of all seeds' spans up to epoch i grew over that up to epoch i - 1, so
    the figures sum to the time some seed was training. A record without (logged before seeds
    carried it) adds its own seconds, as if its seed had trained alone."""
    spans, covered, out = [], 0.0, []
    for epoch in zip(*per_seed):
        alone = 0.0
        for record in epoch:
            if "ended_at" in record:
                spans.append((record["ended_at"] - record["seconds"], record["ended_at"]))
            else:
                alone += record["seconds"]
        total, reach = 0.0, -math.inf
        for start, end in sorted(spans):
            if end > reach:
                total += end - max(start, reach)
                reach = end
        out.append(total - covered + alone)
        covered = total
    return out


def _train_seed_in_process(run_dir: pathlib.Path, seed: int, deadline: float | None = None) -> None:
    """One seed in a process of its own (``ppo.side_by_side == "processes"``): the run
    folder's config.json says what to train and the process writes the seed's log, so a
    seed learns what it learns in a thread. Its output goes to ``seed_<k>.out`` there; a
    failure is raised here with its last line."""
    env = dict(os.environ)
    # one process per seed must leave the accelerator's memory to the others (jax would take
    # 75% of it in each) and read the compile cache this sitting writes
    env.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    if jax.config.jax_compilation_cache_dir:
        env.setdefault("JAX_COMPILATION_CACHE_DIR", str(jax.config.jax_compilation_cache_dir))
        env.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
                       str(jax.config.jax_persistent_cache_min_compile_time_secs))
    root = str(pathlib.Path(__file__).resolve().parents[1])  # (where `experiments` imports from)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    out = run_dir / f"seed_{seed}.out"
    with out.open("w") as stream:
        code = subprocess.run([sys.executable, "-m", "experiments.brax_ppo", "--run-dir", str(run_dir),
                               "--seed", str(seed), "--parent", str(os.getpid())]
                              + ([] if deadline is None else ["--deadline", repr(deadline)]),
                              stdout=stream, stderr=subprocess.STDOUT, env=env, check=False).returncode
    if code == STOPPED_STATUS:
        raise SeedStopped(f"seed {seed} in its own process stopped before the deadline")
    if code:
        lines = out.read_text().strip().splitlines()
        raise RuntimeError(f"brax PPO seed {seed} in its own process exited with status {code}: "
                           f"{lines[-1] if lines else 'no output'} (its output: {out})")


def _die_with(parent: int) -> None:
    """Asks Linux to kill this process when the one that started it ends (a sitting stopped by
    its call's timeout must not leave seeds training on the accelerator); elsewhere a no-op."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # it ended before the request was made
        os._exit(1)


def main(argv: list[str] | None = None) -> int:
    """A seed's process (``_train_seed_in_process``): trains seed ``--seed`` of the run in
    ``--run-dir`` as its config.json describes and writes ``seed_<k>.jsonl`` there."""
    parser = argparse.ArgumentParser(description="one seed of a brax PPO run, in a process of its own")
    parser.add_argument("--run-dir", type=pathlib.Path, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--parent", type=int, default=None, help="the pid whose end ends this process too")
    parser.add_argument("--deadline", type=float, default=None,
                        help="a clock time (time.time()): stop, with status 3, once the seed would end past it")
    args = parser.parse_args(argv)
    if args.parent is not None:
        _die_with(args.parent)
    from experiments.bench import _ensure_device_put_replicated

    described = json.loads((args.run_dir / "config.json").read_text())
    config, ppo = C.from_dict(described["config"]), C.from_dict(described["ppo"], PPOConfig)
    if not 0 <= args.seed < config.train.seeds:
        parser.exit(2, f"error: --seed must lie in [0, {config.train.seeds}), got {args.seed}\n")
    _ensure_device_put_replicated()
    env, eval_env = runner.make_scenes(config)
    try:
        _train_seed(config, ppo, env, described["epochs"], args.seed, _shared_evaluation(config, eval_env),
                    args.run_dir, args.deadline)
    except SeedStopped as stop:
        print(f"stopped: {stop}", flush=True)
        return STOPPED_STATUS
    return 0


if __name__ == "__main__":
    sys.exit(main())
