"""What one HIRO update costs in arithmetic, by XLA's own count: device-independent figures
(no timing), so they can be made on the CPU and say where a GPU's time is likely to go.

For each low level (composite, flat) on a scene at its experiment's config, one trial: the
floating-point operations and bytes that XLA's cost analysis gives for

- the low level's TD3 step, with its delayed actor half (``count`` odd) and without (even);
- the high level's step, its off-policy correction included (one per
  ``hiro.high_update_period`` low-level steps);
- acting, per env.

and their mix per low-level step (the two low halves averaged, the high step divided by its
period). Overrides (``hiro.correction_step_seconds=0.1`` ...) apply to every row.

    python -m experiments.hiro_cost --scene ant_maze [overrides] [--out results/cost_hiro_ant_maze.json]

(Not ``results/hiro_*.json``: those names are the HIRO comparisons' result files.)

Bytes are the compiled program's accesses on this machine's backend; the CPU's fusions are
not the GPU's, so only the flops carry over.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

import jax
import jax.numpy as jnp

from composer import config as C
from composer import replay, runner
from experiments.comparison import commit
from experiments.configs import EXPERIMENTS
from experiments.hiro_comparison import ANT_SCENES


def cost(fn, *args) -> dict:
    """XLA's cost analysis of ``fn`` compiled for ``args``: flops and bytes accessed."""
    analysis = jax.jit(fn).lower(*args).compile().cost_analysis()
    analysis = analysis[0] if isinstance(analysis, list) else analysis  # older jax: one per program
    return {"flops": float(analysis.get("flops", float("nan"))),
            "bytes": float(analysis.get("bytes accessed", float("nan")))}


def small(config: C.Config) -> C.Config:
    """``config`` with one trial and a replay just long enough to draw segments from: the
    updates' shapes (batch, networks, c) are the config's, nothing else is needed."""
    t = config.train
    envs = 16
    return dataclasses.replace(config, train=dataclasses.replace(
        t, num_envs=envs, seeds=1, buffer_size=envs * 200, warmup_steps=envs * 120, steps_per_epoch=envs))


def measure(config: C.Config) -> dict:
    _, _, learner, trainer = runner.build(small(config))
    state = jax.jit(trainer.init)(jax.random.key(0))
    batch_size = C.batch_size(config)
    key = jax.random.key(1)
    keys = jax.random.split(key, batch_size)
    batch = replay.sample(state.buffer, key, batch_size)
    segments = learner.periodic.sample(state.buffer, key, batch_size)
    low = [cost(lambda s, b, k, n=n: learner.update(s, b, k, count=jnp.int32(n)), state.learner, batch, keys)
           for n in (0, 1)]
    high = cost(lambda s, b, k: learner.periodic.update(s, b, k, count=jnp.int32(0)), state.learner, segments, keys)
    obs = state.env_state.obs
    act = cost(lambda s, o, m, k: learner.memory.act(s, o, m, k, None), state.learner, obs, state.memory,
               jax.random.split(key, obs.shape[0]))
    period = learner.periodic.period
    mix = {k: (low[0][k] + low[1][k]) / 2 + high[k] / period for k in ("flops", "bytes")}
    return {"low_step_without_actor": low[0], "low_step_with_actor": low[1], "high_step": high,
            "high_update_period": period, "act_per_env": {k: v / obs.shape[0] for k, v in act.items()},
            "per_low_step": mix, "high_share_of_flops": (high["flops"] / period) / mix["flops"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="ant_maze", choices=ANT_SCENES)
    parser.add_argument("--policies", default="composite,flat")
    parser.add_argument("--out", default=None, help="write the figures here as JSON (default: print only)")
    parser.add_argument("overrides", nargs="*",
                        help="config overrides for every row, e.g. hiro.correction_step_seconds=0.1")
    args = parser.parse_args(argv)
    policies = args.policies.split(",")
    if args.out and not pathlib.Path(args.out).parent.is_dir():
        parser.exit(2, f"error: --out's folder {pathlib.Path(args.out).parent} does not exist\n")
    bad = [p for p in policies if p not in ("composite", "flat")]
    if bad:
        parser.exit(2, f"error: --policies takes composite and/or flat, got {','.join(bad)}\n")
    try:
        base = C.validate(C.apply_overrides(EXPERIMENTS[args.scene], args.overrides))
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")
    result = {"scene": args.scene, "overrides": args.overrides, "backend": jax.default_backend(),
              "jax": jax.__version__, "commit": commit(), "batch_size": C.batch_size(base), "rows": {}}
    for policy in policies:
        row = measure(dataclasses.replace(base, policy=policy))
        result["rows"][policy] = row
        print(f"{policy}: {row['per_low_step']['flops'] / 1e9:.3f} GFLOP per low-level step "
              f"(high step {row['high_step']['flops'] / 1e9:.2f} GFLOP every {row['high_update_period']}: "
              f"{row['high_share_of_flops']:.0%} of it), acting {row['act_per_env']['flops'] / 1e6:.2f} MFLOP an env",
              flush=True)
    if args.out:
        pathlib.Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
