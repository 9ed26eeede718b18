"""How long brax's PPO takes per seed at Table 1's settings, one seed at a time against
``seeds_at_once`` seeds side by side (``experiments/brax_ppo.py``), measured in one call.

brax's train runs one seed; at Table 1's batch of 1,024 env steps a seed is 1,024 / num_envs
vectorised steps per policy iteration (32 at the default 32 envs), so an accelerator waits on
each step's launch more than it computes, and each seed traces its program again (host work).
``--ppo side_by_side=processes`` times seeds in processes of their own against one at a time.
A first one-epoch seed fills jax's persistent compile cache, so the two timed sittings both
read their programs from it.

    python -m experiments.bench_ppo_seeds --env pusher --seeds 4 --epochs 2 --out results/bench_ppo_seeds.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import tempfile
import time

from composer import config as C
from composer import runner
from experiments import brax_ppo, table1
from experiments.comparison import commit, use_persistent_compile_cache
from experiments.configs import EXPERIMENTS


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="pusher", choices=sorted(table1.SCENES))
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=2, help="Table 1 epochs per seed (51,200 env steps each)")
    parser.add_argument("--overrides", nargs="*", default=[], help="section.field=value (CPU-sized runs)")
    parser.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--out", default="results/bench_ppo_seeds.json")
    args = parser.parse_args(argv)
    if args.seeds < 2 or args.epochs < 1:
        parser.exit(2, f"error: --seeds must be at least 2 and --epochs at least 1, got {args.seeds} and {args.epochs}\n")
    try:
        ppo = table1._settings(brax_ppo.PPOConfig(), "--ppo", args.ppo)
        (method,) = [m for m in table1.methods(args.env) if m.slug == "ppo"]
        config = C.validate(C.apply_overrides(EXPERIMENTS[args.env], list(method.overrides) + list(args.overrides)))
    except ValueError as err:
        parser.exit(2, f"error: {err}\n")
    use_persistent_compile_cache()
    timings = {}
    with tempfile.TemporaryDirectory() as runs:
        runs = pathlib.Path(runs)
        warm = dataclasses.replace(config, train=dataclasses.replace(config.train, seeds=1))
        started = time.time()
        brax_ppo.train_ppo(warm, ppo, runs / "warm", 1, None, log=lambda *_: None)
        timings["warm_up_one_epoch_s"] = time.time() - started
        seeded = dataclasses.replace(config, train=dataclasses.replace(config.train, seeds=args.seeds))
        for name, at_once in (("one_at_a_time", 1), ("side_by_side", args.seeds)):
            started = time.time()
            brax_ppo.train_ppo(seeded, dataclasses.replace(ppo, seeds_at_once=at_once), runs / name, args.epochs,
                               None, log=lambda *_: None)
            timings[f"{name}_s"] = time.time() - started
            print(f"{name}: {args.seeds} seeds x {args.epochs} epochs in {timings[f'{name}_s']:.1f} s", flush=True)
    result = {"device": runner.device_name(), "versions": runner._versions(), "commit": commit(), "env": args.env,
              "seeds": args.seeds, "epochs": args.epochs,
              "env_steps_per_seed": args.epochs * config.train.steps_per_epoch,
              "ppo": brax_ppo.run_settings(ppo), "side_by_side": ppo.side_by_side, "overrides": list(args.overrides), **timings,
              "speedup": timings["one_at_a_time_s"] / timings["side_by_side_s"]}
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
