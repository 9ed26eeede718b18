"""Where one physics frame's time goes, per scene: MJX's phases timed alone on a batch.

Ant Push and Ant Fall run slower per simulated second than brax's ``ant`` (``bench_envs.md``);
this says which part of MuJoCo's pipeline pays for it. Each scene is reset on ``--envs`` envs
and driven by random actions for ``--warm-steps`` steps (so contacts are real ones, ant on
the floor, block touched where it is), then each phase of ``mjx.step`` is jitted and vmapped
on that batch of states and timed alone, steady state (compiled and run once first, then the
median of ``--repeats`` calls):

* ``fwd_position``: kinematics, inertia, the collision detection and the constraint rows;
  within it ``collision`` and ``make_constraint`` are also timed alone;
* ``fwd_velocity``, ``fwd_actuation``, ``fwd_acceleration``;
* ``solve``: the constraint solver (Newton, the scene's iterations);
* ``step``: one whole frame (the phases above plus the integrator).

Each phase takes and returns ``mjx.Data`` and is called on the same states, so the figures
are the latency of that phase at that batch. The model's sizes that set them come with each
row: contact slots (``ncon``) and constraint rows (``nefc``), both fixed by the model in MJX
whether or not a contact is active. Per simulated second = per frame / timestep.

To say what a scene's block costs, ``<scene>-no_block_walls`` and ``<scene>-no_block`` build
it without the block's pairs with the walls and floors, or without every pair of the block
(those and the ant's with it). Their physics is not the scene's: they attribute cost, nothing
else. ``<scene>-box_walls`` builds a block that meets the walls with its box (box-box pairs)
where the scene's meets them with its corner spheres (``Block.wall_corners``), with the
ant's pairs pruned as before those were added: the scene as it was, to time the change.

    python -m experiments.profile_scene [--scenes ant_maze,ant_push,ant_fall] [--envs 16384] [--quick]

Writes ``results/profile_scenes.json``; ``results/PERF.md`` reads it.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

from composer import runner
from envs_mjx import registry
from experiments.comparison import commit

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
BRAX_ANT = "brax_ant"
PHASES = ("step", "fwd_position", "collision", "make_constraint", "fwd_velocity", "fwd_actuation",
          "fwd_acceleration", "solve")
DEFAULT_PHASES = ("step", "fwd_position", "collision", "make_constraint", "solve")


# cost-attribution variants: which of the block's contact pairs to leave out
DROPPED_PAIRS = {"no_block_walls": lambda g1, g2: g1.startswith("block") and g2.startswith(("wall_", "floor_")),
                 "no_block": lambda g1, g2: g1.startswith("block") or g2.startswith("block")}
VARIANTS = (*DROPPED_PAIRS, "box_walls")


def _with_box_walls(name: str):
    """The registry's scene ``name`` with its blocks meeting the walls box to box, and the
    ant's pairs pruned to HIRO_MAX_GEOM_PAIRS as before corner spheres shared their kind."""
    import dataclasses
    import unittest.mock

    from envs_mjx import ant

    original = ant.Layout

    def layout(*args, blocks=(), max_geom_pairs=None, **kwargs):
        if any(b.wall_corners for b in blocks):
            max_geom_pairs = ant.HIRO_MAX_GEOM_PAIRS
        blocks = tuple(dataclasses.replace(b, wall_corners=False) for b in blocks)
        return original(*args, blocks=blocks, max_geom_pairs=max_geom_pairs, **kwargs)

    with unittest.mock.patch.object(ant, "Layout", layout):
        return registry.make(name)


def _without_pairs(name: str, drop):
    """The registry's scene ``name`` built with the contact pairs ``drop(geom1, geom2)`` removed."""
    import contextlib
    import unittest.mock
    import xml.etree.ElementTree as ET

    from envs_mjx import ant_model

    original = ant_model.build_xml

    def build_xml(*args, **kwargs):
        root = ET.fromstring(original(*args, **kwargs))
        contact = root.find("contact")
        for pair in list(contact) if contact is not None else []:
            if drop(pair.get("geom1"), pair.get("geom2")):
                contact.remove(pair)
        return ET.tostring(root, encoding="unicode")

    with contextlib.ExitStack() as stack:
        stack.enter_context(unittest.mock.patch.object(ant_model, "build_xml", build_xml))
        return registry.make(name)


def _scene(name: str):
    """(mjx model, physics frames per env step, a jitted batched reset, a jitted batched step)."""
    if name == BRAX_ANT:
        from brax import envs as brax_envs

        env = brax_envs.get_environment("ant", backend="mjx")
        model, frames = env.sys, env._n_frames
        reset = jax.jit(jax.vmap(env.reset))
        step = jax.jit(jax.vmap(env.step))
        return model, frames, reset, step, lambda keys: jax.vmap(jax.random.PRNGKey)(keys)
    base, _, variant = name.partition("-")
    if not variant:
        env = registry.make(name)
    elif variant == "box_walls":
        env = _with_box_walls(base)
    else:
        env = _without_pairs(base, DROPPED_PAIRS[variant])
    return (env.mjx_model, env.n_frames, jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step)),
            lambda keys: jax.vmap(jax.random.key)(keys))


def _timed(fn, arg, repeats: int) -> tuple[float, float]:
    tic = time.perf_counter()
    jax.block_until_ready(fn(arg))
    first = time.perf_counter() - tic
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(fn(arg))
        times.append(time.perf_counter() - tic)
    return first, statistics.median(times)


def profile(name: str, num_envs: int, warm_steps: int, repeats: int, phases=DEFAULT_PHASES) -> dict:
    model, frames, reset, step, seeds_to_keys = _scene(name)
    key_seeds = jnp.arange(num_envs, dtype=jnp.uint32)
    state = reset(seeds_to_keys(key_seeds))
    nu = int(model.nu)
    for i in range(warm_steps):
        action = jax.random.uniform(jax.random.key(i), (num_envs, nu), minval=-1.0, maxval=1.0)
        state = step(state, action)
    data = state.pipeline_state
    jax.block_until_ready(data)
    timestep = float(model.opt.timestep)
    impl = getattr(data, "_impl", data)  # mujoco 3.3+ keeps MJX's own fields there
    row = {"scene": name, "num_envs": num_envs, "frames_per_env_step": int(frames), "timestep_s": timestep,
           "ncon": int(impl.contact.dist.shape[-1]), "nefc": int(impl.efc_J.shape[-2]),
           "solver_iterations": int(model.opt.iterations), "ls_iterations": int(model.opt.ls_iterations),
           "phases_ms": {}, "first_call_s": {}}
    for phase in phases:
        fn = getattr(mjx, phase)
        batched = jax.jit(jax.vmap(lambda d, f=fn: f(model, d)))
        first, t = _timed(batched, data, repeats)
        row["phases_ms"][phase] = 1e3 * t
        row["first_call_s"][phase] = first
        print(f"{name} {phase}: {1e3 * t:.3f} ms", flush=True)
    per_second = 1.0 / timestep
    row["frame_ms"] = row["phases_ms"]["step"]
    row["ms_per_simulated_second_of_all_envs"] = row["frame_ms"] * per_second
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default=f"{BRAX_ANT},ant_random_goal,ant_maze,ant_push,ant_fall")
    parser.add_argument("--envs", type=int, default=16384)
    parser.add_argument("--warm-steps", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--phases", default=",".join(DEFAULT_PHASES), help=f"of {', '.join(PHASES)}")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a CPU smoke run")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    scenes = args.scenes.split(",")
    known = {BRAX_ANT, *registry.TASKS}
    unknown = [s for s in scenes if s.partition("-")[0] not in known or
               (s.partition("-")[2] and s.partition("-")[2] not in VARIANTS)]
    if unknown:
        parser.exit(2, f"error: unknown scene(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}, "
                       f"each optionally with -{' or -'.join(VARIANTS)}\n")
    phases = args.phases.split(",")
    if "step" not in phases or set(phases) - set(PHASES):
        parser.exit(2, f"error: --phases must include step and be of {', '.join(PHASES)}; got {args.phases!r}\n")
    num_envs, warm, repeats = (8, 3, 2) if args.quick else (args.envs, args.warm_steps, args.repeats)
    out = pathlib.Path(args.out) / f"profile_scenes{'_quick' if args.quick else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    import brax

    result = {"device": runner.device_name(), "jax": jax.__version__, "brax": brax.__version__,
              "commit": commit(), "num_envs": num_envs, "started": time.strftime("%Y-%m-%d %H:%M"), "rows": []}
    for name in scenes:
        try:
            result["rows"].append(profile(name, num_envs, warm, repeats, phases))
        except Exception as err:  # one scene failing must not lose the others
            result["rows"].append({"scene": name, "error": f"{type(err).__name__}: {err}"})
        out.write_text(json.dumps(result, indent=2) + "\n")
    base = next((r for r in result["rows"] if r["scene"] == BRAX_ANT and "frame_ms" in r), None)
    for r in result["rows"]:
        if "frame_ms" in r:
            # (of lone calls, each reading and writing the batch's whole mjx.Data: inside a scan of
            # frames that traffic differs by scene, so this is not the env bench's ratio)
            ratio = (f", {base['ms_per_simulated_second_of_all_envs'] / r['ms_per_simulated_second_of_all_envs']:.2f}"
                     f"x brax ant per sim-second in lone frames") if base else ""
            print(f"{r['scene']}: frame {r['frame_ms']:.3f} ms, ncon {r['ncon']}, nefc {r['nefc']}{ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
