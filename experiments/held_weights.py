"""Does the composite's per-step skill switching slow its ant? A trained run, its weights held.

A trained paper-variant composite picks near one-hot weights that switch skill almost every
step (results/cpu/ant_random_goal_attention.png, ant_cross_maze_attention.png), and its ant
covers 0.1-0.4 m/s where a held skill walks 1.1-1.3. This evaluates a run's trained policy
deterministically with its weights decided every ``k`` steps and held in between (the skills
still act on the current state: a = tanh(sum_i w_i mu_i(s_t))); k = 1 is the policy as
trained. If holding helps, the switching costs the gait; if it hurts, the switching is the
policy's way of walking toward the goal.

    python -m experiments.held_weights runs/<run> --hold 1,5,25 [--episodes 12] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from composer import config as C
from composer import runner
from experiments import comparison


def evaluate_held(restored: runner.RestoredRun, hold: int, episodes: int, key) -> dict:
    """Per trial: mean final normalized distance, success, distance moved, and how often the
    argmax skill changes between consecutive decisions, over ``episodes`` episodes."""
    config, env, skill_set = restored.config, restored.trainer.eval_env, restored.skill_set
    policy = runner.make_policy(config, env, skill_set)
    split = env.split.skill

    def episode(policy_params, key):
        state = env.reset(key)
        start = env.path_xy(state.obs)

        def step(carry, t):
            state, weights, alive = carry
            _, info = policy.mode(policy_params, state.obs[None])
            weights = jnp.where(t % hold == 0, info["weights"][0], weights)
            means, _ = skill_set.distributions(state.obs[None, :split])
            action = jnp.tanh(jnp.sum(weights[:, None] * means[0], axis=0))
            nxt = env.step(state, action)
            # an ended episode stays where it ended (the scene's own end, e.g. at the goal)
            nxt = jax.tree.map(lambda new, old: jnp.where(alive > 0, new, old), nxt, state)
            return (nxt, weights, alive * (1.0 - nxt.done)), jnp.argmax(weights)

        count = len(skill_set)
        init = (state, jnp.full((count,), 1.0 / count), jnp.ones(()))
        (final, _, _), choices = jax.lax.scan(step, init, jnp.arange(env.episode_length))
        changes = jnp.mean(choices[hold::hold] != choices[:-hold:hold]) if env.episode_length > hold else 0.0
        return {"normalized_distance": final.metrics["distance"] / final.info["initial_distance"],
                "success": final.metrics["success"],
                "moved": jnp.linalg.norm(env.path_xy(final.obs) - start),
                "skill_changes_per_decision": changes}

    @jax.jit
    def trial(policy_params, key):
        return jax.vmap(episode, (None, 0))(policy_params, jax.random.split(key, episodes))

    out = []
    for i in range(len(restored.labels)):
        params = jax.tree.map(lambda x: x[i], restored.train_state.learner.policy_params)
        figures = jax.device_get(trial(params, jax.random.fold_in(key, i)))
        out.append({k: float(np.mean(v)) for k, v in figures.items()})
    return {k: {"mean": float(np.mean([o[k] for o in out])), "std": float(np.std([o[k] for o in out])),
                "per_trial": [round(o[k], 4) for o in out]} for k in out[0]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="a run folder of a composite with weights (attention or no_brnn, paper variant)")
    parser.add_argument("--hold", default="1,5,25", help="comma-separated steps between weight decisions")
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--out", default=None, help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    try:
        holds = [int(h) for h in args.hold.split(",")]
    except ValueError:
        holds = []
    if not holds or min(holds) < 1:
        print(f"error: --hold takes positive integers separated by commas, got {args.hold!r}", file=sys.stderr)
        return 2
    if not (pathlib.Path(args.run) / "config.json").exists():
        print(f"error: {args.run} is not a run folder (no config.json)", file=sys.stderr)
        return 2
    c = runner.read_run_config(args.run)
    if (c.policy != "composite" or c.composite.variant != "paper"
            or c.composite.architecture not in C.WEIGHTED_ARCHITECTURES):
        print(f"error: {args.run} is not a paper-variant composite with weights (policy=composite, "
              f"composite.variant=paper, architecture {' or '.join(C.WEIGHTED_ARCHITECTURES)})", file=sys.stderr)
        return 2
    restored = runner.load_run(args.run, log=lambda *_: None)
    result = {"run": str(args.run), "env": restored.config.env, "epoch": restored.epoch, "episodes_per_trial": args.episodes,
              "device": runner.device_name(), "commit": comparison.commit(), "by_hold": {}}
    for hold in holds:
        result["by_hold"][str(hold)] = evaluate_held(restored, hold, args.episodes, jax.random.key(11))
        print(json.dumps({"hold": hold, **{k: round(v["mean"], 3) for k, v in result["by_hold"][str(hold)].items()}}))
    if args.out:
        pathlib.Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
