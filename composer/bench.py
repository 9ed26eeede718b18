"""Scene throughput: jitted random-action rollouts of every scene beside brax's own robots.

    python -m composer.bench                      # 1,024 / 4,096 / 16,384 envs, results/bench_envs.*
    python -m composer.bench --quick              # 16 envs, 10 steps: a CPU smoke run, results/bench_envs_quick.*
    python -m composer.bench --append --scenes halfcheetah_hurdle   # add a call to the calls already recorded

Each measurement is one program: ``lax.scan`` over ``--steps`` vectorised steps with
uniform random actions in [-1, 1], through the episode-limit and auto-reset wrappers
(ours for our scenes, brax's ``training.wrap`` for brax's ``ant`` and ``halfcheetah``,
backend mjx, each the baseline of our scenes with the same robot). The first
call compiles, the second warms up, and the median of ``--repeats`` further calls is
reported. The jitted function's cache size after all calls shows whether any call
recompiled (a weak-typed field in a state does that).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import time

import jax
import jax.numpy as jnp

from envs_mjx import registry
from envs_mjx.wrappers import EpisodeAutoReset

BRAX_ANT, BRAX_CHEETAH = "brax ant (mjx)", "brax halfcheetah (mjx)"
BRAX = {BRAX_ANT: "ant", BRAX_CHEETAH: "halfcheetah"}
OUR_SCENES = {
    # label: (family or task, skill or None, the brax scene it is compared with)
    "ant_up (skill, free space)": ("ant", "up", BRAX_ANT),
    "ant_random_goal": ("ant_random_goal", None, BRAX_ANT),
    "ant_cross_maze": ("ant_cross_maze", None, BRAX_ANT),
    "ant_maze": ("ant_maze", None, BRAX_ANT),
    "ant_push": ("ant_push", None, BRAX_ANT),
    "ant_fall": ("ant_fall", None, BRAX_ANT),
    # HIRO's low-torque ant holds each action for 5 physics steps, the paper's ant for 1.
    "ant_up_low_torque (skill, free space)": ("ant_low_torque", "up", BRAX_ANT),
    **{f"{n}_low_torque": (f"{n}_low_torque", None, BRAX_ANT)
       for n in ("ant_random_goal", "ant_cross_maze", "ant_maze", "ant_push", "ant_fall")},
    "halfcheetah_run (skill, free space)": ("halfcheetah", "run", BRAX_CHEETAH),
    "halfcheetah_hurdle": ("halfcheetah_hurdle", None, BRAX_CHEETAH),
    "pusher (2-D, 3 joints)": ("pusher", None, None),  # brax's pusher is Gym's 7-joint arm: no match
}


def _our_env(name: str, skill: str | None):
    scene = registry.make_skill_task(name, skill) if skill else registry.make(name)
    wrapped = EpisodeAutoReset(scene, scene.episode_length)
    return scene, jax.vmap(wrapped.reset), jax.vmap(wrapped.step), "raw"


def _brax_env(name: str):
    from brax import envs as brax_envs
    from brax.envs.wrappers import training as brax_training

    scene = brax_envs.get_environment(name, backend="mjx")
    wrapped = brax_training.wrap(scene, episode_length=1000)  # vmaps itself
    return scene, wrapped.reset, wrapped.step, "raw"


def measure(make_env, num_envs: int, steps: int, repeats: int) -> dict:
    scene, reset, step, _ = make_env()
    action_size = scene.action_size

    def rollout(state, key):
        def body(state, k):
            action = jax.random.uniform(k, (num_envs, action_size), minval=-1.0, maxval=1.0)
            state = step(state, action)
            return state, state.reward.mean()

        state, rewards = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state, rewards.mean()

    run = jax.jit(rollout, donate_argnums=0)
    state = jax.jit(reset)(jax.random.split(jax.random.PRNGKey(0), num_envs))
    key = jax.random.PRNGKey(1)
    times = []
    for i in range(repeats + 2):
        key, sub = jax.random.split(key)
        tic = time.perf_counter()
        state, reward = run(state, sub)
        jax.block_until_ready(reward)
        times.append(time.perf_counter() - tic)
    steady = statistics.median(times[2:])
    finite = bool(jnp.isfinite(reward)) and bool(jnp.all(jnp.isfinite(state.obs)))
    return {
        "num_envs": num_envs, "steps": steps, "first_call_s": times[0], "warmup_call_s": times[1],
        "steady_call_s": times[2:], "median_s": steady, "env_steps_per_s": num_envs * steps / steady,
        "compiles": int(run._cache_size()), "finite": finite,
        "control_dt_s": float(scene.dt), "physics_steps_per_env_step": int(getattr(scene, "n_frames", 0)),
    }


def _scene_facts(name: str, skill: str | None) -> dict:
    scene = registry.make_skill_task(name, skill) if skill else registry.make(name)
    m = scene.mj_model
    return {"observation_size": scene.observation_size, "action_size": scene.action_size, "geoms": int(m.ngeom),
            "contact_pairs": int(m.npair), "episode_length": scene.episode_length,
            "torque": getattr(scene, "torque", None)}


def calls_of(document: dict) -> list[dict]:
    """The calls a results file holds (files written before ``--append`` hold one, bare)."""
    return list(document["calls"]) if "calls" in document else [document]


def write_document(calls: list[dict], out: pathlib.Path) -> None:
    """``out``.json holds every call; ``out``.md a table per call (ratios only within a call)."""
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"calls": calls}, indent=1) + "\n")
    tmp.replace(out.with_suffix(".json"))
    sections = [_table(c, i + 1 if len(calls) > 1 else None) for i, c in enumerate(calls)]
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text("\n\n".join(sections) + "\n")
    tmp.replace(out.with_suffix(".md"))


def _table(result: dict, number: int | None) -> str:
    sizes = sorted(result["num_envs"])
    title = f"Call {number}: scene" if number else "Scene"
    lines = [f"# {title} throughput (env steps/s, steady state) on {result['device']}", "",
             f"jax {result['versions']['jax']}, mujoco {result['versions']['mujoco']}, "
             f"brax {result['versions']['brax']}; {result['steps']} steps per call, median of "
             f"{result['repeats']} calls after a warm-up call. Ratio: against the brax scene of the same robot "
             "at the same batch, in the same run. Where a scene's control step is not the brax scene's, a second "
             "ratio compares simulated time per second (env steps/s × control step).", "",
             "| scene | " + " | ".join(f"{n:,} envs" for n in sizes) + " | compile (first call) |",
             "|---|" + "---|" * (len(sizes) + 1)]
    rates = {label: {r["num_envs"]: r["env_steps_per_s"] for r in entry["runs"]}
             for label, entry in result["scenes"].items()}
    dts = {label: {r["num_envs"]: r.get("control_dt_s") for r in entry["runs"]}
           for label, entry in result["scenes"].items()}
    for label, entry in result["scenes"].items():
        # (files written before the cheetah joined compare every ant scene with brax's ant)
        baseline = entry["facts"].get("baseline", BRAX_ANT if label.startswith("ant") else None)
        brax = rates.get(baseline or "", {})
        by_n = {r["num_envs"]: r for r in entry["runs"]}
        cells = []
        for n in sizes:
            if n not in by_n:
                cells.append("—")
                continue
            rate = by_n[n]["env_steps_per_s"]
            ratio = f" ({rate / brax[n]:.2f}×)" if n in brax else ""
            dt, brax_dt = by_n[n].get("control_dt_s"), dts.get(baseline or "", {}).get(n)
            if ratio and dt and brax_dt and abs(dt - brax_dt) > 1e-9:
                ratio = f" ({rate / brax[n]:.2f}×; {rate * dt / (brax[n] * brax_dt):.2f}× sim time)"
            cells.append((f"{rate / 1e6:.3f}M" if rate >= 1e6 else f"{rate / 1e3:.1f}k") + ratio)
        first = max((r["first_call_s"] for r in entry["runs"]), default=float("nan"))
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {first:.1f} s |")
    if result.get("note"):
        lines += ["", result["note"]]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="1024,4096,16384", help="comma-separated batch sizes")
    parser.add_argument("--steps", type=int, default=100, help="vectorised steps per timed call")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls after the warm-up (median reported)")
    parser.add_argument("--scenes", nargs="*", help=f"labels to run (default: all): {list(OUR_SCENES)}")
    parser.add_argument("--no-brax", action="store_true", help="skip brax's ant")
    parser.add_argument("--quick", action="store_true", help="16 envs, 10 steps: a CPU smoke run")
    parser.add_argument("--out", default="results", help="folder for bench_envs.json and .md")
    parser.add_argument("--time-limit", type=float, default=float("inf"), help="stop starting runs after this many s")
    parser.add_argument("--append", action="store_true",
                        help="add this call to the calls already in the results file instead of replacing them")
    args = parser.parse_args(argv)
    if args.quick:
        args.envs, args.steps = "16", 10
    try:
        sizes = [int(s) for s in args.envs.split(",")]
    except ValueError:
        parser.error(f"--envs must be comma-separated integers, got {args.envs!r}")
    if any(n < 1 for n in sizes) or args.steps < 1 or args.repeats < 3:
        parser.error("--envs must be positive, --steps at least 1 and --repeats at least 3")
    unknown = set(args.scenes or ()) - set(OUR_SCENES)
    if unknown:
        parser.error(f"unknown scenes {sorted(unknown)}; known: {list(OUR_SCENES)}")

    import brax
    import mujoco

    from composer.runner import device_name

    out = pathlib.Path(args.out) / ("bench_envs_quick" if args.quick else "bench_envs")
    out.parent.mkdir(parents=True, exist_ok=True)
    chosen = {label: v for label, v in OUR_SCENES.items() if not args.scenes or label in args.scenes}
    makers = {}
    for label, name in BRAX.items():
        if not args.no_brax and any(v[2] == label for v in chosen.values()):
            makers[label] = ((lambda n=name: _brax_env(n)), {"scene": f"brax.envs {name}, backend mjx, episode 1000"})
    for label, (name, skill, baseline) in chosen.items():
        facts = {**_scene_facts(name, skill), "baseline": baseline if baseline in makers else None}
        makers[label] = ((lambda n=name, s=skill: _our_env(n, s)), facts)
    result = {"device": device_name(), "backend": jax.default_backend(), "num_envs": sizes, "steps": args.steps,
              "repeats": args.repeats,
              "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "brax": brax.__version__},
              "scenes": {label: {"facts": facts, "runs": []} for label, (_, facts) in makers.items()}}
    earlier = []
    if args.append and out.with_suffix(".json").exists():
        earlier = calls_of(json.loads(out.with_suffix(".json").read_text()))
    start = time.time()
    # Largest batch first, so the figures the targets are about come first if time runs out.
    for n in sorted(sizes, reverse=True):
        for label, (make_env, _) in makers.items():
            if time.time() - start > args.time_limit:
                print(f"time limit reached; skipped {label} at {n} envs", flush=True)
                continue
            run = measure(make_env, n, args.steps, args.repeats)
            result["scenes"][label]["runs"].append(run)
            print(f"{label:28s} {n:6d} envs  {run['env_steps_per_s'] / 1e6:7.3f}M env steps/s  "
                  f"first call {run['first_call_s']:.1f}s  compiles {run['compiles']}", flush=True)
            write_document(earlier + [result], out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
