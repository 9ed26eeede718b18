"""Where the time of one SAC update goes, composite against flat, on a real scene.

Two views, both steady state (each program compiled and run once before it is timed):

1. **Pieces timed alone.** Each piece of an update (the skills' forward pass, the
   composite network's, the critic and actor gradients, one Adam step, a replay sample,
   an env step, acting) runs ``--iters`` times inside one ``lax.scan`` whose carry feeds
   each iteration's input from the last one's output, so XLA cannot hoist or overlap them:
   the figure is the latency of the piece as the real update pays it.
2. **A device trace** of full updates (``jax.profiler``, perfetto JSON): kernel time summed
   by the named scope the kernel came from (``critic``, ``actor``, ``skills``,
   ``composite_network``, ...), and the kernel count per update.

    python -m experiments.profile_update --scene ant_random_goal [--quick] [--out results]

Writes ``results/profile_<scene>.json``; ``results/PERF.md`` is written by hand from it.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import glob
import gzip
import json
import pathlib
import re
import statistics
import sys
import tempfile
import time

import jax
import jax.numpy as jnp

from composer import config as C
from composer import replay, runner
from composer.policies import sample_each
from composer.sac import losses
from composer.sac.networks import make_networks

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def _timed(fn, *args, repeats: int = 5):
    """Compile-and-first-call seconds, then the median of ``repeats`` steady calls."""
    tic = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - tic
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - tic)
    return first, statistics.median(times)


def _nudge(a, s):
    """``a``, made to depend on the scalar ``s`` without changing it (in practice)."""
    if jnp.issubdtype(a.dtype, jax.dtypes.prng_key):
        return a
    if jnp.issubdtype(a.dtype, jnp.floating):
        return a + (1e-12 * s).astype(a.dtype)
    return a + (s > 1e30).astype(a.dtype)


def _chain(piece, iters: int, feeds_itself: bool = False):
    """``piece(x) -> y`` repeated ``iters`` times, each input nudged by the last output (a
    data dependency as in the real update, so nothing runs ahead); with ``feeds_itself``
    the output is the next input (an env state)."""

    def run(x0):
        def body(x, _):
            y = piece(x)
            if feeds_itself:
                return y, None
            s = sum(jnp.sum(leaf) for leaf in jax.tree.leaves(y))
            return jax.tree.map(lambda a: _nudge(a, s), x), None

        return jax.lax.scan(body, x0, None, length=iters)[0]

    return jax.jit(run)


def make_config(scene: str, policy: str, num_envs: int, batch: int, quick: bool) -> C.Config:
    return C.Config(env=scene, policy=policy, sac=C.SACConfig(batch_size=batch, reward_scale=5.0),
                    train=C.TrainConfig(num_envs=num_envs, steps_per_epoch=num_envs * (4 if quick else 50),
                                        updates_per_step=1, buffer_size=max(10 * num_envs, 100_000),
                                        warmup_steps=max(batch, num_envs), eval_episodes=num_envs, seeds=1))


def pieces(scene: str, policy: str, num_envs: int, batch: int, iters: int, quick: bool) -> dict:
    config = make_config(scene, policy, num_envs, batch, quick)
    env, skill_set, learner, trainer = runner.build(config)
    ts = jax.jit(trainer.init)(jax.random.key(0))
    state = ts.learner
    nets = make_networks(runner.make_policy(config, env, skill_set), config.sac.hidden, False)
    batch_t = replay.sample(ts.buffer, jax.random.key(1), batch)
    keys = jax.random.split(jax.random.key(2), batch)
    alpha = jnp.exp(state.log_alpha)
    out = {}

    def record(name, fn, x, feeds_itself=False):
        first, t = _timed(_chain(fn, iters, feeds_itself), x)
        out[name] = {"us_per_call": 1e6 * t / iters, "first_call_s": first}
        print(f"{policy:9s} {name:28s} {1e6 * t / iters:9.1f} us", flush=True)

    obs = batch_t.obs
    if skill_set is not None:
        record("skills forward (batch)", lambda o: skill_set.distributions(o[:, :env.split.skill]), obs)
    record("policy sample (batch)", lambda o: sample_each(nets.policy, state.policy_params, o, keys)[:2], obs)
    record("critic forward (batch)", lambda o: nets.critic.apply(state.q_params, o, batch_t.action), obs)
    record("critic loss + grad", lambda o: jax.grad(losses.critic_loss, has_aux=True)(
        state.q_params, state.target_q_params, state.policy_params, alpha, batch_t._replace(obs=o), keys, nets,
        config.sac.discount, config.sac.reward_scale)[0], obs)
    record("actor loss + grad", lambda o: jax.grad(losses.actor_loss, has_aux=True)(
        state.policy_params, state.q_params, alpha, batch_t._replace(obs=o), keys, nets)[0], obs)
    record("full update", lambda o: learner.update(state, batch_t._replace(obs=o), keys)[1], obs)
    record("replay sample", lambda k: replay.sample(ts.buffer, jax.random.wrap_key_data(k), batch).obs,
           jax.random.key_data(jax.random.key(3)).astype(jnp.uint32))
    env_keys = jax.random.split(jax.random.key(4), num_envs)
    record(f"act ({num_envs} envs)", lambda o: learner.act(state, o, env_keys), ts.env_state.obs)
    step_all = jax.vmap(env.step)
    zero_action = jnp.zeros((num_envs, env.action_size))
    record(f"env step ({num_envs} envs)", lambda s: step_all(s, zero_action), ts.env_state, True)
    epoch = jax.jit(trainer.epoch)
    first, t = _timed(lambda s: epoch(s)[1], ts, repeats=3)
    out[f"training epoch per vec step ({num_envs} envs, 1 update)"] = {
        "us_per_call": 1e6 * t / trainer.vec_steps_per_epoch, "first_call_s": first}
    print(f"{policy:9s} epoch per vec step {1e6 * t / trainer.vec_steps_per_epoch:9.1f} us", flush=True)
    return out


# A kernel is labelled by its HLO op's name stack: the outer scope (where in the training
# step) and the inner one (which network), e.g. "critic/composite_network" is the composite's
# forward pass at s' for the critic's target.
OUTER = ("critic", "actor", "alpha", "targets", "act", "env_step", "replay_insert", "replay_sample")
INNER = ("skills", "composite_network", "optimizer")


def _scope_of(op_name: str) -> str:
    parts = set(re.split(r"[/()]", op_name))
    outer = next((s for s in OUTER if s in parts), "other")
    inner = next((s for s in INNER if s in parts), "")
    return outer + (f"/{inner}" if inner else "")


def _op_scopes(hlo_text: str) -> dict:
    """HLO instruction name -> scope, from the compiled module's metadata."""
    scopes = {}
    for m in re.finditer(r'^\s*(?:ROOT\s+)?%?([\w.\-]+) = [^\n]*?metadata=\{[^\n}]*?op_name="([^"]*)"', hlo_text,
                         re.MULTILINE):
        scopes[m.group(1)] = _scope_of(m.group(2))
    return scopes


def trace(scene: str, policy: str, num_envs: int, updates: int, vec_steps: int, batch: int, quick: bool) -> dict:
    """Kernel time per scope over one training epoch (``vec_steps`` env steps of ``num_envs``
    envs, ``updates`` updates each), from a device trace. Run with XLA's command buffers
    off (``XLA_FLAGS=--xla_gpu_enable_command_buffer=``) so each kernel names its HLO op."""
    config = C.apply_overrides(make_config(scene, policy, num_envs, batch, quick),
                               [f"train.updates_per_step={updates}", f"train.steps_per_epoch={num_envs * vec_steps}"])
    _, _, _, trainer = runner.build(config)
    ts = jax.jit(trainer.init)(jax.random.key(0))
    compiled = jax.jit(trainer.epoch).lower(ts).compile()
    scopes = _op_scopes(compiled.as_text())
    ts, m = compiled(ts)
    jax.block_until_ready(m)
    tic = time.perf_counter()
    ts, m = compiled(ts)
    jax.block_until_ready(m)
    wall = time.perf_counter() - tic
    log_dir = tempfile.mkdtemp(prefix="profile_")
    with jax.profiler.trace(log_dir, create_perfetto_trace=True):
        ts, m = compiled(ts)
        jax.block_until_ready(m)
    files = glob.glob(f"{log_dir}/**/*perfetto_trace.json.gz", recursive=True)
    if not files:
        return {"error": f"no perfetto trace under {log_dir}"}
    events = json.loads(gzip.open(files[0]).read())
    events = events["traceEvents"] if isinstance(events, dict) else events
    processes = {e["pid"]: e["args"].get("name", "") for e in events
                 if e.get("ph") == "M" and e.get("name") == "process_name"}
    device_pids = {pid for pid, name in processes.items() if "GPU" in name or "/device:" in name}
    by_scope, by_count, by_kernel, count, total = (collections.Counter(), collections.Counter(),
                                                   collections.Counter(), 0, 0.0)
    first, last = float("inf"), 0.0
    for e in events:
        if e.get("ph") != "X" or e.get("pid") not in device_pids:
            continue
        args = e.get("args", {})
        op = args.get("hlo_op", e.get("name", "?"))
        scope = scopes.get(op) or scopes.get(e.get("name", "")) or "unlabelled"
        dur = float(e.get("dur", 0.0))
        by_scope[scope] += dur
        by_count[scope] += 1
        by_kernel[f"{op} [{scope}]"] += dur  # the HLO op: its line in the compiled module explains it
        count += 1
        total += dur
        first, last = min(first, float(e["ts"])), max(last, float(e["ts"]) + dur)
    per = vec_steps * updates  # per update
    lines = {m.group(1): m.group(0).strip() for m in
             re.finditer(r'^\s*(?:ROOT\s+)?%?([\w.\-]+) = [^\n]*$', compiled.as_text(), re.MULTILINE)}
    bodies = dict(re.findall(r'^%?([\w.\-]+) [^\n]*\{\n(.*?)^\}', compiled.as_text(), re.MULTILINE | re.DOTALL))

    def explain(kernel: str) -> str:
        """The kernel's HLO line, shortened, and the dots inside its fused computation."""
        line = lines.get(kernel.split(" [")[0], "")
        called = re.search(r"calls=%?([\w.\-]+)", line)
        dots = re.findall(r"= (\S+) (?:dot|convolution)\(([^)]*)\)[^\n]*?(lhs_batch_dims=\S+)?", bodies.get(
            called.group(1), "") if called else "")
        return re.sub(r", metadata=.*", "", line)[:240] + (f" | dots: {dots[:3]}" if dots else "")

    return {"num_envs": num_envs, "updates_per_vec_step": updates, "vec_steps": vec_steps,
            "epoch_wall_s_untraced": wall, "device_span_us": last - first, "kernels": count,
            "kernel_busy_us": total, "kernels_per_update": count / per, "kernel_us_per_update": total / per,
            "wall_us_per_update_untraced": 1e6 * wall / per,
            "by_scope_us_per_update": {k: v / per for k, v in by_scope.most_common()},
            "by_scope_kernels_per_update": {k: by_count[k] / per for k, _ in by_scope.most_common()},
            "top_kernels_us_per_update": {k: v / per for k, v in by_kernel.most_common(30)},
            "top_kernels_hlo": {k: explain(k) for k, _ in by_kernel.most_common(12)},
            "labelled_ops": len(scopes)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="ant_random_goal")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a CPU smoke run")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument("--envs", type=int, default=128)
    parser.add_argument("--trace-only", action="store_true",
                        help="trace one training epoch instead of timing the pieces (run with command buffers off)")
    parser.add_argument("--policies", default="composite,flat", help="for --trace-only")
    parser.add_argument("--updates", type=int, default=32, help="updates per vectorised env step in the traced epoch")
    args = parser.parse_args(argv)
    iters, batch = (3, 16) if args.quick else (200, 256)
    num_envs = 8 if args.quick else args.envs
    result = {"device": runner.device_name(), "jax": jax.__version__, "scene": args.scene, "batch": batch,
              "iters": iters, "pieces": {}, "trace": {}}
    out = pathlib.Path(args.out) / f"profile_{args.scene}{'_quick' if args.quick else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    for policy in () if args.trace_only else ("composite", "flat"):
        result["pieces"][policy] = pieces(args.scene, policy, num_envs, batch, iters, args.quick)
        out.write_text(json.dumps(result, indent=2) + "\n")
    if args.trace_only:
        result = {"device": runner.device_name(), "jax": jax.__version__, "scene": args.scene, "batch": batch,
                  "trace": {}}
        out = out.with_name(out.stem + "_trace.json")
        for policy in args.policies.split(","):
            try:
                result["trace"][policy] = trace(args.scene, policy, num_envs, args.updates, 4 if args.quick else 20,
                                                batch, args.quick)
            except Exception as err:  # one policy's trace failing must not lose the other's
                result["trace"][policy] = {"error": f"{type(err).__name__}: {err}"}
            print(json.dumps(result["trace"][policy], indent=1)[:2500], flush=True)
            out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
