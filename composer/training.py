"""The training loop every learner shares, as pure functions (purejaxrl style).

``make_train(env, learner, config, batch_size)`` returns a ``Trainer`` whose pieces are
pure and jittable: ``init(key)`` (networks, envs, replay and the random warm-up),
``epoch(state)`` (a ``lax.scan`` of env steps, replay inserts and gradient updates),
``evaluate(learner_state, key)`` (deterministic episodes in parallel) and ``train(key)``,
the whole run. Each can be vmapped over seeds, so several trials train in one program.

With ``DataParallel(devices=D)`` the same pieces run on each device of a mesh (see
``composer.parallel``): each steps its share of the envs, keeps their replay columns and
computes its share of every batch; the learner averages gradients over the devices.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from composer import replay
from composer.config import TrainConfig
from composer.parallel import REPLICATED, DataParallel, keys_for, split, uniform_for
from composer.types import Learner, Transition, act_collecting, act_evaluating, reset_memory, start_memory
from envs_mjx.wrappers import EpisodeAutoReset


class TrainState(NamedTuple):
    learner: Any
    buffer: replay.ReplayBuffer
    env_state: Any
    key: jax.Array
    env_steps: jax.Array  # summed over parallel envs
    epoch: jax.Array
    memory: Any = ()  # the learner's per-env memory (types.Memory), () for most learners


class Trainer(NamedTuple):
    init: Callable
    epoch: Callable
    evaluate: Callable
    rollout: Callable
    train: Callable
    vec_steps_per_epoch: int
    episode_length: int
    eval_env: Any = None  # the scene evaluate and rollout run


def _mean_tree(tree):
    return jax.tree.map(lambda x: jnp.mean(x, axis=0), tree)


SATURATED = 0.99  # |a| above this counts as at the action's bound (eval_action_saturation)


def make_evaluation(eval_env, learner: Learner, episode_length: int, eval_episodes: int,
                    dp: DataParallel = DataParallel()):
    """``(rollout_from, evaluate)`` of deterministic episodes of ``learner.act_deterministic``
    (through its memory, if it has one) on ``eval_env``; only that field of ``learner`` is
    read, so a learner outside the replay loop (TRPO, a wrapped brax policy) is evaluated
    by the same code and reports the same figures.

    - ``rollout_from(learner_state, reset_keys) -> (final, traj)``: one episode per key, in
      parallel; a finished episode's state is frozen (``traj``: per step, leading axis time)
    - ``evaluate(learner_state, key) -> dict``: means over ``eval_episodes`` episodes
      (``eval_return``, ``eval_<metric>`` at the episode's end, ``eval_mean_<metric>``,
      ``eval_action_saturation``, the share of action components beyond ±``SATURATED``,
      ``eval_normalized_distance`` where the scene has an ``initial_distance``; where it has a
      fixed set of goals, ``env.goals``, each goal's share of the episodes and its success and
      normalized distance, ``eval_goal<i>_*``)
    """

    def rollout_from(learner_state, reset_keys):
        episodes = reset_keys.shape[0]
        state = jax.vmap(eval_env.reset)(reset_keys)

        def step(carry, _):
            state, alive, memory = carry
            action, info, memory = act_evaluating(learner, learner_state, state.obs, memory)
            nxt = jax.vmap(eval_env.step)(state, action)
            keep = lambda new, old: jnp.where(  # noqa: E731
                alive.reshape(alive.shape + (1,) * (new.ndim - 1)) > 0, new, old
            )
            nxt = jax.tree.map(keep, nxt, state)
            record = {"obs": state.obs, "action": action, "reward": nxt.reward * alive, "alive": alive,
                      "policy": info, "metrics": nxt.metrics}
            return (nxt, alive * (1.0 - nxt.done), memory), record

        (final, _, _), traj = jax.lax.scan(step, (state, jnp.ones(episodes), start_memory(learner, episodes)), None,
                                           length=episode_length)
        return final, traj

    def evaluate(learner_state, key):
        """Means over ``eval_episodes`` deterministic episodes (split over the devices)."""
        final, traj = rollout_from(learner_state, keys_for(key, eval_episodes, dp))
        out = {"eval_return": jnp.mean(jnp.sum(traj["reward"], axis=0))}
        steps = jnp.maximum(jnp.sum(traj["alive"], axis=0), 1.0)
        out["eval_episode_length"] = jnp.mean(steps)  # steps until the episode ended (or the limit)
        out["eval_episode_fraction"] = jnp.mean(steps) / episode_length  # of the limit, for checks across scenes
        # the share of action components at their bound over the live steps: a deterministic
        # actor that saturates its tanh acts near bang-bang, and random bang-bang actions
        # throw the ant in most 50 s episodes (uniform ones seldom, on the low-torque ant)
        at_bound = jnp.mean((jnp.abs(traj["action"]) > SATURATED).astype(jnp.float32), axis=-1)
        out["eval_action_saturation"] = jnp.mean(jnp.sum(at_bound * traj["alive"], axis=0) / steps)
        for name, value in final.metrics.items():
            out[f"eval_{name}"] = jnp.mean(value)  # at the episode's end
            per_step = jnp.sum(traj["metrics"][name] * traj["alive"], axis=0) / steps
            out[f"eval_mean_{name}"] = jnp.mean(per_step)  # averaged over the episode
        for name in getattr(eval_env, "peak_metrics", ()):
            peak = jnp.max(jnp.where(traj["alive"] > 0, traj["metrics"][name], -jnp.inf), axis=0)
            out[f"eval_peak_{name}"] = jnp.mean(peak)  # the episode's highest value
        per_episode = {}
        if "distance" in final.metrics and "initial_distance" in final.info:
            per_episode["normalized_distance"] = final.metrics["distance"] / final.info["initial_distance"]
            out["eval_normalized_distance"] = jnp.mean(per_episode["normalized_distance"])
        # the figures the scene names (the ant goal tasks' "fallen" besides "success"), kept per
        # episode so that a scene with a fixed set of goals reports each goal's own
        for name in getattr(eval_env, "episode_metrics", ("success",)):
            if name in final.metrics:
                per_episode[name] = final.metrics[name]
        goals = getattr(eval_env, "goals", None)  # a fixed set (Cross Maze, the point mass): figures per goal
        weighted = {} if goals is None or "goal" not in final.info else goal_shares(final.info["goal"], goals,
                                                                                  per_episode)
        # equal shares: the mean of the devices' means is the mean
        return per_goal_means(dp.mean({**out, **weighted}))

    return rollout_from, evaluate


def goal_shares(episode_goal, goals, per_episode: dict) -> dict:
    """For a scene with a fixed set of goals (``env.goals``, one row each), each goal's share
    of the episodes, ``eval_goal<i>_fraction``, and its episodes' figures weighted by it (means
    over all episodes, so that they average over devices like the rest); ``per_goal_means``
    turns them into each goal's own means. Which goal an episode had: the nearest to its own."""
    goals = jnp.asarray(goals)[:, : episode_goal.shape[-1]]
    nearest = jnp.argmin(jnp.linalg.norm(episode_goal[:, None, :] - goals[None], axis=-1), axis=1)
    out = {}
    for i in range(goals.shape[0]):
        mine = (nearest == i).astype(jnp.float32)
        out[f"eval_goal{i}_fraction"] = jnp.mean(mine)
        for name, value in per_episode.items():
            out[f"weighted_goal{i}_{name}"] = jnp.mean(mine * value)
    return out


def per_goal_means(figures: dict) -> dict:
    """``figures`` with ``goal_shares``' weighted means turned into ``eval_goal<i>_<figure>``,
    the mean over the episodes that had goal ``i`` (0 where none had it, as its
    ``eval_goal<i>_fraction`` then says)."""
    out = {}
    for key, value in figures.items():
        if key.startswith("weighted_goal"):
            i, name = key[len("weighted_goal"):].split("_", 1)
            out[f"eval_goal{i}_{name}"] = value / jnp.maximum(figures[f"eval_goal{i}_fraction"], 1e-9)
        else:
            out[key] = value
    return out


def make_train(env, learner: Learner, config: TrainConfig, batch_size: int,
               dp: DataParallel = DataParallel(), eval_env=None) -> Trainer:
    """The pieces of one trial. With ``dp.devices > 1`` they are the code each device runs
    under ``shard_map`` (``over_trials`` wraps them): env states and replay columns are
    this device's share, everything else the same on every device. ``eval_env``: the
    scene that evaluation and rollouts run (HIRO's tasks train on random goals and are
    evaluated at a fixed one), by default ``env``."""
    episode_length = config.episode_length or getattr(env, "episode_length", 1000)
    wrapped = EpisodeAutoReset(env, episode_length)
    reset_all = jax.vmap(wrapped.reset)
    step_all = jax.vmap(wrapped.step)
    n = config.num_envs  # over all devices
    n_local = dp.share(n, "train.num_envs")
    dp.share(batch_size, "sac.batch_size")  # (refuses sizes that do not split evenly)
    dp.share(config.eval_episodes, "train.eval_episodes")
    rows = config.buffer_size // n
    vec_steps = config.steps_per_epoch // n
    warmup_vec_steps = math.ceil(config.warmup_steps / n)
    obs_size, action_size = env.observation_size, env.action_size
    # "auto" is resolved with the rest of the config (config.resolve); here it means off.
    features = learner.features if config.cache_skill_outputs == "on" else None

    eval_env = env if eval_env is None else eval_env
    if learner.memory is not None and dp.devices > 1:
        raise ValueError("a learner with a memory (HIRO) runs on one device")

    def transition(state, action, next_state, obs_features=None, extras=()) -> Transition:
        terminal = next_state.done * (1.0 - next_state.info["truncation"])
        next_obs = next_state.info["next_obs"]
        if "unstable" in next_state.metrics:
            # A diverged physics step (the scene ended the episode and zeroed its reward and
            # observation) is the simulator's failure, not the task's end: stored as a step
            # that left the agent where it was, bootstrapped. As a terminal worth 0 it would
            # be worth more than going on wherever rewards are negative (every goal task's).
            diverged = next_state.metrics["unstable"] > 0
            terminal = jnp.where(diverged, 0.0, terminal)
            next_obs = jnp.where(diverged[..., None], state.obs, next_obs)
        out = Transition(state.obs, action, next_state.reward, 1.0 - terminal, next_obs, extras=extras)
        if features is None:
            return out
        with jax.named_scope("skill_cache"):
            return out._replace(obs_features=features(state.obs) if obs_features is None else obs_features,
                                next_obs_features=features(out.next_obs))

    def init(key) -> TrainState:
        k_learner, k_env, k_warm, key = jax.random.split(key, 4)
        learner_state = learner.init(k_learner)
        env_state = reset_all(keys_for(k_env, n, dp))
        memory = start_memory(learner, n_local)
        one = lambda tree: jax.tree.map(lambda x: jnp.zeros(x.shape[1:], x.dtype), tree)  # noqa: E731
        example = Transition(
            jnp.zeros(obs_size), jnp.zeros(action_size), jnp.zeros(()), jnp.zeros(()), jnp.zeros(obs_size)
        )
        if features is not None:
            cached = one(jax.eval_shape(features, jnp.zeros((1, obs_size))))
            example = example._replace(obs_features=cached, next_obs_features=cached)
        if learner.memory is not None:
            _, _, extras = jax.eval_shape(learner.memory.act, learner_state, env_state.obs, memory,
                                          jax.random.split(k_warm, n_local), None)
            example = example._replace(extras=one(extras))
        buffer = replay.init(example, rows * n_local, n_local)

        def random_step(carry, k):
            env_state, buffer, memory = carry
            extras = ()
            if learner.memory is not None:
                # A learner with a memory keeps it (and says what it pursued) under random actions too.
                k, k_memory = jax.random.split(k)
                _, memory, extras = learner.memory.act(learner_state, env_state.obs, memory,
                                                       keys_for(k_memory, n, dp), None)
            action = uniform_for(k, (n, action_size), dp)
            next_state = step_all(env_state, action)
            buffer = replay.insert(buffer, transition(env_state, action, next_state, extras=extras))
            return (next_state, buffer, reset_memory(learner, memory, next_state.done)), None

        (env_state, buffer, memory), _ = jax.lax.scan(
            random_step, (env_state, buffer, memory), jax.random.split(k_warm, warmup_vec_steps)
        )
        steps = jnp.asarray(warmup_vec_steps * n, jnp.int32)
        return TrainState(learner_state, buffer, env_state, key, steps, jnp.zeros((), jnp.int32), memory)

    periodic = learner.periodic

    def periodic_step(learner_state, buffer, key, due, count):
        """``periodic.update`` (its ``count``-th of the epoch) on its own batch where ``due``;
        elsewhere the state as it is and zero metrics (a lax.cond on the loop's count)."""
        def run(state):
            k_sample, k_loss = jax.random.split(key)
            batch = periodic.sample(buffer, k_sample, batch_size)
            return periodic.update(state, batch, keys_for(k_loss, batch_size, dp), count)

        def skip(state):
            shapes = jax.eval_shape(run, state)[1]
            return state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

        return jax.lax.cond(due, run, skip, learner_state)

    def epoch(ts: TrainState):
        def vec_step(ts: TrainState, t):
            # (the named scopes label the kernels in a profile: experiments/profile_update.py)
            key, k_act, k_update = jax.random.split(ts.key, 3)
            with jax.named_scope("act"):
                # with the cache on, the skills run once on obs, for acting and for the replay
                obs_features = features(ts.env_state.obs) if features is not None else None
                action, memory, extras = act_collecting(learner, ts.learner, ts.env_state.obs, ts.memory,
                                                        keys_for(k_act, n, dp), obs_features)
            with jax.named_scope("env_step"):
                next_state = step_all(ts.env_state, action)
                memory = reset_memory(learner, memory, next_state.done)
            with jax.named_scope("replay_insert"):
                buffer = replay.insert(ts.buffer, transition(ts.env_state, action, next_state, obs_features, extras))

            def one_update(learner_state, x):
                k, index = x
                if periodic is not None:
                    k, k_periodic = jax.random.split(k)
                with jax.named_scope("replay_sample"):
                    k_sample, k_loss = jax.random.split(k)
                    if learner.sample is not None:
                        batch = learner.sample(buffer, k_sample, batch_size)
                    else:
                        batch = replay.sample(buffer, k_sample, batch_size, dp.axis_name, dp.devices)
                    loss_keys = keys_for(k_loss, batch_size, dp)
                learner_state, metrics = learner.update(learner_state, batch, loss_keys, count=index)
                ran, periodic_metrics = jnp.zeros((), jnp.float32), {}
                if periodic is not None:
                    due = index % periodic.period == 0
                    ran = due.astype(jnp.float32)
                    learner_state, periodic_metrics = periodic_step(learner_state, buffer, k_periodic, due,
                                                                    index // periodic.period)
                leaves = jax.tree.leaves((metrics, periodic_metrics))
                finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(v)) for v in leaves]))
                return learner_state, (metrics, periodic_metrics, ran, finite)

            # the update's index within the epoch, which PeriodicUpdate counts by
            first = t * config.updates_per_step
            learner_state, (metrics, periodic_metrics, ran, finite) = jax.lax.scan(
                one_update, ts.learner,
                (jax.random.split(k_update, config.updates_per_step), first + jnp.arange(config.updates_per_step))
            )
            done = next_state.done
            step_stats = {
                "metrics": _mean_tree(metrics),
                "periodic_sum": jax.tree.map(lambda m: jnp.sum(m, axis=0), periodic_metrics),
                "periodic_count": jnp.sum(ran),
                "all_finite": jnp.all(finite),
                "reward": dp.mean(jnp.mean(next_state.reward)),
                "episodes": dp.sum(jnp.sum(done)),
                "return_sum": dp.sum(jnp.sum(done * next_state.info["episode_return"])),
            }
            if "unstable" in next_state.metrics:  # episodes the scene ended on a diverged physics state
                step_stats["unstable"] = dp.sum(jnp.sum(next_state.metrics["unstable"]))
            new_ts = TrainState(learner_state, buffer, next_state, key, ts.env_steps + n, ts.epoch, memory)
            return new_ts, step_stats

        ts, stats = jax.lax.scan(vec_step, ts, jnp.arange(vec_steps))
        bad = jnp.nonzero(~stats["all_finite"], size=1, fill_value=-1)[0][0]
        episodes = jnp.sum(stats["episodes"])
        out = dict(_mean_tree(stats["metrics"]))
        if periodic is not None:  # the mean over the periodic updates that ran
            count = jnp.sum(stats["periodic_count"])
            out.update(jax.tree.map(lambda m: jnp.sum(m, axis=0) / jnp.maximum(count, 1.0), stats["periodic_sum"]))
            out["periodic_updates"] = count
        if "unstable" in stats:
            out["unstable_episodes"] = jnp.sum(stats["unstable"])
        out.update(
            reward=jnp.mean(stats["reward"]),
            episodes=episodes,
            train_return=jnp.sum(stats["return_sum"]) / jnp.maximum(episodes, 1.0),
            # env step (summed over envs) at the first non-finite loss of this epoch, -1 if none
            first_nonfinite_step=jnp.where(bad >= 0, ts.env_steps - (vec_steps - bad) * n, -1),
        )
        return ts._replace(epoch=ts.epoch + 1), out

    rollout_from, evaluate = make_evaluation(eval_env, learner, episode_length, config.eval_episodes, dp)

    def rollout(learner_state, key, episodes: int):
        """Deterministic episodes in parallel; a finished episode's state is frozen."""
        return rollout_from(learner_state, jax.random.split(key, episodes))

    def train(key):
        ts = init(key)

        def one_epoch(ts, _):
            ts, metrics = epoch(ts)
            metrics.update(evaluate(ts.learner, jax.random.fold_in(ts.key, ts.epoch)))
            return ts, metrics

        return jax.lax.scan(one_epoch, ts, None, length=config.epochs)

    return Trainer(init, epoch, evaluate, rollout, train, vec_steps, episode_length, eval_env)


class Trials(NamedTuple):
    """A trainer's pieces vmapped over trials: ``init(keys, params)``, ``epoch(states, params)``,
    ``evaluate(learner_states, keys, params)``. Trial i runs the scene with task parameters
    ``params[i]`` (an empty dict: the scene as it is), so the skills of one family, which
    differ only in those, train side by side in one program. With several devices each
    piece runs on all of them, every trial's envs split over the devices."""

    init: Callable
    epoch: Callable
    evaluate: Callable


def train_state_specs() -> TrainState:
    """How a (trials-leading) TrainState lies on the mesh: envs and replay columns split."""
    return TrainState(learner=REPLICATED,
                      buffer=replay.ReplayBuffer(split(2), REPLICATED, REPLICATED),  # (trials, rows, envs, ...)
                      env_state=split(1), key=REPLICATED, env_steps=REPLICATED, epoch=REPLICATED, memory=split(1))


def over_trials(env, learner: Learner, config: TrainConfig, batch_size: int,
                dp: DataParallel = DataParallel(), eval_env=None) -> Trials:
    def for_task(params) -> Trainer:
        task = lambda e: e.with_task_params(params) if params and e is not None else e  # noqa: E731
        return make_train(task(env), learner, config, batch_size, dp, task(eval_env))

    state, same = train_state_specs(), REPLICATED
    return Trials(
        init=dp.shard(jax.vmap(lambda key, p: for_task(p).init(key)), (same, same), state),
        epoch=dp.shard(jax.vmap(lambda ts, p: for_task(p).epoch(ts)), (state, same), (state, same)),
        evaluate=dp.shard(jax.vmap(lambda ls, key, p: for_task(p).evaluate(ls, key)), (same, same, same), same),
    )
