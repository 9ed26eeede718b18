"""What Table 1 still lacks on the GPU, and about how long each missing row's sitting takes,
from the rows already measured (``results/<scene>.json``), so device calls can be planned
without leaving a row half trained on a host that is then given back.

A SAC-trained row's estimate is the same method's training seconds on the other scenes, each
scaled by how long flat SAC took here against there (flat SAC is measured on every scene), the
median of those, plus a sitting's own start and writing (``SITTING_OVERHEAD_S``). A PPO row
with finished seeds (carried in its result file) is estimated from them; one with none from
``results/bench_ppo_seeds*.json`` at PPO's current settings (``bench_ppo_seeds``, any scene):
a seed's fixed cost and its cost per epoch, fitted to benches of different lengths (one bench
alone: scaled by epochs), seeds one at a time. With ``--paper-budget`` (the ``<scene>_3M``
files, every method of a scene that has none yet listed as not run), a row whose method is
measured at Table 1's budget on the same scene is that row's seconds scaled by epochs. Rows
nothing predicts say so. Estimates are of the card the measured rows name, usually an H100.

With ``--hiro TAG`` it plans HIRO's comparison at that tag instead (``results/hiro_<scene>_<TAG>.json``
on Ant Maze, Push and Fall): one sitting per method (the pretrained row is its method's run
further on), each estimated by the median of the same method's sitting on the other scenes (its
rows' training seconds, the pretrained row's where it has one) plus ``SITTING_OVERHEAD_S``, and
given as the ``gpu_queue.sh`` sitting that runs it with the measured scenes' overrides.

With ``--bench`` it lists what ``make bench``'s training sweep (``experiments/bench.py``) still
lacks on a GPU: each of our trainers at each setting of the sweep, measured where a GPU call
holds its row beside brax's SAC at the same setting (the ratio the targets are of), and each
speed option that is off until the bench shows it pays, measured where a GPU call holds a row
with it; then the ``gpu_bench.sh`` calls that would measure the rest, one per setting.

    python -m experiments.gpu_plan [--results results] [--paper-budget | --hiro TAG | --bench]
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import statistics
import sys

from composer import time_limit
from experiments import brax_ppo, hiro_comparison, table1
from experiments.configs import EXPERIMENTS

# Start (python, scene and skills, compile beyond the first epoch's own) and the result files'
# writing: the 2026-12-23 H200 queue's Cross Maze sitting ended 57 s after its 18 epochs' 200 s.
SITTING_OVERHEAD_S = 60.0


# a method measured nowhere yet, estimated by a like one on the same scene: the released
# variant by the composite (the same networks); our PPO by TRPO (the same batch of 32 envs x
# 32 steps per iteration, every seed in one vmapped program, both bound by the rollout's
# sequential env steps)
STAND_IN = {"released": "composite", "composer-ppo": "trpo"}


def _rows(results: pathlib.Path, paper_budget: bool) -> dict[str, dict[str, dict]]:
    """Scene -> slug -> its row (the paper config's files only, not a --tag's)."""
    out = {}
    for scene in table1.TABLE1_SCENES:
        path = results / f"{table1.prefix(scene, paper_budget)}.json"
        if path.exists():
            result = json.loads(path.read_text())
            # (a row's seeds are the file's: an unrun row says none of its own)
            epochs = result.get("config", {}).get("train", {}).get("epochs")
            out[scene] = {r["slug"]: {"seeds": result.get("seeds"), "file_epochs": epochs, **r}
                          for r in result["rows"]}
            # a method the file predates (added to Table 1 since it was written) is not run
            for method in table1.methods(scene):
                out[scene].setdefault(method.slug, {"method": method.label, "slug": method.slug, "complete": False,
                                                    "epochs_done": 0, "epochs": epochs, "seeds": result.get("seeds")})
        elif paper_budget and (results / f"{table1.prefix(scene)}.json").exists():
            # no sitting at the paper's budget yet: every method is to run, for as many epochs
            # and seeds as Table 1's config gives it there
            config = EXPERIMENTS[scene]
            out[scene] = {m.slug: {"method": m.label, "slug": m.slug, "complete": False, "epochs_done": 0,
                                   "epochs": table1.paper_budget_epochs(config), "seeds": config.train.seeds}
                          for m in table1.methods(scene)}
    return out


def _from_shorter(row: dict, shorter: dict | None) -> tuple[float | None, str]:
    """A row at the paper's budget from the same method's complete row at Table 1's (the
    ``shorter`` budget) on the same scene, its seconds scaled by epochs (which counts its first
    epoch's compile again per epoch: a slight overestimate)."""
    if not shorter or not shorter.get("complete") or not shorter.get("file_epochs") or not row.get("epochs"):
        return None, ""
    scale = row["epochs"] / shorter["file_epochs"]
    return (shorter["training_s"] * scale,
            f"its {shorter['file_epochs']}-epoch row's {shorter['training_s']:.0f} s x {row['epochs']}/"
            f"{shorter['file_epochs']} epochs")


def ppo_benches(results: pathlib.Path, ppo: brax_ppo.PPOConfig) -> dict[int, float]:
    """Bench length in epochs -> one PPO seed's seconds (one at a time), from the
    ``bench_ppo_seeds*.json`` at ``ppo``'s settings."""
    settings = json.loads(json.dumps(brax_ppo.run_settings(ppo)))  # (tuples as the files' lists)
    points = {}
    for path in sorted(results.glob("bench_ppo_seeds*.json")):
        bench = json.loads(path.read_text())
        if bench.get("ppo") == settings and bench.get("epochs"):
            points[bench["epochs"]] = bench["one_at_a_time_s"] / bench["seeds"]
    return points


def ppo_seed_seconds(points: dict[int, float], epochs: int) -> tuple[float | None, str]:
    """One PPO seed's seconds for ``epochs`` epochs from ``ppo_benches``' points:
    ``fixed + per_epoch * epochs`` fitted to benches of different lengths, or one bench's time
    scaled by epochs (which counts its fixed part again per epoch: an overestimate)."""
    if not points:
        return None, "no bench_ppo_seeds at PPO's settings"
    if len(points) == 1:
        ((length, seconds),) = points.items()
        return seconds * epochs / length, f"a {length}-epoch bench scaled to {epochs} epochs, a seed at a time"
    (short, fast), (long, slow) = min(points.items()), max(points.items())
    per_epoch = max((slow - fast) / (long - short), 0.0)
    fixed = max(fast - per_epoch * short, 0.0)
    return fixed + per_epoch * epochs, f"benches: {fixed:.0f} s + {per_epoch:.1f} s per epoch a seed, one at a time"


def _fastest_seed(progress: dict) -> tuple[float, int]:
    """The quickest of a row's finished seeds (``progress``'s logs): its training seconds and
    how many seeds its sitting trained at once (``seeds_at_once`` in its records; 1 where they
    predate it). Side by side, each seed takes longer but a batch of them about as long as one."""
    return min((sum(time_limit.logged_seconds(records)), int(records[-1].get("seeds_at_once", 1)))
               for records in progress["logs"].values())


def estimate(rows: dict[str, dict[str, dict]], scene: str, slug: str,
             ppo_points: dict[int, float] | None = None,
             shorter: dict[str, dict[str, dict]] | None = None) -> tuple[float | None, str]:
    """Seconds of training the row is expected to take, and what the figure rests on
    (``ppo_points``: ``ppo_benches``', for a PPO row with no finished seed; ``shorter``:
    Table 1's rows, for a row at the paper's budget whose method is measured there)."""
    row = rows[scene][slug]
    progress = row.get("progress")
    if progress:
        (per_seed, at_once), left = _fastest_seed(progress), progress["of"] - progress["done"]
        if at_once > 1:
            return (math.ceil(left / at_once) * per_seed,
                    f"{left} seeds left, {at_once} at a time at {per_seed:.0f} s a batch")
        seeds = "1 seed" if left == 1 else f"{left} seeds"
        return left * per_seed, f"{seeds} left at {per_seed:.0f} s each, one at a time"
    seconds, basis = _from_shorter(row, (shorter or {}).get(scene, {}).get(slug))
    if seconds is not None:
        return seconds, basis
    bench = ""
    if slug == "ppo" and ppo_points is not None and row.get("seeds"):
        seconds, basis = ppo_seed_seconds(ppo_points, row["epochs"])
        if seconds is not None:
            return row["seeds"] * seconds, f"{row['seeds']} seeds; {basis}"
        bench = f"; {basis}"
    flat_here = rows[scene].get("flat", {})
    if not flat_here.get("complete"):
        return None, "flat SAC not measured here"
    scaled, seed_scaled = [], []
    for other, theirs in rows.items():
        mine, flat_there = theirs.get(slug, {}), theirs.get("flat", {})
        if other == scene or not flat_there.get("complete"):
            continue
        ratio = flat_here["training_s"] / flat_there["training_s"]
        if mine.get("complete"):
            scaled.append(mine["training_s"] * ratio)
        elif mine.get("progress") and row.get("seeds"):  # finished seeds elsewhere: the seconds of one
            seed_scaled.append(row["seeds"] * _fastest_seed(mine["progress"])[0] * ratio)
    if not scaled and seed_scaled:
        return (statistics.median(seed_scaled), f"{row['seeds']} seeds one at a time, each as long as a finished "
                f"seed on {len(seed_scaled)} other scene(s), scaled by flat SAC's seconds")
    if not scaled and slug in STAND_IN and rows[scene].get(STAND_IN[slug], {}).get("complete"):
        return rows[scene][STAND_IN[slug]]["training_s"], f"{STAND_IN[slug]}'s here (not measured on any scene)"
    if not scaled:
        return None, "not measured on any scene" + bench
    return statistics.median(scaled), f"median of {len(scaled)} scene(s), scaled by flat SAC's seconds"


def plan(results: pathlib.Path, paper_budget: bool = False) -> str:
    rows = _rows(results, paper_budget)
    if not rows:
        raise FileNotFoundError(f"no Table 1 result file in {results}")
    lines = ["| scene | method | state | sitting s (estimate) | from |", "|---|---|---|---|---|"]
    total = 0.0
    ppo_points = ppo_benches(results, brax_ppo.PPOConfig())  # (read once, for every scene's PPO row)
    shorter = _rows(results, False) if paper_budget else None
    for scene, by_slug in rows.items():
        for slug, row in by_slug.items():
            if row["complete"]:
                continue
            p = row.get("progress")
            state = (f"{p['done']} of {p['of']} {p['unit']} (carried)" if p
                     else f"{row['epochs_done']} of {row['epochs']} epochs, on the host that trained them only"
                     if row["epochs_done"] else "not run")
            seconds, basis = estimate(rows, scene, slug, ppo_points, shorter)
            cell = "—" if seconds is None else f"{seconds + SITTING_OVERHEAD_S:.0f}"
            total += 0.0 if seconds is None else seconds + SITTING_OVERHEAD_S
            lines.append(f"| {scene} | {row['method']} | {state} | {cell} | {basis} |")
    if len(lines) == 2:
        return "Every row of Table 1 is measured.\n"
    return "\n".join(lines + ["", f"Estimated in all: {total:.0f} s, rows without an estimate aside."]) + "\n"


# Methods that cost about what another does a sitting (the same networks, steps and batches),
# estimated by that method's sittings on every scene until they have their own.
HIRO_COSTS_LIKE = {"composite-smoothed": "composite"}


def hiro_plan(results: pathlib.Path, tag: str) -> str:
    found = {}
    for scene in hiro_comparison.ANT_SCENES:
        path = results / f"{hiro_comparison.prefix(scene, tag)}.json"
        found[scene] = json.loads(path.read_text()) if path.exists() else None
    measured = [r for r in found.values() if r]
    if not measured:
        raise FileNotFoundError(f"no hiro_<scene>_{tag}.json in {results}")
    overrides = " ".join(measured[0].get("overrides", []))
    rows = {scene: {} for scene in hiro_comparison.ANT_SCENES}  # scene -> slug -> its rows
    for scene, result in found.items():
        for row in (result or {}).get("rows", []):
            rows[scene].setdefault(row["slug"], []).append(row)
    # a sitting's seconds: its rows' training seconds (the pretrained row's are the whole run's)
    seconds = {scene: {slug: max(r["training_s"] for r in rs) for slug, rs in by_slug.items()
                       if all(r["complete"] for r in rs)} for scene, by_slug in rows.items()}
    lines = ["| scene | method | state | sitting s (estimate) | gpu_queue.sh sitting |", "|---|---|---|---|---|"]
    total = 0.0
    for scene in hiro_comparison.ANT_SCENES:
        for method in hiro_comparison.methods(scene):
            if method.slug in seconds[scene]:
                continue
            begun = [r for r in rows[scene].get(method.slug, []) if r.get("epochs_done")]
            state = (f"{begun[-1]['epochs_done']} of {begun[-1]['epochs']} epochs, on the host that trained them only"
                     if begun else "not run")
            elsewhere = [by_slug[method.slug] for other, by_slug in seconds.items()
                         if other != scene and method.slug in by_slug]
            like = HIRO_COSTS_LIKE.get(method.slug)
            if not elsewhere and like:
                elsewhere = [by_slug[like] for by_slug in seconds.values() if like in by_slug]
            if elsewhere:
                estimate = statistics.median(elsewhere) + SITTING_OVERHEAD_S
                total += estimate
                cell, sitting = f"{estimate:.0f}", f"`hiro {scene} {method.slug} {math.ceil(estimate)} --tag {tag}" + (
                    f" {overrides}`" if overrides else "`")
            else:
                cell, sitting = "—", "not measured on any scene"
            label = method.label + (f" (and {method.pretrained_label})" if method.pretrained_label else "")
            lines.append(f"| {scene} | {label} | {state} | {cell} | {sitting} |")
    if len(lines) == 2:
        return f"Every row of HIRO's comparison at --tag {tag} is measured.\n"
    return "\n".join(lines + ["", f"Estimated in all: {total:.0f} s, rows without an estimate aside (estimates "
                              "are the other scenes' sittings: Push's and Fall's physics cost more a step than "
                              "Maze's, results/PERF.md)."]) + "\n"


# speed options off by default until the GPU bench shows they pay (composer/config.py): the
# variant name the plan's calls give them, and the override. None waits now: the fused policy
# pass and the flat optimizer were timed and removed (composer.config.RETIRED, results/PERF.md).
SPEED_OPTIONS: dict[str, str] = {}
# the setting the options are timed at: the composite's worst against brax's (results/PERF.md)
OPTIONS_SETTING = (128, 8)
OPTIONS_TRAINER = "composite:ant_random_goal"
# the issue's sweep is Ant Random Goal's; the Hurdle's rows are asked for at the setting
# Table 1 trains at (128 envs x 32 updates, one update per 4 env steps)
REQUIRED_SETTINGS = {"ant_random_goal": None, "halfcheetah_hurdle": ((128, 32),)}  # None: every setting


def bench_plan(results: pathlib.Path) -> str:
    """``--bench``: the sweep's cells and the speed options, measured on a GPU or not."""
    from experiments import bench

    path = results / "bench_train.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist (make bench writes it)")
    gpu_calls = [c for c in json.loads(path.read_text())["calls"] if not c["device"].startswith("CPU")]

    def rows_at(call, setting):
        return [r for r in call["rows"] if (r["num_envs"], r["updates_per_vec_step"]) == setting]

    def brax_rate(call, setting):
        return next((r["env_steps_per_s"] for r in rows_at(call, setting) if r["trainer"].startswith("brax")), None)

    ours = [t for t in bench.TRAINERS if not t.startswith("brax:")]
    lines = ["# What `make bench`'s training sweep lacks on a GPU", "",
             f"From `{path.name}`'s GPU calls ({len(gpu_calls)}). A cell is measured where one call holds our row "
             "and brax's SAC at the same setting; its figure is the newest such call's ratio. The sweep is Ant "
             "Random Goal's; the Hurdle's rows are asked for at Table 1's setting (128 × 32).", "",
             "| envs × updates | " + " | ".join(ours) + " |", "|---|" + "---|" * len(ours)]
    missing: dict[tuple[int, int], list[str]] = {}
    for setting in bench.SWEEP:
        cells = []
        for trainer in ours:
            policy, scene = trainer.split(":")
            name = bench.our_label(policy)
            found = [(c, r) for c in gpu_calls for r in rows_at(c, setting)
                     if r["trainer"] == name and r["scene"] == scene and brax_rate(c, setting)]
            required = REQUIRED_SETTINGS.get(scene)
            if found:
                call, row = found[-1]
                cells.append(f"{row['env_steps_per_s'] / brax_rate(call, setting):.2f}× ({call['device']}, "
                             f"{call['started']})")
            elif required is None or setting in required:
                cells.append("**not measured**")
                missing.setdefault(setting, []).append(trainer)
            else:
                cells.append("— (not asked for)")
        lines.append(f"| {setting[0]:,} × {setting[1]} | " + " | ".join(cells) + " |")
    lines += ["", "Speed options (off until the bench shows they pay), timed on our composite SAC:", ""]
    if not SPEED_OPTIONS:
        lines.append("- none waits for a GPU timing (those timed and removed: results/PERF.md)")
    untimed = []
    for variant, override in SPEED_OPTIONS.items():
        timed = [(c, r) for c in gpu_calls for r in c["rows"] if override in r.get("overrides", [])]
        if timed:
            call, row = timed[-1]
            lines.append(f"- `{override}`: timed ({row['trainer']}, {row['scene']}, {row['num_envs']:,} × "
                         f"{row['updates_per_vec_step']}, {call['device']}, {call['started']})")
        else:
            lines.append(f"- `{override}`: **not timed on a GPU**")
            untimed.append(variant)
    calls = []
    for setting, trainers in missing.items():
        variants = untimed if setting == OPTIONS_SETTING else []
        if setting == OPTIONS_SETTING and untimed and OPTIONS_TRAINER not in trainers:
            trainers = [OPTIONS_TRAINER] + trainers
        calls.append((setting, trainers, variants))
    if untimed and OPTIONS_SETTING not in missing:
        calls.append((OPTIONS_SETTING, [OPTIONS_TRAINER], untimed))
    if calls:
        lines += ["", "Calls that would measure the rest (each its own table: brax's row first, about 225 s; "
                  "ours compiled two at a time; `--time-limit` keeps a call under the device's 10 minutes, and "
                  "`--resume` continues a cut one once `collect_gpu` has brought its file into results/, as each call "
                  "sends the working tree again):", ""]
        for (envs, updates), trainers, variants in calls:
            options = "".join(f" --variant {v}={SPEED_OPTIONS[v]}" for v in variants)
            lines.append(f"- `experiments/gpu_bench.sh bench --append --trainers brax:ant,{','.join(trainers)} "
                         f"--settings {envs}x{updates}{options} --compile-workers 2 --time-limit 400`")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", default=str(table1.RESULTS))
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--paper-budget", action="store_true", help="the <scene>_3M files' rows")
    which.add_argument("--hiro", metavar="TAG", help="HIRO's comparison at --tag TAG (hiro_<scene>_<TAG>.json)")
    which.add_argument("--bench", action="store_true", help="make bench's training sweep and speed options")
    args = parser.parse_args(argv)
    try:
        if args.bench:
            print(bench_plan(pathlib.Path(args.results)), end="")
        elif args.hiro is not None:
            print(hiro_plan(pathlib.Path(args.results), args.hiro), end="")
        else:
            print(plan(pathlib.Path(args.results), args.paper_budget), end="")
    except FileNotFoundError as err:
        parser.exit(2, f"error: {err}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
