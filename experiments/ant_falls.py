"""How the shipped ant skills fall: when, and whether by rolling over or sinking.

Runs each skill's deterministic policy on its own task for fresh episodes, with the
evaluation's end rule (a fall, not a hop: ``composer.skill_training.EVALUATION_PARAMS``),
and records each fall's time, whether the torso was upside down, and the highest the torso
rose before it. Merges the figures into ``results/skills_ant_attempts.json`` under
``falls`` (keyed by ``--label``) and prints a table.

    python -m experiments.ant_falls --family ant --label L2
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from composer import skill_training
from composer import skills as skill_files
from envs_mjx import registry

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def falls(family: str, name: str, episodes: int, seed: int) -> dict:
    task = registry.make_skill_task(family, name)
    env = task.with_task_params(skill_training.evaluation_params(family, task))
    with warnings.catch_warnings():  # flagged skills warn on load; their flag is the point here
        warnings.simplefilter("ignore", skill_files.SkillQualityWarning)
        skill = skill_files.load(family, name)

    def episode(key):
        def body(carry, _):
            state, ended = carry
            mean, _ = skill.distribution(state.obs[None, : env.split.skill])
            action = jnp.tanh(mean[0])
            nxt = env.step(state, action)
            # How hard it acts: the 150-torque ant is thrown over by full-range actions far more
            # often than by small ones (results/skills_ant_attempts.md, random-action table).
            record = (nxt.pipeline_state.qpos[2] - env.ground, nxt.metrics["up_z"], nxt.done * (1 - ended),
                      jnp.mean(jnp.abs(action)), jnp.mean(jnp.abs(action) > 0.9), 1 - ended)
            nxt = jax.tree.map(lambda a, b: jnp.where(ended > 0, a, b), state, nxt)
            return (nxt, jnp.maximum(ended, nxt.done)), record
        return jax.lax.scan(body, (env.reset(key), jnp.zeros(())), None, length=env.episode_length)[1]

    keys = jax.random.split(jax.random.key(seed), episodes)
    height, upright, fell, magnitude, saturated, acting = map(np.asarray, jax.jit(jax.vmap(episode))(keys))
    detail = []
    for i in range(episodes):
        steps = np.flatnonzero(fell[i])
        if steps.size:
            t = int(steps[0])
            detail.append({"seconds": round(t * env.dt, 2), "upside_down": bool(upright[i, t] <= 0),
                           "highest_torso_m": round(float(height[i, : t + 1].max()), 3)})
    seconds = [d["seconds"] for d in detail]
    return {"episodes": episodes, "falls": len(detail), "upside_down": sum(d["upside_down"] for d in detail),
            "fall_seconds_p10_p50_p90": np.percentile(seconds, [10, 50, 90]).round(2).tolist() if seconds else None,
            "median_torso_height_m": round(float(np.median(height)), 3),
            # the skills' own check (eval_episode_fraction), on these episodes: steps acted / all
            "fraction_of_episode_up": round(float(acting.mean()), 3),
            "mean_abs_action": round(float((magnitude * acting).sum() / acting.sum()), 3),
            "fraction_of_actions_beyond_0.9": round(float((saturated * acting).sum() / acting.sum()), 3),
            "detail": detail}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--family", default="ant", choices=["ant", "ant_low_torque"])
    parser.add_argument("--label", required=True, help="the attempt the shipped skills come from, e.g. L2")
    parser.add_argument("--skills", nargs="*", help="default: all of the family's")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--out", default=str(RESULTS / "skills_ant_attempts.json"))
    args = parser.parse_args(argv)
    names = args.skills or registry.skill_names(args.family)
    figures = {n: falls(args.family, n, args.episodes, args.seed) for n in names}
    path = pathlib.Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data.setdefault("falls", {})[args.label] = {"family": args.family, "device": jax.devices()[0].device_kind,
                                                "jax": jax.__version__, "seed": args.seed, "skills": figures}
    skill_files.write_atomic(path, (json.dumps(data, indent=1) + "\n").encode())
    print("| skill | falls | fraction up | upside down | fall time p10 / p50 / p90 (s) | mean abs action "
          "| actions beyond 0.9 |\n|---|---|---|---|---|---|---|")
    for name, f in figures.items():
        print(f"| {name} | {f['falls']} of {f['episodes']} | {f['fraction_of_episode_up']:.3f} | {f['upside_down']} | "
              f"{' / '.join(f'{x:.1f}' for x in f['fall_seconds_p10_p50_p90'] or [])} | {f['mean_abs_action']:.2f} | "
              f"{f['fraction_of_actions_beyond_0.9']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
