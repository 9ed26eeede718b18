"""The paper's Table 1 (its section 5.1, Fig. 3) on one scene: composite SAC against flat
SAC, PPO and TRPO, and on Ant Random Goal, Ant Cross Maze and Pusher the composite's
ablations (its section 5.2), each over the same seeds, budget and evaluation.

Methods (the experiment's config, ``experiments.configs.EXPERIMENTS[scene]``, is the
composite's; the others change only what the method changes):

* composite SAC, the paper's variant, over the scene family's shipped skills;
* its ablations: no attention, no BRNN, neither, and the authors' released variant;
* flat SAC (the paper's SAC baseline): the same learner and settings, a 256x256 policy;
* PPO twice: brax's own trainer on our scene (``experiments/brax_ppo.py``), evaluated by ours,
  one seed per program; and ``composer.ppo``, written here at brax's tuned settings, every
  seed in one vmapped program (``experiments/onpolicy_method.py``);
* TRPO: ``composer.trpo``, written here (``experiments/onpolicy_method.py``).

Every method has the composite's env-step budget per seed and is evaluated the same way
after each epoch's worth of steps: the final distance over the initial one at the end of
``train.eval_episodes`` deterministic episodes per seed, and success. Each method trains in
its own run folder, ``runs/table1-<scene>-<method>-<config hash>``, read when complete and
resumed when not, so the comparison spans sittings (``--time-limit``;
``experiments/comparison.py``). Results: ``results/<scene>.json``, ``.md`` and
``_curves.png``, rewritten after every method; ``results/table1.md`` gathers the scenes'
rows beside the paper's numbers.

    python -m experiments.table1 --env ant_random_goal [--methods composite,flat] [--time-limit 540]

The point mass (``--env pointmass``) is the CPU stand-in; its results go to
``results/pointmass_comparison.*``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pathlib
import sys
from typing import Sequence

from composer import config as C
from composer import ppo as composer_ppo
from envs_mjx import registry
from composer.trpo import TRPOConfig
from composer.trpo import check as trpo_check
from experiments import brax_ppo, onpolicy_method
from experiments.comparison import (Comparison, Method, add_tag_argument, argument_parser, choose_methods,
                                    fallen_line, goal_rows, has_final_distance, markdown_rows, measured_elsewhere,
                                    refuse_bad_tag,
                                    refuse_dropping_rows, use_persistent_compile_cache)
from experiments.configs import EXPERIMENTS, TABLE1_SCENES

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
RUNS = pathlib.Path("runs")
SHOWN = ("eval_normalized_distance", "eval_success")
ABLATION_SCENES = ("ant_random_goal", "ant_cross_maze", "pusher", "pointmass")
SCENES = TABLE1_SCENES + ("pointmass",)
# The paper's Table 1: normalized final distance, mean ± std over ten trials.
PAPER = {
    "composite": {"ant_random_goal": (0.11, 0.05), "ant_cross_maze": (0.11, 0.02), "pusher": (0.14, 0.02),
                  "halfcheetah_hurdle": (0.27, 0.22)},
    "flat": {"ant_random_goal": (0.21, 0.08), "ant_cross_maze": (0.78, 0.06), "pusher": (0.17, 0.02),
             "halfcheetah_hurdle": (0.79, 0.01)},
    "trpo": {"ant_random_goal": (1.09, 0.15), "ant_cross_maze": (0.85, 0.15), "pusher": (0.64, 0.09),
             "halfcheetah_hurdle": (0.87, 0.05)},
    "ppo": {"ant_random_goal": (1.06, 0.11), "ant_cross_maze": (0.95, 0.07), "pusher": (0.71, 0.06),
            "halfcheetah_hurdle": (0.88, 0.04)},
}
PAPER["composer-ppo"] = PAPER["ppo"]  # both of our PPO rows stand beside the paper's PPO


def methods(scene: str, ppo: brax_ppo.PPOConfig = brax_ppo.PPOConfig(), trpo: TRPOConfig = TRPOConfig(),
            own_ppo: composer_ppo.PPOConfig = composer_ppo.PPOConfig()) -> list[Method]:
    # The experiment's sac.target_entropy is set for the paper variant's blend of the skills
    # (experiments/configs.py, TABLE1_TARGET_ENTROPY); policies with their own Gaussian or the
    # released mixture keep SAC's usual -|A|.
    own = "sac.target_entropy=null"
    out = [Method("composite SAC (ours)", "composite", ())]
    if scene in ABLATION_SCENES:
        out += [Method("composite, no attention", "no-attention", ("composite.architecture=no_attention", own)),
                Method("composite, no BRNN", "no-brnn", ("composite.architecture=no_brnn",)),
                Method("composite, no attention, no BRNN", "no-attention-no-brnn",
                       ("composite.architecture=no_attention_no_brnn", own)),
                Method("composite, the authors' released variant", "released", ("composite.variant=released", own))]
    out += [Method("flat SAC", "flat", ("policy=flat", own)),
            Method("PPO (brax)", "ppo", ("policy=flat", own), train=functools.partial(_train_ppo, ppo=ppo),
                   settings=brax_ppo.run_settings(ppo), progress=brax_ppo.progress, restore=brax_ppo.restore),
            Method("PPO (composer.ppo)", "composer-ppo", ("policy=flat", own),
                   train=functools.partial(_train_composer_ppo, ppo=own_ppo), settings=dataclasses.asdict(own_ppo)),
            Method("TRPO", "trpo", ("policy=flat", own), train=functools.partial(_train_trpo, trpo=trpo),
                   settings=dataclasses.asdict(trpo))]
    return out


def _train_ppo(config, run_dir, epochs, time_limit_s, ppo):
    return brax_ppo.train_ppo(config, ppo, run_dir, epochs, time_limit_s)


def _train_composer_ppo(config, run_dir, epochs, time_limit_s, ppo):
    return onpolicy_method.train_ppo(config, ppo, run_dir, epochs, time_limit_s)


def _train_trpo(config, run_dir, epochs, time_limit_s, trpo):
    return onpolicy_method.train_trpo(config, trpo, run_dir, epochs, time_limit_s)


# The paper's budget: 3M env steps per trial (its Table 1). Table 1's configs train a third of
# it (experiments/configs.py); --paper-budget trains every method for as many whole epochs as
# fit in it, warm-up included, into results/<scene>_3M.*. Epochs are not part of a run folder's
# name, so on a host that still has the 1M runs the longer sitting continues them.
PAPER_ENV_STEPS = 3_000_000


def prefix(scene: str, paper_budget: bool = False, tag: str | None = None) -> str:
    """The stem of the scene's result files (``results/<stem>.json`` ...); a ``--tag``'s
    variant (other overrides) has its own, ``<stem>_<tag>``, beside the paper config's."""
    return ((f"{scene}_comparison" if scene == "pointmass" else scene) + ("_3M" if paper_budget else "")
            + (f"_{tag}" if tag else ""))


def paper_budget_epochs(config: C.Config) -> int:
    """The most whole epochs whose env steps, with the warm-up's, fit in the paper's budget."""
    return (PAPER_ENV_STEPS - config.train.warmup_steps) // config.train.steps_per_epoch


def run_prefix(scene: str) -> str:
    """The start of its methods' run folders' names: ``<runs>/<run prefix>-<method>-<hash>``."""
    return f"table1-{scene}"


def table(result: dict) -> str:
    lines = [f"# {result['env']}: the paper's Table 1 methods", "",
             f"Card: {result['device']}; jax {result['versions']['jax']}, mujoco {result['versions']['mujoco']}; "
             f"{result['seeds']} seed(s) per method ({result['eval_episodes_per_seed']} deterministic evaluation "
             f"episodes each); budget {result['budget_env_steps']:,} env steps per seed after the warm-up. "
             f"Commit {result['commit']}. Normalized final distance: the distance to the target at an evaluation "
             f"episode's end over its initial distance (lower is better; about 1 or more is failure). Training s: "
             f"the epochs' own seconds (the first epoch's include its compile; SAC's, TRPO's and composer.ppo's seeds "
             f"train side by side in one program; brax PPO's seeds train one after another or a few at once, each in a "
             f"program of its own: its figure is the time some seed was training, seeds side by side counted once, "
             f"or, for seeds whose logs do not say when they trained (before 2026-12-23's sittings), the sum of "
             f"their own)."
             + (" Rows measured in an earlier sitting, on another machine, name its card and commit; the card "
                "and commit above are this sitting's."
                if any(measured_elsewhere(r, result.get("device")) for r in result["rows"]) else "")
             + (f" Config overrides, for every method: `{' '.join(result['overrides'])}`."
                if result.get("overrides") else ""), ""]
    lines += markdown_rows(result["rows"], SHOWN, result.get("device"))
    fallen = fallen_line(result["rows"])
    if fallen:
        lines += [""] + fallen
    per_goal = goal_rows(result["rows"], result.get("goals", ()))
    if per_goal:
        lines += ["", "Per goal (the episodes' final success and normalized distance at each of the scene's goals, and, on an ant scene, the share that ended fallen):",
                  ""] + per_goal
    paper = [(label, PAPER[slug][result["env"]]) for slug, label in (("composite", "composite (ours)"),
             ("flat", "SAC"), ("trpo", "TRPO"), ("ppo", "PPO")) if result["env"] in PAPER[slug]]
    if paper:
        lines += ["", "The paper's Table 1 (normalized final distance, 10 trials, 3M env steps): "
                  + "; ".join(f"{label} {m:.2f} ± {s:.2f}" for label, (m, s) in paper) + "."]
    return "\n".join(lines) + "\n"


def gather(out: pathlib.Path) -> str:
    """``results/table1.md``: each scene's rows (where measured) beside the paper's; then, where
    any scene was trained for the paper's budget (``--paper-budget``), those rows too."""
    lines = ["# Table 1: normalized final distance, ours beside the paper's", "",
             "Each scene's figures come from its `results/<scene>.json` (card, seeds, budget and commit there); "
             "the paper's are its Table 1 (10 trials, 3M env steps). Lower is better.", ""]
    lines += _gathered(out, paper_budget=False)
    longer = _gathered(out, paper_budget=True)
    if longer:
        lines += ["", "## At the paper's budget", "",
                  "From `results/<scene>_3M.json` (`--paper-budget`): every method trained for as many whole epochs "
                  "as fit in 3M env steps per trial, warm-up included.", ""] + longer
    return "\n".join(lines) + "\n"


def _gathered(out: pathlib.Path, paper_budget: bool) -> list[str]:
    """One budget's table and target lines; none where no scene has that budget's file."""
    stems = {s: prefix(s, paper_budget) for s in TABLE1_SCENES}
    results = {s: json.loads((out / f"{stems[s]}.json").read_text()) for s in TABLE1_SCENES
               if (out / f"{stems[s]}.json").exists()}
    if paper_budget and not results:
        return []
    lines = ["| method | " + " | ".join(TABLE1_SCENES) + " |", "|---|" + "---|" * len(TABLE1_SCENES)]
    # every method Table 1 runs today, in its order (a result file that predates a method still
    # gets its row, marked not run), then any a file holds that the code no longer runs
    slugs, labels = [], {}
    for scene in TABLE1_SCENES:
        for method in methods(scene):
            labels.setdefault(method.slug, method.label)
            slugs += [method.slug] if method.slug not in slugs else []
    for result in results.values():
        slugs += [r["slug"] for r in result["rows"] if r["slug"] not in slugs]
    for slug in slugs or ["composite"]:
        cells = []
        for scene in TABLE1_SCENES:
            row = _measured(results[scene], slug) if scene in results else None
            ours = "—"
            if row is not None:
                f = row["final"]["eval_normalized_distance"]
                where = row.get("device", results[scene]["device"])
                ours = f"{f['mean']:.2f} ± {f['std']:.2f} ({len(f['per_seed'])} seeds, {where})"
            paper = PAPER.get(slug, {}).get(scene)
            cells.append(ours + (f"; paper {paper[0]:.2f} ± {paper[1]:.2f}" if paper else ""))
        label = labels.get(slug) or next((r["method"] for res in results.values() for r in res["rows"]
                                          if r["slug"] == slug), slug)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    verdicts = [v for v in (_against_targets(scene, results[scene], _flat_tuning(out, scene),
                                             _tried(out, scene, paper_budget), _shown(out), _cpu_probe(out, scene))
                            for scene in TABLE1_SCENES if scene in results) if v]
    if verdicts:
        lines += ["", "Against the targets (issue 16): the composite's mean at or under the paper's, and ahead of flat "
                  "SAC by more than the seed spread (here the sum of the two standard deviations):", ""] + verdicts
    return lines


def _measured(result: dict, slug: str) -> dict | None:
    """The method's row in a scene's result where it is complete with a normalized final distance."""
    row = next((r for r in result["rows"] if r["slug"] == slug), None)
    return row if row is not None and has_final_distance(row) else None


def _tried(out: pathlib.Path, scene: str, paper_budget: bool) -> list[str]:
    """The scene's other records of the composite (the other budget's Table 1 file, probes,
    longer and CPU-sized runs; not the baselines' tunings nor videos), for a composite that
    falls short: the issue asks what was tried."""
    baselines = {m.slug for m in methods(scene) if "policy=flat" in m.overrides}  # flat SAC and the on-policy ones

    def composite_record(name: str) -> bool:
        return not any(f"_{part}" in name for part in (*baselines, "video"))

    found = [p.name for p in sorted(out.glob(f"{scene}*.md"))
             if p.name != f"{prefix(scene, paper_budget)}.md" and composite_record(p.name)]
    found += ["cpu/" + p.name for p in sorted((out / "cpu").glob(f"{scene}*.md")) if composite_record(p.name)]
    return found


def _shown(out: pathlib.Path) -> str:
    """How the target lines name ``out`` in file paths: ``results`` or ``results/cpu`` where it
    lies in this checkout's results folder, ``results`` elsewhere (a copy being gathered)."""
    try:
        inside = out.resolve().relative_to(RESULTS.resolve())
    except ValueError:
        return "results"
    return str(pathlib.Path("results") / inside)


def _flat_tuning(out: pathlib.Path, scene: str) -> dict | None:
    """The scene's flat SAC tuning records (experiments/tune_baselines.py: ``<scene>_flat_tuning.json``
    and any ``--tag``'s ``<scene>_flat_tuning_<tag>.json``) as one, each row with the stem of
    its file (``record``); None if there is none."""
    untagged = out / f"{scene}_flat_tuning.json"
    paths = ([untagged] if untagged.exists() else []) + sorted(out.glob(f"{scene}_flat_tuning_*.json"))
    if not paths:
        return None
    rows = [{**row, "record": path.stem} for path in paths for row in json.loads(path.read_text()).get("rows", [])]
    return {"rows": rows}


def _comparable_tuning(flat: dict, tuning: dict | None) -> list[dict]:
    """The tuning record's rows at the same budget and number of seeds as Table 1's flat SAC row
    (a two-seed probe does not stand in for a ten-seed row)."""
    def seeds(row):
        return len(row["final"]["eval_normalized_distance"]["per_seed"])

    return [row for row in (tuning or {}).get("rows", []) if has_final_distance(row)
            and row.get("env_steps_per_seed") == flat["env_steps_per_seed"] and seeds(row) == seeds(flat)]


def _best_flat(flat: dict, tuned: list[dict]) -> dict:
    """The better of Table 1's flat SAC row and the tuning record's comparable rows (``tuned``,
    ``_comparable_tuning``'s): the lead the issue asks for is over flat SAC as well tuned as it
    was, not over its defaults."""
    # (a tie keeps Table 1's row)
    return min([flat] + tuned, key=lambda row: row["final"]["eval_normalized_distance"]["mean"])


def _cpu_probe(out: pathlib.Path, scene: str) -> str | None:
    """The CPU-sized flat SAC tuning beside a GPU folder's (``<out>/cpu/<scene>_flat_tuning.md``), if any."""
    probe = out / "cpu" / f"{scene}_flat_tuning.md"
    return f"{_shown(out)}/cpu/{probe.name}" if probe.exists() else None


def _against_targets(scene: str, result: dict, flat_tuning: dict | None, tried: Sequence[str] = (),
                     folder: str = "results", cpu_probe: str | None = None) -> str:
    """One line on the scene's composite against the paper's figure and against flat SAC ("" if no composite).
    Flat SAC is its best: Table 1's row or, where it did better at the same budget, a setting of
    its tuning record (``flat_tuning``, experiments/tune_baselines.py); without such a record
    the line says so, and names the CPU-sized probe of its tuning (``cpu_probe``) if there is one.
    A composite short of the paper's figure names what else was tried (``tried``: record files
    in ``folder``)."""
    composite = _measured(result, "composite")
    if composite is None:
        return ""
    ours = composite["final"]["eval_normalized_distance"]
    paper = PAPER["composite"][scene][0]
    gap = ours["mean"] - paper
    where = composite.get("device", result["device"])
    parts = [f"- {scene} ({composite['env_steps_per_seed']:,} env steps per seed, {where}): composite "
             f"{ours['mean']:.3f} against the paper's {paper:.2f}: " + ("met" if gap <= 0 else f"short by {gap:.3f}")
             + (f" (tried besides: {', '.join(f'`{folder}/{t}`' for t in tried)})" if gap > 0 and tried else "")]
    flat = _measured(result, "flat")
    if flat is None:  # a row stopped by a time limit says how far it got
        partial = next((r for r in result["rows"] if r["slug"] == "flat" and r.get("epochs_done")), None)
        parts.append(f"flat SAC not yet complete ({partial['epochs_done']} of {partial['epochs']} epochs)"
                     if partial else "flat SAC not yet run")
    else:
        tuned = _comparable_tuning(flat, flat_tuning)
        best = _best_flat(flat, tuned)
        theirs = best["final"]["eval_normalized_distance"]
        lead, spread = theirs["mean"] - ours["mean"], theirs["std"] + ours["std"]
        # the issue asks for the lead "wherever the paper's is": where the paper's own composite
        # leads its SAC by no more than their two spreads (Random Goal, Pusher) there is no target
        (paper_flat, paper_flat_std), paper_std = PAPER["flat"][scene], PAPER["composite"][scene][1]
        paper_lead, paper_spread = paper_flat - paper, paper_flat_std + paper_std
        verdict = (("met" if lead > spread else "not met") if paper_lead > paper_spread else
                   f"no target (the paper's lead, {paper_lead:.2f}, is within its spread, {paper_spread:.2f})")
        which = f"flat SAC ({theirs['mean']:.3f})"
        if best is flat and tuned:  # Table 1's setting stands: say against what it was tried
            settings = ", ".join(f"{row['method'].partition(': ')[2] or row['method']} "
                                 f"{row['final']['eval_normalized_distance']['mean']:.3f}" for row in tuned)
            records = ", ".join(f"`{folder}/{r}.md`" for r in dict.fromkeys(row["record"] for row in tuned))
            which = f"flat SAC ({theirs['mean']:.3f} at Table 1's setting; its tuning tried {settings}: {records})"
        if best is not flat:
            setting = best["method"].partition(": ")[2] or best["method"]
            which = (f"flat SAC at its best tuning, {setting} ({theirs['mean']:.3f}; Table 1's row "
                     f"{flat['final']['eval_normalized_distance']['mean']:.3f}; `{folder}/{best['record']}.md`)")
        ahead = f"ahead of {which} by {lead:.3f}" if lead >= 0 else f"behind {which} by {-lead:.3f}"
        parts.append(f"{ahead} against a spread of {spread:.3f}: "
                     + verdict + ("" if flat_tuning is not None else
                                  f" (flat SAC not tuned at this budget: no {scene}_flat_tuning.json yet"
                                  + (f"; a CPU-sized probe of it: `{cpu_probe}`)" if cpu_probe else ")")))
    return "; ".join(parts) + "."


def main(argv=None) -> int:
    parser = argument_parser(__doc__, "ant_random_goal", RESULTS, RUNS)
    parser.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE",
                        help="a brax PPO setting (experiments/brax_ppo.PPOConfig), e.g. --ppo seeds_at_once=4; repeatable")
    parser.add_argument("--trpo", action="append", default=[], metavar="FIELD=VALUE",
                        help="a TRPO setting (composer.trpo.TRPOConfig), e.g. --trpo max_kl=0.02; repeatable")
    parser.add_argument("--composer-ppo", action="append", default=[], metavar="FIELD=VALUE",
                        help="a setting of our PPO (composer.ppo.PPOConfig), e.g. --composer-ppo clip_epsilon=0.2; "
                             "repeatable")
    parser.add_argument("--paper-budget", action="store_true",
                        help=f"train every method for the whole epochs that fit in the paper's {PAPER_ENV_STEPS:,} "
                             "env steps per trial, into <scene>_3M.*")
    parser.add_argument("--render", action="store_true",
                        help="train nothing: write the scene's markdown, curves and table1.md again from its JSON")
    add_tag_argument(parser, "<scene>_<NAME>.*")
    parser.add_argument("overrides", nargs="*", help="section.field=value, for every method")
    args = parser.parse_args(argv)
    scene = registry.canonical(args.env)
    if scene not in SCENES:
        parser.exit(2, f"error: {args.env!r} is not one of Table 1's scenes; known: {', '.join(SCENES)}\n")
    refuse_bad_tag(parser, args.tag)
    try:
        ppo = _settings(brax_ppo.PPOConfig(), "--ppo", args.ppo)
        trpo = _settings(TRPOConfig(), "--trpo", args.trpo)
        own_ppo = _settings(composer_ppo.PPOConfig(), "--composer-ppo", args.composer_ppo)
    except ValueError as err:
        parser.exit(2, f"error: {err}\n")
    brax_ppo.leave_memory_to_seed_processes(ppo)
    every = methods(scene, ppo, trpo, own_ppo)
    chosen = choose_methods(parser, every, args.methods, scene)
    if args.paper_budget and any(o.startswith("train.epochs=") for o in args.overrides):
        parser.exit(2, "error: --paper-budget sets train.epochs; give one or the other\n")
    try:
        base = C.apply_overrides(EXPERIMENTS[scene], args.overrides)
        if args.paper_budget:
            base = dataclasses.replace(base, train=dataclasses.replace(base.train, epochs=paper_budget_epochs(base)))
        configs = [C.validate(C.apply_overrides(base, list(m.overrides))) for m in every]
    except C.ConfigError as err:
        parser.exit(2, f"error: {err}\n")
    fields = {"env": scene, "seeds": base.train.seeds, "eval_episodes_per_seed": base.train.eval_episodes,
              "budget_env_steps": base.train.epochs * base.train.steps_per_epoch, "overrides": args.overrides,
              "ppo": brax_ppo.run_settings(ppo), "trpo": dataclasses.asdict(trpo),
              "composer_ppo": dataclasses.asdict(own_ppo), "config": C.to_dict(base),
              "goals": [list(g) for g in registry.fixed_goals(scene) or ()]}
    out = pathlib.Path(args.out)
    stem = prefix(scene, args.paper_budget, args.tag)
    comparison = Comparison(prefix=stem, run_prefix=run_prefix(scene),
                            title=scene + (" (the paper's budget)" if args.paper_budget else "")
                            + (f", {args.tag}: {' '.join(args.overrides) or 'no overrides'}" if args.tag else ""),
                            methods=every,
                            configs=configs, budget_epochs=base.train.epochs, extra_epochs=0, shown=SHOWN,
                            describe=table, runs_dir=pathlib.Path(args.runs), out=out, result_fields=fields,
                            train_only=chosen)
    if not args.render:
        refuse_dropping_rows(parser, comparison, "give --tag NAME (results to <scene>_<NAME>.*) or another --out")
    if args.check:
        return 0
    if args.render:
        if not (out / f"{stem}.json").exists():
            parser.exit(2, f"error: --render needs {out / stem}.json, which does not exist\n")
        comparison.render()
    else:
        use_persistent_compile_cache()
        comparison.run_and_print(args.time_limit)
    if scene in TABLE1_SCENES and args.tag is None:  # (a variant is not the paper config's table)
        (out / "table1.md").write_text(gather(out))
    return 0


def _settings(defaults, flag: str, pairs: list[str]):
    """``FIELD=VALUE`` pairs over the dataclass ``defaults``; a ValueError names a bad one and
    the fields, or (PPO's and TRPO's settings) a value out of its range."""
    fields = [f.name for f in dataclasses.fields(defaults)]
    # an optional setting (default None) is read as the type its annotation names
    optional = {f.name: float if "float" in str(f.type) else int for f in dataclasses.fields(defaults)}
    changes = {}
    for pair in pairs:
        name, _, value = pair.partition("=")
        if name not in fields:
            raise ValueError(f"{flag} {pair!r}: expected FIELD=VALUE with FIELD one of: {', '.join(fields)}")
        default = getattr(defaults, name)
        kind = ("comma-separated integers" if isinstance(default, tuple) else
                f"a value of type {optional[name].__name__} or none" if default is None else
                f"a value of type {type(default).__name__}")
        if not value:
            raise ValueError(f"{flag} {pair!r}: expected {kind} after '='")
        try:
            if isinstance(default, bool):
                if value.lower() not in ("true", "false"):
                    raise ValueError
                changes[name] = value.lower() == "true"
            elif isinstance(default, tuple):
                changes[name] = tuple(int(v) for v in value.split(","))
            elif default is None:
                changes[name] = None if value.lower() == "none" else optional[name](value)
            else:
                changes[name] = type(default)(value)
        except ValueError:
            raise ValueError(f"{flag} {pair!r}: expected {kind}") from None
    chosen = dataclasses.replace(defaults, **changes)
    # out-of-range settings are refused here, before any folder is written, not deep in training
    check = {brax_ppo.PPOConfig: brax_ppo.check, TRPOConfig: trpo_check,
             composer_ppo.PPOConfig: composer_ppo.check}.get(type(chosen), lambda _: None)
    try:
        check(chosen)
    except ValueError as err:  # named by the flag: two of them set a PPO
        raise ValueError(f"{flag}: {err}") from None
    return chosen


if __name__ == "__main__":
    sys.exit(main())
