"""Training throughput: our SAC (flat and composite) against brax's own SAC, side by side.

All three train on the same scene (our MJX point mass; brax's SAC runs it through brax's
own wrappers) with the same number of envs, batch and gradient updates per env step, in
one process, so the ratios hold even where absolute speeds drift between machines. Times
are steady state: each trainer runs once to compile and warm up before it is timed.

    python -m experiments.bench [--quick] [--out results]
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

from composer import config as C
from composer import runner
from envs_mjx import registry

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def _ensure_device_put_replicated():
    # brax.training calls jax.device_put_replicated, removed in jax 0.10.
    if not hasattr(jax, "device_put_replicated"):
        def device_put_replicated(x, devices):
            return jax.tree.map(lambda a: jax.device_put(jnp.stack([a] * len(devices)), devices[0]), x)

        jax.device_put_replicated = device_put_replicated


def time_ours(policy: str, num_envs: int, updates: int, vec_steps: int, batch: int, repeats: int) -> dict:
    scene = registry.make("pointmass") if policy == "composite" else registry.make_skill_task("pointmass", "up")
    config = C.Config(
        env="pointmass", policy=policy,
        sac=C.SACConfig(batch_size=batch),
        train=C.TrainConfig(num_envs=num_envs, steps_per_epoch=num_envs * vec_steps, updates_per_step=updates,
                            buffer_size=max(100_000, 4 * num_envs * vec_steps), warmup_steps=max(batch, num_envs),
                            eval_episodes=16, seeds=1),
    )
    _, _, _, trainer = runner.build(config, scene)
    ts = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    epoch = jax.jit(jax.vmap(trainer.epoch))
    tic = time.perf_counter()
    ts, m = epoch(ts)
    jax.block_until_ready(m)
    first = time.perf_counter() - tic
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        ts, m = epoch(ts)
        jax.block_until_ready(m)
        times.append(time.perf_counter() - tic)
    t = statistics.median(times)
    return {"trainer": f"composer SAC ({policy})", "num_envs": num_envs, "updates_per_env_step": updates,
            "batch": batch, "first_call_s": first, "median_epoch_s": t, "epoch_times_s": times,
            "env_steps_per_s": num_envs * vec_steps / t, "updates_per_s": vec_steps * updates / t}


def time_brax(num_envs: int, updates: int, vec_steps: int, batch: int, repeats: int) -> dict:
    _ensure_device_put_replicated()
    from brax.training.agents.sac import train as brax_sac

    scene = registry.make_skill_task("pointmass", "up")
    stamps = []
    interval = num_envs * vec_steps
    brax_sac.train(
        environment=scene, num_timesteps=interval * (repeats + 1), episode_length=scene.episode_length,
        num_envs=num_envs, batch_size=batch, grad_updates_per_step=updates, min_replay_size=max(batch, num_envs),
        max_replay_size=max(100_000, 4 * interval), num_evals=repeats + 2, num_eval_envs=16,
        learning_rate=3e-4, discounting=0.99,
        progress_fn=lambda steps, metrics: stamps.append((steps, time.perf_counter())),
    )
    rates = [(s1 - s0) / (t1 - t0) for (s0, t0), (s1, t1) in zip(stamps[1:], stamps[2:])]
    rate = statistics.median(rates)
    return {"trainer": "brax SAC (flat)", "num_envs": num_envs, "updates_per_env_step": updates, "batch": batch,
            "interval_env_steps_per_s": rates, "env_steps_per_s": rate,
            "updates_per_s": rate / num_envs * updates,
            "note": "brax's rate per evaluation interval includes its 16-env evaluation"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a CPU smoke run")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("--skip-brax", action="store_true")
    args = parser.parse_args(argv)
    if args.quick:
        settings, vec_steps, repeats = [(16, 2)], 10, 2
    else:
        settings, vec_steps, repeats = [(128, 8), (1024, 1), (4096, 1)], 200, 3
    rows = []
    for num_envs, updates in settings:
        for policy in ("flat", "composite"):
            rows.append(time_ours(policy, num_envs, updates, vec_steps, 256, repeats))
            print(json.dumps(rows[-1]), flush=True)
        if not args.skip_brax:
            rows.append(time_brax(num_envs, updates, vec_steps, 256, repeats))
            print(json.dumps(rows[-1]), flush=True)
    import brax
    import mujoco

    result = {"device": jax.devices()[0].device_kind, "platform": jax.devices()[0].platform,
              "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "brax": brax.__version__},
              "scene": "pointmass (flat: pointmass_up; composite: multi-goal over the 4 shipped skills)",
              "rows": rows}
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "bench_train_quick" if args.quick else "bench_train"
    (out / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [f"# Training throughput on {result['device']} (jax {jax.__version__}, brax {brax.__version__})", "",
             "| trainer | envs | updates/env step | env steps/s | updates/s |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['trainer']} | {r['num_envs']} | {r['updates_per_env_step']} | "
                     f"{r['env_steps_per_s']:,.0f} | {r['updates_per_s']:,.0f} |")
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
