"""Can the shipped skills solve a composition task at all? Hand-set weights, no learning.

On Ant Random Goal, Ant Cross Maze and Ant Maze each step weights the four ant skills by how
well their direction points from the torso to the target (w = softmax(k cos(angle)), k = 8;
in the mazes the target is the next corridor waypoint; Ant Maze is run at its test goal
(0, 16), round the maze's wall by (16, 0) and (16, 16), as HIRO evaluates it), on Pusher the two push skills
by how far the puck still is from the goal along each one's axis, and on HalfCheetah Hurdle
run and jump by whether a hurdle is near. The action is the paper variant's deterministic
composite, tanh(sum_i w_i mu_i). What this reaches is what the composite policy could reach
by learning the weights alone: if it fails, the skills, not the learner, are what limits.

The exploration probes weigh the skills as an untrained composite explores, with no regard
for the target: ``gumbel`` draws gumbel-softmax weights of equal scores afresh every step
(temperature 0.5, the paper variant's noise while collecting, whose scores start near equal),
``gumbel_every=K`` the same noise drawn every K steps and held between, ``held`` one skill
per episode, ``uniform`` equal weights. How far they carry the agent says
how much a learner that starts there sees of the scene.

    python -m experiments.oracle_weights --scene ant_random_goal [--episodes 8]
    python -m experiments.oracle_weights --write results   # every row of STANDARD, to oracle_weights.{json,md}
"""

from __future__ import annotations

import argparse
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from composer import skills as skill_files
from composer.policies import smoothed_weights
from envs_mjx import ant, registry

SHARPNESS = 8.0
PUCK = slice(8, 10)  # the puck's xy in Pusher's observation (qpos[3:5]; see envs_mjx/pusher.py _obs)


# Ant Maze's corridors (HIRO's 8 m cells, the ant starting at the origin): along the bottom
# one to the right-hand column (x past 14), up it to the top one (y past 12), then to the goal.
MAZE_TURNS = ((16.0, 0.0), (16.0, 16.0))


def _maze_target(xy, goal):
    up_the_column = jnp.where(xy[..., :1] > 14.0, jnp.array(MAZE_TURNS[1]), jnp.array(MAZE_TURNS[0]))
    return jnp.where(xy[..., 1:2] > 12.0, goal, up_the_column)


def _ant_weights(names, scene_name: str, sharpness: float = SHARPNESS):
    directions = jnp.array([ant.DIRECTIONS[n] for n in names])

    def weights(scene, obs):
        xy, goal = scene.path_xy(obs), obs[..., scene.split.skill + 2: scene.split.skill + 4]
        target = goal
        if scene_name.startswith("ant_cross_maze"):  # from the west arm, through the hub at (6, 0), unless the goal is straight ahead
            target = jnp.where((goal[..., :1] > 9.0) | (xy[..., :1] > 5.5), goal, jnp.array([6.0, 0.0]))
        elif scene_name.startswith("ant_maze"):
            target = _maze_target(xy, goal)
        to = target - xy
        cos = (to @ directions.T) / jnp.maximum(jnp.linalg.norm(to, axis=-1, keepdims=True), 1e-6)
        return jax.nn.softmax(sharpness * cos, axis=-1)

    return weights


def _pusher_weights(names):
    def weights(scene, obs):
        puck = obs[..., PUCK]
        need = jnp.maximum(puck + 1.0, 0.0)  # how far above / right of the goal (-1, -1)
        by_name = {"down": need[..., 1], "left": need[..., 0]}
        score = jnp.stack([by_name[n] for n in names], axis=-1)
        return jax.nn.softmax(SHARPNESS * score, axis=-1)

    return weights


def _constant_weights(first: float):
    def weights(scene, obs):
        return jnp.broadcast_to(jnp.array([first, 1.0 - first]), obs.shape[:-1] + (2,))

    return weights


def _switching_weights(names, first: str, switch_at: float):
    """Pusher: skill ``first`` alone until the puck has moved past ``switch_at`` along its
    axis, then the other one."""
    one_hot = jnp.array([n == first for n in names], jnp.float32)

    def weights(scene, obs):
        puck = obs[..., PUCK]
        done_first = (puck[..., {"down": 1, "left": 0}[first]] < switch_at)[..., None]
        return jnp.where(done_first, 1.0 - one_hot, one_hot)

    return weights


EXPLORATION = ("gumbel", "held", "uniform")
GUMBEL_TEMPERATURE = 0.5


def _exploration_weights(mode: str, count: int):
    def weights(scene, obs, key, episode_key, t):
        shape = obs.shape[:-1] + (count,)
        if mode == "gumbel":
            return jax.nn.softmax(jax.random.gumbel(key, shape) / GUMBEL_TEMPERATURE, axis=-1)
        if mode.startswith("gumbel_every="):  # the noise of the step that began the K-step block
            block = t // int(mode.split("=")[1])
            noise = jax.vmap(lambda k: jax.random.gumbel(jax.random.fold_in(k, block), (count,)))(episode_key)
            return jax.nn.softmax(noise / GUMBEL_TEMPERATURE, axis=-1)
        if mode == "held":  # the same skill for the whole episode: drawn from the episode's key
            pick = jax.vmap(lambda k: jax.random.randint(k, (), 0, count))(episode_key)
            return jax.nn.one_hot(pick, count)
        return jnp.full(shape, 1.0 / count)

    return weights


def run(scene_name: str, episodes: int, weights: str = "pointing", sharpness: float = SHARPNESS,
        smoothing: float = 1.0) -> dict:
    """``smoothing`` < 1 follows the weights by an exponential average, w_t = (1 - s) w_(t-1) +
    s w, from the first step's: how much steadier weights would keep the ant up."""
    if not 0.0 < smoothing <= 1.0:
        raise SystemExit(f"error: --smoothing must be in (0, 1] (1: none), got {smoothing:g}")
    # (HIRO's scenes at their test goal, where they are evaluated; the others as trained)
    scene = registry.make_evaluation(scene_name)
    family = registry.skill_family(scene_name)
    names = registry.skill_names(family)
    skill_set = skill_files.load_set(family, names)
    exploring = weights in EXPLORATION or weights.startswith("gumbel_every=")
    if exploring:
        weigh = _exploration_weights(weights, len(names))
    elif family == "ant":
        weigh = _ant_weights(names, scene_name, sharpness)
    elif family == "pusher" and weights.startswith("constant="):
        weigh = _constant_weights(float(weights.split("=")[1]))
    elif family == "pusher" and weights.split("=")[0] in ("down_then_left", "left_then_down"):
        weigh = _switching_weights(names, weights.split("_")[0], float(weights.split("=")[1]))
    elif family == "pusher":
        weigh = _pusher_weights(names)
    else:
        raise SystemExit(f"error: no hand-set weights for {scene_name}; known: ant_random_goal, ant_cross_maze, ant_maze, pusher")

    if not exploring:
        hand_set = weigh
        weigh = lambda scene, obs, key, episode_key, t: hand_set(scene, obs)  # noqa: E731

    def act(obs, key, episode_keys, t, previous):
        means, _ = skill_set.distributions(obs[..., : scene.split.skill])
        w = weigh(scene, obs, key, episode_keys, t)
        w = smoothed_weights(previous, w, smoothing)  # previous: zeros at t = 0, so the step's own
        return jnp.tanh(jnp.sum(w[..., None] * means, axis=-2)), w

    @jax.jit
    def rollout(keys):
        state = jax.vmap(scene.reset)(keys)
        start = _position(state)

        def step(carry, key_and_t):
            (state, previous), (key, t) = carry, key_and_t
            action, w = act(state.obs, key, keys, t, previous)
            nxt = jax.vmap(scene.step)(state, action)
            return (nxt, w), (nxt.metrics["distance"], w)

        step_keys = jax.random.split(jax.random.fold_in(keys[0], 1), scene.episode_length)
        no_weights = jnp.zeros((keys.shape[0], len(names)))
        (final, _), (dist, w) = jax.lax.scan(step, (state, no_weights), (step_keys, jnp.arange(scene.episode_length)))
        return final, dist, w, jnp.linalg.norm(_position(final) - start, axis=-1)

    def _position(state):  # the agent's (or Pusher's puck's) xy
        return state.pipeline_state.qpos[:, 3:5] if family == "pusher" else state.pipeline_state.qpos[:, :2]

    final, dist, w, moved = jax.device_get(rollout(jax.random.split(jax.random.key(0), episodes)))
    normalized = np.asarray(final.metrics["distance"]) / np.asarray(final.info["initial_distance"])
    best = np.min(np.asarray(dist), axis=0) / np.asarray(final.info["initial_distance"])
    out = {"scene": scene_name, "weights": weights, "sharpness": sharpness, "smoothing": smoothing, "skills": names, "episodes": episodes, "steps": int(scene.episode_length),
           "final_normalized_distance": {"mean": float(normalized.mean()), "std": float(normalized.std()),
                                         "per_episode": normalized.round(3).tolist()},
           "closest_normalized_distance": {"mean": float(best.mean()), "per_episode": best.round(3).tolist()},
           "moved_from_start": {"mean": float(np.mean(moved)), "per_episode": np.asarray(moved).round(2).tolist()},
           "mean_weights": np.asarray(w).mean(axis=(0, 1)).round(3).tolist(), "device": jax.devices()[0].device_kind}
    if "success" in final.metrics:
        out["final_success"] = float(np.mean(final.metrics["success"]))
    if family == "ant":
        out["torso_height_final"] = np.asarray(final.pipeline_state.qpos[:, 2]).round(2).tolist()
        # (a goal task goes on after a fall: an episode that ends fallen could not have finished)
        out["fallen_at_end"] = float(np.mean(final.metrics["fallen"]))
    return out


# What results/oracle_weights.* holds: (scene, weights) rows, run for --episodes each but where
# EPISODES names a count (Cross Maze: its 6 fixed goals; Ant Maze: its one test goal, so more
# episodes for a share of successes).
# A third entry is the pointing weights' sharpness k where it is not SHARPNESS, a fourth their
# smoothing: on Ant Maze, how the falls depend on how abruptly the weights switch between skills.
STANDARD = [("ant_random_goal", "pointing"), ("ant_cross_maze", "pointing"), ("ant_maze", "pointing"),
            ("ant_maze", "pointing", 2.0), ("ant_maze", "pointing", 32.0), ("ant_maze", "pointing", SHARPNESS, 0.1),
            ("ant_maze", "pointing", SHARPNESS, 0.02), ("ant_maze", "pointing", SHARPNESS, 0.01),
            ("pusher", "pointing"),
            ("pusher", "constant=0"), ("pusher", "constant=1"), ("pusher", "left_then_down=-0.7"),
            ("pusher", "down_then_left=-0.7"), ("ant_random_goal", "gumbel"), ("ant_random_goal", "gumbel_every=10"),
            ("ant_random_goal", "gumbel_every=50"), ("ant_random_goal", "held"), ("ant_random_goal", "uniform")]


EPISODES = {"ant_cross_maze": 6, "ant_maze": 32}


def write(folder: str, episodes: int) -> None:
    import pathlib

    from experiments.comparison import commit as current_commit

    rows = []
    for scene, weights, *shaping in STANDARD:
        rows.append(run(scene, EPISODES.get(scene, episodes), weights, *shaping))
        print(json.dumps({k: rows[-1][k] for k in ("scene", "weights", "final_normalized_distance")}), flush=True)
    commit = current_commit()
    out = pathlib.Path(folder)
    (out / "oracle_weights.json").write_text(json.dumps({"commit": commit or "?", "rows": rows}, indent=1) + "\n")
    lines = ["# Can the shipped skills solve the composition tasks? Hand-set weights, no learning", "",
             f"`python -m experiments.oracle_weights --write results` ({rows[0]['device']}, commit {commit}; "
             "the weights are described in the script's docstring). Episodes run their full length (they do not stop "
             "at the goal), so *closest* is the best the weights reached and *final* where the agent was at the end; "
             "*moved* is how far the agent (Pusher: the puck) ended from its start.", "",
             "| scene | weights | episodes | closest normalized distance | final normalized distance (mean ± std) "
             "| success at the end | fallen at the end | moved (m) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r["final_normalized_distance"]
        fallen = f"{r['fallen_at_end']:.2f}" if "fallen_at_end" in r else "—"
        weights = (r["weights"] + (f" k={r['sharpness']:g}" if r["sharpness"] != SHARPNESS else "")
                   + (f", smoothed {r['smoothing']:g}" if r["smoothing"] != 1.0 else ""))
        lines.append(f"| {r['scene']} | {weights} | {r['episodes']} | {r['closest_normalized_distance']['mean']:.3f} "
                     f"| {f['mean']:.3f} ± {f['std']:.3f} | {r.get('final_success', float('nan')):.2f} "
                     f"| {fallen} | {r['moved_from_start']['mean']:.2f} |")
    (out / "oracle_weights.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="ant_random_goal")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--weights", default="pointing",
                        help="pointing (default), the exploration probes gumbel, held and uniform; for Pusher also constant=W (W on the first skill) or "
                             "down_then_left=X, left_then_down=X (the first skill until the puck passes X along its axis)")
    parser.add_argument("--sharpness", type=float, default=SHARPNESS,
                        help=f"k of the ant's pointing weights softmax(k cos(angle)) (default {SHARPNESS:g})")
    parser.add_argument("--smoothing", type=float, default=1.0,
                        help="follow the weights by an exponential average with this step, in (0, 1] (default 1: none)")
    parser.add_argument("--write", metavar="FOLDER", default=None,
                        help="run every standard row and write FOLDER/oracle_weights.{json,md}")
    args = parser.parse_args(argv)
    if args.write:
        write(args.write, args.episodes)
        return 0
    print(json.dumps(run(args.scene, args.episodes, args.weights, args.sharpness, args.smoothing), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
