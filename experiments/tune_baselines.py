"""Tuning a Table 1 baseline (flat SAC, brax's PPO, our PPO or TRPO) on one scene: every combination of a grid
of its settings, each trained like its Table 1 row (the scene's seeds, budget and evaluation), in
a table that says what was tried and how each did, so that a baseline's row in
``results/<scene>.md`` comes with its tuning record.

    python -m experiments.tune_baselines --env pointmass --method ppo \\
        --grid learning_rate=3e-4,1e-3 --grid entropy_cost=1e-2,1e-3 [--time-limit 540]
    python -m experiments.tune_baselines --env ant_random_goal --method flat \\
        --grid sac.reward_scale=1,5,20 --grid train.updates_per_step=32,128 train.seeds=3

The on-policy baselines' grid fields are their settings' (brax's PPO ``experiments.brax_ppo.PPOConfig``,
``composer.ppo.PPOConfig``, ``TRPOConfig``); flat SAC's are
the run config's own ``section.field`` (SAC is our learner, so its settings are the config's),
applied after Table 1's overrides for flat SAC, so a grid may change those too.

Each combination trains in Table 1's run folder for those settings
(``runs/table1-<scene>-<method>-<hash>``): the default combination is Table 1's own run,
and a stopped sitting resumes. Results: ``results/<scene>_<method>_tuning.{json,md}`` and
``_curves.png`` (the point mass: ``pointmass_comparison_<method>_tuning.*``), rewritten after
each combination; the best by normalized final distance is named. ``--ppo``/``--composer-ppo``/
``--trpo`` set the fields the grid does not vary. A record is rewritten with this sitting's grid,
so a grid that leaves out a setting the record holds a row of is refused: another grid goes into
its own record, ``--tag NAME`` (``<scene>_<method>_tuning_<NAME>.*``), and Table 1's target
lines take flat SAC's best over every record (``experiments/table1.py``).
"""

from __future__ import annotations

import dataclasses
import itertools
import pathlib
import sys

from composer import config as C
from composer import ppo as composer_ppo
from composer.trpo import TRPOConfig
from envs_mjx import registry
from experiments import brax_ppo, table1
from experiments.comparison import (Comparison, add_tag_argument, argument_parser, markdown_rows, refuse_bad_tag,
                                    refuse_dropping_rows, use_persistent_compile_cache)
from experiments.configs import EXPERIMENTS

BASELINES = ("flat", "ppo", "composer-ppo", "trpo")
# per on-policy baseline: its settings' flag, their defaults, and the keyword table1.methods takes them by
ON_POLICY = {"ppo": ("--ppo", brax_ppo.PPOConfig(), "ppo"),
             "composer-ppo": ("--composer-ppo", composer_ppo.PPOConfig(), "own_ppo"),
             "trpo": ("--trpo", TRPOConfig(), "trpo")}
# A grid compares settings at one budget, seeds and evaluation, with flat SAC's own policy: these
# fields are set for every setting (as overrides) or not at all.
FLAT_FIXED = ("env", "policy", "learner", "train.epochs", "train.steps_per_epoch", "train.seeds",
              "train.eval_episodes", "train.episode_length")


def grid(pairs: list[str]) -> list[list[str]]:
    """``FIELD=V1,V2`` pairs -> every combination as a list of ``FIELD=V`` (the first pair varies slowest).
    A tuple field's values are separated by ``;`` (``hidden=64,64;32,32``)."""
    axes = []
    for pair in pairs:
        name, _, values = pair.partition("=")
        split = values.split(";") if ";" in values else values.split(",")
        if not name or not values or not all(split):
            raise ValueError(f"--grid {pair!r}: expected FIELD=V1,V2,...")
        axes.append([f"{name}={v}" for v in split])
    return [list(combination) for combination in itertools.product(*axes)]


def table(result: dict) -> str:
    lines = [f"# {result['env']}: tuning {result['method']}", "",
             f"Card: {result['device']}; jax {result['versions']['jax']}; {result['seeds']} seed(s) per setting, "
             f"budget {result['budget_env_steps']:,} env steps per seed, Table 1's evaluation; commit "
             f"{result['commit']}. Varied: {', '.join(result['grid'])}; every other setting as in "
             f"`{result['settings_class']}` with {', '.join(result['fixed']) or 'no changes'}.", ""]
    lines += markdown_rows(result["rows"], table1.SHOWN, result.get("device"))
    done = [r for r in result["rows"] if table1.has_final_distance(r)]
    if done:
        best = min(done, key=lambda r: r["final"]["eval_normalized_distance"]["mean"])
        lines += ["", f"Best by normalized final distance: {best['method']}."]
    return "\n".join(lines) + "\n"


def _on_policy(scene, base, combinations, args):
    """An on-policy baseline's combinations: each a settings object handed to its trainer."""
    flag, defaults, keyword = ON_POLICY[args.method]
    fixed = getattr(args, flag[2:].replace("-", "_"))
    methods, configs, settings = [], [], []
    for combination in combinations:
        chosen = table1._settings(defaults, flag, fixed + combination)
        if isinstance(chosen, brax_ppo.PPOConfig):
            brax_ppo.leave_memory_to_seed_processes(chosen)
        (method,) = [m for m in table1.methods(scene, **{keyword: chosen}) if m.slug == args.method]
        methods.append(dataclasses.replace(method, label=f"{method.label}: {', '.join(combination)}"))
        configs.append(C.validate(C.apply_overrides(base, list(method.overrides))))
        settings.append(dataclasses.asdict(chosen))
    return methods, configs, settings, fixed, f"{type(defaults).__module__}.{type(defaults).__name__}"


def _flat_sac(scene, base, combinations, overrides):
    """Flat SAC's combinations: config overrides after Table 1's own for flat SAC. Each setting
    records the values its run trains with (read back from the validated config)."""
    (method,) = [m for m in table1.methods(scene) if m.slug == "flat"]
    for pair in combinations[0]:
        if pair.partition("=")[0] in FLAT_FIXED:
            raise ValueError(f"--grid {pair.partition('=')[0]}: a tuning grid keeps {', '.join(FLAT_FIXED)} "
                             "the same for every setting; set it as an override instead")
    methods, configs, settings = [], [], []
    for combination in combinations:
        config = C.validate(C.apply_overrides(base, list(method.overrides) + combination))
        methods.append(dataclasses.replace(method, label=f"{method.label}: {', '.join(combination)}"))
        configs.append(config)
        settings.append({pair.partition("=")[0]: _field(config, pair.partition("=")[0]) for pair in combination})
    return methods, configs, settings, list(overrides) + list(method.overrides), f"EXPERIMENTS[{scene!r}]"


def _field(config, path: str):
    value = config
    for part in path.split("."):
        value = getattr(value, part)
    return list(value) if isinstance(value, tuple) else value


def prefix(scene: str, method: str, tag: str | None = None) -> str:
    """The stem of a baseline's tuning record on the scene (``results/<stem>.json`` ...), a
    ``--tag``'s its own (``<stem>_<tag>``); its runs are Table 1's (``table1.run_prefix``)."""
    return f"{table1.prefix(scene)}_{method}_tuning" + (f"_{tag}" if tag else "")


def main(argv=None) -> int:
    parser = argument_parser(__doc__, "pointmass", table1.RESULTS, table1.RUNS)
    parser.add_argument("--method", required=True, help="the baseline to tune: " + " or ".join(BASELINES))
    parser.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2",
                        help="values to try for one of the baseline's settings; repeatable (every combination)")
    parser.add_argument("--ppo", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--composer-ppo", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--trpo", action="append", default=[], metavar="FIELD=VALUE")
    add_tag_argument(parser, "<scene>_<method>_tuning_<NAME>.*")
    parser.add_argument("overrides", nargs="*", help="section.field=value, for every setting")
    args = parser.parse_args(argv)
    scene = registry.canonical(args.env)
    refuse_bad_tag(parser, args.tag)
    if scene not in table1.SCENES:
        parser.exit(2, f"error: {args.env!r} is not one of Table 1's scenes; known: {', '.join(table1.SCENES)}\n")
    if args.method not in BASELINES:
        parser.exit(2, f"error: --method {args.method!r}: expected one of {', '.join(BASELINES)}\n")
    if args.methods is not None:
        parser.exit(2, "error: --methods does not apply here; --method names the baseline to tune\n")
    if not args.grid:
        parser.exit(2, "error: give at least one --grid FIELD=V1,V2\n")
    try:
        combinations = grid(args.grid)
        base = C.validate(C.apply_overrides(EXPERIMENTS[scene], args.overrides))
        if args.method == "flat":
            if args.ppo or args.composer_ppo or args.trpo:
                raise ValueError("--ppo, --composer-ppo and --trpo do not apply to flat SAC; its grid and "
                                 "overrides are section.field=value")
            methods, configs, settings, fixed, settings_class = _flat_sac(scene, base, combinations, args.overrides)
        else:
            methods, configs, settings, fixed, settings_class = _on_policy(scene, base, combinations, args)
    except (ValueError, C.ConfigError) as err:
        parser.exit(2, f"error: {err}\n")
    stem = prefix(scene, args.method, args.tag)
    fields = {"env": scene, "method": args.method, "grid": args.grid, "fixed": fixed,
              "settings_class": settings_class, "seeds": base.train.seeds,
              "budget_env_steps": base.train.epochs * base.train.steps_per_epoch, "overrides": args.overrides,
              "settings": settings, "config": C.to_dict(base)}
    comparison = Comparison(prefix=stem, run_prefix=table1.run_prefix(scene),
                            title=f"{scene}: tuning {args.method}", methods=methods, configs=configs,
                            budget_epochs=base.train.epochs, extra_epochs=0, shown=table1.SHOWN, describe=table,
                            runs_dir=pathlib.Path(args.runs), out=pathlib.Path(args.out), result_fields=fields)
    refuse_dropping_rows(parser, comparison, f"give --tag NAME (results to {stem}_<NAME>.*) or a grid and "
                                             "overrides that include them")
    if args.check:
        return 0
    use_persistent_compile_cache()
    comparison.run_and_print(args.time_limit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
