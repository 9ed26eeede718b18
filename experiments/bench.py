"""Training throughput on the scenes that matter: our SAC (composite and flat) on Ant Random
Goal and HalfCheetah Hurdle beside brax's own SAC on brax's ``ant``, side by side.

Every trainer runs at the same settings (envs, batch 256 (HIRO: its 128), gradient updates per vectorised
env step) in one process, so the ratios hold even where absolute speeds drift between
machines and calls. Figures are steady state: the epoch program is compiled (its compile
time recorded), run once to warm up, then the median of ``--repeats`` epochs is reported.
brax's figure is its own ``training/sps``, which times its training epochs alone (not its
evaluations), median over its epochs after the first.

    python -m experiments.bench                                  # the sweep below, results/bench_train.*
    python -m experiments.bench --settings 128x32,4096x1 --trainers composite:ant_random_goal,brax:ant
    python -m experiments.bench --variant seeds10=train.seeds=10       # also time a config variant
    python -m experiments.bench --trainers hiro-composite:ant_maze,hiro-flat:ant_maze --settings 256x64
    python -m experiments.bench --compile-workers 6              # compile rows six at a time
    python -m experiments.bench --quick                          # tiny, a CPU smoke run

``--append`` adds this call to those already recorded (each call is one table: ratios are
taken within a call only); ``--time-limit`` stops starting rows after that many seconds
(rows already compiled together with ``--compile-workers`` are all timed), so a call stays
under the device's 10 minutes and the next call continues with the rows left (``--resume``
skips rows this file's newest call already holds).

Peak memory of our rows is XLA's figure for the compiled epoch (arguments, outputs and
temporaries less what is donated); brax's trainer does not expose its programs, so its
rows have none.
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
import jax.numpy as jnp

from composer import config as C
from composer import runner

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
TRAINERS = ("composite:ant_random_goal", "flat:ant_random_goal", "brax:ant",
            "composite:halfcheetah_hurdle", "flat:halfcheetah_hurdle")
# HIRO (TD3 at both levels) with the composite or a flat low level, at experiments.configs'
# HIRO_ANT settings (its batch of 128) but the row's envs and updates; asked for by name.
HIRO_TRAINERS = ("hiro-composite:ant_maze", "hiro-flat:ant_maze")
# (num_envs, gradient updates per vectorised env step); 128 x 32 is one update per 4 env steps,
# the setting Table 1's probe trained with.
SWEEP = ((128, 1), (128, 8), (128, 32), (1024, 1), (1024, 8), (4096, 1), (4096, 8), (16384, 1))
BATCH = 256


def _ensure_device_put_replicated():
    # brax.training calls jax.device_put_replicated, removed in jax 0.10.
    if not hasattr(jax, "device_put_replicated"):
        def device_put_replicated(x, devices):
            return jax.tree.map(lambda a: jax.device_put(jnp.stack([a] * len(devices)), devices[0]), x)

        jax.device_put_replicated = device_put_replicated


def bench_config(policy: str, scene: str, num_envs: int, updates: int, vec_steps: int, overrides=()) -> C.Config:
    """``policy`` is ``composite`` or ``flat`` (SAC), or ``hiro-composite`` / ``hiro-flat``."""
    train = C.TrainConfig(num_envs=num_envs, steps_per_epoch=num_envs * vec_steps, updates_per_step=updates,
                          buffer_size=max(1_000_000, 2 * num_envs * vec_steps),
                          warmup_steps=max(BATCH, num_envs), eval_episodes=16, seeds=1)
    if policy.startswith("hiro-"):
        from experiments.configs import HIRO_ANT

        config = dataclasses.replace(HIRO_ANT, env=scene, policy=policy.removeprefix("hiro-"), train=train)
    else:
        config = C.Config(env=scene, policy=policy, sac=C.SACConfig(batch_size=BATCH), train=train)
    return C.apply_overrides(config, list(overrides))


def _memory(compiled) -> int | None:
    try:
        m = compiled.memory_analysis()
        return int(m.argument_size_in_bytes + m.output_size_in_bytes - m.alias_size_in_bytes + m.temp_size_in_bytes)
    except Exception:  # not every backend reports it
        return None


def our_label(policy: str, variant: str = "", label: str = "") -> str:
    """A row's trainer name; ``label`` marks rows of another checkout (PYTHONPATH) in the same call."""
    learner, policy = ("HIRO", policy.removeprefix("hiro-")) if policy.startswith("hiro-") else ("SAC", policy)
    return f"composer {learner} ({policy}{', ' + variant if variant else ''}){' ' + label if label else ''}"


@dataclasses.dataclass
class Prepared:
    """One of our rows, built and lowered, its compile done or under way."""

    config: C.Config
    state: object
    lowered: object
    compiled: object = None
    compile_s: float = 0.0

    def compile(self) -> "Prepared":
        tic = time.perf_counter()
        self.compiled = self.lowered.compile()
        self.compile_s = time.perf_counter() - tic
        return self


def prepare_ours(policy: str, scene: str, num_envs: int, updates: int, vec_steps: int, overrides=()) -> Prepared:
    """Builds and lowers a row's epoch program (Python, in the calling thread); ``compile`` is
    left to the caller, so several rows' XLA compiles can run side by side in threads."""
    config = bench_config(policy, scene, num_envs, updates, vec_steps, overrides)
    _, _, _, trainer = runner.build(config)
    # one program trains every seed (vmapped), as the runner does; a variant can set train.seeds
    ts = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), config.train.seeds))
    return Prepared(config, ts, jax.jit(jax.vmap(trainer.epoch), donate_argnums=0).lower(ts))


def time_ours(policy: str, scene: str, num_envs: int, updates: int, vec_steps: int, repeats: int,
              variant: str = "", overrides=(), label: str = "", prepared: Prepared | None = None,
              compiled_alongside: int = 1) -> dict:
    if prepared is None:
        prepared = prepare_ours(policy, scene, num_envs, updates, vec_steps, overrides).compile()
    ts, compiled, compile_s = prepared.state, prepared.compiled, prepared.compile_s
    batch = C.batch_size(prepared.config)
    seeds = prepared.config.train.seeds
    prepared.state = None  # donated below
    tic = time.perf_counter()
    ts, m = compiled(ts)
    jax.block_until_ready(m)
    warm_s = time.perf_counter() - tic
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        ts, m = compiled(ts)
        jax.block_until_ready(m)
        times.append(time.perf_counter() - tic)
    t = statistics.median(times)
    return {"trainer": our_label(policy, variant, label), "scene": scene, "policy": policy, "variant": variant,
            "overrides": list(overrides),
            "num_envs": num_envs, "updates_per_vec_step": updates, "batch": batch, "compile_s": compile_s,
            "compiled_alongside": compiled_alongside, "vec_steps": vec_steps,
            "seeds": seeds, "first_epoch_s": warm_s, "median_epoch_s": t, "epoch_times_s": times,
            # summed over the seeds the program trains side by side (1 unless a variant sets more)
            "env_steps_per_s": seeds * num_envs * vec_steps / t, "updates_per_s": seeds * vec_steps * updates / t,
            "peak_memory_bytes": _memory(compiled)}


def time_brax(scene: str, num_envs: int, updates: int, vec_steps: int, repeats: int) -> dict:
    _ensure_device_put_replicated()
    from brax import envs as brax_envs
    from brax.training.agents.sac import train as brax_sac

    env = brax_envs.get_environment(scene, backend="mjx")
    interval = num_envs * vec_steps
    seen = []
    tic = time.perf_counter()
    prefill = max(BATCH, num_envs)
    brax_sac.train(  # repeats + 1 training epochs of vec_steps each, after the prefill
        environment=env, num_timesteps=prefill + interval * (repeats + 1), episode_length=1000,
        num_envs=num_envs, batch_size=BATCH, grad_updates_per_step=updates, min_replay_size=prefill,
        max_replay_size=max(1_000_000, 2 * interval), num_evals=repeats + 2, num_eval_envs=16,
        learning_rate=3e-4, discounting=0.99,
        progress_fn=lambda steps, metrics: seen.append((steps, float(metrics.get("training/sps", float("nan"))),
                                                        time.perf_counter() - tic)),
    )
    rates = [sps for _, sps, _ in seen[2:]]  # seen[0]: the evaluation before training; seen[1]: compiles
    rate = statistics.median(rates)
    return {"trainer": "brax SAC (flat)", "scene": f"brax {scene} (mjx)", "policy": "flat", "variant": "",
            "num_envs": num_envs, "updates_per_vec_step": updates, "batch": BATCH, "vec_steps": vec_steps,
            "first_epoch_s": seen[1][2] - seen[0][2] if len(seen) > 1 else None,
            "epoch_env_steps_per_s": rates, "env_steps_per_s": rate, "updates_per_s": rate / num_envs * updates,
            "peak_memory_bytes": None}


def _key(row: dict) -> tuple:
    return (row["trainer"], row["scene"], row["num_envs"], row["updates_per_vec_step"])


def table(call: dict) -> str:
    """One call's rows, each with its ratio to brax's SAC at the same setting in the same call."""
    rows = call["rows"]
    brax = {(r["num_envs"], r["updates_per_vec_step"]): r["env_steps_per_s"]
            for r in rows if r["trainer"].startswith("brax")}
    lines = [f"## {call['device']}, {call['started']} (jax {call['versions']['jax']}, brax {call['versions']['brax']}"
             f", commit {call.get('commit', '?')})", "",
             "| trainer | scene | envs | updates / vec step | batch | env steps/s | × brax | updates/s | compile | memory |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["num_envs"], r["updates_per_vec_step"], r["scene"], r["trainer"])):
        ref = brax.get((r["num_envs"], r["updates_per_vec_step"]))
        ratio = f"{r['env_steps_per_s'] / ref:.2f}×" if ref else "—"
        mem = f"{r['peak_memory_bytes'] / 2**30:.2f} GiB" if r.get("peak_memory_bytes") else "—"
        comp = f"{r['compile_s']:.1f} s" if r.get("compile_s") is not None else "—"
        lines.append(f"| {r['trainer']} | {r['scene']} | {r['num_envs']:,} | {r['updates_per_vec_step']} | {r['batch']} | "
                     f"{r['env_steps_per_s']:,.0f} | {ratio} | {r['updates_per_s']:,.0f} | {comp} | {mem} |")
    if call.get("note"):
        lines += ["", call["note"]]
    return "\n".join(lines)


def write(calls: list[dict], out: pathlib.Path) -> None:
    text = json.dumps({"calls": calls}, indent=2) + "\n"
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(text)
    tmp.replace(out.with_suffix(".json"))
    head = ["# Training throughput: composer SAC against brax's SAC", "",
            "Steady state, one trial; batch 256 (HIRO's rows: its config's 128, each level). Ratios are within one call (same card, same process). Our "
            "compile is the epoch program's; our memory is XLA's figure for it. brax's rate is its "
            "`training/sps` (training epochs only). A variant that sets `train.seeds` (e.g. `seeds10`) trains "
            "that many seeds in one vmapped program, as `composer train` does; its rates are summed over them. "
            "Made by `python -m experiments.bench`.", ""]
    body = "\n\n".join(table(c) for c in reversed(calls))
    md = out.with_suffix(".md")
    md.with_suffix(".md.tmp").write_text("\n".join(head) + body + "\n")
    md.with_suffix(".md.tmp").replace(md)


def _parse_settings(text: str) -> list[tuple[int, int]]:
    try:
        settings = [tuple(int(x) for x in item.split("x")) for item in text.split(",")]
    except ValueError:
        settings = []
    if not settings or any(len(s) != 2 or min(s) < 1 for s in settings):
        raise SystemExit(f"error: --settings must be comma-separated ENVSxUPDATES, e.g. 128x32,4096x1; got {text!r}")
    return settings


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a CPU smoke run")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("--settings", default=",".join(f"{n}x{u}" for n, u in SWEEP))
    parser.add_argument("--trainers", default=",".join(TRAINERS),
                        help=f"comma-separated, of {', '.join(TRAINERS + HIRO_TRAINERS)}")
    parser.add_argument("--compile-workers", type=int, default=1,
                        help="compile this many of our consecutive rows side by side (threads) before timing "
                             "them one at a time; their compile times are then each under that contention")
    parser.add_argument("--variant", action="append", default=[],
                        help="NAME=override[,override]: also time our composite SAC and HIRO (either low level) "
                             "with these config overrides")
    parser.add_argument("--vec-steps", type=int, default=50, help="vectorised env steps per timed epoch")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=float("inf"),
                        help="start no row (or group of rows compiled together) after this many s")
    parser.add_argument("--append", action="store_true", help="keep the calls already in the results file")
    parser.add_argument("--resume", action="store_true", help="continue the file's newest call, skipping its rows")
    parser.add_argument("--label", default="", help="appended to our rows' names (e.g. the commit measured)")
    args = parser.parse_args(argv)
    settings = _parse_settings("16x2" if args.quick else args.settings)
    trainers = args.trainers.split(",")
    unknown = [t for t in trainers if t not in TRAINERS + HIRO_TRAINERS]
    if unknown:
        raise SystemExit(f"error: unknown trainer(s) {', '.join(unknown)}; known: {', '.join(TRAINERS + HIRO_TRAINERS)}")
    if args.compile_workers < 1:
        raise SystemExit(f"error: --compile-workers must be at least 1, got {args.compile_workers}")
    variants = []
    for item in args.variant:
        name, _, overrides = item.partition("=")
        if not name or not overrides:
            raise SystemExit(f"error: --variant must be NAME=override[,override], got {item!r}")
        variants.append((name, overrides.split(",")))
        C.apply_overrides(bench_config("composite", "ant_random_goal", 16, 1, 2), variants[-1][1])  # refuse early
    vec_steps, repeats = (4, 3) if args.quick else (args.vec_steps, args.repeats)

    import subprocess

    import brax

    out = pathlib.Path(args.out) / ("bench_train_quick" if args.quick else "bench_train")
    out.parent.mkdir(parents=True, exist_ok=True)
    calls = []
    if (args.append or args.resume) and out.with_suffix(".json").exists():
        calls = json.loads(out.with_suffix(".json").read_text()).get("calls", [])
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    if args.resume and calls:
        call = calls.pop()
    else:
        call = {"device": runner.device_name(), "started": time.strftime("%Y-%m-%d %H:%M"), "commit": commit or "?",
                "versions": {"jax": jax.__version__, "brax": brax.__version__}, "vec_steps": vec_steps,
                "repeats": repeats, "rows": []}
    done = {_key(r) for r in call["rows"]}
    start = time.time()
    jobs = []  # (row key, ("brax", scene, envs, updates) or ("ours", policy, scene, envs, updates, variant, overrides))
    for num_envs, updates in settings:
        for trainer in trainers:
            policy, scene = trainer.split(":")
            if policy == "brax":
                jobs.append((("brax SAC (flat)", f"brax {scene} (mjx)", num_envs, updates),
                             ("brax", scene, num_envs, updates)))
                continue
            jobs.append(((our_label(policy, label=args.label), scene, num_envs, updates),
                         ("ours", policy, scene, num_envs, updates, "", ())))
            # variants time our composite SAC, and HIRO with either low level (an option of
            # HIRO's own, such as its correction's, applies to both)
            if policy.endswith("composite") or policy.startswith("hiro"):
                for name, overrides in variants:
                    jobs.append(((our_label(policy, name, args.label), scene, num_envs, updates),
                                 ("ours", policy, scene, num_envs, updates, name, tuple(overrides))))
    jobs = [(key, spec) for key, spec in jobs if key not in done]

    def record(row):
        call["rows"].append(row)
        print(json.dumps({k: v for k, v in row.items() if k not in ("epoch_times_s", "epoch_env_steps_per_s")}),
              flush=True)
        write(calls + [call], out)

    def out_of_time(key) -> bool:
        if time.time() - start > args.time_limit:
            print(f"time limit: not started {key}", flush=True)
            return True
        return False

    import concurrent.futures

    i = 0
    while i < len(jobs):
        key, spec = jobs[i]
        if out_of_time(key):
            i += 1
            continue
        if spec[0] == "brax":
            record(time_brax(*spec[1:], vec_steps, repeats))
            i += 1
            continue
        # a group of consecutive rows of ours: lowered one by one, compiled side by side, then
        # timed one at a time (no compile runs while a row is timed)
        group = [jobs[i]]
        while len(group) < args.compile_workers and i + len(group) < len(jobs) and jobs[i + len(group)][1][0] == "ours":
            group.append(jobs[i + len(group)])
        i += len(group)
        prepared = [prepare_ours(*spec[1:3], *spec[3:5], vec_steps, spec[6]) for _, spec in group]
        with concurrent.futures.ThreadPoolExecutor(len(group)) as pool:
            list(pool.map(Prepared.compile, prepared))
        # every row of a compiled group is timed, past the limit too: its compile, the costly part,
        # is already paid, and timing it takes seconds (dropping it wasted whole GPU calls' rows)
        for (_, spec), prep in zip(group, prepared):
            _, policy, scene, num_envs, updates, variant, overrides = spec
            record(time_ours(policy, scene, num_envs, updates, vec_steps, repeats, variant, overrides, args.label,
                             prepared=prep, compiled_alongside=len(group)))
    print(table(call))
    return 0


if __name__ == "__main__":
    sys.exit(main())
