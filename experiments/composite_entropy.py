"""Can the paper-variant composite reach SAC's entropy target at all? Its log-density, measured.

The paper variant acts with a = tanh(u), u ~ N(sum_i w_i mu_i, sqrt(sum_i w_i^2 sigma_i^2)),
with the frozen skills' (mu_i, sigma_i): given the weights, its spread is the skills' spread
shrunk by the blend (an even blend of N skills keeps 1/sqrt(N) of it), and its squash
depends on where the blended mean lies, so its entropy moves only within the range the skills
allow. SAC's learned temperature rises while the policy's entropy is under its target (minus
the action size by default), by up to the learning rate in log alpha per update under Adam:
if no weighting reaches the target, alpha only grows, and the entropy bonus comes to outweigh
the reward.

This measures, per scene, the mean log pi of the deterministic-weight composite over states
the scene starts in and its skills lead to (each env runs the skills in turn for
``segment`` steps), for one-hot weights on each skill, an even blend of two, an even blend of
all, and 64 random weightings (Dirichlet(1)), and compares the highest entropy among them, an
estimate of the most the composite reaches (not a bound), with the default target.

    python -m experiments.composite_entropy --write results   # every Table 1 scene and the point mass
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from composer import distributions as D
from composer import skills as skill_files
from envs_mjx import registry
from experiments import comparison

RANDOM_WEIGHTINGS = 64
SCENES = ("ant_random_goal", "ant_cross_maze", "pusher", "halfcheetah_hurdle", "pointmass")


def weightings(names: list[str]) -> dict[str, np.ndarray]:
    """Weight vectors over the skills ``names``, by label: each one-hot, the first two even
    (with more than two skills), all even."""
    count = len(names)
    eye = np.eye(count, dtype=np.float32)
    named = {f"one-hot {n}": eye[i] for i, n in enumerate(names)}
    if count > 2:
        named[f"even blend of {names[0]} and {names[1]}"] = (eye[0] + eye[1]) / 2
    named[f"even blend of all {count}"] = np.full(count, 1.0 / count, np.float32)
    return named


def blend_log_prob(key, weights, means, log_stds, samples: int) -> jax.Array:
    """Mean over ``samples`` draws of log pi(a | w) for the paper variant's blend, per state.
    ``means``, ``log_stds``: (..., N, A); ``weights``: (N,)."""
    w = jnp.broadcast_to(weights, means.shape[:-1])
    mean, log_std = D.weighted_gaussian_sum(w, means, log_stds)
    keys = jax.random.split(key, samples)
    return jnp.mean(jax.vmap(lambda k: D.tanh_gaussian_sample(k, mean, log_std)[1])(keys), axis=0)


def collect_skill_states(scene, skill_set, key, envs: int, steps: int, segment: int) -> jax.Array:
    """Skill observations along ``steps`` steps of ``envs`` envs, each running skill
    (t // segment + env) mod N, sampled, as the composite's skills would be run."""
    count = len(skill_set)

    @jax.jit
    def rollout(key):
        reset_key, step_key = jax.random.split(key)
        state = jax.vmap(scene.reset)(jax.random.split(reset_key, envs))

        def step(state, inputs):
            k, t = inputs
            skill_obs = state.obs[:, : scene.split.skill]
            means, log_stds = skill_set.distributions(skill_obs)
            which = (t // segment + jnp.arange(envs)) % count
            pick = lambda x: jnp.take_along_axis(x, which[:, None, None], axis=1)[:, 0]  # noqa: E731
            action, _ = D.tanh_gaussian_sample(k, pick(means), pick(log_stds))
            return jax.vmap(scene.step)(state, action), skill_obs

        _, observed = jax.lax.scan(step, state, (jax.random.split(step_key, steps), jnp.arange(steps)))
        return observed.reshape(-1, observed.shape[-1])

    return rollout(key)


def measure(scene_name: str, envs: int = 32, steps: int = 200, segment: int = 50, samples: int = 8) -> dict:
    scene = registry.make(scene_name)
    family = registry.skill_family(scene_name)
    names = registry.skill_names(family)
    skill_set = skill_files.load_set(family, names)
    key = jax.random.key(0)
    states = collect_skill_states(scene, skill_set, key, envs, steps, segment)
    means, log_stds = jax.jit(skill_set.distributions)(states)
    rows = {}
    for label, w in weightings(names).items():
        lp = blend_log_prob(jax.random.fold_in(key, len(rows) + 1), jnp.asarray(w), means, log_stds, samples)
        rows[label] = float(jnp.mean(lp))
    random_w = jax.random.dirichlet(jax.random.fold_in(key, 999), jnp.ones(len(names)), (RANDOM_WEIGHTINGS,))
    random_lp = [float(jnp.mean(blend_log_prob(jax.random.fold_in(key, 1000 + i), w, means, log_stds, samples)))
                 for i, w in enumerate(random_w)]
    rows[f"lowest of {RANDOM_WEIGHTINGS} random weightings"] = min(random_lp)
    action_size = int(skill_set.action_size)
    default_target = -float(action_size)
    lowest = min(rows.values())
    return {
        "scene": scene_name, "skills": names, "action_size": action_size, "states": int(states.shape[0]),
        "mean_skill_log_std": np.asarray(jnp.mean(log_stds, axis=(0, 2))).round(3).tolist(),
        "log_pi": {k: round(v, 3) for k, v in rows.items()},
        "default_target_entropy": default_target,
        "highest_entropy": round(-lowest, 3),
        "default_target_attainable": bool(-lowest >= default_target),
        "device": jax.devices()[0].device_kind,
    }


def write(folder: str, scenes=SCENES) -> None:
    out = [measure(s) for s in scenes]
    commit = comparison.commit()
    path = pathlib.Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    (path / "composite_entropy.json").write_text(json.dumps({"commit": commit, "rows": out}, indent=1) + "\n")
    lines = ["# The paper-variant composite's entropy against SAC's default target", "",
             f"`python -m experiments.composite_entropy --write {folder}` ({out[0]['device']}, commit {commit}). "
             "Mean log pi(a | w) of the composite with fixed weights w over the shipped skills, over the "
             f"{out[0]['states']} states per scene that 32 envs visit from the scene's start, each running the skills "
             "in turn for 50 steps (8 samples per state). Entropy is minus log pi: the default target is reached "
             f"by some weighting when one's log pi is at or under the action size; the highest entropy is the best of these "
             f"weightings and {RANDOM_WEIGHTINGS} random ones (Dirichlet(1)), an estimate, not a bound.", "",
             "| scene | action size (default target entropy) | log pi: one-hot, per skill | even blend of two | even blend of all | "
             f"lowest of {RANDOM_WEIGHTINGS} random | highest entropy | target reached |",
             "|---|---|---|---|---|---|---|---|"]
    for r in out:
        onehot = ", ".join(f"{k.removeprefix('one-hot ')} {v:.2f}" for k, v in r["log_pi"].items() if k.startswith("one-hot"))
        two = next((f"{v:.2f}" for k, v in r["log_pi"].items() if k.startswith("even blend of ") and " and " in k), "—")
        every = next(f"{v:.2f}" for k, v in r["log_pi"].items() if k.startswith("even blend of all"))
        rand = next(f"{v:.2f}" for k, v in r["log_pi"].items() if k.startswith("lowest of"))
        lines.append(f"| {r['scene']} | {r['action_size']} ({r['default_target_entropy']:.0f}) | {onehot} | {two} | "
                     f"{every} | {rand} | {r['highest_entropy']:.2f} | {'yes' if r['default_target_attainable'] else 'no'} |")
    (path / "composite_entropy.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default=None, help=f"one scene ({', '.join(SCENES)}); default: print all")
    parser.add_argument("--write", metavar="FOLDER", default=None, help="write composite_entropy.{json,md} there")
    args = parser.parse_args(argv)
    if args.scene is not None and args.scene not in SCENES:
        print(f"error: unknown scene {args.scene!r}; accepted: {', '.join(SCENES)}", file=sys.stderr)
        return 2
    scenes = (args.scene,) if args.scene else SCENES
    if args.write:
        write(args.write, scenes)
    else:
        for s in scenes:
            print(json.dumps(measure(s)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
