"""Data-parallel scaling: composite SAC's training epoch on 1, 2, 4, 8 devices of one host.

Weak scaling, as users grow a run: each device keeps the same share of envs and of every
batch, so D devices step D times the envs and average gradients over a D-times larger
batch. The figure is env steps/s (and gradient updates/s) of one epoch program, steady
state (a compile call and a warm-up call first, then the median of ``--repeats``), and
its efficiency against D times the one-device rate, all in one process.

    python -m experiments.bench_scaling                  # every device count this host has
    python -m experiments.bench_scaling --quick          # tiny, for a CPU smoke run
    XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m experiments.bench_scaling --quick

HIRO is not measured: composer has no HIRO learner yet.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import statistics
import sys
import time

import jax

from composer import config as C
from composer import runner
from composer.parallel import DataParallel
from composer.training import over_trials

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def time_epoch(base: C.Config, devices: int, repeats: int) -> dict:
    t = base.train
    config = dataclasses.replace(base, sac=dataclasses.replace(base.sac, batch_size=base.sac.batch_size * devices),
                                 train=dataclasses.replace(t, devices=devices, num_envs=t.num_envs * devices,
                                                           steps_per_epoch=t.steps_per_epoch * devices,
                                                           buffer_size=t.buffer_size * devices,
                                                           warmup_steps=t.warmup_steps * devices,
                                                           eval_episodes=t.eval_episodes * devices))
    env, _, learner, trainer = runner.build(config)
    trials = over_trials(env, learner, config.train, config.sac.batch_size, DataParallel(devices))
    ts = jax.jit(trials.init)(jax.random.split(jax.random.key(0), 1), {})
    epoch = jax.jit(trials.epoch, donate_argnums=0)
    times = []
    for _ in range(repeats + 2):
        tic = time.perf_counter()
        ts, metrics = epoch(ts, {})
        jax.block_until_ready(metrics)
        times.append(time.perf_counter() - tic)
    steady = statistics.median(times[2:])
    vec = trainer.vec_steps_per_epoch
    return {"devices": devices, "num_envs": config.train.num_envs, "batch": config.sac.batch_size,
            "updates_per_env_step": config.train.updates_per_step, "vec_steps_per_epoch": vec,
            "first_call_s": times[0], "warmup_call_s": times[1], "steady_call_s": times[2:], "median_s": steady,
            "env_steps_per_s": vec * config.train.num_envs / steady,
            "updates_per_s": vec * config.train.updates_per_step / steady}


def write(result: dict, out: pathlib.Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    for suffix, text in ((".json", json.dumps(result, indent=1) + "\n"), (".md", table(result))):
        tmp = out.with_suffix(suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(out.with_suffix(suffix))


def table(result: dict) -> str:
    rows = result["rows"]
    one = next((r for r in rows if r["devices"] == 1), None)
    lines = [f"# Data-parallel scaling of composite SAC on {result['device']}", "",
             f"{result['scene']}; per device {result['per_device']['num_envs']} envs and batches of "
             f"{result['per_device']['batch']}, {rows[0]['updates_per_env_step'] if rows else '?'} update(s) per "
             f"vector step. jax {result['versions']['jax']}, mujoco {result['versions']['mujoco']}. Steady state: "
             "median of the timed calls after a compile call and a warm-up call. Efficiency: env steps/s over "
             "D times the one-device rate.", "",
             "| devices | envs | batch | env steps/s | updates/s | efficiency |", "|---|---|---|---|---|---|"]
    for r in rows:
        eff = f"{r['env_steps_per_s'] / (r['devices'] * one['env_steps_per_s']):.2f}" if one else "—"
        lines.append(f"| {r['devices']} | {r['num_envs']:,} | {r['batch']:,} | {r['env_steps_per_s']:,.0f} | "
                     f"{r['updates_per_s']:,.0f} | {eff} |")
    if result.get("note"):
        lines += ["", result["note"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="halfcheetah_hurdle", help="a scene with shipped skills")
    parser.add_argument("--devices", help="comma-separated device counts (default: 1, 2, 4, 8 up to what jax sees)")
    parser.add_argument("--envs-per-device", type=int, default=2048)
    parser.add_argument("--batch-per-device", type=int, default=256)
    parser.add_argument("--updates", type=int, default=1, help="gradient updates per vector step")
    parser.add_argument("--vec-steps", type=int, default=50, help="vector steps per timed epoch")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="point mass, 8 envs a device, 4 vector steps")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    if args.quick:
        args.env, args.envs_per_device, args.batch_per_device, args.vec_steps = "pointmass", 8, 16, 4
    available = jax.device_count()
    try:
        counts = [int(s) for s in args.devices.split(",")] if args.devices else [d for d in (1, 2, 4, 8)
                                                                                   if d <= available]
    except ValueError:
        parser.error(f"--devices must be comma-separated integers, got {args.devices!r}")
    if any(d < 1 or d > available for d in counts):
        parser.error(f"--devices {counts}: jax sees {available} device(s)")
    if min(args.envs_per_device, args.batch_per_device, args.vec_steps, args.updates) < 1 or args.repeats < 1:
        parser.error("sizes and --repeats must be positive")

    n = args.envs_per_device
    base = C.Config(env=args.env, policy="composite", sac=C.SACConfig(batch_size=args.batch_per_device),
                    train=C.TrainConfig(num_envs=n, steps_per_epoch=n * args.vec_steps, updates_per_step=args.updates,
                                        buffer_size=max(4 * n * args.vec_steps, args.batch_per_device),
                                        warmup_steps=n, eval_episodes=1, seeds=1))
    import mujoco

    result = {"device": runner.device_name(), "devices_seen": available, "scene": args.env,
              "per_device": {"num_envs": n, "batch": args.batch_per_device},
              "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__},
              "note": "HIRO is not measured: composer has no HIRO learner yet.", "rows": []}
    out = pathlib.Path(args.out) / ("bench_scaling_quick" if args.quick else "bench_scaling")
    for d in counts:
        result["rows"].append(time_epoch(base, d, args.repeats))
        r = result["rows"][-1]
        print(f"{d} device(s): {r['env_steps_per_s']:,.0f} env steps/s, {r['updates_per_s']:,.0f} updates/s, "
              f"first call {r['first_call_s']:.1f} s", flush=True)
        write(result, out)
    print(table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
